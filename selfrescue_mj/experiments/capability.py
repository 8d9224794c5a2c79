"""Where self-rescue works: the rover across motors and surfaces, and across pits and payloads.

Three maps, each a grid of two env options (``MAPS``: two of PitEscape's, and equation (1)'s
force against gravity beside them). In every cell five ways of getting out
are measured from the bottom at rest and from ``STARTS`` starts in [-0.6, -0.4]:

* ``full_throttle``, driving straight out (u = +1 throughout);
* ``rocking``, pushing along the motion, u = sign(v);
* ``nominal``, the paper's Q-learner with the heuristic reward trained in the nominal pit
  (``SEEDS`` seeds, ``TRIALS`` trials each);
* ``randomized``, the same learner trained with ``randomize`` over the map's ranges (the same
  seeds and trials);
* ``scratch``, the same learner trained in that cell from nothing (``SCRATCH_SEEDS`` seeds),
  which also gives the trials to its first escape.

The three learners are trained by the sweep engine (``selfrescue_mj.experiments.sweeps``; the scratch runs
are one sweep over the map's grid, evaluated in their own cells by the engine); the fixed and
transferred policies are evaluated cell by cell in worker processes, each result appended to
``evaluations.csv`` as it comes, so an interrupted map resumes. The escape windows of the two
rules are searched on the rover in each row of the map (``window``): the range of motor (or, on
the second map, of payload) in which full throttle, or rocking, gets out from the bottom.
Rocking bounds every policy of the three throttles: at each instant its power, |F v|, is the most
any of them can deliver, so where rocking cannot pump enough energy the learned policies cannot
either (a pointwise argument, checked against the learners in the map, not a proof for
trajectories that differ).
"""

from __future__ import annotations

import csv
import io
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from selfrescue_mj.core.stats import bootstrap_median_ci
from selfrescue_mj.core.terrain import START_RANGE
from selfrescue_mj.envs import PAPER_ENV_ID, ROVER_ENV_ID
from selfrescue_mj.experiments.sweeps.engine import append_synced, run_sweep
from selfrescue_mj.experiments.sweeps.spec import SweepSpec
from selfrescue_mj.training.config import TrainConfig


@dataclass(frozen=True)
class CapabilityMap:
    """A grid of two env options: ``rows`` down the figure, ``columns`` across."""

    name: str
    rows: tuple[str, tuple[float, ...]]
    columns: tuple[str, tuple[float, ...]]
    boundary_axis: str
    """The option the escape windows are searched along, one per value of the other."""
    title: str
    env_id: str = ROVER_ENV_ID

    def base(self, max_steps: int) -> dict[str, Any]:
        """The options every learner and evaluation of the map shares."""
        return {**BASE, "env_id": self.env_id, "max_steps": max_steps}

    def cells(self) -> list[dict[str, float]]:
        (r, rows), (c, columns) = self.rows, self.columns
        return [{r: a, c: b} for a in rows for b in columns]

    def ranges(self) -> dict[str, tuple[float, float]]:
        """The map's extent: what the randomised learner is trained over."""
        return {name: (min(values), max(values)) for name, values in (self.rows, self.columns)}


MAPS = {
    "motor_surface": CapabilityMap(
        "motor_surface", ("thrust_to_weight", (0.25, 0.3, 0.35, 0.4, 0.5, 0.6)), ("friction", (0.1, 0.2, 0.35, 0.6, 1.5)),
        "thrust_to_weight", "motor (thrust over weight) against tyre friction"),
    "pit_load": CapabilityMap(
        "pit_load", ("depth_scale", (0.75, 1.0, 1.25, 1.5)), ("mass_scale", (0.5, 1.0, 2.0, 3.0)),
        "mass_scale", "pit depth against payload (chassis mass over nominal)"),
    "paper_force_gravity": CapabilityMap(
        "paper_force_gravity", ("force", (0.0005, 0.00075, 0.001, 0.00125, 0.0015, 0.002)), ("gravity", (0.0015, 0.0025, 0.004)),
        "force", "equation (1): the motor's force against gravity (the rover's first map, without tyres)", PAPER_ENV_ID),
}
"""The maps; the nominal rover (0.4, 1.5; depth 1, mass 1) and the paper's car (0.001, 0.0025)
are a cell of each."""
TRANSFERS = {
    "transfer_scale": CapabilityMap("transfer_scale", ("scale", (2.0, 3.0, 4.0, 6.0, 8.0)), ("obs_noise", (0.0,)), "scale",
                                    "the pit's size S, metres per paper unit (trained at 4)"),
    "transfer_noise": CapabilityMap("transfer_noise", ("obs_noise", (0.0, 0.5, 1.0, 1.5, 2.0)), ("scale", (4.0,)), "obs_noise",
                                    "sensor noise on (x, v), grid cells (trained without)"),
}
"""The policies of the first map moved to another pit size and to noisy sensors: one axis each."""
TRANSFER_POLICIES = ("rocking", "nominal", "randomized")
GRIDS = {**MAPS, **TRANSFERS}
POLICIES = ("full_throttle", "rocking", "nominal", "randomized", "scratch")
FIXED = ("full_throttle", "rocking")
"""The policies that are rules, not learned."""
TRIALS = 200
SEEDS = 3
SCRATCH_SEEDS = 2
STARTS = 100
"""Evaluation starts per cell, the same draw (seed 0) in every cell and for every policy."""
BASE = {"env_id": ROVER_ENV_ID, "reward": "heuristic", "episodes": TRIALS}
"""What every learner of the maps shares: the paper's Q-learner on its defaults (20 x 20, alpha
0.5, gamma 0.95, epsilon 0.1) with the heuristic reward."""
QUICK = {"trials": 3, "seeds": 1, "starts": 2, "max_steps": 150}
"""``quick`` (the tests, ``capability --quick``): one seed of a few short trials, two starts, and
only the first two values of each axis."""
EVALUATION_COLUMNS = ("map", "policy", "seed", "row", "column", "bottom_escaped", "bottom_steps", "success_rate", "median_steps")
BISECTION_STEPS = 8
"""Bisection halvings per window edge: the edge to 1/256 of a scan step."""


def map_of(name: str, quick: bool) -> CapabilityMap:
    """The map called ``name``, cut to its first two values of each axis under ``quick``."""
    return _map(name, quick)


def _map(name: str, quick: bool) -> CapabilityMap:
    grid = MAPS[name]
    if not quick:
        return grid
    (r, rows), (c, columns) = grid.rows, grid.columns
    return CapabilityMap(grid.name, (r, rows[:2]), (c, columns[:2]), grid.boundary_axis, grid.title, grid.env_id)


def _sizes(quick: bool) -> tuple[int, int, int, int, int]:
    """(trials, seeds, scratch seeds, starts, max steps)."""
    if quick:
        return QUICK["trials"], QUICK["seeds"], QUICK["seeds"], QUICK["starts"], QUICK["max_steps"]
    return TRIALS, SEEDS, SCRATCH_SEEDS, STARTS, TrainConfig.max_steps


def learner_specs(grid: CapabilityMap, quick: bool) -> dict[str, SweepSpec]:
    """The engine's sweeps of one map: the nominal learners, the randomised ones, those from scratch."""
    trials, seeds, scratch_seeds, starts, max_steps = _sizes(quick)
    base = {**grid.base(max_steps), "episodes": trials}
    randomize = ",".join(f"{name}={low}:{high}" for name, (low, high) in grid.ranges().items())
    (r, rows), (c, columns) = grid.rows, grid.columns
    return {
        "nominal": SweepSpec(base=base, seeds=seeds, save_runs=True, description="the nominal learner"),
        "randomized": SweepSpec(base={**base, "randomize": randomize}, seeds=seeds, save_runs=True,
                                description=f"the learner trained over {randomize}"),
        "scratch": SweepSpec(base=base, grid=({r: rows, c: columns},), seeds=scratch_seeds, starts=starts,
                             description=f"the learner trained in each cell of {grid.name}"),
    }


# --- evaluating one policy in one cell (in a worker) --------------------------------------------
def full_throttle_escape(config: TrainConfig, start: float | None = None) -> tuple[bool, int]:
    """Full throttle from rest at ``start`` (default the bottom) in ``config``'s env: (escaped,
    decisions; the step cap for a failure).

    The first time the rover moves away from the goal it has stalled, and it is given up: under
    a constant push the energy less the motor's work can only fall (contacts lose some), so it
    never again climbs higher than it has.
    """
    from selfrescue_mj.core.terrain import X_BOTTOM

    env = config.make_env().unwrapped
    try:
        env.reset(seed=config.seed, options={"x": X_BOTTOM if start is None else start, "v": 0.0})
        for t in range(config.max_steps):
            _, terminated, info = env.advance(2)
            if terminated:
                return bool(info["rescued"]), t + 1 if info["rescued"] else config.max_steps
            if env.paper_state()[1] < 0.0:
                break
        return False, config.max_steps
    finally:
        env.close()


def evaluate_cell(item: tuple[str, str, int, dict[str, float], str, int, int]) -> dict[str, Any]:
    """One row of evaluations.csv: ``(map, policy, seed, cell, run folder or "", starts, max_steps)``."""
    from selfrescue_mj.training import run_folder as runs
    from selfrescue_mj.training.evaluation import evaluate_policy

    name, policy, seed, cell, run_dir, starts, max_steps = item
    grid = GRIDS[name]
    config = TrainConfig(**grid.base(max_steps), env_kwargs=dict(cell))
    row = {"map": name, "policy": policy, "seed": seed, "row": cell[grid.rows[0]], "column": cell[grid.columns[0]]}
    if policy == "full_throttle":
        xs = np.random.default_rng(0).uniform(*START_RANGE, size=starts)  # the starts evaluate_policy draws with seed 0
        bottom = full_throttle_escape(config)
        results = [full_throttle_escape(config, float(x)) for x in xs]
        steps = [s for _, s in results]
        return {**row, "bottom_escaped": int(bottom[0]), "bottom_steps": bottom[1],
                "success_rate": float(np.mean([ok for ok, _ in results])), "median_steps": float(np.median(steps))}
    if policy == "rocking":
        report = evaluate_policy(config, None, starts=starts, seed=0, rocking=True)["rocking"]
    else:
        trained = runs.load_config(run_dir)
        learner, _ = runs.load_table(run_dir, trained)
        learner.rng = np.random.default_rng(seed)  # ties broken as evaluate_run breaks them
        report = evaluate_policy(config, learner, starts=starts, seed=0, rocking=False)
    return {**row, "bottom_escaped": int(report["bottom_escaped"]), "bottom_steps": report["bottom_steps"],
            "success_rate": report["success_rate"], "median_steps": report["median_steps"]}


def _key(row: dict[str, Any]) -> tuple:
    return (row["map"], row["policy"], int(row["seed"]), float(row["row"]), float(row["column"]))


def read_evaluations(path: Path) -> list[dict[str, Any]]:
    """evaluations.csv's rows, typed; a torn last line (a crash mid-write) left out."""
    if not path.is_file():
        return []
    data = path.read_text()
    data = data[:data.rfind("\n") + 1]
    rows = []
    for row in csv.DictReader(io.StringIO(data)):
        rows.append({**row, "seed": int(row["seed"]), "row": float(row["row"]), "column": float(row["column"]),
                     "bottom_escaped": int(row["bottom_escaped"]), "bottom_steps": int(row["bottom_steps"]),
                     "success_rate": float(row["success_rate"]), "median_steps": float(row["median_steps"])})
    return rows


def _csv_line(row: dict[str, Any]) -> str:
    buffer = io.StringIO()
    csv.writer(buffer, lineterminator="\n").writerow([row[c] for c in EVALUATION_COLUMNS])
    return buffer.getvalue()


# --- the escape windows -------------------------------------------------------------------------
def _escapes(config: TrainConfig, rule: str) -> bool:
    """Whether ``rule`` gets out from the bottom at rest in ``config``'s env within its step cap."""
    if rule == "full_throttle":
        return full_throttle_escape(config)[0]
    from selfrescue_mj.core.terrain import X_BOTTOM
    from selfrescue_mj.training.optimal import rocking

    env = config.make_env()
    try:
        return rocking(env, (X_BOTTOM, 0.0), config.max_steps)[1] is not None
    finally:
        env.close()


def window(grid: CapabilityMap, rule: str, other_value: float, bracket: tuple[float, float], max_steps: int) -> dict[str, Any]:
    """Where along the map's boundary axis ``rule`` (full_throttle or rocking) gets out from the
    bottom, the other option at ``other_value``: ``SCAN_POINTS`` values across ``bracket``, then
    each edge of the first run of escapes bisected. Escaping need not be monotone: a stronger
    motor spins the tyres on slippery ground or flips the rover, a lighter rover flips.

    ``{"low": edge, "high": edge, "found": bool, "more": bool}``: ``low`` None when the rule
    escapes at the bracket's low end already, ``high`` None when it still does at the high end;
    ``found`` False when no scanned value escapes; ``more`` when a later scanned value escapes
    again past the first window.
    """
    (r, _), (c, _) = grid.rows, grid.columns
    other = c if grid.boundary_axis == r else r

    def escapes(value: float) -> bool:
        config = TrainConfig(**grid.base(max_steps), env_kwargs={grid.boundary_axis: float(value), other: other_value})
        return _escapes(config, rule)

    def edge(fails: float, succeeds: float) -> float:
        for _ in range(BISECTION_STEPS):
            middle = (fails + succeeds) / 2
            if escapes(middle):
                succeeds = middle
            else:
                fails = middle
        return (fails + succeeds) / 2

    values = np.linspace(*bracket, SCAN_POINTS)
    outcomes = [escapes(v) for v in values]
    if not any(outcomes):
        return {"low": None, "high": None, "found": False, "more": False}
    first = outcomes.index(True)
    last = first
    while last + 1 < len(outcomes) and outcomes[last + 1]:
        last += 1
    return {"low": None if first == 0 else edge(values[first - 1], values[first]),
            "high": None if last == len(outcomes) - 1 else edge(values[last + 1], values[last]),
            "found": True, "more": any(outcomes[last + 1:])}


BRACKETS = {"thrust_to_weight": (0.05, 1.0), "mass_scale": (0.25, 4.0), "force": (0.0, 0.005)}
"""Where each window is searched: the options' ranges, or (the motor) to 1.0 of the weight, past
the motors that flip the rover over backwards on the crest (some from 0.83, each tried from
0.95; see the env card)."""
SCAN_POINTS = 17
"""Values scanned across a bracket before the edges are bisected: a window narrower than a
sixteenth of the bracket can be missed."""


def window_item(item: tuple[str, str, float, int]) -> dict[str, Any]:
    """One window (in a worker): ``(map, rule, other value, max_steps)``."""
    name, rule, other_value, max_steps = item
    grid = GRIDS[name]
    return {"map": name, "rule": rule, "other": other_value, **window(grid, rule, other_value, BRACKETS[grid.boundary_axis], max_steps)}


# --- the whole map ------------------------------------------------------------------------------
def capability(name: str, out: Path, backend, *, quick: bool = False, progress: bool = True) -> dict[str, Any]:
    """Run (or resume) one map under ``out``: the learners' sweeps, every policy in every cell,
    the boundaries. Returns the rows and the summaries."""
    grid = _map(name, quick)
    trials, seeds, scratch_seeds, starts, max_steps = _sizes(quick)
    specs = learner_specs(grid, quick)
    folder = out / grid.name
    sweeps = {kind: run_sweep(spec, folder / kind, backend, progress=progress) for kind, spec in specs.items()}
    run_dirs = {kind: {int(row["seed"]): str(folder / kind / "runs" / row["task"]) for row in sweeps[kind]}
                for kind in ("nominal", "randomized")}
    path = folder / "evaluations.csv"
    done = {_key(row) for row in read_evaluations(path)}
    items = []
    for cell in grid.cells():
        for policy in POLICIES:
            if policy == "scratch":
                continue  # the engine evaluated each in its own cell
            for seed in ((0,) if policy in FIXED else range(seeds)):
                item = (grid.name, policy, seed, cell, run_dirs.get(policy, {}).get(seed, ""), starts, max_steps)
                key = (grid.name, policy, seed, cell[grid.rows[0]], cell[grid.columns[0]])
                if key not in done:
                    items.append(item)
    bar = _bar(len(items), progress, f"{grid.name}: policies in cells")
    for row in backend.map(evaluate_cell, items):
        append_synced(path, _csv_line(row), header=",".join(EVALUATION_COLUMNS) + "\n")
        bar.update(1)
    bar.close()
    windows = _windows(grid, folder, backend, max_steps, progress)
    evaluations = read_evaluations(path)
    scratch = [{"map": grid.name, "policy": "scratch", "seed": int(row["seed"]),
                "row": float(json.loads(row["env_kwargs"])[grid.rows[0]]), "column": float(json.loads(row["env_kwargs"])[grid.columns[0]]),
                "bottom_escaped": int(row["bottom_escaped"]), "bottom_steps": int(row["bottom_steps"]),
                "success_rate": float(row["success_rate"]), "median_steps": float(row["median_steps"]),
                "first_escape": int(row["first_escape"]) if row["first_escape"] else None} for row in sweeps["scratch"]]
    cpu = sum(float(row["cpu_seconds"]) for rows in sweeps.values() for row in rows)
    return {"map": grid, "rows": evaluations + scratch, "windows": windows, "trials": trials, "starts": starts,
            "max_steps": max_steps, "seeds": seeds, "scratch_seeds": scratch_seeds, "learner_cpu_seconds": cpu}


def transfer(out: Path, backend, *, quick: bool = False, progress: bool = True) -> dict[str, dict[str, Any]]:
    """The first map's nominal and randomised learners, and rocking, at other scales and with
    sensor noise (``TRANSFERS``), from the bottom and the starts; resumes like ``capability``."""
    source = _map("motor_surface", quick)
    trials, seeds, _, starts, max_steps = _sizes(quick)
    specs = learner_specs(source, quick)
    folder = out / source.name
    run_dirs = {}
    for kind in ("nominal", "randomized"):
        rows = run_sweep(specs[kind], folder / kind, backend, progress=progress)
        run_dirs[kind] = {int(row["seed"]): str(folder / kind / "runs" / row["task"]) for row in rows}
    results = {}
    for name, grid in TRANSFERS.items():
        path = out / name / "evaluations.csv"
        path.parent.mkdir(parents=True, exist_ok=True)
        done = {_key(row) for row in read_evaluations(path)}
        items = [(name, policy, seed, cell, run_dirs.get(policy, {}).get(seed, ""), starts, max_steps)
                 for cell in grid.cells() for policy in TRANSFER_POLICIES for seed in ((0,) if policy in FIXED else range(seeds))
                 if (name, policy, seed, cell[grid.rows[0]], cell[grid.columns[0]]) not in done]
        bar = _bar(len(items), progress, f"{name}: policies")
        for row in backend.map(evaluate_cell, items):
            append_synced(path, _csv_line(row), header=",".join(EVALUATION_COLUMNS) + "\n")
            bar.update(1)
        bar.close()
        results[name] = {"map": grid, "rows": read_evaluations(path), "windows": [], "trials": trials, "starts": starts,
                         "max_steps": max_steps, "seeds": seeds, "scratch_seeds": 0}
    return results


def draw_transfer(results: dict[str, dict[str, Any]], folder: Path) -> list[Path]:
    """Success from the starts and the escape from the bottom against S and against sensor noise."""
    from selfrescue_mj.viz import figures

    panels = {}
    for name, result in results.items():
        grid = result["map"]
        _, values = grid.rows
        panels[grid.title] = {policy: {"x": list(values),
                                       "success": [[r["success_rate"] for r in result["rows"] if r["policy"] == policy and r["row"] == v] for v in values],
                                       "bottom": [[r["bottom_steps"] if r["bottom_escaped"] else result["max_steps"] + 1
                                                   for r in result["rows"] if r["policy"] == policy and r["row"] == v] for v in values]}
                              for policy in TRANSFER_POLICIES}
    cap = next(iter(results.values()))["max_steps"]
    starts = next(iter(results.values()))["starts"]
    return figures.save(figures.transfer(panels, cap, starts), folder, "capability_transfer")


def _windows(grid: CapabilityMap, folder: Path, backend, max_steps: int, progress: bool) -> list[dict[str, Any]]:
    """The rules' escape windows along the boundary axis, one per value of the other axis, kept
    in windows.json as each is found."""
    path = folder / "windows.json"
    (r, rows), (_, columns) = grid.rows, grid.columns
    others = columns if grid.boundary_axis == r else rows
    wanted = [(grid.name, rule, float(value), max_steps) for rule in FIXED for value in others]
    cached = json.loads(path.read_text()) if path.is_file() else []
    have = {(p["rule"], p["other"]) for p in cached}
    items = [item for item in wanted if (item[1], item[2]) not in have]
    if items:
        from selfrescue_mj.core.files import write_text_atomic

        bar = _bar(len(items), progress, f"{grid.name}: escape windows")
        for point in backend.map(window_item, items):
            cached.append(point)
            write_text_atomic(path, json.dumps(cached, indent=1) + "\n")
            bar.update(1)
        bar.close()
    keys = {(rule, value) for _, rule, value, _ in wanted}
    return [p for p in cached if (p["rule"], p["other"]) in keys]


def _bar(total: int, enabled: bool, what: str):
    from tqdm import tqdm

    return tqdm(total=total, disable=not enabled or total == 0, desc=what, unit="item", dynamic_ncols=True)


# --- summaries ----------------------------------------------------------------------------------
def cell_summaries(result: dict[str, Any], rng: np.random.Generator) -> dict[tuple[str, float, float], dict[str, Any]]:
    """By (policy, row value, column value): the mean success from the starts over seeds, the
    median greedy escape from the bottom (a failure counts as the step cap + 1) with its
    interval, and for scratch the median trials to the first escape."""
    cap = result["max_steps"]
    groups: dict[tuple[str, float, float], list[dict[str, Any]]] = {}
    for row in result["rows"]:
        groups.setdefault((row["policy"], row["row"], row["column"]), []).append(row)
    out = {}
    for key, rows in groups.items():
        bottom = [r["bottom_steps"] if r["bottom_escaped"] else cap + 1 for r in rows]
        low, high = bootstrap_median_ci(bottom, rng) if len(bottom) > 1 else (float(bottom[0]), float(bottom[0]))
        summary = {"runs": len(rows), "success": float(np.mean([r["success_rate"] for r in rows])),
                   "worst_success": float(min(r["success_rate"] for r in rows)),
                   "bottom": float(np.median(bottom)), "bottom_ci": (low, high),
                   "bottom_escaped": sum(r["bottom_escaped"] for r in rows)}
        if key[0] == "scratch":
            firsts = [r["first_escape"] if r["first_escape"] is not None else result["trials"] + 1 for r in rows]
            summary["first_escape"] = float(np.median(firsts))
        out[key] = summary
    return out


def table(result: dict[str, Any], summaries: dict, policies: tuple[str, ...] = POLICIES) -> list[str]:
    """A markdown table per policy: success from the starts (mean over seeds) and the median
    escape from the bottom, cell by cell."""
    grid = result["map"]
    (r, rows), (c, columns) = grid.rows, grid.columns
    cap = result["max_steps"]
    lines = []
    for policy in policies:
        lines += ["", f"**{policy}**: success from {result['starts']} starts (mean over seeds), median decisions from the bottom"
                  + (", median trials to the first escape" if policy == "scratch" else ""), "",
                  "| " + r + " \\ " + c + " | " + " | ".join(f"{v:g}" for v in columns) + " |",
                  "|---|" + "---|" * len(columns)]
        for a in rows:
            cells = []
            for b in columns:
                s = summaries.get((policy, a, b))
                if s is None:
                    cells.append("")
                    continue
                bottom = "never" if s["bottom"] > cap else f"{s['bottom']:g}"
                text = f"{100 * s['success']:.0f}% / {bottom}"
                if policy == "scratch":
                    first = s["first_escape"]
                    text += " / " + ("none" if first > result["trials"] else f"{first:g}")
                cells.append(text)
            lines.append(f"| {a:g} | " + " | ".join(cells) + " |")
    return lines


def analytic_straight_out(grid: CapabilityMap, values: np.ndarray) -> np.ndarray:
    """The work-energy threshold of driving straight out (terrain.straight_out_thrust) on the
    map's boundary axis, at each value of the other axis (NaN where it does not apply)."""
    from selfrescue_mj.core import terrain

    if grid.name == "motor_surface":
        return np.full(values.shape, terrain.straight_out_thrust())
    if grid.name == "paper_force_gravity":  # force against gravity: the ratio along x
        return terrain.straight_out_thrust(paper=True) * values
    # Payload: the motor's 0.4 of the unloaded 10 kg pushes 4 / (9.6 m + 0.4) of the loaded weight.
    out = []
    for depth in values:
        needed = terrain.straight_out_thrust(float(depth))
        out.append((terrain.THRUST_TO_WEIGHT * 10.0 / needed - 0.4) / 9.6)
    return np.array(out)



def draw(result: dict[str, Any], summaries: dict, folder: Path) -> list[Path]:
    """The map's heat maps, one panel per policy, with the bisected and the analytic boundaries."""
    from selfrescue_mj.viz import figures

    grid = result["map"]
    (r, rows), (_, columns) = grid.rows, grid.columns
    cap = result["max_steps"]
    success, labels = {}, {}
    for policy in POLICIES:
        success[policy] = np.array([[summaries[(policy, a, b)]["success"] if (policy, a, b) in summaries else np.nan
                                     for b in columns] for a in rows])
        labels[policy] = [[("x" if summaries[(policy, a, b)]["bottom"] > cap else f"{summaries[(policy, a, b)]['bottom']:.0f}")
                           if (policy, a, b) in summaries else "" for b in columns] for a in rows]
    lines = {}
    styles = {"full_throttle": dict(color="black", linewidth=1.4), "rocking": dict(color="navy", linewidth=1.4)}
    for rule in FIXED:
        for edge, dash in (("low", "-"), ("high", "--")):
            points = sorted((p["other"], p[edge]) for p in result["windows"] if p["rule"] == rule and p[edge] is not None)
            if points:
                others, values = (np.array(v) for v in zip(*points, strict=True))
                xy = (others, values) if grid.boundary_axis == r else (values, others)
                side = "least" if edge == "low" else "most"
                lines[f"{rule.replace('_', ' ')}: the {side} {grid.boundary_axis} that gets out"] = (*xy, {**styles[rule], "linestyle": dash})
    if grid.name == "paper_force_gravity":
        fine = np.linspace(min(columns), max(columns), 50)
        lines["straight out, work and energy (force = 0.725 gravity)"] = (fine, analytic_straight_out(grid, fine),
                                                                          dict(color="0.4", linewidth=0.9, linestyle=":"))
    elif grid.name == "motor_surface":
        fine = np.linspace(min(columns), max(columns), 50)
        lines["straight out, work and energy (0.575)"] = (fine, analytic_straight_out(grid, fine), dict(color="0.4", linewidth=0.9, linestyle=":"))
        lines["tyres spin on flat ground (thrust = friction)"] = (fine, fine, dict(color="purple", linewidth=0.9, linestyle="-."))
    else:
        fine = np.linspace(min(rows), max(rows), 50)
        lines["straight out, work and energy"] = (analytic_straight_out(grid, fine), fine, dict(color="0.4", linewidth=0.9, linestyle=":"))
    title = (f"Where it gets out: {grid.title}\ncolour: success from {result['starts']} starts; number: median decisions "
             f"from the bottom (x: never within {cap}); window edges beyond the map's values are in the table")
    return figures.save(figures.capability_map(success, labels, grid.rows, grid.columns, lines, title), folder, f"capability_{grid.name}")
