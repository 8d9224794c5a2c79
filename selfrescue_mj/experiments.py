"""Experiments over many seeds: the paper's claims measured, each run a real ``train()`` in a run folder."""

from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from selfrescue_mj.config import TrainConfig
from selfrescue_mj.evaluation import evaluate_run
from selfrescue_mj.optimal import minimum_time_escape
from selfrescue_mj.stats import bootstrap_median_ci, permutation_p_value
from selfrescue_mj.terrain import X_BOTTOM
from selfrescue_mj.training import train


def _one_seed(args: tuple[TrainConfig, Path, int]) -> dict[str, Any]:
    config, out, starts = args
    result = train(config, out, progress=False)
    report = evaluate_run(out, starts=starts, seed=config.seed)
    return {
        "seed": config.seed,
        "first_escape": result.first_escape,
        "escapes": sum(row["escaped"] for row in result.rows),
        "bottom_escaped": report["bottom_escaped"],
        "bottom_steps": report["bottom_steps"],
        "success_rate": report["success_rate"],
        "mean_steps": report["mean_steps"],
        "rocking_bottom_steps": report["rocking"]["bottom_steps"],
        "rocking_mean_steps": report["rocking"]["mean_steps"],
        "episodes": result.episodes_done,
        "wall_seconds": result.rows[-1]["wall_seconds"],
    }


def run_seeds(config: TrainConfig, seeds, out_dir: str | os.PathLike, starts: int = 100, jobs: int = 1) -> list[dict[str, Any]]:
    """Train ``config`` once per seed into ``out_dir/<reward>__seed<k>`` and evaluate each run."""
    out_dir = Path(out_dir)
    tasks = [(replace(config, seed=s), out_dir / f"{config.reward}__seed{s}", starts) for s in seeds]
    if jobs <= 1:
        return [_one_seed(t) for t in tasks]
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        return list(pool.map(_one_seed, tasks))


def summarise_first_escapes(
    by_reward: dict[str, list[dict[str, Any]]], budget: int, rng: np.random.Generator, paper_model: bool = True
) -> dict[str, Any]:
    """Median trials to the first escape per reward, with bootstrap intervals, and the greedy
    policies' escape steps from the bottom against the minimum time of equation (1) when
    ``paper_model`` (the reference exists for the paper's model only). A seed that never
    escaped counts as budget + 1 (censored: the median is a lower bound if it is that)."""
    fastest = len(minimum_time_escape(X_BOTTOM, 0.0)) if paper_model else None
    summary: dict[str, Any] = {"minimum_time_bottom_steps": fastest} if paper_model else {}
    trials = {}
    for reward, runs in by_reward.items():
        t = np.array([r["first_escape"] if r["first_escape"] is not None else budget + 1 for r in runs], dtype=float)
        trials[reward] = t
        low, high = bootstrap_median_ci(t, rng)
        summary[reward] = {
            "median_trials_to_first_escape": float(np.median(t)),
            "ci95": [low, high],
            "never_escaped": int(np.sum(t > budget)),
            "greedy_escapes_from_bottom": int(sum(r["bottom_escaped"] for r in runs)),
            "median_greedy_bottom_steps": float(np.median([r["bottom_steps"] for r in runs])),
            "median_success_rate": float(np.median([r["success_rate"] for r in runs])),
        }
        if paper_model:
            summary[reward]["median_slowdown_over_minimum_time"] = summary[reward]["median_greedy_bottom_steps"] / fastest - 1.0
    if {"heuristic", "standard"} <= set(trials):
        summary["p_heuristic_escapes_in_fewer_trials"] = permutation_p_value(trials["heuristic"], trials["standard"], rng)
    if "heuristic" in by_reward:
        baseline = [r["bottom_steps"] for r in by_reward["heuristic"]]
        for reward, runs in by_reward.items():
            if reward != "heuristic":
                steps = [r["bottom_steps"] for r in runs]
                summary[f"p_{reward}_policy_faster_than_heuristic"] = permutation_p_value(steps, baseline, rng)
    return summary
