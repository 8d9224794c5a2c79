"""The paper's reward functions, computed on paper-unit transitions, shared by every env.

A reward takes one transition in paper units, ``(x, v, u, x_next, v_next)`` with u in
{-1, 0, +1}, and returns ``(reward, terms)``, where ``terms`` maps ``"reward_<term>"`` to each
term's value and the terms sum to the reward (Gymnasium's MuJoCo convention, so ``info`` can
carry them).
"""

from __future__ import annotations

from collections.abc import Callable

from selfrescue_mj.terrain import GRAVITY, X_BOTTOM, X_GOAL, height

Reward = Callable[[float, float, int, float, float], tuple[float, dict[str, float]]]


def standard(x: float, v: float, u: int, x_next: float, v_next: float) -> tuple[float, dict[str, float]]:
    """Equation (3): -1 per step while x < 0.5, 0 on the step that reaches the goal."""
    r = 0.0 if x_next >= X_GOAL else -1.0
    return r, {"reward_time": r}


def heuristic(x: float, v: float, u: int, x_next: float, v_next: float) -> tuple[float, dict[str, float]]:
    """Equation (4), in the reading PAPER.md gives for the lost inequality signs.

    +2 when the push goes along the displacement, ``(x_next - x) * u > 0``, and the velocity
    before the step is v >= 0 (moving toward the goal side); +1 for the same with v < 0; -1
    otherwise. Coasting (u = 0) makes the product 0, so it is "otherwise": -1. So is a step
    that does not move, such as one pinned against the wall.
    """
    if (x_next - x) * u > 0.0:
        r = 2.0 if v >= 0.0 else 1.0
    else:
        r = -1.0
    return r, {"reward_heuristic": r}


def mechanical_energy(x: float, v: float) -> float:
    """The car's energy per unit mass in paper units: v^2/2 + GRAVITY * height(x)."""
    return 0.5 * v * v + GRAVITY * height(x)


ENERGY_SCALE = 300.0
"""Weight of the energy shaping, in steps of the standard reward per rim-to-bottom energy gap.
Swept over 10, 30, 100, 300, 1000 and 3000 (10 seeds x 300 trials on PaperMountainCar-v0,
bins 20): 300 gave the fastest greedy escapes; README "Beyond the paper" has the figures."""
_ENERGY_GAP = mechanical_energy(X_GOAL, 0.0) - mechanical_energy(X_BOTTOM, 0.0)


def energy(x: float, v: float, u: int, x_next: float, v_next: float) -> tuple[float, dict[str, float]]:
    """Beyond the paper: the standard reward plus the gain in mechanical energy.

    ``ENERGY_SCALE * (E(s') - E(s)) / gap`` with E = v^2/2 + GRAVITY * height(x), the shaping
    ``Phi(s') - Phi(s)`` of Ng, Harada and Russell (1999) with the potential Phi proportional to
    E. Over a trial it telescopes to Phi(end) - Phi(start), so it cannot pay for loops; unlike
    equation (4) it does not favour one action rule, so it leaves room for faster policies. (It
    is exactly potential-based for gamma = 1; the learner's gamma = 0.95 tilts it slightly
    toward gaining energy early.)
    """
    time_term, _ = standard(x, v, u, x_next, v_next)
    shaping = ENERGY_SCALE * (mechanical_energy(x_next, v_next) - mechanical_energy(x, v)) / _ENERGY_GAP
    return time_term + shaping, {"reward_time": time_term, "reward_energy": shaping}


PROGRESS_SCALE = 30.0
"""Weight of the progress term of ``energy_progress``, in steps of the standard reward per paper
unit of x. Swept over 10, 30, 100 and 300 on seeds 0-19 (300 trials on PaperMountainCar-v0,
bins 20): 10 to 100 gave median greedy escapes of 115 to 116.5 steps, 300 gave 188 (3 of 20
greedy policies never escaped).
30 was then measured on the held-out seeds 100-139; README "Beyond the paper" has the figures."""


def energy_progress(x: float, v: float, u: int, x_next: float, v_next: float) -> tuple[float, dict[str, float]]:
    """Beyond the paper: ``energy`` plus ``PROGRESS_SCALE * (x_next - x)``.

    The shaping of the potential ``Phi = ENERGY_SCALE * E / gap + PROGRESS_SCALE * x``: it still
    telescopes, so it cannot pay for loops. Energy alone is symmetric at the bottom, so the
    first push's direction, which decides about 30 steps of the escape but only pays off some 100
    steps later (0.95^100 = 0.006), is left to chance; the heuristic settles it by paying +2 for
    v >= 0 against +1 for v < 0. A potential that rises toward the goal settles it the same way.
    """
    reward, terms = energy(x, v, u, x_next, v_next)
    progress = PROGRESS_SCALE * (x_next - x)
    return reward + progress, {**terms, "reward_progress": progress}


REWARDS: dict[str, Reward] = {"standard": standard, "heuristic": heuristic, "energy": energy, "energy_progress": energy_progress}
"""Every reward an env accepts as ``reward=``, by name."""


def get_reward(name: str) -> Reward:
    """The reward called ``name``; an unknown name raises ValueError listing the valid ones."""
    try:
        return REWARDS[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown reward {name!r}; choose one of: {', '.join(REWARDS)}") from None
