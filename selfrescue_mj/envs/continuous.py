"""What the continuous-throttle twins of both envs share: the action u in [-1, 1], its check, and Gymnasium's continuous reward."""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces

from selfrescue_mj.core import rewards
from selfrescue_mj.core.terrain import X_GOAL

U_LOW, U_HIGH = -1.0, 1.0
"""The throttle's range: -1 full push left, +1 full push right, as the discrete actions 0 and 2."""
CONTROL_COST = 0.1
"""Gymnasium's MountainCarContinuous-v0: the reward charges CONTROL_COST * u^2 per step."""
GOAL_BONUS = 100.0
"""Gymnasium's MountainCarContinuous-v0: the reward on the step that reaches the goal."""
DEFAULT_REWARD = "continuous"
"""The continuous envs' reward when none is named: Gymnasium's, which the RL Zoo's continuous
hyperparameters were tuned on (the discrete twins default to the paper's standard reward)."""


def action_space() -> spaces.Box:
    """``Box(-1, 1, (1,), float32)``: Gymnasium's MountainCarContinuous action space."""
    return spaces.Box(U_LOW, U_HIGH, shape=(1,), dtype=np.float32)


def throttle(action) -> float:
    """The throttle u of a continuous ``action``: an array (or sequence) of one floating-point
    number, or that number itself, clipped into [-1, 1] as Gymnasium's MountainCarContinuous
    clips it.

    ValueError naming the action when it is not one finite float: NaN or an infinity (a NaN
    throttle would turn the whole state to NaN), a bool, a string, two numbers, or an integer. An
    integer is refused because it is most likely a discrete action index (0, 1, 2), which here
    would mean u = 0 and 1, not push left and coast: a discrete policy run on a continuous env
    fails at its first step instead of driving it wrongly. The clipped u is the one the physics
    and every reward read, so a reward never charges a push that was not made.
    """
    value = action
    if isinstance(action, (np.ndarray, list, tuple)):
        array = np.asarray(action)
        if array.size != 1 or array.dtype.kind != "f":
            raise ValueError(f"action must be one float u in [-1, 1] (the throttle), got {action!r}")
        value = array.reshape(-1)[0]
    if not isinstance(value, (float, np.floating)) or not math.isfinite(value):
        hint = " (an integer, such as a discrete action 0, 1 or 2: give u as a float)" if isinstance(value, (int, np.integer)) else ""
        raise ValueError(f"action must be one finite float u in [-1, 1] (the throttle), got {action!r}{hint}")
    return min(max(float(value), U_LOW), U_HIGH)


def goal_term(x: float, v: float, u: float, x_next: float, v_next: float) -> float:
    """Gymnasium's continuous reward, its bonus: GOAL_BONUS on the step that reaches x >= 0.5."""
    return GOAL_BONUS if x_next >= X_GOAL else 0.0


def control_term(x: float, v: float, u: float, x_next: float, v_next: float) -> float:
    """Gymnasium's continuous reward, its cost: -CONTROL_COST * u^2 on every step (the clipped u)."""
    return -CONTROL_COST * u * u


CONTINUOUS_REWARD = rewards.Reward("continuous", (("goal", goal_term), ("control", control_term)))
"""Gymnasium's MountainCarContinuous-v0 reward, ``100 * [x' >= 0.5] - 0.1 u^2``, on the paper's goal."""
REWARDS: dict[str, rewards.Reward] = {**rewards.REWARDS, CONTINUOUS_REWARD.name: CONTINUOUS_REWARD}
"""Every reward a continuous env takes: the paper's and the project's (``core.rewards.REWARDS``,
computed on u as it is, see the env cards for equation (4)), and Gymnasium's ``continuous``."""


def get_reward(name: str) -> rewards.Reward:
    """The reward called ``name`` among ``REWARDS``; ValueError listing them for any other."""
    try:
        return REWARDS[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown reward {name!r}; choose one of: {', '.join(REWARDS)}") from None


class ContinuousThrottle:
    """Mixin over a discrete env: the action space ``Box(-1, 1, (1,))``, u read by ``throttle``,
    the rewards of ``REWARDS``. Everything else, the step included, is the discrete env's own, so
    u = -1, 0, +1 gives actions 0, 1, 2's transitions to the bit."""

    _throttle = staticmethod(throttle)
    _get_reward = staticmethod(get_reward)

    def __init__(self, *args, reward: str = DEFAULT_REWARD, **kwargs):
        super().__init__(*args, reward=reward, **kwargs)
        self.action_space = action_space()
