"""The stuck detector on made-up signals, and the mission: the rover falls in, notices, rescues itself and drives on, with no alarm where it can climb."""

from __future__ import annotations

import math

import pytest
from conftest import assert_one_line_error, entity_rows

from selfrescue_mj.envs.pit_escape import PitEscapeEnv
from selfrescue_mj.experiments import stuck

DT = 0.032


def verdicts(x_of_t, rate_of_t, seconds: float, throttled=lambda t: True) -> list[tuple[float, int]]:
    detector = stuck.StuckDetector(stuck.DetectorSettings(), 4.0)
    out = []
    for i in range(1, round(seconds / DT)):
        t = i * DT
        out.append((t, detector.update(t, x_of_t(t), rate_of_t(t), throttled(t))))
    return out


def first(found, verdict):
    return next((t for t, v in found if v == verdict), None)


def test_a_rover_making_progress_is_never_stuck():
    assert {v for _, v in verdicts(lambda t: -1.1 + 0.05 * t, lambda t: 0.0, 30.0)} == {stuck.NOT_STUCK}


def test_standing_still_under_throttle_is_no_progress_after_the_allowance_and_coasting_is_not():
    allowance = stuck.DetectorSettings().allowance
    fired = first(verdicts(lambda t: -0.3, lambda t: 0.0, 10.0), stuck.NO_PROGRESS)
    assert allowance < fired < allowance + 2 * DT
    assert first(verdicts(lambda t: -0.3, lambda t: 0.0, 10.0, throttled=lambda t: False), stuck.NO_PROGRESS) is None


def test_rocking_in_place_is_oscillation_within_a_swing_window():
    period = 2.3  # the bottom's swing, S = 4
    found = verdicts(lambda t: -0.4 + 0.05 * math.sin(2 * math.pi * t / period), lambda t: 0.5 * math.cos(2 * math.pi * t / period), 10.0)
    fired = first(found, stuck.OSCILLATING)
    settings = stuck.DetectorSettings()
    assert settings.swing_window <= fired < settings.allowance  # before the progress check would
    # A swing wider than the radius allows is travel, not oscillation in place.
    wide = verdicts(lambda t: -0.4 + 0.3 * math.sin(2 * math.pi * t / period), lambda t: 0.5 * math.cos(2 * math.pi * t / period), 10.0)
    assert first(wide, stuck.OSCILLATING) is None


@pytest.fixture(scope="module")
def nominal():
    env = PitEscapeEnv()
    yield env
    env.close()


def test_the_mission_falls_in_notices_rescues_itself_and_drives_on(nominal):
    log = stuck.run_mission(nominal, None, seed=0)
    outcome = log.outcome
    assert outcome["reached"] and outcome["false_alarms"] == 0, outcome
    assert outcome["stall"] is not None and outcome["detected"] is not None
    assert 0.0 < outcome["detect_after_stall"] < stuck.DetectorSettings().allowance + 2.5, outcome
    assert log.phase[0] == 0 and 1 in log.phase and log.phase[-1] == 2  # drive, rescue, drive on
    assert max(log.x) >= stuck.MissionSettings().goal


@pytest.mark.slow
@pytest.mark.parametrize("depth", [pit["depth_scale"] for pit in stuck.FALSE_ALARM_PITS])
def test_no_alarm_in_a_pit_it_can_climb(depth):
    env = PitEscapeEnv(depth_scale=depth)
    try:
        outcome = stuck.run_mission(env, None, seed=1).outcome
    finally:
        env.close()
    assert outcome["reached"] and outcome["detected"] is None and outcome["stall"] is None, outcome


@pytest.mark.slow
def test_the_mission_command_records_the_detector_and_refuses_bad_input_in_one_line(script, tmp_path):
    rrd = tmp_path / "mission.rrd"
    proc = script("mission.py", "--rrd", rrd)
    assert "stuck detector: no progress" in proc.stdout or "stuck detector: oscillating" in proc.stdout, proc.stdout
    rows = entity_rows(rrd)
    assert rows["mission/detector/verdict"] == rows["mission/x/estimate"] > 100 and rows["mission/events"] >= 3
    assert rows["world/rover/chassis"] > 100
    assert_one_line_error(script("mission.py", "--rrd", rrd, check=False), "pass --force")
    assert_one_line_error(script("mission.py", "--sensors", "latency=-1", check=False), "latency must be")
    assert_one_line_error(script("mission.py", tmp_path / "nothing", check=False), "does not exist")


def test_the_controller_page_is_what_its_data_writes():
    from conftest import ROOT

    data = stuck.read_controller_data(ROOT / "docs")
    assert (ROOT / "docs" / "CONTROLLER.md").read_text() == stuck.controller_page(data)
    assert data["policies"][0]["table_bytes"] == 552


@pytest.mark.slow
def test_the_c_detector_gives_the_python_detectors_verdicts(tmp_path):
    import ctypes
    import shutil
    import subprocess

    import numpy as np

    from selfrescue_mj.training.export import DETECTOR_CAPACITY, detector_c_source

    if shutil.which("gcc") is None:
        pytest.skip("gcc is not installed")
    settings = stuck.DetectorSettings()
    source = tmp_path / "detector.c"
    source.write_text("#include <math.h>\n" + detector_c_source(settings, DT))
    subprocess.run(["gcc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-shared", "-fPIC", "-o", str(tmp_path / "d.so"),
                    str(source), "-lm"], check=True, capture_output=True)
    lib = ctypes.CDLL(str(tmp_path / "d.so"))
    lib.selfrescue_detector_update.argtypes = (ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_double, ctypes.c_int)
    state = ctypes.create_string_buffer(16 * (4 * DETECTOR_CAPACITY + 16))  # room for the struct, whatever its padding
    rng = np.random.default_rng(0)
    seen = set()
    for trial in range(20):
        lib.selfrescue_detector_reset(state)
        python = stuck.StuckDetector(settings, 4.0)
        x, spread = -0.4, float(rng.choice([0.02, 0.1, 0.4]))
        for i in range(1, 600):
            t = i * DT
            x += float(rng.normal(0.0, 0.01))
            rate = float(0.6 * math.sin(2 * math.pi * t / 2.3) + rng.normal(0.0, 0.1))
            throttled = bool(rng.random() < 0.995)
            here = x + spread * math.sin(2 * math.pi * t / 2.3)
            verdict = python.update(t, here, rate, throttled)
            assert lib.selfrescue_detector_update(state, t, here, rate, int(throttled)) == verdict, (trial, i)
            seen.add(verdict)
    assert seen == {stuck.NOT_STUCK, stuck.NO_PROGRESS, stuck.OSCILLATING}  # every verdict was compared


@pytest.mark.slow
@pytest.mark.subprocess
def test_the_mission_is_filmed_from_the_installed_command_on_a_machine_without_a_display(tmp_path):
    from conftest import offscreen_gl, run_script
    from PIL import Image

    reason = offscreen_gl()
    if reason is not None:
        pytest.skip(f"no offscreen OpenGL here: {reason}")
    video = tmp_path / "mission.gif"
    out = run_script("mission.py", "--video", video, env={"MUJOCO_GL": "", "DISPLAY": "", "WAYLAND_DISPLAY": ""})
    assert f"wrote {video}" in out.stdout and "reached the goal" in out.stdout
    with Image.open(video) as gif:
        assert gif.n_frames > 100 and gif.size == (640, 360)
    assert_one_line_error(run_script("mission.py", "--video", video, check=False), "exists")
