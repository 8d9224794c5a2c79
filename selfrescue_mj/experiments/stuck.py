"""The rover's controller on its own sensors: learned policies on the onboard estimate, the stuck detector, and the mission that falls into the pit, notices and rescues itself; the figures of docs/CONTROLLER.md."""

from __future__ import annotations

import itertools
import json
import math
import os
from collections import deque
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from selfrescue_mj.core import terrain
from selfrescue_mj.core.files import write_text_atomic
from selfrescue_mj.core.stats import censored_median, format_censored, wilson_interval
from selfrescue_mj.core.terrain import START_RANGE, V_MAX, X_BOTTOM, X_GOAL, X_MIN
from selfrescue_mj.envs import ROVER_ENV_ID
from selfrescue_mj.envs.sensing import CELLS, DEFAULT, EXACT, Onboard, SensorOptions, estimate_errors
from selfrescue_mj.learners.rollout import run_episode
from selfrescue_mj.training import export
from selfrescue_mj.training.config import PRESETS, TrainConfig
from selfrescue_mj.training.policies import RockingPolicy

STARTS = 100
"""Starts at rest drawn in START_RANGE for each policy's success rate."""
SEEDS = (0, 1, 2)
"""The paper preset's training seeds the page reports."""
TRIALS = 200
"""Trials each seed trains (the paper's budget as this project reads it)."""
SOAK_DECISIONS = 3000
"""Decisions of each estimator soak (policy x seed)."""
SOAK_SEEDS = (0, 1, 2)
DATA_FILE = Path("docs/data/controller.json")
PAGE_FILE = Path("docs/CONTROLLER.md")


# --- policies on the estimate ----------------------------------------------------------------
def _episodes(env, grid, policy, xs, max_steps: int) -> dict[str, Any]:
    bottom = run_episode(env, grid, policy, max_steps=max_steps, learn=False, options={"x": X_BOTTOM, "v": 0.0})
    results = [run_episode(env, grid, policy, max_steps=max_steps, learn=False, options={"x": float(x0), "v": 0.0}) for x0 in xs]
    return {"bottom_escaped": bottom.escaped, "bottom_steps": bottom.steps, "success_rate": float(np.mean([r.escaped for r in results])),
            "steps": [r.steps if r.escaped else None for r in results], "max_steps": max_steps,
            "failures": sorted({r.failure for r in results if r.failure})}


def closed_loop(config: TrainConfig, policy, sensing: SensorOptions | None, *, starts: int = STARTS, seed: int = 0) -> dict[str, Any]:
    """``policy`` (greedy; ``None`` for rocking) from the bottom and ``starts`` starts at rest in
    START_RANGE, acting on the true state (``sensing`` None) or on the onboard estimate
    (``envs.sensing.Onboard``, noise from a generator seeded with ``seed``). Each start's decisions
    to the escape, None where it did not get out within the step cap."""
    env = config.make_env()
    if sensing is not None:
        env = Onboard(env, sensing, np.random.default_rng([seed, 2]))
    try:
        xs = np.random.default_rng(seed).uniform(*START_RANGE, size=starts)
        return _episodes(env, config.grid(), policy if policy is not None else RockingPolicy(env), xs, config.max_steps)
    finally:
        env.close()


def trained_table(seed: int, out_dir: str | os.PathLike) -> tuple[TrainConfig, export.GreedyTable]:
    """The paper preset trained on PitEscape-v1 with ``seed`` into ``out_dir`` (or read back from
    it if it already holds that run), exported as its greedy table."""
    from selfrescue_mj.training import run_folder as runs
    from selfrescue_mj.training.run import train

    preset = {k: v for k, v in PRESETS["paper"].items()}
    preset["bins"] = tuple(preset["bins"])
    config = TrainConfig(env_id=ROVER_ENV_ID, episodes=TRIALS, seed=seed, **preset)
    out = Path(out_dir)
    if not (out / runs.TABLE_FILE).is_file():
        train(config, out, progress=False)
    return config, export.from_run(out)


# --- the page's data -------------------------------------------------------------------------
LATE = SensorOptions(latency=1)
"""The default sensors a decision late: the page's second onboard column."""
FALSE_ALARM_PITS = ({"depth_scale": 0.3}, {"depth_scale": 0.25})
"""Pits the rover climbs at cruise speed without rocking (grades up to 0.3 and 0.25, under its
0.4): the detector must stay quiet there."""
MISSION_SEEDS = (0, 1, 2)
"""Sensor-noise seeds of each mission."""


def controller_data(work_dir: str | os.PathLike, sensing: SensorOptions = DEFAULT) -> dict[str, Any]:
    """Everything docs/CONTROLLER.md reports, computed: the estimator's soak errors, each seed's
    exported policy (its table size) on the true state and on the estimate (and on it a decision
    late), rocking on both, and the missions with their detection times and false alarms."""
    from selfrescue_mj.envs.pit_escape import PitEscapeEnv

    work = Path(work_dir)
    data: dict[str, Any] = {"sensing": asdict(sensing), "late": asdict(LATE), "starts": STARTS, "start_range": list(START_RANGE),
                            "trials": TRIALS, "cells": list(CELLS), "detector": asdict(DetectorSettings()),
                            "mission": {k: v for k, v in asdict(MissionSettings()).items() if k != "detector"}}
    env = PitEscapeEnv()
    try:
        data["dt"], data["scale"] = env.dt, env.scale
        onboard = Onboard(env)
        onboard.reset()
        data["track_samples"] = len(onboard.estimator.track.tables()[0])
        data["soak"] = [estimate_errors(env, options, policy, seed, SOAK_DECISIONS) | {"sensors": name}
                        for name, options in (("exact", EXACT), ("default", sensing)) for policy in ("random", "rocking")
                        for seed in SOAK_SEEDS]
    finally:
        env.close()
    rows, tables = [], {}
    for seed in SEEDS:
        config, table = trained_table(seed, work / f"paper_rover_seed{seed}")
        tables[seed] = policy = export.ExportedPolicy(table)
        rows.append({"seed": seed, "table_bytes": table.table_bytes(), "true": closed_loop(config, policy, None, seed=seed),
                     "onboard": closed_loop(config, policy, sensing, seed=seed), "late": closed_loop(config, policy, LATE, seed=seed)})
    data["policies"] = rows
    config = TrainConfig(env_id=ROVER_ENV_ID)
    data["rocking"] = {"true": closed_loop(config, None, None), "onboard": closed_loop(config, None, sensing),
                       "late": closed_loop(config, None, LATE)}
    data["missions"] = missions(tables, sensing)
    return data


def missions(policies: dict[int, export.ExportedPolicy], sensing: SensorOptions) -> list[dict[str, Any]]:
    """The mission in the nominal pit with each learned rescue and rocking, and in FALSE_ALARM_PITS
    with rocking, each over MISSION_SEEDS of sensor noise: their outcomes."""
    from selfrescue_mj.envs.pit_escape import PitEscapeEnv

    out = []
    cases = [({}, f"learned seed {seed}", policy) for seed, policy in policies.items()] + [({}, "rocking", None)]
    cases += [(pit, "rocking", None) for pit in FALSE_ALARM_PITS]
    for pit, name, rescue in cases:
        env = PitEscapeEnv(**pit)
        try:
            for seed in MISSION_SEEDS:
                out.append({"pit": pit, "rescue_name": name, "sensor_seed": seed,
                            **run_mission(env, rescue, sensing=sensing, seed=seed).outcome})
        finally:
            env.close()
    return out


# --- the stuck detector ----------------------------------------------------------------------
@dataclass(frozen=True)
class DetectorSettings:
    """When the rover calls itself stuck. Nav2's SimpleProgressChecker declares no progress when
    the robot has not moved ``required_movement_radius`` (0.5 m) from where it was
    ``movement_time_allowance`` (10 s) ago; here both are scaled to the pit, whose bottom swing
    (radius S/3) takes 2 pi sqrt(S / 3 g) = 2.3 s at S = 4."""

    radius: float = 0.125
    """Paper units (0.5 m at S = 4: Nav2's radius, a little more than the rover's length)."""
    allowance: float = 3.0
    """Seconds without leaving the radius, under throttle, before no progress is declared:
    longer than a swing, so a rover still rolling down into the pit is not called stuck."""
    swing_window: float = 2.5
    """Seconds over which the pitch's oscillation in place is counted: about one swing."""
    reversals: int = 2
    """Reversals of the gyro's pitch rate within the window that make an oscillation..."""
    min_rate: float = 0.2
    """...counting only rates beyond this, rad/s (the gyro's noise is 0.01)."""


NOT_STUCK, NO_PROGRESS, OSCILLATING = 0, 1, 2
DETECTOR_STATES = ("moving", "no progress", "oscillating in place")
"""The detector's verdicts, by code: what the recording's timeline shows."""


class StuckDetector:
    """No progress under throttle (Nav2's progress check, on the onboard x estimate) or the pitch
    oscillating in place (gyro reversals while the estimate stays within the radius)."""

    def __init__(self, settings: DetectorSettings, scale: float):
        self.settings, self.scale = settings, scale
        self._baseline: tuple[float, float] | None = None
        self._since: float | None = None
        self._rates: deque[tuple[float, float]] = deque()
        self._xs: deque[tuple[float, float]] = deque()

    def reset(self) -> None:
        self._baseline = self._since = None
        self._rates.clear()
        self._xs.clear()

    def update(self, time: float, x: float, pitch_rate: float, throttled: bool) -> int:
        """The verdict after a decision ending at ``time`` seconds, with the estimated paper x, the
        gyro's pitch rate and whether the motor was driven."""
        s = self.settings
        if not throttled:  # coasting, nobody expects progress: start over
            self.reset()
            return NOT_STUCK
        if self._baseline is None or abs(x - self._baseline[1]) > s.radius:
            self._baseline = (time, x)
        self._xs.append((time, x))
        if abs(pitch_rate) >= s.min_rate:
            self._rates.append((time, pitch_rate))
        while self._rates and self._rates[0][0] < time - s.swing_window:
            self._rates.popleft()
        while self._xs and self._xs[0][0] < time - s.swing_window:
            self._xs.popleft()
        signs = [math.copysign(1.0, r) for _, r in self._rates]
        reversals = sum(a != b for a, b in itertools.pairwise(signs))
        span = max(x for _, x in self._xs) - min(x for _, x in self._xs)
        if self._since is None:
            self._since = time
        full_window = time - self._since >= s.swing_window  # watched for a whole window since the last reset
        if reversals >= s.reversals and span <= 2.0 * s.radius and full_window:
            return OSCILLATING
        if time - self._baseline[0] > s.allowance:
            return NO_PROGRESS
        return NOT_STUCK


# --- the mission -----------------------------------------------------------------------------
@dataclass(frozen=True)
class MissionSettings:
    """The drive: from ``start`` (paper x, at rest) toward ``goal`` beyond the pit under a cruise
    controller, self-rescue when stuck, then on to the goal."""

    start: float = -1.1
    """Paper x, near the end wall on the pit's left side (the rover "falls in" driving right)."""
    goal: float = 0.9
    """Paper x on the plateau past the pit (the heightfield ends at 1.0)."""
    cruise: float = 0.5
    """m/s: the navigation's speed limit. Full throttle when slower, coast up to BRAKE_ABOVE times
    it, brake (throttle against the motion) above: it enters the pit slowly, as a planner's
    limit would have it, and so cannot rush the far side."""
    max_seconds: float = 120.0
    """The mission is abandoned after this much simulated time."""
    detector: DetectorSettings = field(default_factory=DetectorSettings)


BRAKE_ABOVE = 1.5
PHASES = ("drive", "rescue", "drive on")


def cruise_action(v_estimate: float, cruise_paper: float) -> int:
    """The navigation's throttle toward +x: push right below cruise speed, coast up to
    BRAKE_ABOVE times it, push left above."""
    if v_estimate < cruise_paper:
        return 2
    return 1 if v_estimate <= BRAKE_ABOVE * cruise_paper else 0


@dataclass
class MissionLog:
    """The mission decision by decision, and its outcome."""

    time: list[float] = field(default_factory=list)
    x: list[float] = field(default_factory=list)
    v: list[float] = field(default_factory=list)
    x_estimate: list[float] = field(default_factory=list)
    v_estimate: list[float] = field(default_factory=list)
    action: list[int] = field(default_factory=list)
    phase: list[int] = field(default_factory=list)
    verdict: list[int] = field(default_factory=list)
    qpos: list[np.ndarray] = field(default_factory=list)
    outcome: dict[str, Any] = field(default_factory=dict)


def run_mission(env, rescue, settings: MissionSettings = MissionSettings(), sensing: SensorOptions | None = None, seed: int = 0,
                record_qpos: bool = False) -> MissionLog:
    """The mission on ``env`` (a PitEscape env), with ``rescue`` the self-rescue policy (greedy on
    the estimate: an ExportedPolicy, or None for rocking). The outcome: whether and when the
    goal was reached, when the detector fired (and on which test), the first stall (the true v
    turning back under throttle), and the detector's firings while the rover was not stuck
    (before the first stall: false alarms)."""
    onboard = Onboard(env, sensing or DEFAULT, np.random.default_rng([seed, 3]))
    onboard.reset(options={"x": settings.start, "v": 0.0})
    policy = rescue if rescue is not None else RockingPolicy(onboard)
    detector = StuckDetector(settings.detector, onboard.scale)
    dt = onboard.dt
    cruise = settings.cruise * dt / onboard.scale
    log = MissionLog()
    phase, stall, detected, false_alarms, failure = 0, None, None, 0, None
    previous_v = 0.0
    for step in range(round(settings.max_seconds / dt)):
        x_est, v_est = onboard.sensed_state()
        if phase == 1:
            action = policy.greedy(policy.observe(x_est, v_est) if hasattr(policy, "observe") else None)
        else:
            action = cruise_action(v_est, cruise)
        _, _, info = onboard.advance(action)
        time = (step + 1) * dt
        x, v = onboard.paper_state()
        if stall is None and phase == 0 and action == 2 and previous_v > 0.0 >= v:
            stall = time
        previous_v = v
        verdict = detector.update(time, onboard.sensed_state()[0], onboard.last_reading.pitch_rate, action != 1) if phase != 1 else NOT_STUCK
        if verdict != NOT_STUCK:
            if stall is None:
                false_alarms += 1
            if phase == 0:
                detected = {"time": time, "test": DETECTOR_STATES[verdict]}
                phase = 1
            detector.reset()
        if phase == 1 and onboard.sensed_state()[0] >= terrain.X_GOAL:
            phase = 2
            detector.reset()
        _append(log, time, (x, v), onboard.sensed_state(), action, phase, verdict, onboard.data.qpos if record_qpos else None)
        failure = info["failure"]
        if failure or x >= settings.goal:
            break
    reached = failure is None and log.x[-1] >= settings.goal
    log.outcome = {"reached": reached, "failure": failure, "seconds": log.time[-1], "decisions": len(log.time),
                   "stall": stall, "detected": detected, "detect_after_stall": None if detected is None or stall is None else detected["time"] - stall,
                   "false_alarms": false_alarms, "rescue": "learned" if rescue is not None else "rocking"}
    return log


def _append(log: MissionLog, time, state, estimate, action, phase, verdict, qpos) -> None:
    log.time.append(time)
    log.x.append(state[0])
    log.v.append(state[1])
    log.x_estimate.append(estimate[0])
    log.v_estimate.append(estimate[1])
    log.action.append(action)
    log.phase.append(phase)
    log.verdict.append(verdict)
    if qpos is not None:
        log.qpos.append(np.array(qpos))


def film_mission(log: MissionLog, env, path: str | os.PathLike, *, size: tuple[int, int], fps: float, force: bool = False):
    """The mission of a run with ``record_qpos`` filmed from the side of the pit
    (``viz.animation.animate``), its caption saying when the rover found itself stuck and how the
    mission ended; the Animation written."""
    from selfrescue_mj.viz.animation import Caption, animate

    outcome = log.outcome
    detected = outcome["detected"]
    found = f"stuck at {detected['time']:.1f} s ({detected['test']})" if detected else "never found itself stuck"
    ending = f"goal at {outcome['seconds']:.1f} s" if outcome["reached"] else f"{outcome['failure'] or 'no goal'} at {outcome['seconds']:.1f} s"
    arrays = {"time": np.asarray(log.time), "qpos": np.asarray(log.qpos), "x": np.asarray(log.x), "v": np.asarray(log.v),
              "action": np.asarray(log.action)}
    caption = Caption(f"Mission on onboard sensing, {outcome['rescue']} rescue", f"{found}; {ending}")
    return animate(arrays, env.model, env.scale, path, caption, size=size, fps=fps, force=force)


# --- the recording ---------------------------------------------------------------------------
MISSION = "mission"
"""The recording's entity root of the mission's series (the pit and the rover under ``world``)."""


def record_mission(log: MissionLog, env, path: str | os.PathLike) -> Path:
    """A Rerun recording of a mission run with ``record_qpos``: the rover in the pit, and on the
    same timeline its true and estimated x and v, the throttle, the phase and the detector's
    verdict (0 moving, 1 no progress, 2 oscillating in place), with a text line at every change."""
    import rerun as rr
    import rerun.blueprint as rrb

    from selfrescue_mj.core.grid import PaperGrid
    from selfrescue_mj.viz.rerun_log.names import APPLICATION_ID, ROVER, SIM_TIME, STEP, WORLD
    from selfrescue_mj.viz.rerun_log.scene import Scene

    path = Path(path)
    scene = Scene.for_env(env, PaperGrid(20))
    layout = rrb.Blueprint(rrb.Vertical(
        rrb.Spatial3DView(origin=WORLD, name="pit"),
        rrb.Horizontal(rrb.TimeSeriesView(origin=f"{MISSION}/x", name="x: true and estimated"),
                       rrb.TimeSeriesView(origin=f"{MISSION}/v", name="v: true and estimated"),
                       rrb.TimeSeriesView(origin=f"{MISSION}/detector", name="detector verdict, phase, throttle"),
                       rrb.TextLogView(origin=f"{MISSION}/events", name="events")),
        row_shares=[3, 2]), rrb.TimePanel(timeline=STEP), collapse_panels=True)
    rec = rr.RecordingStream(APPLICATION_ID)
    rec.save(str(path), default_blueprint=layout)
    scene.log_static(rec)
    steps = np.arange(1, len(log.time) + 1)
    index = [rr.TimeColumn(STEP, sequence=steps), rr.TimeColumn(SIM_TIME, duration=np.array(log.time))]
    series = {"x/true": log.x, "x/estimate": log.x_estimate, "v/true": log.v, "v/estimate": log.v_estimate,
              "detector/verdict": log.verdict, "detector/phase": log.phase, "detector/throttle": np.array(log.action) - 1}
    for name, values in series.items():
        rec.log(f"{MISSION}/{name}", rr.SeriesLines(names=name.split("/")[-1]), static=True)
        rec.send_columns(f"{MISSION}/{name}", indexes=index, columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=float)))
    if log.qpos:
        positions, quats = scene.body_poses(np.array(log.qpos))
        for b, name in enumerate(scene.body_names):
            rec.send_columns(f"{ROVER}/{name}", indexes=index, columns=rr.Transform3D.columns(translation=positions[:, b], quaternion=quats[:, b]))
    last = (None, None)
    for i, (phase, verdict) in enumerate(zip(log.phase, log.verdict, strict=True)):
        if (phase, verdict) != last:
            rec.set_time(STEP, sequence=int(steps[i]))
            rec.set_time(SIM_TIME, duration=float(log.time[i]))
            rec.log(f"{MISSION}/events", rr.TextLog(f"t = {log.time[i]:.2f} s: {PHASES[phase]}; detector: {DETECTOR_STATES[verdict]}"))
            last = (phase, verdict)
    rec.flush()
    return path


def rescue_policy(path: str | os.PathLike) -> export.ExportedPolicy:
    """The rescue a mission runs: an exported JSON table, or a run folder's table exported on the fly."""
    path = Path(path)
    table = export.load(path) if path.is_file() else export.from_run(path)
    if table.config.get("env_id", ROVER_ENV_ID) != ROVER_ENV_ID:
        raise ValueError(f"{path} was trained on {table.config['env_id']}; the mission is the rover's ({ROVER_ENV_ID})")
    return export.ExportedPolicy(table)


def mission_lines(outcome: dict[str, Any]) -> list[str]:
    """A mission's outcome in a few lines."""
    detected = outcome["detected"]
    end = "reached the goal" if outcome["reached"] else f"did not reach the goal ({outcome['failure'] or 'out of time'})"
    lines = [f"mission ({outcome['rescue']} rescue): {end} after {outcome['seconds']:.2f} s ({outcome['decisions']} decisions)"]
    if detected is None:
        lines.append("stuck detector: never fired" + ("" if outcome["stall"] is None else f" (first stall at {outcome['stall']:.2f} s)"))
    else:
        after = "" if outcome["detect_after_stall"] is None else f", {outcome['detect_after_stall']:.2f} s after the first stall"
        lines.append(f"stuck detector: {detected['test']} at {detected['time']:.2f} s{after}")
    lines.append(f"false alarms (before any stall): {outcome['false_alarms']}")
    return lines


# --- the page --------------------------------------------------------------------------------
def _soak_rows(data: dict[str, Any]) -> list[str]:
    rows = []
    for sensors in ("exact", "default"):
        for policy in ("random", "rocking"):
            runs = [r for r in data["soak"] if r["sensors"] == sensors and r["policy"] == policy]
            rmse = np.sqrt(np.mean(np.square([r["rmse_cells"] for r in runs]), axis=0))
            worst = np.max([r["worst_cells"] for r in runs], axis=0)
            rows.append(f"| {sensors} | {policy} | {len(runs)} x {runs[0]['decisions']} | {rmse[0]:.3f} | {worst[0]:.2f} | "
                        f"{rmse[1]:.3f} | {worst[1]:.2f} |")
    return rows


def _policy_cell(part: dict[str, Any]) -> str:
    """One policy's starts: its success with a Wilson interval over them, the censored median of
    its decisions (a start that did not get out enters it only as "> x"), and the bottom."""
    steps, cap = part["steps"], part["max_steps"]
    out = [x is not None for x in steps]
    low, high = wilson_interval(sum(out), len(steps))
    median = format_censored(censored_median([cap if x is None else x for x in steps], [not o for o in out]))
    stuck = f" ({len(steps) - sum(out)} not out within {cap:,})" if not all(out) else ""
    bottom = f"{part['bottom_steps']}" if part["bottom_escaped"] else f"no ({part['bottom_steps']})"
    return f"{sum(out) / len(steps):.0%} [{100 * low:.0f}, {100 * high:.0f}], {median}{stuck} | {bottom}"


def _mission_rows(data: dict[str, Any]) -> list[str]:
    rows = []
    for m in data["missions"]:
        pit = ", ".join(f"{k} {v}" for k, v in m["pit"].items()) or "nominal"
        detected = m["detected"]
        fired = "never" if detected is None else f"{detected['time']:.2f} s ({detected['test']})"
        after = "" if m["detect_after_stall"] is None else f"{m['detect_after_stall']:.2f} s"
        stall = "none" if m["stall"] is None else f"{m['stall']:.2f} s"
        end = "yes" if m["reached"] else f"no ({m['failure'] or 'time'})"
        rows.append(f"| {pit} | {m['rescue_name']} | {m['sensor_seed']} | {stall} | {fired} | {after} | {m['false_alarms']} | "
                    f"{end} | {m['seconds']:.2f} s |")
    return rows


def _detector_lines(data: dict[str, Any], nominal: list, alarms: list, after: list) -> list[str]:
    """What the missions say of the detector, counted by noise seed: until it fires the rescue
    policy has not acted, so missions that share a pit and a noise seed repeat one detection."""
    seeds = sorted({x["sensor_seed"] for x in nominal})
    distinct = len({(x["stall"], x["detect_after_stall"]) for x in nominal})
    fired = sum(x["detected"] is not None for x in alarms)
    runs = len({(tuple(sorted(x["pit"].items())), x["sensor_seed"]) for x in alarms})
    high = wilson_interval(fired, runs)[1] if runs else None
    timing = (f"In the nominal pit the detector fired {min(after):.2f} to {max(after):.2f} s after the first stall" if after
              else "In the nominal pit the detector never fired after a stall")
    return [f"{timing}, over {len(seeds)} noise seeds ({distinct} distinct stalls and firings among the {len(nominal)} missions: until it "
            f"fires the rescue has not acted, so the rescues share each seed's); {sum(x['false_alarms'] for x in data['missions'])} false "
            f"alarms in all; {fired} firings in {runs} missions on the climbable pits (pit and noise seed; rescue "
            f"{' and '.join(sorted({x['rescue_name'] for x in alarms}))})"
            + (f", a firing rate per mission of at most {high:.0%} (95% Wilson upper bound)." if high is not None else ".")]


def controller_page(data: dict[str, Any]) -> str:
    """docs/CONTROLLER.md from ``data`` (``controller_data``): every figure on it is read from there."""
    s, dt = data["scale"], data["dt"]
    cx, cv = data["cells"]
    sensing = ", ".join(f"{k} {v:g}" for k, v in data["sensing"].items())
    d, m = data["detector"], data["mission"]
    policies = data["policies"]
    preset = PRESETS["paper"]
    bx, bv = preset["bins"]
    nominal = [x for x in data["missions"] if not x["pit"]]
    alarms = [x for x in data["missions"] if x["pit"]]
    after = [x["detect_after_stall"] for x in nominal if x["detect_after_stall"] is not None]
    lines = [
        "# The rover's controller: the exported policy on its own sensors",
        "",
        "Generated by `selfrescue-mj mission --page` (`selfrescue_mj/experiments/stuck.py`, `controller_page`) from",
        "`docs/data/controller.json`, which the same command computes; do not edit by hand.",
        "",
        "## The exported policy",
        "",
        "`selfrescue-mj export RUN --format c --out selfrescue_policy.c` writes one C99 file with no library and no",
        "allocation: the grid's float32 edges and the greedy action per cell as `static const` arrays, and",
        "`int selfrescue_action(float x, float v)` returning 0 (push left), 1 (coast) or 2 (push right).",
        "Ties between equal Q values go to coast, else the lowest index (cells training never reached coast);",
        "`--format json` writes the same table, rule and run config, which `training.export.load` reads back as a policy.",
        f"A {bx} x {bv} table is {policies[0]['table_bytes']} bytes of constant data ({bx * bv} uint8 actions, {bx - 1} + {bv - 1} float32 "
        "edges).",
        "`--onboard` (the rover's runs) adds the estimator below and the stuck detector, in double, the same arithmetic as",
        "the Python (tests hold them to 1e-12 and to the same verdicts): `selfrescue_onboard_action(&estimator, &reading,",
        "previous_action)` turns one decision's IMU and encoder readings into the action, `selfrescue_detector_update`",
        f"gives the detector's verdict; the terrain's {data['track_samples']} samples are {3 * 8 * data['track_samples']:,} bytes of tables, and the",
        "file then needs <math.h> (`-lm`).",
        "",
        "## Sensors and the estimate",
        "",
        f"Onboard sensors (models/rover.xml): an IMU at site `imu` and axle encoders, read once per decision (dt = {dt * 1000:.2f} ms at",
        f"S = {s:g} m per paper unit, {1 / dt:.1f} Hz). Default errors: {sensing}.",
        "The estimator (`envs/sensing.py`) is a complementary (alpha-beta) filter: a motion model of the throttle and",
        "gravity along the measured pitch, corrected by slip-gated encoder speed; the pitch against the known profile as",
        f"the position fix. Errors against the true state, in cells of the {bx} x {bv} grid",
        f"({cx:.3f} in x, {cv:.4f} in v), over soaks of random throttle and of rocking from the bottom:",
        "",
        "| sensors | policy | runs x decisions | x RMSE | x worst | v RMSE | v worst |",
        "|---|---|---|---|---|---|---|",
        *_soak_rows(data),
        "",
        "## Learned policies on the estimate",
        "",
        f"The paper preset ({preset['reward']} reward, {bx} x {bv}, alpha {preset['alpha']:g}, gamma {preset['gamma']:g}, epsilon "
        f"{preset['epsilon']:g}) trained {data['trials']} trials on PitEscape-v1 per seed, exported, and run greedily from "
        f"{data['starts']} starts at rest in [{data['start_range'][0]}, {data['start_range'][1]}) and from the bottom (success over "
        "the starts with its 95% Wilson interval, each policy's own; the median decisions over them, \"> x\" where starts that did",
        "not get out within the step cap enter it | decisions from the bottom), on the true state, on the onboard estimate,",
        f"and on it one decision late (latency {data['late']['latency']}):",
        "",
        "| policy | true state: success, median | bottom | onboard: success, median | bottom | a decision late: success, median | bottom |",
        "|---|---|---|---|---|---|---|",
        *[f"| seed {p['seed']} | {_policy_cell(p['true'])} | {_policy_cell(p['onboard'])} | {_policy_cell(p['late'])} |" for p in policies],
        f"| rocking u = sign(v) | {_policy_cell(data['rocking']['true'])} | {_policy_cell(data['rocking']['onboard'])} | "
        f"{_policy_cell(data['rocking']['late'])} |",
        "",
        "## The mission and the stuck detector",
        "",
        f"`selfrescue-mj mission [RUN or exported JSON] [--rrd F]`: the rover starts at rest at x = {m['start']:g} and drives toward",
        f"x = {m['goal']:g} under a cruise controller ({m['cruise']:g} m/s: full throttle below it, coast up to {BRAKE_ABOVE:g} times it,",
        "brake above), so that it enters the pit slowly" + ("; it stalls on the far wall in every nominal mission below"
                                                              if nominal and all(x["stall"] is not None for x in nominal) else "")
        + ". The detector, on the onboard estimate and the",
        f"gyro: *no progress* (Nav2's SimpleProgressChecker: not {d['radius']:g} paper units = {d['radius'] * s:g} m from where it was",
        f"{d['allowance']:g} s ago, under throttle) or *oscillating in place* ({d['reversals']} reversals of a pitch rate beyond",
        f"{d['min_rate']:g} rad/s within {d['swing_window']:g} s while within twice the radius). Then the rescue policy acts on the",
        "estimate until the estimate is past the rim, and the cruise controller drives on. A stall is the true v turning",
        "back under throttle; a false alarm is a firing before any stall." + (
            " In the shallow pits no mission stalls and every one reaches the goal." if alarms and all(
                x["stall"] is None and x["reached"] for x in alarms) else ""),
        "",
        "| pit | rescue | noise seed | first stall | detector fired | after the stall | false alarms | goal reached | mission time |",
        "|---|---|---|---|---|---|---|---|---|",
        *_mission_rows(data),
        "",
        *_detector_lines(data, nominal, alarms, after),
        "",
        WIRING.format(dt_ms=dt * 1000, hz=1 / dt, s=s, vs=s / dt, x_min=X_MIN, x_bottom=X_BOTTOM, x_goal=X_GOAL, v_min=-V_MAX, v_max=V_MAX),
    ]
    return "\n".join(lines) + "\n"


WIRING = """## Wiring the exported function to a motor driver

- **Call rate**: once per decision period, dt = {dt_ms:.2f} ms ({hz:.1f} Hz) at S = {s:g} (`terrain.decision_period(S) =
  sqrt(S * 0.0025 / g)`); the policy was learned at that period and its v is per decision, so a different rate means a
  different v for the same motion. Hold the command between calls.
- **Inputs, paper units**: x = the chassis' horizontal position X (m) / S, X = 0 at the pit's half-depth point
  (x = {x_bottom:.4f} is the bottom, {x_goal:g} the goal line); v = its horizontal velocity dX/dt (m/s) * dt / S
  (1 paper unit per decision = {vs:.0f} m/s). Feed the estimate (`envs/sensing.py`), not raw encoder speed: driven tyres
  slip on the walls.
- **Output**: 0 -> throttle -1 (full reverse torque), 1 -> 0 (coast: the driver's outputs open, no braking), 2 -> +1
  (full forward torque). The policy assumes the full motor: on a PWM H-bridge, duty 100 % in the commanded direction;
  the learned behaviour is bang-bang, not a speed loop.
- **The ends of the grid**: x and v outside the box [{x_min:g}, {x_goal:g}] x [{v_min:g}, {v_max:g}] are placed in the edge cells, as the learner
  placed them, so the table still answers; past the goal line (x >= {x_goal:g}) the rescue is over: hand control back to the
  navigation. A NaN (a failed sensor) returns coast. Cells training never reached coast (the tie rule).
- **Safety**: the function has no state; a watchdog that cuts the motor when calls stop is the caller's.
"""


def read_controller_data(docs: str | os.PathLike = "docs") -> dict[str, Any]:
    """docs/data/controller.json as ``controller_data`` wrote it (to rewrite the page without recomputing)."""
    path = Path(docs) / "data" / DATA_FILE.name
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as err:
        raise ValueError(f"cannot read {path}: {err}") from None


def write_controller_page(data: dict[str, Any], docs: str | os.PathLike = "docs") -> tuple[Path, Path]:
    """docs/data/controller.json and docs/CONTROLLER.md from ``data``."""
    docs = Path(docs)
    (docs / "data").mkdir(parents=True, exist_ok=True)
    data_path, page_path = docs / "data" / DATA_FILE.name, docs / PAGE_FILE.name
    write_text_atomic(data_path, json.dumps(data, indent=1) + "\n")
    write_text_atomic(page_path, controller_page(data))
    return data_path, page_path
