"""A real Ray cluster, not a local instance: a head and a worker node started with ``ray start`` on 127.0.0.1, a sweep run on it with --address, the local backend's table."""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time

import pytest
from conftest import PAPER, alive, descendants, listening, run_script

from selfrescue_mj.experiments.sweeps import engine

pytestmark = [pytest.mark.slow, pytest.mark.subprocess]

BUDGET = 110.0
"""Seconds the whole test may take, cluster start and stop included (under two minutes)."""
LOOPBACK = ("127.0.0.1", "0000000000000000FFFF00000100007F")
"""127.0.0.1 as /proc/net/tcp and (IPv4-mapped) /proc/net/tcp6 show it."""
RAY_START = ("import sys; from ray._private import ray_constants, services; ray_constants.ENABLE_RAY_CLUSTER = True; "
             "services.resolve_ip_for_localhost = lambda host: host; from ray.scripts.scripts import main; sys.argv[0] = 'ray'; main()")
"""``ray start`` for a cluster on loopback. Ray 2.60 replaces 127.0.0.1 by the machine's routable
address and binds every server there, unless clusters are off (RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0,
which the nodes' own processes and the driver see), and then refuses to start a worker node: the
command alone is told that clusters are on and that 127.0.0.1 is an address like any other."""


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def node_ports() -> list[str]:
    """A node's ports, each free now: two nodes on one machine must not share Ray's fixed defaults."""
    flags = ("--node-manager-port", "--object-manager-port", "--dashboard-agent-listen-port", "--dashboard-agent-grpc-port",
             "--runtime-env-agent-port", "--metrics-export-port")
    return [str(part) for flag in flags for part in (flag, free_port())]


def wait_listening(port: int, procs: list[subprocess.Popen], deadline: float) -> None:
    while True:
        assert all(p.poll() is None for p in procs), "a Ray node exited while starting"
        assert time.monotonic() < deadline, f"nothing listened on 127.0.0.1:{port} in time"
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.2)


WAIT_NODES = """
import sys, time, ray
ray.init(address=sys.argv[1], log_to_driver=False, configure_logging=False)
while sum(node["Alive"] for node in ray.nodes()) < int(sys.argv[2]):
    time.sleep(0.2)
"""
"""A driver that waits until the cluster at argv[1] has argv[2] live nodes."""


def wait_nodes(address: str, count: int, env: dict, deadline: float) -> None:
    subprocess.run([sys.executable, "-c", WAIT_NODES, address, str(count)], env=env, check=True, capture_output=True,
                   timeout=max(1.0, deadline - time.monotonic()))


@pytest.fixture
def cluster():
    """A head and a worker node of one CPU each, on loopback, in a temporary folder of their own
    (a short path: Ray's unix sockets live under it) with HOME there too (no ~/.ray of the user's).
    Stopped by signalling the two ``ray start --block`` processes this fixture started, then
    killing, by pid, whichever of their descendants is left: never a ``ray stop``, which stops
    every Ray on the machine."""
    pytest.importorskip("ray")
    deadline = time.monotonic() + BUDGET
    root = tempfile.mkdtemp(prefix="rc", dir="/tmp")
    env = {**os.environ, "HOME": root, "RAY_USAGE_STATS_ENABLED": "0", "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0", "RAY_AUTH_MODE": "disabled"}
    common = ["--block", "--node-ip-address", "127.0.0.1", "--num-cpus", "1", "--object-store-memory", str(80 * 2**20), "--temp-dir", root,
              "--disable-usage-stats"]
    gcs, head_ports, worker_ports = free_port(), node_ports(), node_ports()
    started: list[subprocess.Popen] = []
    seen: set[int] = set()

    def start(*args) -> subprocess.Popen:
        log = open(os.path.join(root, f"node{len(started)}.log"), "w")
        proc = subprocess.Popen([sys.executable, "-c", RAY_START, "start", *args, *common], env=env, stdout=log, stderr=subprocess.STDOUT,
                                start_new_session=True)
        started.append(proc)
        return proc

    try:
        start("--head", "--port", str(gcs), "--include-dashboard", "false", *head_ports)
        wait_listening(gcs, started, deadline)
        start("--address", f"127.0.0.1:{gcs}", *worker_ports)
        wait_nodes(f"127.0.0.1:{gcs}", 2, env, deadline)
        yield {"address": f"127.0.0.1:{gcs}", "env": env, "deadline": deadline,
               "pids": lambda: sorted({p.pid for p in started} | {d for p in started for d in descendants(p.pid)})}
    finally:
        for proc in started:
            seen.update([proc.pid, *descendants(proc.pid)])
        for proc in reversed(started):
            if proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
        for proc in started:
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        for pid in seen:
            if alive(pid):
                os.kill(pid, signal.SIGKILL)
        shutil.rmtree(root, ignore_errors=True)


def without_timing(rows):
    return {r["task"]: {k: v for k, v in r.items() if k not in ("wall_seconds", "cpu_seconds", "version")} for r in rows}


def test_a_sweep_on_a_two_node_cluster_prints_the_local_backends_table(cluster, tmp_path):
    sweep = ("sweep.py", "--env", PAPER, "--reward", "standard", "heuristic", "--bins", 10, 20, "--episodes", 15, "--seeds", 3,
             "--starts", 3, "--quiet")
    remaining = cluster["deadline"] - time.monotonic()
    on_ray = run_script(*sweep, "--backend", "ray", "--address", cluster["address"], "--out", tmp_path / "ray", timeout=remaining * 0.6)
    sockets = listening([p for p in cluster["pids"]() if alive(p)])
    local = run_script(*sweep, "--jobs", 2, "--out", tmp_path / "local", timeout=max(10.0, cluster["deadline"] - time.monotonic()))
    assert "12 to run on ray with 2 workers" in on_ray.stdout  # the cluster's CPUs: both nodes joined
    assert on_ray.stdout.splitlines()[1:] == local.stdout.splitlines()[1:]  # the table, line for line
    rows = engine.read_results(tmp_path / "ray")
    assert len(rows) == 12 and without_timing(rows) == without_timing(engine.read_results(tmp_path / "local"))
    assert len(sockets) >= 4 and all(address in LOOPBACK for _, address, _ in sockets), sockets
