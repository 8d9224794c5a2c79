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


# --- censored values: a run that never escaped within its budget -------------------------------------
def censored_median(values, censored) -> tuple[float, bool]:
    """The median of ``values`` where ``censored`` marks the runs that never got there (their value
    is only known to exceed the one recorded, the budget): (median, True) when the median falls on a
    censored value, or between an observed one and a censored one, and is then only known to exceed
    the median with each censored run at its budget (with 10 of 20 out, the last at 467 of a budget
    of 1000: more than 733.5). Never averaged with the budget as if it were a value."""
    values = np.asarray(values, dtype=float)
    censored = np.asarray(censored, dtype=bool)
    (median,), (involved,) = _flagged_medians(values[None, :], censored[None, :])
    return float(median), bool(involved)


def _flagged_medians(values: np.ndarray, censored: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Row by row: the median with each censored run at its recorded budget (a lower bound of the
    true median wherever one enters it; lowering values never raises a median), and whether one
    does (the median with censored runs at infinity is then infinite)."""
    at_budget = np.median(values, axis=1)
    involved = np.isinf(np.median(np.where(censored, np.inf, values), axis=1))
    return at_budget, involved


def censored_median_ci(values, censored, rng: np.random.Generator, resamples: int = 10_000) -> tuple[tuple[float, bool], ...]:
    """``censored_median`` and its 95% percentile-bootstrap interval, each end (value, censored).
    An end is censored when the resampled medians there involve a censored run (counted above
    every observed value); it is then the same quantile of the medians with censored runs at their
    budget, a lower bound of it."""
    values = np.asarray(values, dtype=float)
    censored = np.asarray(censored, dtype=bool)
    picks = rng.integers(0, values.size, size=(resamples, values.size))
    at_budget, involved = _flagged_medians(values[picks], censored[picks])
    marked = np.where(involved, np.inf, at_budget)
    ends = []
    for q in (0.025, 0.975):
        method = "lower" if q < 0.5 else "higher"
        end = float(np.quantile(marked, q, method=method))
        ends.append((float(np.quantile(at_budget, q, method=method)), True) if np.isinf(end) else (end, False))
    return (censored_median(values, censored), *ends)


def format_censored(value: tuple[float, bool], digits: int | None = None) -> str:
    """A (value, censored) as text: the number, or "> number" when it is censored (a lower bound). ``digits``
    None: whole numbers without decimals, a median halfway between two with one (20.5)."""
    number, censored = value
    if digits is None:
        digits = 0 if float(number).is_integer() else 1
    text = f"{number:,.{digits}f}"
    return f"> {text}" if censored else text


def format_censored_ci(value: tuple[tuple[float, bool], ...], digits: int | None = None) -> str:
    """A ``censored_median_ci`` as ``median [low, high]``, censored ends written "> lower bound"."""
    median, low, high = (format_censored(v, digits) for v in value)
    return f"{median} [{low}, {high}]"


# --- time to event -------------------------------------------------------------------------------------
def kaplan_meier(times, events) -> tuple[np.ndarray, np.ndarray]:
    """The Kaplan-Meier estimate of the fraction not yet escaped: ``times`` the trial of each
    run's first escape (``events`` True) or the trials it ran without one (False, censored
    there). Returns the step function's times, starting at 0, and the surviving fraction from
    each on."""
    times = np.asarray(times, dtype=float)
    events = np.asarray(events, dtype=bool)
    at, surviving = [0.0], [1.0]
    fraction = 1.0
    for t in np.unique(times[events]):
        at_risk = np.sum(times >= t)
        fraction *= 1.0 - np.sum((times == t) & events) / at_risk
        at.append(float(t))
        surviving.append(fraction)
    return np.array(at), np.array(surviving)


# --- tests over a page's family ---------------------------------------------------------------------
PERMUTATION_BATCH = 1000
"""Permutations drawn and counted at once (a batch of U statistics is one array operation)."""


def permutation_test(a, b, rng: np.random.Generator, resamples: int = 20_000) -> dict[str, float | int]:
    """The one-sided permutation test that ``a`` tends to be smaller than ``b`` (the Mann-Whitney
    U of ``permutation_p_value``, permutations drawn in batches): ``{"p", "hits", "resamples"}``.
    With no resample as extreme as the data, p is the floor 1/(resamples + 1), a bound and not a value."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    observed = mann_whitney_u(a, b)
    pooled = np.concatenate([a, b])
    hits, left = 0, resamples
    while left:
        batch = min(left, PERMUTATION_BATCH)
        perm = rng.permuted(np.broadcast_to(pooled, (batch, pooled.size)), axis=1)
        x, y = perm[:, : a.size, None], perm[:, None, a.size :]
        u = np.sum(x < y, axis=(1, 2)) + 0.5 * np.sum(x == y, axis=(1, 2))
        hits += int(np.sum(u >= observed))
        left -= batch
    return {"p": (hits + 1) / (resamples + 1), "hits": hits, "resamples": int(resamples)}


def holm(pvalues: dict[str, float]) -> dict[str, float]:
    """Holm's step-down adjustment of a family of p-values (by name), each at most 1."""
    order = sorted(pvalues, key=lambda name: pvalues[name])
    m = len(order)
    adjusted, running = {}, 0.0
    for i, name in enumerate(order):
        running = max(running, min(1.0, (m - i) * pvalues[name]))
        adjusted[name] = running
    return {name: adjusted[name] for name in pvalues}


def sign_test_greater(wins: int, losses: int) -> float:
    """One-sided exact McNemar (sign) test on paired outcomes: the chance of ``wins`` or more of
    the ``wins + losses`` discordant pairs falling to the first side when either side is as likely
    (pairs that agree say nothing about which side is better)."""
    from math import comb

    n = wins + losses
    return sum(comb(n, k) for k in range(wins, n + 1)) / 2 ** n


def format_p(p: float, at_floor: bool, resamples: int | None = None) -> str:
    """A p-value as text; at the permutation floor, "p <= bound" (the bound is all the test can
    say, and the Monte Carlo p-value is the bound itself), written "p <= 1/(N+1)" when the test's
    ``resamples`` N are given."""
    if not at_floor:
        return f"p = {p:.2g}"
    return f"p <= 1/{resamples + 1:,}" if resamples else f"p <= {p:.2g}"


# --- goals ---------------------------------------------------------------------------------------------
def goal_verdict(interval: tuple[float, float], goal: float, at_most: bool = True) -> str:
    """"met" when the whole 95% interval is on the goal's side (its far end within it), "missed"
    when the whole interval is past it, else "undecided" (the interval crosses the goal)."""
    low, high = interval
    inside, outside = (high <= goal, low > goal) if at_most else (low >= goal, high < goal)
    return "met" if inside else "missed" if outside else "undecided"


# --- proportions -------------------------------------------------------------------------------------
def wilson_interval(successes: int, n: int, level: float = 0.95) -> tuple[float, float]:
    """Wilson's score interval of a binomial proportion, ``successes`` of ``n`` (n >= 1): unlike the
    normal approximation it stays inside [0, 1] and is not empty at 0 or n successes."""
    from statistics import NormalDist

    if n < 1 or not 0 <= successes <= n:
        raise ValueError(f"need 0 <= successes <= n and n >= 1, got {successes} of {n}")
    z = NormalDist().inv_cdf(0.5 + level / 2.0)
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == n else min(1.0, centre + half)
    return float(low), float(high)


def bootstrap_difference_ci(a, b, rng: np.random.Generator, level: float = 0.95, resamples: int = 10_000) -> tuple[float, float, float]:
    """mean(a) - mean(b) and its percentile-bootstrap interval, each group resampled on its own
    (``a`` and ``b`` one value per independent unit, e.g. a training seed): (difference, low, high)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    means_a = rng.choice(a, size=(resamples, a.size), replace=True).mean(axis=1)
    means_b = rng.choice(b, size=(resamples, b.size), replace=True).mean(axis=1)
    tail = (1.0 - level) / 2.0
    differences = means_a - means_b
    return float(a.mean() - b.mean()), float(np.quantile(differences, tail)), float(np.quantile(differences, 1.0 - tail))
