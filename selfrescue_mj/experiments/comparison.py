"""The field's learners side by side on one env: the paper's Q-learner under three rewards, Sarsa(lambda) with tile coding, and SB3's DQN and PPO, trained and measured alike.

Every learner gets the same trials (``TRIALS``, of at most 1000 decisions, each from the bottom at
rest as the paper's; the deep learners also stop at ``baselines.DEFAULT_TIMESTEPS`` environment
steps, of which DQN's exploration schedule is a fraction), the same reset seeds, the same greedy evaluation (from
the bottom at rest and from 100 starts) and the same probe during training (the environment
steps until the greedy policy first escapes from the bottom). A sweep per kind of learner
(``KINDS``), since the deep runs cost a hundred times more, each over its own seeds (``SEEDS``):
the tabular learners, the deep ones on the three actions, and the throttle's on the continuous twin.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from selfrescue_mj.core.stats import format_ci, median_ci
from selfrescue_mj.envs import CONTINUOUS_ENV_IDS, CONTINUOUS_TWINS, ROVER_ENV_ID
from selfrescue_mj.experiments.sweeps.spec import SweepSpec
from selfrescue_mj.learners.deep import PPO_ENVS, ZOO_CONTINUOUS_TIMESTEPS  # constants: the module imports no torch until asked to train
from selfrescue_mj.training.config import PRESETS

TRIALS = 200
"""Trials of training per run, every learner."""
STARTS = 100
"""Greedy evaluation starts per run, drawn in [-0.6, -0.4] at rest."""
TABULAR = (
    {"learner": "q_learning", "reward": "standard"},
    {"learner": "q_learning", "reward": "heuristic"},
    {"learner": "q_learning", "reward": "energy_progress"},
    PRESETS["sarsa_lambda"],
)
"""The tabular methods: the paper's Q-learner (its defaults: 20 x 20, alpha 0.5, gamma 0.95,
epsilon 0.1) under three rewards, and Sutton & Barto's Sarsa(lambda) (config.PRESETS)."""
DEEP = ({"learner": "dqn", "reward": "standard"}, {"learner": "ppo", "reward": "standard"})
"""The deep methods, on the -1 reward their RL Zoo hyperparameters were tuned for."""
ROVER_FULL = tuple({**method, "observation": "full"} for method in DEEP)
"""On the rover the deep learners also see its whole observation, not only the paper's (x, v)."""
CONTINUOUS = ({"learner": "sac", "reward": "continuous"}, {"learner": "td3", "reward": "continuous"},
              {"learner": "ppo", "reward": "continuous"})
"""The learners of a throttle u in [-1, 1], on each env's continuous twin (envs.CONTINUOUS_TWINS),
on Gymnasium's continuous reward (-0.1 u^2 a step, +100 out), the one their RL Zoo
hyperparameters were tuned for."""
CONTINUOUS_BUDGET = 50_000
"""The continuous learners' environment steps: the RL Zoo's budget (learners.deep.ZOO_CONTINUOUS_TIMESTEPS)
up to this, SAC's own. TD3's Zoo budget, 300,000, would cost 2.7 CPU-hours a run on this machine
(32 ms a step: a gradient step of three 400 x 300 networks per environment step), so TD3 runs a
sixth of it; PPO's is 20,000."""
FULL_THROTTLE = 0.95
"""A decision whose |u| is at least this counts as bang-bang's full throttle."""
BANG_BANG_SHARE = 0.9
"""A policy whose greedy decisions are at full throttle this often or more is called bang-bang."""
IDLE_THROTTLE = 0.05
"""A decision whose |u| is at most this holds the throttle near zero: standing still, which
Gymnasium's continuous reward (-0.1 u^2 a step) charges next to nothing for."""
DEEP_LIFE = DEEP[:1]
"""The deep methods with a single life: DQN. PPO learns from its 16 envs at once (the RL Zoo's
setting), 16 robots and not one, so a single life is not its measure."""
PARALLEL = ("ppo",)
"""Learners whose trials run side by side (on the three actions; on the throttle the Zoo gives PPO
one env), so that "the trial of the first escape" is only the order in which trials ended: the
table leaves it out for them (``in_parallel``)."""
LIFE_CAP_ROVER = 30_000
"""The learners' single lives on the rover end here (958 simulated s, 16 minutes), not at the
reproduce section's 200,000, which would cost 200 CPU-seconds a life of every learner that does
not get out. (It was set when PitEscape-v0's rover turned sideways in long lives; v1 does not,
terrain.TRENCH_HALF_WIDTH.) On the paper's model every life uses reproduce's cap."""
CURVE_START = 100
"""The first environment step count of the learning curves (their axis is logarithmic)."""
QUICK = {"trials": 6, "seeds": 2, "starts": 3, "timesteps": {"dqn": 1200, "ppo": 2560}, "continuous_timesteps": 128, "max_steps": 150}
"""What ``quick`` (the tests, reproduce --quick) keeps: a few short runs of each method. PPO's
2,560 environment steps are ten of its rollouts of 16 x 16, so each of its 16 envs ends at least
one trial of 150; DQN's 1,200 train 100 gradient steps after its 1,000 of random actions. The
throttle's learners take 128: 28 gradient steps of TD3's after its 100 random ones, four of SAC's
updates, sixteen of PPO's rollouts of 8."""


SEEDS = {"tabular": 20, "deep": 10, "continuous": 5}
"""The comparison's sweeps, each in a folder of its name, and the seeds of each: they differ in cost."""
KINDS = tuple(SEEDS)


def methods(env_id: str, kind: str, full: bool = False) -> tuple[dict[str, Any], ...]:
    """The methods of one of the sweeps (``kind``, one of KINDS) on ``env_id``; with ``full``, on
    the rover, the deep learners on its full observation too (twice the deep runs' cost, so asked for)."""
    if kind == "tabular":
        return TABULAR
    if kind == "continuous":
        return CONTINUOUS
    return DEEP + (ROVER_FULL if full and env_id == ROVER_ENV_ID else ())


def spec(env_id: str, kind: str, *, quick: bool = False, seeds: int | None = None, full: bool = False) -> SweepSpec:
    """The sweep of ``kind``'s methods on ``env_id`` (the continuous ones on its continuous twin):
    each method a grid of its own, so that a method's options do not cross with another's."""
    base: dict[str, Any] = {"env_id": CONTINUOUS_TWINS[env_id] if kind == "continuous" else env_id,
                            "episodes": QUICK["trials"] if quick else TRIALS}
    if quick:
        base["max_steps"] = QUICK["max_steps"]
    grid = []
    for method in methods(env_id, kind, full):
        point = {name: (value,) for name, value in method.items()}
        if kind == "continuous":
            point["timesteps"] = (QUICK["continuous_timesteps"] if quick else min(ZOO_CONTINUOUS_TIMESTEPS[method["learner"]], CONTINUOUS_BUDGET),)
        elif kind == "deep" and quick:
            point["timesteps"] = (QUICK["timesteps"][method["learner"]],)
        grid.append(point)
    count = seeds if seeds is not None else QUICK["seeds"] if quick else SEEDS[kind]
    return SweepSpec(base=base, grid=tuple(grid), seeds=count, starts=QUICK["starts"] if quick else STARTS, probe=True, keep_trials=True,
                     description=f"the field's learners on {base['env_id']}: {kind}")


def single_life_spec(env_id: str, deep: bool, *, quick: bool = False, seeds: int | None = None) -> SweepSpec:
    """Every method's single life on ``env_id``: one trial from scratch, no reset, capped only at
    the single-life budget (``reproduce.SINGLE_LIFE_CAP``, on the rover ``LIFE_CAP_ROVER``; DQN
    also at its environment-step budget, of which its exploration schedule is a fraction)."""
    from selfrescue_mj.experiments.paper import SINGLE_LIFE_CAP
    from selfrescue_mj.learners.deep import DEFAULT_TIMESTEPS

    cap = (LIFE_CAP_ROVER if env_id == ROVER_ENV_ID else SINGLE_LIFE_CAP[env_id]) // (100 if quick else 1)
    grid = []
    for method in DEEP_LIFE if deep else TABULAR:
        point = {name: (value,) for name, value in method.items()}
        if deep:
            point["timesteps"] = (min(cap, QUICK["timesteps"][method["learner"]] if quick else DEFAULT_TIMESTEPS),)
        grid.append(point)
    count = seeds if seeds is not None else QUICK["seeds"] if quick else SEEDS["deep" if deep else "tabular"]
    return SweepSpec(base={"env_id": env_id, "episodes": 1, "max_steps": cap}, grid=tuple(grid), seeds=count,
                     description=f"the field's learners' single life on {env_id}: {'deep' if deep else 'tabular'}")


def single_life(rows: Sequence[dict[str, Any]], dt: float | None, rng: np.random.Generator) -> list[str]:
    """The single-life table: decisions (and, on the rover, simulated seconds) until each method
    first gets out; a life that never did counts its whole budget (a lower bound)."""
    groups = by_method(rows)
    lines = ["| method | lives | decisions to get out [95% CI] | " + ("simulated time | " if dt else "") + "never got out (budget) |",
             "|---|---|---|" + ("---|" if dt else "") + "---|"]
    for name, runs in groups.items():
        budget = [min(r["max_steps"], r["timesteps"]) if r["timesteps"] else r["max_steps"] for r in runs]
        decisions = [r["first_escape_steps"] if r["first_escape_steps"] is not None else b for r, b in zip(runs, budget, strict=True)]
        median = median_ci(decisions, rng)
        never = sum(r["first_escape"] is None for r in runs)
        time_cell = f"{median[0] * dt:,.1f} s | " if dt else ""
        lines.append(f"| {name} | {len(runs)} | {format_ci(median)} | {time_cell}{never} ({max(budget):,}) |")
    return lines


def in_parallel(row: dict[str, Any]) -> bool:
    """Whether the run's trials ran side by side (PARALLEL)."""
    return row["learner"] in PARALLEL and row["env_id"] not in CONTINUOUS_ENV_IDS


def ordered_names() -> list[str]:
    """Every method's name, in the order of TABULAR, DEEP, ROVER_FULL and CONTINUOUS."""
    methods = [{"observation": "paper_state", "env_id": "", **m} for m in TABULAR + DEEP + ROVER_FULL]
    methods += [{"observation": "paper_state", "env_id": CONTINUOUS_ENV_IDS[0], **m} for m in CONTINUOUS]
    return [method_name(m) for m in methods]


def by_method(rows: Sequence[dict[str, Any]]) -> dict[str, list[dict[str, Any]]]:
    """Runs by method, in the order of TABULAR, DEEP, ROVER_FULL and CONTINUOUS (not the order they finished)."""
    order = {name: i for i, name in enumerate(ordered_names())}
    groups: dict[str, list[dict[str, Any]]] = {}
    for row in rows:
        groups.setdefault(method_name(row), []).append(row)
    return dict(sorted(groups.items(), key=lambda item: order.get(item[0], len(order))))


READING_NAMES = {"heuristic": "heuristic (strict)", "heuristic_geq": "heuristic (>= 0)"}
"""Equation (4)'s rewards by the reading of its lost signs, as the tables name them."""


def method_name(row: dict[str, Any]) -> str:
    """How a table names a run's method: learner, reward when it is a choice, observation when full."""
    name = {"q_learning": "Q-learning", "sarsa_lambda": "Sarsa(lambda)", "dqn": "DQN", "ppo": "PPO", "sac": "SAC", "td3": "TD3"}[row["learner"]]
    if row["learner"] == "q_learning":
        name += f", {READING_NAMES.get(row['reward'], row['reward'])}"
    if row["learner"] == "ppo" and row.get("env_id") in CONTINUOUS_ENV_IDS:
        name += ", throttle"
    if row.get("observation") == "full":
        name += ", full obs."
    return name


def summarise(rows: Sequence[dict[str, Any]], minimum_time: int | None, rng: np.random.Generator) -> list[dict[str, Any]]:
    """Per method (in ``by_method``'s order): medians with 95% bootstrap intervals over its
    seeds. A run that never escaped counts the trials it ran + 1 and the environment steps it
    trained + 1, and a greedy policy that never escaped from the bottom its step cap (so a
    median that lands there is a lower bound, marked by the counts beside it)."""
    groups = by_method(rows)
    out = []
    for name, runs in groups.items():
        # Censored at what the run had: trials run + 1, environment steps trained + 1.
        first = [r["first_escape"] if r["first_escape"] is not None else r["trials"] + 1 for r in runs]
        first_steps = [r["first_escape_steps"] if r["first_escape"] is not None else r["steps"] + 1 for r in runs
                       if r["first_escape"] is None or r["first_escape_steps"] is not None]
        greedy = [r["greedy_escape_steps"] if r["greedy_escape_steps"] is not None else r["steps"] + 1 for r in runs]
        bottom = [r["bottom_steps"] for r in runs]
        distinct = len({(r["steps"], r["first_escape_steps"], r["greedy_escape_steps"], r["bottom_steps"]) for r in runs})
        summary = {
            "method": name, "runs": len(runs), "distinct_runs": distinct, "starts": runs[0]["starts"], "trials": runs[0]["episodes"],
            "trials_to_first_escape": None if in_parallel(runs[0]) else median_ci(first, rng),
            "never_escaped": sum(r["first_escape"] is None for r in runs),
            "steps_to_first_escape": median_ci(first_steps, rng),
            "steps_until_greedy_escapes": median_ci(greedy, rng), "greedy_never": sum(r["greedy_escape_steps"] is None for r in runs),
            "greedy_bottom_steps": median_ci(bottom, rng), "greedy_bottom_escapes": sum(r["bottom_escaped"] for r in runs),
            "success_rate": median_ci([r["success_rate"] for r in runs], rng),
            "steps_trained": float(np.median([r["steps"] for r in runs])),
            "wall_seconds": float(np.median([r["wall_seconds"] for r in runs])), "cpu_seconds": float(np.median([r["cpu_seconds"] for r in runs])),
        }
        if minimum_time:
            summary["over_minimum"] = summary["greedy_bottom_steps"][0] / minimum_time - 1.0
        out.append(summary)
    return out


def bang_bang(throttles: Sequence[dict[str, Any]], rows: Sequence[dict[str, Any]], minimum_time: int,
              rng: np.random.Generator) -> list[dict[str, Any]]:
    """The continuous policies against bang-bang control, per method (in ``by_method``'s order):
    each run's share of greedy decisions from the bottom at full throttle (|u| >= FULL_THROTTLE),
    their median with its 95% bootstrap interval (``share``), the runs at BANG_BANG_SHARE or more,
    the runs whose greedy policy escapes from the bottom, and its decisions over ``minimum_time``
    (a failure censored at its step cap), and ``verdict``: "bang-bang" where the whole interval
    of the share is at BANG_BANG_SHARE or more, "not bang-bang" where it is below, else "undecided";
    and ``idle``, the median share of decisions near zero throttle (|u| <= IDLE_THROTTLE) with its interval."""
    from selfrescue_mj.core.stats import censored_median_ci

    by_run = {(t["method"], int(t["seed"])): t["u"] for t in throttles}
    out = []
    for name, runs in by_method([r for r in rows if (method_name(r), int(r["seed"])) in by_run]).items():
        magnitudes = [np.abs(np.asarray(by_run[name, int(r["seed"])], dtype=float)) for r in runs]
        shares = [float(np.mean(u >= FULL_THROTTLE)) for u in magnitudes]
        failed = [not r["bottom_escaped"] for r in runs]
        share = median_ci(shares, rng)
        idle = median_ci([float(np.mean(u <= IDLE_THROTTLE)) for u in magnitudes], rng)
        verdict = "bang-bang" if share[1] >= BANG_BANG_SHARE else "not bang-bang" if share[2] < BANG_BANG_SHARE else "undecided"
        out.append({"method": name, "runs": len(runs), "share": share, "bang_bang_runs": sum(v >= BANG_BANG_SHARE for v in shares),
                    "escapes": len(runs) - sum(failed), "verdict": verdict, "idle": idle,
                    "over_minimum": censored_median_ci([r["bottom_steps"] / minimum_time for r in runs], failed, rng)})
    return out


def throttle_figure(throttles: Sequence[dict[str, Any]], bang_bang_u: Sequence[float], words: str):
    """The throttle learners' greedy control from the bottom, a panel per method in ``by_method``'s
    order and a line per run in seed order, over the bang-bang control of the fastest escape found."""
    from selfrescue_mj.viz import figures

    panels: dict[str, list[np.ndarray]] = {}
    for run in sorted(throttles, key=lambda t: int(t["seed"])):
        panels.setdefault(run["method"], []).append(np.asarray(run["u"], dtype=float))
    ordered = {name: panels[name] for name in ordered_names() if name in panels}
    return figures.throttles(ordered, np.asarray(bang_bang_u, dtype=float), f"The throttle learners on the {words}: greedy control from the bottom",
                             FULL_THROTTLE)


def table(summaries: Sequence[dict[str, Any]], minimum_time: int | None) -> list[str]:
    """The comparison as a Markdown table."""
    starts = summaries[0]["starts"] if summaries else STARTS
    lines = ["| method | runs | trials to 1st escape | env steps to 1st escape | env steps until greedy escapes | "
             f"greedy steps from bottom{f' (min {minimum_time})' if minimum_time else ''} | success from {starts} starts | "
             "CPU s per run |",
             "|---|---|---|---|---|---|---|---|"]
    for s in summaries:
        never = f" ({s['never_escaped']} never)" if s["never_escaped"] else ""
        greedy_never = f" ({s['greedy_never']} never)" if s["greedy_never"] else ""
        over = f", {s['over_minimum']:+.0%}" if "over_minimum" in s else ""
        bottom = f"{format_ci(s['greedy_bottom_steps'])}{over}; {s['greedy_bottom_escapes']}/{s['runs']} escape"
        trials = f"- ({PPO_ENVS} envs at once)" if s["trials_to_first_escape"] is None else f"{format_ci(s['trials_to_first_escape'])}{never}"
        lines.append(f"| {s['method']} | {s['runs']} | {trials} | {format_ci(s['steps_to_first_escape'])} | "
                     f"{format_ci(s['steps_until_greedy_escapes'])}{greedy_never} | {bottom} | {format_ci(s['success_rate'], 2)} | {s['cpu_seconds']:,.2f} |")
    return lines


def learning_curves(rows: Sequence[dict[str, Any]], trials: dict[str, dict[str, list]], grid_points: int = 60) -> dict[str, dict[str, np.ndarray]]:
    """Steps per trial against environment steps trained, per method: each run's curve taken at
    ``grid_points`` common step counts spaced evenly in their logarithm from ``CURVE_START`` to the
    shortest run's end (the trial in progress there), then the median and the 25-75% band over runs."""
    by_method: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    for row in rows:
        kept = trials.get(row["task"])
        if not kept or not kept["steps"]:
            continue
        steps = np.asarray(kept["steps"], dtype=float)
        ends = np.asarray(kept["env_steps"], dtype=float) if "env_steps" in kept else np.cumsum(steps)  # PPO's run side by side
        by_method.setdefault(method_name(row), []).append((ends, steps))
    curves = {}
    for name, runs in by_method.items():
        end = min(ends[-1] for ends, _ in runs)
        at = np.geomspace(min(CURVE_START, end), end, grid_points, endpoint=False)  # a log axis: learners differ by orders of magnitude
        values = np.array([steps[np.minimum(np.searchsorted(ends, at, side="right"), len(steps) - 1)] for ends, steps in runs])
        curves[name] = {"env_steps": at, "median": np.median(values, axis=0), "low": np.percentile(values, 25, axis=0),
                        "high": np.percentile(values, 75, axis=0)}
    return curves



def compare(env: str, out: Path, backend, *, quick: bool = False, deep: bool = True, continuous: bool = False, progress: bool = True,
            figures_dir: Path | None = None, seeds: dict[str, int] | None = None, minimum_actions: Sequence[int] | None = None,
            full_observation: bool = False) -> dict[str, Any]:
    """Run (or resume) the sweeps of ``env`` ("paper" or "rover") into ``out``/tabular,
    ``out``/deep and, with ``continuous``, ``out``/continuous (SAC, TD3 and PPO on the
    continuous twin); the summaries, the Markdown table, the learning curves and, with
    ``figures_dir``, the figures drawn there. ``minimum_actions`` (the fastest escape from the
    bottom found, as actions) is searched, and kept in ``out``, when not given; its actions -1,
    0 and +1 hold the bang-bang controls, which are time-optimal for a throttle bounded in
    [-1, 1] wherever the optimum is not singular, so it is the throttle's reference too.
    ``full_observation`` adds the deep learners on the rover's full observation to the
    comparison (not to the single lives)."""
    from selfrescue_mj.core.terrain import decision_period
    from selfrescue_mj.envs import SHORT_NAMES
    from selfrescue_mj.experiments.paper import cached_minimum_time
    from selfrescue_mj.experiments.sweeps.engine import read_trials, run_sweep
    from selfrescue_mj.experiments.sweeps.tables import SUMMARY_SEED, typed

    env_id = SHORT_NAMES[env]
    rows, trials, seconds = [], {}, {}
    chosen = {"tabular": True, "deep": deep, "continuous": continuous}
    for kind in (kind for kind in KINDS if chosen[kind]):
        sweep = spec(env_id, kind, quick=quick, seeds=(seeds or {}).get(kind), full=full_observation)
        t0 = time.perf_counter()
        rows += typed(run_sweep(sweep, out / kind, backend, progress=progress))
        seconds[kind] = time.perf_counter() - t0
        trials.update(read_trials(out / kind))
    life_rows = []
    for kind in ("tabular", "deep") if deep else ("tabular",):
        sweep = single_life_spec(env_id, kind == "deep", quick=quick, seeds=(seeds or {}).get(kind))
        t0 = time.perf_counter()
        life_rows += typed(run_sweep(sweep, out / f"single_life_{kind}", backend, progress=progress))
        seconds[f"single_life_{kind}"] = time.perf_counter() - t0
    actions = list(minimum_actions or cached_minimum_time(out / f"min_time_{env}.json", env_id, quick)[0])
    minimum = len(actions)
    summaries = summarise(rows, minimum, np.random.default_rng(SUMMARY_SEED))
    curves = learning_curves(rows, trials)
    throttles = [{"method": method_name(row), "seed": row["seed"], "u": trials[row["task"]]["greedy_u"]}
                 for row in rows if "greedy_u" in trials.get(row["task"], {})]
    result = {"env": env, "env_id": env_id, "minimum_time": minimum, "summaries": summaries, "table": table(summaries, minimum),
              "curves": curves, "seconds": seconds, "quick": quick, "deep": deep, "rows": rows + life_rows, "throttles": throttles,
              "bang_bang_u": [a - 1 for a in actions],
              "single_life": single_life(life_rows, decision_period() if env == "rover" else None, np.random.default_rng(SUMMARY_SEED))}
    if figures_dir is not None:
        from selfrescue_mj.viz import figures

        cap = rows[0]["max_steps"] if rows else 1000
        words = "paper's model" if env == "paper" else "MuJoCo rover"
        result["figure"] = figures.save(figures.learning_by_steps(curves, f"The field's learners on the {words}: learning curves", cap),
                                        figures_dir, f"learners_{env}")
        if throttles:
            result["throttle_figure"] = figures.save(throttle_figure(throttles, result["bang_bang_u"], words), figures_dir,
                                                     f"learners_throttle_{env}")
    return result
