"""The three actions both envs share, in Gymnasium's MountainCar order, and the check that an action is one of them."""

from __future__ import annotations

import numpy as np

THROTTLE = (-1, 0, 1)
"""Throttle u for each action: 0 push left, 1 coast, 2 push right."""


def throttle(action) -> int:
    """The throttle u of ``action``; ValueError unless it is 0, 1 or 2 as a Python or numpy integer.

    Stricter than ``Discrete(3).contains``, which also takes booleans: a float, a string or a bool
    is a caller's mistake, never silently truncated to some action.
    """
    if isinstance(action, (bool, np.bool_)) or not isinstance(action, (int, np.integer)) or not 0 <= action < len(THROTTLE):
        raise ValueError(f"action must be 0, 1 or 2 (an integer: push left, coast, push right), got {action!r}")
    return THROTTLE[action]
