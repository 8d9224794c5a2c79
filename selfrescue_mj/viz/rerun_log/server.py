"""Rerun's web viewer served on 127.0.0.1 only, stopped by its own process id, and the native viewer where there is a display."""

from __future__ import annotations

import ctypes
import importlib.util
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from urllib.parse import quote

import rerun as rr

from selfrescue_mj.core.errors import SetupError

LOOPBACK = "127.0.0.1"
"""The only address the served viewer listens on: a replay is for this machine, not the network."""
DEFAULT_WEB_PORT, DEFAULT_GRPC_PORT = 9090, 9876
"""Rerun's own defaults; 0 picks free ports."""
SERVER_START_TIMEOUT = 30.0
"""Seconds to wait for the viewer server to listen."""


def rerun_binary() -> Path:
    """The Rerun viewer/server executable of the installed rerun-sdk (the ``rerun`` command wraps it)."""
    override = os.environ.get("RERUN_CLI_PATH")
    if override:
        return Path(override)
    spec = importlib.util.find_spec("rerun_cli")
    if spec is None or not spec.submodule_search_locations:
        raise FileNotFoundError("rerun-sdk's rerun_cli package is missing: cannot serve a viewer")
    path = Path(next(iter(spec.submodule_search_locations))) / "rerun"
    if not path.is_file():
        raise FileNotFoundError(f"no Rerun executable at {path}")
    return path


def free_port() -> int:
    """A TCP port free on loopback right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((LOOPBACK, 0))
        return s.getsockname()[1]


def _listening(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.settimeout(0.2)
        return s.connect_ex((LOOPBACK, port)) == 0


def _die_with_parent() -> None:
    """In the server's child process: get SIGTERM when the parent dies, even by SIGKILL (Linux)."""
    try:
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # 1 = PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


class ViewerServer:
    """Rerun's web viewer and gRPC proxy, served by the Rerun executable on loopback only.

    Not Python's ``rr.serve_web_viewer``: that binds every interface. Not ``rerun --serve-web
    FILE`` either: given a file, Rerun 0.41 keeps a core busy following it. The server starts
    empty and the replay streams into it (``grpc_url``); it keeps the data for viewers that
    connect later.
    """

    def __init__(self, web_port: int = DEFAULT_WEB_PORT, grpc_port: int = DEFAULT_GRPC_PORT):
        self.web_port = web_port or free_port()
        self.grpc_port = grpc_port or free_port()
        for port in (self.web_port, self.grpc_port):
            if _listening(port):
                raise ValueError(f"port {port} on {LOOPBACK} is in use; choose another (0 picks a free one)")
        cmd = [str(rerun_binary()), "--serve-web", "--bind", LOOPBACK, "--port", str(self.grpc_port), "--web-viewer-port", str(self.web_port)]
        env = {**os.environ, "RUST_LOG": os.environ.get("RUST_LOG", "warn")}
        # stdout only carries Rerun's first-run banner; warnings and errors reach stderr.
        self.process = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, env=env, preexec_fn=_die_with_parent)
        deadline = time.monotonic() + SERVER_START_TIMEOUT
        while not (_listening(self.grpc_port) and _listening(self.web_port)):
            if self.process.poll() is not None:
                raise ValueError(f"the Rerun server exited with status {self.process.returncode} before listening")
            if time.monotonic() > deadline:
                self.stop()
                raise ValueError(f"the Rerun server did not listen on ports {self.web_port} and {self.grpc_port} within {SERVER_START_TIMEOUT:g} s")
            time.sleep(0.05)

    @property
    def pid(self) -> int:
        return self.process.pid

    @property
    def grpc_url(self) -> str:
        return f"rerun+http://{LOOPBACK}:{self.grpc_port}/proxy"

    @property
    def viewer_url(self) -> str:
        # Rerun prints "localhost" in its own link, which a browser may resolve to ::1: not bound here.
        return f"http://{LOOPBACK}:{self.web_port}/?url={quote(self.grpc_url, safe='')}"

    def sink(self) -> rr.GrpcSink:
        return rr.GrpcSink(self.grpc_url)

    def stop(self, timeout: float = 10.0) -> None:
        """Stop the server by its own process id: SIGTERM, then SIGKILL if it lingers."""
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()

    def __enter__(self) -> ViewerServer:
        return self

    def __exit__(self, *exc) -> None:
        self.stop()


def wait_until_interrupted(server: ViewerServer) -> None:
    """Block until Ctrl-C or SIGTERM (or until the server dies)."""

    def on_term(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, on_term)
    try:
        while server.process.poll() is None:
            time.sleep(0.2)
        print(f"the Rerun server exited with status {server.process.returncode}", file=sys.stderr)
    except KeyboardInterrupt:
        # The server is being stopped now: a second Ctrl-C must not cut that short.
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        print("stopping the Rerun server", file=sys.stderr)
    else:
        signal.signal(signal.SIGTERM, previous)


NO_DISPLAY = "--spawn needs a display (DISPLAY or WAYLAND_DISPLAY is unset); use --serve on a headless machine"


def has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def spawn_native_viewer(path: Path) -> subprocess.Popen:
    """Open ``path`` in the native viewer, detached; it needs a display."""
    if not has_display():
        raise SetupError(NO_DISPLAY)
    return subprocess.Popen([str(rerun_binary()), str(path)], stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, start_new_session=True)
