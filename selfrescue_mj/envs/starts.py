"""Start states in paper units, chosen through ``reset(options=...)`` the same way by every env."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from selfrescue_mj.core.terrain import V_MAX, X_BOTTOM, X_GOAL, X_MIN


def start_state(options: Mapping[str, Any] | None, np_random: np.random.Generator) -> tuple[float, float]:
    """The paper-unit start (x, v) that ``options`` asks for.

    * ``None`` or ``{}``: the valley bottom at rest, the paper's start S.
    * ``{"x": x0, "v": v0}``: that state (``v`` defaults to 0).
    * ``{"low": lo, "high": hi}``: x uniform in [lo, hi) at rest, drawn from ``np_random``
      (Gymnasium's MountainCar convention; its own starts are ``low=-0.6, high=-0.4``).

    A start outside the paper's bounds, or options mixing both forms, raise ValueError.
    """
    options = dict(options or {})
    unknown = set(options) - {"x", "v", "low", "high"}
    if unknown:
        raise ValueError(f"unknown reset option(s) {sorted(unknown)}; use 'x' and 'v', or 'low' and 'high'")
    if ("x" in options or "v" in options) and ("low" in options or "high" in options):
        raise ValueError("reset options take either 'x'/'v' or 'low'/'high', not both")
    if "low" in options or "high" in options:
        low, high = float(options.get("low", X_BOTTOM)), float(options.get("high", X_BOTTOM))
        if not X_MIN <= low <= high < X_GOAL:
            raise ValueError(f"start range [{low}, {high}] must satisfy {X_MIN} <= low <= high < {X_GOAL}")
        x, v = float(np_random.uniform(low, high)) if high > low else low, 0.0
    else:
        x, v = float(options.get("x", X_BOTTOM)), float(options.get("v", 0.0))
    if not (X_MIN <= x < X_GOAL and -V_MAX <= v <= V_MAX):
        raise ValueError(f"start (x={x}, v={v}) lies outside {X_MIN} <= x < {X_GOAL}, |v| <= {V_MAX}")
    return x, v
