"""The continuous-throttle twins, PaperMountainCarContinuous-v0 and PitEscapeContinuous-v1: Gymnasium's checker, u = -1, 0, +1 bit-identical to the discrete actions, the throttle's check and clipping, Gymnasium's continuous reward and equation (4) on a continuous u, and the twins' options."""

from __future__ import annotations

import math

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import selfrescue_mj
from selfrescue_mj.core import rewards
from selfrescue_mj.core.terrain import FORCE, X_BOTTOM
from selfrescue_mj.envs import (
    CONTINUOUS_ENV_IDS,
    CONTINUOUS_TWINS,
    PAPER_CONTINUOUS_ID,
    PAPER_ENV_ID,
    ROVER_CONTINUOUS_ID,
    ROVER_ENV_ID,
    continuous,
)
from selfrescue_mj.envs.paper_mountain_car import PaperMountainCarEnv
from selfrescue_mj.envs.paper_mountain_car_continuous import PaperMountainCarContinuousEnv
from selfrescue_mj.envs.pit_escape import PitEscapeEnv
from selfrescue_mj.envs.pit_escape_continuous import PitEscapeContinuousEnv


def trajectory(env_id: str, actions, seed: int = 7, options=None, **kwargs):
    """Every (observation bytes, reward, terminated, truncated, info) of ``actions`` from one reset."""
    env = gymnasium.make(env_id, **kwargs)
    obs, info = env.reset(seed=seed, options=options)
    out = [(obs.tobytes(), sorted((k, repr(v)) for k, v in info.items()))]
    for action in actions:
        obs, reward, terminated, truncated, info = env.step(action)
        out.append((obs.tobytes(), reward, terminated, truncated, sorted((k, repr(v)) for k, v in info.items()), env.unwrapped.paper_state()))
        if terminated or truncated:
            break
    env.close()
    return out


def rocking_then_random(n: int, seed: int) -> list[int]:
    """Discrete actions that rock for a while, then random ones: every action, and a rescue on the paper's car."""
    rng = np.random.default_rng(seed)
    return [2] * 30 + [0] * 40 + [2] * 60 + [0] * 50 + [2] * 120 + [int(a) for a in rng.integers(0, 3, n)]


# --- registration and Gymnasium's checker -----------------------------------------------------------
def test_both_are_registered_with_their_twins_time_limit_and_a_box_of_one_throttle():
    for discrete_id, continuous_id in CONTINUOUS_TWINS.items():
        spec = gymnasium.spec(continuous_id)
        assert spec.max_episode_steps == gymnasium.spec(discrete_id).max_episode_steps == selfrescue_mj.MAX_EPISODE_STEPS
    assert set(CONTINUOUS_ENV_IDS) == set(CONTINUOUS_TWINS.values())
    space = PaperMountainCarContinuousEnv().action_space
    assert space == gymnasium.spaces.Box(-1.0, 1.0, (1,), np.float32)


def test_the_paper_model_passes_gymnasiums_env_checker():
    check_env(gymnasium.make(PAPER_CONTINUOUS_ID).unwrapped)


@pytest.mark.slow
def test_the_rover_passes_gymnasiums_env_checker():
    check_env(gymnasium.make(ROVER_CONTINUOUS_ID).unwrapped, skip_render_check=True)


def test_the_continuous_envs_default_to_gymnasiums_continuous_reward_and_take_the_twins_options():
    assert PaperMountainCarContinuousEnv().reward_name == "continuous"
    assert PaperMountainCarContinuousEnv.OPTIONS is PaperMountainCarEnv.OPTIONS
    assert PitEscapeContinuousEnv.OPTIONS is PitEscapeEnv.OPTIONS
    env = PaperMountainCarContinuousEnv(force=0.002, randomize="gravity=0.002:0.003")
    _, info = env.reset(seed=1)
    assert env.force == 0.002 and 0.002 <= info["physics"]["gravity"] <= 0.003
    with pytest.raises(ValueError, match="force"):
        PaperMountainCarContinuousEnv(force=0.05)
    with pytest.raises(ValueError, match=r"unknown reward 'potential'; choose one of: .*heuristic_geq, continuous"):
        PaperMountainCarContinuousEnv(reward="potential")


# --- u = -1, 0, +1 are actions 0, 1, 2 to the bit ----------------------------------------------------
@pytest.mark.parametrize("reward", ["standard", "heuristic", "heuristic_geq", "energy_progress"])
def test_the_paper_models_full_throttle_and_coasting_are_the_discrete_actions_to_the_bit(reward):
    actions = rocking_then_random(300, seed=len(reward))
    discrete = trajectory(PAPER_ENV_ID, actions, reward=reward)
    throttles = trajectory(PAPER_CONTINUOUS_ID, [np.array([a - 1.0], dtype=np.float32) for a in actions], reward=reward)
    assert throttles == discrete
    assert discrete[-1][2]  # the rocking reached the goal: termination is compared too


def test_the_paper_models_twins_agree_from_a_given_start_and_under_other_physics():
    actions = rocking_then_random(200, seed=3)
    for options, physics in (({"x": -0.9, "v": 0.02}, {"force": 0.0015}), ({"low": -0.6, "high": -0.4}, {"randomize": "gravity=0.002:0.003"})):
        discrete = trajectory(PAPER_ENV_ID, actions, seed=11, options=options, reward="heuristic", **physics)
        throttles = trajectory(PAPER_CONTINUOUS_ID, [float(a - 1) for a in actions], seed=11, options=options, reward="heuristic", **physics)
        assert throttles == discrete


@pytest.mark.slow
@pytest.mark.parametrize("physics", [{}, {"motor": "dc"}, {"rolling_resistance": 0.02, "obs_noise": 0.5}])
def test_the_rovers_full_throttle_and_coasting_are_the_discrete_actions_to_the_bit(physics):
    actions = rocking_then_random(40, seed=5)[::4]  # every action, from the bottom, over some 100 decisions
    discrete = trajectory(ROVER_ENV_ID, actions, options={"x": X_BOTTOM, "v": 0.0}, reward="heuristic", **physics)
    throttles = trajectory(ROVER_CONTINUOUS_ID, [np.array([a - 1.0], dtype=np.float32) for a in actions],
                           options={"x": X_BOTTOM, "v": 0.0}, reward="heuristic", **physics)
    assert throttles == discrete
    assert len(discrete) == len(actions) + 1


# --- the throttle ----------------------------------------------------------------------------------
def test_a_throttle_between_scales_the_motors_push_and_one_beyond_full_is_clipped_to_it():
    def first_v(u):
        env = PaperMountainCarContinuousEnv()
        env.reset(seed=0)
        _, reward, *_ = env.step(u)
        return env.paper_state()[1], reward

    coast, _ = first_v(np.array([0.0], np.float32))
    for u in (0.25, -0.5, 0.75):
        assert math.isclose(first_v(np.array([u], np.float32))[0] - coast, u * FORCE, rel_tol=1e-9)
    assert first_v(np.array([5.0], np.float32)) == first_v(np.array([1.0], np.float32))
    assert first_v(-3.0) == first_v(-1.0)  # a plain float too, and the reward charges the clipped push
    assert first_v(-3.0)[1] == pytest.approx(-continuous.CONTROL_COST)


@pytest.mark.parametrize("action", [np.array([np.nan], np.float32), float("inf"), True, "1.0", np.array([0.1, 0.2], np.float32), [],
                                    None, 2, np.array([1]), np.int64(0)])
def test_an_action_that_is_not_one_finite_float_raises_naming_it(action):
    env = PaperMountainCarContinuousEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action must be one .*float u in \[-1, 1\]"):
        env.step(action)


def test_an_integer_action_is_refused_as_a_likely_discrete_index():
    env = PaperMountainCarContinuousEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="discrete action 0, 1 or 2: give u as a float"):
        env.step(0)


# --- the rewards -----------------------------------------------------------------------------------
def test_gymnasiums_continuous_reward_charges_the_squared_throttle_and_pays_100_at_the_goal():
    env = PaperMountainCarContinuousEnv()
    env.reset(seed=0, options={"x": 0.49, "v": 0.0})
    _, reward, terminated, _, info = env.step(np.array([0.0], np.float32))  # coasting on: no cost, no goal yet
    assert (reward, terminated) == (0.0, False)
    env.reset(seed=0, options={"x": -0.3, "v": 0.0})
    _, reward, terminated, _, info = env.step(np.array([0.5], np.float32))
    assert reward == pytest.approx(-0.1 * 0.25) and not terminated
    env.reset(seed=0, options={"x": 0.49, "v": 0.05})
    _, reward, terminated, _, info = env.step(np.array([-0.5], np.float32))
    assert terminated and info["rescued"]
    assert reward == pytest.approx(100.0 - 0.1 * 0.25)
    assert (info["reward_goal"], info["reward_control"]) == (100.0, pytest.approx(-0.025))
    assert reward == info["reward_goal"] + info["reward_control"]


def test_the_continuous_reward_is_refused_by_the_discrete_envs():
    with pytest.raises(ValueError, match="unknown reward 'continuous'"):
        PaperMountainCarEnv(reward="continuous")


@pytest.mark.parametrize("name", ["heuristic", "heuristic_geq"])
def test_equation_4_reads_a_continuous_throttle_by_the_sign_of_its_product_with_the_displacement(name):
    term = rewards.get_reward(name)
    # moving right (x grows), v >= 0: any push right, however weak, is along the motion: +2
    assert term(-0.5, 0.01, 0.01, -0.49, 0.011)[0] == term(-0.5, 0.01, 1.0, -0.49, 0.011)[0] == 2.0
    # moving left with v < 0: a weak push left is along it, +1; a weak push right is against it, -1
    assert term(-0.5, -0.01, -0.2, -0.51, -0.011)[0] == 1.0
    assert term(-0.5, -0.01, 0.2, -0.51, -0.011)[0] == -1.0
    # u = 0 exactly is coasting: the strict reading -1, the ">=" one +2 (v >= 0)
    assert term(-0.5, 0.01, 0.0, -0.49, 0.011)[0] == (-1.0 if name == "heuristic" else 2.0)


def test_the_paper_models_heuristic_reward_pays_a_weak_push_along_the_motion_as_a_full_one():
    rewards_by_u = {}
    for u in (0.05, 1.0, -0.05):
        env = PaperMountainCarContinuousEnv(reward="heuristic")
        env.reset(seed=0, options={"x": -0.3, "v": 0.02})  # moving right, v >= 0
        rewards_by_u[u] = env.step(np.array([u], np.float32))[1]
    assert rewards_by_u == {0.05: 2.0, 1.0: 2.0, -0.05: -1.0}


def test_rocking_on_the_continuous_twin_is_the_discrete_rocking_and_a_recorded_throttle_keeps_its_value():
    from selfrescue_mj.core.grid import PaperGrid
    from selfrescue_mj.core.trajectory import TrajectoryRecorder
    from selfrescue_mj.learners.rollout import run_episode
    from selfrescue_mj.training.policies import RockingPolicy

    steps = {}
    for env_id in (PAPER_ENV_ID, PAPER_CONTINUOUS_ID):
        env = gymnasium.make(env_id)
        recorder = TrajectoryRecorder()
        result = run_episode(env, PaperGrid(20), RockingPolicy(env), max_steps=1000, learn=False, options={"x": X_BOTTOM, "v": 0.0},
                             recorder=recorder)
        steps[env_id] = (result.steps, result.escaped, recorder.arrays()["u"].tolist())
        env.close()
    assert steps[PAPER_ENV_ID] == steps[PAPER_CONTINUOUS_ID]
    assert steps[PAPER_ENV_ID][:2] == (119, True)  # rocking's escape on equation (1)
    # A throttle between the actions is recorded as applied (clipped), with u = action - 1 as for the discrete ones.
    env = gymnasium.make(PAPER_CONTINUOUS_ID)
    env.reset(seed=0)
    recorder = TrajectoryRecorder()
    recorder.begin(env)
    for u in (0.6, -0.25, 3.0):
        _, reward, _, _, info = env.step(np.array([u], dtype=np.float32))
        recorder.record(env, np.array([u], dtype=np.float32), reward, info)
    arrays = recorder.arrays()
    env.close()
    np.testing.assert_allclose(arrays["u"], [0.6, -0.25, 1.0], rtol=1e-6)
    np.testing.assert_allclose(arrays["action"] - 1, arrays["u"])
