"""Benchmarks, as ratios measured in one run: env step rates, training throughput, physics bound, logging cost.

Each figure is the median of several interleaved repeats, so a burst of load on this shared
machine hits both sides of a ratio alike, and is timed in this process's CPU time
(``time.process_time``), which other processes' load disturbs far less than wall time. Nothing here is asserted: tests check behaviour, this
script reports speed.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import selfrescue_mj  # noqa: F401  (registers the envs)
from selfrescue_mj.config import TrainConfig
from selfrescue_mj.envs import PAPER_ENV_ID as PAPER
from selfrescue_mj.envs import ROVER_ENV_ID as ROVER
from selfrescue_mj.training import train

SUMMARY = "speed ratios measured in one run: envs, training, the physics bound, logging"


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


def training_steps_per_second(config: TrainConfig) -> float:
    """Learning steps per second of a whole ``train()`` run (files written to a temporary folder)."""
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.process_time()
        result = train(config, Path(tmp) / "run", progress=False)
        elapsed = time.process_time() - t0
    return sum(row["steps"] for row in result.rows) / elapsed


def training_wall_seconds(config: TrainConfig, rerun_every: int | None) -> float:
    """Wall time of a whole ``train()`` run, logging to Rerun every k-th episode or not at all.

    Wall time, not CPU time: the logger hands episodes to a writer process, whose work is the
    cost a user waits for only when it holds training up. The logger is built inside the timing
    (it starts that process) and ``train`` closes it, which waits for the last episode to land.
    """
    from selfrescue_mj.rerun_log.logger import TrainingLogger  # imported outside the timing

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        observer = TrainingLogger(Path(tmp) / "train.rrd", config, every=rerun_every) if rerun_every else None
        train(config, Path(tmp) / "run", progress=False, observer=observer)
        return time.perf_counter() - t0


def median_of(repeats: int, *functions):
    """Run the functions interleaved ``repeats`` times; the median result of each."""
    results = [[] for _ in functions]
    for _ in range(repeats):
        for i, f in enumerate(functions):
            results[i].append(f())
    return [statistics.median(r) for r in results]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--repeats", type=int, default=5, help="interleaved repeats of each measurement (medians reported)")
    p.add_argument("--steps", type=int, default=50_000, help="paper env steps per repeat")
    p.add_argument("--rover-steps", type=int, default=3_000, help="rover decisions per repeat")
    p.add_argument("--skip-rover", action="store_true", help="skip the rover's figures")
    p.add_argument("--skip-rerun", action="store_true", help="skip the Rerun logging cost")
    p.add_argument("--rerun-every", type=int, default=10, help="k of the logged runs")
    p.add_argument("--json", type=Path, default=None, help="also write the figures here")


def run(args: argparse.Namespace) -> int:
    report = {}

    ours, theirs = median_of(
        args.repeats,
        lambda: env_steps_per_second(PAPER, args.steps),
        lambda: env_steps_per_second("MountainCar-v0", args.steps),
    )
    report["paper_env_steps_per_s"] = ours
    report["gymnasium_mountain_car_steps_per_s"] = theirs
    report["paper_over_gymnasium"] = ours / theirs
    paper_training = TrainConfig(env_id=PAPER, reward="heuristic", episodes=200, seed=0)
    (report["paper_training_steps_per_s"],) = median_of(args.repeats, lambda: training_steps_per_second(paper_training))

    if not args.skip_rover:
        substeps = rover_substeps()
        env_rate, bound = median_of(
            args.repeats,
            lambda: env_steps_per_second(ROVER, args.rover_steps),
            lambda: physics_decisions_per_second(args.rover_steps),
        )
        report["rover_env_decisions_per_s"] = env_rate
        report["rover_physics_bound_decisions_per_s"] = bound
        report["rover_substeps_per_decision"] = substeps
        report["rover_env_over_physics_bound"] = env_rate / bound
        rover_training = TrainConfig(env_id=ROVER, reward="heuristic", episodes=20, seed=0)
        (report["rover_training_steps_per_s"],) = median_of(
            max(1, args.repeats // 2), lambda: training_steps_per_second(rover_training)
        )

    if not args.skip_rerun:
        import selfrescue_mj.rerun_log.writer  # noqa: F401  (Rerun's import is a one-off, not a per-run cost)

        runs = [("paper", TrainConfig(env_id=PAPER, reward="heuristic", episodes=1000, seed=0))]
        if not args.skip_rover:
            runs.append(("rover", TrainConfig(env_id=ROVER, reward="heuristic", episodes=100, seed=0)))
        for name, config in runs:
            plain, logged = median_of(
                args.repeats,
                lambda config=config: training_wall_seconds(config, None),
                lambda config=config: training_wall_seconds(config, args.rerun_every),
            )
            report[f"{name}_training_wall_s"] = plain
            report[f"{name}_training_wall_s_with_rerun_every_{args.rerun_every}"] = logged
            report[f"{name}_rerun_slowdown"] = logged / plain - 1.0

    width = max(map(len, report))
    for key, value in report.items():
        print(f"{key:<{width}}  {value:,.3f}" if isinstance(value, float) else f"{key:<{width}}  {value}")
    if args.json is not None:
        args.json.write_text(json.dumps(report, indent=2) + "\n")
    return 0
