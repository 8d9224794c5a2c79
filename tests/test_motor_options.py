"""The motor, rolling-resistance and heightfield options: v1 to the bit at their defaults, their physics otherwise.

``motor="dc"`` (torque falling linearly with wheel speed), ``motor_free_speed``,
``rolling_resistance`` (C_rr) and ``column_refine`` (finer heightfield) are keywords of
``gymnasium.make`` applied to the MjSpec (selfrescue_mj.envs.assets); ``info`` carries the
episode's energy account.
"""

from __future__ import annotations

import gymnasium
import mujoco
import numpy as np
import pytest
from conftest import flat_ground_rover

from selfrescue_mj.core import terrain
from selfrescue_mj.envs import ROVER_ENV_ID, assets
from selfrescue_mj.envs.pit_escape import V2_CANDIDATE, PitEscapeEnv
from selfrescue_mj.experiments.validation import contact_dissipation

PUSH_LEFT, COAST, PUSH_RIGHT = 0, 1, 2
G = terrain.STANDARD_GRAVITY
ROVER_MASS, ROLLING_MASS = 10.0, 0.16
"""rover.xml's mass and its wheels' rolling inertia as mass (4 * 0.4 * 0.1), kg."""
DEFAULTS = {"motor": "ideal", "motor_free_speed": terrain.DC_FREE_SPEED, "rolling_resistance": 0.0, "column_refine": 1,
            "tyre_damping": assets.TYRE_DAMPING}


def make(**physics) -> PitEscapeEnv:
    return gymnasium.make(ROVER_ENV_ID, max_episode_steps=10**6, **physics).unwrapped


def random_run(env: PitEscapeEnv, decisions: int = 300, seed: int = 3) -> np.ndarray:
    """qpos and qvel after each of ``decisions`` uniformly random decisions from the bottom."""
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    states = []
    for _ in range(decisions):
        env.advance(int(rng.integers(3)))
        states.append(np.concatenate([env.data.qpos, env.data.qvel]))
    return np.array(states)


def coasting_deceleration(**physics) -> float:
    """Deceleration over g of the rover rolling at 3 m/s on level ground, throttle off."""
    model, data = flat_ground_rover(**physics)
    mujoco.mj_step(model, data, nstep=50)  # seat the tyres
    data.qvel[:] = 0.0
    data.qvel[0] = 3.0
    for axle in assets.AXLES:
        data.qvel[model.joint(axle).dofadr[0]] = 3.0 / model.geom("front_left_wheel").size[0]
    mujoco.mj_step(model, data, nstep=10)
    start, steps = data.qvel[0], round(0.5 / model.opt.timestep)
    mujoco.mj_step(model, data, nstep=steps)
    return (start - data.qvel[0]) / (steps * model.opt.timestep) / G


@pytest.fixture(scope="module")
def v1_run():
    return random_run(make())


@pytest.mark.slow
def test_the_new_options_at_their_defaults_reproduce_v1_to_the_bit(v1_run):
    assert np.array_equal(random_run(make(**DEFAULTS)), v1_run)


def test_the_dc_motor_changes_the_trajectory(v1_run):
    dc = random_run(make(motor="dc"))
    assert not np.array_equal(dc, v1_run)
    assert np.isfinite(dc).all()


def test_the_dc_motors_torque_falls_linearly_with_wheel_speed_to_zero_at_its_free_speed():
    model, data = flat_ground_rover(motor="dc", motor_free_speed=150.0)
    mujoco.mj_step(model, data, nstep=50)
    data.ctrl[0] = 1.0
    speeds = []
    for _ in range(8):
        mujoco.mj_step(model, data, nstep=300)
        mujoco.mj_forward(model, data)  # sensors and forces of the current state
        speed = data.sensor("wheel_speed").data[0]
        torque = model.actuator_gear[0, 0] * data.actuator_force[0]
        assert torque == pytest.approx(model.actuator_gear[0, 0] * (1.0 - speed / 150.0), rel=1e-6, abs=1e-9)
        speeds.append(speed)
    assert speeds == sorted(speeds) and 130.0 < speeds[-1] < 150.0  # approaching, never passing, the free speed


def test_coasting_with_the_dc_motor_opens_the_circuit_and_pushing_closes_it():
    env = make(motor="dc")
    env.reset(options={"x": -0.6, "v": 0.03})
    env.advance(COAST)
    mujoco.mj_forward(env.model, env.data)
    assert env.data.actuator_force[0] == 0.0  # no back-EMF braking while coasting
    env.advance(PUSH_RIGHT)
    mujoco.mj_forward(env.model, env.data)
    wheel = env.data.sensor("wheel_speed").data[0]
    assert env.data.actuator_force[0] == pytest.approx(1.0 - wheel / terrain.DC_FREE_SPEED, rel=1e-6)


def test_the_energy_account_is_the_motors_work_and_the_dc_motors_electrical_energy():
    for motor in ("ideal", "dc"):
        env = make(motor=motor)
        _, info = env.reset()
        assert info["motor_work"] == 0.0
        start = env.data.qpos[[env.model.joint(a).qposadr[0] for a in assets.AXLES]].mean()
        for _ in range(20):
            _, _, info = env.advance(PUSH_RIGHT)
        turned = env.data.qpos[[env.model.joint(a).qposadr[0] for a in assets.AXLES]].mean() - start
        stall = env.model.actuator_gear[0, 0]
        if motor == "ideal":
            assert info["motor_work"] == pytest.approx(stall * turned, rel=1e-12)  # constant torque times the turn
            assert "electrical_energy" not in info
        else:
            assert 0.0 < info["motor_work"] < stall * turned  # the torque fell as the wheels sped up
            # Electrical = mechanical + copper loss (torque^2 * free speed / stall torque > 0).
            assert info["electrical_energy"] > info["motor_work"]
        _, info = env.reset()
        assert info["motor_work"] == 0.0


@pytest.mark.slow
def test_the_dc_motors_rocking_escape_is_slower_the_lower_its_free_speed():
    def rocking_escape(**physics) -> int:
        env = make(**physics)
        env.reset()
        for decision in range(1, 1001):
            _, v = env.paper_state()
            _, terminated, info = env.advance(PUSH_RIGHT if v >= 0 else PUSH_LEFT)
            if terminated:
                assert info["rescued"]
                return decision
        return 1001

    ideal, fast, slow = rocking_escape(), rocking_escape(motor="dc", motor_free_speed=400.0), rocking_escape(motor="dc", motor_free_speed=100.0)
    assert ideal < fast < slow  # 138, 145, 296


@pytest.mark.parametrize("crr, mass_scale", [(0.02, 1.0), (0.1, 1.0), (0.05, 2.0)])
def test_rolling_resistance_decelerates_a_coasting_rover_by_c_rr_times_g(crr, mass_scale):
    mass = 9.6 * mass_scale + 0.4
    assert coasting_deceleration(rolling_resistance=crr, mass_scale=mass_scale) == pytest.approx(
        crr * mass / (mass + ROLLING_MASS), rel=0.01)
    assert coasting_deceleration() < 1e-5


def test_rolling_resistance_shortens_each_swing():
    swings = {}
    for crr in (0.0, 0.02):
        env = make(rolling_resistance=crr)
        env.reset(options={"x": -0.2})
        swings[crr] = min(env.advance(COAST)[2]["paper_x"] for _ in range(60))
    assert swings[0.02] > swings[0.0] + 0.01  # -0.820 against -0.837


def test_a_finer_heightfield_keeps_the_profile():
    fine, nominal = assets.load_pit(column_refine=2), assets.load_pit()
    assert fine.hfield_ncol[0] == 2 * nominal.hfield_ncol[0] - 1
    assert np.array_equal(fine.hfield_size, nominal.hfield_size)
    assert np.array_equal(fine.hfield_data.reshape(2, -1)[:, ::2], nominal.hfield_data.reshape(2, -1))
    env = make(column_refine=2)
    env.reset()
    assert env.paper_state()[0] == pytest.approx(terrain.X_BOTTOM, abs=1e-6)


@pytest.mark.parametrize("options, message", [
    ({"motor": "diesel"}, "motor must be one of ideal, dc"),
    ({"motor_free_speed": 0.0}, "motor_free_speed must be in [10, 2000]"),
    ({"rolling_resistance": -0.01}, "rolling_resistance must be in [0, 0.3]"),
    ({"column_refine": 1.5}, "column_refine must be a whole number"),
    ({"randomize": "column_refine=1:2"}, "randomize cannot draw 'column_refine'"),
])
def test_a_bad_motor_or_contact_option_is_one_clear_error(options, message):
    with pytest.raises(ValueError) as caught:
        PitEscapeEnv.check_options(options)
    assert message in str(caught.value)


@pytest.mark.slow
def test_the_v2_candidates_damped_tyres_stop_full_throttles_slip():
    v1, v2 = (contact_dissipation(terrain.X_BOTTOM, 1.5, 1.0, **physics) for physics in ({}, V2_CANDIDATE))
    assert -v1["tangential"] > 0.4 * v1["motor_work"]  # v1: over half the motor's work is slip heat
    assert -v2["tangential"] < 0.05 * v2["motor_work"]
    assert make(**V2_CANDIDATE).model.geom("front_left_wheel").solref[1] == -V2_CANDIDATE["tyre_damping"]
