"""The pit's physics options (motor, tyres, payload, depth, trench) against their derivations.

Each option is a keyword of ``gymnasium.make`` applied to the MjSpec (selfrescue_mj.envs.assets.
PitPhysics); the figures they are checked against come from work and energy and from Coulomb
friction, not from runs of the model.
"""

from __future__ import annotations

import math

import gymnasium
import mujoco
import numpy as np
import pytest
from conftest import flat_ground_rover

from selfrescue_mj.core import terrain
from selfrescue_mj.core.grid import PaperGrid
from selfrescue_mj.core.trajectory import TrajectoryRecorder
from selfrescue_mj.envs import ROVER_ENV_ID, assets
from selfrescue_mj.envs.pit_escape import NOISE_CELL, NUMERIC_OPTIONS, PitEscapeEnv
from selfrescue_mj.experiments.capability import full_throttle
from selfrescue_mj.learners.rollout import run_episode
from selfrescue_mj.training.config import TrainConfig
from selfrescue_mj.training.policies import RockingPolicy

PUSH_LEFT, COAST, PUSH_RIGHT = 0, 1, 2
G = terrain.STANDARD_GRAVITY
CHASSIS_MASS, WHEELS_MASS, ROLLING_MASS = 9.6, 0.4, 0.16
"""rover.xml's masses, kg: the chassis, the four wheels, and the wheels' rolling inertia as mass (4 * 0.4 * 0.1)."""


def make(**physics) -> PitEscapeEnv:
    return gymnasium.make(ROVER_ENV_ID, max_episode_steps=10**6, **physics).unwrapped


def drives_out(**physics) -> bool:
    """Whether full throttle from rest at the bottom reaches the goal before the rover first rolls back."""
    config = TrainConfig(env_id=ROVER_ENV_ID, env_kwargs=physics)
    env = config.make_env()
    try:
        env.reset(seed=config.seed)
        return full_throttle(env, terrain.X_BOTTOM, config.max_steps)[0]
    finally:
        env.close()


def flat_ground_run(seconds: float = 0.5, **physics) -> tuple[float, float]:
    """Full throttle from rest on level ground: (acceleration / g, tyre rim speed / ground speed)."""
    model, data = flat_ground_rover(**physics)
    mujoco.mj_step(model, data, nstep=50)  # seat the tyres
    data.qvel[:] = 0.0
    data.ctrl[0] = 1.0
    mujoco.mj_step(model, data, nstep=round(seconds / model.opt.timestep))
    rim = data.sensor("wheel_speed").data[0] * model.geom("front_left_wheel").size[0]
    return data.qvel[0] / seconds / G, rim / data.qvel[0]


@pytest.mark.slow
def test_every_option_at_its_default_gives_the_same_trajectory_to_the_bit():
    defaults = {name: default for name, (_, _, default) in NUMERIC_OPTIONS.items()}
    assert set(defaults) == {*assets.PHYSICS_OPTIONS, "roughness", "obs_noise"}
    runs = []
    for env in (make(), make(**defaults)):
        env.reset(seed=4)
        rng = np.random.default_rng(4)
        states = []
        for _ in range(300):
            env.advance(int(rng.integers(3)))
            states.append(np.concatenate([env.data.qpos, env.data.qvel]))
        runs.append(np.array(states))
    assert np.array_equal(runs[0], runs[1])


def test_a_motor_of_eight_tenths_of_the_weight_drives_straight_out_and_the_papers_four_tenths_does_not():
    assert drives_out(thrust_to_weight=0.8)
    assert not drives_out(thrust_to_weight=0.4)


def test_a_motor_as_strong_as_the_weight_flips_the_rover_over_backwards_on_the_crest():
    # The motor is an ideal torque source: a strong one brings the rover to 2.8 m/s by the
    # steepest point, it bounces onto its rear wheels past it, and the unopposed reaction of the
    # wheels' torque pitches it over (some motors flip it from 0.83 of the weight, each tried from 0.95).
    env = make(thrust_to_weight=1.0)
    env.reset()
    for _ in range(200):
        _, terminated, info = env.advance(PUSH_RIGHT)
        if terminated:
            break
    assert info["failure"] == "flipped" and 0.2 < info["paper_x"] < terrain.X_GOAL


@pytest.mark.slow
@pytest.mark.parametrize("depth", [1.0, 0.75])
def test_full_throttle_drives_out_just_above_the_work_energy_threshold_and_stalls_just_below(depth):
    critical = terrain.straight_out_thrust(depth)  # 0.575 at full depth, 0.471 at 0.75
    assert drives_out(thrust_to_weight=1.02 * critical, depth_scale=depth)
    assert not drives_out(thrust_to_weight=0.98 * critical, depth_scale=depth)


def test_a_deeper_pit_needs_a_stronger_motor_to_drive_straight_out():
    thresholds = [terrain.straight_out_thrust(d) for d in (0.5, 0.75, 1.0, 1.5)]
    assert thresholds == sorted(thresholds)
    # The shallow pit is escapable with the paper's motor; the paper's pit is not.
    assert thresholds[0] < terrain.THRUST_TO_WEIGHT < thresholds[2]
    assert drives_out(depth_scale=0.5)


@pytest.mark.parametrize("thrust, mass_scale", [(0.4, 1.0), (0.25, 1.0), (0.6, 1.0), (0.4, 2.0), (0.4, 0.5)])
def test_the_tractive_force_on_flat_ground_follows_the_motor_and_the_payload(thrust, mass_scale):
    acceleration, _ = flat_ground_run(thrust_to_weight=thrust, mass_scale=mass_scale)
    force = thrust * (CHASSIS_MASS + WHEELS_MASS) * G  # of the unloaded weight: the motor is unchanged
    expected = force / ((CHASSIS_MASS * mass_scale + WHEELS_MASS + ROLLING_MASS) * G)
    assert acceleration == pytest.approx(expected, rel=0.02)


def test_tyres_grip_at_the_default_friction_and_spin_on_ice():
    _, grip_slip = flat_ground_run()
    ice, ice_slip = flat_ground_run(friction=0.1)
    assert grip_slip == pytest.approx(1.0, abs=0.02)
    # Coulomb: four driven tyres push with at most friction * weight, below the motor's 0.4.
    assert ice == pytest.approx(0.1 * (CHASSIS_MASS + WHEELS_MASS) / (CHASSIS_MASS + WHEELS_MASS + ROLLING_MASS), rel=0.1)
    assert ice_slip > 2.0  # the rims turn more than twice as fast as the rover moves


def test_on_a_slope_steeper_than_the_friction_angle_the_tyres_slide_down_at_full_throttle():
    # At x = -0.349 the slope is 0.5 (26.6 degrees): a motor of 0.6 of the weight climbs it
    # (more than sin(26.6 deg) = 0.447), but friction 0.3 lets the tyres push with at most
    # 0.3 cos(26.6 deg) = 0.27 of the weight, so they spin and the rover slides back.
    x0 = -math.pi / 9
    assert terrain.pit_slope(x0) == pytest.approx(0.5)
    speeds = {}
    for friction in (0.3, assets.TYRE_FRICTION):
        env = make(thrust_to_weight=0.6, friction=friction)
        env.reset(options={"x": x0})
        for _ in range(20):
            env.advance(PUSH_RIGHT)
        speeds[friction] = env.paper_state()[1]
    assert speeds[0.3] < 0.0 < speeds[assets.TYRE_FRICTION]


def test_the_deeper_pit_seats_the_rover_on_its_deeper_floor():
    shallow, deep = make(depth_scale=0.5), make(depth_scale=1.5)
    for env, depth in ((shallow, 0.5), (deep, 1.5)):
        env.reset()
        floor = env.scale * depth * terrain.pit_height(terrain.X_BOTTOM)
        # On the concave floor the chassis rides higher by the sagitta of its 0.3 m wheelbase.
        sagitta = depth * terrain.pit_curvature(terrain.X_BOTTOM) / env.scale * 0.15**2 / 2
        ride = env.model.body("chassis").pos[2]
        assert env.data.qpos[2] == pytest.approx(floor + ride + sagitta, abs=0.002)
        assert env.paper_state()[0] == pytest.approx(terrain.X_BOTTOM, abs=1e-4)


@pytest.mark.parametrize("options, message", [
    ({"thrust_to_weight": -0.1}, "thrust_to_weight must be in [0, 2]"),
    ({"friction": float("nan")}, "friction must be in"),
    ({"mass_scale": 10}, "mass_scale must be in [0.25, 4]"),
    ({"depth_scale": "deep"}, "depth_scale must be a number"),
    ({"trench_half_width": 0.2}, "trench_half_width must be in [0.24, 2]"),
    ({"trench_half_width": 0.6, "scale": 2.0}, "wider than the heightfield at S = 2"),
    ({"roughnes": 0.1}, "takes no option roughnes"),
    ({"roughness": 0.5}, "roughness must be in [0, 0.05]"),
    ({"obs_noise": -1}, "obs_noise must be in [0, 5]"),
    ({"randomize": "friction=1.5:0.5"}, "range must have low <= high"),
    ({"randomize": "friction=0:1"}, "friction must be in [0.01, 3], got 0.0"),
    ({"randomize": {"scale": (2, 4)}}, "randomize cannot draw 'scale'"),
    ({"randomize": "thrust_to_weight"}, "NAME=LOW:HIGH"),
])
def test_a_bad_physics_option_is_one_clear_error(options, message):
    with pytest.raises(ValueError, match=None) as caught:
        PitEscapeEnv.check_options(options)
    assert message in str(caught.value)


def random_throttle(env: PitEscapeEnv, seed: int, steps: int = 200) -> np.ndarray:
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    states = []
    for _ in range(steps):
        env.advance(int(rng.integers(3)))
        states.append(env.data.qpos.copy())
    return np.array(states)


@pytest.mark.slow
def test_roughness_lays_bumps_of_that_height_the_same_for_the_same_seed():
    env = make(roughness=0.01)
    smooth = make().model.hfield_data.copy()
    _, info = env.reset(seed=7)
    bumps = (env.model.hfield_data - smooth) * env.model.hfield_size[0, 2]
    assert np.std(bumps) == pytest.approx(0.01, rel=1e-3)  # metres
    assert np.array_equal(bumps[:terrain.PIT_NCOL], bumps[terrain.PIT_NCOL:])  # the profile is extruded
    env.reset(seed=7)
    assert np.array_equal((env.model.hfield_data - smooth) * env.model.hfield_size[0, 2], bumps)
    _, other = env.reset(seed=8)
    assert other["physics"]["bumps_seed"] != info["physics"]["bumps_seed"]
    assert np.array_equal(random_throttle(make(roughness=0.01), 3), random_throttle(make(roughness=0.01), 3))
    assert not np.array_equal(random_throttle(make(roughness=0.01), 3), random_throttle(make(), 3))


@pytest.mark.slow
def test_a_randomised_reset_builds_exactly_the_env_of_the_options_it_drew():
    ranges = {"thrust_to_weight": (0.3, 0.5), "friction": (0.5, 1.5), "mass_scale": (0.8, 1.5), "depth_scale": (0.8, 1.2)}
    env = make(randomize=ranges)
    _, info = env.reset(seed=11)
    drawn = info["physics"]
    assert set(drawn) == set(ranges) and all(low <= drawn[k] <= high for k, (low, high) in ranges.items())
    fixed = make(**drawn)
    assert env.physics == fixed.physics
    steps = []
    for e in (env, fixed):
        rng = np.random.default_rng(0)
        if e is fixed:
            e.reset(seed=11)
        steps.append([e.advance(int(rng.integers(3)))[0] for _ in range(100)] + e.data.qpos.tolist())
    assert steps[0] == steps[1]
    _, again = make(randomize=ranges).reset(seed=11)
    assert again["physics"] == drawn
    _, other = env.reset(seed=12)
    assert other["physics"] != drawn


def test_the_drawn_options_go_into_the_episodes_record():
    env = make(randomize="thrust_to_weight=0.35:0.45, roughness=0:0.005")
    recorder = TrajectoryRecorder()
    run_episode(env, PaperGrid(20), RockingPolicy(env), max_steps=50, learn=False, seed=5, recorder=recorder)
    assert recorder.physics == env.episode_physics() and set(recorder.physics) == {"thrust_to_weight", "roughness", "bumps_seed"}


@pytest.mark.slow
def test_sensor_noise_is_in_grid_cells_and_touches_neither_the_physics_nor_the_reward():
    noisy, clean = make(obs_noise=2.0), make()
    noisy.reset(seed=0)
    clean.reset(seed=0)
    errors, rewards = [], []
    for t in range(300):
        action = (PUSH_RIGHT, PUSH_LEFT)[(t // 40) % 2]
        sensed = noisy.sensed_state()
        errors.append(np.subtract(sensed, noisy.paper_state()) / NOISE_CELL)
        rewards.append((noisy.advance(action)[0], clean.advance(action)[0]))
        assert clean.sensed_state() == clean.paper_state()
    assert np.std(errors, axis=0) == pytest.approx([2.0, 2.0], rel=0.15)
    assert all(a == b for a, b in rewards)
    assert np.array_equal(noisy.data.qpos, clean.data.qpos)
