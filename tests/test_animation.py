"""scripts/animate.py as a user runs it (a trained rover's rescue as a README-sized GIF, an open-loop policy file, refusals in one line, no overwriting), replay --video's camera frames in the .rrd, and the frame schedule."""

from __future__ import annotations

import io
import itertools
import sys

import numpy as np
import pytest
from conftest import PAPER, ROVER, assert_one_line_error, blueprint_views, entity_rows, offscreen_gl, run_script, scalars, temporal_column
from PIL import Image

from selfrescue_mj.cli.animate import DEFAULT_NAME, DEFAULT_SIZE, prefer_headless_gl
from selfrescue_mj.core.terrain import X_BOTTOM, decision_period
from selfrescue_mj.training.policies import OpenLoopPolicy
from selfrescue_mj.viz.rerun_log import names as rn
from selfrescue_mj.viz.rerun_log.scene import TRAIL_COLOR

# The animation module imports MuJoCo, which picks its OpenGL platform on import: its constants
# are read here as plain numbers, and anything that renders runs in a subprocess.
MAX_README_BYTES = 2_000_000
CAMERA_FRAMES = rn.CAMERA

VIDEO_SIZE = (640, 360)
SMALL = ("--width", 160, "--height", 90, "--fps", 10)
"""Frames small and few: for the tests about files and refusals, not about the picture."""
HEADLESS = {"MUJOCO_GL": "", "DISPLAY": "", "WAYLAND_DISPLAY": ""}
"""A machine without a display and no MUJOCO_GL: the command must choose EGL itself."""


def needs_gl():
    reason = offscreen_gl()
    if reason is not None:
        pytest.skip(f"no offscreen OpenGL here: {reason}")


@pytest.fixture(scope="module")
def rover_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("animate") / "run"
    run_script("train.py", "--episodes", 3, "--max-steps", 300, "--seed", 0, "--out", out, "--quiet", timeout=120)
    return out


@pytest.fixture
def push_right(tmp_path):
    """An open-loop policy made by hand: 60 decisions of push right from the bottom (no escape)."""
    path = tmp_path / "push_right.json"
    OpenLoopPolicy(ROVER, (X_BOTTOM, 0.0), (2,) * 60, note="60 decisions of push right").save(path)
    return path


def frames(path) -> list[np.ndarray]:
    """Every frame of an animation, as RGB arrays."""
    with Image.open(path) as image:
        out = []
        for k in range(image.n_frames):
            image.seek(k)
            out.append(np.asarray(image.convert("RGB")).astype(int))
        return out


def trail_pixels(frame: np.ndarray) -> int:
    """Pixels of the trail's red: drawn as it is in the inset, pinker behind the pit's glass wall
    in the 3D view; not the rover's orange paint (its green is far above its blue)."""
    r, g, b = frame[..., 0], frame[..., 1], frame[..., 2]
    exact = (np.abs(frame - np.array(TRAIL_COLOR)).max(axis=-1) <= 10)
    pink = (r > 180) & (g < 130) & (b < 140) & (r - g > 70) & (np.abs(g - b) < 30)
    return int((exact | pink).sum())


@pytest.mark.slow
@pytest.mark.subprocess
def test_a_trained_run_animates_into_a_readme_sized_gif_beside_it(rover_run):
    """Defaults, on a machine without a display or MUJOCO_GL: the command picks EGL itself."""
    needs_gl()
    proc = run_script("animate.py", rover_run, env=HEADLESS, timeout=300)
    gif = rover_run / DEFAULT_NAME
    assert f"wrote {gif}" in proc.stdout and "escaped" in proc.stdout, proc.stdout
    assert gif.stat().st_size < MAX_README_BYTES
    with Image.open(gif) as image:
        assert image.format == "GIF" and image.size == DEFAULT_SIZE and image.info.get("loop") == 0
        assert image.n_frames > 20
    shots = frames(gif)
    assert all(not np.array_equal(a, b) for a, b in itertools.pairwise(shots))  # every frame moves on
    first, last = shots[0], shots[-1]
    inset = (slice(0, round(0.3 * DEFAULT_SIZE[1])), slice(0, round(0.32 * DEFAULT_SIZE[0])))
    assert trail_pixels(last[inset]) > trail_pixels(first[inset]) + 50  # the phase path, drawn in the inset
    scene_last, scene_first = last.copy(), first.copy()
    scene_last[inset], scene_first[inset] = 0, 0
    assert trail_pixels(scene_last) > trail_pixels(scene_first) + 500  # the chassis trail, in the 3D view


@pytest.mark.slow
@pytest.mark.subprocess
def test_an_open_loop_policy_file_animates_beside_it(push_right):
    needs_gl()
    from selfrescue_mj.viz.animation import frame_schedule

    proc = run_script("animate.py", push_right, *SMALL, timeout=300)
    gif = push_right.with_suffix(".gif")
    assert "did not escape in 60 steps" in proc.stdout and f"wrote {gif}" in proc.stdout, proc.stdout
    indices, durations = frame_schedule(np.arange(61) * decision_period(4.0), 10.0)  # a frame per 0.1 s, and the last state
    with Image.open(gif) as image:
        assert image.n_frames == len(indices) and image.size == (160, 90)
        assert [image.seek(k) or image.info["duration"] for k in range(image.n_frames)] == durations


@pytest.mark.slow
@pytest.mark.subprocess
def test_nothing_is_overwritten_without_force(push_right):
    needs_gl()
    run_script("animate.py", push_right, *SMALL)
    proc = run_script("animate.py", push_right, *SMALL)  # the default: a fresh name beside the first
    fresh = push_right.with_name("push_right.1.gif")
    assert f"wrote {fresh}" in proc.stdout and fresh.is_file()
    out = push_right.with_name("mine.gif")
    out.write_bytes(b"not an animation")
    assert_one_line_error(run_script("animate.py", push_right, *SMALL, "--out", out, check=False), "pass --force")
    assert out.read_bytes() == b"not an animation"
    run_script("animate.py", push_right, *SMALL, "--out", out, "--force")
    with Image.open(out) as image:
        assert image.format == "GIF"
    assert not list(push_right.parent.glob(".*tmp*"))  # no temporary file left behind


@pytest.mark.slow
@pytest.mark.subprocess
def test_the_paper_env_is_refused_in_one_line(tmp_path):
    run = tmp_path / "paper"
    run_script("train.py", "--env", PAPER, "--episodes", 3, "--out", run, "--quiet")
    assert_one_line_error(run_script("animate.py", run, check=False), "has no 3D model to film")
    assert not list(run.glob("*.gif"))
    assert_one_line_error(run_script("replay.py", run, "--video", "--save", tmp_path / "paper.rrd", check=False), "--video films the MuJoCo rover")
    assert not list(tmp_path.glob("*.rrd")) and not list(tmp_path.glob(".*tmp"))


@pytest.mark.subprocess
@pytest.mark.parametrize(("flag", "value", "message"), [("--fps", 0, "--fps must be"), ("--fps", 80, "--fps must be"),
                                                      ("--width", 8, "at least 64"), ("--width", 4000, "offscreen buffer"),
                                                      ("--out", "rescue.avi", "written as .gif")])
@pytest.mark.slow
def test_bad_frames_or_formats_are_refused_in_one_line(push_right, flag, value, message):
    value = push_right.parent / value if flag == "--out" else value
    assert_one_line_error(run_script("animate.py", push_right, flag, value, check=False), message)
    assert not list(push_right.parent.glob("*.gif")) and not list(push_right.parent.glob("*.avi"))


@pytest.mark.slow
@pytest.mark.subprocess
def test_missing_opengl_is_one_line_naming_mujoco_gl_egl(push_right):
    """GLFW, chosen explicitly (the command keeps a MUJOCO_GL it is given), with no display."""
    proc = run_script("animate.py", push_right, *SMALL, env={**HEADLESS, "MUJOCO_GL": "glfw"}, check=False)
    assert_one_line_error(proc, "MUJOCO_GL=egl")
    assert not list(push_right.parent.glob("*.gif"))


def test_egl_is_chosen_only_where_nothing_else_would_render(monkeypatch):
    monkeypatch.delitem(sys.modules, "mujoco", raising=False)  # as in a command that has not imported it yet
    monkeypatch.setattr(sys, "platform", "linux")
    for environ, chosen in [({}, "egl"), ({"MUJOCO_GL": ""}, "egl"), ({"MUJOCO_GL": "osmesa"}, "osmesa"),
                            ({"DISPLAY": ":0"}, None), ({"WAYLAND_DISPLAY": "wayland-0"}, None)]:
        prefer_headless_gl(environ)
        assert (environ.get("MUJOCO_GL") or None) == chosen, environ
    monkeypatch.setitem(sys.modules, "mujoco", object())  # imported: its platform is chosen, setting it now would not help
    environ = {}
    prefer_headless_gl(environ)
    assert "MUJOCO_GL" not in environ


@pytest.mark.slow
@pytest.mark.subprocess
def test_replay_video_logs_a_camera_frame_per_state_on_the_replays_timelines(push_right, tmp_path):
    needs_gl()
    run_script("replay.py", push_right, "--video", "--save", tmp_path / "video.rrd", env=HEADLESS)
    frames_logged = temporal_column(tmp_path / "video.rrd", CAMERA_FRAMES, "EncodedImage:blob")
    x = scalars(tmp_path / "video.rrd", rn.SERIES_X)
    np.testing.assert_array_equal(frames_logged["step"], x["step"])  # one frame per state, the 3D view's steps
    np.testing.assert_array_equal(frames_logged["episode"], x["episode"])
    assert len(x["step"]) == 61
    with Image.open(io.BytesIO(bytes(frames_logged["values"][-1][0]))) as image:
        assert image.format == "JPEG" and image.size == VIDEO_SIZE
    assert ("2D", CAMERA_FRAMES) in blueprint_views(tmp_path / "video.rrd")  # shown beside the 3D view
    run_script("replay.py", push_right, "--save", tmp_path / "plain.rrd")
    assert CAMERA_FRAMES not in entity_rows(tmp_path / "plain.rrd")
    assert ("2D", CAMERA_FRAMES) not in blueprint_views(tmp_path / "plain.rrd")
    assert rn.SERIES_X in entity_rows(tmp_path / "plain.rrd")


def test_the_frame_schedule_plays_the_episode_in_real_time():
    """In this process: the schedule needs no OpenGL (only rendering does, and MuJoCo's platform
    matters only to a context made here, which none is)."""
    from selfrescue_mj.viz.animation import HOLD_END_SECONDS, frame_schedule

    dt = decision_period(4.0)
    times = np.arange(169) * dt
    indices, durations = frame_schedule(times, 20.0)
    assert indices[0] == 0 and indices[-1] == 168 and indices == sorted(set(indices))
    assert set(durations[:-1]) == {50}  # 20 frames a second, whole hundredths
    assert times[-1] + HOLD_END_SECONDS <= sum(durations) / 1000 <= times[-1] + HOLD_END_SECONDS + 0.05  # within a period
    for k, i in enumerate(indices[:-1]):
        assert abs(times[i] - k * 0.05) <= dt / 2  # each frame shows the state nearest its instant
    every, durations = frame_schedule(times, 50.0)  # above the decision rate: each state once, held longer
    assert every == list(range(169)) and sum(durations) / 1000 == pytest.approx(times[-1] + HOLD_END_SECONDS, abs=0.02)
    with pytest.raises(ValueError, match="--fps"):
        frame_schedule(times, 0.0)
