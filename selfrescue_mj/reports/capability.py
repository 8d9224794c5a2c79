"""docs/CAPABILITY.md and its figures from docs/data: each map's escape and flip probabilities, its windows, and every finding computed from the rows with its condition."""

from __future__ import annotations

import functools
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from selfrescue_mj.core import terrain
from selfrescue_mj.core.files import write_text_atomic
from selfrescue_mj.core.stats import bootstrap_difference_ci, censored_median, holm, sign_test_greater, wilson_interval
from selfrescue_mj.experiments import capability
from selfrescue_mj.experiments.sweeps.tables import SUMMARY_SEED
from selfrescue_mj.reports.data import load_data, rows_of, study, write_study
from selfrescue_mj.training.config import TrainConfig

VERDICT_SEEDS = 5
"""Training seeds a comparison of learned policies needs before the page gives it a verdict."""
SAME_VALUE = 1e-9
"""A scanned value and a map cell's coincide when they differ by at most this, relatively."""

ICE_FRICTION = 0.1
"""Tyre friction at or below which the first map's column is "ice"."""
POLICY_WORDS = {"full_throttle": "drives straight out", "rocking": "pushes along the motion, u = sign(v)",
                "nominal": "is trained in the map's nominal cell", "randomized": "is trained with `randomize` over the map's ranges",
                "scratch": "is trained in the cell itself"}
COMMAND = "selfrescue-mj capability --out logs/capability_v1 --docs docs"
"""The command whose data the page is written from (``--quick`` added for the smoke test's)."""


# --- from the rows ---------------------------------------------------------------------------------
def _percent(p: float) -> str:
    return f"{100 * p:.0f}%"


def _interval(k: int, n: int, level: float) -> str:
    low, high = wilson_interval(k, n, level)
    return f"{_percent(k / n)} [{100 * low:.0f}, {100 * high:.0f}]"


def _pooled(policy: str, s: dict[str, Any]) -> bool:
    """A learned policy trained on several seeds: its copies are not independent units, its seeds are."""
    return policy in capability.LEARNED and len(s["seeds"]) > 1


def _by_seed(s: dict[str, Any]) -> str:
    return ", ".join(f"{100 * k / n:.0f}" for _, (k, n, _) in sorted(s["seeds"].items()))


def _share(policy: str, s: dict[str, Any], level: float) -> str:
    """A policy's escape share in a cell, for prose: a Wilson interval over the copies of one
    policy, or the mean of several trained policies with each one's own."""
    if _pooled(policy, s):
        return f"{_percent(s['escapes'] / s['n'])} (by training seed {_by_seed(s)}%; no interval over {len(s['seeds'])} seeds)"
    return _interval(s["escapes"], s["n"], level)


def cell_stats(result: dict[str, Any]) -> dict[tuple[str, float, float], dict[str, Any]]:
    """By (policy, row value, column value): escapes, flips and copies pooled over the policy's
    training seeds, each seed's own, the median decisions to the escape over every copy (a copy
    that did not get out is censored at the step cap) and, for scratch, the first escapes."""
    cap = result["budget"]["max_steps"]
    groups: dict[tuple[str, float, float], list[dict[str, Any]]] = {}
    for row in result["rows"]:
        groups.setdefault((row["policy"], float(row["row"]), float(row["column"])), []).append(row)
    out = {}
    for key, rows in groups.items():
        steps = [s for r in rows for s in r["steps"]]
        censored = [s is None for s in steps]
        out[key] = {"n": len(steps), "escapes": sum(r["escapes"] for r in rows), "flips": sum(r["flips"] for r in rows),
                    "seeds": {int(r["seed"]): (r["escapes"], len(r["steps"]), r["flips"]) for r in rows},
                    "out": {int(r["seed"]): [s is not None for s in r["steps"]] for r in rows},
                    "decisions": censored_median([cap if s is None else s for s in steps], censored),
                    "first_escape": [r["first_escape"] for r in rows] if key[0] == "scratch" else None}
    return out


def _cells(result: dict[str, Any]) -> list[tuple[float, float]]:
    grid = result["map"]
    (_, rows), (_, columns) = grid.rows, grid.columns
    return [(float(a), float(b)) for a in rows for b in columns]


def _where(result: dict[str, Any], cell: tuple[float, float]) -> str:
    (r, _), (c, _) = result["map"].rows, result["map"].columns
    return f"{r} {cell[0]:g} / {c} {cell[1]:g}"


def _policies(stats: dict) -> list[str]:
    present = {key[0] for key in stats}
    return [p for p in capability.POLICIES if p in present]


def _decisions(value: tuple[float, bool]) -> str:
    number, censored = value
    return f"> {number:g}" if censored else f"{number:g}"


def table(result: dict[str, Any], stats: dict) -> list[str]:
    """A markdown table per policy: escape probability [Wilson interval] / median decisions / flips."""
    grid, level = result["map"], result["confidence"]
    (r, rows), (c, columns) = grid.rows, grid.columns
    lines = []
    for policy in _policies(stats):
        seeds = max(len(s["seeds"]) for key, s in stats.items() if key[0] == policy)
        pooled = policy in capability.LEARNED and seeds > 1
        what = (f"escape probability over the copies, the mean of its {seeds} trained policies' (each one's own in brackets, %; no "
                "interval: the trained policies, not the copies, are the independent units, and they are few)" if pooled
                else f"escape probability over the copies [{level:.0%} Wilson interval, %]")
        lines += ["", f"**{policy}**: {what} / median decisions "
                  f"to the escape over the copies (\"> x\": a lower bound, the median reaching copies that did not get out within {result['budget']['max_steps']} decisions) / flips, where any copy "
                  "flipped" + (" / median trial of the first escape" if policy == "scratch" else ""), "",
                  f"| {r} \\ {c} | " + " | ".join(f"{v:g}" for v in columns) + " |", "|---|" + "---|" * len(columns)]
        for a in rows:
            texts = []
            for b in columns:
                s = stats.get((policy, float(a), float(b)))
                if s is None:
                    texts.append("no data")
                    continue
                share = f"{_percent(s['escapes'] / s['n'])} ({_by_seed(s)})" if pooled else _interval(s["escapes"], s["n"], level)
                text = f"{share} / {_decisions(s['decisions'])}"
                if s["flips"]:
                    text += f" / flips {_percent(s['flips'] / s['n'])}"
                if policy == "scratch":
                    text += " / " + _first_escapes(s["first_escape"], result["budget"]["trials"])
                texts.append(text)
            lines.append(f"| {a:g} | " + " | ".join(texts) + " |")
    return lines


def _first_escapes(firsts: list[int | None], trials: int) -> str:
    value = censored_median([trials if f is None else f for f in firsts], [f is None for f in firsts])
    return _decisions(value)


# --- findings, each with its condition -------------------------------------------------------------
def bound_lines(result: dict[str, Any], stats: dict) -> list[str]:
    """Whether rocking bounds the learned policies: each trained policy against rocking, cell by
    cell, copy by copy (every policy runs the same copies, so the outcomes are paired), by a
    one-sided exact McNemar test; a cell it beats rocking in is one whose p-value, Holm-adjusted
    over every (trained policy, cell) comparison on the map, is below 1 - confidence."""
    level = result["confidence"]
    tests = {}
    for cell in _cells(result):
        rock = stats.get(("rocking", *cell))
        if rock is None:
            continue
        (rocked,) = rock["out"].values()  # a rule: one row a cell
        for policy in capability.LEARNED:
            s = stats.get((policy, *cell))
            for seed, (k, n, _) in sorted((s or {"seeds": {}})["seeds"].items()):
                pairs = list(zip(s["out"][seed], rocked, strict=True))
                wins, losses = sum(a and not b for a, b in pairs), sum(b and not a for a, b in pairs)
                tests[(policy, seed, cell)] = (sign_test_greater(wins, losses),
                                               f"{policy} (seed {seed}) at {_where(result, cell)}: {_interval(k, n, level)} against "
                                               f"rocking's {_interval(rock['escapes'], rock['n'], level)}")
    adjusted = holm({key: p for key, (p, _) in tests.items()})
    alpha = 1 - level
    beaten = [f"{tests[key][1]} (adjusted p = {adjusted[key]:.2g})" for key in sorted(tests, key=lambda key: adjusted[key])
              if adjusted[key] < alpha]
    raw = [key for key, (p, _) in tests.items() if p < alpha]
    compared = len(tests)
    method = (f"a one-sided exact McNemar test over the copies both ran, Holm-adjusted over the {compared} comparisons, "
              f"adjusted p < {alpha:g}")
    argument = ("Why rocking might bound them: for either motor here (a constant torque, or a dc motor's torque rising with its voltage) "
                "pushing along the motion, u = sign(v), puts the most power into the rover at each instant; the argument is pointwise, "
                "not a proof for trajectories that differ, so the map checks it: each trained policy against rocking, cell by cell, on "
                "the same copies.")
    if beaten:
        return [f"- **Rocking does not bound every policy on this map**: in {len(beaten)} of {compared} (trained policy, cell) comparisons a "
                f"trained policy escapes more often than rocking ({method}): " + "; ".join(beaten) + f". {argument}"]
    if raw:
        best = min(raw, key=lambda key: tests[key][0])
        before = (f" Before the correction {len(raw)} of them would pass (p < {alpha:g}); the strongest, {tests[best][1]}, has "
                  f"p = {tests[best][0]:.2g}, adjusted {adjusted[best]:.2g}.")
    else:
        before = f" None would pass even uncorrected (p < {alpha:g})."
    return [f"- **No trained policy is shown to beat rocking on this map**: in none of {compared} (trained policy, cell) comparisons is "
            f"its escape probability above rocking's with confidence ({method}).{before} Not shown is not ruled out: "
            f"{_copies(result)} copies a cell resolve only large differences. {argument}"]


def ice_lines(result: dict[str, Any], stats: dict) -> list[str]:
    """On the first map, whether anything gets out on ice (friction at most ``ICE_FRICTION``)."""
    grid, level = result["map"], result["confidence"]
    if grid.columns[0] != "friction":
        return []
    cells = [cell for cell in _cells(result) if cell[1] <= ICE_FRICTION]
    if not cells:
        return []
    out = [(policy, cell, s) for cell in cells for policy in _policies(stats) if (s := stats.get((policy, *cell))) and s["escapes"]]
    copies = sum(stats[(policy, *cell)]["n"] for cell in cells for policy in _policies(stats) if (policy, *cell) in stats)
    if not out:
        return [f"- **On ice (friction {ICE_FRICTION:g}) nothing gets out**: no copy of any policy in any of the {len(cells)} cells "
                f"({copies} copies in all)."]
    return [f"- **On ice (friction {ICE_FRICTION:g}) some copies get out** ({len(out)} of the {len(cells) * len(_policies(stats))} "
            "(policy, cell) pairs): " + "; ".join(f"{policy} at {_where(result, cell)}: {_share(policy, s, level)}"
                                                 for policy, cell, s in out) + "."]


def agreement_lines(result: dict[str, Any], stats: dict) -> list[str]:
    """Where a window scan's value and a map cell coincide (the same rule, the same copies): whether
    their escapes and flips agree. The scan's evenly spaced values can miss the cell's by a
    rounding error, so a disagreement measures how sensitive the outcome is there."""
    on_rows = result["map"].rows[0] == result["map"].boundary_axis
    pairs = []
    for (rule, other), points in scan_series(result).items():
        for cell in _cells(result):
            on_axis, off_axis = cell if on_rows else cell[::-1]
            s = stats.get((rule, *cell))
            if s is None or off_axis != other:
                continue
            pairs += [(rule, cell, p, s) for p in points if abs(on_axis - p["value"]) <= SAME_VALUE * max(1.0, abs(on_axis))]
    if not pairs:
        return []
    differ = [(rule, cell, p, s) for rule, cell, p, s in pairs if (p["escapes"], p["flips"]) != (s["escapes"], s["flips"])]
    gap = max(abs(cell[0 if on_rows else 1] - p["value"]) for _, cell, p, _ in pairs)
    miss = (f"the scan's evenly spaced values miss the cells' by at most {gap:.1e}, a rounding error" if gap
            else "the scan's values are the cells' exactly")
    head = f"- Where a scanned value and a map cell coincide ({len(pairs)} points, the same rule and copies; {miss}) their escapes and flips "
    if not differ:
        return [head + "agree at every one."]
    return [head + f"agree at {len(pairs) - len(differ)} and differ at {len(differ)}: "
            + "; ".join(f"{rule.replace('_', ' ')} at {_where(result, cell)}: {p['escapes']} escapes and {p['flips']} flips in the scan, "
                        f"{s['escapes']} and {s['flips']} in the map" for rule, cell, p, s in differ)
            + (". The two runs of such a point differ, as far as this page knows, only in that rounding of the option (MuJoCo is "
               "deterministic for the same inputs on one machine), so the outcome there turns on a change far below any tolerance a rover "
               "is built to, and a window's edge is known only to a scan step and to that sensitivity." if gap else
               ". The two runs of such a point have the same inputs, and MuJoCo is deterministic for the same inputs on one machine: "
               "their difference says the scan and the map did not run the same thing.")]


def flip_lines(result: dict[str, Any], stats: dict) -> list[str]:
    """Where the rover turned over in the map's cells."""
    flipped = [(policy, cell, s) for cell in _cells(result) for policy in _policies(stats)
               if (s := stats.get((policy, *cell))) and s["flips"]]
    if not flipped:
        return ["- No copy of any policy flipped the rover over in the map's cells."]
    (r, _), (c, _) = result["map"].rows, result["map"].columns
    groups = {policy: [(cell, s) for p, cell, s in flipped if p == policy] for policy in _policies(stats)}
    return [f"- **The rover flipped over** (the fraction of copies, in each cell where any flipped; {r} / {c}): " + "; ".join(
        f"{policy} in {len(found)} cell{'s' if len(found) > 1 else ''} (" + ", ".join(f"{a:g} / {b:g} {s['flips']} of {s['n']}" for (a, b), s in found) + ")"
        for policy, found in groups.items() if found) + "."]


def count_lines(result: dict[str, Any], stats: dict) -> list[str]:
    cells = _cells(result)
    out, stuck = {}, {}
    for policy in _policies(stats):
        found = [stats[(policy, *c)] for c in cells if (policy, *c) in stats]
        out[policy] = sum(s["escapes"] / s["n"] >= result["window_level"] for s in found)
        stuck[policy] = sum(s["escapes"] == 0 for s in found)
    return [f"- Of {len(cells)} cells, the estimated escape probability is at least {result['window_level']:g} in: "
            + "; ".join(f"{p} {n}" for p, n in out.items()) + "; no copy got out in: " + "; ".join(f"{p} {n}" for p, n in stuck.items()) + "."]


def seed_means(result: dict[str, Any], policy: str) -> np.ndarray:
    """One number per training seed: the mean over the map's cells of that seed's escape probability."""
    by_seed: dict[int, list[float]] = {}
    for row in result["rows"]:
        if row["policy"] == policy:
            by_seed.setdefault(int(row["seed"]), []).append(row["escapes"] / len(row["steps"]))
    return np.array([np.mean(v) for _, v in sorted(by_seed.items())])


def _signed(x: float) -> str:
    """A difference to two decimals, or to two significant digits where two decimals would print a
    nonzero value as -0.00 or +0.00 (the end of an interval that only just excludes zero)."""
    return f"{x:+.2f}" if x == 0 or abs(x) >= 0.005 else f"{x:+.2g}"


def comparison_lines(result: dict[str, Any]) -> list[str]:
    """The learned policies against each other and against rocking, resampling training seeds
    (each seed's policy is scored over every cell, so cells are not independent units)."""
    rng = np.random.default_rng(SUMMARY_SEED)
    level = result["confidence"]
    lines = []
    pairs = [("randomized", "nominal"), *((p, "rocking") for p in capability.LEARNED)]
    for a, b in pairs:
        ma, mb = seed_means(result, a), seed_means(result, b)
        if not ma.size or not mb.size:
            continue
        diff, low, high = bootstrap_difference_ci(ma, mb, rng, level)
        seeds = min(ma.size, mb.size if b != "rocking" else ma.size)
        if seeds < VERDICT_SEEDS:
            # A percentile bootstrap over 3 seeds is little more than their range: no verdict, the seeds counted instead.
            if b == "rocking":
                above, below = int(np.sum(ma > mb[0])), int(np.sum(ma < mb[0]))
                verdict = (f"no verdict from {ma.size} seeds ({above} above rocking's, {below} below; all {ma.size} on one side would have "
                           f"p = 1/{2 ** ma.size} by a sign test)")
            else:
                verdict = f"no verdict from {ma.size} seeds against {mb.size}"
        else:
            verdict = (f"{a} escapes more often than {b}" if low > 0 else f"{a} escapes less often than {b}" if high < 0
                       else "no difference shown")
        units = f"{ma.size} seeds against {mb.size}" if b != "rocking" else f"{ma.size} seeds against rocking, a rule"
        lines.append(f"- **{a} against {b}**, mean escape probability over the {len(_cells(result))} cells, {a}'s less {b}'s: {_signed(diff)} "
                     f"[{_signed(low)}, {_signed(high)}] ({level:.0%} bootstrap interval over training seeds, {units}; no correction "
                     f"for the {len(pairs)} comparisons): {verdict}.")
    return lines


def nominal_lines(result: dict[str, Any], stats: dict) -> list[str]:
    from selfrescue_mj.training.config import env_class

    grid, level = result["map"], result["confidence"]
    options = env_class(grid.env_id).OPTIONS
    cell = (float(options[grid.rows[0]][1]), float(options[grid.columns[0]][1]))
    found = {p: stats[(p, *cell)] for p in _policies(stats) if (p, *cell) in stats}
    if not found:
        return []
    return [f"- In the map's nominal cell ({_where(result, cell)}): " + "; ".join(
        f"{p} {_share(p, s, level)}, median {_decisions(s['decisions'])} decisions" for p, s in found.items()) + "."]


def scratch_lines(result: dict[str, Any], stats: dict) -> list[str]:
    firsts = [f for key, s in stats.items() if key[0] == "scratch" for f in s["first_escape"]]
    if not firsts:
        return []
    trials = result["budget"]["trials"]
    escaped = [f for f in firsts if f is not None]
    text = f"- **scratch**: the learner trained in the cell first escaped within {trials} trials in {len(escaped)} of {len(firsts)} runs"
    if escaped:
        text += f", after a median of {np.median(escaped):g} trials among those (at most {max(escaped):g})"
    return [text + "."]


# --- windows ----------------------------------------------------------------------------------------
def scan_series(result: dict[str, Any]) -> dict[tuple[str, float], list[dict[str, Any]]]:
    """The window scans by (rule, other value), each sorted along the axis."""
    out: dict[tuple[str, float], list[dict[str, Any]]] = {}
    for point in result["scans"]:
        out.setdefault((point["rule"], float(point["other"])), []).append(point)
    return {key: sorted(points, key=lambda p: p["value"]) for key, points in sorted(out.items())}


def runs_where(points: list[dict[str, Any]], test) -> list[tuple[int, int]]:
    """Index ranges (first, last) of consecutive scanned values that pass ``test``."""
    runs, start = [], None
    for i, point in enumerate(points):
        if test(point) and start is None:
            start = i
        if not test(point) and start is not None:
            runs.append((start, i - 1))
            start = None
    if start is not None:
        runs.append((start, len(points) - 1))
    return runs


def _copies(result: dict[str, Any]) -> int:
    return len(result["copies"])


def window_runs(result: dict[str, Any], points: list[dict[str, Any]]) -> list[tuple[int, int]]:
    return runs_where(points, lambda p: p["escapes"] / _copies(result) >= result["window_level"])


def flip_runs(points: list[dict[str, Any]]) -> list[tuple[int, int]]:
    return runs_where(points, lambda p: p["flips"] > 0)


def _span(points: list[dict[str, Any]], first: int, last: int) -> str:
    def mark(i: int) -> str:
        return f"{points[i]['value']:g}" + (" (the scan's first)" if i == 0 else "") + (" (the scan's last)" if i == len(points) - 1 else "")

    return mark(first) if first == last else f"{mark(first)} to {mark(last)}"


def window_text(result: dict[str, Any], points: list[dict[str, Any]]) -> str:
    runs = window_runs(result, points)
    if not runs:
        return f"none of the {len(points)} values"
    return "; ".join(_span(points, a, b) for a, b in runs)


def flip_text(result: dict[str, Any], points: list[dict[str, Any]]) -> str:
    runs = flip_runs(points)
    if not runs:
        return "none"
    return "; ".join(f"{_span(points, a, b)} (up to {_percent(max(p['flips'] for p in points[a:b + 1]) / _copies(result))})"
                     for a, b in runs)


@functools.cache
def _straight_out_thrust() -> float:
    return terrain.straight_out_thrust()


def straight_out(result: dict[str, Any]) -> float | None:
    """The work-and-energy thrust of driving straight out where the map's axis is the motor (tyres gripping)."""
    return _straight_out_thrust() if result["map"].boundary_axis == "thrust_to_weight" else None


def window_lines(result: dict[str, Any]) -> list[str]:
    """The windows' table: for each value of the other axis, each rule's window and flip band."""
    grid = result["map"]
    series = scan_series(result)
    if not series:
        return []
    other, axis = grid.other_axis()[0], grid.boundary_axis
    threshold = straight_out(result)
    head = f"| {other} | full throttle's window | full throttle flips at |" + (" straight out by work and energy |" if threshold else "") \
        + " rocking's window | rocking flips at |"
    lines = [head, "|---|---|---|" + ("---|" if threshold else "") + "---|---|"]
    for value in sorted({key[1] for key in series}):
        texts = []
        for rule in capability.FIXED:
            points = series.get((rule, value), [])
            texts += [window_text(result, points), flip_text(result, points)] if points else ["no data", "no data"]
        if threshold:
            texts.insert(2, f"{threshold:.4g}")
        lines.append(f"| {value:g} | " + " | ".join(texts) + " |")
    scanned = next(iter(series.values()))
    step = scanned[1]["value"] - scanned[0]["value"] if len(scanned) > 1 else 0.0
    return [f"Escape windows from the bottom along {axis}: {len(scanned)} values from {scanned[0]['value']:g} to {scanned[-1]['value']:g} "
            f"({step:.3g} apart), each over the same {_copies(result)} perturbed copies; a window is the scanned values whose escape "
            f"probability (the estimate: at least {int(np.ceil(result['window_level'] * _copies(result)))} of {_copies(result)} copies) is at least "
            f"{result['window_level']:g} (the estimate's, not its lower bound: even {_copies(result)} of {_copies(result)} has a "
            f"{result['confidence']:.0%} lower bound of {wilson_interval(_copies(result), _copies(result), result['confidence'])[0]:.2f}), so an "
            "edge is known to a scan step; flips: the values where any copy turned the rover over.", "",
            *lines]


def window_findings(result: dict[str, Any]) -> list[str]:
    """What the scans show, each sentence from the points."""
    grid = result["map"]
    series = scan_series(result)
    other, axis = grid.other_axis()[0], grid.boundary_axis
    lines = []
    threshold = straight_out(result)
    for rule in capability.FIXED:
        closed = [value for (r, value), points in series.items() if r == rule and not window_runs(result, points)]
        if closed:
            lines.append(f"- {rule.replace('_', ' ')}'s escape probability reaches {result['window_level']:g} at no scanned {axis} at {other} "
                         + ", ".join(f"{v:g}" for v in closed) + ".")
        several = [value for (r, value), points in series.items() if r == rule and len(window_runs(result, points)) > 1]
        if several:
            lines.append(f"- Escaping is not monotone along {axis}: {rule.replace('_', ' ')} has more than one window at {other} "
                         + ", ".join(f"{v:g}" for v in several) + ".")
        bounded = []
        for (r, value), points in series.items():
            if r != rule:
                continue
            for first, last in window_runs(result, points):
                if last + 1 < len(points) and points[last + 1]["flips"]:
                    inside = next((p for p in points[first:last + 1] if p["flips"]), None)
                    bounded.append(f"{value:g} (after {points[last]['value']:g}; {_percent(points[last + 1]['flips'] / _copies(result))} of "
                                   f"copies flip at {points[last + 1]['value']:g}"
                                   + (f"; flips begin inside the window, at {inside['value']:g}" if inside else "") + ")")
        if bounded:
            lines.append(f"- {rule.replace('_', ' ')}'s window ends where the rover flips over at the next scanned value, at {other} "
                         + ", ".join(bounded) + ".")
    if threshold is not None:
        agree, disagree = [], []
        for (rule, value), points in series.items():
            runs = window_runs(result, points)
            if rule != "full_throttle" or not runs or runs[0][0] == 0:
                continue
            opens, before = points[runs[0][0]]["value"], points[runs[0][0] - 1]["value"]
            (agree if before < threshold <= opens else disagree).append(f"{value:g} (opens at {opens:g})")
        if agree:
            lines.append(f"- Full throttle's window opens within a scan step of the work-and-energy threshold {threshold:.3f} at {other} "
                         + ", ".join(agree) + ".")
        if disagree:
            lines.append(f"- Full throttle's window does not open within a scan step of the work-and-energy threshold {threshold:.3f} at "
                         f"{other} " + ", ".join(disagree) + ".")
    return lines


# --- figures ------------------------------------------------------------------------------------------
def draw(result: dict[str, Any], stats: dict, folder: Path) -> list[Path]:
    """The map's figures: a heat map of the escape probability per policy (cells where the rover
    flipped hatched), and the window scans; the paths written."""
    return _draw_map(result, stats, folder) + _draw_scans(result, folder)


def _draw_map(result: dict[str, Any], stats: dict, folder: Path) -> list[Path]:
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch, Rectangle

    from selfrescue_mj.viz import figures

    grid = result["map"]
    (r, rows), (c, columns) = grid.rows, grid.columns
    policies = _policies(stats)
    with figures._style():
        fig, axes = plt.subplots(1, len(policies), figsize=(2.9 * len(policies) + 0.8, 3.3), squeeze=False, sharey=True)
        for ax, policy in zip(axes[0], policies, strict=True):
            values = np.full((len(rows), len(columns)), np.nan)
            for i, a in enumerate(rows):
                for j, b in enumerate(columns):
                    s = stats.get((policy, float(a), float(b)))
                    if s is None:
                        ax.text(j, i, "no data", ha="center", va="center", fontsize=6)
                        continue
                    values[i, j] = s["escapes"] / s["n"]
                    label = f"{100 * values[i, j]:.0f}"
                    if s["flips"]:
                        label += f"\nf{100 * s['flips'] / s['n']:.0f}"
                        ax.add_patch(Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, hatch="///", edgecolor="0.25", linewidth=0))
                    ax.text(j, i, label, ha="center", va="center", fontsize=6.5,
                            bbox=dict(facecolor="white", alpha=0.75, linewidth=0, boxstyle="round,pad=0.15"))
            image = ax.imshow(values, origin="lower", cmap="RdYlGn", vmin=0.0, vmax=1.0, aspect="auto")
            ax.set_xticks(range(len(columns)), [f"{v:g}" for v in columns])
            ax.set_yticks(range(len(rows)), [f"{v:g}" for v in rows])
            ax.set(xlabel=c, title=policy)
            ax.grid(False)
        axes[0][0].set_ylabel(r)
        handles = [Patch(facecolor="white", edgecolor="black", hatch="///", label="some copy flipped the rover (f: flip %)"),
                   Patch(facecolor="white", edgecolor="0.5", label="number: escape %, over the copies (learned: pooled over seeds)")]
        fig.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.02), ncol=2, fontsize=7, frameon=False)
        fig.colorbar(image, ax=axes[0].tolist(), fraction=0.02, pad=0.01, label="escape probability")
        fig.suptitle(f"Where it gets out: {grid.title}\n{_copies(result)} perturbed copies per policy and cell", y=1.08)
    return figures.save(fig, folder, f"capability_{grid.name}")


def _draw_scans(result: dict[str, Any], folder: Path) -> list[Path]:
    import matplotlib.pyplot as plt

    from selfrescue_mj.viz import figures

    grid = result["map"]
    series = scan_series(result)
    if not series:
        return []
    others = sorted({key[1] for key in series})
    colors = {"full_throttle": "black", "rocking": "#1f77b4"}
    flip_styles = {"full_throttle": ("red", "///"), "rocking": ("purple", "\\\\\\")}
    level, k = result["confidence"], _copies(result)
    threshold = straight_out(result)
    with figures._style():
        fig, axes = plt.subplots(1, len(others), figsize=(2.6 * len(others) + 0.6, 3.0), squeeze=False, sharey=True)
        for ax, other in zip(axes[0], others, strict=True):
            for rule in capability.FIXED:
                points = series.get((rule, other), [])
                if not points:
                    continue
                xs = np.array([p["value"] for p in points])
                step = (xs[1] - xs[0]) if xs.size > 1 else 1.0
                p = np.array([pt["escapes"] / k for pt in points])
                bounds = np.array([wilson_interval(pt["escapes"], k, level) for pt in points])
                ax.errorbar(xs, p, yerr=[p - bounds[:, 0], bounds[:, 1] - p], color=colors[rule], marker="o", markersize=2.5, linewidth=1,
                            capsize=1.5, label=f"{rule.replace('_', ' ')}: escape probability [{level:.0%} Wilson]")
                flips = np.array([pt["flips"] / k for pt in points])
                ax.plot(xs, flips, color=colors[rule], linestyle="--", linewidth=0.9, label=f"{rule.replace('_', ' ')}: flip probability")
                for a, b in flip_runs(points):
                    ax.axvspan(xs[a] - step / 2, xs[b] + step / 2, facecolor="none", edgecolor=flip_styles[rule][0], hatch=flip_styles[rule][1],
                               linewidth=0, label=f"{rule.replace('_', ' ')}: flip band (some copy flipped)")
                for a, b in window_runs(result, points):
                    ax.axvspan(xs[a] - step / 2, xs[b] + step / 2, color=colors[rule], alpha=0.08, linewidth=0,
                               label=f"{rule.replace('_', ' ')}: window (escape >= {result['window_level']:g})")
            ax.axhline(result["window_level"], color="0.5", linestyle=":", linewidth=0.8)
            if threshold is not None:
                ax.axvline(threshold, color="0.4", linestyle="-.", linewidth=0.8, label=f"straight out by work and energy ({threshold:.3f})")
            ax.set(xlabel=grid.boundary_axis, title=f"{grid.other_axis()[0]} {other:g}", ylim=(-0.04, 1.04))
        axes[0][0].set_ylabel("probability over the copies")
        handles, names = [], []
        for ax in axes[0]:
            for handle, name in zip(*ax.get_legend_handles_labels(), strict=True):
                if name not in names:
                    handles.append(handle)
                    names.append(name)
        fig.legend(handles, names, loc="upper center", bbox_to_anchor=(0.5, -0.02), ncol=3, fontsize=7, frameon=False)
        fig.suptitle(f"Escape windows of the rules: {grid.title} ({k} copies per value; dotted: {result['window_level']:g})", y=1.04)
        fig.tight_layout()
    return figures.save(fig, folder, f"capability_{grid.name}_windows")


# --- the page -----------------------------------------------------------------------------------------
def _cpu_minutes(result: dict[str, Any]) -> tuple[float, float, float]:
    evaluation = sum(r.get("cpu_seconds") or 0.0 for r in result["rows"]) / 60
    scans = sum(p.get("cpu_seconds") or 0.0 for p in result["scans"]) / 60
    return result["training_cpu_seconds"] / 60, evaluation, scans


def map_lines(result: dict[str, Any], drawn: set[str]) -> list[str]:
    grid, budget = result["map"], result["budget"]
    stats = cell_stats(result)
    training, evaluation, scans = _cpu_minutes(result)
    name = grid.name
    options = "".join(f", {k}={v!r}" for k, v in grid.options.items())
    lines = [f"## {grid.title}", "",
             f"`selfrescue-mj capability --map {name}` ({len(_cells(result))} cells{options}; {budget['seeds']} training seeds of the nominal "
             f"and randomised learners" + (f", {budget['scratch_seeds']} in each cell" if budget["scratch_seeds"] else "") + f", {budget['trials']} trials each; {_copies(result)} copies per "
             f"policy and cell). CPU: training {training:.0f} minutes (the sweep engine's count), the cells' evaluations {evaluation:.0f}, "
             f"the window scans {scans:.0f}; {training + evaluation + scans:.0f} CPU-minutes in all.", ""]
    for figure in (f"capability_{name}", f"capability_{name}_windows"):
        if figure in drawn:
            lines += [f"![{grid.title}](figures/{figure}.png) ([SVG](figures/{figure}.svg))", ""]
    lines += [*count_lines(result, stats), *bound_lines(result, stats), *ice_lines(result, stats), *flip_lines(result, stats),
              *comparison_lines(result), *nominal_lines(result, stats), *scratch_lines(result, stats)]
    scans_text = window_lines(result)
    if scans_text:
        lines += ["", *scans_text, "", *window_findings(result), *agreement_lines(result, stats)]
    lines += table(result, stats)
    return [*lines, ""]


def page_text(results: dict[str, dict[str, Any]], drawn: set[str], made: str) -> str:
    """CAPABILITY.md's text: ``made`` says what made the numbers."""
    first = next(iter(results.values()))
    learner = TrainConfig(**capability.BASE)
    lines = ["# Where self-rescue works", "",
             made + f" Every map is on {', '.join(sorted({r['map'].env_id for r in results.values()}))}. The learners are the paper's "
             f"Q-learner with the {learner.reward} reward (equation (4) read strict) on its defaults ({learner.bins[0]} x {learner.bins[1]}, "
             f"alpha {learner.alpha:g}, gamma {learner.gamma:g}, epsilon {learner.epsilon:g}). Each (policy, cell) runs over the same "
             f"{_copies(first)} perturbed copies of the cell: a start at rest within {first['start_jitter'] * 1000:g} mm of the valley's bottom "
             f"and each of the cell's two options times (1 + e), |e| within {first['option_jitter']:.1%} (drawn once, seed "
             f"{first['perturbation_seed']}). A copy escapes, flips the rover over, or neither within the step cap of "
             f"{first['budget']['max_steps']} decisions. Probabilities are the fraction of copies, with {first['confidence']:.0%} Wilson intervals; a "
             "learned policy's cell pools its trained policies' copies (those policies given), and comparisons between learned policies "
             "resample the training seeds, not the cells, which share them.", "",
             "Policies: " + "; ".join(f"*{p}* {POLICY_WORDS[p]}" for p in capability.POLICIES
                                      if any(row["policy"] == p for r in results.values() for row in r["rows"])) + ".", ""]
    for result in results.values():
        lines += map_lines(result, drawn)
    return "\n".join(lines).rstrip("\n") + "\n"


# --- through docs/data ----------------------------------------------------------------------------------
def _order(row: dict[str, Any]) -> tuple:
    return (capability.POLICIES.index(row["policy"]), int(row["seed"]), float(row["row"]), float(row["column"]))


def data_of(results: dict[str, dict[str, Any]], *, quick: bool) -> dict[str, dict[str, Any]]:
    """Each map as a study of docs/data: its rows, window scans, copies and sizes."""
    command = COMMAND + (" --quick" if quick else "")
    out = {}
    for name, result in results.items():
        scans = sorted(result["scans"], key=lambda p: (p["rule"], p["other"], p["value"]))
        extra = {"map": name, "quick": quick, "budget": asdict(result["budget"]), "copies": result["copies"],
                 "start_jitter": capability.START_JITTER, "option_jitter": capability.OPTION_JITTER,
                 "perturbation_seed": capability.PERTURBATION_SEED, "confidence": capability.CONFIDENCE,
                 "window_level": capability.LEVEL,
                 "training_cpu_seconds": round(result["training_cpu_seconds"], 1),
                 "scans": {"columns": list(capability.SCAN_COLUMNS), "rows": [[p[c] for c in capability.SCAN_COLUMNS] for p in scans]}}
        out[f"capability_{name}"] = study(sorted(result["rows"], key=_order), command=command, columns=capability.ROW_COLUMNS,
                                          envs=[result["map"].env_id], description=f"capability: {result['map'].title}", extra=extra)
    return out


def results_from_data(data: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """The maps' results as the page reads them, from the data (maps without data left out)."""
    results = {}
    for name in capability.MAPS:
        store = data.get(f"capability_{name}")
        if store is None:
            continue
        extra = store["extra"]
        scans = [dict(zip(extra["scans"]["columns"], values, strict=True)) for values in extra["scans"]["rows"]]
        results[name] = {"map": capability.map_of(name, extra["quick"]), "rows": rows_of(store), "scans": scans,
                         "provenance": store["provenance"], **{k: extra[k] for k in ("budget", "copies", "start_jitter", "option_jitter",
                                                                                      "perturbation_seed", "confidence", "window_level",
                                                                                      "training_cpu_seconds")}}
    return results


def write_capability_from_data(docs: Path, data: dict[str, dict[str, Any]]) -> list[Path]:
    """CAPABILITY.md and its figures from docs/data; the paths written (none without capability data)."""
    results = results_from_data(data)
    if not results:
        return []
    figdir = Path(docs) / "figures"
    paths: list[Path] = []
    for result in results.values():
        paths += draw(result, cell_stats(result), figdir)
    made = ("Computed by `reproduce_from_data` from docs/data: " + "; ".join(
        f"[capability_{name}.json](data/capability_{name}.json) (`{r['provenance']['command']}`, code {r['provenance']['code']}, "
        f"{r['provenance']['date']})" for name, r in results.items()) + ".")
    absent = [name for name in capability.MAPS if name not in results]
    if absent:
        made += " Maps with no data in docs/data at this commit, so not on this page: " + ", ".join(absent) + "."
    drawn = {p.stem for p in paths}
    path = Path(docs) / "CAPABILITY.md"
    write_text_atomic(path, page_text(results, drawn, made))
    return [path, *paths]


def write_from_results(docs: Path, results: dict[str, dict[str, Any]], *, quick: bool) -> list[Path]:
    """Keep the maps in docs/data, then write the page and figures from all the data there (the CLI's --docs)."""
    for name, values in data_of(results, quick=quick).items():
        write_study(docs, name, values)
    return write_capability_from_data(docs, load_data(docs))
