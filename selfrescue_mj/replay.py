"""Replays of a trained run (its greedy policy from chosen starts, or saved episodes) to .rrd and to a web viewer served on loopback."""

from __future__ import annotations

import ctypes
import importlib.util
import os
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import quote

import numpy as np
import rerun as rr

from selfrescue_mj.rerun_log import EPISODES_DIR, LoggedEpisode, Outcomes, Scene, new_recording
from selfrescue_mj.terrain import START_RANGE, X_BOTTOM
from selfrescue_mj.trajectory import TrajectoryRecorder, load_trajectory
from selfrescue_mj.training import TrainConfig, load_run_config, load_run_table, make_env, run_episode

REPLAY_FILE = "replay.rrd"
"""Default output, inside the run folder."""
LOOPBACK = "127.0.0.1"
"""The only address the served viewer listens on: a replay is for this machine, not the network."""
DEFAULT_WEB_PORT, DEFAULT_GRPC_PORT = 9090, 9876
"""Rerun's own defaults; 0 picks free ports."""
SERVER_START_TIMEOUT = 30.0
"""Seconds to wait for the viewer server to listen."""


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
    q: np.ndarray
    episodes: list[Episode] = field(default_factory=list)


def _check_fits(arrays: dict[str, np.ndarray], scene: Scene, path: Path, config: TrainConfig) -> None:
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


def plan_replay(run_dir: str | os.PathLike, *, starts: int = 0, seed: int = 0, npz: list[Path] | None = None) -> Replay:
    """Load a run and run (or load) the episodes to replay.

    ``npz`` (a list, possibly empty) replays saved trajectories exactly, from their qpos; else the
    greedy policy runs from the bottom at rest, or from ``starts`` x drawn uniformly in
    START_RANGE with ``seed``. ValueError (one line) for a run or file that does not fit.
    """
    run_dir = Path(run_dir)
    config = load_run_config(run_dir)
    learner, _ = load_run_table(run_dir, config)
    env = make_env(config.env_id, config.reward, config.bins, config.max_steps, **config.env_kwargs)
    try:
        scene = Scene.from_env(env)
        replay = Replay(run_dir, config, learner.q.copy())
        if npz is not None:
            for path in npz_files(run_dir, list(npz)):
                arrays, meta = load_trajectory(path)
                _check_fits(arrays, scene, path, config)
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
            result = run_episode(env, learner, learn=False, options={"x": float(x0), "v": 0.0}, recorder=recorder)
            replay.episodes.append(Episode(recorder.arrays(), i, None, None, f"x0={float(x0):.4f}", result.escaped, result.ret, result.failure))
        return replay
    finally:
        env.close()


def record_replay(replay: Replay, path: str | os.PathLike, *extra_sinks) -> Path:
    """Write the replay to ``path`` (.rrd) and to ``extra_sinks``; returns the path."""
    config = replay.config
    env = make_env(config.env_id, config.reward, config.bins, config.max_steps, **config.env_kwargs)
    try:
        scene = Scene.from_env(env)
    finally:
        env.close()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    rec = new_recording(path, *extra_sinks, scale=scene.scale)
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
    outcomes.send(rec)
    rec.flush()
    rec.disconnect()
    return path


# --- Serving -------------------------------------------------------------------------------------
def rerun_binary() -> Path:
    """The Rerun viewer/server executable of the installed rerun-sdk (the ``rerun`` command wraps it)."""
    override = os.environ.get("RERUN_CLI_PATH")
    if override:
        return Path(override)
    spec = importlib.util.find_spec("rerun_cli")
    if spec is None or not spec.submodule_search_locations:
        raise FileNotFoundError("rerun-sdk's rerun_cli package is missing: cannot serve a viewer")
    path = Path(next(iter(spec.submodule_search_locations))) / "rerun"
    if not path.is_file():
        raise FileNotFoundError(f"no Rerun executable at {path}")
    return path


def free_port() -> int:
    """A TCP port free on loopback right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((LOOPBACK, 0))
        return s.getsockname()[1]


def _listening(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.settimeout(0.2)
        return s.connect_ex((LOOPBACK, port)) == 0


def _die_with_parent() -> None:
    """In the server's child process: get SIGTERM when the parent dies, even by SIGKILL (Linux)."""
    try:
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # 1 = PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


class ViewerServer:
    """Rerun's web viewer and gRPC proxy, served by the Rerun executable on loopback only.

    Not Python's ``rr.serve_web_viewer``: that binds every interface. Not ``rerun --serve-web
    FILE`` either: given a file, Rerun 0.41 keeps a core busy following it. The server starts
    empty and the replay streams into it (``grpc_url``); it keeps the data for viewers that
    connect later.
    """

    def __init__(self, web_port: int = DEFAULT_WEB_PORT, grpc_port: int = DEFAULT_GRPC_PORT):
        self.web_port = web_port or free_port()
        self.grpc_port = grpc_port or free_port()
        for port in (self.web_port, self.grpc_port):
            if _listening(port):
                raise ValueError(f"port {port} on {LOOPBACK} is in use; choose another (0 picks a free one)")
        cmd = [str(rerun_binary()), "--serve-web", "--bind", LOOPBACK, "--port", str(self.grpc_port), "--web-viewer-port", str(self.web_port)]
        env = {**os.environ, "RUST_LOG": os.environ.get("RUST_LOG", "warn")}
        # stdout only carries Rerun's first-run banner; warnings and errors reach stderr.
        self.process = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, env=env, preexec_fn=_die_with_parent)
        deadline = time.monotonic() + SERVER_START_TIMEOUT
        while not (_listening(self.grpc_port) and _listening(self.web_port)):
            if self.process.poll() is not None:
                raise ValueError(f"the Rerun server exited with status {self.process.returncode} before listening")
            if time.monotonic() > deadline:
                self.stop()
                raise ValueError(f"the Rerun server did not listen on ports {self.web_port} and {self.grpc_port} within {SERVER_START_TIMEOUT:g} s")
            time.sleep(0.05)

    @property
    def pid(self) -> int:
        return self.process.pid

    @property
    def grpc_url(self) -> str:
        return f"rerun+http://{LOOPBACK}:{self.grpc_port}/proxy"

    @property
    def viewer_url(self) -> str:
        # Rerun prints "localhost" in its own link, which a browser may resolve to ::1: not bound here.
        return f"http://{LOOPBACK}:{self.web_port}/?url={quote(self.grpc_url, safe='')}"

    def sink(self) -> rr.GrpcSink:
        return rr.GrpcSink(self.grpc_url)

    def stop(self, timeout: float = 10.0) -> None:
        """Stop the server by its own process id: SIGTERM, then SIGKILL if it lingers."""
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()

    def __enter__(self) -> "ViewerServer":
        return self

    def __exit__(self, *exc) -> None:
        self.stop()


def wait_until_interrupted(server: ViewerServer) -> None:
    """Block until Ctrl-C or SIGTERM (or until the server dies)."""

    def on_term(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, on_term)
    try:
        while server.process.poll() is None:
            time.sleep(0.2)
        print(f"the Rerun server exited with status {server.process.returncode}", file=sys.stderr)
    except KeyboardInterrupt:
        # The server is being stopped now: a second Ctrl-C must not cut that short.
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        print("stopping the Rerun server", file=sys.stderr)
    else:
        signal.signal(signal.SIGTERM, previous)


NO_DISPLAY = "--spawn needs a display (DISPLAY or WAYLAND_DISPLAY is unset); use --serve on a headless machine"


def has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def spawn_native_viewer(path: Path) -> subprocess.Popen:
    """Open ``path`` in the native viewer, detached; it needs a display."""
    if not has_display():
        raise ValueError(NO_DISPLAY)
    return subprocess.Popen([str(rerun_binary()), str(path)], stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, start_new_session=True)


def summary(replay: Replay) -> list[str]:
    """One line per replayed episode."""
    lines = []
    for ep in replay.episodes:
        steps = len(ep.arrays["x"]) - 1
        what = f"escaped in {steps} steps" if ep.escaped else f"no escape in {steps} steps" + (f" ({ep.failure})" if ep.failure else "")
        lines.append(f"episode {ep.episode} [{ep.source}]: {what}")
    return lines
