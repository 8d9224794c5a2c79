"""The rover's onboard sensors and the estimate made from them: the sensors change no physics, the readings are spoilt as asked, and the estimate follows the true (x, v)."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import gymnasium
import numpy as np
import pytest
from conftest import PAPER, ROOT

from selfrescue_mj.core.terrain import X_BOTTOM
from selfrescue_mj.envs import assets, sensing
from selfrescue_mj.envs.pit_escape import PitEscapeEnv

DECISIONS = 300
ONBOARD = ("imu_accel", "imu_gyro", "imu_orientation", "front_axle_encoder", "rear_axle_encoder", "front_axle_speed", "rear_axle_speed")


def random_trajectory(env: PitEscapeEnv, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    env.reset(options={"x": -0.6, "v": 0.0})
    rows = []
    for _ in range(DECISIONS):
        _, terminated, _ = env.advance(int(rng.integers(3)))
        rows.append(np.concatenate([env.data.qpos, env.data.qvel]))
        if terminated:
            env.reset(options={"x": -0.6, "v": 0.0})
    return np.array(rows)


@pytest.mark.slow
def test_the_sensors_change_no_physics_to_the_bit(monkeypatch):
    with_sensors = random_trajectory(PitEscapeEnv(), 0)
    compiled = assets.load_pit

    def without_sensors(*args, **kwargs):
        spec = assets.pit_spec(*args, **kwargs)
        for sensor in list(spec.sensors):
            spec.delete(sensor)
        return spec.compile()

    monkeypatch.setattr(assets, "load_pit", without_sensors)
    env = PitEscapeEnv()
    assert env.model.nsensor == 0 and compiled().nsensor > 0
    np.testing.assert_array_equal(random_trajectory(env, 0), with_sensors)


def test_every_onboard_sensor_is_named_and_sits_where_it_should():
    sensors = ET.parse(ROOT / "models" / "rover.xml").getroot().find("sensor")
    assert all(element.get("name") for element in sensors)
    model = assets.load_pit()
    for name in ONBOARD:
        model.sensor(name)
    assert model.sensor("imu_gyro").objid[0] == model.site("imu").id
    assert model.sensor("front_axle_encoder").objid[0] == model.joint("front_axle").id


@pytest.fixture(scope="module")
def onboard(rover_env):
    return sensing.Onboard(rover_env, sensing.SensorOptions(), np.random.default_rng(0))


def test_at_rest_at_the_bottom_the_estimate_is_the_start(onboard):
    onboard.reset(options={"x": X_BOTTOM, "v": 0.0})
    for _ in range(20):
        onboard.advance(1)
    x, v = onboard.sensed_state()
    true_x, true_v = onboard.paper_state()
    assert abs(x - true_x) < 0.1 * sensing.CELLS[0] and abs(v - true_v) < 0.1 * sensing.CELLS[1]


@pytest.mark.slow
@pytest.mark.parametrize("policy", ["random", "rocking"])
def test_the_estimate_follows_the_true_state_within_a_cell(rover_env, policy):
    report = sensing.estimate_errors(rover_env, sensing.SensorOptions(), policy, 0, 600)
    assert report["rmse_cells"][0] < 0.5 and report["rmse_cells"][1] < 1.0, report
    assert report["worst_cells"][0] < 3.0, report


def test_the_learners_loop_reads_the_estimate_and_rewards_stay_true(rover_env):
    onboard = sensing.Onboard(rover_env, sensing.SensorOptions(pitch_bias=0.05), np.random.default_rng(0))
    onboard.reset(options={"x": -0.45, "v": 0.0})
    assert onboard.unwrapped is onboard and onboard.dt == rover_env.dt
    _, _, info = onboard.advance(2)
    assert info["paper_x"] == rover_env.paper_state()[0]  # the env's own, true
    assert onboard.sensed_state() != rover_env.paper_state()


def test_latency_delays_the_readings_and_the_encoder_counts_whole_steps(rover_env):
    delayed = sensing.Sensors(sensing.SensorOptions(latency=2, counts_per_rev=8), np.random.default_rng(0))
    exact = sensing.Sensors(sensing.EXACT, np.random.default_rng(0))
    rover_env.reset(options={"x": -0.5, "v": 0.0})
    delayed.attach(rover_env.model)
    exact.attach(rover_env.model)
    truth = []
    late = []
    for _ in range(6):
        rover_env.advance(2)
        truth.append(exact.read(rover_env.data))
        late.append(delayed.read(rover_env.data))
    count = 2 * np.pi / 8
    assert late[0].axle_angles == late[1].axle_angles == late[2].axle_angles  # the first reading, held
    assert late[4].axle_angles == tuple(np.floor(np.array(truth[2].axle_angles) / count) * count)


def test_bad_options_are_one_clear_line():
    with pytest.raises(ValueError, match="latency must be a whole number"):
        sensing.SensorOptions.parse("latency=-1")
    with pytest.raises(ValueError, match="name=value pairs"):
        sensing.SensorOptions.parse("noise=1")
    with pytest.raises(ValueError, match="pitch_std must be at least 0"):
        sensing.SensorOptions(pitch_std=-0.1)
    with pytest.raises(ValueError, match="needs the MuJoCo rover"):
        sensing.Onboard(gymnasium.make(PAPER))
    assert sensing.SensorOptions.parse("pitch_std=0.02, latency=1") == sensing.SensorOptions(pitch_std=0.02, latency=1)


def test_a_seeded_reset_seeds_the_noise_so_a_trial_follows_from_its_seed(rover_env):
    def trial(onboard):
        onboard.reset(seed=5)
        for _ in range(30):
            onboard.advance(2)
        return onboard.sensed_state()

    assert trial(sensing.Onboard(rover_env, sensing.SensorOptions(), np.random.default_rng(1))) == trial(
        sensing.Onboard(rover_env, sensing.SensorOptions(), np.random.default_rng(2)))
