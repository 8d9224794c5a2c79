"""Replays of a trained run, its greedy policy from chosen starts or its saved episodes, to a .rrd and any other Rerun sink."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from selfrescue_mj.core.terrain import START_RANGE, X_BOTTOM
from selfrescue_mj.core.trajectory import TrajectoryRecorder, load_trajectory
from selfrescue_mj.learners.rollout import describe_outcome, run_episode
from selfrescue_mj.training import run_folder as runs
from selfrescue_mj.training.config import TrainConfig
from selfrescue_mj.viz.rerun_log.layout import new_recording
from selfrescue_mj.viz.rerun_log.names import EPISODES_DIR
from selfrescue_mj.viz.rerun_log.scene import LoggedEpisode, Outcomes, Scene

REPLAY_FILE = "replay.rrd"
"""Default output, inside the run folder: replay.rrd, then replay.1.rrd, replay.2.rrd, ... (never overwritten)."""


def fresh_path(folder: Path, name: str) -> Path:
    """``folder/name``, or with .1, .2, ... before its suffix: the first that does not exist."""
    stem, suffix = name.rsplit(".", 1)
    path, n = folder / name, 0
    while os.path.lexists(path):
        n += 1
        path = folder / f"{stem}.{n}.{suffix}"
    return path


def check_output(path: Path, force: bool = False, flag: str = "--save") -> Path:
    """Check, before any work, that an output can be written at ``path``: not a folder, not an
    existing file unless ``force``, in a folder (made if missing) this process may write. ``flag``
    is the option that named it, for the message."""
    if path.is_dir():
        raise ValueError(f"{path} is a folder; give a file name")
    if os.path.lexists(path) and not force:
        raise ValueError(f"{path} exists; choose another {flag}, or pass --force to overwrite it")
    path.parent.mkdir(parents=True, exist_ok=True)  # under a file: its OSError says so
    if not os.access(path.parent, os.W_OK):
        raise PermissionError(f"cannot write in {path.parent}")
    return path


@dataclass
class Episode:
    """One episode to put in a replay: its arrays, where it sits on the timelines and its table."""

    arrays: dict[str, np.ndarray]
    episode: int
    step0: int | None = None
    """First step on the STEP timeline; None places it after the previous one."""
    q: np.ndarray | None = None
    """The Q-table to draw under it; None: the run's."""
    source: str = ""
    escaped: bool = False
    ret: float = 0.0
    failure: str | None = None
    epsilon: float = 0.0
    """Exploration when it was run: 0 for a greedy replay."""


@dataclass
class Replay:
    """A run's config and table, and the episodes of a replay (validated before anything is served)."""

    run_dir: Path
    config: TrainConfig
    q: np.ndarray | None
    """The run's table, drawn under its episodes (None for an open-loop policy, which has none)."""
    episodes: list[Episode] = field(default_factory=list)


def _check_fits(arrays: dict[str, np.ndarray], meta: dict, scene: Scene, path: Path, config: TrainConfig) -> None:
    """ValueError unless a saved episode can be drawn in this run's scene: the same env, its model's qpos, its grid."""
    saved_env = meta.get("config", {}).get("env_id") if isinstance(meta.get("config"), dict) else None
    if saved_env is not None and saved_env != config.env_id:
        raise ValueError(f"{path} is an episode of {saved_env}, but the run is of {config.env_id}")
    if not scene.is_mujoco and "qpos" in arrays:
        raise ValueError(f"{path} holds a MuJoCo episode (qpos), but {config.env_id} has no model")
    if scene.is_mujoco and "qpos" not in arrays:
        raise ValueError(f"{path} holds no qpos, but {config.env_id} is a MuJoCo env")
    if scene.is_mujoco and arrays["qpos"].shape[1] != scene.model.nq:
        raise ValueError(f"{path} has qpos of width {arrays['qpos'].shape[1]}, the run's model has nq = {scene.model.nq}")
    if "q" in arrays and arrays["q"].shape[0] != len(scene.centres[0]) * len(scene.centres[1]):
        raise ValueError(f"{path} holds a Q-table of {arrays['q'].shape[0]} cells, the run's grid has {len(scene.centres[0]) * len(scene.centres[1])}")


def npz_files(run_dir: Path, paths: list[Path]) -> list[Path]:
    """The .npz files named (a folder stands for its *.npz), or the run's episodes/ when none is."""
    named = paths or [run_dir / EPISODES_DIR]
    files = []
    for path in named:
        if path.is_dir():
            files += sorted(path.glob("*.npz"))
        elif path.is_file():
            files.append(path)
        else:
            raise FileNotFoundError(f"no such trajectory file or folder: {path}")
    if not files:
        raise ValueError(f"no saved trajectories (.npz) in {', '.join(map(str, named))}")
    return files


def plan_policy_replay(path: Path) -> Replay:
    """An open-loop policy file's action sequence, from its start, as a one-episode replay."""
    from selfrescue_mj.training.policies import OpenLoopPolicy

    policy = OpenLoopPolicy.load(path)
    config = TrainConfig(env_id=policy.env_id, env_kwargs=dict(policy.env_kwargs), max_steps=len(policy.actions))
    env = policy.make_env()
    try:
        base = env.unwrapped
        base.reset(options={"x": policy.start[0], "v": policy.start[1]})
        recorder = TrajectoryRecorder()
        recorder.begin(base)
        ret, info = 0.0, {}
        for action in policy.actions:
            reward, terminated, info = base.advance(action)
            recorder.record(base, action, reward, info)
            ret += reward
            if terminated:
                break
    finally:
        env.close()
    episode = Episode(recorder.arrays(), 0, None, None, path.name, bool(info.get("rescued")), ret, info.get("failure"))
    return Replay(path.parent, config, None, [episode])


def plan_replay(run_dir: str | os.PathLike, *, starts: int = 0, seed: int = 0, npz: list[Path] | None = None) -> Replay:
    """Load a run and run (or load) the episodes to replay.

    ``npz`` (a list, possibly empty) replays saved trajectories exactly, from their qpos; else the
    greedy policy runs from the bottom at rest, or from ``starts`` x drawn uniformly in
    START_RANGE with ``seed``. ValueError (one line) for a run or file that does not fit.
    """
    run_dir = Path(run_dir)
    config = runs.load_config(run_dir)
    learner, _ = runs.load_table(run_dir, config)
    env, grid = config.make_env(), config.grid()
    try:
        scene = Scene.for_env(env, grid)
        replay = Replay(run_dir, config, learner.table(grid))
        if npz is not None:
            for path in npz_files(run_dir, list(npz)):
                arrays, meta = load_trajectory(path)
                _check_fits(arrays, meta, scene, path, config)
                q = arrays.pop("q", None)
                replay.episodes.append(
                    Episode(arrays, int(meta.get("episode", len(replay.episodes))), meta.get("step0"), q, str(path),
                            bool(meta.get("escaped", False)), float(meta.get("return", float(arrays["reward"].sum()))),
                            epsilon=float(meta.get("epsilon", 0.0)))
                )
            return replay
        if starts < 0:
            raise ValueError(f"--starts must be at least 1, got {starts}")
        xs = [X_BOTTOM] if starts == 0 else np.random.default_rng(seed).uniform(*START_RANGE, size=starts)
        learner.rng = np.random.default_rng(seed)  # ties in unvisited cells: seeded here, as in evaluation
        for i, x0 in enumerate(xs):
            recorder = TrajectoryRecorder()
            result = run_episode(env, grid, learner, max_steps=config.max_steps, learn=False,
                                 options={"x": float(x0), "v": 0.0}, recorder=recorder)
            replay.episodes.append(Episode(recorder.arrays(), i, None, None, f"x0={float(x0):.4f}", result.escaped, result.ret, result.failure))
        return replay
    finally:
        env.close()


def record_replay(replay: Replay, path: str | os.PathLike, *extra_sinks, force: bool = False, video: bool = False) -> Path:
    """Write the replay to ``path`` (.rrd) and to ``extra_sinks``; returns the path.

    The file is written under a temporary name and moved to ``path`` once complete (its footer
    written), so a killed replay leaves no half file; an existing ``path`` is replaced only with
    ``force``. ``video`` also logs each state's frame from the side camera, rendered offscreen
    (``animation.log_camera_frames``: the rover's env only, and it needs Pillow and OpenGL)."""
    config = replay.config
    env = config.make_env()
    try:
        scene = Scene.for_env(env, config.grid())
    finally:
        env.close()
    if video and not scene.is_mujoco:
        raise ValueError(f"--video films the MuJoCo rover's model; {config.env_id} has none (its replay draws the car in the 3D view)")
    path = check_output(Path(path), force)
    if video:
        from selfrescue_mj.viz.animation import VIDEO_SIZE, SideCamera, log_camera_frames

        camera = SideCamera(scene.model, scene.scale, *VIDEO_SIZE)  # before the recording: no OpenGL, no file made
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    rec = new_recording(tmp, *extra_sinks, scale=scene.scale, video=video)
    scene.log_static(rec)
    outcomes = Outcomes()
    logged = []
    next_step = 0
    for ep in replay.episodes:
        step0 = next_step if ep.step0 is None else int(ep.step0)
        steps = len(ep.arrays["x"]) - 1
        logged.append(LoggedEpisode(ep.arrays, ep.episode, step0, replay.q if ep.q is None else ep.q))
        outcomes.add(ep.episode, step0 + steps, (step0 + steps) * scene.dt, steps, ep.escaped, ep.ret, ep.epsilon, ep.failure)
        next_step = max(next_step, step0 + steps + 1)
    scene.log_episodes(rec, logged)
    if video:
        try:
            with camera:
                log_camera_frames(rec, camera, scene, logged)
        except BaseException:  # rendering takes seconds an episode: a Ctrl-C in it leaves no temporary file
            rec.disconnect()
            if os.path.lexists(tmp):
                os.unlink(tmp)
            raise
    outcomes.send(rec)
    rec.flush()
    rec.disconnect()
    try:
        if force:
            os.replace(tmp, path)
        else:
            os.link(tmp, path)  # never over a file that appeared meanwhile
    finally:
        if os.path.lexists(tmp):
            os.unlink(tmp)
    return path


def summary(replay: Replay) -> list[str]:
    """One line per replayed episode."""
    lines = []
    for ep in replay.episodes:
        steps = len(ep.arrays["x"]) - 1
        lines.append(f"episode {ep.episode} [{ep.source}]: {describe_outcome(steps, ep.escaped, ep.failure)}")
    return lines
