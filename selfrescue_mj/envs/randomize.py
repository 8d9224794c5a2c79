"""Ranges of env options drawn at every reset (``randomize=``), and the checks of every env's options, the same for every env."""

from __future__ import annotations

import math
from collections.abc import Collection, Mapping, Sequence

import numpy as np

REAL_TYPES = (int, float, np.integer, np.floating)
"""What a number may be: a Python or numpy int or float (a bool is an int to Python, never here)."""


def real_number(value) -> float | None:
    """``value`` as a float if it is one real number (``REAL_TYPES``, or a 0-d array of one), else
    None: a string, a bool, None or a sequence is a caller's mistake to name, never converted."""
    if isinstance(value, np.ndarray) and value.shape == ():
        value = value[()]  # the numpy scalar it holds
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, REAL_TYPES):
        return None
    try:
        return float(value)
    except OverflowError:  # an int beyond float's range: a number, but not a finite one
        return math.inf


def finite_number(value) -> float | None:
    """``real_number(value)`` if it is finite, else None."""
    number = real_number(value)
    return number if number is not None and math.isfinite(number) else None


def _pair(name: str, bounds) -> list[float]:
    """randomize's range for ``name``: [low, high], two finite numbers with low <= high; ValueError
    naming the option and the value otherwise (a string is text, not a pair, even of two digits)."""
    is_sequence = isinstance(bounds, Sequence) and not isinstance(bounds, (str, bytes, bytearray))
    if is_sequence or (isinstance(bounds, np.ndarray) and bounds.ndim == 1):
        ends = [finite_number(b) for b in bounds] if len(bounds) == 2 else [None]
        if None not in ends:
            low, high = ends
            if not low <= high:
                raise ValueError(f"randomize's {name} range must have low <= high, got [{low}, {high}]")
            return [low, high]
    raise ValueError(f"randomize's {name} must be a pair of finite numbers (low, high), got {bounds!r}")


def _text_ranges(text: str) -> dict[str, tuple]:
    """The ranges of "name=low:high,...", each name once, its ends as floats (or as the text
    itself where it is no number, for ``_pair`` to refuse)."""
    pairs = {}
    for item in filter(None, (part.strip() for part in text.split(","))):
        name, sep, bounds = item.partition("=")
        name = name.strip()
        low, colon, high = bounds.partition(":")
        if not (sep and colon and name):
            raise ValueError(f"randomize takes NAME=LOW:HIGH items separated by commas, got {item!r}")
        if name in pairs:  # a later range would silently win
            raise ValueError(f"randomize gives {name!r} twice ({text!r}); give each option one range")
        pairs[name] = tuple(_text_number(end) for end in (low, high))
    return pairs


def _text_number(text: str):
    """``text`` as a float, or ``text`` itself if it is no number."""
    try:
        return float(text)
    except ValueError:
        return text


def ranges(value, names: Collection[str] | None = None) -> dict[str, list[float]]:
    """``randomize``'s ranges from a mapping {name: (low, high)} or text "name=low:high,...",
    sorted by name, each a pair of finite numbers and each name once; ValueError names what is wrong. ``names`` are the options the env can draw
    (None: any, the syntax alone, as a command-line flag shared by the envs checks it)."""
    if isinstance(value, str):
        value = _text_ranges(value)
    if not isinstance(value, Mapping):
        raise ValueError(f"randomize must map option names to (low, high), got {value!r}")
    out = {}
    for name, bounds in value.items():
        if names is not None and name not in names:
            raise ValueError(f"randomize cannot draw {name!r}; it draws {', '.join(names)}")
        out[name] = _pair(name, bounds)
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
        number = real_number(value)
        if number is None:
            raise ValueError(f"{name} must be a number, got {value!r}")
        checked[name] = number  # NaN and inf are left to the bounds every option has (check_bounds)
    return checked


def check_bounds(checked: Mapping, bounds: Mapping[str, tuple[float, float]]) -> None:
    """ValueError unless each option of ``bounds`` given in ``checked`` (``parse``'s), and each end
    of its ``randomize`` range, lies in its closed bounds (NaN never does)."""
    for name, (low, high) in bounds.items():
        values = [checked[name]] if name in checked else []
        for value in [*values, *checked.get("randomize", {}).get(name, [])]:
            if not low <= value <= high:
                raise ValueError(f"{name} must be in [{low:g}, {high:g}], got {value}")
