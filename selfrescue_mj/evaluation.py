"""Greedy evaluation of a trained run: from the paper's start and from spread starts."""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from selfrescue_mj.terrain import START_RANGE, X_BOTTOM
from selfrescue_mj.training import load_run_config, load_run_table, make_env, run_episode


class RockingPolicy:
    """The hand-made reference: push along the motion, u = +1 if v >= 0 else -1 (119 steps from
    the bottom on equation (1)). Duck-types the learner's ``greedy`` so ``run_episode`` runs it."""

    def __init__(self, env):
        self._paper_state = env.unwrapped.paper_state

    def greedy(self, state) -> int:
        return 2 if self._paper_state()[1] >= 0.0 else 0


def _rollouts(env, policy, xs) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    bottom = run_episode(env, policy, learn=False, options={"x": X_BOTTOM, "v": 0.0})
    episodes = []
    for x0 in xs:
        result = run_episode(env, policy, learn=False, options={"x": float(x0), "v": 0.0})
        episodes.append({"x0": float(x0), "escaped": result.escaped, "steps": result.steps, "failure": result.failure})
    steps = np.array([e["steps"] for e in episodes])
    summary = {
        "bottom_escaped": bottom.escaped,
        "bottom_steps": bottom.steps,
        "success_rate": float(np.mean([e["escaped"] for e in episodes])),
        "mean_steps": float(steps.mean()),
        "median_steps": float(np.median(steps)),
    }
    return summary, episodes


def evaluate_run(run_dir: str | os.PathLike, starts: int = 100, seed: int = 0, start_range=START_RANGE) -> dict[str, Any]:
    """Run the run's greedy policy from the bottom at rest and from ``starts`` x drawn uniformly
    in ``start_range`` at rest, and the rocking policy from the same starts for reference
    (``"rocking"``). Steps of a trial that did not escape count as its full length (the step
    cap), so a failure never flatters the mean or median."""
    if starts < 1:
        raise ValueError(f"--starts must be at least 1, got {starts}")
    config = load_run_config(run_dir)
    learner, meta = load_run_table(run_dir, config)
    learner.rng = np.random.default_rng(seed)  # ties in unvisited cells: seeded here, not by training's state
    env = make_env(config.env_id, config.reward, config.bins, config.max_steps, **config.env_kwargs)
    xs = np.random.default_rng(seed).uniform(*start_range, size=starts)
    try:
        learned, episodes = _rollouts(env, learner, xs)
        rocking, _ = _rollouts(env, RockingPolicy(env), xs)
    finally:
        env.close()
    return {
        "run_dir": str(run_dir),
        "env_id": config.env_id,
        "episodes_trained": int(meta["episodes_done"]),
        **learned,
        "start_range": list(start_range),
        "seed": seed,
        "rocking": rocking,
        "episodes": episodes,
    }
