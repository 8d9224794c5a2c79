"""The paper's reward functions, computed on paper-unit transitions, shared by every env.

A reward takes one transition in paper units, ``(x, v, u, x_next, v_next)`` with u in
{-1, 0, +1}, and returns ``(reward, terms)``, where ``terms`` maps ``"reward_<term>"`` to each
term's value and the terms sum to the reward (Gymnasium's MuJoCo convention, so ``info`` can
carry them).
"""

from __future__ import annotations

from collections.abc import Callable

from selfrescue_mj.terrain import X_GOAL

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


REWARDS: dict[str, Reward] = {"standard": standard, "heuristic": heuristic}
"""Every reward an env accepts as ``reward=``, by name."""


def get_reward(name: str) -> Reward:
    """The reward called ``name``; an unknown name raises ValueError listing the valid ones."""
    try:
        return REWARDS[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown reward {name!r}; choose one of: {', '.join(REWARDS)}") from None
