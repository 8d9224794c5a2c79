"""The paper's reward functions, computed on paper-unit transitions, shared by every env.

A reward is a sum of named terms. Each term is a function of one transition in paper units,
``(x, v, u, x_next, v_next)`` with u in {-1, 0, +1}, returning a float; calling a ``Reward``
returns ``(reward, terms)``, where ``terms`` maps ``"reward_<term>"`` to each term's value
(Gymnasium's MuJoCo convention, so ``info`` can carry them) and the terms sum to the reward.
The terms use floats and ``math`` only, so the compiled kernel (selfrescue_mj.training.compiled) compiles
these same functions.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from selfrescue_mj.core.terrain import GRAVITY, X_BOTTOM, X_GOAL, height

Term = Callable[[float, float, int, float, float], float]


def time_term(x: float, v: float, u: int, x_next: float, v_next: float) -> float:
    """Equation (3): -1 per step while x < 0.5, 0 on the step that reaches the goal."""
    return 0.0 if x_next >= X_GOAL else -1.0


def heuristic_term(x: float, v: float, u: int, x_next: float, v_next: float) -> float:
    """Equation (4) with the lost signs read as strict, ``> 0`` (``heuristic_geq_term`` reads ">= 0").

    +2 when the push goes along the displacement, ``(x_next - x) * u > 0``, and the velocity
    before the step is v >= 0 (moving toward the goal side); +1 for the same with v < 0; -1
    otherwise. Coasting (u = 0) makes the product 0, so it is "otherwise": -1. So is a step
    that does not move, such as one pinned against the wall.
    """
    if (x_next - x) * u > 0.0:
        return 2.0 if v >= 0.0 else 1.0
    return -1.0


def heuristic_geq_term(x: float, v: float, u: int, x_next: float, v_next: float) -> float:
    """Equation (4) in its other reading (PAPER.md): the lost signs as ">=", ``(x_next - x) * u >= 0``.

    The same as ``heuristic_term`` except where the product is 0: coasting (u = 0) and a push
    that does not move the car (pinned against the wall) count as along the motion, +2 or +1 by
    the sign of v, not -1.
    """
    if (x_next - x) * u >= 0.0:
        return 2.0 if v >= 0.0 else 1.0
    return -1.0


def mechanical_energy(x: float, v: float) -> float:
    """The car's energy per unit mass in paper units: v^2/2 + GRAVITY * height(x)."""
    return 0.5 * v * v + GRAVITY * height(x)


ENERGY_SCALE = 300.0
"""Weight of the energy shaping, in steps of the standard reward per rim-to-bottom energy gap.
Swept over 10, 30, 100, 300, 1000 and 3000 (10 seeds x 300 trials on PaperMountainCar-v0,
bins 20): 300 gave the fastest greedy escapes; README "Beyond the paper" has the figures."""
ENERGY_GAP = mechanical_energy(X_GOAL, 0.0) - mechanical_energy(X_BOTTOM, 0.0)
"""Mechanical energy of the car at rest on the goal line over that at rest at the bottom."""


def energy_term(x: float, v: float, u: int, x_next: float, v_next: float) -> float:
    """Beyond the paper: the gain in mechanical energy, ``ENERGY_SCALE * (E(s') - E(s)) / gap``.

    The shaping ``Phi(s') - Phi(s)`` of Ng, Harada and Russell (1999) with the potential Phi
    proportional to E. Over a trial it telescopes to Phi(end) - Phi(start), so it cannot pay for
    loops; unlike equation (4) it does not favour one action rule, so it leaves room for faster
    policies. (It is exactly potential-based for gamma = 1; the learner's gamma = 0.95 tilts it
    slightly toward gaining energy early.)
    """
    return ENERGY_SCALE * (mechanical_energy(x_next, v_next) - mechanical_energy(x, v)) / ENERGY_GAP


TUNED_ON_PAPER_SEEDS = ("energy", "energy_progress")
"""The rewards whose weights (ENERGY_SCALE, PROGRESS_SCALE) were chosen by sweeps on the paper
model's tuning seeds (``experiments.near_optimal.TUNING_SEEDS``): a run of one on those seeds is
not held out from its own tuning."""

PROGRESS_SCALE = 30.0
"""Weight of the progress term of ``energy_progress``, in steps of the standard reward per paper
unit of x: chosen from a sweep on the tuning seeds 0-19 (docs/NOTES.md)."""


def progress_term(x: float, v: float, u: int, x_next: float, v_next: float) -> float:
    """Beyond the paper: ``PROGRESS_SCALE * (x_next - x)``, progress toward the goal.

    With the energy term it is the shaping of the potential ``Phi = ENERGY_SCALE * E / gap +
    PROGRESS_SCALE * x``: it still telescopes, so it cannot pay for loops. Energy alone is
    symmetric at the bottom, so the first push's direction, which decides about 30 steps of the
    escape but only pays off some 100 steps later (0.95^100 = 0.006), is left to chance; the
    heuristic settles it by paying +2 for v >= 0 against +1 for v < 0. A potential that rises
    toward the goal settles it the same way.
    """
    return PROGRESS_SCALE * (x_next - x)


@dataclass(frozen=True)
class Reward:
    """A named sum of terms; calling it on a transition gives ``(reward, {"reward_<term>": value})``."""

    name: str
    terms: tuple[tuple[str, Term], ...]
    """(term name, term function), in the order they are summed."""

    def __call__(self, x: float, v: float, u: int, x_next: float, v_next: float) -> tuple[float, dict[str, float]]:
        values = {}
        total = 0.0
        for key, term in self.terms:
            value = term(x, v, u, x_next, v_next)
            values[f"reward_{key}"] = value
            total += value
        return total, values


REWARDS: dict[str, Reward] = {
    reward.name: reward
    for reward in (
        Reward("standard", (("time", time_term),)),
        Reward("heuristic", (("heuristic", heuristic_term),)),
        Reward("energy", (("time", time_term), ("energy", energy_term))),
        Reward("energy_progress", (("time", time_term), ("energy", energy_term), ("progress", progress_term))),
        Reward("heuristic_geq", (("heuristic_geq", heuristic_geq_term),)),
    )
}
"""Every reward an env accepts as ``reward=``, by name: equation (3) ``standard``, equation (4)
``heuristic`` (its lost signs read as strict "> 0"), ``heuristic_geq`` (the same read as ">= 0";
last, so the compiled kernel's numbers of the others do not move), and beyond the paper ``energy``
(the standard reward plus the energy shaping) and ``energy_progress`` (that plus progress toward
the goal)."""


def get_reward(name: str) -> Reward:
    """The reward called ``name``; an unknown name raises ValueError listing the valid ones."""
    try:
        return REWARDS[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown reward {name!r}; choose one of: {', '.join(REWARDS)}") from None
