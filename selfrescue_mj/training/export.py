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


def export_run(run_dir: str | os.PathLike, out: str | os.PathLike, fmt: str, *, force: bool = False) -> GreedyTable:
    """Write the run's greedy table to ``out`` as C (``fmt="c"``) or JSON; the table."""
    if fmt not in FORMATS:
        raise ExportError(f"unknown format {fmt!r}; choose one of: {', '.join(FORMATS)}")
    path = check_out(out, run_dir, force=force)
    table = from_run(run_dir)
    write_text_atomic(path, table.c_source() if fmt == "c" else table.to_json())
    return table


def evaluate_exported(path: str | os.PathLike, starts: int = 100, seed: int = 0) -> dict[str, Any]:
    """``evaluation.evaluate_policy`` of an exported JSON, on the env and step cap of its run's
    config (for ``evaluate FILE``): the exported rule, ties and all, as the robot would run it."""
    from selfrescue_mj.training.evaluation import evaluate_policy

    table = load(path)
    config = TrainConfig.from_json(table.config)
    report = evaluate_policy(config, ExportedPolicy(table), starts=starts, seed=seed, reference=True)
    return {"run_dir": str(path), "episodes_trained": int(table.source.get("episodes_done", 0)), **report}
