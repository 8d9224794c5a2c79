"""Equation (1), the paper's mountain car, written once: a step on floats and its array form."""

from __future__ import annotations

import numpy as np

from selfrescue_mj.core.terrain import FORCE, GRAVITY, V_MAX, X_GOAL, X_MIN, slope, slope_array


def paper_step(x: float, v: float, u: float, force: float = FORCE, gravity: float = GRAVITY) -> tuple[float, float]:
    """One step of equation (1) with Sutton & Barto's bounds: (x, v) and throttle u in {-1, 0, +1}
    to (x', v'). The left bound is an inelastic wall (v' = 0 there); the right bound is the goal.

    The expression and its operation order are Gymnasium's MountainCar-v0, so the two agree to
    the last bit inside the bounds (tests/test_paper_env.py checks it). Plain ``min``/``max``:
    ``np.clip`` costs more than the rest of the step on floats. Only floats and ``math``, so the
    compiled kernel (selfrescue_mj.training.compiled) compiles this same function. ``force`` and ``gravity``
    are the paper's 0.001 and 0.0025 unless PaperMountainCar's options change them.
    """
    v_next = v + (u * force + slope(x) * (-gravity))
    v_next = min(max(v_next, -V_MAX), V_MAX)
    x_next = min(max(x + v_next, X_MIN), X_GOAL)
    if x_next == X_MIN:
        v_next = 0.0
    return x_next, v_next


def paper_step_array(x: np.ndarray, v: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``paper_step`` on arrays of states and throttles, element by element."""
    v = np.clip(v + (u * FORCE + slope_array(x) * (-GRAVITY)), -V_MAX, V_MAX)
    x = np.clip(x + v, X_MIN, X_GOAL)
    return x, np.where(x == X_MIN, 0.0, v)
