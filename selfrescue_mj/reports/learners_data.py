"""The field's learners on RESULTS.md, through docs/data: their runs kept as data, and their section written from it with censored runs shown as censored."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from selfrescue_mj.core.stats import censored_median_ci, format_censored_ci, median_ci
from selfrescue_mj.experiments import comparison
from selfrescue_mj.experiments.sweeps.tables import SUMMARY_SEED
from selfrescue_mj.reports.data import rows_of, study

ENV_WORDS = {"paper": "the paper's model (PaperMountainCar-v0)", "rover": "the MuJoCo rover (PitEscape-v1)"}


def learners_studies(out: Path, backend, *, quick: bool, progress: bool, envs: Sequence[str], command: str,
                     log: Callable[[str], None], minimum: dict[str, int], deep: bool | None = None) -> dict[str, dict[str, Any]]:
    """Run (or resume) the comparison on each env; its data (runs, single lives, learning curves) by file name."""
    if deep is None:
        from selfrescue_mj.core.errors import SetupError

        try:
            from selfrescue_mj.learners.deep import check_installed

            check_installed()
            deep = True
        except SetupError as err:
            log(f"the deep learners are left out: {err}")
            deep = False
    data = {}
    for env in envs:
        log(f"the field's learners ({env})")
        result = comparison.compare(env, out / f"learners_{env}", backend, quick=quick, deep=deep, progress=progress,
                                    minimum_time=minimum.get(env), full_observation=env == "rover")
        curves = {name: {k: np.asarray(v).tolist() for k, v in c.items()} for name, c in result["curves"].items()}
        data[f"learners_{env}"] = study(result["rows"], command=command, description="the field's learners and their single lives",
                                        extra={"curves": curves, "minimum_time": result["minimum_time"], "deep": deep})
    return data


def _censored(values, censored) -> str:
    if not len(values):
        return "-"
    return format_censored_ci(censored_median_ci(values, censored, np.random.default_rng(SUMMARY_SEED)))


def _by_method(rows: Sequence[dict[str, Any]]) -> dict[str, list[dict[str, Any]]]:
    groups: dict[str, list[dict[str, Any]]] = {}
    for row in rows:
        groups.setdefault(comparison.method_name(row), []).append(row)
    return groups


def _budget(row: dict[str, Any]) -> int:
    """A single life's budget: its step cap, and a deep learner's environment steps where fewer."""
    return min(row["max_steps"], row["timesteps"]) if row.get("timesteps") else row["max_steps"]


def _row(name: str, runs: Sequence[dict[str, Any]]) -> str:
    trials = [r["trials"] if r["first_escape"] is None else r["first_escape"] for r in runs]
    never = [r["first_escape"] is None for r in runs]
    steps = [r["steps"] if r["first_escape_steps"] is None else r["first_escape_steps"] for r in runs]
    greedy = [r["steps"] if r.get("greedy_escape_steps") is None else r["greedy_escape_steps"] for r in runs]
    greedy_never = [r.get("greedy_escape_steps") is None for r in runs]
    bottom = [r["bottom_steps"] for r in runs]
    failed = [not r["bottom_escaped"] for r in runs]
    success = median_ci([r["success_rate"] for r in runs], np.random.default_rng(SUMMARY_SEED))
    first = "- (16 envs at once)" if runs[0]["learner"] in comparison.PARALLEL else _censored(trials, never)
    return (f"| {name} | {len(runs)} | {first} | {_censored(steps, never)} | {_censored(greedy, greedy_never)} | "
            f"{_censored(bottom, failed)}; {len(runs) - sum(failed)}/{len(runs)} escape | {success[0]:.2f} [{success[1]:.2f}, {success[2]:.2f}] | "
            f"{np.median([r['cpu_seconds'] for r in runs]):,.2f} |")


def learners_section(data: dict[str, dict[str, Any]]) -> list[str]:
    """The comparison's section: per env with data, its table, figure and single lives."""
    lines = ["## The field's learners on the same benchmark", "",
             "Every method trains from the bottom at rest with the same reset seeds, is probed during training (its greedy policy from "
             "the bottom) and evaluated alike after it; the methods and their settings are `selfrescue_mj/experiments/comparison.py`'s. "
             "A run that never did a thing is censored at what it ran (\"> budget\"). Command: `selfrescue-mj learners --env ENV`.", ""]
    for env, words in ENV_WORDS.items():
        lines += [f"### {words}", ""]
        if f"learners_{env}" not in data:
            lines += ["*No learners data in docs/data at this commit.*", ""]
            continue
        store = data[f"learners_{env}"]
        rows = rows_of(store)
        trained = [r for r in rows if r["episodes"] > 1]
        lives = [r for r in rows if r["episodes"] == 1]
        minimum = store["extra"]["minimum_time"]
        lines += ["| method | runs | trials to 1st escape | env steps to 1st escape | env steps until greedy escapes | greedy steps "
                  f"from bottom (fastest found {minimum}) | success from the starts | CPU s per run |", "|---|---|---|---|---|---|---|---|"]
        for name, runs in _by_method(trained).items():
            lines.append(_row(name, runs))
        lines += ["", f"![Learning curves of the field's learners on {words}](figures/learners_{env}.png) ([SVG](figures/learners_{env}.svg))", ""]
        if not store["extra"].get("deep", True):
            lines += ["The deep learners (DQN, PPO) have no data here: this run left them out.", ""]
        lines += ["Single life, each method learning from scratch in one unbroken attempt:", "",
                  "| method | lives | decisions to get out: median [95% CI] | never got out |", "|---|---|---|---|"]
        for name, runs in _by_method(lives).items():
            values = [_budget(r) if r["first_escape"] is None else r["first_escape_steps"] for r in runs]
            never = [r["first_escape"] is None for r in runs]
            lines.append(f"| {name} | {len(runs)} | {_censored(values, never)} | {sum(never)} |")
        lines.append("")
    return lines


def draw_learners(data: dict[str, dict[str, Any]], figdir: Path) -> dict[str, list[Path]]:
    """The learners' learning curves by environment steps, per env with data."""
    from selfrescue_mj.viz import figures

    drawn = {}
    for env in ENV_WORDS:
        store = data.get(f"learners_{env}")
        if store is None:
            continue
        curves = {name: {k: np.asarray(v) for k, v in c.items()} for name, c in store["extra"]["curves"].items()}
        cap = rows_of(store)[0]["max_steps"]
        words = "paper's model" if env == "paper" else "MuJoCo rover"
        drawn[f"learners_{env}"] = figures.save(figures.learning_by_steps(curves, f"The field's learners on the {words}: learning curves", cap),
                                                figdir, f"learners_{env}")
    return drawn
