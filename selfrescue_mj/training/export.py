"""A run's greedy table exported for a robot: one dependency-free C99 file or JSON, and an exported JSON read back as a policy."""

from __future__ import annotations

import bisect
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from selfrescue_mj.core.files import check_writable, write_text_atomic
from selfrescue_mj.core.grid import PAPER_HIGH, PAPER_LOW, PaperGrid
from selfrescue_mj.envs.actions import THROTTLE
from selfrescue_mj.training import run_folder as runs
from selfrescue_mj.training.config import TrainConfig

FORMAT = "selfrescue_mj greedy table 1"
"""The ``format`` key of an exported JSON; anything else is not one."""
COAST = THROTTLE.index(0)
"""The action that leaves the motor off (1)."""
TIE_ORDER = (COAST, 0, 2)
"""Ties between equal Q values: the first of these among the best. Coast first, because a tie is
almost always a cell training never reached (all three values still q_init), and a robot in a
state it knows nothing of should not drive; then the lower index. The same rule in C and Python."""
TIE_RULE = "among equal best Q values: coast (1) if it is one, else the lowest index"
"""TIE_ORDER in words, as the exported files state it."""
NOT_A_NUMBER_ACTION = COAST
"""What the exported function returns for a NaN x or v (a failed sensor): coast. PaperGrid would
put NaN in the last cell; a controller must not act on it."""
FORMATS = ("c", "json")
C_PREFIX = "selfrescue"
"""The prefix of every name the C file defines."""


class ExportError(ValueError):
    """A run that cannot be exported, or a file that cannot be written or read: one line."""


def greedy_actions(q: np.ndarray) -> np.ndarray:
    """The greedy action of each row of ``q`` under TIE_ORDER, as uint8."""
    q = np.asarray(q, dtype=np.float64)
    best = q.max(axis=1, keepdims=True)
    ranked = q[:, TIE_ORDER] == best  # True where the action in TIE_ORDER's place is a best one
    return np.array(TIE_ORDER, dtype=np.uint8)[ranked.argmax(axis=1)]


def _to_float32(value: float) -> float:
    """``value`` rounded to float32 as a C cast does (to nearest; beyond the range: infinity)."""
    with np.errstate(over="ignore"):
        return float(np.float32(value))


@dataclass(frozen=True)
class GreedyTable:
    """A greedy action per cell of a PaperGrid, with the grid's float32 edges: what a robot needs."""

    bins: tuple[int, int]
    actions: tuple[int, ...]
    """Cell ix * nv + iv -> action 0, 1 or 2."""
    config: dict[str, Any]
    """The run's TrainConfig.to_json()."""
    source: dict[str, Any]
    """Where it came from: the run's folder name and the trials it had done."""

    def __post_init__(self):
        grid = PaperGrid(self.bins)
        object.__setattr__(self, "bins", grid.shape)
        if len(self.actions) != grid.n or any(isinstance(a, bool) or a not in (0, 1, 2) for a in self.actions):
            raise ExportError(f"a greedy table of a {grid.shape[0]} x {grid.shape[1]} grid needs {grid.n} actions, each 0, 1 or 2")
        object.__setattr__(self, "actions", tuple(int(a) for a in self.actions))

    # --- the policy ----------------------------------------------------------------------------
    @property
    def edges(self) -> tuple[list[float], list[float]]:
        """The float32 interior edges along x and v (PaperGrid's), as exact Python floats."""
        return tuple([float(e) for e in edges] for edges in PaperGrid(self.bins).edges)

    def cell(self, x: float, v: float) -> int:
        """The cell of (x, v) as the C function finds it: each coordinate rounded to float32 and
        counted against the float32 edges it is at or above (outside the box: the edge cells).
        The same cell as PaperGrid.cell for every number; -1 for NaN."""
        if math.isnan(x) or math.isnan(v):
            return -1
        edges_x, edges_v = self._edges
        return bisect.bisect_right(edges_x, _to_float32(x)) * self.bins[1] + bisect.bisect_right(edges_v, _to_float32(v))

    def action(self, x: float, v: float) -> int:
        """The exported policy's action at (x, v), paper units: what ``selfrescue_action`` returns."""
        cell = self.cell(x, v)
        return NOT_A_NUMBER_ACTION if cell < 0 else self.actions[cell]

    @property
    def _edges(self) -> tuple[list[float], list[float]]:
        cached = self.__dict__.get("_edges_cache")
        if cached is None:
            cached = self.edges
            object.__setattr__(self, "_edges_cache", cached)
        return cached

    def table_bytes(self) -> int:
        """Bytes of constant data in the C file: the uint8 actions and the float32 edges."""
        nx, nv = self.bins
        return nx * nv + 4 * ((nx - 1) + (nv - 1))

    # --- files ---------------------------------------------------------------------------------
    def to_json(self) -> str:
        edges_x, edges_v = self.edges
        record = {"format": FORMAT, "bins": list(self.bins), "low": PAPER_LOW.tolist(), "high": PAPER_HIGH.tolist(),
                  "edges_x": edges_x, "edges_v": edges_v, "actions": list(self.actions),
                  "action_meaning": {"0": "push left (u = -1)", "1": "coast (u = 0)", "2": "push right (u = +1)"},
                  "tie_rule": TIE_RULE, "nan_action": NOT_A_NUMBER_ACTION, "cell": "ix * nv + iv; x and v rounded to float32, "
                  "ix = the number of edges_x at or below x (so outside the box: the edge cells)",
                  "config": self.config, "source": self.source}
        return json.dumps(record, indent=1) + "\n"

    @classmethod
    def from_json(cls, text: str, where: str = "the file") -> GreedyTable:
        """The table a ``to_json`` text holds; ExportError in one line if it is not one, or if its
        edges are not the grid's (a hand-edited file would disagree with its C twin)."""
        try:
            data = json.loads(text)
            if not isinstance(data, dict) or data.get("format") != FORMAT:
                raise ValueError(f"it does not say format {FORMAT!r}")
            table = cls(bins=tuple(data["bins"]), actions=tuple(data["actions"]), config=data["config"], source=data.get("source", {}))
            if [data["edges_x"], data["edges_v"]] != list(table.edges):
                raise ValueError("its edges are not those of its grid")
            if data.get("tie_rule") != TIE_RULE:
                raise ValueError(f"its tie rule is not this version's ({TIE_RULE})")
            TrainConfig.from_json(table.config)
            return table
        except (UnicodeDecodeError, json.JSONDecodeError, KeyError, TypeError, ValueError) as err:
            raise ExportError(f"{where} is not an exported greedy table: {err}") from None

    def c_source(self) -> str:
        """The C99 file: the edges and actions as static const arrays and ``selfrescue_action``."""
        return c_source(self)


def from_run(run_dir: str | os.PathLike) -> GreedyTable:
    """The greedy table of a run folder's tabular Q-learning table."""
    if not os.path.lexists(run_dir):
        raise FileNotFoundError(f"{run_dir} does not exist")
    config = runs.load_config(run_dir)
    if config.learner != "q_learning":
        raise ExportError(f"{run_dir} is a {config.learner} run: only a q_learning table over the paper's grid is exported")
    learner, meta = runs.load_table(run_dir, config)
    return GreedyTable(bins=config.bins, actions=tuple(greedy_actions(learner.q).tolist()), config=config.to_json(),
                       source={"run_name": Path(run_dir).resolve().name, "episodes_done": int(meta["episodes_done"])})


def load(path: str | os.PathLike) -> GreedyTable:
    """An exported JSON read back."""
    try:
        text = Path(path).read_text()
    except OSError as err:
        raise ExportError(f"cannot read {path}: {err.strerror or err}") from None
    return GreedyTable.from_json(text, str(path))


def is_exported_file(path: str | os.PathLike) -> bool:
    """Whether ``path`` is a JSON file that says it is an exported greedy table (for evaluate)."""
    path = Path(path)
    if not (path.is_file() and path.suffix == ".json"):
        return False
    try:
        return json.loads(path.read_text()).get("format") == FORMAT
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, AttributeError):
        return False


class ExportedPolicy:
    """A GreedyTable as a rollout policy: it acts on the sensed (x, v) itself (``observe``), not on
    the grid's cell, so it places the state exactly as the C function does."""

    def __init__(self, table: GreedyTable):
        self.table = table

    def observe(self, x: float, v: float) -> tuple[float, float]:
        return (x, v)

    def greedy(self, state: tuple[float, float]) -> int:
        return self.table.action(*state)


# --- the C file ------------------------------------------------------------------------------
def _c_float(value: float) -> str:
    """A float32 as an exact C99 hexadecimal literal, with its decimal value after it."""
    return f"{float(value).hex()}f /* {value:.9g} */"


def _c_rows(values: list[str], per_row: int) -> str:
    return ",\n".join("    " + ", ".join(values[i:i + per_row]) for i in range(0, len(values), per_row))


def c_source(table: GreedyTable) -> str:
    nx, nv = table.bins
    edges_x, edges_v = table.edges
    p = C_PREFIX
    config = table.config
    settings = ", ".join(f"{k}={json.dumps(config[k])}" for k in ("env_id", "reward", "seed", "episodes") if k in config)
    actions = [str(a) for a in table.actions]
    return f"""/* {p}_policy.c: the greedy policy of a tabular Q-learning run (Wang et al. 2009, self-rescue
 * from a pit), exported by `selfrescue-mj export`. C99, no library, no allocation, no state.
 *
 * Run: {table.source.get("run_name", "?")}, {table.source.get("episodes_done", "?")} trials ({settings}).
 *
 * int {p}_action(float x, float v): the action for the paper-unit state (x, v):
 *   x = chassis position along the track / S (metres per paper unit), box [{float(PAPER_LOW[0]):g}, {float(PAPER_HIGH[0]):g}]
 *   v = dX/dt * dt / S (dt the decision period in seconds), box [{float(PAPER_LOW[1]):g}, {float(PAPER_HIGH[1]):g}]
 *   returns 0 push left (throttle -1), 1 coast (throttle 0), 2 push right (throttle +1).
 * Call it once per decision period (docs/CONTROLLER.md). A value outside the box counts in the
 * edge cell (as the learner's grid placed it); NaN in either returns coast ({NOT_A_NUMBER_ACTION}).
 * Ties between equal Q values were resolved at export: {TIE_RULE}.
 * Cell = ix * {nv} + iv, ix = the number of x edges at or below x (likewise iv); the edges are the
 * learner's float32 ones, so a float argument lands exactly where the learner's grid put it.
 * Compile without -ffast-math (it would drop the NaN test).
 */

#define {p.upper()}_NX {nx}
#define {p.upper()}_NV {nv}
#define {p.upper()}_COAST {COAST}

int {p}_cell(float x, float v);
int {p}_action(float x, float v);

static const float {p}_edges_x[{p.upper()}_NX - 1] = {{
{_c_rows([_c_float(e) for e in edges_x], 1)}
}};

static const float {p}_edges_v[{p.upper()}_NV - 1] = {{
{_c_rows([_c_float(e) for e in edges_v], 1)}
}};

/* {p}_actions[ix * {p.upper()}_NV + iv]: row ix (x), column iv (v). */
static const unsigned char {p}_actions[{p.upper()}_NX * {p.upper()}_NV] = {{
{_c_rows(actions, nv)}
}};

/* The number of edges at or below value: edges are ascending, so stop at the first above it. */
static int {p}_index(float value, const float *edges, int n_edges)
{{
    int i = 0;
    while (i < n_edges && value >= edges[i]) {{
        ++i;
    }}
    return i;
}}

/* The cell of (x, v), or -1 if either is NaN (NaN compares false with everything). */
int {p}_cell(float x, float v)
{{
    if (x != x || v != v) {{
        return -1;
    }}
    return {p}_index(x, {p}_edges_x, {p.upper()}_NX - 1) * {p.upper()}_NV + {p}_index(v, {p}_edges_v, {p.upper()}_NV - 1);
}}

int {p}_action(float x, float v)
{{
    int cell = {p}_cell(x, v);
    return cell < 0 ? {p.upper()}_COAST : (int){p}_actions[cell];
}}
"""


# --- writing ---------------------------------------------------------------------------------
def check_out(out: str | os.PathLike, run_dir: str | os.PathLike | None = None, *, force: bool = False) -> Path:
    """``out`` may be written: not an existing file unless ``force``, never one of the run
    folder's own files (nor its lock), never a folder or a symbolic link."""
    out = Path(out)
    if run_dir is not None and out.parent.resolve() == Path(run_dir).resolve() and out.name in (*runs.RUN_FILES, runs.LOCK_FILE):
        raise ExportError(f"{out} is one of the run's own files; write the export somewhere else")
    if run_dir is not None and os.path.lexists(out) and Path(run_dir).resolve() in out.resolve().parents:
        raise ExportError(f"{out} is a file of the run folder {run_dir}; write the export somewhere else")
    if os.path.lexists(out) and not out.is_dir() and not force:
        raise ExportError(f"{out} exists; pass --force to overwrite it")
    return check_writable(out)


def export_run(run_dir: str | os.PathLike, out: str | os.PathLike, fmt: str, *, force: bool = False, onboard: bool = False,
               detector=None) -> GreedyTable:
    """Write the run's greedy table to ``out`` as C (``fmt="c"``; with ``onboard`` the rover's
    estimator too, ``onboard_c_source``) or JSON; the table."""
    if fmt not in FORMATS:
        raise ExportError(f"unknown format {fmt!r}; choose one of: {', '.join(FORMATS)}")
    if onboard and fmt != "c":
        raise ExportError("--onboard adds the estimator to the C file: give --format c")
    path = check_out(out, run_dir, force=force)
    table = from_run(run_dir)
    if onboard:
        text = onboard_c_source(table, rover_estimator(TrainConfig.from_json(table.config)), detector)
    else:
        text = table.c_source() if fmt == "c" else table.to_json()
    write_text_atomic(path, text)
    return table


def evaluate_exported(path: str | os.PathLike, starts: int = 100, seed: int = 0, sensors: str | None = None) -> dict[str, Any]:
    """``evaluation.evaluate_policy`` of an exported JSON, on the env and step cap of its run's
    config (for ``evaluate FILE``): the exported rule, ties and all, as the robot would run it;
    with ``sensors``, on the onboard estimate (``evaluation.sensed``)."""
    from selfrescue_mj.training.evaluation import evaluate_policy, sensed

    table = load(path)
    config = sensed(TrainConfig.from_json(table.config), sensors)
    report = evaluate_policy(config, ExportedPolicy(table), starts=starts, seed=seed, reference=True)
    return {"run_dir": str(path), "episodes_trained": int(table.source.get("episodes_done", 0)), "sensing": config.sensing, **report}


# --- the onboard controller in C: sensor readings to throttle ---------------------------------
def _c_doubles(values) -> str:
    """Doubles as exact C99 hexadecimal literals, four a line."""
    return _c_rows([float(v).hex() for v in values], 4)


def onboard_c_source(table: GreedyTable, estimator, detector=None) -> str:
    """The C99 file of ``c_source`` plus the onboard estimator of ``envs.sensing`` (its Track's
    samples as tables, its gains and gates, its motion model), the same arithmetic in double:
    ``selfrescue_onboard_action`` takes a decision's readings and returns the action, as
    ``sensing.Onboard`` with an ExportedPolicy does; with ``detector`` (DetectorSettings) the stuck
    detector too (``detector_c_source``). Needs <math.h> (sin, cos, tan, sqrt, fabs)."""
    from selfrescue_mj.core import terrain
    from selfrescue_mj.envs import sensing

    track, drive = estimator.track, estimator.drive
    xc, arc, chassis = track.tables()
    p = C_PREFIX
    constants = {
        "SCALE": track.scale, "DEPTH": track.depth, "RADIUS": track.radius, "DT": estimator.dt, "THRUST": drive.thrust,
        "GRAVITY": drive.gravity, "WALL_STOP": drive.wall_stop, "X_CREST": terrain.X_CREST, "POSITION_GAIN": estimator.position_gain,
        "SPEED_GAIN": estimator.speed_gain, "FIX_GATE": estimator.fix_gate, "SLIP_GATE": estimator.slip_gate,
        "AXLES_AGREE": sensing.AXLES_AGREE, "SPIN_GATE": sensing.SPIN_GATE, "VELOCITY_FIX_GAIN": sensing.VELOCITY_FIX_GAIN,
        "FIX_MIN_SENSITIVITY": sensing.FIX_MIN_SENSITIVITY,
    }
    defines = "\n".join(f"#define SR_{name} ({float(value).hex()}) /* {value!r} */" for name, value in constants.items())
    head = c_source(table).replace(" * Compile without -ffast-math", " * With the onboard estimator (below): link with -lm.\n * Compile without -ffast-math")
    return head.replace("#define SELFRESCUE_NX", "#include <math.h>\n\n#define SELFRESCUE_NX", 1) + f"""
/* ---- The onboard estimator (selfrescue_mj/envs/sensing.py, complementary filter): readings to (x, v). ----
 * S = {track.scale:g} m per paper unit, depth_scale {track.depth:g}, dt = {estimator.dt * 1000:.3f} ms. Every number is the
 * Python estimator's own, so the two agree to rounding. Tables: {len(xc)} samples of the terrain offset by the wheel
 * radius: contact x (paper units), rolled arc length (m) and chassis x (paper units), {3 * 8 * len(xc)} bytes. */

{defines}
#define SR_SLIP_PATIENCE {sensing.SLIP_PATIENCE}
#define SR_TRACK_N {len(xc)}

typedef struct {{
    double pitch;          /* rad, nose up (the IMU's attitude) */
    double pitch_rate;     /* rad/s, nose up (gyro; the estimate does not use it) */
    double accel;          /* m/s^2 along the chassis (accelerometer; not used either) */
    double axle_angle[2];  /* rad, front and rear encoders, relative to the chassis */
}} {p}_reading;

typedef struct {{
    double contact, arc, speed, wall_arc;
    {p}_reading last;
    int slipped, slipping;
}} {p}_estimator;  /* all the estimator's state: the caller owns it */

void {p}_estimator_reset({p}_estimator *e, double x0, double v0, const {p}_reading *r);
void {p}_estimator_update({p}_estimator *e, const {p}_reading *r, int throttle);
void {p}_estimator_state(const {p}_estimator *e, double *x, double *v);
int {p}_onboard_action({p}_estimator *e, const {p}_reading *r, int previous_action);

static const double sr_track_xc[SR_TRACK_N] = {{
{_c_doubles(xc)}
}};
static const double sr_track_arc[SR_TRACK_N] = {{
{_c_doubles(arc)}
}};
static const double sr_track_chassis[SR_TRACK_N] = {{
{_c_doubles(chassis)}
}};

/* numpy.interp on ascending samples: the end values outside them. */
static double sr_interp(double x, const double *xp, const double *fp)
{{
    int lo = 0, hi = SR_TRACK_N - 1;
    if (x <= xp[0]) {{
        return fp[0];
    }}
    if (x >= xp[SR_TRACK_N - 1]) {{
        return fp[SR_TRACK_N - 1];
    }}
    while (hi - lo > 1) {{
        int mid = (lo + hi) / 2;
        if (xp[mid] <= x) {{
            lo = mid;
        }} else {{
            hi = mid;
        }}
    }}
    return (fp[lo + 1] - fp[lo]) / (xp[lo + 1] - xp[lo]) * (x - xp[lo]) + fp[lo];
}}

static double sr_grade(double xc) {{ return xc < SR_X_CREST ? SR_DEPTH * cos(3.0 * xc) : 0.0; }}
static double sr_grade_change(double xc) {{ return xc < SR_X_CREST ? SR_DEPTH * (-3.0 * sin(3.0 * xc)) : 0.0; }}

void {p}_estimator_reset({p}_estimator *e, double x0, double v0, const {p}_reading *r)
{{
    double g;
    e->contact = sr_interp(x0, sr_track_chassis, sr_track_xc);
    e->arc = sr_interp(e->contact, sr_track_xc, sr_track_arc);
    g = sr_grade(e->contact);
    e->speed = v0 * SR_SCALE / SR_DT * sqrt(1.0 + g * g);
    e->last = *r;
    e->wall_arc = sr_interp(sr_interp(SR_WALL_STOP, sr_track_chassis, sr_track_xc), sr_track_xc, sr_track_arc);
    e->slipping = 0;
    e->slipped = 0;
}}

void {p}_estimator_update({p}_estimator *e, const {p}_reading *r, int throttle)
{{
    double u = (double)throttle, pitch = (r->pitch + e->last.pitch) / 2.0;
    double along = u * SR_THRUST - SR_GRAVITY * sin(pitch);
    double predicted = e->speed + along * SR_DT, turned = r->pitch - e->last.pitch;
    double front = SR_RADIUS * ((r->axle_angle[0] - e->last.axle_angle[0]) - turned) / SR_DT + along * SR_DT / 2.0;
    double rear = SR_RADIUS * ((r->axle_angle[1] - e->last.axle_angle[1]) - turned) / SR_DT + along * SR_DT / 2.0;
    double low = front < rear ? front : rear, high = front < rear ? rear : front;
    double measured = throttle > 0 ? low : throttle < 0 ? high : (front + rear) / 2.0;
    double ahead = (measured - predicted) * (throttle > 0 ? 1.0 : throttle < 0 ? -1.0 : 0.0);
    double speed, contact, sensitivity;
    e->slipping = ahead > (high - low <= SR_AXLES_AGREE ? SR_SPIN_GATE : SR_SLIP_GATE);
    e->slipped = e->slipping ? e->slipped + 1 : 0;
    if (e->slipped > SR_SLIP_PATIENCE) {{ /* the model has lost the rover: believe the encoders */
        e->slipping = 0;
        e->slipped = 0;
        predicted = measured;
    }}
    speed = e->slipping ? predicted : predicted + SR_SPEED_GAIN * (measured - predicted);
    e->arc += (e->speed + speed) / 2.0 * SR_DT;
    e->speed = speed;
    e->last = *r;
    if (e->arc <= e->wall_arc) {{ /* the end wall stops the rover */
        e->arc = e->wall_arc;
        e->speed = e->speed > 0.0 ? e->speed : 0.0;
    }}
    contact = sr_interp(e->arc, sr_track_arc, sr_track_xc);
    sensitivity = sr_grade_change(contact);
    if (fabs(sensitivity) >= SR_FIX_MIN_SENSITIVITY && !e->slipping) {{ /* the pitch against the profile */
        double innovation = (tan(r->pitch) - sr_grade(contact)) / sensitivity;
        if (fabs(innovation) <= SR_FIX_GATE) {{
            double g = sr_grade(contact);
            innovation *= SR_SCALE * sqrt(1.0 + g * g);
            e->arc += SR_POSITION_GAIN * innovation;
            e->speed += SR_VELOCITY_FIX_GAIN * innovation / SR_DT;
            contact = sr_interp(e->arc, sr_track_arc, sr_track_xc);
        }}
    }}
    e->contact = contact;
}}

void {p}_estimator_state(const {p}_estimator *e, double *x, double *v)
{{
    double g = sr_grade(e->contact);
    *x = sr_interp(e->contact, sr_track_xc, sr_track_chassis);
    *v = e->speed * (1.0 / sqrt(1.0 + g * g)) * SR_DT / SR_SCALE;
}}

/* One decision: update with this decision's readings (taken after the previous action ran), then the
 * table's action for the estimate. Call {p}_estimator_reset first, at the known start, at rest. */
int {p}_onboard_action({p}_estimator *e, const {p}_reading *r, int previous_action)
{{
    double x, v;
    {p}_estimator_update(e, r, previous_action - 1);
    {p}_estimator_state(e, &x, &v);
    return {p}_action((float)x, (float)v);
}}
""" + ("" if detector is None else detector_c_source(detector, estimator.dt))


DETECTOR_CAPACITY = 128
"""Samples the C detector keeps of each signal: its swing window at the decision rate is about 80."""


def detector_c_source(settings, dt: float) -> str:
    """The stuck detector of ``experiments.stuck.StuckDetector`` in C (``settings`` its
    DetectorSettings: radius, allowance, swing_window, reversals, min_rate), ring buffers of
    DETECTOR_CAPACITY in place of its deques: the same verdicts when called once a decision."""
    p = C_PREFIX
    window = settings.swing_window
    if window / dt + 2 > DETECTOR_CAPACITY:
        raise ExportError(f"a swing window of {window} s holds more decisions than the C detector's {DETECTOR_CAPACITY}")
    numbers = {"RADIUS": settings.radius, "ALLOWANCE": settings.allowance, "WINDOW": window, "MIN_RATE": settings.min_rate}
    defines = "\n".join(f"#define SR_DET_{name} ({float(value).hex()}) /* {value!r} */" for name, value in numbers.items())
    return f"""
/* ---- The stuck detector (selfrescue_mj/experiments/stuck.py, StuckDetector): no progress under throttle
 * (not SR_DET_RADIUS paper units from where it was SR_DET_ALLOWANCE s ago) -> 1, or the pitch oscillating in
 * place (SR_DET_REVERSALS reversals of a pitch rate beyond SR_DET_MIN_RATE rad/s within SR_DET_WINDOW s,
 * within twice the radius) -> 2; else 0. Call once a decision; coasting resets it. ---- */

{defines}
#define SR_DET_REVERSALS {int(settings.reversals)}
#define SR_DET_CAPACITY {DETECTOR_CAPACITY}

typedef struct {{
    double time[SR_DET_CAPACITY], value[SR_DET_CAPACITY];
    int head, count;
}} {p}_window;  /* the samples of the last SR_DET_WINDOW s, oldest at head */

typedef struct {{
    double base_time, base_x, since;
    int has_base, has_since;
    {p}_window rates, xs;
}} {p}_detector;  /* all the detector's state: the caller owns it */

void {p}_detector_reset({p}_detector *d);
int {p}_detector_update({p}_detector *d, double time, double x, double pitch_rate, int throttled);

void {p}_detector_reset({p}_detector *d)
{{
    d->has_base = 0;
    d->has_since = 0;
    d->rates.head = d->rates.count = 0;
    d->xs.head = d->xs.count = 0;
}}

static void sr_push({p}_window *w, double time, double value)
{{
    if (w->count == SR_DET_CAPACITY) {{ /* called faster than once a decision: the oldest goes */
        w->head = (w->head + 1) % SR_DET_CAPACITY;
        --w->count;
    }}
    w->time[(w->head + w->count) % SR_DET_CAPACITY] = time;
    w->value[(w->head + w->count) % SR_DET_CAPACITY] = value;
    ++w->count;
}}

static void sr_expire({p}_window *w, double since)
{{
    while (w->count > 0 && w->time[w->head] < since) {{
        w->head = (w->head + 1) % SR_DET_CAPACITY;
        --w->count;
    }}
}}

int {p}_detector_update({p}_detector *d, double time, double x, double pitch_rate, int throttled)
{{
    int i, reversals = 0;
    double low, high;
    if (!throttled) {{
        {p}_detector_reset(d);
        return 0;
    }}
    if (!d->has_base || fabs(x - d->base_x) > SR_DET_RADIUS) {{
        d->base_time = time;
        d->base_x = x;
        d->has_base = 1;
    }}
    sr_push(&d->xs, time, x);
    if (fabs(pitch_rate) >= SR_DET_MIN_RATE) {{
        sr_push(&d->rates, time, pitch_rate);
    }}
    sr_expire(&d->rates, time - SR_DET_WINDOW);
    sr_expire(&d->xs, time - SR_DET_WINDOW);
    for (i = 1; i < d->rates.count; ++i) {{
        double a = d->rates.value[(d->rates.head + i - 1) % SR_DET_CAPACITY];
        double b = d->rates.value[(d->rates.head + i) % SR_DET_CAPACITY];
        reversals += (a < 0.0) != (b < 0.0);
    }}
    low = high = d->xs.value[d->xs.head];
    for (i = 1; i < d->xs.count; ++i) {{
        double value = d->xs.value[(d->xs.head + i) % SR_DET_CAPACITY];
        low = value < low ? value : low;
        high = value > high ? value : high;
    }}
    if (!d->has_since) {{
        d->since = time;
        d->has_since = 1;
    }}
    if (reversals >= SR_DET_REVERSALS && high - low <= 2.0 * SR_DET_RADIUS && time - d->since >= SR_DET_WINDOW) {{
        return 2;
    }}
    return time - d->base_time > SR_DET_ALLOWANCE ? 1 : 0;
}}
"""


def rover_estimator(config: TrainConfig):
    """The onboard Estimator the rover of ``config`` would run (its S and pit depth)."""
    from selfrescue_mj.envs.sensing import Onboard

    if "PitEscape" not in config.env_id:
        raise ExportError(f"--onboard is the rover's estimator; {config.env_id} has no sensors")
    onboard = Onboard(config.make_env())
    try:
        onboard.reset()
        return onboard.estimator
    finally:
        onboard.close()
