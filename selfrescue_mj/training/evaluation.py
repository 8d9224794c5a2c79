"""Greedy evaluation of a trained run: from the paper's start and from spread starts."""

from __future__ import annotations

import os
from dataclasses import replace
from typing import Any

import numpy as np

from selfrescue_mj.core.terrain import START_RANGE, X_BOTTOM
from selfrescue_mj.learners.rollout import run_episode
from selfrescue_mj.training import run_folder as runs
from selfrescue_mj.training.config import TrainConfig
from selfrescue_mj.training.policies import RockingPolicy

MAX_STARTS = 100_000
"""The most evaluation starts one report may hold (as a sweep's spec allows): each is an episode of
up to max_steps, and past this a typo (1e11 starts would ask numpy for 745 GiB before the first)."""


def check_starts(starts, why: str = "") -> int:
    """ValueError, one line, unless ``starts`` is a whole number in [1, MAX_STARTS] (``why``: what
    the caller needs them for, said in the message)."""
    if isinstance(starts, bool) or not isinstance(starts, int) or not 1 <= starts <= MAX_STARTS:
        reason = f" ({why})" if why else ""
        raise ValueError(f"--starts must be a whole number in [1, {MAX_STARTS:,}]{reason}, got {starts!r}")
    return starts


def _rollouts(env, grid, policy, xs, max_steps: int) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    bottom = run_episode(env, grid, policy, max_steps=max_steps, learn=False, options={"x": X_BOTTOM, "v": 0.0})
    episodes = []
    for x0 in xs:
        result = run_episode(env, grid, policy, max_steps=max_steps, learn=False, options={"x": float(x0), "v": 0.0})
        episodes.append({"x0": float(x0), "escaped": result.escaped, "steps": result.steps, "failure": result.failure})
    # A start that did not get out counts the whole cap, also where the env ended it sooner (a flip):
    # its time to get out is unknown, never shorter than the cap.
    steps = np.array([e["steps"] if e["escaped"] else max_steps for e in episodes])
    summary = {
        "bottom_escaped": bottom.escaped,
        "bottom_steps": bottom.steps,
        "success_rate": float(np.mean([e["escaped"] for e in episodes])),
        "mean_steps": float(steps.mean()),
        "median_steps": float(np.median(steps)),
        "max_steps": max_steps,
    }
    return summary, episodes


def against_minimum_time(env, grid, policy, config: TrainConfig) -> dict[str, Any] | None:
    """The greedy ``policy`` from each of optimal.REFERENCE_STARTS against that start's minimum
    time (None where the env has no searched reference): each start's decisions over its
    minimum (a failure counts its step cap, and ``escapes`` marks which got out, so that a reader
    can censor it), their mean, and the bottom's."""
    from selfrescue_mj.training.optimal import reference_times

    reference = reference_times(config.env_id)
    if reference is None:
        return None
    ratios, escapes = [], []
    for x0, fastest in zip(reference["starts"], reference["decisions"], strict=True):
        result = run_episode(env, grid, policy, max_steps=config.max_steps, learn=False, options={"x": float(x0), "v": 0.0})
        escapes.append(bool(result.escaped))
        ratios.append((result.steps if result.escaped else config.max_steps) / fastest)
    return {"starts": len(ratios), "escaped": sum(escapes), "escapes": escapes, "ratios": ratios, "mean_ratio": float(np.mean(ratios)),
            "bottom_ratio": ratios[0], "how": reference["how"]}


def greedy_throttle(config: TrainConfig, policy) -> list[float]:
    """The throttle u in [-1, 1] the greedy ``policy`` applies at each decision from the bottom at
    rest, until it escapes or reaches the step cap: what a continuous policy's control looks like
    beside bang-bang's."""
    from selfrescue_mj.core.trajectory import TrajectoryRecorder

    env, grid, recorder = config.make_env(), config.grid(), TrajectoryRecorder()
    try:
        run_episode(env, grid, policy, max_steps=config.max_steps, learn=False, options={"x": X_BOTTOM, "v": 0.0}, recorder=recorder)
    finally:
        env.close()
    return [round(float(u), 6) for u in recorder.arrays()["u"]]


def evaluate_policy(config: TrainConfig, policy, *, starts: int = 100, seed: int = 0, start_range=START_RANGE,
                    rocking: bool = True, reference: bool = False) -> dict[str, Any]:
    """The greedy ``policy`` (a QLearner, or None for rocking alone) of ``config``'s env, grid and
    step cap, from the bottom at rest and from ``starts`` x drawn uniformly in ``start_range`` at
    rest with ``seed``; with ``rocking``, the rocking policy from the same starts for reference
    (``"rocking"``); with ``reference``, the policy against the per-start minimum times
    (``"minimum_time"``, ``against_minimum_time``; the nominal envs only). Steps of a trial that did
    not escape count as its full length (the step cap), so a failure never flatters the mean or
    median."""
    check_starts(starts)
    env, grid = config.make_env(), config.grid()
    xs = np.random.default_rng(seed).uniform(*start_range, size=starts)
    report: dict[str, Any] = {"env_id": config.env_id, "start_range": list(start_range), "seed": seed}
    try:
        if policy is not None:
            learned, episodes = _rollouts(env, grid, policy, xs, config.max_steps)
            report.update(learned)
            report["episodes"] = episodes
            if reference and not config.env_kwargs:
                report["minimum_time"] = against_minimum_time(env, grid, policy, config)
        if rocking:
            report["rocking"] = _rollouts(env, grid, RockingPolicy(env), xs, config.max_steps)[0]
    finally:
        env.close()
    return report


def sensed(config: TrainConfig, sensors: str | None) -> TrainConfig:
    """``config`` acting on the rover's onboard estimate with these sensor options (``name=value,...``,
    empty for the defaults); unchanged when ``sensors`` is None (the run's own sensing)."""
    return config if sensors is None else replace(config, sensing="onboard", sensors=sensors)


def evaluate_run(run_dir: str | os.PathLike, starts: int = 100, seed: int = 0, start_range=START_RANGE,
                 sensors: str | None = None) -> dict[str, Any]:
    """``evaluate_policy`` of a run folder's table, with the rocking reference, on the state the run
    reads (or, with ``sensors``, on the onboard estimate: ``sensed``). Ties between actions of equal
    value (cells training never reached) are broken with ``seed``, not with the generator training
    left."""
    check_starts(starts)
    config = runs.load_config(run_dir)
    learner, meta = runs.load_table(run_dir, config)
    learner.rng = np.random.default_rng(seed)
    report = evaluate_policy(sensed(config, sensors), learner, starts=starts, seed=seed, start_range=start_range, reference=True)
    return {"run_dir": str(run_dir), "episodes_trained": int(meta["episodes_done"]), "sensing": sensed(config, sensors).sensing, **report}


def evaluate_open_loop(path: str | os.PathLike) -> dict[str, Any]:
    """An open-loop policy file (``policies.OpenLoopPolicy``) replayed from its start: whether and
    in how many decisions it escapes, and in simulated seconds."""
    from selfrescue_mj.training.optimal import escape_decisions
    from selfrescue_mj.training.policies import OpenLoopPolicy

    policy = OpenLoopPolicy.load(path)
    env = policy.make_env()
    try:
        steps = escape_decisions(env, policy.actions, policy.start)
        dt = float(env.unwrapped.dt)
    finally:
        env.close()
    return {"policy": str(path), "env_id": policy.env_id, "start": list(policy.start), "actions": len(policy.actions),
            "escaped": steps is not None, "steps": steps, "seconds": None if steps is None else steps * dt, "note": policy.note}
