"""scripts/replay.py as a user runs it: greedy replays, exact replays of saved episodes, bad input, and the loopback-only server."""

from __future__ import annotations

import signal
import subprocess
import urllib.request

import numpy as np
import pytest
from conftest import (
    PAPER,
    SERVE_URL,
    alive,
    assert_one_line_error,
    blueprint_views,
    child_pids,
    gone_within,
    listening,
    run_script,
    scalars,
    start_script,
)

from selfrescue_mj.core.terrain import START_RANGE, X_BOTTOM
from selfrescue_mj.core.trajectory import TrajectoryRecorder, load_trajectory
from selfrescue_mj.learners.rollout import run_episode
from selfrescue_mj.training import run_folder as runs
from selfrescue_mj.viz.rerun_log import names as rn

pytestmark = pytest.mark.subprocess  # replay.py run as a user does


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("replay") / "run"
    run_script("train.py", "--env", PAPER, "--reward", "heuristic", "--episodes", 30, "--seed", 0,
               "--out", out, "--quiet", "--rerun", "--rerun-every", 10, timeout=120)
    return out


def greedy_x(run_dir, x0):
    config = runs.load_config(run_dir)
    learner, _ = runs.load_table(run_dir, config)
    learner.rng = np.random.default_rng(0)
    recorder = TrajectoryRecorder()
    run_episode(config.make_env(), config.grid(), learner, max_steps=config.max_steps, learn=False, options={"x": x0, "v": 0.0}, recorder=recorder)
    return recorder.arrays()["x"]


@pytest.mark.slow
def test_default_replay_is_the_greedy_policy_from_the_bottom_into_run_dir(script, run_dir):
    proc = script("replay.py", run_dir)
    assert "escaped" in proc.stdout and (run_dir / "replay.rrd").is_file()
    x = scalars(run_dir / "replay.rrd", rn.SERIES_X)
    assert set(x["episode"]) == {0}
    np.testing.assert_array_equal(x["values"], greedy_x(run_dir, X_BOTTOM))
    assert ("3D", rn.WORLD) in blueprint_views(run_dir / "replay.rrd")


@pytest.mark.slow
def test_starts_are_drawn_in_the_start_range_with_the_seed(script, run_dir, tmp_path):
    script("replay.py", run_dir, "--starts", 3, "--seed", 5, "--save", tmp_path / "a.rrd")
    script("replay.py", run_dir, "--starts", 3, "--seed", 5, "--save", tmp_path / "b.rrd")
    a, b = scalars(tmp_path / "a.rrd", rn.SERIES_X), scalars(tmp_path / "b.rrd", rn.SERIES_X)
    np.testing.assert_array_equal(a["values"], b["values"])
    firsts = [a["values"][a["episode"] == e][0] for e in range(3)]
    assert all(START_RANGE[0] <= x0 <= START_RANGE[1] for x0 in firsts) and len(set(firsts)) == 3


@pytest.mark.slow
def test_from_npz_replays_the_saved_episodes_exactly(script, run_dir, tmp_path):
    script("replay.py", run_dir, "--from-npz", "--save", tmp_path / "npz.rrd")
    x = scalars(tmp_path / "npz.rrd", rn.SERIES_X)
    saved = sorted((run_dir / rn.EPISODES_DIR).glob("*.npz"))
    assert len(saved) >= 3 and set(x["episode"]) == {int(p.stem.split("_")[1]) for p in saved}
    for path in saved:
        arrays, meta = load_trajectory(path)
        mine = x["episode"] == meta["episode"]
        np.testing.assert_array_equal(x["values"][mine], arrays["x"])
        assert x["step"][mine][0] == meta["step0"]  # on the same timeline place as in train.rrd
    train_x = scalars(run_dir / "train.rrd", rn.SERIES_X)
    np.testing.assert_array_equal(train_x["values"], x["values"])  # the .rrd regenerated from the record


@pytest.mark.parametrize(
    "args, message",
    [
        (["{missing}"], "does not exist"),
        (["{run}", "--from-npz", "{bad}"], "is not a saved trajectory"),
        (["{run}", "--from-npz", "{missing}/x.npz"], "no such trajectory file"),
        (["{run}", "--starts", "2", "--from-npz"], "exclude each other"),
        (["{run}", "--starts", "-1"], "--starts must be at least 1"),
        (["{run}", "--spawn"], "--spawn needs a display"),
    ],
)
@pytest.mark.slow
def test_bad_input_gives_one_clear_line_and_exit_2(script, run_dir, tmp_path, args, message, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"PK\x03\x04 not really a zip")
    args = [a.format(run=run_dir, bad=bad, missing=tmp_path / "nothing") for a in args]
    proc = script("replay.py", *args, check=False)
    assert_one_line_error(proc, message)


# --- serving -------------------------------------------------------------------------------------
def _serve(run_dir):
    proc = start_script("replay.py", run_dir, "--serve", "--web-port", 0, "--grpc-port", 0,  # the .rrd: replay.N.rrd, each anew
                        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    for line in proc.stdout:
        match = SERVE_URL.search(line)
        if match:
            return proc, match.group(1), int(match.group(2)), int(match.group(3))
    proc.wait()
    raise AssertionError(f"replay.py --serve printed no URL: {proc.stderr.read()}")


@pytest.mark.slow
def test_serve_answers_http_on_loopback_only_and_stops_by_its_own_pid(run_dir):
    proc, url, web_port, server_pid = _serve(run_dir)
    try:
        with urllib.request.urlopen(url, timeout=10) as response:
            assert response.status == 200 and b"Rerun" in response.read()
        assert server_pid in child_pids(proc.pid)
        sockets = listening([proc.pid, *child_pids(proc.pid)])
        assert len(sockets) >= 2 and any(port == web_port for _, _, port in sockets)  # the web page and the data
        assert all(table == "tcp" and address == "127.0.0.1" for table, address, _ in sockets), sockets
    finally:
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=90) == 0
    assert gone_within(server_pid, 10)
    with pytest.raises(OSError):
        urllib.request.urlopen(url, timeout=2)


@pytest.mark.slow
def test_a_sigkilled_replay_takes_its_server_down(run_dir):
    proc, _url, _, server_pid = _serve(run_dir)
    proc.kill()
    proc.wait()
    assert gone_within(server_pid, 15) and not alive(server_pid)
