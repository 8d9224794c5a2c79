"""The exported greedy policy: the C99 file compiles cleanly, agrees with the JSON export and the grid cell for cell, and drives both envs as the run's own greedy policy does."""

from __future__ import annotations

import ctypes
import json
import shutil
import subprocess

import numpy as np
import pytest
from conftest import PAPER, ROVER, assert_one_line_error

from selfrescue_mj.core.grid import PaperGrid
from selfrescue_mj.core.terrain import X_BOTTOM
from selfrescue_mj.learners.rollout import run_episode
from selfrescue_mj.training import export
from selfrescue_mj.training import run_folder as runs
from selfrescue_mj.training.config import TrainConfig
from selfrescue_mj.training.run import train

GCC = ("gcc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-shared", "-fPIC")
RANDOM_STATES = 100_000
TRIALS = {PAPER: 200, ROVER: 200}
"""Trials of the tiny runs: both greedy policies escape from the bottom after these (seed 0)."""
pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc is not installed")


@pytest.fixture(scope="module")
def export_of(tmp_path_factory):
    """``export_of(env_id)``: a trained run of the env, its C and JSON exports, and the compiled C
    as a ctypes library, built once per env for the module."""
    built = {}

    def make(env_id: str) -> dict:
        if env_id not in built:
            folder = tmp_path_factory.mktemp("export")
            run_dir = folder / "run"
            train(TrainConfig(env_id=env_id, episodes=TRIALS[env_id], seed=0), run_dir, progress=False)
            export.export_run(run_dir, folder / "policy.c", "c")
            export.export_run(run_dir, folder / "policy.json", "json")
            subprocess.run([*GCC, "-o", str(folder / "policy.so"), str(folder / "policy.c")], check=True, capture_output=True)
            lib = ctypes.CDLL(str(folder / "policy.so"))
            for name in ("selfrescue_action", "selfrescue_cell"):
                getattr(lib, name).argtypes, getattr(lib, name).restype = (ctypes.c_float, ctypes.c_float), ctypes.c_int
            built[env_id] = {"run_dir": run_dir, "folder": folder, "lib": lib, "table": export.load(folder / "policy.json")}
        return built[env_id]

    return make


@pytest.fixture(scope="module", params=[PAPER, pytest.param(ROVER, marks=pytest.mark.slow)], ids=["paper", "rover"])
def exported(request, export_of):
    """The export of each env, for the checks that depend on the env and its table."""
    return export_of(request.param)


@pytest.fixture(scope="module")
def paper_exported(export_of):
    """The paper model's export (the same as ``exported``'s), for the checks that do not depend on the env."""
    return export_of(PAPER)


def hard_states(grid: PaperGrid, rng: np.random.Generator) -> list[tuple[float, float]]:
    """States on every edge and one float32 and one float64 step either side of it, outside the
    box, infinite and NaN, each paired with a random other coordinate."""
    def around(edges):
        out = []
        for e in np.concatenate([edges, grid.bounds(0)[[0, -1]] if edges is grid.edges[0] else grid.bounds(1)[[0, -1]]]):
            e32 = np.float32(e)
            out += [float(e32), float(np.nextafter(e32, np.float32(np.inf))), float(np.nextafter(e32, np.float32(-np.inf))),
                    float(np.nextafter(float(e32), np.inf)), float(np.nextafter(float(e32), -np.inf))]
        return [*out, np.inf, -np.inf, 1e39, -1e39, 0.0, -0.0, 5.0, -5.0]

    xs, vs = around(grid.edges[0]), around(grid.edges[1])
    states = [(x, float(rng.uniform(-0.1, 0.1))) for x in xs] + [(float(rng.uniform(-1.5, 0.8)), v) for v in vs]
    states += [(x, v) for x in xs[::7] for v in vs[::7]]
    return [*states, (np.nan, 0.0), (0.0, np.nan), (np.nan, np.nan)]


@pytest.mark.slow
def test_the_c_file_returns_the_json_exports_action_and_the_grids_cell_on_random_and_edge_states(exported):
    lib, table = exported["lib"], exported["table"]
    grid = PaperGrid(table.bins)
    rng = np.random.default_rng(0)
    for x, v in hard_states(grid, rng):
        assert lib.selfrescue_action(x, v) == table.action(x, v), (x, v)
        cell = lib.selfrescue_cell(x, v)
        assert cell == table.cell(x, v), (x, v)
        if not (np.isnan(x) or np.isnan(v)):
            assert cell == grid.cell(x, v), (x, v)  # the C places a state exactly as the learner's grid
    assert lib.selfrescue_action(np.nan, 0.0) == export.COAST
    xs, vs = rng.uniform(-1.6, 0.9, RANDOM_STATES), rng.uniform(-0.12, 0.12, RANDOM_STATES)
    c = np.array([lib.selfrescue_action(x, v) for x, v in zip(xs.tolist(), vs.tolist(), strict=True)])
    # The JSON side vectorised: float32 values counted against the float32 edges.
    edges_x, edges_v = (np.array(e, dtype=np.float32) for e in table.edges)
    cells = np.searchsorted(edges_x, xs.astype(np.float32), side="right") * table.bins[1] + np.searchsorted(
        edges_v, vs.astype(np.float32), side="right")
    np.testing.assert_array_equal(c, np.array(table.actions)[cells])
    some = range(0, RANDOM_STATES, 97)
    assert [grid.cell(float(xs[i]), float(vs[i])) for i in some] == cells[list(some)].tolist()
    assert [table.action(float(xs[i]), float(vs[i])) for i in some] == c[list(some)].tolist()


def test_ties_go_to_coast_then_the_lowest_index():
    q = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 1.0], [0.0, 2.0, 2.0], [3.0, 1.0, 2.0], [-1.0, -2.0, -1.0], [0.0, 0.0, 1.0]])
    assert export.greedy_actions(q).tolist() == [1, 0, 1, 0, 0, 2]


class RulePolicy:
    """The run's learner greedy with ties resolved by the export's rule, written out again here
    (coast if it is among the best, else the lowest index) rather than taken from the export."""

    def __init__(self, learner):
        self.learner, self.ties = learner, 0

    def greedy(self, state):
        row = self.learner.values(state)
        best = [a for a, value in enumerate(row) if value == max(row)]
        self.ties += len(best) > 1
        return self.learner.greedy(state) if len(best) == 1 else (1 if 1 in best else best[0])


@pytest.mark.slow
def test_the_c_function_drives_each_env_out_in_the_decisions_of_the_runs_greedy_policy(exported):
    config = runs.load_config(exported["run_dir"])
    learner, _ = runs.load_table(exported["run_dir"], config)
    lib = exported["lib"]

    class CPolicy:
        def observe(self, x, v):
            return (x, v)

        def greedy(self, state):
            return lib.selfrescue_action(*state)

    env, grid = config.make_env(), config.grid()
    try:
        for x0 in (X_BOTTOM, -0.6, -0.45):
            options = {"x": x0, "v": 0.0}
            rule = RulePolicy(learner)
            python = run_episode(env, grid, rule, max_steps=config.max_steps, learn=False, options=options)
            c = run_episode(env, grid, CPolicy(), max_steps=config.max_steps, learn=False, options=options)
            table = run_episode(env, grid, export.ExportedPolicy(exported["table"]), max_steps=config.max_steps, learn=False,
                                options=options)
            assert (c.steps, c.escaped) == (python.steps, python.escaped) == (table.steps, table.escaped), x0
            if rule.ties == 0:  # no tie on the way: the learner's own greedy (random ties) takes the same path
                own = run_episode(env, grid, learner, max_steps=config.max_steps, learn=False, options=options)
                assert (own.steps, own.escaped) == (c.steps, c.escaped), x0
            if x0 == X_BOTTOM:
                assert c.escaped
    finally:
        env.close()


@pytest.mark.slow
def test_the_json_export_says_its_rule_its_grid_and_its_run(exported):
    data = json.loads((exported["folder"] / "policy.json").read_text())
    assert data["format"] == export.FORMAT and data["tie_rule"] == export.TIE_RULE and data["bins"] == [20, 20]
    assert len(data["actions"]) == 400 and len(data["edges_x"]) == len(data["edges_v"]) == 19
    assert data["config"] == runs.load_config(exported["run_dir"]).to_json()
    assert exported["table"].table_bytes() == 400 + 4 * 38
    with pytest.raises(export.ExportError, match="edges are not those"):
        export.GreedyTable.from_json(json.dumps({**data, "edges_x": [0.0] * 19}))


@pytest.mark.slow
def test_export_refuses_to_overwrite_and_never_writes_a_run_file(script, paper_exported, tmp_path):
    run_dir = paper_exported["run_dir"]
    out = tmp_path / "p.c"
    script("export.py", run_dir, "--out", out)
    assert "552 bytes of table" in script("export.py", run_dir, "--out", out, "--force").stdout
    assert_one_line_error(script("export.py", run_dir, "--out", out, check=False), "pass --force")
    before = (run_dir / runs.CONFIG_FILE).read_bytes()
    for name in (runs.CONFIG_FILE, runs.TABLE_FILE):
        assert_one_line_error(script("export.py", run_dir, "--out", run_dir / name, "--force", check=False), "run's own files")
    assert (run_dir / runs.CONFIG_FILE).read_bytes() == before
    assert_one_line_error(script("export.py", tmp_path / "nothing", "--out", tmp_path / "q.c", check=False), "does not exist")
    assert_one_line_error(script("export.py", run_dir, "--format", "json", "--out", tmp_path, check=False), "is a folder")


class Reading(ctypes.Structure):
    _fields_ = [("pitch", ctypes.c_double), ("pitch_rate", ctypes.c_double), ("accel", ctypes.c_double),
                ("axle_angle", ctypes.c_double * 2)]


class Estimator(ctypes.Structure):
    _fields_ = [("contact", ctypes.c_double), ("arc", ctypes.c_double), ("speed", ctypes.c_double), ("wall_arc", ctypes.c_double),
                ("last", Reading), ("slipped", ctypes.c_int), ("slipping", ctypes.c_int)]


def c_reading(r):
    return Reading(r.pitch, r.pitch_rate, r.accel, (ctypes.c_double * 2)(*r.axle_angles))


@pytest.mark.slow
def test_the_onboard_c_controller_turns_readings_into_the_python_estimators_state_and_action(paper_exported, rover_env):
    from selfrescue_mj.envs import sensing

    table = paper_exported["table"]
    onboard = sensing.Onboard(rover_env, sensing.SensorOptions(), np.random.default_rng(0))
    onboard.reset(options={"x": -0.6, "v": 0.0})
    source = export.onboard_c_source(table, onboard.estimator)
    folder = paper_exported["folder"]
    (folder / "onboard.c").write_text(source)
    subprocess.run([*GCC, "-o", str(folder / "onboard.so"), str(folder / "onboard.c"), "-lm"], check=True, capture_output=True)
    lib = ctypes.CDLL(str(folder / "onboard.so"))
    lib.selfrescue_onboard_action.argtypes = (ctypes.POINTER(Estimator), ctypes.POINTER(Reading), ctypes.c_int)
    lib.selfrescue_onboard_action.restype = ctypes.c_int
    lib.selfrescue_estimator_reset.argtypes = (ctypes.POINTER(Estimator), ctypes.c_double, ctypes.c_double, ctypes.POINTER(Reading))
    lib.selfrescue_estimator_state.argtypes = (ctypes.POINTER(Estimator), ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_double))
    policy, rng = export.ExportedPolicy(table), np.random.default_rng(1)
    worst = 0.0
    for start in (-0.6, X_BOTTOM, -0.9):
        onboard.reset(options={"x": start, "v": 0.0})
        state = Estimator()
        lib.selfrescue_estimator_reset(ctypes.byref(state), *onboard.paper_state(), ctypes.byref(c_reading(onboard.last_reading)))
        action = 1
        for _ in range(300):
            wanted = policy.greedy(onboard.sensed_state())
            action = wanted if rng.random() < 0.8 else int(rng.integers(3))  # some random throttle: states off the policy's path
            onboard.advance(action)
            c_action = lib.selfrescue_onboard_action(ctypes.byref(state), ctypes.byref(c_reading(onboard.last_reading)), action)
            x, v = ctypes.c_double(), ctypes.c_double()
            lib.selfrescue_estimator_state(ctypes.byref(state), ctypes.byref(x), ctypes.byref(v))
            python = onboard.sensed_state()
            worst = max(worst, abs(x.value - python[0]), abs(v.value - python[1]))
            assert c_action == policy.greedy(python)
            if onboard.failure() or onboard.paper_state()[0] >= 0.5:
                break
    assert worst < 1e-12, worst


def test_an_exported_json_evaluates_as_the_robot_would_run_it(paper_exported):
    config = runs.load_config(paper_exported["run_dir"])
    report = export.evaluate_exported(paper_exported["folder"] / "policy.json", starts=5)
    env, grid = config.make_env(), config.grid()
    try:
        bottom = run_episode(env, grid, export.ExportedPolicy(paper_exported["table"]), max_steps=config.max_steps, learn=False,
                             options={"x": X_BOTTOM, "v": 0.0})
    finally:
        env.close()
    assert (report["bottom_steps"], report["bottom_escaped"]) == (bottom.steps, bottom.escaped)
    assert report["episodes_trained"] == TRIALS[PAPER] and len(report["episodes"]) == 5
