"""Start states in paper units, chosen through ``reset(options=...)`` the same way by every env."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from selfrescue_mj.core.terrain import V_MAX, X_BOTTOM, X_GOAL, X_MIN
from selfrescue_mj.envs.randomize import finite_number

DEFAULTS = {"x": X_BOTTOM, "v": 0.0, "low": X_BOTTOM, "high": X_BOTTOM}
"""Each reset option's value when it is not given."""


def start_state(options: Mapping[str, Any] | None, np_random: np.random.Generator) -> tuple[float, float]:
    """The paper-unit start (x, v) that ``options`` asks for.

    * ``None`` or ``{}``: the valley bottom at rest, the paper's start S.
    * ``{"x": x0, "v": v0}``: that state (``v`` defaults to 0).
    * ``{"low": lo, "high": hi}``: x uniform in [lo, hi) at rest, drawn from ``np_random``
      (Gymnasium's MountainCar convention; its own starts are ``low=-0.6, high=-0.4``).

    Each value is a finite real number: a Python or numpy int or float, or a 0-d array of one
    (``randomize.real_number``); anything else (a string, a bool, None, a 1-element array, NaN),
    a start outside the paper's bounds, or options mixing both forms, raise ValueError.
    """
    if options is not None and not isinstance(options, Mapping):
        raise ValueError(f"reset options must be a mapping such as {{'x': -0.5, 'v': 0.0}}, got {options!r}")
    options = dict(options or {})
    unknown = set(options) - {"x", "v", "low", "high"}
    if unknown:
        raise ValueError(f"unknown reset option(s) {sorted(unknown)}; use 'x' and 'v', or 'low' and 'high'")
    if ("x" in options or "v" in options) and ("low" in options or "high" in options):
        raise ValueError("reset options take either 'x'/'v' or 'low'/'high', not both")
    if "low" in options or "high" in options:
        low, high = _value(options, "low"), _value(options, "high")
        if not X_MIN <= low <= high < X_GOAL:
            raise ValueError(f"start range [{low}, {high}] must satisfy {X_MIN} <= low <= high < {X_GOAL}")
        x, v = float(np_random.uniform(low, high)) if high > low else low, 0.0
    else:
        x, v = _value(options, "x"), _value(options, "v")
    if not (X_MIN <= x < X_GOAL and -V_MAX <= v <= V_MAX):
        raise ValueError(f"start (x={x}, v={v}) lies outside {X_MIN} <= x < {X_GOAL}, |v| <= {V_MAX}")
    return x, v


def _value(options: Mapping[str, Any], name: str) -> float:
    """Reset option ``name`` as a float (its default if not given); ValueError unless it is a
    finite real number: ``float()`` would take the string "-0.5" and raise TypeError on None."""
    value = options.get(name, DEFAULTS[name])
    number = finite_number(value)
    if number is None:
        raise ValueError(f"reset option {name!r} must be a finite real number (an int or float, not a string or bool), "
                         f"got {value!r}")
    return number
