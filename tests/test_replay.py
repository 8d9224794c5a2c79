"""scripts/replay.py as a user runs it: greedy replays, exact replays of saved episodes, bad input, and the loopback-only server."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
import urllib.request

import numpy as np
import pytest
from conftest import ROOT, SCRIPTS, child_pids, run_script
from test_rerun_log import blueprint_views, scalars

from selfrescue_mj import rerun_log as rl
from selfrescue_mj.terrain import START_RANGE, X_BOTTOM
from selfrescue_mj.trajectory import load_trajectory
from selfrescue_mj.training import load_run_config, load_run_table, make_env, run_episode

PAPER = "selfrescue_mj/PaperMountainCar-v0"
URL = re.compile(r"serving the replay at (http://127\.0\.0\.1:(\d+)/\S+) \(server pid (\d+)")


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("replay") / "run"
    run_script("train.py", "--env", PAPER, "--reward", "heuristic", "--episodes", 30, "--seed", 0,
               "--out", out, "--quiet", "--rerun", "--rerun-every", 10, timeout=120)
    return out


def greedy_x(run_dir, x0):
    config = load_run_config(run_dir)
    learner, _ = load_run_table(run_dir, config)
    learner.rng = np.random.default_rng(0)
    env = make_env(config.env_id, config.reward, config.bins, config.max_steps)
    from selfrescue_mj.trajectory import TrajectoryRecorder

    recorder = TrajectoryRecorder()
    run_episode(env, learner, learn=False, options={"x": x0, "v": 0.0}, recorder=recorder)
    return recorder.arrays()["x"]


def test_default_replay_is_the_greedy_policy_from_the_bottom_into_run_dir(script, run_dir):
    proc = script("replay.py", run_dir)
    assert "escaped" in proc.stdout and (run_dir / "replay.rrd").is_file()
    x = scalars(run_dir / "replay.rrd", rl.SERIES_X)
    assert set(x["episode"]) == {0}
    np.testing.assert_array_equal(x["values"], greedy_x(run_dir, X_BOTTOM))
    assert ("3D", rl.WORLD) in blueprint_views(run_dir / "replay.rrd")


def test_starts_are_drawn_in_the_start_range_with_the_seed(script, run_dir, tmp_path):
    script("replay.py", run_dir, "--starts", 3, "--seed", 5, "--save", tmp_path / "a.rrd")
    script("replay.py", run_dir, "--starts", 3, "--seed", 5, "--save", tmp_path / "b.rrd")
    a, b = scalars(tmp_path / "a.rrd", rl.SERIES_X), scalars(tmp_path / "b.rrd", rl.SERIES_X)
    np.testing.assert_array_equal(a["values"], b["values"])
    firsts = [a["values"][a["episode"] == e][0] for e in range(3)]
    assert all(START_RANGE[0] <= x0 <= START_RANGE[1] for x0 in firsts) and len(set(firsts)) == 3


def test_from_npz_replays_the_saved_episodes_exactly(script, run_dir, tmp_path):
    script("replay.py", run_dir, "--from-npz", "--save", tmp_path / "npz.rrd")
    x = scalars(tmp_path / "npz.rrd", rl.SERIES_X)
    saved = sorted((run_dir / rl.EPISODES_DIR).glob("*.npz"))
    assert len(saved) >= 3 and set(x["episode"]) == {int(p.stem.split("_")[1]) for p in saved}
    for path in saved:
        arrays, meta = load_trajectory(path)
        mine = x["episode"] == meta["episode"]
        np.testing.assert_array_equal(x["values"][mine], arrays["x"])
        assert x["step"][mine][0] == meta["step0"]  # on the same timeline place as in train.rrd
    train_x = scalars(run_dir / "train.rrd", rl.SERIES_X)
    np.testing.assert_array_equal(train_x["values"], x["values"])  # the .rrd regenerated from the record


@pytest.mark.parametrize(
    "args, message",
    [
        (["{missing}"], "holds no run"),
        (["{run}", "--from-npz", "{bad}"], "is not a saved trajectory"),
        (["{run}", "--from-npz", "{missing}/x.npz"], "no such trajectory file"),
        (["{run}", "--starts", "2", "--from-npz"], "exclude each other"),
        (["{run}", "--starts", "-1"], "--starts must be at least 1"),
        (["{run}", "--spawn"], "--spawn needs a display"),
    ],
)
def test_bad_input_gives_one_clear_line_and_exit_2(script, run_dir, tmp_path, args, message, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"PK\x03\x04 not really a zip")
    args = [a.format(run=run_dir, bad=bad, missing=tmp_path / "nothing") for a in args]
    proc = script("replay.py", *args, check=False)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and "Traceback" not in proc.stderr


# --- serving -------------------------------------------------------------------------------------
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


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def _serve(run_dir):
    cmd = [sys.executable, str(SCRIPTS / "replay.py"), str(run_dir), "--serve", "--web-port", "0", "--grpc-port", "0", "--save", str(run_dir / "served.rrd")]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    for line in proc.stdout:
        match = URL.search(line)
        if match:
            return proc, match.group(1), int(match.group(2)), int(match.group(3))
    proc.wait()
    raise AssertionError(f"replay.py --serve printed no URL: {proc.stderr.read()}")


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
        assert proc.wait(timeout=30) == 0
    deadline = time.monotonic() + 10
    while _alive(server_pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not _alive(server_pid)
    with pytest.raises(OSError):
        urllib.request.urlopen(url, timeout=2)


def test_a_sigkilled_replay_takes_its_server_down(run_dir):
    proc, url, _, server_pid = _serve(run_dir)
    proc.kill()
    proc.wait()
    deadline = time.monotonic() + 15
    while _alive(server_pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not _alive(server_pid)
