"""docs/RESULTS.md and its figures, from docs/data alone: every table and every sentence that states a finding is computed from the data, with its condition."""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from selfrescue_mj.core.dynamics import paper_step
from selfrescue_mj.core.files import write_text_atomic
from selfrescue_mj.core.grid import PaperGrid
from selfrescue_mj.core.rewards import get_reward
from selfrescue_mj.core.stats import (
    censored_median,
    censored_median_ci,
    format_censored,
    format_censored_ci,
    format_p,
    goal_verdict,
    holm,
    kaplan_meier,
    median_ci,
    permutation_test,
)
from selfrescue_mj.core.terrain import START_RANGE, V_MAX, X_BOTTOM, X_GOAL, X_MIN
from selfrescue_mj.experiments.near_optimal import GOALS, TUNING_SEEDS, interval, seed_span
from selfrescue_mj.experiments.paper import BREADTH_FIRST
from selfrescue_mj.experiments.sweeps.tables import SUMMARY_SEED
from selfrescue_mj.reports.data import DATA_DIR, rows_of
from selfrescue_mj.reports.learners_data import draw_learners, learners_section, tuning_note
from selfrescue_mj.training.optimal import REFERENCE_STARTS

READING_WORDS = {"heuristic": 'strict, "> 0"', "heuristic_geq": '">= 0"'}
"""Equation (4)'s two readings of its lost signs, as the page names them."""
READINGS = tuple(READING_WORDS)
ENV_WORDS = {"paper": "the paper's model (PaperMountainCar-v0)", "rover": "the MuJoCo rover (PitEscape-v1)"}
LEVEL = 0.05
"""The significance level of the page's tests, after Holm's correction over all of them."""
RESAMPLES = 20_000
"""Permutations per test."""
EARLY_TRIALS = 2
"""Fig. 4 counts the cells whose median first escape comes within this many trials."""
OTHER_PAGES = ("near_optimal_", "capability_")
"""The data files of NEAR_OPTIMAL.md and CAPABILITY.md, which this page does not use."""


# --- reading the data ------------------------------------------------------------------------------
def _by(rows: Sequence[dict[str, Any]], **where) -> list[dict[str, Any]]:
    return [r for r in rows if all(r.get(k) == v for k, v in where.items())]


def first_push(minimum: dict[str, Any]) -> str:
    """Which way a minimum-time study's fastest escape pushes first ("left" or "right"), from the
    sign of its first velocity away from rest."""
    v = next(v for v in minimum["curves"]["fastest escape found"]["v"] if v)
    return "right" if v > 0 else "left"


def first_escapes(runs: Sequence[dict[str, Any]]) -> tuple[np.ndarray, np.ndarray]:
    """Trials to the first escape and which runs are censored (never escaped: the trials they ran)."""
    censored = np.array([r["first_escape"] is None for r in runs], dtype=bool)
    values = np.array([r["episodes"] if r["first_escape"] is None else r["first_escape"] for r in runs], dtype=float)
    return values, censored


def greedy_bottom(runs: Sequence[dict[str, Any]]) -> tuple[np.ndarray, np.ndarray]:
    """The greedy policy's decisions from the bottom and which never got out (censored at the step cap)."""
    censored = np.array([not r["bottom_escaped"] for r in runs], dtype=bool)
    return np.array([r["bottom_steps"] for r in runs], dtype=float), censored


def _ci(values, censored, digits: int | None = None) -> str:
    if len(values) == 0:
        return "-"
    return format_censored_ci(censored_median_ci(values, censored, np.random.default_rng(SUMMARY_SEED)), digits)


def _g(x: float) -> str:
    return f"{x:,.3g}" if abs(x) < 1000 else f"{x:,.0f}"


def _reward_name(reward: str) -> str:
    return f"heuristic ({READING_WORDS[reward]})" if reward in READING_WORDS else reward


# --- the page's tests ------------------------------------------------------------------------------
class Tests:
    """The page's family of one-sided permutation tests, Holm-corrected together once all are in."""

    def __init__(self):
        self.results: dict[str, dict[str, Any]] = {}

    def add(self, name: str, smaller, larger) -> None:
        """The test that ``smaller`` tends to be smaller than ``larger`` (censored values at their budget, ranked last)."""
        rng = np.random.default_rng(SUMMARY_SEED)
        self.results[name] = permutation_test(smaller, larger, rng, RESAMPLES)

    def adjusted(self) -> dict[str, float]:
        return holm({name: r["p"] for name, r in self.results.items()})

    def significant(self, name: str) -> bool:
        return name in self.results and self.adjusted()[name] < LEVEL

    def text(self, name: str, family: str = "the page's") -> str:
        """``p = ...`` (or ``p < ...`` at the permutation floor), raw and Holm-adjusted over the family
        (``family`` names whose tests they are, where the text is read away from the page)."""
        r = self.results[name]
        floor = r["hits"] == 0
        return (f"{format_p(r['p'], floor, r['resamples'])}, Holm-adjusted over {family} {len(self.results)} tests "
                f"{format_p(self.adjusted()[name], floor)}")


# --- sections ------------------------------------------------------------------------------------------
def _provenance(data: dict[str, dict[str, Any]]) -> list[str]:
    lines = ["| data file | what | a command that makes it again | code of the runs (of the data file) | date | envs |",
             "|---|---|---|---|---|---|"]
    for name, study in data.items():
        if name.startswith(OTHER_PAGES):
            continue
        p = study["provenance"]
        code = f"{', '.join(p['runs_code'])} ({p['code']})" if p.get("runs_code") else p["code"]
        lines.append(f"| [{name}.json]({DATA_DIR}/{name}.json) | {study.get('description', '')} | `{p['command']}` | {code} | "
                     f"{p['date']} | {', '.join(p['envs'])} |")
    return lines


def _reward_table(runs: Sequence[dict[str, Any]], rewards: Sequence[str]) -> list[str]:
    budget = runs[0]["episodes"]
    cap = runs[0]["max_steps"]
    lines = [f"| reward | trials to the first escape: median [95% CI] | escaped within {budget} trials | greedy policies escaping "
             f"from the bottom | greedy decisions from the bottom: median [95% CI] | success from the starts: median |",
             "|---|---|---|---|---|---|"]
    for reward in rewards:
        mine = _by(runs, reward=reward)
        if not mine:
            continue
        trials, never = first_escapes(mine)
        steps, failed = greedy_bottom(mine)
        lines.append(f"| {_reward_name(reward)} | {_ci(trials, never)} | {int((~never).sum())} of {len(mine)} | "
                     f"{int((~failed).sum())} of {len(mine)} | {_ci(steps, failed)} | {np.median([r['success_rate'] for r in mine]):.2f} |")
    lines += ["", f"(\"> x\": a lower bound, where the median or an end of its interval reaches runs that never escaped within their "
                  f"{budget} trials, or greedy policies that did not get out within the {cap:,}-decision cap.)"]
    note = tuning_note(runs)
    return [*lines, "", note[0]] if note else lines


def _claim_findings(runs: Sequence[dict[str, Any]], tests: Tests) -> list[str]:
    lines = []
    standard = _by(runs, reward="standard")
    for reward in READINGS:
        mine = _by(runs, reward=reward)
        if not mine or not standard:
            continue
        name = f"claim: {reward} fewer trials than standard"
        m_h, c_h = censored_median(*first_escapes(mine))
        m_s, c_s = censored_median(*first_escapes(standard))
        failed = greedy_bottom(mine)[1]
        if tests.significant(name) and m_h < m_s:
            verdict = (f"**Agrees with the paper under the {READING_WORDS[reward]} reading**: the heuristic reward needs a median "
                       f"{format_censored((m_h, c_h))} trial(s) to its first escape, the standard reward "
                       f"{format_censored((m_s, c_s))} ({tests.text(name)}).")
        else:
            verdict = (f"**Not shown under the {READING_WORDS[reward]} reading**: the heuristic reward's median "
                       f"{format_censored((m_h, c_h))} trial(s) against the standard reward's {format_censored((m_s, c_s))} "
                       f"({tests.text(name)}) does not make fewer trials significant.")
        verdict += (f" Its greedy policies get out from the bottom in {int((~failed).sum())} of {len(mine)} seeds"
                    + (", every one." if not failed.any() else f"; {int(failed.sum())} {'does' if failed.sum() == 1 else 'do'} not get out "
                       f"within {mine[0]['max_steps']:,} decisions."))
        lines += [verdict, ""]
    strict, geq = _by(runs, reward="heuristic"), _by(runs, reward="heuristic_geq")
    if strict and geq:
        name = "claim: strict greedy faster than >="
        s_med = censored_median(*greedy_bottom(strict))
        g_med = censored_median(*greedy_bottom(geq))
        differ = tests.significant(name)
        lines += [f"The two readings {'differ' if differ else 'do not differ significantly'} in what the greedy policy learns: "
                  f"median {format_censored(s_med)} decisions from the bottom under the strict reading, {format_censored(g_med)} "
                  f"under \">= 0\" ({tests.text(name)}).", ""]
    return lines


def _surviving(curve: tuple[np.ndarray, np.ndarray], trial: int) -> float:
    """A Kaplan-Meier curve's (``kaplan_meier``'s times, fractions) fraction not yet escaped after ``trial``."""
    t, s = curve
    return float(s[np.searchsorted(t, trial, side="right") - 1])


def _survival_lines(runs: Sequence[dict[str, Any]], rewards: Sequence[str]) -> list[str]:
    """The Kaplan-Meier fraction not yet escaped after the first trial and after ten, per reward."""
    parts = []
    for reward in rewards:
        mine = _by(runs, reward=reward)
        if not mine:
            continue
        trials, never = first_escapes(mine)
        curve = kaplan_meier(trials, ~never)
        after = {k: _surviving(curve, k) for k in (1, 10)}
        parts.append(f"{_reward_name(reward)} {after[1]:.2f} after trial 1 and {after[10]:.2f} after trial 10")
    return ["Fraction of seeds not yet escaped (Kaplan-Meier, runs that never escaped censored at their budget): " + "; ".join(parts) + "."]


def one_step_best(reward_name: str, points: int = 60) -> tuple[float, float]:
    """Over a ``points`` x ``points`` grid of the box, the fractions of states where pushing along
    the motion, u = sign(v), has the largest immediate reward of the three actions (alone, and
    tied with another): where a learner with gamma = 0 is told the rocking rule by the reward."""

    reward = get_reward(reward_name)
    alone = tied = total = 0
    for x in np.linspace(X_MIN, X_GOAL, points, endpoint=False):
        for v in np.linspace(-V_MAX, V_MAX, points):
            values = {u: reward(x, v, u, *paper_step(x, v, u))[0] for u in (-1, 0, 1)}
            rock = 1 if v >= 0 else -1
            others = [values[u] for u in values if u != rock]
            total += 1
            alone += values[rock] > max(others)
            tied += values[rock] == max(others)
    return alone / total, tied / total


def _credit(credit: Sequence[dict[str, Any]], reference: Sequence[dict[str, Any]], rocking: int | None,
            best: Callable[[str], tuple[float, float]] | None) -> list[str]:
    """The heuristic at gamma 0 and 0.5 and, from ``reference`` (the runs at the paper's gamma with
    the same budget), 0.95, both readings: a table and what it means. ``best(reward)`` gives the
    shares of states where the reward's one-step best is the rocking rule (alone, tied), where it
    can be computed (equation (1)'s box); None leaves that argument out."""
    runs = list(credit) + [r for r in reference if r["reward"] in READINGS]
    gammas = sorted({r["gamma"] for r in runs})
    lines = ["| reading | gamma | trials to the first escape: median [95% CI] | first escape in trial 1 | greedy policies escaping "
             "from the bottom | greedy decisions from the bottom: median [95% CI] | exactly rocking's decisions |",
             "|---|---|---|---|---|---|---|"]
    for reward in READINGS:
        for gamma in gammas:
            mine = _by(runs, reward=reward, gamma=gamma)
            if not mine:
                continue
            trials, never = first_escapes(mine)
            steps, failed = greedy_bottom(mine)
            same = f"{int(np.sum((steps == rocking) & ~failed))} of {len(mine)}" if rocking else "-"
            lines.append(f"| {READING_WORDS[reward]} | {gamma:g} | {_ci(trials, never)} | {int(np.sum(trials == 1))} of {len(mine)} | "
                         f"{int((~failed).sum())} of {len(mine)} | {_ci(steps, failed)} | {same} |")
    lines.append("")
    for reward in READINGS:
        zero = _by(credit, reward=reward, gamma=0.0)
        if not zero:
            continue
        trials, never = first_escapes(zero)
        steps, failed = greedy_bottom(zero)
        median = censored_median(steps, failed)
        alone, tied = best(reward) if best else (None, None)
        head = (f"**Gamma 0, {READING_WORDS[reward]} reading.** With gamma = 0 the update keeps only the immediate reward: there "
                "is no credit assignment over time.")
        if best:
            head += (f" Pushing along the motion has the largest immediate reward of the three actions, alone, in {alone:.0%} of the "
                     "states of the box" + (f", tied with another in {tied:.0%}" if tied else "") + ".")
        if np.all(trials == 1) and not failed.any():
            exact = int(np.sum((steps == rocking) & ~failed)) if rocking else 0
            rock = f" (rocking: {rocking}; {exact} of {len(zero)} seeds exactly as many)" if rocking else ""
            text = (head + f" The learner escapes in trial 1 on all {len(zero)} seeds and all {len(zero)} greedy policies get out, a "
                    f"median {format_censored(median)} decisions{rock}: the speed-up in trials needs no credit assignment under this "
                    "reading.")
            same = f"{exact} of {len(zero)} greedy policies take exactly rocking's {rocking} decisions from the bottom"
            if best and alone * 2 > 1 and exact * 2 > len(zero):
                text += (f" The reward writes the answer in: its one-step best action is the rocking rule in {alone:.0%} of the "
                         f"states, and {same}, so under this reading the speed-up in trials at gamma 0 is the reward's content, not "
                         "learning over time (at the paper's gamma the table shows what the learned policies do).")
            elif best is None and exact * 2 > len(zero):
                text += (f" And {same}: with no credit assignment the reward alone leads to rocking's escape here too (the "
                         "one-step analysis of the box is equation (1)'s, not made on this model).")
            elif best and tied * 2 > 1:
                text += (f" What the reward writes in is not rocking itself (its one-step best ties rocking with another action in "
                         f"{tied:.0%} of the states), but a one-step rule that still gets out.")
            else:
                text += f" What the reward leads to is not rocking itself ({same}), but a one-step rule that still gets out."
            lines.append(text)
        elif np.median(trials) <= 2 and (~failed).sum() * 2 > len(zero):
            lines.append(head + f" It escapes within a median {format_censored(censored_median(trials, never))} trial(s) and "
                         f"{int((~failed).sum())} of {len(zero)} greedy policies get out (median {format_censored(median)} decisions): "
                         "most of the speed-up needs no credit assignment, though not every seed gets it from the reward alone.")
        else:
            lines.append(head + f" Its greedy policies get out in {int((~failed).sum())} of {len(zero)} seeds, first escape median "
                         f"{format_censored(censored_median(trials, never))} trials: under this reading the heuristic needs credit "
                         "assignment over time, so its speed-up is learning and not the reward alone.")
        lines.append("")
    for reward in READINGS:
        by_gamma = {gamma: _by(runs, reward=reward, gamma=gamma) for gamma in gammas}
        escaping = {gamma: int((~greedy_bottom(mine)[1]).sum()) for gamma, mine in by_gamma.items() if mine}
        if len(escaping) > 1 and escaping[min(escaping)] > escaping[max(escaping)]:
            lines += [f"Under the {READING_WORDS[reward]} reading fewer greedy policies get out at gamma {max(escaping):g} than at "
                      f"{min(escaping):g}: "
                      + ", ".join(f"{escaping[g]} of {len(by_gamma[g])} at gamma {g:g}" for g in escaping)
                      + " (counts; no test is made of them).", ""]
    return lines


def _matched(runs: Sequence[dict[str, Any]], minimum: int | None, tests: Tests) -> list[str]:

    seeds = sorted({r["seed"] for r in runs})
    first = runs[0]
    lines = [f"Every reward with the `near_optimal` preset's budget and selection ({first['episodes']:,} trials, alpha "
             f"{first['alpha']:g}, epsilon {first['epsilon']:g}, the table of the fastest greedy attempt kept), on the preset's "
             f"development seeds {seeds[0]}-{seeds[-1]} (held out from its tuning, looked at while it changed: NEAR_OPTIMAL.md); no "
             "setting is chosen on them here, they only hold the readings to the preset at equal cost.", "",
             f"| reward | greedy decisions from the bottom: median [95% CI] | over the fastest found, {minimum}: median [95% CI] | goal "
             f"<= {GOALS['bottom_ratio']:.2f} | greedy policies escaping | success from the starts: lowest seed |", "|---|---|---|---|---|---|"]
    rng = np.random.default_rng(SUMMARY_SEED)
    for reward in ("energy", *READINGS):
        mine = _by(runs, reward=reward)
        if not mine:
            continue
        steps, failed = greedy_bottom(mine)
        if minimum and not failed.any():
            ratio = median_ci(steps / minimum, rng)
            over = f"{ratio[0]:.3f} [{ratio[1]:.3f}, {ratio[2]:.3f}]"
            verdict = goal_verdict(ratio[1:], GOALS["bottom_ratio"])
        elif minimum:  # a policy that never got out: its ratio censored at the step cap's
            censored = censored_median_ci(steps / minimum, failed, rng)
            over, verdict = format_censored_ci(censored, 3), goal_verdict(interval(censored), GOALS["bottom_ratio"])
        else:
            over, verdict = "-", "-"
        name = "energy (the preset)" if reward == "energy" else _reward_name(reward)
        lines.append(f"| {name} | {_ci(steps, failed)} | {over} | {verdict} | {int((~failed).sum())} of {len(mine)} | "
                     f"{min(r['success_rate'] for r in mine):.2f} |")
    lines.append("")
    preset = _by(runs, reward="energy")
    for reward in READINGS:
        mine = _by(runs, reward=reward)
        name = f"matched: energy faster than {reward}"
        if not mine or not preset or name not in tests.results:
            continue
        p_med = censored_median(*greedy_bottom(preset))
        h_med = censored_median(*greedy_bottom(mine))
        if tests.significant(name):
            lines.append(f"At the same budget and selection the preset's energy reward settles faster than equation (4) read "
                         f"{READING_WORDS[reward]}: median {format_censored(p_med)} against {format_censored(h_med)} decisions "
                         f"({tests.text(name)}). Alpha and epsilon are the preset's, tuned for the energy reward on seeds "
                         f"{seed_span(0, TUNING_SEEDS['paper'])}, so reward and tuning are not separated: at these settings the energy reward's escapes are "
                         "shorter.")
        else:
            lines.append(f"At the same budget and selection the preset's energy reward is not shown to settle faster than equation (4) "
                         f"read {READING_WORDS[reward]}: median {format_censored(p_med)} against {format_censored(h_med)} decisions "
                         f"({tests.text(name)}); at these settings (the preset's, tuned for the energy reward) no effect of the reward "
                         "itself is shown.")
        lines.append("")
    return lines


def _minimum_rows(data: dict[str, dict[str, Any]]) -> list[str]:
    lines = ["| env | fastest escape from the bottom found (an upper bound on the minimum time) | decisions | rocking u = sign(v) |",
             "|---|---|---|---|"]
    for env in ENV_WORDS:
        study = data.get(f"minimum_{env}")
        if study is None:
            lines.append(f"| {env} | no data in docs/data | - | - |")
            continue
        m = study["extra"]
        steps, rocking = (f"{n} ({n * m['dt']:.2f} s)" if m.get("dt") else f"{n}" for n in (m["steps"], m["rocking"]))
        lines.append(f"| {env} | {m['how']} | {steps} | {rocking} |")
    return lines


def _minimum_words(data: dict[str, dict[str, Any]]) -> list[str]:
    paper = data.get("minimum_paper", {}).get("extra")
    words = []
    if paper:
        how = ("keeps one exact state per cell of a fine grid and expands every action sequence breadth first"
               if paper["how"] == BREADTH_FIRST else f"is {paper['how']}")
        words.append(f"On the paper's model the search {how}: its {paper['steps']} decisions really escape, so the minimum is at "
                     f"most that; rocking takes {paper['rocking']}, {paper['rocking'] / paper['steps'] - 1:+.0%}.")
    rover = data.get("minimum_rover", {}).get("extra")
    if rover:
        words.append(f"On the rover the search is local, over the switching times of bang-bang controls started from rocking's: "
                     f"its {rover['steps']} decisions are an upper bound, exact only if the true optimum is a local optimum its moves "
                     f"reach; rocking takes {rover['rocking']}, {rover['rocking'] / rover['steps'] - 1:+.0%}.")
        first = {env: first_push(m) for env, m in (("paper", paper), ("rover", rover)) if m}
        if len(first) == 2:
            words.append(f"The rover's fastest escape found pushes {first['rover']} first, equation (1)'s {first['paper']}"
                         + (": the fastest escapes found on the two models part already at the first decision (each an upper bound "
                            "from a search, so the true fastest could still agree)." if first["rover"] != first["paper"] else "."))
    else:
        words.append("The rover (PitEscape-v1) has no minimum-time data in docs/data at this commit.")
    return [" ".join(words)]


def _min_time_check(data: dict[str, dict[str, Any]]) -> list[str]:
    """The second search's table and what it found, per env with data."""
    lines = []
    for env in ENV_WORDS:
        store = data.get(f"min_time_check_{env}")
        if store is None:
            continue
        rows = rows_of(store)
        budget = store["extra"]["budget"]
        lines += [f"A second search on {ENV_WORDS[env]}, independent of the first: cross-entropy over the switching times of "
                  f"bang-bang controls with {', '.join(map(str, budget['switches']))} reversals, either push first, from random "
                  f"means ({budget['restarts']} restart(s), {budget['iterations']} iterations of {budget['samples']} samples each); every "
                  "escape it reports is replayed through the env. Against the reference times "
                  f"({rows[0]['reference_how']}):", "",
                  "| start x0 (at rest) | rocking | reference | cross-entropy (first push, reversals at) |", "|---|---|---|---|"]
        for r in rows:
            found = "none escaped" if r["cross_entropy"] is None else f"{r['cross_entropy']} ({r['first']}, {r['switches']})"
            lines.append(f"| {r['x0']:.4f} | {r['rocking']} | {r['reference']} | {found} |")
        faster = [r for r in rows if r["cross_entropy"] is not None and r["cross_entropy"] < r["reference"]]
        if faster:
            worst = max(r["reference"] / r["cross_entropy"] - 1 for r in faster)
            lines += ["", f"The second search finds a faster escape than the reference from {len(faster)} of {len(rows)} starts ("
                      + "; ".join(f"x0 = {r['x0']:.4f}: {r['cross_entropy']} against {r['reference']}" for r in faster)
                      + f"): the reference times are not the minimum there, only upper bounds. The first search's were up to {worst:.1%} "
                      f"slow at the {len(rows)} starts checked"
                      + (f" (the other {len(REFERENCE_STARTS) - len(rows)} reference starts were not)" if len(rows) < len(REFERENCE_STARTS) else "")
                      + ", and NEAR_OPTIMAL.md holds its ratios against the faster of the two."]
        else:
            lines += ["", f"It finds nothing faster than the reference from any of the {len(rows)} starts: the reference times stand as "
                      "the fastest known, still upper bounds (neither search is exhaustive)."]
        lines.append("")
    return lines


def _fig3_table(study: dict[str, Any], minimum: dict[str, Any] | None) -> list[str]:
    runs = rows_of(study)
    lines = ["| reward | trials to the first escape: median [95% CI] | greedy policies escaping from the bottom | greedy decisions "
             "from the bottom: median [95% CI] | median over the fastest escape found |", "|---|---|---|---|---|"]
    for reward in ("standard", *READINGS):
        mine = _by(runs, reward=reward)
        if not mine:
            continue
        steps, failed = greedy_bottom(mine)
        median = censored_median(steps, failed)
        over = f"{median[0] / minimum['steps'] - 1:+.0%}" if minimum and not median[1] else "-"
        lines.append(f"| {_reward_name(reward)} | {_ci(*first_escapes(mine))} | {int((~failed).sum())} of {len(mine)} | "
                     f"{_ci(steps, failed)} | {over} |")
    return lines


def _fig4_cell(runs) -> str:
    trials, never = first_escapes(runs)
    return _ci(trials, never) + (f" ({int(never.sum())} never)" if never.any() else "")


def _fig4_tables(study: dict[str, Any]) -> list[str]:
    runs = rows_of(study)
    lines = []
    for options in study["extra"]["grid"]:
        swept = next(name for name in ("alpha", "epsilon") if len(options.get(name, ())) > 1)
        fixed = {name: values[0] for name, values in options.items() if len(values) == 1 and name not in ("reward", "env_id")}
        for reward in options["reward"]:
            title = ", ".join(f"{k} {v}" for k, v in fixed.items())
            lines += ["", f"{_reward_name(reward)} reward, {swept} swept ({title}): median trials to the first escape [95% CI] (runs "
                      "that never escaped)", "", "| n | " + " | ".join(f"{swept} {v:g}" for v in options[swept]) + " |",
                      "|---" * (len(options[swept]) + 1) + "|"]
            for n in options["bins"]:
                cells = [_by(runs, reward=reward, bins=n, **{swept: value}, **fixed) for value in options[swept]]
                lines.append(f"| {n} | " + " | ".join(_fig4_cell(c) if c else "-" for c in cells) + " |")
    return lines


def fig4_cells(study: dict[str, Any]) -> dict[tuple, dict[str, list[dict[str, Any]]]]:
    """Fig. 4's runs by cell (bins, alpha, epsilon) and reward."""
    cells: dict[tuple, dict[str, list[dict[str, Any]]]] = {}
    for row in rows_of(study):
        cells.setdefault((row["bins"], row["alpha"], row["epsilon"]), {}).setdefault(row["reward"], []).append(row)
    return cells


def heuristic_wins(study: dict[str, Any], reward: str) -> tuple[int, int]:
    """In how many of Fig. 4's cells ``reward``'s median trials are below the standard reward's (censored medians compared as lower bounds)."""
    won = total = 0
    for by in fig4_cells(study).values():
        if reward in by and "standard" in by:
            total += 1
            h, hc = censored_median(*first_escapes(by[reward]))
            s, _ = censored_median(*first_escapes(by["standard"]))
            won += (not hc) and h < s
    return won, total


def shared_cell(study: dict[str, Any]) -> dict[str, float] | None:
    """The alpha and epsilon that Fig. 4's sweeps share (alpha swept at one epsilon, epsilon at one
    alpha), where its trend in n is read; None if they share none."""
    grid = study["extra"]["grid"]
    shared = {name: [v for v in grid[0][name] if all(v in options[name] for options in grid)] for name in ("alpha", "epsilon")}
    return {name: values[0] for name, values in shared.items()} if all(shared.values()) else None


def _cell_words(cell: dict[str, float]) -> str:
    return f"alpha {cell['alpha']:g} and epsilon {cell['epsilon']:g}"


def _trend(study: dict[str, Any]) -> str:
    cell = shared_cell(study)
    if cell is None:
        return ""
    runs = _by(rows_of(study), reward="standard", **cell)
    medians = {}
    for n in sorted({r["bins"] for r in runs}):
        medians[n] = censored_median(*first_escapes(_by(runs, bins=n)))
    if len(medians) < 2:
        return ""
    values = [m for m, _ in medians.values()]
    shape = ("rise with n" if all(a <= b for a, b in itertools.pairwise(values)) else "fall with n"
             if all(a >= b for a, b in itertools.pairwise(values)) else "are not monotone in n")
    return (f"Under the standard reward at {_cell_words(cell)} the median trials {shape}: "
            + ", ".join(f"{format_censored(m)} at n = {n}" for n, m in medians.items()) + ".")


def _fig4_findings(study: dict[str, Any]) -> list[str]:
    lines = []
    for reward in READINGS:
        won, total = heuristic_wins(study, reward)
        if total:
            lines.append(f"- Equation (4) read {READING_WORDS[reward]}: its median first escape is below the standard reward's in "
                         f"{won} of the {total} cells (grid, alpha, epsilon)" + (", every cell." if won == total else "."))
        firsts = [censored_median(*first_escapes(by[reward])) for by in fig4_cells(study).values() if reward in by]
        if firsts:
            early = sum(1 for m, c in firsts if not c and m <= EARLY_TRIALS)
            lines.append(f"  In {early} of its {len(firsts)} cells its median first escape is within trial {EARLY_TRIALS}.")
    return lines


def fig4_survival(study: dict[str, Any]) -> dict[str, dict[str, tuple[np.ndarray, np.ndarray]]]:
    """Fig. 4's key cells as Kaplan-Meier curves: at the alpha and epsilon its sweeps share
    (``shared_cell``), per reward a panel and per grid n a curve of the fraction of seeds not yet
    escaped; empty where the sweeps share no cell."""
    cell = shared_cell(study)
    if cell is None:
        return {}
    runs = _by(rows_of(study), **cell)
    panels = {}
    for reward in ("standard", *READINGS):
        mine = _by(runs, reward=reward)
        ns = sorted({r["bins"] for r in mine if isinstance(r["bins"], int)})
        if ns:
            panels[_reward_name(reward)] = {}
            for n in ns:
                trials, never = first_escapes(_by(mine, bins=n))
                panels[_reward_name(reward)][f"n = {n}"] = kaplan_meier(trials, ~never)
    return panels


def _fig4_survival_lines(env: str, study: dict[str, Any]) -> list[str]:
    """The survival figure of Fig. 4's key cells and a table of its curves after trial 1 and trial 10."""
    panels = fig4_survival(study)
    if not panels:
        return []
    labels = list(dict.fromkeys(label for curves in panels.values() for label in curves))
    cell = _cell_words(shared_cell(study))
    lines = ["", _figure(f"fig4_survival_{env}", f"Kaplan-Meier curves of Fig. 4's cells at {cell}"), "",
             f"Seeds not yet escaped at {cell} (Kaplan-Meier, runs that never escaped censored at the "
             "budget), after trial 1 / after trial 10:", "", "| n | " + " | ".join(panels) + " |", "|---" * (len(panels) + 1) + "|"]
    for label in labels:
        cells = [f"{_surviving(c[label], 1):.2f} / {_surviving(c[label], 10):.2f}" if label in c else "-" for c in panels.values()]
        lines.append(f"| {label.removeprefix('n = ')} | " + " | ".join(cells) + " |")
    return lines  # Fig. 4's tables follow, each after a blank line


def _grid_analysis(study: dict[str, Any]) -> list[str]:
    """What each grid makes of the rocking escape (computed from equation (1)), and whether the
    fastest grid of the standard reward can hold rocking at all (from the data)."""

    x, v = X_BOTTOM, 0.0
    path = [(x, v)]
    while x < X_GOAL:
        x, v = paper_step(x, v, 1 if v >= 0 else -1)
        path.append((x, v))
    ns = sorted({r["bins"] for r in rows_of(study) if isinstance(r["bins"], int)})
    cap = rows_of(study)[0]["max_steps"]
    lines = ["| n | cell dx, dv | rocking's cells | steps staying in a cell | cells where rocking pushes both ways | the cell-wise majority of rocking escapes |",
             "|---|---|---|---|---|---|"]
    mixed = {}
    for n in ns:
        grid = PaperGrid(n)
        cells = [grid.cell(a, b) for a, b in path]
        votes: dict[int, list[int]] = {}
        for (_, b), c in zip(path[:-1], cells[:-1], strict=True):
            votes.setdefault(c, []).append(1 if b >= 0 else -1)
        policy = {c: 1 if sum(vs) >= 0 else -1 for c, vs in votes.items()}
        x, v, escaped = X_BOTTOM, 0.0, None
        for t in range(cap):
            x, v = paper_step(x, v, policy.get(grid.cell(x, v), 0))
            if x >= X_GOAL:
                escaped = t + 1
                break
        mixed[n] = sum(len(set(vs)) > 1 for vs in votes.values())
        lines.append(f"| {n} | {(X_GOAL - X_MIN) / n:.3f}, {2 * V_MAX / n:.4f} | {len(set(cells))} | {np.mean([a == b for a, b in itertools.pairwise(cells)]):.0%} | "
                     f"{mixed[n]} | {'yes, in ' + str(escaped) + ' steps' if escaped else 'no'} |")
    cell = shared_cell(study)
    runs = _by(rows_of(study), reward="standard", **cell) if cell else []
    medians = {n: censored_median(*first_escapes(_by(runs, bins=n))) for n in ns if _by(runs, bins=n)}
    if medians:
        fastest = min(medians, key=lambda n: (medians[n][1], medians[n][0]))
        if mixed.get(fastest):
            lines += ["", f"The standard reward's fastest grid at {_cell_words(cell)}, n = {fastest} (median "
                      f"{format_censored(medians[fastest])} trials), has {mixed[fastest]} cells where rocking pushes both ways: the "
                      "grid it learns fastest on cannot even hold rocking, which argues against aliasing on a coarse grid as the reason it is slow "
                      "(an inference from this cell, not a test)."]
        else:
            lines += ["", f"The standard reward's fastest grid at {_cell_words(cell)} is n = {fastest} (median "
                      f"{format_censored(medians[fastest])} trials), which holds rocking cell by cell."]
    return lines


def life_decisions(runs: Sequence[dict[str, Any]]) -> tuple[np.ndarray, np.ndarray]:
    """A single life's decisions to get out and which never did (censored at the life's cap)."""
    never = np.array([r["first_escape"] is None for r in runs], dtype=bool)
    return np.array([r["max_steps"] if r["first_escape"] is None else r["steps"] for r in runs], dtype=float), never


def _single_life(study: dict[str, Any]) -> list[str]:
    runs = rows_of(study)
    cap = runs[0]["max_steps"]
    lines = ["| reward | decisions to the first escape: median [95% CI] | never escaped |", "|---|---|---|"]
    words = []
    for reward in ("standard", *READINGS):
        mine = _by(runs, reward=reward)
        if not mine:
            continue
        values, never = life_decisions(mine)
        lines.append(f"| {_reward_name(reward)} | {_ci(values, never)} | {int(never.sum())} of {len(mine)} |")
        words.append(f"{_reward_name(reward)} {format_censored(censored_median(values, never))}")
    return [*lines, "", f"In a single life (no reset, at most {cap:,} decisions) the median decisions to get out: " + "; ".join(words) + "."]


def _summary(data: dict[str, dict[str, Any]], tests: Tests) -> list[str]:
    """Which findings hold under which reading: one row a finding, one column a reading."""
    claim = rows_of(data["claim_paper"]) if "claim_paper" in data else []
    credit = rows_of(data["credit_paper"]) if "credit_paper" in data else []

    def yes(flag: bool | None) -> str:
        return "-" if flag is None else "yes" if flag else "no"

    rows = []
    def add(what: str, check) -> None:
        rows.append(f"| {what} | " + " | ".join(yes(check(r)) for r in READINGS) + " |")

    add(f"fewer trials to the first escape than the standard reward (the claim, Holm-adjusted p < {LEVEL:g})",
        lambda r: tests.significant(f"claim: {r} fewer trials than standard") if claim else None)
    add("every greedy policy gets out from the bottom (claim runs)",
        lambda r: (not greedy_bottom(_by(claim, reward=r))[1].any()) if _by(claim, reward=r) else None)
    for what, flags in _gamma_zero_findings(credit):
        rows.append(f"| {what} | " + " | ".join(yes(flag) for flag in flags) + " |")
    if "fig4_paper" in data:
        add("below the standard reward's median in every Fig. 4 cell", lambda r: (lambda w: w[0] == w[1] if w[1] else None)(heuristic_wins(data["fig4_paper"], r)))
    header = " | ".join(f"{READING_WORDS[r]}" for r in READINGS)
    lines = ["| finding on the paper's model | " + header + " |", "|---|---|---|", *rows]
    rover = _rover_findings(data)
    if rover:
        lines += ["", "| finding on the MuJoCo rover (PitEscape-v1) | " + header + " |", "|---|---|---|",
                  *(f"| {what} | " + " | ".join(yes(flag) for flag in flags) + " |" for what, flags in rover)]
    return lines


def _gamma_zero_findings(credit: Sequence[dict[str, Any]]) -> list[tuple[str, list[bool | None]]]:
    """Per reading, from the gamma-ablation runs: whether every seed escapes in trial 1 at gamma 0,
    and whether every greedy policy then gets out (None where a reading has no runs)."""
    def each(check) -> list[bool | None]:
        return [check(_by(credit, reward=r, gamma=0.0)) if _by(credit, reward=r, gamma=0.0) else None for r in READINGS]

    return [("with gamma 0, every seed escapes in trial 1 (no credit assignment needed)", each(lambda runs: bool(np.all(first_escapes(runs)[0] == 1)))),
            ("with gamma 0, every greedy policy gets out", each(lambda runs: not greedy_bottom(runs)[1].any()))]


def _rover_findings(data: dict[str, dict[str, Any]]) -> list[tuple[str, list[bool | None]]]:
    """The rover's findings per reading, from its Fig. 3 runs, single lives and Fig. 4 where they
    are in the data: "fewer than the standard reward" holds only where the whole 95% interval of
    the reading's median is below the whole interval of the standard reward's (no test, so the
    page's family of tests stays the paper model's)."""
    fig3 = rows_of(data["fig3_rover"]) if "fig3_rover" in data else []
    life = rows_of(data["single_life_rover"]) if "single_life_rover" in data else []
    found: list[tuple[str, list[bool | None]]] = []
    if fig3:
        found.append(("every seed's first escape in trial 1 (Fig. 3 runs)",
                      [bool(np.all(first_escapes(_by(fig3, reward=r))[0] == 1)) if _by(fig3, reward=r) else None for r in READINGS]))
        found.append(("fewer trials to the first escape than the standard reward, the 95% intervals apart (Fig. 3 runs)",
                      _below_standard(fig3, first_escapes)))
        found.append(("every greedy policy gets out from the bottom (Fig. 3 runs)",
                      [(not greedy_bottom(_by(fig3, reward=r))[1].any()) if _by(fig3, reward=r) else None for r in READINGS]))
    if life:
        found.append(("fewer decisions to get out in a single life than the standard reward, the 95% intervals apart",
                      _below_standard(life, life_decisions)))
    if "credit_rover" in data:
        found += [(f"{what} (gamma ablation)", flags) for what, flags in _gamma_zero_findings(rows_of(data["credit_rover"]))]
    if "fig4_rover" in data:
        found.append(("below the standard reward's median in every Fig. 4 cell",
                      [(lambda w: w[0] == w[1] if w[1] else None)(heuristic_wins(data["fig4_rover"], r)) for r in READINGS]))
    return found


def _below_standard(rows: Sequence[dict[str, Any]], measure) -> list[bool | None]:
    """Per reading of equation (4): whether ``measure``'s median interval lies wholly below the
    standard reward's in ``rows`` (``_interval_below``), None where either has no runs."""
    theirs = _by(rows, reward="standard")
    return [_interval_below(measure(_by(rows, reward=r)), measure(theirs)) if _by(rows, reward=r) and theirs else None for r in READINGS]


def _interval_below(ours: tuple[np.ndarray, np.ndarray], theirs: tuple[np.ndarray, np.ndarray]) -> bool:
    """Whether the 95% interval of the censored median of ``ours`` (values, censored) ends below
    where that of ``theirs`` begins; an end at a censored value is a lower bound, so our high end
    must not be one."""
    (_, (_, _), (high, high_censored)) = censored_median_ci(*ours, np.random.default_rng(SUMMARY_SEED))
    (_, (low, _), _) = censored_median_ci(*theirs, np.random.default_rng(SUMMARY_SEED))
    return (not high_censored) and high < low


def _figure(name: str, alt: str) -> str:
    return f"![{alt}](figures/{name}.png) ([SVG](figures/{name}.svg))"


def _absent(what: str) -> list[str]:
    return [f"*No {what} data in docs/data at this commit: this section is empty until `selfrescue-mj reproduce` measures it.*"]


# --- figures --------------------------------------------------------------------------------------
def draw(data: dict[str, dict[str, Any]], figdir: Path) -> dict[str, list[Path]]:
    """Every figure the data allow, by name."""
    from selfrescue_mj.viz import figures

    drawn = {}
    if "claim_paper" in data:
        panels = {}
        claim = rows_of(data["claim_paper"])
        panels[f"the claim: gamma {claim[0]['gamma']:g}, {claim[0]['episodes']} trials"] = {_reward_name(r): first_escapes(_by(claim, reward=r)) for r in
                                                       ("standard", *READINGS, "energy", "energy_progress") if _by(claim, reward=r)}
        if "credit_paper" in data:
            credit = rows_of(data["credit_paper"])
            for gamma in sorted({r["gamma"] for r in credit}):
                panels[f"equation (4) at gamma {gamma:g}"] = {_reward_name(r): first_escapes(_by(credit, reward=r, gamma=gamma))
                                                             for r in READINGS if _by(credit, reward=r, gamma=gamma)}
        curves = {title: {label: kaplan_meier(t, ~c) for label, (t, c) in by.items()} for title, by in panels.items()}
        budget = claim[0]["episodes"]
        drawn["survival_paper"] = figures.save(figures.survival(curves, budget, "Seeds not yet escaped against the trial (Kaplan-Meier)"),
                                               figdir, "survival_paper")
    for env in ENV_WORDS:
        words = "paper's model" if env == "paper" else "MuJoCo rover"
        minimum = data.get(f"minimum_{env}", {}).get("extra")
        if f"fig3_{env}" in data:
            extra = data[f"fig3_{env}"]["extra"]
            curves = {}
            for reward, c in extra["curves"].items():
                label = f"{_reward_name(reward)} (seed {c['seed']}, {'escapes in ' if c['escaped'] else 'no escape in '}{c['steps']})"
                curves[label] = {k: np.asarray(c[k]) for k in ("t", "x", "v")}
            if minimum:
                curves.update({label: {k: np.asarray(v) for k, v in c.items()} for label, c in minimum["curves"].items()})
            runs = rows_of(data[f"fig3_{env}"])
            unit = "s" if env == "rover" else "steps"
            drawn[f"fig3_{env}"] = figures.save(figures.trajectories(curves, f"Fig. 3 on the {words}: the greedy policy after "
                                                                     f"{runs[0]['episodes']} trials, from the bottom at rest", unit),
                                                figdir, f"fig3_{env}")
            learning = {_reward_name(r): np.array(steps, dtype=float) for r, steps in extra["learning"].items() if steps}
            drawn[f"learning_{env}"] = figures.save(figures.learning_curves(learning, f"Learning curves on the {words}", runs[0]["max_steps"]),
                                                    figdir, f"learning_{env}")
        if f"fig4_{env}" in data:
            drawn[f"fig4_{env}"] = figures.save(figures.fig4(_fig4_panels(data[f"fig4_{env}"]), data[f"fig4_{env}"]["extra"]["budget"],
                                                             f"Fig. 4 on the {words}"), figdir, f"fig4_{env}")
            survival = fig4_survival(data[f"fig4_{env}"])
            if survival:
                drawn[f"fig4_survival_{env}"] = figures.save(
                    figures.survival(survival, data[f"fig4_{env}"]["extra"]["budget"],
                                     f"Fig. 4 on the {words} at {_cell_words(shared_cell(data[f'fig4_{env}']))}: seeds not yet escaped "
                                     "(Kaplan-Meier)"), figdir, f"fig4_survival_{env}")
        if f"single_life_{env}" in data:
            runs = rows_of(data[f"single_life_{env}"])
            cap = runs[0]["max_steps"]
            life = {_reward_name(r): np.array([cap if x["first_escape"] is None else x["steps"] for x in _by(runs, reward=r)])
                    for r in ("standard", *READINGS) if _by(runs, reward=r)}
            references = {"fastest escape found": minimum["steps"]} if minimum else {}
            drawn[f"single_life_{env}"] = figures.save(figures.single_life(life, references, f"Single life on the {words}: learning "
                                                                           "from scratch in one unbroken attempt", "decisions", cap),
                                                       figdir, f"single_life_{env}")
    if any(name.startswith("learners_") for name in data):

        drawn.update(draw_learners(data, figdir))
    return drawn


def _fig4_panels(study: dict[str, Any]) -> dict[tuple[str, str], list[dict[str, Any]]]:
    """Fig. 4's cells by (reward, swept parameter), as figures.fig4 takes them (censored at budget + 1 for the triangles)."""
    runs = rows_of(study)
    panels: dict[tuple[str, str], list[dict[str, Any]]] = {}
    rng = np.random.default_rng(SUMMARY_SEED)
    for options in study["extra"]["grid"]:
        swept = next(name for name in ("alpha", "epsilon") if len(options.get(name, ())) > 1)
        fixed = {name: values[0] for name, values in options.items() if len(values) == 1 and name not in ("reward", "env_id")}
        for reward in options["reward"]:
            for n in options["bins"]:
                for value in options[swept]:
                    cell = _by(runs, reward=reward, bins=n, **{swept: value}, **fixed)
                    if not cell:
                        continue
                    trials, never = first_escapes(cell)
                    drawn = np.where(never, trials + 1, trials)
                    # A censored median or end is drawn at the budget: the figure shows it reaching the censored runs, where the
                    # table gives its lower bound.
                    top = float(trials[never].min()) if never.any() else np.inf
                    median, low, high = ((top if c else v) for v, c in censored_median_ci(trials, never, rng))
                    panels.setdefault((_reward_name(reward), swept), []).append(
                        {"n": n, "value": value, "trials": drawn.tolist(), "median": median, "ci95": (low, high),
                         "never": int(never.sum())})
    return panels


# --- the page ----------------------------------------------------------------------------------------
def _tests(data: dict[str, dict[str, Any]]) -> Tests:
    """The page's family of tests, all of them, before any is reported (Holm needs the family)."""
    tests = Tests()
    if "claim_paper" in data:
        claim = rows_of(data["claim_paper"])
        standard = _by(claim, reward="standard")
        for reward in READINGS:
            if _by(claim, reward=reward) and standard:
                tests.add(f"claim: {reward} fewer trials than standard", first_escapes(_by(claim, reward=reward))[0], first_escapes(standard)[0])
        if _by(claim, reward="heuristic") and _by(claim, reward="heuristic_geq"):
            tests.add("claim: strict greedy faster than >=", greedy_bottom(_by(claim, reward="heuristic"))[0],
                      greedy_bottom(_by(claim, reward="heuristic_geq"))[0])
    if "matched_paper" in data:
        matched = rows_of(data["matched_paper"])
        for reward in READINGS:
            if _by(matched, reward=reward) and _by(matched, reward="energy"):
                tests.add(f"matched: energy faster than {reward}", greedy_bottom(_by(matched, reward="energy"))[0],
                          greedy_bottom(_by(matched, reward=reward))[0])
    return tests


def page(data: dict[str, dict[str, Any]]) -> str:
    """docs/RESULTS.md's text from the data."""
    tests = _tests(data)
    minimum_paper = data.get("minimum_paper", {}).get("extra")
    L = ["# Results", "",
         "Every table, figure and finding on this page is computed from the files in [docs/data](data) by "
         "`reproduce_from_data` (no training); each file records a command that makes it again, the code version, envs and date that "
         "made it, and in newer files the command line that did. A "
         "finding's sentence is chosen by the data: other data, another sentence. The paper is described in [PAPER.md](PAPER.md).", "",
         *_provenance(data), "",
         "Medians come with 95% percentile-bootstrap intervals over seeds. A run that never escaped within its budget is censored: "
         "a median or interval end that such runs enter is written \"> x\", x the same median with each of them at its budget (a "
         "lower bound: with 10 of 20 runs out, it lies between the 10th run's value and one that never escaped), never reported as "
         "a value. "
         "p-values are one-sided permutation tests of the Mann-Whitney U "
         f"({RESAMPLES:,} permutations; when none is as extreme as the data the p-value is the floor, written "
         f"\"p <= 1/{RESAMPLES + 1:,}\"), Holm-corrected over the page's family of {len(tests.results)} tests at level {LEVEL}.", "",
         "Equation (4) lost its comparison signs; the page reports both readings: **strict** (`heuristic`, `(x'-x)u > 0`) and "
         "**\">= 0\"** (`heuristic_geq`, coasting and a push that does not move count as along the motion).", ""]
    L += ["## The paper's claim on its own model, both readings", ""]
    if "claim_paper" in data:
        claim = rows_of(data["claim_paper"])
        L += [f"Each reward trained for {claim[0]['episodes']} trials per seed over {len({r['seed'] for r in claim})} seeds "
              f"({claim[0]['bins_x']} x {claim[0]['bins_v']}, alpha {claim[0]['alpha']:g}, gamma {claim[0]['gamma']:g}, epsilon "
              f"{claim[0]['epsilon']:g}), then its greedy policy run from the bottom at rest and from {claim[0]['starts']} starts in "
              f"[{START_RANGE[0]:g}, {START_RANGE[1]:g}]:", "",
              *_reward_table(claim, ("standard", *READINGS, "energy", "energy_progress")), "", *_claim_findings(claim, tests),
              _figure("survival_paper", "Kaplan-Meier curves of the first escape"), "",
              "*The fraction of seeds that have not yet escaped against the trial (Kaplan-Meier; a run that never escaped is "
              "censored at its budget).*", "", *_survival_lines(claim, ("standard", *READINGS)), ""]
    else:
        L += [*_absent("claim"), ""]
    L += ["## Credit assignment: the heuristic at lower gamma", ""]

    def credit(env: str, study: dict[str, Any]) -> list[str]:
        # Read beside the runs at the paper's gamma 0.95 with the same budget: the claim's on the paper's model, Fig. 3's on the rover.
        reference = data.get("claim_paper" if env == "paper" else f"fig3_{env}")
        minimum = data.get(f"minimum_{env}", {}).get("extra")
        return _credit(rows_of(study), rows_of(reference) if reference else [], minimum["rocking"] if minimum else None,
                       one_step_best if env == "paper" else None)

    L += _per_env(data, "credit", "gamma-ablation", credit)
    L += ["## A matched budget: equation (4) with the near_optimal preset's training", ""]
    if "matched_paper" in data:
        L += _matched(rows_of(data["matched_paper"]), minimum_paper["steps"] if minimum_paper else None, tests)
    else:
        L += [*_absent("matched-budget"), ""]
    L += ["## The minimum time", "", *_minimum_rows(data), "", *_minimum_words(data), "", *_min_time_check(data)]
    L += ["## Fig. 3: the learned escapes, and how fast they are learned", ""]

    def fig3(env: str, study: dict[str, Any]) -> list[str]:
        runs = rows_of(study)
        return [_figure(f"fig3_{env}", f"Fig. 3 on {ENV_WORDS[env]}"), "",
                f"*The greedy policy of each reward's first seed after {runs[0]['episodes']} trials, from the bottom at rest, against "
                "the fastest escape found (dashed) and rocking u = sign(v) (dotted): x(t), v(t) and the phase path.*", "",
                _figure(f"learning_{env}", f"Learning curves on {ENV_WORDS[env]}"), "",
                "*Decisions per trial against the trial: median over seeds, band from the 25th to the 75th percentile; the line at the "
                "top is the step cap.*", "", *_fig3_table(study, data.get(f"minimum_{env}", {}).get("extra")), ""]

    L += _per_env(data, "fig3", "Fig. 3", fig3)
    L += ["## Fig. 4: trials to the first escape against the grid", ""]

    def fig4(env: str, study: dict[str, Any]) -> list[str]:
        lines = [_figure(f"fig4_{env}", f"Fig. 4 on {ENV_WORDS[env]}"), "",
                 "*Every seed a dot (a triangle when it never escaped within the budget), the median with its 95% interval a line; one "
                 "panel per reward and swept parameter.*", "", f"{len(study['rows']):,} runs. {_trend(study)}", "", *_fig4_findings(study),
                 *_fig4_survival_lines(env, study), *_fig4_tables(study), ""]
        if env == "paper":
            lines += ["**Which parameter the paper swept** is an inference from the copy, not a measurement: it states alpha = 0.5 and "
                      "gamma = 0.95 and lost epsilon, so a figure over four values of epsilon fits the text better than one over alpha. "
                      "The tables give both.", "", "What each grid makes of the rocking escape (computed from equation (1)):", "",
                      *_grid_analysis(study), ""]
        return lines

    L += _per_env(data, "fig4", "Fig. 4", fig4)
    L += ["## Single life: getting out the first time", ""]
    L += _per_env(data, "single_life", "single-life", lambda env, study: [
        _figure(f"single_life_{env}", f"Single life on {ENV_WORDS[env]}"), "", *_single_life(study), ""])
    if any(k.startswith("learners_") for k in data):

        L += learners_section(data)
    L += ["## Which findings hold under which reading", "", *_summary(data, tests), ""]
    return "\n".join(L)


def _per_env(data: dict[str, dict[str, Any]], stem: str, what: str, section) -> list[str]:
    """A section's part for each env under its heading: ``section(env, study)`` of the study
    ``<stem>_<env>``, or a line saying that study has no data."""
    lines: list[str] = []
    for env in ENV_WORDS:
        lines += [f"### {ENV_WORDS[env]}", ""]
        study = data.get(f"{stem}_{env}")
        lines += [*_absent(f"{what} ({env})"), ""] if study is None else section(env, study)
    return lines


def write_results(docs: Path, data: dict[str, dict[str, Any]]) -> list[Path]:
    """docs/RESULTS.md and the figures its data allow; the paths written."""
    drawn = draw(data, Path(docs) / "figures")
    path = Path(docs) / "RESULTS.md"
    write_text_atomic(path, page(data))
    return [path, *(p for paths in drawn.values() for p in paths)]


def readme_block(data: dict[str, dict[str, Any]]) -> list[str]:
    """The lines README.md keeps between its results markers: the claim under both readings, from the data (empty without claim data)."""
    if "claim_paper" not in data:
        return []
    claim = rows_of(data["claim_paper"])
    tests = _tests(data)
    lines = [f"The paper's claim on its own model (PaperMountainCar-v0): each reward trained for {claim[0]['episodes']} trials on each of "
             f"{len({r['seed'] for r in claim})} seeds, as [docs/RESULTS.md](docs/RESULTS.md) reports it (equation (4) under both "
             "readings of its lost signs).", "", *_readme_table(claim)]
    family = "RESULTS.md's"  # the README quotes the page's tests
    for reward in READINGS:
        name = f"claim: {reward} fewer trials than standard"
        if name in tests.results:
            lines.append("")
            lines.append(f"{READING_WORDS[reward]}: {tests.text(name, family)} that the heuristic reward needs fewer trials (one-sided "
                         "permutation test on the Mann-Whitney U).")
    if "fig3_rover" in data:
        fig3 = rows_of(data["fig3_rover"])
        apart = [READING_WORDS[r] for r, flag in zip(READINGS, _below_standard(fig3, first_escapes), strict=True) if flag]
        lines += ["", f"On the MuJoCo rover ({fig3[0]['env_id'].split('/')[-1]}), Fig. 3's runs: each reward trained for "
                  f"{fig3[0]['episodes']} trials on each of {len({r['seed'] for r in fig3})} seeds.", "", *_readme_table(fig3), "",
                  ("The 95% interval of the heuristic's median first escape lies wholly below the standard reward's under " + " and ".join(f"the {w}" for w in apart)
                   + " reading" + ("s" if len(apart) > 1 else "") if apart else
                   "Under neither reading does the 95% interval of the heuristic's median first escape lie wholly below the standard reward's")
                  + " (no test is made on the rover; RESULTS.md's family of tests is the paper model's)."]
    return lines


def _readme_table(runs: Sequence[dict[str, Any]]) -> list[str]:
    """The README's table of one study: each reading and the standard reward, first escapes and greedy escapes."""
    lines = ["| reward | median trials to the first escape [95% CI] | greedy policies escaping from the bottom |", "|---|---|---|"]
    for reward in (*READINGS, "standard"):
        mine = _by(runs, reward=reward)
        if mine:
            lines.append(f"| {_reward_name(reward)} | {_ci(*first_escapes(mine))} | {int((~greedy_bottom(mine)[1]).sum())} of {len(mine)} |")
    return lines
