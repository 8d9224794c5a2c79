"""Where self-rescue works, as probabilities: the rover's escape and flip probability over motor x tyre friction and rolling resistance x a DC motor's free speed.

Two maps (``MAPS``), each a grid of two PitEscape-v1 options. In every cell each policy runs over
``Budget.copies`` perturbed copies of the cell: a start at rest within ``START_JITTER`` metres of
the valley's bottom, and each of the cell's two options times (1 + e), e within ``OPTION_JITTER``
(the same copies, drawn once from a seeded generator, for every policy and every cell: the
comparisons are paired). A copy escapes, flips the rover over (``"flipped"``) or does neither
within the step cap. The policies:

* ``full_throttle``, driving straight out (u = +1; given up at the stall);
* ``rocking``, pushing along the motion, u = sign(v);
* ``nominal``, the paper's Q-learner with the heuristic reward trained in the map's nominal cell
  (``Budget.seeds`` training seeds, ``Budget.trials`` trials each);
* ``randomized``, the same trained with ``randomize`` over the map's ranges (the same seeds);
* ``scratch``, the same trained in the cell itself (``Budget.scratch_seeds`` seeds), which also
  gives the trials to its first escape.

The learners are trained by the sweep engine; each cell's evaluation is one item in a worker,
appended to ``evaluations.jsonl`` as it comes, so an interrupted map resumes. Along the map's
``boundary_axis`` the two rules are scanned (``SCANS``: evenly spaced values, each over the same
perturbed copies) for the escape windows: the scanned values where the escape probability is at
least ``LEVEL``, and where the rover flips. No edge is bisected: one trajectory's edge is a knife
edge (at friction 0.2 a thrust of 0.40625 does not escape where 0.40624999999999994 does).
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from selfrescue_mj.core.files import append_synced, lock_or_raise
from selfrescue_mj.core.terrain import DEFAULT_SCALE, X_BOTTOM
from selfrescue_mj.envs import ROVER_ENV_ID
from selfrescue_mj.experiments.sweeps.engine import SweepError, run_sweep
from selfrescue_mj.experiments.sweeps.spec import SweepSpec
from selfrescue_mj.training.config import TrainConfig


@dataclass(frozen=True)
class Budget:
    """How much a map measures: one place for every size."""

    trials: int
    """Training trials of each learner."""
    seeds: int
    """Training seeds of the nominal and the randomised learner (the unit their comparisons resample)."""
    scratch_seeds: int
    """Training seeds of the learner trained in each cell."""
    copies: int
    """K: perturbed copies each (policy, cell) and each scanned value runs over."""
    max_steps: int
    """The step cap of every trial and evaluation."""
    scan_points: int | None = None
    """Values scanned along a window's axis (None: ``SCANS``' own)."""


FULL = Budget(trials=200, seeds=3, scratch_seeds=0, copies=20, max_steps=TrainConfig.max_steps)
"""The maps' run: no learner from scratch in each cell (a run per cell, 200 trials of up to 1000
decisions in the cells it cannot leave, was more than the machine had for it)."""
QUICK = Budget(trials=2, seeds=1, scratch_seeds=1, copies=2, max_steps=20, scan_points=2)
"""``quick`` (the tests, ``capability --quick``): one seed of two short trials, two copies of 20
decisions, two scanned values, and the first two values of each axis."""
START_JITTER = 0.001
"""Metres: each copy starts at rest within this of the valley's bottom (X = S x)."""
OPTION_JITTER = 0.005
"""Each copy's options are the cell's times (1 + e), |e| within this (0 stays 0)."""
PERTURBATION_SEED = 2009
"""The seed of the generator that draws the copies (``perturbations``)."""
LEVEL = 0.95
"""A window: the scanned values whose estimated escape probability is at least this."""
CONFIDENCE = 0.95
"""Every interval's level (Wilson's for a probability)."""
LOCK_FILE = ".capability.pid"
"""In a map's folder while a run holds it: two runs would evaluate the same cells twice."""


@dataclass(frozen=True)
class CapabilityMap:
    """A grid of two env options: ``rows`` down the figure, ``columns`` across."""

    name: str
    rows: tuple[str, tuple[float, ...]]
    columns: tuple[str, tuple[float, ...]]
    boundary_axis: str
    """The option the escape windows are scanned along, one scan per value of the other."""
    title: str
    options: dict[str, Any] = field(default_factory=dict)
    """Env options every cell shares (the second map's ``motor="dc"``)."""
    env_id: str = ROVER_ENV_ID

    def base(self, budget: Budget) -> dict[str, Any]:
        """The training options every learner and evaluation of the map shares (the env's are ``options``)."""
        return {**BASE, "env_id": self.env_id, "max_steps": budget.max_steps, "episodes": budget.trials}

    def cells(self) -> list[dict[str, float]]:
        (r, rows), (c, columns) = self.rows, self.columns
        return [{r: a, c: b} for a in rows for b in columns]

    def ranges(self) -> dict[str, tuple[float, float]]:
        """The map's extent: what the randomised learner is trained over."""
        return {name: (min(values), max(values)) for name, values in (self.rows, self.columns)}

    def other_axis(self) -> tuple[str, tuple[float, ...]]:
        """The axis that is not the boundary axis: one window scan per value of it."""
        return self.columns if self.boundary_axis == self.rows[0] else self.rows


MAPS = {
    "motor_surface": CapabilityMap(
        "motor_surface", ("thrust_to_weight", (0.25, 0.3, 0.35, 0.4, 0.5, 0.6)), ("friction", (0.1, 0.2, 0.35, 0.6, 1.5)),
        "thrust_to_weight", "motor (thrust over weight) against tyre friction"),
    "resistance_motor": CapabilityMap(
        "resistance_motor", ("rolling_resistance", (0.0, 0.025, 0.05, 0.075, 0.1)), ("motor_free_speed", (60.0, 100.0, 150.0, 200.0, 400.0)),
        "rolling_resistance", "rolling resistance against a DC motor's free speed (motor=\"dc\")", {"motor": "dc"}),
}
"""The maps; the nominal rover (thrust 0.4, friction 1.5) is a cell of the first, the DC motor at
its default free speed (200 rad/s) without rolling resistance one of the second."""
SCANS = {"thrust_to_weight": (0.05, 1.0, 20), "rolling_resistance": (0.0, 0.1, 11)}
"""Each window axis: (first value, last value, values scanned), evenly spaced (0.05 and 0.01 apart)."""
POLICIES = ("full_throttle", "rocking", "nominal", "randomized", "scratch")
FIXED = ("full_throttle", "rocking")
"""The policies that are rules, not learned."""
LEARNED = ("nominal", "randomized", "scratch")
BASE = {"env_id": ROVER_ENV_ID, "reward": "heuristic"}
"""What every learner of the maps shares: the paper's Q-learner on its defaults (20 x 20, alpha
0.5, gamma 0.95, epsilon 0.1) with the heuristic reward."""
ROW_COLUMNS = ("map", "policy", "seed", "row", "column", "escapes", "flips", "steps", "first_escape", "cpu_seconds")
"""One (policy, seed, cell): escapes and flips of its copies, each copy's decisions to the
escape (None: no escape within the cap), the scratch learner's first escape, its CPU seconds."""
SCAN_COLUMNS = ("map", "rule", "other", "value", "escapes", "flips", "cpu_seconds")
"""One scanned value of a window: its copies' escapes and flips."""


def budget_of(quick: bool) -> Budget:
    return QUICK if quick else FULL


def map_of(name: str, quick: bool) -> CapabilityMap:
    """The map called ``name``, cut to its first two values of each axis under ``quick``."""
    grid = MAPS[name]
    if not quick:
        return grid
    (r, rows), (c, columns) = grid.rows, grid.columns
    return CapabilityMap(grid.name, (r, rows[:2]), (c, columns[:2]), grid.boundary_axis, grid.title, grid.options, grid.env_id)


def scan_values(axis: str, budget: Budget) -> list[float]:
    """The values a window scan runs along ``axis``."""
    low, high, points = SCANS[axis]
    return [float(v) for v in np.linspace(low, high, budget.scan_points or points)]


def perturbations(rng: np.random.Generator, copies: int) -> list[dict[str, float]]:
    """``copies`` perturbed copies: each a start offset ``dx`` (paper units, at the default S) and
    the relative changes ``row`` and ``column`` of the cell's two options."""
    dx = rng.uniform(-START_JITTER, START_JITTER, copies) / DEFAULT_SCALE
    rows, columns = (rng.uniform(-OPTION_JITTER, OPTION_JITTER, copies) for _ in range(2))
    return [{"dx": float(a), "row": float(b), "column": float(c)} for a, b, c in zip(dx, rows, columns, strict=True)]


def learner_specs(grid: CapabilityMap, budget: Budget) -> dict[str, SweepSpec]:
    """The engine's sweeps of one map: the nominal learners, the randomised ones, those from scratch."""
    base = {**grid.base(budget), **grid.options}
    randomize = ",".join(f"{name}={low}:{high}" for name, (low, high) in grid.ranges().items())
    (r, rows), (c, columns) = grid.rows, grid.columns
    specs = {
        "nominal": SweepSpec(base=base, seeds=budget.seeds, save_runs=True, description="the nominal learner"),
        "randomized": SweepSpec(base={**base, "randomize": randomize}, seeds=budget.seeds, save_runs=True,
                                description=f"the learner trained over {randomize}"),
    }
    if budget.scratch_seeds:
        specs["scratch"] = SweepSpec(base=base, grid=({r: rows, c: columns},), seeds=budget.scratch_seeds, save_runs=True,
                                     description=f"the learner trained in each cell of {grid.name}")
    return specs


# --- one copy ------------------------------------------------------------------------------------
def copy_options(grid: CapabilityMap, cell: dict[str, float], copy: dict[str, float]) -> dict[str, Any]:
    """The env options of one perturbed copy of ``cell``."""
    (r, _), (c, _) = grid.rows, grid.columns
    return {**grid.options, r: cell[r] * (1.0 + copy["row"]), c: cell[c] * (1.0 + copy["column"])}


def full_throttle(env, x0: float, max_steps: int) -> tuple[bool, int, str | None]:
    """Full throttle from rest at ``x0``: (escaped, decisions, failure). The first time the rover
    moves away from the goal it has stalled and is given up: under a constant push the energy
    less the motor's work can only fall, so it never again climbs higher than it has."""
    base = env.unwrapped
    base.reset(options={"x": x0, "v": 0.0})
    for t in range(max_steps):
        _, terminated, info = base.advance(2)
        if terminated:
            return bool(info["rescued"]), t + 1, info["failure"]
        if base.paper_state()[1] < 0.0:
            break
    return False, max_steps, None


def _run(env, grid_cells, policy, x0: float, max_steps: int) -> tuple[bool, int, str | None]:
    from selfrescue_mj.learners.rollout import run_episode

    result = run_episode(env, grid_cells, policy, max_steps=max_steps, learn=False, options={"x": x0, "v": 0.0})
    return bool(result.escaped), int(result.steps), result.failure


def _outcomes(runs: list[tuple[bool, int, str | None]]) -> dict[str, Any]:
    return {"escapes": sum(ok for ok, _, _ in runs), "flips": sum(f == "flipped" for _, _, f in runs),
            "steps": [s if ok else None for ok, s, _ in runs]}


def evaluate_cell(item: tuple[str, bool, dict[str, float], dict[str, dict[int, str]], list[dict[str, float]],
                              dict[int, int | None]]) -> list[dict[str, Any]]:
    """Every policy in one cell over its copies (in a worker): ``(map, quick, cell, run folders by
    learner and seed, copies, scratch first escapes by seed)``; one row of ``ROW_COLUMNS`` per
    (policy, seed)."""
    from selfrescue_mj.training import run_folder as runs
    from selfrescue_mj.training.policies import RockingPolicy

    name, quick, cell, run_dirs, copies, firsts = item
    grid, budget = map_of(name, quick), budget_of(quick)
    tables = {}
    for kind, seeds in run_dirs.items():
        for seed, folder in seeds.items():
            trained = runs.load_config(folder)
            tables[(kind, seed)] = runs.load_table(folder, trained)[0]
    results: dict[tuple[str, int], list] = {("full_throttle", 0): [], ("rocking", 0): [], **{key: [] for key in tables}}
    cpu = dict.fromkeys(results, 0.0)
    for copy in copies:
        config = TrainConfig(**grid.base(budget), env_kwargs=copy_options(grid, cell, copy))
        env, cells = config.make_env(), config.grid()
        x0 = X_BOTTOM + copy["dx"]
        try:
            for key in results:
                began = time.process_time()
                if key[0] == "full_throttle":
                    outcome = full_throttle(env, x0, budget.max_steps)
                elif key[0] == "rocking":
                    outcome = _run(env, cells, RockingPolicy(env), x0, budget.max_steps)
                else:
                    learner = tables[key]
                    learner.rng = np.random.default_rng(key[1])  # ties broken as evaluate_run breaks them
                    outcome = _run(env, cells, learner, x0, budget.max_steps)
                results[key].append(outcome)
                cpu[key] += time.process_time() - began
        finally:
            env.close()
    (r, _), (c, _) = grid.rows, grid.columns
    return [{"map": name, "policy": policy, "seed": seed, "row": cell[r], "column": cell[c], **_outcomes(outcomes),
             "first_escape": firsts.get(seed) if policy == "scratch" else None, "cpu_seconds": round(cpu[(policy, seed)], 3)}
            for (policy, seed), outcomes in results.items()]


def scan_point(item: tuple[str, bool, str, float, float, list[dict[str, float]]]) -> dict[str, Any]:
    """One scanned value of a window (in a worker): ``(map, quick, rule, other value, value, copies)``."""
    from selfrescue_mj.training.policies import RockingPolicy

    name, quick, rule, other, value, copies = item
    grid, budget = map_of(name, quick), budget_of(quick)
    other_name = grid.other_axis()[0]
    cell = {grid.boundary_axis: value, other_name: other}
    began = time.process_time()
    runs = []
    for copy in copies:
        config = TrainConfig(**grid.base(budget), env_kwargs=copy_options(grid, cell, copy))
        env = config.make_env()
        try:
            x0 = X_BOTTOM + copy["dx"]
            runs.append(full_throttle(env, x0, budget.max_steps) if rule == "full_throttle"
                        else _run(env, config.grid(), RockingPolicy(env), x0, budget.max_steps))
        finally:
            env.close()
    outcome = _outcomes(runs)
    return {"map": name, "rule": rule, "other": other, "value": value, "escapes": outcome["escapes"], "flips": outcome["flips"],
            "cpu_seconds": round(time.process_time() - began, 3)}


# --- resumable files -----------------------------------------------------------------------------
def read_lines(path: Path) -> list[dict[str, Any]]:
    """A JSON-lines file's records; a torn last line (a crash mid-write) left out."""
    if not path.is_file():
        return []
    data = path.read_text()
    return [json.loads(line) for line in data[:data.rfind("\n") + 1].splitlines() if line.strip()]


def _append(path: Path, records: list[dict[str, Any]]) -> None:
    append_synced(path, "".join(json.dumps(r) + "\n" for r in records))


def _bar(total: int, enabled: bool, what: str):
    from tqdm import tqdm

    return tqdm(total=total, disable=not enabled or total == 0, desc=what, unit="item", dynamic_ncols=True)


# --- the whole map -------------------------------------------------------------------------------
def capability(name: str, out: Path, backend, *, quick: bool = False, progress: bool = True) -> dict[str, Any]:
    """Run (or resume) one map under ``out``/name: the learners' sweeps, every policy in every
    cell over the copies, the window scans. Returns what the page is written from."""
    grid, budget = map_of(name, quick), budget_of(quick)
    folder = Path(out) / grid.name
    folder.mkdir(parents=True, exist_ok=True)
    lock = lock_or_raise(folder, LOCK_FILE, SweepError, f"{folder} is in use by another capability run (pid {{holder}}); wait for it "
                         "or choose another --out")
    try:
        return _capability(grid, budget, quick, folder, backend, progress)
    finally:
        os.close(lock)


def _capability(grid: CapabilityMap, budget: Budget, quick: bool, folder: Path, backend, progress: bool) -> dict[str, Any]:
    copies = perturbations(np.random.default_rng(PERTURBATION_SEED), budget.copies)
    sweeps = {kind: run_sweep(spec, folder / kind, backend, progress=progress) for kind, spec in learner_specs(grid, budget).items()}
    (r, _), (c, _) = grid.rows, grid.columns
    shared = {kind: {int(row["seed"]): str(folder / kind / "runs" / row["task"]) for row in sweeps[kind]} for kind in ("nominal", "randomized")}
    scratch: dict[tuple[float, float], dict[int, tuple[str, int | None]]] = {}
    for row in sweeps.get("scratch", []):
        options = json.loads(row["env_kwargs"])
        first = int(row["first_escape"]) if row["first_escape"] else None
        scratch.setdefault((float(options[r]), float(options[c])), {})[int(row["seed"])] = (str(folder / "scratch" / "runs" / row["task"]), first)
    path = folder / "evaluations.jsonl"
    done = {(row["row"], row["column"]) for row in read_lines(path)}
    items = []
    for cell in grid.cells():
        if (cell[r], cell[c]) in done:
            continue
        own = scratch.get((cell[r], cell[c]), {})
        run_dirs = {**shared, "scratch": {seed: run for seed, (run, _) in own.items()}}
        items.append((grid.name, quick, cell, run_dirs, copies, {seed: first for seed, (_, first) in own.items()}))
    bar = _bar(len(items), progress, f"{grid.name}: cells")
    for rows in backend.map(evaluate_cell, items):
        _append(path, rows)
        bar.update(1)
    bar.close()
    scans = _scans(grid, budget, quick, folder, backend, copies, progress)
    training = sum(float(row["cpu_seconds"]) for rows in sweeps.values() for row in rows)
    return {"map": grid, "rows": read_lines(path), "scans": scans, "copies": copies, "budget": budget, "quick": quick,
            "training_cpu_seconds": training}


def _scans(grid: CapabilityMap, budget: Budget, quick: bool, folder: Path, backend, copies, progress: bool) -> list[dict[str, Any]]:
    """The rules' window scans along the boundary axis, one per value of the other axis, kept in
    scans.jsonl as each value is done."""
    path = folder / "scans.jsonl"
    have = {(p["rule"], p["other"], p["value"]) for p in read_lines(path)}
    wanted = [(grid.name, quick, rule, float(other), value, copies) for rule in FIXED for other in grid.other_axis()[1]
              for value in scan_values(grid.boundary_axis, budget)]
    items = [item for item in wanted if item[2:5] not in have]
    bar = _bar(len(items), progress, f"{grid.name}: window scans")
    for point in backend.map(scan_point, items):
        _append(path, [point])
        bar.update(1)
    bar.close()
    keys = {item[2:5] for item in wanted}
    return [p for p in read_lines(path) if (p["rule"], p["other"], p["value"]) in keys]

