"""A second, independent search for the fastest bang-bang escape: cross-entropy over switching times from random restarts, to check the local search's upper bound."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from selfrescue_mj.core.terrain import X_GOAL
from selfrescue_mj.training.optimal import PUSH_LEFT, PUSH_RIGHT, BangBang, escape_decisions, rocking


@dataclass(frozen=True)
class Budget:
    """How much the cross-entropy search may try, per start."""

    switches: tuple[int, ...] = (1, 2, 3)
    """Numbers of reversals tried, each with either first push."""
    restarts: int = 2
    """Independent runs per (first push, reversals), each from a random mean."""
    iterations: int = 8
    samples: int = 30
    elite: float = 0.2
    """The fraction of samples the next distribution is fitted to."""


QUICK = Budget(switches=(1, 2), restarts=1, iterations=3, samples=8)
ROVER = Budget(switches=(1, 2), restarts=1, iterations=6, samples=20)
"""The rover's budget: a decision there costs a hundred times one of equation (1)."""
QUICK_ROVER = Budget(switches=(2,), restarts=1, iterations=2, samples=3)
"""The rover's budget under ``quick`` (reproduce --quick, from the bottom only): twelve controls,
each up to 1,000 rover decisions when it fails, where QUICK's 96 per start took minutes."""
STARTS = (0, 2, 11, 20)
"""Indices into optimal.REFERENCE_STARTS: the bottom and three starts at rest across Gymnasium's
range, each with its reference time in minimum_times.json."""


def _cost(env, control: BangBang, start: tuple[float, float], cap: int) -> float:
    """Decisions to escape; a failure costs more than any escape, less the higher it got (a slope for the search)."""
    base = env.unwrapped
    base.reset(options={"x": start[0], "v": start[1]})
    highest = start[0]
    for t, action in enumerate(control.actions(cap)):
        _, terminated, info = base.advance(action)
        highest = max(highest, base.paper_state()[0])
        if terminated:
            if info["rescued"]:
                return float(t + 1)
            break
    return cap + 1.0 + (X_GOAL - highest) * cap


def cross_entropy(env, start: tuple[float, float], horizon: int, budget: Budget, rng: np.random.Generator,
                  cap: int = 1000) -> tuple[BangBang | None, int | None]:
    """The fastest escape the cross-entropy search finds over switching times in [1, ``horizon``):
    the control and its decisions (None, None if no sample escaped)."""
    best, best_steps = None, None
    for first in (PUSH_RIGHT, PUSH_LEFT):
        for k in budget.switches:
            for _ in range(budget.restarts):
                mean = np.sort(rng.uniform(1, horizon, k))
                std = np.full(k, horizon / 4)
                for _ in range(budget.iterations):
                    times = np.sort(np.clip(np.rint(rng.normal(mean, std, (budget.samples, k))), 1, horizon - 1), axis=1)
                    controls = [BangBang(first, tuple(sorted(set(int(t) for t in row)))) for row in times]
                    costs = np.array([_cost(env, c, start, cap) for c in controls])
                    for control, value in zip(controls, costs, strict=True):
                        if value <= cap and (best_steps is None or value < best_steps):
                            best, best_steps = control, int(value)
                    elite = times[np.argsort(costs, kind="stable")[: max(2, int(budget.elite * budget.samples))]]
                    mean, std = elite.mean(axis=0), elite.std(axis=0) + 0.5  # a floor: a collapsed std stops searching
    return best, best_steps


def check(env_id: str, budget: Budget, seed: int = 0, starts=STARTS) -> list[dict[str, Any]]:
    """Per reference start (at rest): rocking's decisions, the reference search's
    (minimum_times.json: breadth-first on equation (1), the local switching-time search on the
    rover) and the cross-entropy search's, its control replayed through a fresh reset."""
    from selfrescue_mj.training.config import TrainConfig
    from selfrescue_mj.training.optimal import reference_times

    reference = reference_times(env_id)
    if reference is None:
        raise ValueError(f"minimum_times.json has no entry for {env_id}: run selfrescue-mj min-time --reference --env all")
    env = TrainConfig(env_id=env_id).make_env()
    rng = np.random.default_rng(seed)
    out = []
    try:
        for i in starts:
            start = (float(reference["starts"][i]), 0.0)
            _, rocking_steps = rocking(env, start, 1000)
            found, found_steps = cross_entropy(env, start, rocking_steps or 1000, budget, rng)
            if found is not None and escape_decisions(env, found.actions(found_steps), start) != found_steps:
                raise RuntimeError(f"the escape found from {start} does not replay")
            out.append({"x0": start[0], "rocking": rocking_steps, "reference": int(reference["decisions"][i]),
                        "reference_how": reference["how"], "cross_entropy": found_steps,
                        "first": None if found is None else "right" if found.first == PUSH_RIGHT else "left",
                        "switches": None if found is None else list(found.switches)})
    finally:
        env.close()
    return out
