"""Ranges of env options drawn at every reset (``randomize=``), and the checks of every env's options, the same for every env."""

from __future__ import annotations

from collections.abc import Collection, Mapping

import numpy as np


def ranges(value, names: Collection[str] | None = None) -> dict[str, list[float]]:
    """``randomize``'s ranges from a mapping {name: (low, high)} or text "name=low:high,...",
    sorted by name; ValueError names what is wrong. ``names`` are the options the env can draw
    (None: any, the syntax alone, as a command-line flag shared by the envs checks it)."""
    if isinstance(value, str):
        pairs = {}
        for item in filter(None, (part.strip() for part in value.split(","))):
            name, sep, bounds = item.partition("=")
            low, colon, high = bounds.partition(":")
            if not (sep and colon):
                raise ValueError(f"randomize takes NAME=LOW:HIGH items separated by commas, got {item!r}")
            pairs[name.strip()] = (low, high)
        value = pairs
    if not isinstance(value, Mapping):
        raise ValueError(f"randomize must map option names to (low, high), got {value!r}")
    out = {}
    for name, bounds in value.items():
        if names is not None and name not in names:
            raise ValueError(f"randomize cannot draw {name!r}; it draws {', '.join(names)}")
        try:
            low, high = (float(b) for b in bounds)
        except (TypeError, ValueError):
            raise ValueError(f"randomize's {name} must be two numbers (low, high), got {bounds!r}") from None
        if not low <= high:  # NaN fails this too
            raise ValueError(f"randomize's {name} range must have low <= high, got [{low}, {high}]")
        out[name] = [low, high]
    return dict(sorted(out.items()))


def draw(ranges_: Mapping[str, list[float]], rng: np.random.Generator) -> dict[str, float]:
    """One value of each option, uniform in its range, in name order (so a seed fixes them)."""
    return {name: float(rng.uniform(low, high)) for name, (low, high) in ranges_.items()}


RANDOMIZE_HELP = "ranges drawn uniformly at every reset, as NAME=LOW:HIGH,... (info['physics'] says what was drawn)"
"""The ``randomize`` option's help, the same for every env (each names what it can draw)."""


def parse(env_name: str, options: Mapping, known: Collection[str], randomizable: Collection[str]) -> dict:
    """``options`` by name, each known (``known`` or ``randomize``), each number a real number (as
    a float) and ``randomize``'s ranges read (``ranges``) over ``randomizable``; ValueError naming
    the first that is not."""
    unknown = set(options) - set(known) - {"randomize"}
    if unknown:
        raise ValueError(f"{env_name} takes no option {', '.join(sorted(unknown))}; its options: {', '.join([*known, 'randomize'])}")
    checked = {}
    for name, value in options.items():
        if name == "randomize":
            if value is not None:
                checked[name] = ranges(value, randomizable)
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise ValueError(f"{name} must be a number, got {value!r}")
        checked[name] = float(value)
    return checked


def check_bounds(checked: Mapping, bounds: Mapping[str, tuple[float, float]]) -> None:
    """ValueError unless each option of ``bounds`` given in ``checked`` (``parse``'s), and each end
    of its ``randomize`` range, lies in its closed bounds (NaN never does)."""
    for name, (low, high) in bounds.items():
        values = [checked[name]] if name in checked else []
        for value in [*values, *checked.get("randomize", {}).get(name, [])]:
            if not low <= value <= high:
                raise ValueError(f"{name} must be in [{low:g}, {high:g}], got {value}")
