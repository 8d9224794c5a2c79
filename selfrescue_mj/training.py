"""On-line training of the paper's learner on any of the envs, with checkpoints, metrics and resume."""

from __future__ import annotations

import csv
import io
import json
import os
import signal
import sys
import threading
import time
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any, Protocol

import gymnasium as gym
import numpy as np

import selfrescue_mj
from selfrescue_mj.agent import QLearner, QLearningConfig, metadata_mismatch
from selfrescue_mj.rewards import REWARDS
from selfrescue_mj.trajectory import TrajectoryRecorder
from selfrescue_mj.wrappers import PAPER_HIGH, PAPER_LOW, GridObservation, PaperState

ENV_IDS = ("selfrescue_mj/PitEscape-v0", "selfrescue_mj/PaperMountainCar-v0")
"""The envs the paper's learner runs on: each has ``paper_state()`` and takes ``reward=``."""
ENV_OPTIONS = {"selfrescue_mj/PitEscape-v0": {"scale"}, "selfrescue_mj/PaperMountainCar-v0": set()}
"""The ``env_kwargs`` each env accepts through a training config."""

CONFIG_FILE, METRICS_FILE, TABLE_FILE = "config.json", "metrics.csv", "q_table.npz"
METRICS_COLUMNS = ("episode", "steps", "escaped", "return", "epsilon", "wall_seconds")
ESCAPE_RATE_WINDOW = 50
"""Episodes over which the progress bar's live escape rate is taken."""


class RunError(ValueError):
    """A user's mistake (a bad argument, a run folder that does not fit): one line, no traceback."""


@dataclass(frozen=True)
class TrainConfig:
    """Everything that determines a training run; the same config and seed give the same run."""

    env_id: str = ENV_IDS[0]
    """Gymnasium id of the env, one of ENV_IDS."""
    reward: str = "heuristic"
    """Reward name, one of ``rewards.REWARDS``."""
    bins: tuple[int, int] = (20, 20)
    """Grid cells along x and along v."""
    episodes: int = 200
    """Trials to run."""
    alpha: float = QLearningConfig.alpha
    """Learning rate of equation (2)."""
    gamma: float = QLearningConfig.gamma
    """Discount of equation (2)."""
    epsilon: float = QLearningConfig.epsilon
    """Exploration probability."""
    q_init: float = QLearningConfig.q_init
    """Initial Q value."""
    seed: int = 0
    """Seeds the learner's generator and every episode's reset."""
    max_steps: int = selfrescue_mj.MAX_EPISODE_STEPS
    """Decisions per trial before truncation."""
    checkpoint_every: int = 10
    """Episodes between checkpoints."""
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    """Extra keyword arguments for ``gymnasium.make`` (e.g. ``{"scale": 4.0}`` for the rover)."""

    def __post_init__(self):
        object.__setattr__(self, "bins", tuple(self.bins))
        if self.env_id not in ENV_IDS:
            raise RunError(f"unknown env {self.env_id!r}; choose one of: {', '.join(ENV_IDS)}")
        unknown = set(self.env_kwargs) - ENV_OPTIONS[self.env_id]
        if unknown:
            raise RunError(f"{self.env_id} takes no option {', '.join(sorted(unknown))}")
        if "scale" in self.env_kwargs and not float(self.env_kwargs["scale"]) > 0:
            raise RunError(f"scale must be positive, got {self.env_kwargs['scale']}")
        if self.reward not in REWARDS:
            raise RunError(f"unknown reward {self.reward!r}; choose one of: {', '.join(REWARDS)}")
        if len(self.bins) != 2 or any(int(b) != b or b < 2 for b in self.bins):
            raise RunError(f"bins must be at least 2 per dimension, got {self.bins}")
        if int(self.seed) != self.seed or self.seed < 0:  # numpy's SeedSequence takes no negative seed
            raise RunError(f"seed must be a non-negative integer, got {self.seed}")
        for name in ("episodes", "max_steps", "checkpoint_every"):
            if getattr(self, name) < 1:
                raise RunError(f"{name} must be at least 1, got {getattr(self, name)}")
        try:
            self.learning()
        except ValueError as err:
            raise RunError(str(err)) from None

    def learning(self) -> QLearningConfig:
        return QLearningConfig(alpha=self.alpha, gamma=self.gamma, epsilon=self.epsilon, q_init=self.q_init)

    def table_metadata(self) -> dict[str, Any]:
        """What a saved table must match to be used on an env: JSON-normalised for comparison."""
        meta = {
            "env_id": self.env_id,
            "env_kwargs": self.env_kwargs,
            "reward": self.reward,
            "bins": list(self.bins),
            "low": PAPER_LOW.tolist(),
            "high": PAPER_HIGH.tolist(),
            "seed": self.seed,
            "max_steps": self.max_steps,
        }
        return json.loads(json.dumps(meta))

    def to_json(self) -> dict[str, Any]:
        return json.loads(json.dumps(asdict(self)))

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> "TrainConfig":
        known = {f.name for f in fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise RunError(f"config has unknown fields {sorted(unknown)}")
        return cls(**data)

    def run_name(self) -> str:
        """CleanRL's ``env__exp__seed__time``."""
        return f"{self.env_id.split('/')[-1]}__{self.reward}__{self.seed}__{time.strftime('%Y%m%d-%H%M%S')}"


def make_env(env_id: str, reward: str, bins, max_steps: int, **env_kwargs) -> GridObservation:
    """The paper's view of an env: its (x, v) state on the grid, with the step cap."""
    env = gym.make(env_id, reward=reward, max_episode_steps=max_steps, **env_kwargs)
    return GridObservation(PaperState(env), bins=bins)


def episode_seed(seed: int, episode: int) -> int:
    """The reset seed of one episode: independent of the episodes before it, so a resumed run
    resets exactly as an uninterrupted one."""
    return int(np.random.SeedSequence([seed, episode]).generate_state(1)[0])


@dataclass
class EpisodeResult:
    steps: int
    escaped: bool
    ret: float
    failure: str | None = None


def run_episode(
    env: gym.Env,
    learner: QLearner,
    *,
    learn: bool,
    seed: int | None = None,
    options: dict[str, Any] | None = None,
    recorder: TrajectoryRecorder | None = None,
) -> EpisodeResult:
    """One trial: epsilon-greedy with updates when ``learn``, else the greedy policy, no updates."""
    state, _ = env.reset(seed=seed, options=options)
    if recorder is not None:
        recorder.begin(env)
    steps, ret = 0, 0.0
    while True:
        action = learner.act(state) if learn else learner.greedy(state)
        next_state, reward, terminated, truncated, info = env.step(action)
        if learn:
            learner.update(state, action, reward, next_state, terminated)
        if recorder is not None:
            recorder.record(env, action, reward, info)
        steps += 1
        ret += reward
        state = next_state
        if terminated or truncated:
            return EpisodeResult(steps, bool(info.get("rescued", False)), ret, info.get("failure"))


class EpisodeObserver(Protocol):
    """Watches training, e.g. to log chosen episodes to Rerun."""

    def wants_trajectory(self, episode: int) -> bool:
        """Whether to record ``episode`` step by step (recording costs time)."""

    def on_episode(self, episode: int, result: EpisodeResult, trajectory: TrajectoryRecorder | None, learner: QLearner) -> None:
        """Called after each episode, with its recording when one was asked for."""

    def close(self) -> None:
        """Called once when training stops, normally or not."""


# --- run folders ---------------------------------------------------------------------------
def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", newline="") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def _metrics_text(rows: list[dict[str, Any]]) -> str:
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=METRICS_COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return buffer.getvalue()


def read_metrics(run_dir: str | os.PathLike) -> list[dict[str, Any]]:
    """The rows of a run's metrics.csv, typed."""
    path = Path(run_dir) / METRICS_FILE
    if not path.is_file():
        return []
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    types = {"episode": int, "steps": int, "escaped": int, "return": float, "epsilon": float, "wall_seconds": float}
    try:
        return [{key: types[key](row[key]) for key in METRICS_COLUMNS} for row in rows]
    except (KeyError, TypeError, ValueError):
        raise RunError(f"{path} is not a metrics file of this project") from None


def check_new_run_dir(out: str | os.PathLike) -> None:
    """RunError unless ``out`` can take a new run: it must not hold one already."""
    out = Path(out)
    if out.exists() and any((out / name).exists() for name in (CONFIG_FILE, METRICS_FILE, TABLE_FILE)):
        raise RunError(f"{out} already holds a run; pass --resume {out} to continue it, or choose another --out")


def load_run_config(run_dir: str | os.PathLike) -> TrainConfig:
    """The TrainConfig a run folder was made with."""
    path = Path(run_dir) / CONFIG_FILE
    if not path.is_file():
        raise RunError(f"{run_dir} holds no run ({CONFIG_FILE} is missing)")
    try:
        return TrainConfig.from_json(json.loads(path.read_text())["config"])
    except (json.JSONDecodeError, KeyError, TypeError) as err:
        raise RunError(f"{path} is not a run config: {err}") from None


def load_run_table(run_dir: str | os.PathLike, config: TrainConfig) -> tuple[QLearner, dict[str, Any]]:
    """A run's Q-table, checked against its config; RunError says what differs."""
    path = Path(run_dir) / TABLE_FILE
    if not path.is_file():
        raise RunError(f"{run_dir} has no {TABLE_FILE} yet")
    try:
        learner, meta = QLearner.load(path)
    except ValueError as err:
        raise RunError(str(err)) from None
    problems = metadata_mismatch(meta, config.table_metadata())
    if learner.q.shape != (config.bins[0] * config.bins[1], 3):
        problems.append(f"the table has shape {learner.q.shape}, the grid needs {(config.bins[0] * config.bins[1], 3)}")
    if problems:
        raise RunError(f"{path} does not fit this env: " + "; ".join(problems))
    return learner, meta


@dataclass
class TrainResult:
    out_dir: Path
    episodes_done: int
    interrupted: bool
    rows: list[dict[str, Any]]

    @property
    def first_escape(self) -> int | None:
        """The 1-based trial of the first escape, or None."""
        return next((row["episode"] + 1 for row in self.rows if row["escaped"]), None)


def train(
    config: TrainConfig,
    out_dir: str | os.PathLike,
    *,
    resume: bool = False,
    progress: bool = True,
    observer: EpisodeObserver | None = None,
) -> TrainResult:
    """Train, writing config.json, metrics.csv and q_table.npz to ``out_dir``.

    Checkpoints (metrics, then table, each written atomically) every ``checkpoint_every``
    episodes and at the end. With ``resume``, continues from the last checkpoint: the table holds
    the generator state and every episode's reset seed depends only on (seed, episode), so the
    result equals an uninterrupted run. The first Ctrl-C finishes the current episode, saves and
    returns with ``interrupted`` set.
    """
    out = Path(out_dir)
    env = make_env(config.env_id, config.reward, config.bins, config.max_steps, **config.env_kwargs)
    start, rows = 0, []
    if resume:
        record = json.loads((out / CONFIG_FILE).read_text())
        if record["config"] != config.to_json():  # extended with more episodes: the folder says so
            _write_atomic(out / CONFIG_FILE, json.dumps({**record, "config": config.to_json()}, indent=2) + "\n")
        if (out / TABLE_FILE).is_file():
            learner, meta = load_run_table(out, config)
            start = int(meta["episodes_done"])
            rows = read_metrics(out)[:start]
            if len(rows) < start:
                raise RunError(f"{out / METRICS_FILE} has {len(rows)} rows, the checkpoint {start} episodes")
    else:
        check_new_run_dir(out)
        out.mkdir(parents=True, exist_ok=True)
        record = {"config": config.to_json(), "run_name": out.name, "version": selfrescue_mj.__version__}
        _write_atomic(out / CONFIG_FILE, json.dumps(record, indent=2) + "\n")
    if start == 0:
        learner = QLearner(env.observation_space.n, env.action_space.n, config.learning(), np.random.default_rng(config.seed))

    def checkpoint(done: int) -> None:
        _write_atomic(out / METRICS_FILE, _metrics_text(rows))
        learner.save(out / TABLE_FILE, {**config.table_metadata(), "episodes_done": done})

    stop = {"requested": False}

    def request_stop(signum, frame):
        if stop["requested"]:  # a second Ctrl-C: leave now, the last checkpoint stands
            raise KeyboardInterrupt
        stop["requested"] = True
        print("\nstopping after this episode (Ctrl-C again to abandon it)", file=sys.stderr)

    # Signal handlers can only be set from the main thread; elsewhere Ctrl-C is the caller's business.
    in_main_thread = threading.current_thread() is threading.main_thread()
    previous_handler = signal.signal(signal.SIGINT, request_stop) if in_main_thread else None
    wall_offset = rows[-1]["wall_seconds"] if rows else 0.0
    t0 = time.perf_counter()
    recent: list[int] = [row["escaped"] for row in rows[-ESCAPE_RATE_WINDOW:]]
    bar = _progress_bar(config.episodes, start, enabled=progress)
    episode = start
    try:
        for episode in range(start, config.episodes):
            recorder = TrajectoryRecorder() if observer is not None and observer.wants_trajectory(episode) else None
            result = run_episode(env, learner, learn=True, seed=episode_seed(config.seed, episode), recorder=recorder)
            rows.append(
                {
                    "episode": episode,
                    "steps": result.steps,
                    "escaped": int(result.escaped),
                    "return": result.ret,
                    "epsilon": config.epsilon,
                    "wall_seconds": round(wall_offset + time.perf_counter() - t0, 4),
                }
            )
            if observer is not None:
                observer.on_episode(episode, result, recorder, learner)
            recent = (recent + [int(result.escaped)])[-ESCAPE_RATE_WINDOW:]
            bar.update(1)
            bar.set_postfix(escape_rate=f"{np.mean(recent):.2f}", steps=result.steps, refresh=False)
            done = episode + 1
            if done % config.checkpoint_every == 0 or done == config.episodes or stop["requested"]:
                checkpoint(done)
            if stop["requested"]:
                break
    finally:
        if in_main_thread:
            signal.signal(signal.SIGINT, previous_handler)
        bar.close()
        env.close()
        if observer is not None:
            observer.close()
    return TrainResult(out, len(rows), stop["requested"] and len(rows) < config.episodes, rows)


def _progress_bar(total: int, initial: int, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, unit="ep", file=sys.stderr, disable=not enabled, dynamic_ncols=True)


def resume_config(run_dir: str | os.PathLike, episodes: int | None = None) -> TrainConfig:
    """The config to continue a run with, optionally extended to ``episodes`` trials."""
    config = load_run_config(run_dir)
    return config if episodes is None else replace(config, episodes=episodes)
