"""PitEscape as a Gymnasium env: spaces, contract with the wrappers, rewards, starts, episode end, rendering."""

from __future__ import annotations

import os
import subprocess
import sys

import gymnasium
import mujoco
import numpy as np
import pytest
from conftest import offscreen_gl
from gymnasium.utils.env_checker import check_env

import selfrescue_mj
from selfrescue_mj.core import rewards, terrain
from selfrescue_mj.envs.pit_escape import SCALE_RANGE, PitEscapeEnv

ENV_ID = "selfrescue_mj/PitEscape-v1"
PUSH_LEFT, COAST, PUSH_RIGHT = 0, 1, 2


@pytest.fixture(scope="module")
def env(rover_env):
    return rover_env


def rollout(env, seed, options, steps=60):
    obs, _ = env.reset(seed=seed, options=options)
    observations, infos = [obs], []
    actions = np.random.default_rng(seed).integers(0, 3, size=steps)
    for a in actions:
        obs, _, terminated, _, info = env.step(int(a))
        observations.append(obs)
        infos.append((info["paper_x"], info["paper_v"]))
        if terminated:
            break
    return np.array(observations), infos


def test_passes_gymnasium_env_checker():
    check_env(PitEscapeEnv(), skip_render_check=True)


@pytest.mark.slow
def test_make_wraps_it_in_the_papers_time_limit():
    env = gymnasium.make(ENV_ID)
    assert env.spec.max_episode_steps == selfrescue_mj.MAX_EPISODE_STEPS
    env.reset(seed=0)
    truncated = False
    for _ in range(selfrescue_mj.MAX_EPISODE_STEPS):
        _, _, terminated, truncated, _ = env.step(COAST)
        assert not terminated
    assert truncated
    env.close()


def test_same_seed_gives_the_same_trajectory(env):
    options = {"low": -0.6, "high": -0.4}
    first, second = rollout(env, 3, options), rollout(env, 3, options)
    assert np.array_equal(first[0], second[0]) and first[1] == second[1]
    other = rollout(env, 4, options)
    assert other[1][0] != first[1][0]  # and the start is drawn from the seed


def test_observations_are_finite_inside_the_box_and_not_simulator_buffers(env):
    obs, _ = env.reset()
    assert env.observation_space.is_bounded() and np.isfinite(env.observation_space.low).all()
    assert env.observation_space.contains(obs)
    before = obs.copy()
    env.step(PUSH_RIGHT)
    assert np.array_equal(obs, before)  # the step did not write into the earlier observation
    assert not np.shares_memory(obs, env.data.qpos) and not np.shares_memory(obs, env.data.qvel)


def test_actions_follow_mountain_car_order(env):
    assert env.action_space == gymnasium.spaces.Discrete(3)
    moved = {}
    for action in (PUSH_LEFT, COAST, PUSH_RIGHT):
        env.reset()
        for _ in range(10):
            _, _, _, _, info = env.step(action)
        moved[action] = info["paper_x"] - terrain.X_BOTTOM
    assert moved[PUSH_LEFT] < -0.01 and abs(moved[COAST]) < 1e-6 and moved[PUSH_RIGHT] > 0.01


def test_paper_state_is_chassis_x_over_s_and_dx_dt_times_dt_over_s_unclipped(env):
    env.reset(options={"x": -0.3, "v": -0.05})
    for _ in range(5):
        env.step(PUSH_LEFT)
    x, v = env.paper_state()
    assert isinstance(x, float) and isinstance(v, float)
    assert x == env.data.qpos[0] / env.scale
    assert v == env.data.qvel[0] * env.dt / env.scale
    assert env.dt == terrain.decision_period(env.scale) and env.scale == terrain.DEFAULT_SCALE
    unwrapped = gymnasium.make(ENV_ID).unwrapped
    assert unwrapped.dt == pytest.approx(0.0319275, rel=1e-5)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(rewards.REWARDS))
def test_reward_is_the_named_paper_reward_of_the_paper_transition(name):
    env = PitEscapeEnv(reward=name)
    env.reset(options={"x": -0.5, "v": 0.01})
    for action in (PUSH_RIGHT, PUSH_LEFT, COAST, PUSH_RIGHT):
        x, v = env.paper_state()
        _, reward, _, _, info = env.step(action)
        expected, terms = rewards.get_reward(name)(x, v, action - 1, info["paper_x"], info["paper_v"])
        assert reward == expected and sum(terms.values()) == reward
        assert all(info[key] == value for key, value in terms.items())


def test_unknown_reward_raises_value_error():
    with pytest.raises(ValueError, match="unknown reward"):
        PitEscapeEnv(reward="sparse")


def test_info_carries_the_paper_state_and_the_episode_outcome(env):
    _, info = env.reset()
    assert set(info) >= {"paper_x", "paper_v", "rescued", "failure"}
    _, _, terminated, truncated, info = env.step(COAST)
    assert (info["rescued"], info["failure"], terminated, truncated) == (False, None, False, False)


def test_reaching_the_goal_terminates_as_a_rescue_with_the_standard_reward_zero(env):
    env.reset(options={"x": 0.3, "v": 0.03})  # as fast as the crest lets a start be (|v| <= 0.0326 there)
    for _ in range(100):
        _, reward, terminated, truncated, info = env.step(PUSH_RIGHT)
        if terminated:
            break
    assert terminated and not truncated and info["rescued"] and info["failure"] is None
    assert info["paper_x"] >= terrain.X_GOAL and reward == 0.0


def test_failures_are_named_from_the_chassis_pose(env):
    env.reset()
    assert env.failure() is None
    q = env.data.qpos
    q[3:7] = (0.0, 1.0, 0.0, 0.0)  # rolled upside down
    assert env.failure() == "flipped"
    env.reset()
    q[1] = 2.0 * terrain.PIT_HALF_WIDTH * env.scale  # beside the heightfield
    assert env.failure() == "off_terrain"
    env.reset()
    q[3:7] = (0.0, 1.0, 0.0, 0.0)
    _, _, terminated, _, info = env.step(COAST)
    assert terminated and info["failure"] == "flipped" and not info["rescued"]


def test_reset_options_follow_start_state(env):
    _, info = env.reset(options={"x": -0.9, "v": 0.02})
    assert (info["paper_x"], info["paper_v"]) == pytest.approx((-0.9, 0.02), abs=1e-4)
    starts = [env.reset(seed=s, options={"low": -0.6, "high": -0.4})[1] for s in range(5)]
    assert all(-0.6 - 1e-4 <= i["paper_x"] <= -0.4 + 1e-4 and i["paper_v"] == 0.0 for i in starts)
    with pytest.raises(ValueError):
        env.reset(options={"x": 0.6})
    with pytest.raises(ValueError):
        env.reset(options={"speed": 0.0})


def test_another_scale_keeps_the_paper_units():
    env = PitEscapeEnv(scale=2.5)
    _, info = env.reset()
    assert env.dt == terrain.decision_period(2.5) and env.metadata["render_fps"] == round(1 / env.dt)
    assert (info["paper_x"], info["paper_v"]) == pytest.approx((terrain.X_BOTTOM, 0.0), abs=1e-6)
    env.close()


@pytest.mark.slow
def test_render_rgb_array_offscreen():
    """In a subprocess, because MuJoCo picks its GL backend (MUJOCO_GL) when it is first imported.
    Skipped only where no GL platform loads at all (``offscreen_gl``), never for a failing render."""
    reason = offscreen_gl()
    if reason is not None:
        pytest.skip(f"no offscreen OpenGL here: {reason}")
    code = (
        "from selfrescue_mj.envs.pit_escape import PitEscapeEnv\n"
        "env = PitEscapeEnv(render_mode='rgb_array', width=160, height=120, camera_name='track')\n"
        "env.reset(); frame = env.render(); env.close()\n"
        "print(frame.shape, frame.dtype, int(frame.std() > 5))\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                          env={**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")})
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["(120,", "160,", "3)", "uint8", "1"]
    assert PitEscapeEnv().render() is None  # render_mode None renders nothing


@pytest.mark.parametrize("action", [3, -1, 2.7, -0.5, "2", True, np.float64(1.0), None])
def test_an_action_outside_the_space_is_refused_by_name(env, action):
    env.reset()
    with pytest.raises(ValueError, match="action must be 0, 1 or 2"):
        env.step(action)


@pytest.mark.parametrize("scale", [SCALE_RANGE[0] - 0.01, SCALE_RANGE[1] + 0.01, float("inf"), float("nan"), 1e-6, "4", True])
def test_a_scale_outside_the_models_range_is_refused(scale):
    with pytest.raises(ValueError, match="scale"):
        PitEscapeEnv(scale=scale)


def test_a_reset_to_a_start_seen_before_restores_the_same_physics_to_the_bit():
    # The settled state of a start is kept and restored: a rollout after it must be the same one
    # a fresh env (which settles from scratch) gives.
    def rollout(env, x0):
        env.reset(options={"x": x0, "v": 0.01})
        for a in np.random.default_rng(0).integers(0, 3, size=80):
            env.step(int(a))
        state = np.empty(mujoco.mj_stateSize(env.model, mujoco.mjtState.mjSTATE_INTEGRATION))
        mujoco.mj_getState(env.model, env.data, state, mujoco.mjtState.mjSTATE_INTEGRATION)
        return state

    reused = PitEscapeEnv()
    for x0 in (-0.5, -0.3, -0.5):
        first = rollout(reused, x0)
    fresh = rollout(PitEscapeEnv(), -0.5)
    np.testing.assert_array_equal(first, fresh)
    assert -0.5 in reused._settled


def test_advance_is_step_without_the_observation():
    stepped, advanced = PitEscapeEnv(), PitEscapeEnv()
    for env in (stepped, advanced):
        env.reset(options={"x": -0.4, "v": 0.01})
    for action in np.random.default_rng(0).integers(0, 3, size=40):
        _, reward, terminated, _, info = stepped.step(int(action))
        assert advanced.advance(int(action)) == (reward, terminated, info)
    np.testing.assert_array_equal(stepped.data.qpos, advanced.data.qpos)
