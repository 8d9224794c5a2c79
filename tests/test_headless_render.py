"""animate and replay --video render from the installed command on a machine without a display, MUJOCO_GL unset."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import ROOT, offscreen_gl

pytestmark = [pytest.mark.subprocess, pytest.mark.slow]

COMMAND = Path(sys.executable).parent / "selfrescue-mj"
"""The console command pyproject.toml installs beside this interpreter."""


def headless(*args) -> subprocess.CompletedProcess:
    """``selfrescue-mj ARGS`` with no display and no MUJOCO_GL, as on a fresh headless server."""
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY", "PYOPENGL_PLATFORM")}
    return subprocess.run([str(COMMAND), *map(str, args)], cwd=ROOT, capture_output=True, text=True, timeout=300, env=env)


@pytest.fixture(scope="module")
def rover_run(tmp_path_factory):
    if not COMMAND.is_file():
        pytest.skip(f"no installed command at {COMMAND}")
    reason = offscreen_gl()
    if reason is not None:
        pytest.skip(f"MuJoCo cannot render offscreen here: {reason}")
    out = tmp_path_factory.mktemp("headless") / "run"
    proc = headless("train", "--episodes", 2, "--max-steps", 200, "--out", out, "--quiet")
    assert proc.returncode == 0, proc.stderr
    return out


def test_animate_renders_headless_with_mujoco_gl_unset(rover_run, tmp_path):
    out = tmp_path / "rescue.gif"
    proc = headless("animate", rover_run, "--out", out, "--width", 160, "--height", 90)
    assert proc.returncode == 0, proc.stderr
    assert out.read_bytes()[:6] == b"GIF89a"


def test_replay_video_renders_headless_with_mujoco_gl_unset(rover_run, tmp_path):
    out = tmp_path / "replay.rrd"
    proc = headless("replay", rover_run, "--video", "--save", out)
    assert proc.returncode == 0, proc.stderr
    assert out.stat().st_size > 0
