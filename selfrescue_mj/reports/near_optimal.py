"""docs/NEAR_OPTIMAL.md and its figure from docs/data: the learned escapes against minimum time over held-out seeds, each verdict from the data's intervals."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from selfrescue_mj.core.files import write_text_atomic
from selfrescue_mj.core.terrain import START_RANGE
from selfrescue_mj.envs import SHORT_NAMES
from selfrescue_mj.experiments import near_optimal
from selfrescue_mj.experiments.sweeps.tables import SUMMARY_SEED
from selfrescue_mj.reports.data import DATA_DIR, rows_of, study, write_study
from selfrescue_mj.training.config import PRESETS, SELECT_STARTS, TrainConfig
from selfrescue_mj.training.optimal import REFERENCE_STARTS

RECORD_COLUMNS = ("method", "seed", "first_escape", "bottom_steps", "bottom_escaped", "bottom_ratio", "mean_ratio", "success_rate", "trials",
                  "steps", "cpu_seconds", "engine", "ratios", "escaped", "escapes", "reference_starts")
"""What a held-out run keeps in the data (``near_optimal.figure_of_merit``'s records)."""
COMMAND = "selfrescue-mj near-optimal --docs docs"


def data_name(env: str, *, final: bool = False) -> str:
    """The docs/data study of ``env``'s figure of merit: the development seeds', or the final look's."""
    return f"near_optimal_final_{env}" if final else f"near_optimal_{env}"


def data_of(results: dict[str, dict[str, Any]], *, quick: bool) -> dict[str, dict[str, Any]]:
    """Each env's figure of merit as a study of docs/data, with the reference starts it was held
    against (a final look's also with the earlier looks at the development seeds)."""
    from selfrescue_mj.training.optimal import reference_times

    out = {}
    for env, result in results.items():
        final = result.get("final", False)
        reference = reference_times(result["env_id"])
        extra = {"seeds": result["seeds"], "first_seed": result["first_seed"], "starts": result["starts"], "quick": quick,
                 "reference": {"starts": list(reference["starts"]), "decisions": list(reference["decisions"])}}
        if final:
            extra["earlier_looks"] = earlier_looks(env)
        out[data_name(env, final=final)] = study(
            result["records"], command=(f"selfrescue-mj near-optimal --final --env {env} --docs docs" if final else COMMAND) + (" --quick" if quick else ""),
            columns=RECORD_COLUMNS,
            envs=[result["env_id"]], extra=extra,
            description="the final look: the frozen methods on fresh seeds, once" if final else "issue 13's figure of merit over held-out seeds")
    return out


def write_from_results(docs: Path, results: dict[str, dict[str, Any]], *, quick: bool) -> list[Path]:
    """Keep ``results`` (``near_optimal.figure_of_merit`` per env) in docs/data, then write the page and figure from the data."""
    from selfrescue_mj.reports.data import load_data

    for name, values in data_of(results, quick=quick).items():
        write_study(docs, name, values)
    return write_near_optimal(docs, load_data(docs))


def faster_reference(reference: dict[str, list], check: dict[str, Any] | None) -> tuple[dict[str, list], list[tuple[float, int, int]]]:
    """``reference`` (the first search's fastest escape per start) with each start's time the
    second search's (``check``: the min_time_check study) where that one ran there and was faster;
    and those starts as (x0, first, second)."""
    faster = {r["x0"]: r["cross_entropy"] for r in rows_of(check) if r["cross_entropy"] is not None} if check else {}
    decisions, tightened = [], []
    for x0, first in zip(reference["starts"], reference["decisions"], strict=True):
        second = faster.get(x0)
        if second is not None and second < first:
            tightened.append((x0, first, second))
        decisions.append(min(first, second) if second is not None else first)
    return {"starts": list(reference["starts"]), "decisions": decisions}, tightened


def held_against(record: dict[str, Any], old: list[int], new: list[int]) -> dict[str, Any]:
    """A held-out run's ratios against the ``new`` reference times, from those it kept against the
    ``old``: each start's decisions (a failure's, the step cap) are its ratio times the old time,
    whole numbers, so the new ratios are what the evaluation gives against ``new``."""
    if old == new:
        return record
    ratios = [round(r * a) / b for r, a, b in zip(record["ratios"], old, new, strict=True)]
    return {**record, "ratios": ratios, "mean_ratio": float(np.mean(ratios)), "bottom_ratio": ratios[0]}


def earlier_looks(env: str) -> list[dict[str, str]]:
    """``near_optimal.EARLIER_LOOKS`` of ``env`` as the data and the page hold them. The page reads
    them from the code, the record of that history, not from the data, whose copy is only as right
    as the code that made it (the rover's look was made while one list, the paper model's, stood
    for both envs)."""
    return [{"commit": c, "date": d, "what": w} for c, d, w in near_optimal.EARLIER_LOOKS.get(env, ())]


def results_from_data(data: dict[str, dict[str, Any]], *, final: bool = False) -> dict[str, dict[str, Any]]:
    """Each env with data (``final``: with a final look), as ``near_optimal.figure_of_merit`` returns
    it (summaries recomputed from the records)."""
    results = {}
    for env, env_id in SHORT_NAMES.items():
        store = data.get(data_name(env, final=final))
        if store is None:
            continue
        reference, tightened = faster_reference(store["extra"]["reference"], data.get(f"min_time_check_{env}"))
        records = [held_against(r, store["extra"]["reference"]["decisions"], reference["decisions"]) for r in rows_of(store)]
        rng = np.random.default_rng(SUMMARY_SEED)
        # Data written before the starts were recorded came from the starts planned for it.
        starts = store["extra"].get("starts", near_optimal.starts_of(env, quick=store["extra"]["quick"], final=final))
        summaries = [near_optimal.summarise(name, [r for r in records if r["method"] == name], rng, starts) for name in near_optimal.METHODS]
        results[env] = {"env": env, "env_id": env_id, "records": records, "summaries": [s for s in summaries if s is not None],
                        "seeds": store["extra"]["seeds"], "first_seed": store["extra"]["first_seed"], "starts": starts,
                        "quick": store["extra"]["quick"],
                        "reference": reference, "tightened": tightened, "checked": f"min_time_check_{env}" in data,
                        "provenance": store["provenance"], "final": final,
                        "earlier_looks": earlier_looks(env) if final else []}
    return results


def _reference_words(*found: dict[str, dict[str, Any]]) -> str:
    """Which of RESULTS.md's two searches each env's reference times come from, from the results."""
    parts = []
    for env, env_id in SHORT_NAMES.items():
        result = next((f[env] for f in found if env in f), None)
        if result is None:
            continue
        name = env_id.split("/")[-1]
        if not result["checked"]:
            parts.append(f"on {name} the first's, no second search being in docs/data")
        elif result["tightened"]:
            parts.append(f"on {name} the second's at " + ", ".join(f"x0 = {x0:.4f} ({b} against {a})" for x0, a, b in result["tightened"])
                         + ", the first's elsewhere")
        else:
            parts.append(f"on {name} the first's, the second finding nothing faster where it ran")
    return "the faster of RESULTS.md's two searches, " + "; ".join(parts) if parts else "RESULTS.md's first search"


def _look_words(result: dict[str, Any], env: str) -> tuple[str, str, tuple]:
    """Whether a final look's seeds are fresh, whether it was evaluated once, and what was done
    again with its data since (``near_optimal.FINAL_REREADS``)."""
    fresh = "never used before" if near_optimal.final_seeds_are_fresh() else "**seeds used before**"
    rereads = near_optimal.FINAL_REREADS.get(env, ()) if not result["quick"] else ()
    times = f"{len(rereads)} time" + ("s" if len(rereads) != 1 else "")
    once = "evaluated once" + (f" (its data read again {times} since, training nothing)" if rereads else "")
    return fresh, once, rereads


def final_look(result: dict[str, Any] | None, env: str, development: bool = True) -> list[str]:
    """The final look's section of ``env``: its table and each graded method's verdicts, and the
    earlier looks at the development seeds (``development``: whose section follows); or how to
    make it, where there is none yet."""
    if result is None:
        return [f"*No final look on {SHORT_NAMES[env]} yet: `selfrescue-mj near-optimal --final --env {env} --docs docs` makes it, "
                f"once, on seeds {near_optimal.seed_span(near_optimal.FINAL['first_seed'], near_optimal.FINAL['seeds'][env])}.*", ""]
    fresh, once, rereads = _look_words(result, env)
    lines = [f"### The final look: seeds {near_optimal.seed_span(result['first_seed'], result['seeds'])}, {fresh}, {once}", "",
             f"`{result['provenance']['command']}`, code {result['provenance']['code']}, {result['provenance']['date']}"
             + (" (**a --quick run: not the figures**)" if result["quick"] else "")
             + (" (the code that last wrote this data: the readings since the look are below)" if rereads else "") + ".", "",
             *near_optimal.table(result), ""]
    for name in near_optimal.GRADED:
        lines += [f"{name} against the goals, on the fresh seeds:", "", *(f"- {v}" for v in near_optimal.verdicts(result, name)), ""]
    if rereads:
        lines += ["Since the final look its data was read again, with no run trained again and no setting chosen on these seeds:", "",
                  *(f"- {date}, {commit}: {what};" for commit, date, what in rereads), ""]
    if result["earlier_looks"]:
        where = "below" if development else "their data are not in docs/data"
        lines += [f"The development seeds {near_optimal.FIRST_SEED} on ({where}) were looked at while the method changed:", "",
                  *(f"- {look['date']}, {look['commit']}: {look['what']};" for look in result["earlier_looks"]), ""]
    return lines


def _methods() -> list[str]:
    paper, first, best = (TrainConfig(**near_optimal.METHODS[name]) for name in ("heuristic (paper)", "energy_progress, 3,000 kept",
                                                                                 "near_optimal"))
    return [f"- **heuristic (paper)**: `--preset paper`, the paper's learner and equation (4) read strict, {paper.episodes:,} trials;",
            f"- **energy_progress**: the same learner with the energy-and-progress shaping, {paper.episodes:,} trials;",
            f"- **energy_progress, 3,000 kept**: the preset's settings but energy_progress over {first.episodes:,} trials;",
            f"- **near_optimal**: `--preset near_optimal`: {best.reward}, alpha {best.alpha:g}, epsilon {best.epsilon:g}, "
            f"{best.episodes:,} trials, and every {best.select_every} trials one greedy attempt from the bottom; the run ends with the "
            "table of the fastest attempt (a departure from the paper, which keeps the last table);",
            "- **near_optimal, attempts from the sides**: the same with `--select-from sides`: attempts from the bottom and from x = "
            + " and ".join(f"{x:g}" for x in SELECT_STARTS["sides"][1:]) + " at rest, the table kept the one whose three attempts all "
            "got out in the fewest decisions."]


def page(data: dict[str, dict[str, Any]]) -> str:
    """docs/NEAR_OPTIMAL.md's text from the data."""
    results = results_from_data(data)
    lines = ["# Near-optimal self-rescue: learned escapes against the fastest escapes found", "",
             "Every table and verdict on this page is computed from docs/data by `reproduce_from_data` (no training):", ""]
    finals = results_from_data(data, final=True)
    for env in SHORT_NAMES:
        for final, found in ((True, finals), (False, results)):
            if env in found:
                p, name = found[env]["provenance"], data_name(env, final=final)
                lines.append(f"- [{name}.json]({DATA_DIR}/{name}.json): `{p['command']}`, code {p['code']}, "
                             f"{p['date']}, {', '.join(p['envs'])}" + (" (**a --quick run: not the figures**)" if found[env]["quick"] else ""))
    first, tuning = near_optimal.FINAL["first_seed"], near_optimal.TUNING_SEEDS
    measured = sorted({r["starts"] for r in (*results.values(), *finals.values())}) or [near_optimal.STARTS]  # none yet: the plan
    starts = " or ".join(f"{n:,}" for n in measured)
    fresh = ("that no tuning or development run had used" if near_optimal.final_seeds_are_fresh()
             else "**that overlap the tuning or development seeds**")
    lines += ["", f"Every setting of the `near_optimal` preset ({PRESETS['near_optimal']['reward']}) was chosen on the paper model's seeds "
              f"{near_optimal.seed_span(0, tuning['paper'])} and the rover's {near_optimal.seed_span(0, tuning['rover'])}. The development "
              f"seeds from {near_optimal.FIRST_SEED} were held out from that tuning but looked at on this page while the method changed, "
              "and in RESULTS.md's matched budget (which chooses nothing on them). The final look runs the frozen methods, with the "
              f"paper's learner as the baseline, on seeds from {first} {fresh}, once: `near-optimal --final` refuses a second look. "
              "The methods:", "", *_methods(), "",
              f"Each run is evaluated greedily from the bottom at rest, from {starts} random starts in [{START_RANGE[0]:g}, "
              f"{START_RANGE[1]:g}] at rest, and from the bottom and the {len(REFERENCE_STARTS) - 1} reference starts against each "
              f"start's fastest escape found, an upper bound on its minimum time: {_reference_words(results, finals)}. A policy that does not "
              "get out from a start has no time there: its ratio is censored at the step cap, written \"> value\" where a median or "
              "interval end falls on it, and a seed's mean ratio with such a start is censored at its mean with the cap (a lower "
              "bound). A goal is met only when the far end of its 95% interval is within it; \"undecided\" when the interval crosses it. "
              "The success goal is judged so on each seed's Wilson interval over its random starts: met when every seed's lies at or "
              "above it, missed when one lies wholly below. "
              "The last column names the learner's loop: `compiled` (numba, equation (1) only) or `python`; the two train the same "
              "tables from the same seed (tests/test_compiled_learner.py), at very different cost.", ""]
    for env in SHORT_NAMES:
        words = "equation (1), the paper's model" if env == "paper" else "the MuJoCo rover"
        lines += [f"## {words} ({SHORT_NAMES[env]})", "", *final_look(finals.get(env), env, development=env in results)]
        if env not in results:
            lines += [f"*No {SHORT_NAMES[env]} development-seed data in docs/data at this commit: `selfrescue-mj near-optimal --env {env}` "
                      "measures it.*", ""]
            continue
        result = results[env]
        lines += [f"### The development seeds {near_optimal.seed_span(result['first_seed'], result['seeds'])}", "",
                  *near_optimal.table(result), ""]
        for name in near_optimal.GRADED:
            lines += [f"{name} against the goals:", "", *(f"- {v}" for v in near_optimal.verdicts(result, name)), ""]
        lines += [f"Where the time goes, start by start (the bottom and the {len(REFERENCE_STARTS) - 1} reference starts):", "",
                  *near_optimal.per_start_table(result, result["reference"]), ""]
    if results:
        lines += ["![per-seed ratios](figures/near_optimal.svg)", "",
                  "Each point is one development seed (held out from the tuning, looked at while the method changed); the bar is the "
                  "median, dotted where seeds that do not get out enter it (a lower bound), the dashed line the goal. Seeds above "
                  f"{near_optimal.RATIO_AXIS_TOP:g} are drawn at it as triangles and counted, those censored (not out from the bottom, or from some "
                  "start) in brackets.", ""]
    return "\n".join(lines)


def readme_lines(data: dict[str, dict[str, Any]]) -> list[str]:
    """README.md's lines on the final looks: per env with one, the preset against each of its goals
    (``near_optimal.verdicts``), beside the paper's learner from the bottom (none without a look)."""
    from selfrescue_mj.core.stats import format_censored_ci

    lines = []
    for env, result in results_from_data(data, final=True).items():
        by = {s["method"]: s for s in result["summaries"]}
        preset, paper = by.get("near_optimal"), by.get("heuristic (paper)")
        if preset is None:
            continue
        fresh, once, _ = _look_words(result, env)
        lines += ["", f"Beyond the paper, the `near_optimal` preset on {result['seeds']} seeds of {SHORT_NAMES[env].split('/')[-1]} "
                  f"({near_optimal.seed_span(result['first_seed'], result['seeds'])}: {fresh}, {once}; "
                  f"[docs/NEAR_OPTIMAL.md](docs/NEAR_OPTIMAL.md)) against its {len(near_optimal.GOALS)} goals (a goal is met only where the "
                  "far end of its 95% interval is within it):", "",
                  *(f"- {phrase}" for phrase in near_optimal.verdicts(result))]
        if paper:
            stuck = paper["runs"] - paper["bottom_escaped"]
            lines += ["", f"The paper's learner on the same seeds escapes from the bottom in {format_censored_ci(paper['bottom_ratio'], 3)} "
                      "times the fastest escape found" + (f" ({stuck} of {paper['runs']} seeds do not get out, censored at the step cap)"
                                                          if stuck else "") + "."]
    return lines


def write_near_optimal(docs: Path, data: dict[str, dict[str, Any]]) -> list[Path]:
    """NEAR_OPTIMAL.md and its figure (of the development seeds) from the data; the paths written
    (none without near-optimal data)."""
    results = results_from_data(data)
    if not results and not results_from_data(data, final=True):
        return []
    drawn = near_optimal.draw(results, Path(docs) / "figures") if results else []
    path = Path(docs) / "NEAR_OPTIMAL.md"
    write_text_atomic(path, page(data))
    return [path, *drawn]
