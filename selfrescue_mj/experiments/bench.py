"""The benchmarks of ``selfrescue-mj bench``: env step rates, training throughput against its references, the compiled learner, sweeps, the physics bound, logging cost."""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import gymnasium as gym
import numpy as np

import selfrescue_mj  # noqa: F401  (registers the envs)
from selfrescue_mj.envs import PAPER_ENV_ID as PAPER
from selfrescue_mj.envs import ROVER_ENV_ID as ROVER
from selfrescue_mj.training.config import TrainConfig
from selfrescue_mj.training.run import train

TARGETS = {
    "paper_train_over_reference": (3.0, "train() on the paper model, over the wrapper-and-numpy loop it replaced"),
    # Set as the kernel over train() when train() was the reference loop; train() has since got
    # faster, so the target stays on the loop it was set against and kernel_over_train is reported bare.
    "kernel_over_reference_train": (300.0, "the compiled learner's steps/s over the loop train() was when the target was set"),
    "rover_train_over_physics_bound": (0.75, "train() on the rover over the raw mj_step bound of the same decisions"),
    "fig4_paper_cold_wall_s": (10.0, "the paper-model Fig. 4, JIT compilation included (at most)"),
    "rover_sweep_parallel_efficiency": (0.85, "a rover sweep on 2 workers over 1"),
    "fig4_rover_projected_wall_s": (1800.0, "the rover Fig. 4, projected from a measured fraction (at most)"),
}
"""Each target of the experiment engine: (value, what it measures); the *_s ones are upper bounds."""


def env_steps_per_second(env_id: str, steps: int, seed: int = 0, **kwargs) -> float:
    """Steps per second through ``gymnasium.make`` (all default wrappers) under uniform random actions."""
    env = gym.make(env_id, **kwargs)
    actions = np.random.default_rng(seed).integers(0, 3, size=steps).tolist()
    env.reset(seed=seed)
    t0 = time.process_time()
    for action in actions:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    elapsed = time.process_time() - t0
    env.close()
    return steps / elapsed


def rover_substeps() -> int:
    """Physics steps per decision of the rover env."""
    return gym.make(ROVER).unwrapped.n_substeps


def physics_decisions_per_second(steps: int, seed: int = 0) -> float:
    """The raw bound: mj_step substeps per second on the rover's own model and data, divided by
    the substeps per decision; random throttle, reset when the episode would end."""
    import mujoco

    env = gym.make(ROVER).unwrapped
    env.reset(seed=seed)
    model, data = env.model, env.data
    substeps = env.n_substeps
    actuator_ctrl = np.random.default_rng(seed).choice([-1.0, 0.0, 1.0], size=steps)
    qpos0, qvel0 = data.qpos.copy(), data.qvel.copy()
    t0 = time.process_time()
    for i in range(steps):
        data.ctrl[:] = actuator_ctrl[i]
        mujoco.mj_step(model, data, nstep=substeps)
        if i % 1000 == 999:  # keep the rover in the pit, as episodes do
            data.qpos[:], data.qvel[:] = qpos0, qvel0
    elapsed = time.process_time() - t0
    env.close()
    return steps / elapsed


class _TimedPhysics:
    """Stands in for the ``mujoco`` module inside the rover env and adds up the CPU time of its
    ``mj_step`` calls: the physics of the very decisions a training run takes."""

    def __init__(self, module):
        self._module = module
        self.seconds = 0.0

    def __getattr__(self, name):
        return getattr(self._module, name)

    def mj_step(self, model, data, nstep: int = 1) -> None:
        t0 = time.process_time()
        self._module.mj_step(model, data, nstep=nstep)
        self.seconds += time.process_time() - t0


def rover_training_physics_share(config: TrainConfig) -> float:
    """The share of a rover ``train()`` run's CPU time spent in ``mj_step``: its rate over the
    rate of the same decisions' physics alone."""
    import mujoco

    from selfrescue_mj.envs import pit_escape

    timed = _TimedPhysics(mujoco)
    pit_escape.mujoco = timed
    try:
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.process_time()
            train(config, Path(tmp) / "run", progress=False)
            elapsed = time.process_time() - t0
    finally:
        pit_escape.mujoco = mujoco
    return timed.seconds / elapsed


def training_steps_per_second(config: TrainConfig) -> float:
    """Learning steps per second of a whole ``train()`` run (files written to a temporary folder)."""
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.process_time()
        result = train(config, Path(tmp) / "run", progress=False)
        elapsed = time.process_time() - t0
    return sum(row["steps"] for row in result.rows) / elapsed


class _NumpyTable:
    """The learner as train() ran it before 0.2: a numpy table, and numpy's max and flatnonzero
    on a row per step. Only a reference for the benchmark."""

    def __init__(self, n_states: int, config: TrainConfig):
        self.q = np.zeros((n_states, 3))
        self.rng = np.random.default_rng(config.seed)
        self.config = config

    def act(self, state: int) -> int:
        if self.rng.random() < self.config.epsilon:
            return int(self.rng.integers(3))
        row = self.q[state]
        best = np.flatnonzero(row == row.max())
        return int(best[0]) if best.size == 1 else int(self.rng.choice(best))

    def update(self, state, action, reward, next_state, terminated) -> None:
        target = reward if terminated else reward + self.config.gamma * self.q[next_state].max()
        self.q[state, action] = (1.0 - self.config.alpha) * self.q[state, action] + self.config.alpha * target


def reference_training_steps_per_second(config: TrainConfig) -> float:
    """Learning steps per second of the loop train() ran before 0.2: the full Gymnasium wrapper
    chain (time limit, checker, PaperState, DiscretizeObservation) and a numpy table."""
    from selfrescue_mj.envs.wrappers import GridObservation, PaperState

    env = GridObservation(PaperState(config.make_env()), bins=config.bins)
    learner = _NumpyTable(env.observation_space.n, config)
    steps = 0
    t0 = time.process_time()
    for episode in range(config.episodes):
        state, _ = env.reset(seed=episode)
        while True:
            action = learner.act(state)
            next_state, reward, terminated, truncated, _ = env.step(action)
            learner.update(state, action, reward, next_state, terminated)
            state = next_state
            steps += 1
            if terminated or truncated:
                break
    return steps / (time.process_time() - t0)


def kernel_steps_per_second(configs: list[TrainConfig], stop_at_first_escape: bool = False) -> float:
    """Learning steps per second of the compiled learner over ``configs`` (compiled beforehand)."""
    from selfrescue_mj.training import compiled as fast

    fast.train_runs(configs[:1])  # compilation (or the cache's load) is not a per-step cost
    t0 = time.process_time()
    results = fast.train_runs(configs, stop_at_first_escape=stop_at_first_escape)
    return sum(int(r.steps.sum()) for r in results) / (time.process_time() - t0)


def sweep_wall_seconds(args: list[str], env: dict[str, str] | None = None) -> float:
    """Wall seconds of ``selfrescue-mj sweep ARGS`` in a fresh process, into a fresh folder."""
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "selfrescue_mj.cli", "sweep", *args, "--out", str(Path(tmp) / "sweep"), "--quiet"]
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, env={**os.environ, **(env or {})})
        return time.perf_counter() - t0


def fig4_rover_fraction_spec(fraction: float, seed: int = 0):
    """A random ``fraction`` of the rover Fig. 4's runs, chosen with ``seed``: a sample of its mix
    of rewards, grids and parameters, to project the whole from."""
    from selfrescue_mj.experiments.sweeps.spec import load_spec

    spec = load_spec("fig4_rover")
    tasks = spec.tasks()
    chosen = np.random.default_rng(seed).choice(len(tasks), size=max(1, round(fraction * len(tasks))), replace=False)
    return [tasks[i] for i in sorted(chosen)], len(tasks)


def run_tasks(tasks, jobs: int) -> tuple[float, int]:
    """Wall seconds to run ``tasks`` on ``jobs`` local workers, and the decisions they took."""
    from selfrescue_mj.experiments.sweeps.backends import LocalBackend
    from selfrescue_mj.experiments.sweeps.engine import batches, code_version

    decisions = 0
    with LocalBackend(jobs) as backend, tempfile.TemporaryDirectory() as tmp:  # fresh workers: their start is part of the cost
        t0 = time.perf_counter()
        for outcomes in backend.run(batches(list(tasks), jobs), tmp, code_version()):
            decisions += sum(o.row["steps"] for o in outcomes)
        return time.perf_counter() - t0, decisions


def training_wall_seconds(config: TrainConfig, rerun_every: int | None) -> float:
    """Wall time of a whole ``train()`` run, logging to Rerun every k-th episode or not at all.

    Wall time, not CPU time: the logger hands episodes to a writer process, whose work is the
    cost a user waits for only when it holds training up. The logger is built inside the timing
    (it starts that process) and ``train`` closes it, which waits for the last episode to land.
    """
    from selfrescue_mj.viz.rerun_log.logger import TrainingLogger  # imported outside the timing

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        observer = TrainingLogger(Path(tmp) / "train.rrd", config, every=rerun_every) if rerun_every else None
        train(config, Path(tmp) / "run", progress=False, observer=observer)
        return time.perf_counter() - t0


def median_of(repeats: int, *functions):
    """Run the functions interleaved ``repeats`` times; the median result of each.

    Interleaved, a burst of load on a shared machine hits both sides of a ratio alike. The rates
    are timed in this process's CPU time (``time.process_time``), which other processes' load
    disturbs far less than wall time; sweeps and logging in wall time, what they cost a user."""
    results = [[] for _ in functions]
    for _ in range(repeats):
        for i, f in enumerate(functions):
            results[i].append(f())
    return [statistics.median(r) for r in results]


class _Report(dict):
    """The figures, each handed to ``log`` as a line as it is measured (a full run takes minutes), with its target."""

    WIDTH = 44

    def __init__(self, log: Callable[[str], None]):
        super().__init__()
        self._log = log

    def __setitem__(self, key: str, value) -> None:
        super().__setitem__(key, value)
        line = f"{key:<{self.WIDTH}}  {value:,.3f}" if isinstance(value, float) else f"{key:<{self.WIDTH}}  {value}"
        if key in TARGETS:
            target, what = TARGETS[key]
            upper = key.endswith("_s")
            met = value <= target if upper else value >= target
            line += f"   target {'<=' if upper else '>='} {target:g}: {'met' if met else 'MISSED'} ({what})"
        self._log(line)


def benchmark(*, repeats: int, steps: int, rover_steps: int, fig4_rover_fraction: float, skip_rover: bool, skip_rerun: bool,
              rerun_every: int, log: Callable[[str], None]) -> dict:
    """Every figure (the flags of ``selfrescue-mj bench``), each logged as a line as it is measured; all of them."""
    report = _Report(log)
    report["machine"] = f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at the start"

    ours, theirs = median_of(
        repeats,
        lambda: env_steps_per_second(PAPER, steps),
        lambda: env_steps_per_second("MountainCar-v0", steps),
    )
    report["paper_env_steps_per_s"] = ours
    report["gymnasium_mountain_car_steps_per_s"] = theirs
    report["paper_over_gymnasium"] = ours / theirs
    paper_training = TrainConfig(env_id=PAPER, reward="standard", episodes=40, seed=0)
    new, old = median_of(repeats, lambda: training_steps_per_second(paper_training),
                         lambda: reference_training_steps_per_second(paper_training))
    report["paper_training_steps_per_s"] = new
    report["paper_reference_training_steps_per_s"] = old
    report["paper_train_over_reference"] = new / old
    from selfrescue_mj.training import compiled as fast

    if fast.available():
        kernel_configs = [TrainConfig(env_id=PAPER, reward="standard", episodes=40, seed=s) for s in range(20)]
        (kernel,) = median_of(repeats, lambda: kernel_steps_per_second(kernel_configs))
        report["kernel_steps_per_s"] = kernel
        report["kernel_over_train"] = kernel / new
        report["kernel_over_reference_train"] = kernel / old
        with tempfile.TemporaryDirectory() as cache:  # a cache of its own: nothing compiled yet
            report["fig4_paper_cold_wall_s"] = sweep_wall_seconds(["--spec", "fig4_paper"], {"NUMBA_CACHE_DIR": cache})
            report["fig4_paper_warm_wall_s"] = sweep_wall_seconds(["--spec", "fig4_paper"], {"NUMBA_CACHE_DIR": cache})
    else:
        report["kernel"] = "numba is not installed: pip install 'selfrescue_mj[fast]'"

    if not skip_rover:
        substeps = rover_substeps()
        env_rate, bound = median_of(
            repeats,
            lambda: env_steps_per_second(ROVER, rover_steps),
            lambda: physics_decisions_per_second(rover_steps),
        )
        report["rover_env_decisions_per_s"] = env_rate
        report["rover_physics_bound_decisions_per_s"] = bound
        report["rover_substeps_per_decision"] = substeps
        report["rover_env_over_physics_bound"] = env_rate / bound
        rover_training = TrainConfig(env_id=ROVER, reward="heuristic", episodes=200, seed=0)  # the main job
        rover_rate, bound = median_of(max(1, repeats // 2), lambda: training_steps_per_second(rover_training),
                                      lambda: physics_decisions_per_second(rover_steps))
        report["rover_training_steps_per_s"] = rover_rate
        report["rover_train_over_random_throttle_bound"] = rover_rate / bound
        # Random throttle near the bottom is cheaper physics than rocking out (fewer solver
        # iterations): the bound of the same model on the same decisions is the time in mj_step.
        (share,) = median_of(max(1, repeats // 2), lambda: rover_training_physics_share(rover_training))
        report["rover_train_over_physics_bound"] = share
        from selfrescue_mj.experiments.sweeps.spec import SweepSpec

        # Eight runs of 1 to 5 s each: long enough that the workers' start (an interpreter, the
        # model compiled) is what it is in a real sweep, a small part of the whole.
        sample = SweepSpec(base={"env_id": ROVER, "episodes": 20}, grid=({"reward": ("standard", "heuristic")},), seeds=4).tasks()
        report["rover_sweep_load_average"] = os.getloadavg()[0]
        (one, _), (two, _) = run_tasks(sample, 1), run_tasks(sample, 2)
        report["rover_sweep_1_worker_wall_s"] = one
        report["rover_sweep_2_workers_wall_s"] = two
        report["rover_sweep_parallel_efficiency"] = one / (2 * two)
        if fig4_rover_fraction > 0:
            tasks, total = fig4_rover_fraction_spec(fig4_rover_fraction)
            wall, decisions = run_tasks(tasks, os.cpu_count() or 1)
            report["fig4_rover_runs_measured"] = f"{len(tasks)} of {total}"
            report["fig4_rover_measured_wall_s"] = wall
            report["fig4_rover_projected_wall_s"] = wall * total / len(tasks)
            report["fig4_rover_projected_decisions"] = float(decisions * total / len(tasks))
            report["fig4_rover_at_the_physics_bound_wall_s"] = decisions * total / len(tasks) / (bound * (os.cpu_count() or 1))

    if not skip_rerun:
        import selfrescue_mj.viz.rerun_log.writer  # noqa: F401  (Rerun's import is a one-off, not a per-run cost)

        runs = [("paper", TrainConfig(env_id=PAPER, reward="heuristic", episodes=1000, seed=0))]
        if not skip_rover:
            runs.append(("rover", TrainConfig(env_id=ROVER, reward="heuristic", episodes=100, seed=0)))
        for name, config in runs:
            plain, logged = median_of(
                repeats,
                lambda config=config: training_wall_seconds(config, None),
                lambda config=config: training_wall_seconds(config, rerun_every),
            )
            report[f"{name}_training_wall_s"] = plain
            report[f"{name}_training_wall_s_with_rerun_every_{rerun_every}"] = logged
            report[f"{name}_rerun_slowdown"] = logged / plain - 1.0

    return dict(report)
