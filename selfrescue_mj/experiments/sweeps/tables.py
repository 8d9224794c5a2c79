"""What a sweep's results say: runs grouped by grid point, medians with bootstrap intervals, censored first escapes, pivots and the reward comparison."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from selfrescue_mj.core.stats import bootstrap_median_ci, format_censored, permutation_p_value
from selfrescue_mj.experiments.sweeps.spec import SweepSpec

INTEGER_COLUMNS = ("bins_x", "bins_v", "episodes", "max_steps", "seed", "stop_at_first_escape", "starts", "escapes", "trials", "steps",
                   "first_escape", "bottom_escaped", "bottom_steps", "timesteps", "probe", "first_escape_steps", "greedy_escape_steps")
FLOAT_COLUMNS = ("alpha", "gamma", "epsilon", "q_init", "success_rate", "mean_steps", "median_steps", "wall_seconds", "cpu_seconds")
SUMMARY_SEED = 0
"""Seeds the bootstrap and permutation resampling, so a table prints the same every time."""


def typed(rows: Sequence[dict[str, str]]) -> list[dict[str, Any]]:
    """Rows as read from results.csv, with numbers as numbers and empty cells as None."""
    out = []
    for row in rows:
        r: dict[str, Any] = dict(row)
        for key in INTEGER_COLUMNS:
            r[key] = int(row[key]) if row.get(key, "") != "" else None
        for key in FLOAT_COLUMNS:
            r[key] = float(row[key]) if row.get(key, "") != "" else None
        r["bins"] = r["bins_x"] if r["bins_x"] == r["bins_v"] else (r["bins_x"], r["bins_v"])
        out.append(r)
    return out


def censored_trials(runs: Sequence[dict[str, Any]]) -> np.ndarray:
    """Trials to the first escape per run; a run that never escaped counts as its budget + 1
    (censored: a median at that value is a lower bound)."""
    return np.array([r["first_escape"] if r["first_escape"] is not None else r["episodes"] + 1 for r in runs], dtype=float)


def summarise(runs: Sequence[dict[str, Any]], rng: np.random.Generator) -> dict[str, Any]:
    """Trials to the first escape over a cell's runs (median, 95% bootstrap interval, runs that
    never escaped) and, for evaluated runs, the greedy policies' escapes."""
    trials = censored_trials(runs)
    low, high = bootstrap_median_ci(trials, rng)
    out = {"runs": len(runs), "median_trials_to_first_escape": float(np.median(trials)), "ci95": [low, high],
           "never_escaped": int(sum(r["first_escape"] is None for r in runs)), "trials": trials.tolist()}
    evaluated = [r for r in runs if r["bottom_steps"] is not None]
    if evaluated:
        out.update(greedy_escapes_from_bottom=int(sum(r["bottom_escaped"] for r in evaluated)),
                   median_greedy_bottom_steps=float(np.median([r["bottom_steps"] for r in evaluated])),
                   median_success_rate=float(np.median([r["success_rate"] for r in evaluated])))
    return out


def _key(row: dict[str, Any], axes: Sequence[str]) -> tuple:
    return tuple(row[a] for a in axes)


def group(rows: Sequence[dict[str, Any]], axes: Sequence[str], values: dict[str, Sequence] | None = None) -> dict[tuple, list[dict[str, Any]]]:
    """Runs by their values of ``axes``, each group's runs in the order of their task keys, not
    of the results file (which depends on the order runs finished in, so on the backend and
    --jobs: a bootstrap over the same runs in another order gives another interval); the groups
    in the order of ``values`` (the grid's values of each axis) where given, else in the order
    they first appear."""
    groups: dict[tuple, list[dict[str, Any]]] = {}
    for row in rows:
        groups.setdefault(_key(row, axes), []).append(row)
    for runs in groups.values():
        runs.sort(key=lambda r: r.get("task", ""))
    if values is not None:
        def rank(key: tuple) -> tuple:
            return tuple(list(values[a]).index(v) if v in values[a] else len(values[a]) for a, v in zip(axes, key, strict=True))

        groups = dict(sorted(groups.items(), key=lambda item: rank(item[0])))
    return groups


def _fmt(x: float) -> str:
    return f"{x:g}"


def cell_text(summary: dict[str, Any]) -> str:
    """``median [low, high]``, and how many runs never escaped when some did not."""
    low, high = summary["ci95"]
    text = f"{_fmt(summary['median_trials_to_first_escape'])} [{_fmt(low)}, {_fmt(high)}]"
    return text + (f" ({summary['never_escaped']} never)" if summary["never_escaped"] else "")


def with_grid_options(spec: SweepSpec, rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """The rows with each of the spec's grid options that results.csv has no column for (lam,
    select_every, select_from, sensing, an env option, ...) taken from their task's config, so that
    a table can be drawn along any axis the sweep varied."""
    names = {name for options in spec.grid for name in options}
    missing = sorted(name for name in names if rows and name not in rows[0])
    if not missing:
        return list(rows)
    configs = {task.key: task.config for task in spec.tasks()}

    def value(config, name):
        return getattr(config, name) if hasattr(config, name) else config.env_kwargs.get(name)

    return [{**row, **{name: value(configs[row["task"]], name) for name in missing}} for row in rows]


def _in_grid(row: dict[str, Any], options: dict[str, tuple]) -> bool:
    return all(row[name] in values for name, values in options.items() if name in row)


def sweep_tables(spec: SweepSpec, rows: Sequence[dict[str, Any]], rows_axis: str | None = None, columns_axis: str | None = None) -> list[str]:
    """The results as text: per grid of the spec, tables of median trials to the first escape
    [95% CI], one row per value of ``rows_axis`` and one column per value of ``columns_axis``,
    a table for each combination of the other swept options. Without axes, one line per cell."""
    rng = np.random.default_rng(SUMMARY_SEED)
    rows = with_grid_options(spec, rows)
    budget = sorted({r["episodes"] for r in rows})
    lines = [f"median trials to the first escape [95% bootstrap CI] over {spec.seeds} seeds; a run that never escaped "
             f"counts as its budget + 1 (budget: {', '.join(map(str, budget))} trials)"]
    rows_axis = rows_axis or spec.view.get("rows")
    columns_axis = columns_axis or spec.view.get("columns")
    for options in spec.grid:
        varying = [name for name, values in options.items() if len(values) > 1]
        mine = [r for r in rows if _in_grid(r, options)]
        if not mine:
            continue
        r_axis = rows_axis if rows_axis in varying else None
        c_axis = columns_axis if columns_axis in varying else next((a for a in reversed(varying) if a not in (r_axis, "reward")), None)
        if r_axis is None or c_axis is None or r_axis == c_axis:
            for key, cell in group(mine, varying, options).items():
                lines.append("  ".join(f"{a}={v}" for a, v in zip(varying, key, strict=True)) + f": {cell_text(summarise(cell, rng))}")
            continue
        others = [a for a in varying if a not in (r_axis, c_axis)]
        fixed = ", ".join(f"{a} {options[a][0]}" for a in options if a not in varying)
        for key, part in group(mine, others, options).items():
            title = ", ".join(f"{a} {v}" for a, v in zip(others, key, strict=True))
            lines.append("")
            lines.append(f"{title}{'; ' if title and fixed else ''}{fixed}:")
            columns = list(options[c_axis])
            cells = group(part, (r_axis, c_axis), options)
            texts = {k: cell_text(summarise(v, rng)) for k, v in cells.items()}
            width = max([len(t) for t in texts.values()] + [len(f"{c_axis} {c}") for c in columns])
            lines.append(f"{r_axis:>6} " + " ".join(f"{c_axis + ' ' + str(c):>{width}}" for c in columns))
            for r_value in options[r_axis]:
                lines.append(f"{r_value!s:>6} " + " ".join(f"{texts.get((r_value, c), '-'):>{width}}" for c in columns))
    return lines


def cell_summaries(spec: SweepSpec, rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Every grid point's summary with its option values, for JSON."""
    rng = np.random.default_rng(SUMMARY_SEED)
    rows = with_grid_options(spec, rows)
    out = []
    for options in spec.grid:
        varying = list(options)
        for key, cell in group([r for r in rows if _in_grid(r, options)], varying, options).items():
            out.append({**dict(zip(varying, key, strict=True)), **summarise(cell, rng)})
    return out


def compare_rewards(rows: Sequence[dict[str, Any]], minimum_time: int | None = None) -> dict[str, Any]:
    """The paper's claim: per reward, trials to the first escape and the greedy policies; the
    permutation p-value that the heuristic needs fewer trials than the standard reward, and
    that each other reward's greedy policy escapes in fewer steps than the heuristic's.
    ``minimum_time`` (the fastest escape from the bottom, where known) adds the slowdown over it."""
    rng = np.random.default_rng(SUMMARY_SEED)
    by_reward = group(rows, ("reward",))
    by_reward = dict(sorted(by_reward.items()))  # the rewards' order, not the file's: the resampling draws in this order
    summary: dict[str, Any] = {} if minimum_time is None else {"minimum_time_bottom_steps": minimum_time}
    trials = {}
    for (reward,), runs in by_reward.items():
        trials[reward] = censored_trials(runs)
        summary[reward] = summarise(runs, rng)
        if minimum_time is not None and "median_greedy_bottom_steps" in summary[reward]:
            summary[reward]["median_slowdown_over_minimum_time"] = summary[reward]["median_greedy_bottom_steps"] / minimum_time - 1.0
    if {"heuristic", "standard"} <= set(trials):
        summary["p_heuristic_escapes_in_fewer_trials"] = permutation_p_value(trials["heuristic"], trials["standard"], rng)
    if ("heuristic",) in by_reward and all(r["bottom_steps"] is not None for r in rows):
        baseline = [r["bottom_steps"] for r in by_reward[("heuristic",)]]
        for (reward,), runs in by_reward.items():
            if reward != "heuristic":
                summary[f"p_{reward}_policy_faster_than_heuristic"] = permutation_p_value([r["bottom_steps"] for r in runs], baseline, rng)
    return summary


def seed_table(runs: Sequence[dict[str, Any]], rocking_bottom_steps: int | None = None) -> list[str]:
    """One line per run of a reward: first escape, greedy escape from the bottom, success and mean steps from the starts
    (written "> x" where a start did not get out and entered the mean at its step cap)."""
    lines = [f"{'seed':>6} {'first escape':>12} {'bottom steps':>12} {'success':>8} {'mean steps':>10}"
             + (f" {'rocking bottom':>14}" if rocking_bottom_steps is not None else "") + f" {'wall s':>7}"]
    for r in sorted(runs, key=lambda r: r["seed"]):
        bottom = r["bottom_steps"] if r["bottom_escaped"] else "fail"
        mean = format_censored((r["mean_steps"], r["success_rate"] < 1.0), 1)
        line = f"{r['seed']:>6} {r['first_escape']!s:>12} {bottom!s:>12} {r['success_rate']:>8.2f} {mean:>10}"
        if rocking_bottom_steps is not None:
            line += f" {rocking_bottom_steps:>14}"
        lines.append(line + f" {r['wall_seconds']:>7.1f}")
    return lines
