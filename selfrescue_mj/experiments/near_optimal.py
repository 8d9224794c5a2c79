"""How close the learned escapes come to minimum time: the paper's learner, energy_progress and the near_optimal preset over held-out seeds, on both envs.

Issue 13's figure of merit, per method and env, over the seeds held out from tuning (``FIRST_SEED``
on; every setting of the presets was chosen on ``TUNING_SEEDS``):

* the trial of the first escape (goal: 1, as the paper's heuristic);
* the greedy escape from the bottom at rest over its minimum time (goal: at most ``GOALS``'s 1.05);
* the greedy policy's success from ``STARTS`` random starts in [-0.6, -0.4] (goal: at least 99% on
  every seed; the rover's final look from ``FINAL``'s more, enough for a seed to show it);
* the mean, over the bottom and the 20 reference starts of ``optimal.REFERENCE_STARTS``, of each
  start's decisions over its searched minimum (goal: at most 1.10);
* the training budget: trials and decisions, and CPU seconds.

The runs are one sweep per env (the engine: resumable, in parallel), each run kept in its folder
so that its table is held against the reference starts afterwards (``per_start``; cached in the
sweep folder, ``RATIOS_FILE``).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from selfrescue_mj.core.stats import censored_median, censored_median_ci, format_censored, format_censored_ci, wilson_interval
from selfrescue_mj.envs import SHORT_NAMES
from selfrescue_mj.experiments.sweeps.spec import SweepSpec
from selfrescue_mj.training.config import PRESETS

METHODS: dict[str, dict[str, Any]] = {
    "heuristic (paper)": PRESETS["paper"],
    "energy_progress": {**PRESETS["paper"], "reward": "energy_progress"},
    "energy_progress, 3,000 kept": {**PRESETS["near_optimal"], "reward": "energy_progress", "episodes": 3000},
    "near_optimal": PRESETS["near_optimal"],
    "near_optimal, attempts from the sides": {**PRESETS["near_optimal"], "select_from": "sides"},
}
"""The methods side by side: the paper's learner and reward as the project reads them (200 trials,
TrainConfig's default); the same learner on energy_progress; the first candidate of issue 13, the
preset's settings on energy_progress over 3,000 trials; the preset; and the preset with its
attempts made from the bottom and either side of it (``select_from="sides"``)."""
FIRST_SEED = 100
"""The held-out seeds start here; tuning used ``TUNING_SEEDS``."""
TUNING_SEEDS = {"paper": 20, "rover": 4}
"""The presets' settings were chosen on seeds 0 to n - 1 of each env (issue 13's tuning runs)."""
SEEDS = {"paper": 40, "rover": 10}
"""Held-out seeds per method: 40 on equation (1); 10 on the rover, where a near_optimal run costs
about 190 CPU-seconds."""
GRADED = ("near_optimal", "near_optimal, attempts from the sides")
"""The methods the page holds against each goal, one verdict a goal."""
STARTS = 100
"""The random starts a development run's success is measured from."""
GOALS = {"first_escape": 1, "bottom_ratio": 1.05, "success": 0.99, "mean_ratio": 1.10}
"""Issue 13's goals: first escape in trial 1, from the bottom within 5% of minimum time, at least
99% from the starts on every seed, within 10% of each start's minimum time on average."""


def starts_to_show(goal: float, level: float = 0.95) -> int:
    """The fewest starts from which a seed that gets out from all of them has its Wilson lower
    bound at ``goal`` or above: with fewer, the success goal cannot be met however good the policy."""
    n = 1
    while wilson_interval(n, n, level)[0] < goal:
        n += 1
    return n


FINAL = {"first_seed": 1000, "seeds": {"paper": 40, "rover": 20}, "methods": ("heuristic (paper)", *GRADED),
         "starts": {"paper": STARTS, "rover": starts_to_show(GOALS["success"])}}
"""The final look (``near-optimal --final``): the frozen methods, the paper's learner beside them as
the baseline, on seeds no earlier run used, evaluated once (the command refuses a second look).
The paper model's look was made from STARTS random starts, before it was seen that 100 of 100 give
a Wilson lower bound of only 0.963, below the success goal; the rover's, not yet made then, runs
from as many as a seed needs to meet it (``starts_to_show``)."""
EARLIER_LOOKS = {
    "paper": (
        ("6c1618a", "2026-12-15", "the first page: the paper's learner, energy_progress and its 3,000-trial candidate"),
        ("43a23a0", "2026-12-15", "the near_optimal preset, tuned on seeds 0-19, then run on these seeds"),
        ("78c861e", "2026-12-15", "--select-from sides added and run on these seeds"),
        ("4ed3d10", "2026-12-17", "the same runs at full size kept in docs/data; RESULTS.md's matched budget runs these seeds too"),
    ),
    "rover": (
        ("6c1618a", "2026-12-15", "the first page: the paper's learner, energy_progress and its 3,000-trial candidate, on seeds 100-109"),
        ("43a23a0", "2026-12-15", "the near_optimal preset, tuned on seeds 0-3, then run on seeds 100-109"),
        ("78c861e", "2026-12-15", "--select-from sides added and run on seeds 100-109"),
    ),
}
"""When each env's seeds from FIRST_SEED on were looked at while the method changed (git log of
docs/NEAR_OPTIMAL.md): commit, date, what was run. Each final look's page lists its env's."""
FINAL_REREADS = {"paper": (
    ("cc9b96d", "2026-12-17", "the same trained tables evaluated again from the same starts, to record each start's escapes and the "
     "learner's loop (every earlier column equal value for value)"),
    ("1fe9bef", "2026-12-17", "the success goal judged on each seed's Wilson interval, not its count (a stricter rule)"),
    ("c3f8c67", "2026-12-17", "a censored median bounded below by its runs at their budget, not by the budget (a lower bound nearer the "
     "data)"),
)}
"""After the final look, what was done again with its data, by env: commit, date, what. No run was
trained again and no setting chosen on these seeds; rules of reading changed for every page at once."""
QUICK = {"seeds": 2, "episodes": 4, "max_steps": 200, "starts": 3, "select_every": 2}
"""What ``quick`` keeps (the tests): a few short runs of each method (each run then held against
the 21 reference starts, every failure there at the cost of the step cap: on the rover 210
greedy attempts)."""
RATIO_AXIS_TOP = 2.0
"""The per-seed figure's ratio axis ends at twice the fastest escape found: a policy that fails from
a start counts its step cap there, about ten times, which would flatten every other seed."""
RATIOS_FILE = "per_start.json"
"""Each kept run's escapes against the reference starts, by task key, with the minimum times they
were held against."""


def _points(quick: bool) -> dict[str, dict[str, tuple]]:
    """Each method as a grid point of the sweep (under ``quick``, with QUICK's short runs)."""
    points = {}
    for name, method in METHODS.items():
        point = {option: (value,) for option, value in method.items()}
        if quick:
            point.update(episodes=(QUICK["episodes"],), max_steps=(QUICK["max_steps"],))
            if "select_every" in point:
                point["select_every"] = (QUICK["select_every"],)
        points[name] = point
    return points


def spec(env: str, *, quick: bool = False, seeds: int | None = None, methods: Sequence[str] | None = None,
         final: bool = False) -> SweepSpec:
    """The sweep of the methods (default: all of METHODS; ``final``: FINAL's, on its fresh seeds) on
    ``env`` ("paper" or "rover") over held-out seeds."""
    points = _points(quick)
    grid = tuple(points[name] for name in (methods or (FINAL["methods"] if final else METHODS)))
    count = seeds if seeds is not None else QUICK["seeds"] if quick else (FINAL["seeds"] if final else SEEDS)[env]
    return SweepSpec(base={"env_id": SHORT_NAMES[env]}, grid=grid, seeds=count, first_seed=FINAL["first_seed"] if final else FIRST_SEED,
                     starts=starts_of(env, quick=quick, final=final), save_runs=True,
                     description=f"issue 13's figure of merit on {SHORT_NAMES[env]}: {len(grid)} methods over held-out seeds")


def starts_of(env: str, *, quick: bool, final: bool) -> int:
    """The random starts each run's success is measured from: QUICK's, the final look's, or STARTS."""
    return QUICK["starts"] if quick else FINAL["starts"][env] if final else STARTS


def method_of(env: str, *, quick: bool = False, seeds: int | None = None, final: bool = False) -> dict[str, str]:
    """Each task key of ``spec(env, ...)`` and the name of its method (the rows of results.csv do
    not say which preset made them)."""
    return {task.key: name for name in (FINAL["methods"] if final else METHODS)
            for task in spec(env, quick=quick, seeds=seeds, methods=(name,), final=final).tasks()}


def per_start(folder: Path, rows: Sequence[dict[str, Any]], backend) -> dict[str, dict[str, Any]]:
    """Each run's greedy policy from the reference starts against their minimum times
    (``evaluation.against_minimum_time``), computed once per kept run, on ``backend``'s workers,
    and cached in ``folder``."""
    from selfrescue_mj.core.files import write_text_atomic
    from selfrescue_mj.experiments.sweeps.engine import RUNS_DIR
    from selfrescue_mj.training.optimal import reference_times

    path = folder / RATIOS_FILE
    reference = reference_times(rows[0]["env_id"]) if rows else None
    try:
        saved = json.loads(path.read_text()) if path.is_file() else {}
    except (OSError, ValueError):
        saved = {}  # a cache: a torn or foreign file is measured again
    # Measured against other minimum times (minimum_times.json searched again): measured again; so
    # is a run kept before the report marked which starts got out.
    cached = saved.get("runs", {}) if isinstance(saved, dict) and reference and saved.get("reference") == reference["decisions"] else {}
    cached = {task: report for task, report in cached.items() if "escapes" in report}
    missing = [row["task"] for row in rows if row["task"] not in cached]
    for task, report in backend.map(against_minimum, [(task, str(folder / RUNS_DIR / task)) for task in missing]):
        cached[task] = report
    if missing:
        write_text_atomic(path, json.dumps({"reference": reference["decisions"], "runs": cached}, indent=1) + "\n")
    return cached


def against_minimum(item: tuple[str, str]) -> tuple[str, dict[str, Any]]:
    """One kept run (task key, run folder) against the per-start minimum times: what ``per_start`` keeps of it."""
    from selfrescue_mj.training import run_folder as runs
    from selfrescue_mj.training.evaluation import against_minimum_time

    task, run_dir = item
    config = runs.load_config(run_dir)
    learner, _ = runs.load_table(run_dir, config)
    learner.rng = np.random.default_rng(config.seed)  # ties seeded as evaluate_run seeds them
    env, grid = config.make_env(), config.grid()
    try:
        report = against_minimum_time(env, grid, learner, config)
    finally:
        env.close()
    return task, {key: report[key] for key in ("ratios", "mean_ratio", "bottom_ratio", "escaped", "escapes", "starts")}


def figure_of_merit(env: str, out: Path, backend, *, quick: bool = False, progress: bool = True,
                    seeds: int | None = None, final: bool = False) -> dict[str, Any]:
    """Run (or resume) ``env``'s sweep into ``out``/``env`` (``final``: FINAL's, into
    ``out``/final/``env``) and measure it: per method, each seed's record (``records``) and the
    medians with 95% bootstrap intervals (``summaries``)."""
    from selfrescue_mj.experiments.sweeps.engine import run_sweep
    from selfrescue_mj.experiments.sweeps.tables import SUMMARY_SEED, typed

    sweep = spec(env, quick=quick, seeds=seeds, final=final)
    folder = out / "final" / env if final else out / env
    rows = typed(run_sweep(sweep, folder, backend, progress=progress))
    names = method_of(env, quick=quick, seeds=seeds, final=final)
    ratios = per_start(folder, rows, backend)
    records = []
    for row in rows:
        ratio = ratios[row["task"]]
        records.append({"method": names[row["task"]], "seed": row["seed"], "first_escape": row["first_escape"],
                        "bottom_steps": row["bottom_steps"], "bottom_escaped": bool(row["bottom_escaped"]),
                        "bottom_ratio": ratio["bottom_ratio"], "mean_ratio": ratio["mean_ratio"],
                        "success_rate": row["success_rate"], "trials": row["trials"], "steps": row["steps"],
                        "cpu_seconds": row["cpu_seconds"], "engine": row["engine"], "ratios": ratio["ratios"], "escaped": ratio["escaped"],
                        "reference_starts": ratio["starts"], "escapes": ratio["escapes"]})
    records.sort(key=lambda r: (list(METHODS).index(r["method"]), r["seed"]))
    rng = np.random.default_rng(SUMMARY_SEED)
    summaries = [summarise(name, [r for r in records if r["method"] == name], rng, sweep.starts) for name in METHODS]
    return {"env": env, "env_id": SHORT_NAMES[env], "records": records, "summaries": [s for s in summaries if s is not None],
            "seeds": sweep.seeds, "first_seed": sweep.first_seed, "starts": sweep.starts, "quick": quick, "final": final}


def summarise(name: str, records: Sequence[dict[str, Any]], rng: np.random.Generator, starts: int) -> dict[str, Any] | None:
    """One method's figure of merit over its seeds (None if it has no runs): each median with its
    95% interval as ``censored_median_ci`` gives them. Censored, never averaged with the cap: the
    first escape of a run that never escaped (at its trials), the escape from the bottom of a
    policy that does not get out (at the step cap), and the mean per-start ratio of a policy that
    fails from some start (at its mean with the cap there, a lower bound)."""
    if not records:
        return None

    success = np.array([r["success_rate"] for r in records])
    # Each seed's success is a sample of its random starts: its Wilson interval.
    bounds = [wilson_interval(round(rate * starts), starts) for rate in success]
    never = [r["first_escape"] is None for r in records]
    stuck = [not r["bottom_escaped"] for r in records]
    capped = [r["escaped"] < r["reference_starts"] for r in records]
    return {
        "method": name, "runs": len(records),
        "first_escape": censored_median_ci([r["trials"] if n else r["first_escape"] for r, n in zip(records, never, strict=True)], never, rng),
        "first_in_trial_1": sum(r["first_escape"] == 1 for r in records),
        "bottom_ratio": censored_median_ci([r["bottom_ratio"] for r in records], stuck, rng),
        "bottom_steps": censored_median_ci([r["bottom_steps"] for r in records], stuck, rng),
        "bottom_escaped": len(records) - sum(stuck),
        "success_min": float(success.min()), "success_at_goal": int((success >= GOALS["success"]).sum()), "starts": starts,
        "success_low": min(low for low, _ in bounds), "success_below": sum(high < GOALS["success"] for _, high in bounds),
        "mean_ratio": censored_median_ci([r["mean_ratio"] for r in records], capped, rng),
        "trials": int(np.median([r["trials"] for r in records])), "steps": float(np.median([r["steps"] for r in records])),
        "cpu_seconds": float(np.median([r["cpu_seconds"] for r in records])),
        "engines": sorted({r["engine"] for r in records}),
        "capped_seeds": sum(capped),
    }


def interval(value: tuple[tuple[float, bool], ...]) -> tuple[float, float]:
    """A ``censored_median_ci``'s ends as numbers for ``goal_verdict``: a censored end is only a
    lower bound, so a censored upper end is infinite (no goal "at most" can be met with it)."""
    (_, _), (low, _), (high, censored) = value
    return low, float("inf") if censored else high


def minimum_from_bottom(env_id: str) -> int:
    """``env_id``'s searched minimum time from the bottom at rest (selfrescue_mj/training/minimum_times.json)."""
    from selfrescue_mj.training.optimal import reference_times

    reference = reference_times(env_id)
    if reference is None:
        raise ValueError(f"selfrescue_mj/training/minimum_times.json has no entry for {env_id}: run selfrescue-mj min-time --reference --env all")
    return int(reference["decisions"][0])


def final_seeds_are_fresh() -> bool:
    """Whether the final look's seeds lie past every tuning and development seed, on each env."""
    return all(FINAL["first_seed"] >= max(TUNING_SEEDS[env], FIRST_SEED + SEEDS[env]) for env in SEEDS)


def seed_span(first: int, count: int) -> str:
    """``count`` seeds from ``first`` as the pages write them: "1000-1039"."""
    return f"{first}-{first + count - 1}"


def table(result: dict[str, Any]) -> list[str]:
    """The figure of merit as a Markdown table (against ``result``'s reference times where it
    carries them); censored medians and ends are written "> value"."""
    minimum = result["reference"]["decisions"][0] if "reference" in result else minimum_from_bottom(result["env_id"])
    seeds = f"seeds {seed_span(result['first_seed'], result['seeds'])}"
    starts = result["starts"]
    lines = [f"| method ({seeds}) | trial of 1st escape (in trial 1) | greedy from the bottom (fastest found {minimum}; seeds out) | "
             f"over the fastest found (goal <= {GOALS['bottom_ratio']:.2f}) | success from {starts} random starts: lowest seed (seeds >= "
             f"{GOALS['success']:.0%}) | mean per-start ratio (goal <= {GOALS['mean_ratio']:.2f}; seeds out from every start) | "
             "trials, decisions | CPU s per run (learner's loop) |",
             "|---|---|---|---|---|---|---|---|"]
    for s in result["summaries"]:
        runs = s["runs"]
        lines.append(f"| {s['method']} | {format_censored_ci(s['first_escape'], 0)} ({s['first_in_trial_1']} of {runs}) | "
                     f"{format_censored_ci(s['bottom_steps'], 1)} ({s['bottom_escaped']} of {runs}) | {format_censored_ci(s['bottom_ratio'], 3)} | "
                     f"{s['success_min']:.2f} ({s['success_at_goal']} of {runs}) | {format_censored_ci(s['mean_ratio'], 3)} "
                     f"({runs - s['capped_seeds']} of {runs}) | {s['trials']:,}, {s['steps']:,.0f} | {s['cpu_seconds']:,.2f} ({', '.join(s['engines'])}) |")
    return lines


def per_start_table(result: dict[str, Any], reference: dict[str, list] | None = None) -> list[str]:
    """Each reference start's minimum time and every method's median escape over it, across seeds:
    where the learned policies lose their time (``reference``: the starts and their minimum
    times, by default those of minimum_times.json)."""
    from selfrescue_mj.training.optimal import reference_times

    reference = reference or reference_times(result["env_id"])
    methods = [s["method"] for s in result["summaries"]]
    def median(name: str, i: int) -> str:
        mine = [r for r in result["records"] if r["method"] == name]
        return format_censored(censored_median([r["ratios"][i] for r in mine], [not r["escapes"][i] for r in mine]), 2)

    lines = ["| start x0 (at rest) | fastest found | " + " | ".join(f"{name}: median over the fastest" for name in methods) + " |",
             "|---|---|" + "---|" * len(methods)]
    for i, (x0, fastest) in enumerate(zip(reference["starts"], reference["decisions"], strict=True)):
        label = f"{x0:.4f} (bottom)" if i == 0 else f"{x0:.4f}"
        lines.append(f"| {label} | {fastest} | " + " | ".join(median(name, i) for name in methods) + " |")
    return lines


def unreachable(starts: int) -> str:
    """What the success goal's verdict cannot say from ``starts`` random starts (nothing when it can)."""
    if starts >= starts_to_show(GOALS["success"]):
        return ""
    best = wilson_interval(starts, starts)[0]
    return (f" (from {starts} starts even {starts} of {starts} give only {best:.3f}, so this goal cannot be met here: that takes "
            f"{starts_to_show(GOALS['success'])} starts)")


def success_verdict(summary: dict[str, Any]) -> str:
    """The success goal (every seed at GOALS["success"] or more from random starts), by the same
    rule as the medians': met when every seed's Wilson interval lies at or above it, missed when
    some seed's lies wholly below it, else undecided (from fewer starts than ``starts_to_show``
    gives, "met" is out of reach: 100 of 100 reach only 0.963)."""
    if summary["success_low"] >= GOALS["success"]:
        return "met"
    return "missed" if summary["success_below"] else "undecided"


def verdicts(result: dict[str, Any], method: str = "near_optimal") -> list[str]:
    """Which of GOALS ``method`` meets on ``result``'s env, one phrase each, from its summary: a
    goal on a median is met only when the far end of its 95% interval is within it, missed when
    the whole interval is past it, and undecided when the interval crosses it."""
    from selfrescue_mj.core.stats import goal_verdict

    s = next((s for s in result["summaries"] if s["method"] == method), None)
    if s is None:
        return []
    capped = (f"; {s['capped_seeds']} of {s['runs']} seeds fail from some start, their ratio censored at its mean with the step "
              "cap there (a lower bound)") if s["capped_seeds"] else ""
    stuck = s["runs"] - s["bottom_escaped"]
    stuck = f"; {stuck} of {s['runs']} seeds do not get out, censored at the step cap" if stuck else ""
    return [
        f"{goal_verdict(interval(s['first_escape']), GOALS['first_escape'])}: median first escape in trial "
        f"{format_censored_ci(s['first_escape'], 0)} ({s['first_in_trial_1']} of {s['runs']} seeds in trial 1)",
        f"{goal_verdict(interval(s['bottom_ratio']), GOALS['bottom_ratio'])}: median escape from the bottom "
        f"{format_censored_ci(s['bottom_ratio'], 3)} x the fastest found (goal {GOALS['bottom_ratio']:.2f}){stuck}",
        f"{success_verdict(s)}: {s['success_at_goal']} of {s['runs']} seeds at {GOALS['success']:.0%} or more from the "
        f"{s['starts']} random starts (lowest {s['success_min']:.2f}); a seed's 95% Wilson interval over its starts reaches down to "
        f"{s['success_low']:.3f} at the lowest, and {s['success_below']} seed(s) are below {GOALS['success']:.0%} with confidence"
        + unreachable(s["starts"]),
        f"{goal_verdict(interval(s['mean_ratio']), GOALS['mean_ratio'])}: median mean per-start ratio "
        f"{format_censored_ci(s['mean_ratio'], 3)} (goal {GOALS['mean_ratio']:.2f}){capped}",
    ]


def draw(results: dict[str, dict[str, Any]], figures_dir: Path) -> list[Path]:
    """The per-seed figure: each seed's escape from the bottom and mean per-start ratio, per method
    and env, with the goals drawn in."""
    from selfrescue_mj.viz import figures

    per_seed = {env: {name: {key: [r[key] for r in result["records"] if r["method"] == name] for key in ("bottom_ratio", "mean_ratio")}
                      for name in METHODS} for env, result in results.items()}
    bounds = {"bottom_ratio": lambda r: not r["bottom_escaped"], "mean_ratio": lambda r: r["escaped"] < r["reference_starts"]}
    censored = {env: {name: {key: [bound(r) for r in result["records"] if r["method"] == name] for key, bound in bounds.items()}
                      for name in METHODS} for env, result in results.items()}
    goals = {"bottom_ratio": GOALS["bottom_ratio"], "mean_ratio": GOALS["mean_ratio"]}
    return figures.save(figures.near_optimal(per_seed, goals, "Learned escapes over the fastest found, per development seed",
                                             cap=RATIO_AXIS_TOP, censored=censored), figures_dir, "near_optimal")
