"""On-line training of the paper's learner on any of the envs, with checkpoints, metrics and resume."""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from collections import deque
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from selfrescue_mj.core.terrain import X_BOTTOM
from selfrescue_mj.core.trajectory import TrajectoryRecorder
from selfrescue_mj.envs.actions import THROTTLE
from selfrescue_mj.learners.q_learning import QLearner
from selfrescue_mj.learners.rollout import EpisodeResult, run_episode
from selfrescue_mj.training import run_folder as runs
from selfrescue_mj.training.config import DEEP_LEARNERS, SELECT_STARTS, TrainConfig

ESCAPE_RATE_WINDOW = 50
"""Episodes over which the progress bar's live escape rate is taken."""


def episode_seed(seed: int, episode: int) -> int:
    """The reset seed of one episode: independent of the episodes before it, so a resumed run
    resets exactly as an uninterrupted one."""
    return int(np.random.SeedSequence([seed, episode]).generate_state(1)[0])


class EpisodeObserver(Protocol):
    """Watches training, e.g. to log chosen episodes to Rerun."""

    def begin(self, done: list[dict[str, Any]]) -> None:
        """Called once before the first trial with the metrics rows of the trials already done
        (a resumed run's), so that what it counts goes on from them."""

    def wants_trajectory(self, episode: int) -> bool:
        """Whether to record ``episode`` step by step (recording costs time)."""

    def on_episode(self, episode: int, result: EpisodeResult, trajectory: TrajectoryRecorder | None, learner: QLearner) -> None:
        """Called after each episode, with its recording when one was asked for."""

    def close(self) -> None:
        """Called once when training stops, normally or not."""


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
    lock: runs.RunLock | None = None,
) -> TrainResult:
    """Train, writing config.json, metrics.csv and q_table.npz to ``out_dir``.

    Checkpoints (metrics, then table, each written atomically) every ``checkpoint_every``
    episodes and at the end. With ``resume``, continues from the last checkpoint (or, if that
    cannot be read, the one before it): the table holds the generator state and every episode's
    reset seed depends only on (seed, episode), so the result equals an uninterrupted run. The
    first Ctrl-C finishes the current episode, saves and returns with ``interrupted`` set.

    The folder is held (``runs.RunLock``) for the whole run: by ``lock`` if the caller took it
    already (to make files there first), else by a lock of train's own.
    """
    out = Path(out_dir)
    if config.learner in DEEP_LEARNERS:
        from selfrescue_mj.learners.deep import check_installed

        check_installed()  # before the folder gains even a lock file
    if lock is not None:
        return _train(config, out, resume, progress, observer)
    if not resume:
        runs.check_new_run_dir(out)  # before the lock file: a refused folder gains nothing
    with runs.RunLock(out):
        return _train(config, out, resume, progress, observer)


def _train(config: TrainConfig, out: Path, resume: bool, progress: bool, observer: EpisodeObserver | None) -> TrainResult:
    if config.learner in DEEP_LEARNERS:
        return _train_deep(config, out, resume, progress, observer)
    start, rows = 0, []
    learner = None
    if resume:
        saved = runs.load_config(out)
        if saved.differences(replace(config, episodes=saved.episodes)):
            raise runs.RunError(f"{out} was started with other settings: " + "; ".join(saved.differences(config)))
        if os.path.lexists(out / runs.TABLE_FILE) or os.path.lexists(out / runs.PREVIOUS_TABLE_FILE):
            learner, meta = runs.load_table(out, config, fall_back=True)
            start = int(meta["episodes_done"])
            rows = runs.read_metrics(out)[:start]
            if len(rows) < start:
                raise runs.RunError(f"{out / runs.METRICS_FILE} has {len(rows)} rows, the checkpoint {start} episodes")
            if config.episodes < start:
                raise runs.RunError(f"{out} has {start} episodes done; {config.episodes} would shorten it (ask for more than {start})")
        if saved != config:  # extended to more episodes: the folder says so
            runs.write_config(out, config)
    else:
        runs.check_new_run_dir(out)
        runs.write_config(out, config)
    env = config.make_env()
    grid = config.grid()
    if learner is None:
        learner = new_learner(config)
    selection = Selection(config, runs.load_kept(out, config) if resume and config.select_every else None)

    def checkpoint(done: int) -> None:
        runs.write_metrics(out, rows)
        selection.save(out, learner, config)
        if done == config.episodes:
            selection.finish(learner)
        runs.save_table(out, learner, config, done)

    if observer is not None:
        observer.begin(rows)
    wall_offset = rows[-1]["wall_seconds"] if rows else 0.0
    t0 = time.perf_counter()
    recent = deque((row["escaped"] for row in rows), maxlen=ESCAPE_RATE_WINDOW)
    bar = _progress_bar(config.episodes, start, enabled=progress)
    episode = start
    with _first_ctrl_c_stops("episode (Ctrl-C again to abandon it)") as stop, _closing(bar, env, observer):
        for episode in range(start, config.episodes):
            recorder = TrajectoryRecorder() if observer is not None and observer.wants_trajectory(episode) else None
            result = trial(env, grid, learner, config, episode, recorder)
            rows.append(metrics_row(config, episode, result, wall_offset + time.perf_counter() - t0))
            if observer is not None:
                observer.on_episode(episode, result, recorder, learner)
            selection.after_trial(env, grid, learner, config, episode + 1)
            recent.append(int(result.escaped))
            if progress:
                bar.update(1)
                bar.set_postfix(escape_rate=f"{sum(recent) / len(recent):.2f}", steps=result.steps, refresh=False)
            done = episode + 1
            if done % config.checkpoint_every == 0 or done == config.episodes or stop["requested"]:
                checkpoint(done)
            if stop["requested"]:
                break
    return TrainResult(out, len(rows), stop["requested"] and len(rows) < config.episodes, rows)


@contextmanager
def _first_ctrl_c_stops(after: str) -> Iterator[dict[str, bool]]:
    """While inside: the first Ctrl-C sets ``stop["requested"]`` (and says it stops after
    ``after``), a second raises KeyboardInterrupt; the previous handler is back on leaving.
    Signal handlers can only be set from the main thread; elsewhere Ctrl-C is the caller's business."""
    stop = {"requested": False}

    def request_stop(signum, frame):
        if stop["requested"]:  # a second Ctrl-C: leave now, the last checkpoint stands
            raise KeyboardInterrupt
        stop["requested"] = True
        print(f"\nstopping after this {after}", file=sys.stderr)

    in_main_thread = threading.current_thread() is threading.main_thread()
    previous_handler = signal.signal(signal.SIGINT, request_stop) if in_main_thread else None
    try:
        yield stop
    finally:
        if in_main_thread:
            signal.signal(signal.SIGINT, previous_handler)


@contextmanager
def _closing(bar, env, observer: EpisodeObserver | None) -> Iterator[None]:
    """The progress bar, the env and the observer closed on leaving, however training ends."""
    try:
        yield
    finally:
        bar.close()
        env.close()
        if observer is not None:
            observer.close()


def _train_deep(config: TrainConfig, out: Path, resume: bool, progress: bool, observer: EpisodeObserver | None) -> TrainResult:
    """A DQN or PPO run (selfrescue_mj.learners.deep): SB3's own loop, the run folder written at its
    end (or at a Ctrl-C, with the trials done). No resume: SB3's replay buffer and optimiser
    state would have to be saved for a resumed run to equal an uninterrupted one."""
    if resume:
        raise runs.RunError(f"{out}: a {config.learner} run cannot be resumed (its replay buffer and optimiser are not saved); start it anew")
    if observer is not None:
        raise runs.RunError(f"--rerun logs the tabular learners' training; replay a {config.learner} run once it is trained")
    from selfrescue_mj.learners import deep as baselines

    runs.check_new_run_dir(out)
    runs.write_config(out, config)
    bar = _progress_bar(config.episodes, 0, enabled=progress)
    with _first_ctrl_c_stops("step (Ctrl-C again to abandon the run)") as stop:
        try:
            policy, rows, _ = baselines.learn(config, should_stop=lambda: stop["requested"], on_trial=lambda row: bar.update(1))
        except KeyboardInterrupt:  # abandoned: nothing of the run is kept, so the folder can be used again
            os.unlink(out / runs.CONFIG_FILE)
            raise
        finally:
            bar.close()
    runs.write_metrics(out, rows)
    runs.save_table(out, policy, config, len(rows))
    return TrainResult(out, len(rows), stop["requested"], rows)


def _progress_bar(total: int, initial: int, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, unit="ep", file=sys.stderr, disable=not enabled, dynamic_ncols=True)


def new_learner(config: TrainConfig):
    """A fresh learner for ``config``: Q-learning over its grid's cells, or Sarsa(lambda) over its
    tiles; the three actions; the generator of its seed."""
    rng = np.random.default_rng(config.seed)
    if config.learner == "sarsa_lambda":
        from selfrescue_mj.learners.sarsa_lambda import SarsaLambda

        return SarsaLambda(config.learning(), rng, len(THROTTLE))
    return QLearner(config.grid().n, len(THROTTLE), config.learning(), rng)


def trial(env, grid, learner: QLearner, config: TrainConfig, episode: int, recorder: TrajectoryRecorder | None = None) -> EpisodeResult:
    """Trial ``episode`` of a run: learning, from the reset that (seed, episode) decides."""
    return run_episode(env, grid, learner, max_steps=config.max_steps, learn=True, seed=episode_seed(config.seed, episode), recorder=recorder)


def metrics_row(config: TrainConfig, episode: int, result: EpisodeResult, wall_seconds: float) -> dict[str, Any]:
    """The metrics.csv row of one trial (runs.METRICS_COLUMNS)."""
    return {"episode": episode, "steps": result.steps, "escaped": int(result.escaped), "return": result.ret,
            "epsilon": config.epsilon, "wall_seconds": round(wall_seconds, 4)}


def learn(config: TrainConfig, *, until_first_escape: bool = False, probe: bool = False) -> tuple[QLearner, list[dict[str, Any]], int | None]:
    """A whole run in memory, no files: the learner it ends with, its metrics rows (the same as
    ``train`` would write) and, with ``probe``, the decisions of training before its greedy
    policy first escapes from the bottom (probed after every trial until it does; None if it
    never did). ``until_first_escape`` ends it after the trial of its first escape."""
    if config.learner in DEEP_LEARNERS:
        from selfrescue_mj.learners import deep as baselines

        return baselines.learn(config, until_first_escape=until_first_escape, probe=probe)
    env, grid = config.make_env(), config.grid()
    probe_env = config.make_env() if probe else None
    learner = new_learner(config)
    selection = Selection(config)
    rows, trained, greedy_escape = [], 0, None
    t0 = time.perf_counter()
    try:
        for episode in range(config.episodes):
            result = trial(env, grid, learner, config, episode)
            rows.append(metrics_row(config, episode, result, time.perf_counter() - t0))
            trained += result.steps
            if probe_env is not None and greedy_escape is None and greedy_attempt(probe_env, grid, learner, config).escaped:
                greedy_escape = trained
            selection.after_trial(env, grid, learner, config, episode + 1)
            if until_first_escape and result.escaped:
                break
        selection.finish(learner)
    finally:
        env.close()
        if probe_env is not None:
            probe_env.close()
    return learner, rows, greedy_escape


def greedy_attempt(env, grid, learner, config: TrainConfig, x0: float = X_BOTTOM) -> EpisodeResult:
    """``learner``'s greedy policy from ``x0`` at rest (the bottom), within the step cap. Its
    generator (ties between equal values) is left as it was, so a probe changes no training."""
    rng = getattr(learner, "rng", None)
    state = None if rng is None else rng.bit_generator.state
    try:
        return run_episode(env, grid, learner, max_steps=config.max_steps, learn=False, options={"x": x0, "v": 0.0})
    finally:
        if state is not None:
            rng.bit_generator.state = state


class Selection:
    """``select_every``'s choice of the table a run ends with.

    Constant-alpha Q-learning on the coarse grid never settles: its greedy policy from the bottom
    jumps between escapes of 105 and 130 steps from one hundred trials to the next, and the last
    table is whichever it happened to be. So every ``select_every`` trials the greedy policy makes
    one real attempt from the bottom at rest (where every trial starts), and the table of the
    fastest attempt that got out is kept, the latest of equals. With ``select_from="sides"`` it
    makes three, from the bottom and either side of it (config.SELECT_STARTS), and a table counts
    only if all three got out, by their decisions in all. Training itself goes on from the current
    table and is not changed by the attempts (``greedy_attempt``). A run none of whose rounds of
    attempts got out ends with its last table. A run killed mid-way resumes with the kept
    table of its checkpoint (runs.KEPT_TABLE_FILE), to the same end; a finished run extended to
    more trials goes on from the table it ended with, the kept one. The attempts' decisions are
    not trials and are not in metrics.csv: one (or three) per ``select_every`` trials, about 1%
    (3%) of training's at 100.
    """

    def __init__(self, config: TrainConfig, kept: tuple[QLearner, dict[str, Any]] | None = None):
        self.every = config.select_every
        self.starts = SELECT_STARTS[config.select_from]
        self.table = None if kept is None else kept[0].q
        self.steps = None if kept is None else int(kept[1]["attempt_steps"])
        self.episode = None if kept is None else int(kept[1]["episodes_done"])
        self.changed = False
        """Whether the kept table changed since the last ``save``."""

    def after_trial(self, env, grid, learner: QLearner, config: TrainConfig, done: int) -> None:
        """The attempt due after ``done`` trials, if one is."""
        if not self.every or done % self.every:
            return
        results = [greedy_attempt(env, grid, learner, config, x0) for x0 in self.starts]
        total = sum(result.steps for result in results)
        if all(result.escaped for result in results) and (self.steps is None or total <= self.steps):
            self.table, self.steps, self.episode, self.changed = learner.q, total, done, True

    def save(self, out: Path, learner: QLearner, config: TrainConfig) -> None:
        """The kept table to the run folder (for a resume), when it changed."""
        if self.changed:
            kept = QLearner(self.table.shape[0], self.table.shape[1], learner.config, learner.rng)
            kept.q = self.table
            runs.save_kept(out, kept, config, self.episode, self.steps)
            self.changed = False

    def finish(self, learner: QLearner) -> None:
        """The run is over: ``learner`` takes the kept table, if there is one."""
        if self.table is not None:
            learner.q = self.table
