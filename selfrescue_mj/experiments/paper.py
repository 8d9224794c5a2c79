"""The experiments of docs/RESULTS.md through the sweep engine: the paper's claim under both readings of equation (4), its gamma ablation and matched budget, Fig. 3, Fig. 4, the minimum times and the single life, on both envs.

Each experiment is a sweep in a folder of its own under the output folder, so a second run only
redraws (finished runs are skipped); ``quick`` makes every experiment small (a few seeds, two
grids, short rover trials) for the test that checks every figure and table is made.
"""

from __future__ import annotations

import os
import platform
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from selfrescue_mj.core.terrain import X_BOTTOM
from selfrescue_mj.core.trajectory import TrajectoryRecorder
from selfrescue_mj.envs import PAPER_ENV_ID, ROVER_ENV_ID
from selfrescue_mj.experiments.sweeps.engine import run_sweep
from selfrescue_mj.experiments.sweeps.spec import SweepSpec, load_spec
from selfrescue_mj.experiments.sweeps.tables import SUMMARY_SEED, summarise, typed
from selfrescue_mj.learners.rollout import run_episode
from selfrescue_mj.training import run_folder as runs
from selfrescue_mj.training.optimal import BangBang, escape_decisions, fastest_bang_bang, minimum_time_escape
from selfrescue_mj.training.policies import RockingPolicy

SEEDS, QUICK_SEEDS = 20, 2
FIG3_TRIALS = 200
"""Trials before Fig. 3's greedy policies are drawn: the copy's "around 200"."""
CLAIM_TRIALS = 300
"""Trials per run of the paper-model reward comparison (the README's table)."""
SINGLE_LIFE_CAP = {PAPER_ENV_ID: 1_000_000, ROVER_ENV_ID: 200_000}
"""Decisions one unbroken attempt may take before it counts as never escaping (about 1.7 hours
simulated for the rover)."""
FIG4_QUICK_GRID = {"bins": (5, 10), "alpha": (0.3, 0.5), "epsilon": (0.1, 0.3)}
"""The grids and values Fig. 4 keeps under ``quick``."""
QUICK_ROVER = {"episodes": 5, "max_steps": 200}
"""Under ``quick`` the rover's trials are few and short (a rocking escape from the bottom takes 138 decisions)."""
BREADTH_FIRST = "breadth-first search"
"""How the paper model's fastest escape from the bottom is found, as its minimum-time data names it."""
READINGS = ("heuristic", "heuristic_geq")
"""Equation (4) under both readings of its lost signs: strict "> 0" and ">= 0" (PAPER.md)."""
CLAIM_REWARDS = ("heuristic", "heuristic_geq", "standard", "energy", "energy_progress")
FIG3_REWARDS = ("standard", *READINGS)
CREDIT_GAMMAS = (0.0, 0.5)
"""The discounts of the credit-assignment ablation, beside the paper's 0.95 of the claim: with
gamma 0 the learner is one-step greedy on the reward, so whatever it learns the reward wrote in."""
MATCHED_REWARDS = ("heuristic", "heuristic_geq", "energy")
"""The matched budget: equation (4) under both readings with the near_optimal preset's budget and
selection, beside the preset itself (energy), on the preset's held-out seeds. (The ">= 0"
reading's greedy attempts and many of its trials run to the step cap: in the Python loop a run
cost 80 CPU-seconds; the compiled learner, which runs select_every, takes about one.)"""


@dataclass
class Section:
    """One experiment's outcome: its rows, how long it took, and the command that makes it alone."""

    rows: list[dict[str, Any]]
    seconds: float
    command: str
    extra: dict[str, Any] = field(default_factory=dict)


# --- the experiments -------------------------------------------------------------------------------
def claim_spec(quick: bool) -> SweepSpec:
    return SweepSpec(base={"env_id": PAPER_ENV_ID, "episodes": 30 if quick else CLAIM_TRIALS}, grid=({"reward": CLAIM_REWARDS},),
                     seeds=QUICK_SEEDS if quick else SEEDS, starts=10 if quick else 100, description="the paper's claim")


def credit_spec(env_id: str, quick: bool) -> SweepSpec:
    """Both readings of equation (4) at gamma 0 and 0.5, as the runs they are read beside otherwise:
    the claim's on the paper's model, Fig. 3's on the rover (its claim is Fig. 3)."""
    like = claim_spec(quick) if env_id == PAPER_ENV_ID else replace(fig3_spec(env_id, quick), save_runs=False, keep_trials=False)
    return replace(like, grid=({"reward": READINGS, "gamma": CREDIT_GAMMAS},), description="credit assignment: the heuristic at lower gamma")


def matched_spec(quick: bool) -> SweepSpec:
    """Equation (4) with the near_optimal preset's budget and selection, and the preset, on its held-out seeds (MATCHED_REWARDS)."""
    from selfrescue_mj.experiments import near_optimal
    from selfrescue_mj.training.config import PRESETS

    point = {name: (value,) for name, value in PRESETS["near_optimal"].items()}
    point["reward"] = MATCHED_REWARDS
    if quick:
        point.update(episodes=(near_optimal.QUICK["episodes"],), max_steps=(near_optimal.QUICK["max_steps"],),
                     select_every=(near_optimal.QUICK["select_every"],))
    return SweepSpec(base={"env_id": PAPER_ENV_ID}, grid=(point,), seeds=near_optimal.QUICK["seeds"] if quick else near_optimal.SEEDS["paper"],
                     first_seed=near_optimal.FIRST_SEED, starts=near_optimal.QUICK["starts"] if quick else near_optimal.STARTS,
                     description="the matched budget: equation (4) with the near_optimal preset's budget and selection")


def fig4_geq_spec(env: str, quick: bool) -> SweepSpec:
    """Fig. 4's heuristic cells on ``env`` ("paper" or "rover") under the ">= 0" reading."""
    spec = fig4_spec(env, quick)
    grid = tuple({**options, "reward": ("heuristic_geq",)} for options in spec.grid)
    return replace(spec, grid=grid, description="Fig. 4's heuristic cells, equation (4) read as >= 0")


def fig3_spec(env_id: str, quick: bool) -> SweepSpec:
    base = {"env_id": env_id, "episodes": 20 if quick else FIG3_TRIALS}
    if quick and env_id == ROVER_ENV_ID:
        base.update(QUICK_ROVER)
    return SweepSpec(base=base, grid=({"reward": FIG3_REWARDS},), seeds=QUICK_SEEDS if quick else SEEDS,
                     starts=5 if quick else 100, save_runs=True, keep_trials=True, description="Fig. 3 and the learning curves")


def fig4_spec(env: str, quick: bool) -> SweepSpec:
    spec = load_spec(f"fig4_{env}")
    if not quick:
        return spec
    grid = tuple({name: tuple(v for v in values if name not in FIG4_QUICK_GRID or v in FIG4_QUICK_GRID[name] or len(values) == 1)
                  for name, values in options.items()} for options in spec.grid)
    base = {**spec.base, **(QUICK_ROVER if spec.base["env_id"] == ROVER_ENV_ID else {})}
    return replace(spec, grid=grid, seeds=QUICK_SEEDS, base=base)


def single_life_spec(env_id: str, quick: bool) -> SweepSpec:
    cap = SINGLE_LIFE_CAP[env_id] // (100 if quick else 1)
    return SweepSpec(base={"env_id": env_id, "episodes": 1, "max_steps": cap}, grid=({"reward": FIG3_REWARDS},),
                     seeds=QUICK_SEEDS if quick else SEEDS, description="single life: one unbroken attempt, no reset, no step cap")


def run_section(spec: SweepSpec, folder: Path, backend, progress: bool, command: str) -> Section:
    t0 = time.perf_counter()
    rows = typed(run_sweep(spec, folder, backend, progress=progress))
    return Section(rows, time.perf_counter() - t0, command)


# --- trajectories ----------------------------------------------------------------------------------
def _curve(arrays: dict[str, np.ndarray], dt_unit: float) -> dict[str, np.ndarray]:
    n = len(arrays["x"])
    return {"t": np.arange(n) * dt_unit, "x": arrays["x"], "v": arrays["v"]}


def greedy_curve(run_dir: Path, time_scale: float) -> tuple[dict[str, np.ndarray], int, bool]:
    """The greedy policy of a run folder from the bottom at rest: its curve, decisions, escape."""
    config = runs.load_config(run_dir)
    learner, _ = runs.load_table(run_dir, config)
    learner.rng = np.random.default_rng(config.seed)
    env = config.make_env()
    recorder = TrajectoryRecorder()
    try:
        result = run_episode(env, config.grid(), learner, max_steps=config.max_steps, learn=False, options={"x": X_BOTTOM, "v": 0.0},
                             recorder=recorder)
    finally:
        env.close()
    return _curve(recorder.arrays(), time_scale), result.steps, result.escaped


def actions_curve(env_id: str, actions, time_scale: float) -> dict[str, np.ndarray]:
    """The curve of an action sequence from the bottom at rest."""
    import gymnasium as gym

    env = gym.make(env_id, max_episode_steps=len(actions) + 1)
    base = env.unwrapped
    base.reset(options={"x": X_BOTTOM, "v": 0.0})
    xs, vs = [X_BOTTOM], [0.0]
    for action in actions:
        _, terminated, _ = base.advance(action)
        x, v = base.paper_state()
        xs.append(x)
        vs.append(v)
        if terminated:
            break
    env.close()
    return {"t": np.arange(len(xs)) * time_scale, "x": np.array(xs), "v": np.array(vs)}


def rocking_actions(env_id: str, cap: int = 1000) -> list[int]:
    """u = sign(v) from the bottom at rest, as the actions it takes."""
    import gymnasium as gym

    from selfrescue_mj.core.grid import PaperGrid

    env = gym.make(env_id, max_episode_steps=cap)
    recorder = TrajectoryRecorder()
    run_episode(env, PaperGrid(2), RockingPolicy(env), max_steps=cap, learn=False, options={"x": X_BOTTOM, "v": 0.0}, recorder=recorder)
    env.close()
    return recorder.arrays()["action"].tolist()


def minimum_time(env_id: str, quick: bool) -> tuple[list[int], str]:
    """The fastest escape from the bottom the project's search finds: its actions and how."""
    import gymnasium as gym

    if env_id == PAPER_ENV_ID:
        return [u + 1 for u in minimum_time_escape(X_BOTTOM, 0.0)], BREADTH_FIRST
    env = gym.make(env_id, max_episode_steps=1000)
    control, steps = fastest_bang_bang(env, (X_BOTTOM, 0.0), grid_step=16 if quick else 4)
    assert escape_decisions(env, control.actions(steps), (X_BOTTOM, 0.0)) == steps
    env.close()
    return control.actions(steps), _describe(control)


def cached_minimum_time(path: Path, env_id: str, quick: bool) -> tuple[list[int], str]:
    """``minimum_time``, searched once and kept as an open-loop policy file at ``path``."""
    from selfrescue_mj.training.policies import OpenLoopPolicy

    if path.is_file():
        policy = OpenLoopPolicy.load(path)
        if policy.env_id == env_id:  # a search of another env (PitEscape-v0's) is searched again
            return list(policy.actions), policy.note
    actions, how = minimum_time(env_id, quick)
    path.parent.mkdir(parents=True, exist_ok=True)
    OpenLoopPolicy(env_id, (X_BOTTOM, 0.0), tuple(actions), note=how).save(path)
    return actions, how


def _describe(control: BangBang) -> str:
    first = "right" if control.first == 2 else "left"
    return f"bang-bang: push {first} first, reverse at decisions {list(control.switches)}"


def env_words(env: str) -> str:
    return "paper's model" if env == "paper" else "MuJoCo rover"


def fig4_panels(spec: SweepSpec, rows: list[dict[str, Any]]) -> dict[tuple[str, str], list[dict[str, Any]]]:
    """Fig. 4's cells by (reward, swept parameter): each grid of the spec is one parameter."""
    rng = np.random.default_rng(SUMMARY_SEED)
    panels: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for options in spec.grid:
        swept = next(name for name in ("alpha", "epsilon") if len(options.get(name, ())) > 1)
        fixed = {name: values[0] for name, values in options.items() if len(values) == 1}
        for reward in options["reward"]:
            for n in options["bins"]:
                for value in options[swept]:
                    cell = [r for r in rows if r["reward"] == reward and r["bins"] == n and r[swept] == value
                            and all(r[k] == v for k, v in fixed.items())]
                    if cell:
                        s = summarise(cell, rng)
                        panels.setdefault((reward, swept), []).append({"n": n, "value": value, "trials": s["trials"],
                                                                      "median": s["median_trials_to_first_escape"], "ci95": s["ci95"],
                                                                      "never": s["never_escaped"]})
    return panels


def machine() -> str:
    """The machine, as the results say it was measured on."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{os.cpu_count()} cores ({cpu}), Python {platform.python_version()}, {platform.system()}"
