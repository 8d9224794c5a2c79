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


@pytest.mark.parametrize("depth", [pit["depth_scale"] for pit in stuck.FALSE_ALARM_PITS])
def test_no_alarm_in_a_pit_it_can_climb(depth):
    env = PitEscapeEnv(depth_scale=depth)
    try:
        outcome = stuck.run_mission(env, None, seed=1).outcome
    finally:
        env.close()
    assert outcome["reached"] and outcome["detected"] is None and outcome["stall"] is None, outcome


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
