"""The rover's physics against the paper's: thrust, stall, rest, energy, the rocking escape, no flips.

The pinned figures were measured on this model (mujoco 4.0.1) and are deterministic; their
tolerances leave room for a different CPU's floating point, not for a changed model.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from conftest import flat_ground_rover

from selfrescue_mj.core import terrain
from selfrescue_mj.envs.pit_escape import N_SUBSTEPS, PitEscapeEnv

PUSH_LEFT, COAST, PUSH_RIGHT = 0, 1, 2
WHEELS = ("front_left_wheel", "front_right_wheel", "rear_left_wheel", "rear_right_wheel")

STALL_X = -0.203
"""Highest paper x full throttle reaches from the bottom (equation 1: -0.240), after 48 decisions.
Higher than the paper's because a real slope pulls back with g sin(theta), not g tan(theta); lower
than the rigid rolling model's -0.194 (docs/VALIDATION.md) by the energy the tyres lose to slip.
(Pinned at -0.198 until the validation measured the model again; that was within the old tolerance,
0.005, of this.)"""
STALL_X_AT_S_2_5 = -0.188
"""The same at S = 2.5: the same rover is larger in a smaller pit."""
ROCKING_ESCAPE = 138
"""Decisions for "push along the motion" to escape from the bottom at rest (equation 1: 119; PitEscape-v0: 139)."""


def wheels_touching(env: PitEscapeEnv) -> int:
    """How many of the four tyres are in contact with anything."""
    ids = {env.model.geom(name).id for name in WHEELS}
    data = env.data
    return len({g for i in range(data.ncon) for g in (data.contact[i].geom1, data.contact[i].geom2) if g in ids})


@pytest.fixture(scope="module")
def env():
    e = PitEscapeEnv()
    yield e
    e.close()


@pytest.fixture(scope="module")
def rocking(env):
    """The "push along the motion" escape from the bottom: per decision (x, v, fewest tyres touching
    in any substep, longest run of substeps with none touching, chassis-to-terrain cosine)."""
    env.reset()
    rows = []
    for _ in range(400):
        x, v = env.paper_state()
        env.data.ctrl[0] = 1.0 if v >= 0 else -1.0
        fewest, airborne, longest = 4, 0, 0
        for _ in range(N_SUBSTEPS):
            mujoco.mj_step(env.model, env.data)
            touching = wheels_touching(env)
            fewest = min(fewest, touching)
            airborne = airborne + 1 if touching == 0 else 0
            longest = max(longest, airborne)
        x, v = env.paper_state()
        rows.append((x, v, fewest, longest, env.chassis_up_cosine()))
        if x >= terrain.X_GOAL:
            break
    return rows


def test_full_throttle_on_flat_ground_accelerates_at_four_tenths_of_g():
    model, data = flat_ground_rover()
    mujoco.mj_step(model, data, nstep=50)  # seat the tyres
    data.qvel[:] = 0.0
    data.ctrl[0] = 1.0
    seconds = 0.5
    mujoco.mj_step(model, data, nstep=round(seconds / model.opt.timestep))
    acceleration = data.qvel[0] / seconds
    # 0.394 g: the 1.6 % rolling inertia of the wheels; the issue allows 10 %.
    assert acceleration / 9.81 == pytest.approx(terrain.THRUST_TO_WEIGHT, rel=0.1)
    assert acceleration / 9.81 == pytest.approx(0.394, abs=0.003)


@pytest.mark.slow
def test_full_throttle_from_the_bottom_stalls_well_below_the_rim(env):
    env.reset()
    xs = []
    for _ in range(2000):
        _, _, terminated, _, info = env.step(PUSH_RIGHT)
        assert not terminated
        xs.append(info["paper_x"])
    assert max(xs) == pytest.approx(STALL_X, abs=0.002)
    assert float(terrain.pit_height(max(xs))) < float(terrain.pit_height(terrain.X_CREST)) - 0.5  # rim at +1/3


def test_coasting_at_rest_at_the_bottom_drifts_under_a_centimetre_in_ten_seconds(env):
    _, info = env.reset()
    x0 = info["paper_x"]
    for _ in range(round(10.0 / env.dt)):
        _, _, _, _, info = env.step(COAST)
    assert abs(info["paper_x"] - x0) * env.scale < 0.01


@pytest.mark.slow
@pytest.mark.parametrize("x0", [-0.9, -0.3, -0.1])
def test_released_at_rest_the_rover_never_rises_above_its_release_height(env, x0):
    env.reset(options={"x": x0})
    z0 = env.data.qpos[2]
    highest = max(env.step(COAST)[0][1] for _ in range(round(10.0 / env.dt)))
    assert highest <= z0 + 1e-4  # 0.1 mm: the tyres' compliance


def test_bottom_at_rest_maps_to_the_papers_start(env):
    _, info = env.reset()
    x, v = env.paper_state()
    # The column on X_BOTTOM makes the sampled valley symmetric, so the settled rover sits on it;
    # 1e-6 of a unit (4 micrometres) is far inside one grid cell (1.7 / 20) and one column (0.01).
    assert x == pytest.approx(terrain.X_BOTTOM, abs=1e-6)
    assert v == pytest.approx(0.0, abs=1e-9)
    assert (info["paper_x"], info["paper_v"]) == (x, v)


def test_pushing_along_the_motion_escapes_in_the_pinned_number_of_decisions(rocking):
    assert rocking[-1][0] >= terrain.X_GOAL
    assert len(rocking) == pytest.approx(ROCKING_ESCAPE, abs=3)


def test_no_flip_and_no_lost_contact_on_the_steepest_part_while_rocking_out(rocking):
    steep = [row for row in rocking if abs(row[0]) < 0.15]  # slope > 0.9, up to 45 degrees at x = 0
    assert steep and max(abs(row[1]) for row in steep) > 0.035  # it crosses at its highest speed there
    # The heightfield's edges can bounce all four tyres off for one 4 ms substep, never two.
    assert all(row[3] <= 1 for row in steep)
    assert min(row[4] for row in steep) > 0.99  # chassis square to the terrain
    # Past x = 0.3 the crest is convex enough that at 5 m/s the rover takes off (v^2 / R > g cos)
    # and crosses the goal line in the air, nose rising under the spinning wheels' reaction.
    airborne_finish = [row for row in rocking if row[0] > 0.3]
    assert min(row[4] for row in rocking if row[0] <= 0.3) > 0.98
    assert all(row[4] > 0.5 for row in airborne_finish)  # nowhere near flipping (0)


def test_no_flip_and_no_lost_contact_crossing_the_steepest_part_faster_than_rocking_gets(env):
    """From x = -0.2 at v = 0.06 (7.5 m/s; rocking out peaks at 0.058, at the bottom), full throttle.

    The tyres hop off the heightfield's edges for at most half a decision (4 substeps, 16 ms);
    past x = 0.15 the convex crest throws the rover into the air at this speed (v^2 / R > g cos).
    """
    env.reset(options={"x": -0.2, "v": 0.06})
    longest = airborne = 0
    while env.paper_state()[0] < terrain.X_GOAL:
        env.data.ctrl[0] = 1.0
        for _ in range(N_SUBSTEPS):
            mujoco.mj_step(env.model, env.data)
            steep = abs(env.data.qpos[0] / env.scale) < 0.15
            airborne = airborne + 1 if steep and wheels_touching(env) == 0 else 0
            longest = max(longest, airborne)
        if env.paper_state()[0] < 0.15:
            assert env.chassis_up_cosine() > 0.98
        assert env.failure() is None
    assert longest <= N_SUBSTEPS // 2


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore:.*PitEscape-v0 is out of date")
@pytest.mark.parametrize("env_id, turns", [("selfrescue_mj/PitEscape-v1", False), ("selfrescue_mj/PitEscape-v0", True)])
def test_random_throttle_turns_the_rover_in_v0s_trench_and_not_in_v1s(env_id, turns):
    # v0's defect: its trench was wider than the rover is long, and random throttle from the
    # bottom turned the rover sideways, where it stuck. v1's walls leave 15 mm beside each tyre.
    import gymnasium

    env = gymnasium.make(env_id, max_episode_steps=10**6, disable_env_checker=True).unwrapped
    env.reset(seed=1)
    rng = np.random.default_rng(1)
    headings = []
    for _ in range(1500):
        _, terminated, _ = env.advance(int(rng.integers(3)))
        headings.append(env.heading_degrees())
        assert not terminated
    mujoco.mj_kinematics(env.model, env.data)  # xmat lags mj_step's integration by a substep
    axis = env.data.body("chassis").xmat.reshape(3, 3)[:, 0]  # the heading, from MuJoCo's own rotation matrix
    assert headings[-1] == pytest.approx(math.degrees(math.atan2(abs(axis[1]), axis[0])), abs=1e-6)
    env.close()
    if turns:
        assert headings[-1] > 80.0  # stuck sideways
    else:
        assert max(headings) < 10.0  # 6.5 degrees at most in 5 seeds of 4000 decisions


def test_start_velocity_is_the_requested_paper_velocity(env):
    env.reset(options={"x": -0.6, "v": 0.03})
    x, v = env.paper_state()
    assert (x, v) == pytest.approx((-0.6, 0.03), abs=1e-4)  # settled within 0.4 mm of the request
    wheel_speed = env.data.qvel[env.model.joint("front_axle").dofadr[0]] + env.data.qvel[4]  # spin in the world
    radius = env.model.geom("front_left_wheel").size[0]
    along_track = math.hypot(env.data.qvel[0], env.data.qvel[2])
    assert wheel_speed * radius == pytest.approx(along_track, rel=0.05)  # rolling, not skidding


def test_another_scale_keeps_the_paper_dynamics_close(env):
    """S = 2.5: the same stall point within the tolerance, from the same paper start."""
    other = PitEscapeEnv(scale=2.5)
    other.reset()
    highest = max(other.step(PUSH_RIGHT)[4]["paper_x"] for _ in range(200))
    other.close()
    assert highest == pytest.approx(STALL_X_AT_S_2_5, abs=0.005)
    assert highest == pytest.approx(STALL_X, abs=0.02)  # close to S = 4's
    assert np.isfinite(highest)
