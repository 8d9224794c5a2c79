"""Small, dependency-free statistics for comparing learners over seeds: medians, bootstrap intervals, permutation tests."""

from __future__ import annotations

import numpy as np


def bootstrap_median_ci(values, rng: np.random.Generator, level: float = 0.95, resamples: int = 10_000) -> tuple[float, float]:
    """Percentile bootstrap interval of the median."""
    values = np.asarray(values, dtype=float)
    medians = np.median(rng.choice(values, size=(resamples, values.size), replace=True), axis=1)
    tail = (1.0 - level) / 2.0
    return float(np.quantile(medians, tail)), float(np.quantile(medians, 1.0 - tail))


def median_ci(values, rng: np.random.Generator) -> tuple[float, float, float]:
    """The median of ``values`` and its 95% percentile-bootstrap interval: (median, low, high)."""
    values = np.asarray(values, dtype=float)
    low, high = bootstrap_median_ci(values, rng)
    return float(np.median(values)), low, high


def format_ci(value: tuple[float, float, float], digits: int = 0) -> str:
    """A ``median_ci`` as text: ``median [low, high]``, thousands separated."""
    median, low, high = value
    return f"{median:,.{digits}f} [{low:,.{digits}f}, {high:,.{digits}f}]"


def mann_whitney_u(a, b) -> float:
    """U statistic of ``a`` against ``b``: pairs with a < b, ties counting one half."""
    a, b = np.asarray(a, dtype=float)[:, None], np.asarray(b, dtype=float)[None, :]
    return float(np.sum(a < b) + 0.5 * np.sum(a == b))


def permutation_p_value(a, b, rng: np.random.Generator, resamples: int = 20_000) -> float:
    """One-sided p-value that ``a`` tends to be smaller than ``b``, by permuting the group labels
    of the Mann-Whitney U statistic. Rank-based, so censored values (a budget + 1 for runs that
    never succeeded) are handled as "larger than every observed one"."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    observed = mann_whitney_u(a, b)
    pooled = np.concatenate([a, b])
    hits = 0
    for _ in range(resamples):
        perm = rng.permutation(pooled)
        hits += mann_whitney_u(perm[: a.size], perm[a.size :]) >= observed
    return (hits + 1) / (resamples + 1)
