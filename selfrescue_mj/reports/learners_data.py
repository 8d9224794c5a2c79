"""The field's learners on RESULTS.md, through docs/data: their runs kept as data, and their section written from it with censored runs shown as censored."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from selfrescue_mj.core.rewards import TUNED_ON_PAPER_SEEDS
from selfrescue_mj.core.stats import censored_median_ci, format_censored_ci, median_ci
from selfrescue_mj.envs import CONTINUOUS_ENV_IDS, PAPER_ENV_ID
from selfrescue_mj.experiments import comparison
from selfrescue_mj.experiments.near_optimal import TUNING_SEEDS, seed_span
from selfrescue_mj.experiments.sweeps.tables import SUMMARY_SEED
from selfrescue_mj.learners.deep import DEFAULT_TIMESTEPS, ZOO_CONTINUOUS_TIMESTEPS
from selfrescue_mj.reports.data import rows_of, study
from selfrescue_mj.training.config import LEARNER_CONFIGS, TrainConfig

ENV_WORDS = {"paper": "the paper's model (PaperMountainCar-v0)", "rover": "the MuJoCo rover (PitEscape-v1)"}


def learners_studies(out: Path, backend, *, quick: bool, progress: bool, envs: Sequence[str], command: str,
                     log: Callable[[str], None], deep: bool | None = None, continuous: bool = False) -> dict[str, dict[str, Any]]:
    """Run (or resume) the comparison on each env, against the fastest escape reproduce found (kept
    in ``out``); its data (runs, single lives, learning curves, with ``continuous`` the throttles
    beside bang-bang's) by file name."""
    from selfrescue_mj.envs import SHORT_NAMES
    from selfrescue_mj.experiments.paper import cached_minimum_time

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
        minimum = cached_minimum_time(out / f"min_time_{env}.json", SHORT_NAMES[env], quick)[0]
        result = comparison.compare(env, out / f"learners_{env}", backend, quick=quick, deep=deep, continuous=continuous and deep,
                                    progress=progress, minimum_actions=minimum, full_observation=env == "rover")
        curves = {name: {k: np.asarray(v).tolist() for k, v in c.items()} for name, c in result["curves"].items()}
        extra = {"curves": curves, "minimum_time": result["minimum_time"], "deep": deep}
        if result["throttles"]:  # only where the continuous learners ran: the data of earlier runs stay as they were
            extra.update(throttles=result["throttles"], bang_bang_u=result["bang_bang_u"])
        data[f"learners_{env}"] = study(result["rows"], command=command, description="the field's learners and their single lives",
                                        extra=extra)
    return data


def _censored(values, censored) -> str:
    if not len(values):
        return "-"
    return format_censored_ci(censored_median_ci(values, censored, np.random.default_rng(SUMMARY_SEED)))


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
    first = "- (16 envs at once)" if comparison.in_parallel(runs[0]) else _censored(trials, never)
    return (f"| {name} | {len(runs)} | {first} | {_censored(steps, never)} | {_censored(greedy, greedy_never)} | "
            f"{_censored(bottom, failed)}; {len(runs) - sum(failed)}/{len(runs)} escape | {success[0]:.2f} [{success[1]:.2f}, {success[2]:.2f}] | "
            f"{np.median([r['cpu_seconds'] for r in runs]):,.2f} |")


def learners_section(data: dict[str, dict[str, Any]]) -> list[str]:
    """The comparison's section: per env with data, its table, figure and single lives."""
    lines = ["## The field's learners on the same benchmark", "",
             "Every method trains from the bottom at rest with the same reset seeds, is probed during training (its greedy policy from "
             "the bottom) and evaluated alike after it; the methods and their settings are `selfrescue_mj/experiments/comparison.py`'s. "
             "A run that never did a thing is censored at what it ran, and a median it enters is written \"> x\", a lower bound (see "
             "the top of the page). `reproduce` runs it; alone, it is `selfrescue-mj learners --env ENV`.", ""]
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
        lines += [budget_words(trained), ""]
        lines += ["| method | runs | trials to 1st escape | env steps to 1st escape | env steps until greedy escapes | greedy steps "
                  f"from bottom (fastest found {minimum}) | success from the starts | CPU s per run |", "|---|---|---|---|---|---|---|---|"]
        for name, runs in comparison.by_method(trained).items():
            lines.append(_row(name, runs))
        lines += ["", *tuning_note(trained), *repeat_note(trained)]
        lines += [f"![Learning curves of the field's learners on {words}](figures/learners_{env}.png) ([SVG](figures/learners_{env}.svg))", ""]
        if not store["extra"].get("deep", True):
            lines += ["The deep learners (DQN, PPO) have no data here: this run left them out.", ""]
        lines += throttle_lines(env, words, store, rows)
        lines += ["Single life, each method learning from scratch in one unbroken attempt:", "",
                  "| method | lives | budget, decisions | decisions to get out: median [95% CI] | never got out within it |",
                  "|---|---|---|---|---|"]
        for name, runs in comparison.by_method(lives).items():
            values = [_budget(r) if r["first_escape"] is None else r["first_escape_steps"] for r in runs]
            never = [r["first_escape"] is None for r in runs]
            budgets = sorted({_budget(r) for r in runs})  # one per method; a range if its lives had several
            budget = f"{budgets[0]:,}" if len(budgets) == 1 else f"{budgets[0]:,} to {budgets[-1]:,}"
            lines.append(f"| {name} | {len(runs)} | {budget} | {_censored(values, never)} | {sum(never)} |")
        lines.append("")
    return lines


OUTCOME = ("first_escape", "first_escape_steps", "steps", "greedy_escape_steps", "bottom_escaped", "bottom_steps")
"""The columns of a run that say how its training went and what it learned from the bottom: two runs
equal in all of them trained alike (their evaluations from random starts still differ, the starts
being drawn with the seed)."""


def repeat_note(runs: Sequence[dict[str, Any]]) -> list[str]:
    """A line naming the methods some of whose seeds repeat another seed's run outcome for outcome
    (so their runs are fewer than their seeds and their intervals a little narrow), and a blank
    line after it; nothing where every run is distinct."""
    repeated = []
    for name, mine in comparison.by_method(runs).items():
        # A run that never escaped has every column at its cap: two such runs share no training, only the cap.
        escaped = [r for r in mine if r["first_escape"] is not None or r["bottom_escaped"]]
        distinct = len(mine) - len(escaped) + len({tuple(r.get(c) for c in OUTCOME) for r in escaped})
        if distinct < len(mine):
            repeated.append(f"{name} {distinct} of {len(mine)}")
    if not repeated:
        return []
    return ["Distinct trainings, where some seeds repeat another seed's training in every column of it (first escape, decisions, "
            "greedy escape from the bottom): " + "; ".join(repeated) + ". Those seeds trained alike, so the method's intervals count "
            "some trainings twice and are a little narrow.", ""]


def tuning_note(runs: Sequence[dict[str, Any]]) -> list[str]:
    """A line saying which rows run a reward tuned on the paper model's tuning seeds on some of
    those seeds (so are not held out), and a blank line after it; nothing where none does."""
    tuned = [r for r in runs if r["env_id"] == PAPER_ENV_ID and r["reward"] in TUNED_ON_PAPER_SEEDS and r["seed"] < TUNING_SEEDS["paper"]]
    if not tuned:
        return []
    rewards = sorted({r["reward"] for r in tuned})
    return [f"The weights of the {' and '.join(rewards)} reward{'s' if len(rewards) > 1 else ''} were chosen on the paper model's seeds "
            f"{seed_span(0, TUNING_SEEDS['paper'])}, and {len({r['seed'] for r in tuned})} of these runs' seeds are among them: "
            f"{'those rows are' if len(rewards) > 1 else 'its row is'} on tuning seeds, not held out.", ""]


def budget_words(trained: Sequence[dict[str, Any]]) -> str:
    """What the comparison's runs were given: the tabular methods' trials and their step cap, the deep learners' env steps."""
    tabular = [r for r in trained if r["learner"] in LEARNER_CONFIGS]
    trials = sorted({r["episodes"] for r in tabular})
    caps = sorted({r["max_steps"] for r in tabular})
    words = (f"The tabular methods train for {' or '.join(f'{t:,}' for t in trials)} trials of at most "
             f"{' or '.join(f'{c:,}' for c in caps)} decisions each" if tabular else "")
    budgets: dict[str, set[int]] = {}
    zoo: dict[str, int] = {}  # a throttle learner's RL Zoo budget, where it ran fewer steps than that
    for r in trained:
        if r["learner"] not in LEARNER_CONFIGS:
            name, steps = comparison.method_name(r), r["timesteps"] or DEFAULT_TIMESTEPS
            budgets.setdefault(name, set()).add(steps)
            if r["env_id"] in CONTINUOUS_ENV_IDS and steps < ZOO_CONTINUOUS_TIMESTEPS[r["learner"]]:
                zoo[name] = ZOO_CONTINUOUS_TIMESTEPS[r["learner"]]
    if budgets:
        # Items apart by semicolons: a method's name may hold a comma ("PPO, throttle").
        words += (("; " if words else "") + "the deep learners for a budget of env steps: "
                  + "; ".join(f"{name} {' or '.join(f'{b:,}' for b in sorted(b))}"
                              + (f" ({max(b) / zoo[name]:.0%} of the RL Zoo's {zoo[name]:,})" if name in zoo else "")
                              for name, b in budgets.items()))
    return words + "."


def throttle_lines(env: str, words: str, store: dict[str, Any], rows: Sequence[dict[str, Any]]) -> list[str]:
    """The continuous learners against bang-bang control (``comparison.bang_bang``): a table, a
    sentence per method and the figure; a note where they did not run."""
    extra = store["extra"]
    if "throttles" not in extra:
        return ["SAC, TD3 and PPO on the throttle have no data here: `selfrescue-mj learners --continuous` (or `reproduce`) runs them.", ""]
    minimum = extra["minimum_time"]
    found = comparison.bang_bang(extra["throttles"], rows, minimum, np.random.default_rng(SUMMARY_SEED))
    full, share = comparison.FULL_THROTTLE, comparison.BANG_BANG_SHARE
    coasting = sum(u == 0 for u in extra["bang_bang_u"])
    found_is = "bang-bang" if not coasting else f"bang-bang but for {coasting} decision{'s' if coasting > 1 else ''} of coasting (u = 0)"
    lines = [f"For a throttle bounded in [-1, 1] the time-optimal control is bang-bang wherever it is not singular (Pontryagin's "
             f"principle), and the fastest escape found is {found_is}. "
             f"How the throttle learners' greedy control from the bottom compares (full throttle: |u| >= {full}; a policy is called "
             f"bang-bang when the 95% interval of its median share of such decisions is at {share:.0%} or more):", "",
             "| method | runs | decisions at full throttle: median [95% CI] | runs at "
             f"{share:.0%} or more | decisions near zero (abs(u) <= {comparison.IDLE_THROTTLE}) | greedy escapes from the bottom | "
             f"greedy decisions over the fastest found ({minimum}) |",
             "|---|---|---|---|---|---|---|"]
    for f in found:
        lines.append(f"| {f['method']} | {f['runs']} | {_percent_ci(f['share'])} | {f['bang_bang_runs']} | {_percent_ci(f['idle'])} | "
                     f"{f['escapes']} of {f['runs']} | {format_censored_ci(f['over_minimum'], 2)} |")
    lines += ["", *(f"- {line}" for line in throttle_findings(found))]
    lines += ["", f"![The throttle learners' control against bang-bang on {words}](figures/learners_throttle_{env}.png) "
              f"([SVG](figures/learners_throttle_{env}.svg))", ""]
    return lines


def throttle_findings(found: Sequence[dict[str, Any]]) -> list[str]:
    """A sentence per method of ``comparison.bang_bang``'s findings: its share at full throttle and what it makes of it."""
    words_of = {"bang-bang": "its control is bang-bang", "not bang-bang": "its control is not bang-bang",
                "undecided": "whether its control is bang-bang is undecided (the interval crosses the line)"}
    def still(f: dict[str, Any]) -> str:  # where nearly every decision holds the throttle near zero, by the same rule
        if f["idle"][1] < comparison.BANG_BANG_SHARE:
            return ""
        return (f" It holds the throttle near zero (|u| <= {comparison.IDLE_THROTTLE}) in {_percent_ci(f['idle'])} of them: it "
                "stands still, which the continuous reward (-0.1 u^2 a step) charges next to nothing for.")

    return [f"{f['method']}: full throttle in {_percent_ci(f['share'])} of its greedy decisions, so {words_of[f['verdict']]}; "
            f"{f['escapes']} of {f['runs']} greedy policies escape from the bottom." + still(f) for f in found]


def _percent_ci(value: tuple[float, float, float]) -> str:
    return f"{value[0]:.0%} [{value[1]:.0%}, {value[2]:.0%}]"


def draw_learners(data: dict[str, dict[str, Any]], figdir: Path) -> dict[str, list[Path]]:
    """The learners' learning curves by environment steps, per env with data."""
    from selfrescue_mj.viz import figures

    drawn = {}
    for env in ENV_WORDS:
        store = data.get(f"learners_{env}")
        if store is None:
            continue
        kept = store["extra"]["curves"]
        curves = {name: {k: np.asarray(v) for k, v in kept[name].items()} for name in comparison.ordered_names() if name in kept}
        cap = max((r["max_steps"] for r in rows_of(store) if r["episodes"] > 1), default=TrainConfig.max_steps)  # the trials' cap, not a single life's
        words = "paper's model" if env == "paper" else "MuJoCo rover"
        drawn[f"learners_{env}"] = figures.save(figures.learning_by_steps(curves, f"The field's learners on the {words}: learning curves", cap),
                                                figdir, f"learners_{env}")
        if "throttles" in store["extra"]:
            figure = comparison.throttle_figure(store["extra"]["throttles"], store["extra"]["bang_bang_u"], words)
            drawn[f"learners_throttle_{env}"] = figures.save(figure, figdir, f"learners_throttle_{env}")
    return drawn
