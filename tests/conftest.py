"""Shared test helpers: the project's commands run as a user runs them, .rrd files read back, processes watched, one env per module.

Markers (pyproject.toml): ``slow`` for tests of more than a few seconds, ``subprocess`` for tests
that run a command in a process of its own, ``browser`` for headless Chromium. ``pytest -m "not
slow"`` is the fast subset.
"""

from __future__ import annotations

import functools
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest

import selfrescue_mj  # noqa: F401  (registers the envs)
from selfrescue_mj.envs import PAPER_ENV_ID, ROVER_ENV_ID

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = ROOT / "scripts"
PAPER, ROVER = PAPER_ENV_ID, ROVER_ENV_ID
SERVE_URL = re.compile(r"serving the replay at (http://127\.0\.0\.1:(\d+)/\S+) \(server pid (\d+)")
"""What ``replay --serve`` prints once the viewer listens: the URL, its web port and the server's pid."""


def pytest_configure(config):
    """A numba cache of the session's own (the commands run in it inherit it): tests never read
    code another checkout compiled, nor leave theirs in the user's cache."""
    if "NUMBA_CACHE_DIR" not in os.environ:
        path = tempfile.mkdtemp(prefix="selfrescue-numba-")
        os.environ["NUMBA_CACHE_DIR"] = path
        config.add_cleanup(lambda: shutil.rmtree(path, ignore_errors=True))


LONGEST = (
    "test_reproduce.py::test_reproduce_quick_writes_every_figure_and_table_and_resumes",
    "test_replay_browser.py::test_served_viewer_in_headless_chromium_holds_the_replayed_recording",
    "test_deep_learners.py::test_the_comparison_command_puts_every_learner_in_one_table",
    "test_near_optimal.py::test_near_optimal_quick_writes_the_page_its_table_and_figure",
    "test_pages_from_data.py::test_the_committed_pages_figures_and_readme_table_regenerate_from_the_committed_data_byte_for_byte",
    "test_stuck_detector.py::test_the_mission_is_filmed_from_the_installed_command_on_a_machine_without_a_display",
    "test_train_script.py::test_sigkilled_run_resumes_to_the_same_table_as_an_uninterrupted_one",
    "test_deep_learners.py::test_a_deep_learner_trains_on_the_paper_model_and_its_saved_network_acts_the_same",
    "test_compiled_learner.py::test_trials_to_escape_and_greedy_escapes_agree_in_distribution_over_seeds",
)
"""The suite's longest tests (at its last timing), longest first: see pytest_collection_modifyitems."""


def pytest_collection_modifyitems(config, items):
    """The slow tests before the fast ones, LONGEST at the very front, each group in its collected
    order: with the suite spread over processes (pytest-xdist), a long test that began last would
    run alone at the end while the other workers wait."""
    rank = {name: i for i, name in enumerate(LONGEST)}

    def key(item):
        name = item.nodeid.split("[")[0].removeprefix("tests/")
        return rank.get(name, len(rank)), item.get_closest_marker("slow") is None

    items.sort(key=key)


# --- commands --------------------------------------------------------------------------------------
def script_command(name: str, *args) -> list[str]:
    """The command line of ``scripts/<name>`` with this interpreter."""
    return [sys.executable, str(SCRIPTS / name), *map(str, args)]


def run_script(name: str, *args, timeout: float = 300, check: bool = True, **kwargs) -> subprocess.CompletedProcess:
    """Run ``scripts/<name>`` with this interpreter from the repository root."""
    proc = subprocess.run(
        script_command(name, *args),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
        env={**os.environ, "PYTHONUNBUFFERED": "1", **kwargs.pop("env", {})},
        **kwargs,
    )
    if check and proc.returncode != 0:
        raise AssertionError(f"{name} {args} exited {proc.returncode}:\n{proc.stdout}\n{proc.stderr}")
    return proc


def start_script(name: str, *args, **kwargs) -> subprocess.Popen:
    """``scripts/<name>`` started in the background, from the repository root."""
    return subprocess.Popen(script_command(name, *args), cwd=ROOT, env={**os.environ, "PYTHONUNBUFFERED": "1"}, **kwargs)


@pytest.fixture
def script():
    return run_script


def assert_one_line_error(proc: subprocess.CompletedProcess, message: str) -> None:
    """A user's mistake: status 2, one line on stderr naming it, no traceback."""
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and "Traceback" not in proc.stderr, proc.stderr


# --- processes -------------------------------------------------------------------------------------
def child_pids(pid: int) -> list[int]:
    """The process ids of ``pid``'s children, from /proc."""
    out = []
    for task in os.listdir(f"/proc/{pid}/task"):
        with open(f"/proc/{pid}/task/{task}/children") as f:
            out += [int(c) for c in f.read().split()]
    return out


def _socket_inodes(pid: int) -> set[str]:
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    return inodes


def listening(pids: list[int]) -> list[tuple[str, str, int]]:
    """(table, address, port) of every listening TCP socket the processes hold, from /proc/net/tcp{,6}."""
    inodes = set().union(*(_socket_inodes(p) for p in pids))
    found = []
    for table in ("tcp", "tcp6"):
        with open(f"/proc/net/{table}") as f:
            for line in f.readlines()[1:]:
                fields = line.split()
                local, state, inode = fields[1], fields[3], fields[9]
                if state != "0A" or inode not in inodes:  # 0A: LISTEN
                    continue
                address, port = local.split(":")
                if table == "tcp":
                    address = ".".join(str(int(address[i:i + 2], 16)) for i in (6, 4, 2, 0))
                found.append((table, address, int(port, 16)))
    return found


def descendants(pid: int) -> list[int]:
    """Every process below ``pid``, children first."""
    out, frontier = [], [pid]
    while frontier:
        children = [c for p in frontier if alive(p) for c in child_pids(p)]
        out += children
        frontier = children
    return out


def alive(pid: int) -> bool:
    """Whether ``pid`` is a running process (a zombie counts as gone)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def gone_within(pid: int, timeout: float) -> bool:
    """Wait up to ``timeout`` seconds for ``pid`` to end."""
    deadline = time.monotonic() + timeout
    while alive(pid):
        if time.monotonic() > deadline:
            return False
        time.sleep(0.05)
    return True


# --- .rrd files ------------------------------------------------------------------------------------
def entity_rows(path, *, blueprint: bool = False) -> dict[str, int]:
    """Rows per entity path (without the leading slash) in the recording (or its blueprint)."""
    from rerun.chunk import RrdReader

    reader = RrdReader(path)
    store = reader.blueprints()[0] if blueprint else None
    rows: dict[str, int] = defaultdict(int)
    for chunk in reader.stream(store=store):
        rows[chunk.entity_path.lstrip("/")] += chunk.num_rows
    return dict(rows)


def static_column(path, entity: str, component: str) -> list:
    """The values of one static component of ``entity`` (one list per logged row)."""
    from rerun.chunk import RrdReader

    values = []
    for chunk in RrdReader(path).stream():
        if chunk.entity_path.lstrip("/") == entity and chunk.is_static:
            batch = chunk.to_record_batch()
            if component in batch.schema.names:
                values += batch.column(component).to_pylist()
    return values


def temporal_column(path, entity: str, component: str) -> dict:
    """The temporal rows of one component of ``entity``: step, episode and the values, by step."""
    from rerun.chunk import RrdReader

    steps, episodes, values = [], [], []
    for chunk in RrdReader(path).stream():
        if chunk.entity_path.lstrip("/") != entity or chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        if component not in batch.schema.names:
            continue
        steps += batch.column("step").to_pylist()
        episodes += batch.column("episode").to_pylist()
        values += batch.column(component).to_pylist()
    order = np.argsort(steps, kind="stable")
    return {"step": np.asarray(steps)[order], "episode": np.asarray(episodes)[order], "values": [values[i] for i in order]}


def scalars(path, entity: str) -> dict:
    """A Scalars entity's rows: step, episode and one float per row."""
    column = temporal_column(path, entity, "Scalars:scalars")
    column["values"] = np.array([v[0] for v in column["values"]], dtype=float)
    return column


def blueprint_views(path) -> list[tuple[str, str]]:
    """(view class, space origin) of every view in the file's blueprint."""
    from rerun.chunk import RrdReader

    reader = RrdReader(path)
    views = []
    for chunk in reader.stream(store=reader.blueprints()[0]):
        batch = chunk.to_record_batch()
        if "ViewBlueprint:space_origin" in batch.schema.names:
            for cls, origin in zip(batch.column("ViewBlueprint:class_identifier").to_pylist(),
                                   batch.column("ViewBlueprint:space_origin").to_pylist(), strict=True):
                views.append((cls[0], origin[0]))
    return views


# --- envs ------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def rover_env():
    """One PitEscape-v1 per test module: building one compiles the model and settles the rover."""
    from selfrescue_mj.envs.pit_escape import PitEscapeEnv

    env = PitEscapeEnv()
    yield env
    env.close()


def flat_ground_rover(**physics):
    """rover.xml, with the PitPhysics options ``physics`` of its motor, tyres and payload, on a
    level plane, stepped with the pit's timestep: (model, data)."""
    import mujoco

    from selfrescue_mj.core import terrain
    from selfrescue_mj.envs import assets
    from selfrescue_mj.envs.pit_escape import N_SUBSTEPS

    spec = assets.rover_physics(mujoco.MjSpec.from_file(str(assets.model_path(assets.ROVER))), assets.PitPhysics(**physics))
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[50, 5, 0.1], conaffinity=1)
    spec.option.timestep = terrain.decision_period() / N_SUBSTEPS
    model = spec.compile()
    return model, mujoco.MjData(model)


@functools.cache
def offscreen_gl() -> str | None:
    """Why MuJoCo cannot render offscreen here (None if it can): a child process makes a GL
    context with MUJOCO_GL (egl by default) and nothing else, so a rendering bug is not taken for
    a missing platform."""
    code = "import mujoco; ctx = mujoco.GLContext(8, 8); ctx.make_current(); ctx.free()"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                          env={**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")})
    if proc.returncode == 0:
        return None
    lines = proc.stderr.strip().splitlines()
    return lines[-1] if lines else f"exit status {proc.returncode}"
