"""PaperMountainCar-v0 is equation (1) with Sutton & Barto's semantics, behind a checked Gymnasium API."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import selfrescue_mj  # noqa: F401  (registers the envs)
from selfrescue_mj.core.terrain import V_MAX, X_BOTTOM, X_GOAL, X_MIN

ENV_ID = "selfrescue_mj/PaperMountainCar-v0"


def make(**kwargs):
    return gym.make(ENV_ID, **kwargs)


def test_passes_gymnasium_env_checker():
    check_env(make().unwrapped, skip_render_check=True)


def test_spaces_are_the_papers():
    env = make()
    assert env.action_space == gym.spaces.Discrete(3)
    np.testing.assert_array_equal(env.observation_space.low, np.float32([X_MIN, -V_MAX]))
    np.testing.assert_array_equal(env.observation_space.high, np.float32([X_GOAL, V_MAX]))


@pytest.mark.slow
def test_transitions_equal_gymnasium_mountain_car_where_semantics_agree():
    ours, theirs = make().unwrapped, gym.make("MountainCar-v0").unwrapped
    rng = np.random.default_rng(0)
    compared = 0
    for _ in range(20000):
        x, v, a = rng.uniform(-1.2, 0.5), rng.uniform(-0.07, 0.07), int(rng.integers(3))
        ours.reset(options={"x": x, "v": v})
        theirs.reset()
        theirs.state = np.array([x, v])
        obs, *_ = ours.step(a)
        ref, *_ = theirs.step(a)
        x_next, v_next = ours.paper_state()
        if X_MIN < x_next < X_GOAL:  # inside the bounds the two semantics agree
            assert (x_next, v_next) == (float(theirs.state[0]), float(theirs.state[1]))
            np.testing.assert_array_equal(obs, ref)
            compared += 1
    assert compared > 15000


def test_left_bound_is_an_inelastic_wall():
    env = make().unwrapped
    env.reset(options={"x": -1.19, "v": -0.05})
    env.step(0)
    assert env.paper_state() == (X_MIN, 0.0)


def test_goal_terminates_and_caps_x_at_the_bound():
    env = make()
    env.reset(options={"x": 0.49, "v": 0.05})
    obs, _reward, terminated, truncated, info = env.step(2)
    assert terminated and not truncated and info["rescued"]
    assert obs[0] == np.float32(X_GOAL)


def rocking(v: float) -> int:
    """Push along the motion: u = +1 if v >= 0 else -1."""
    return 2 if v >= 0 else 0


def test_pushing_along_the_motion_escapes_from_the_bottom_in_119_steps():
    env = make()
    env.reset()
    for steps in range(1, 1001):
        _, _, terminated, truncated, _ = env.step(rocking(env.unwrapped.paper_state()[1]))
        if terminated or truncated:
            break
    assert terminated and steps == 119


def test_full_throttle_right_from_the_bottom_never_escapes():
    env = make(max_episode_steps=20000).unwrapped
    env.reset()
    highest = -np.inf
    for _ in range(20000):
        _, _, terminated, _, _ = env.step(2)
        assert not terminated
        highest = max(highest, env.paper_state()[0])
    assert highest < 0.0  # stalls on the steep part, well short of the crest at pi/6


def test_default_start_is_the_valley_bottom_at_rest():
    obs, _ = make().reset(seed=3)
    np.testing.assert_array_equal(obs, np.float32([X_BOTTOM, 0.0]))
    assert X_BOTTOM == pytest.approx(-math.pi / 6)


def test_reset_options_set_a_start_or_draw_from_a_range():
    env = make()
    obs, _ = env.reset(options={"x": -0.3, "v": 0.01})
    np.testing.assert_array_equal(obs, np.float32([-0.3, 0.01]))
    draws = [env.reset(seed=s, options={"low": -0.6, "high": -0.4})[0] for s in range(200)]
    xs = np.array([d[0] for d in draws])
    assert xs.min() >= -0.6 and xs.max() < -0.4 and xs.std() > 0.04
    assert all(d[1] == 0.0 for d in draws)
    assert env.reset(seed=7, options={"low": -0.6, "high": -0.4})[0][0] == draws[7][0]


@pytest.mark.parametrize("options", [{"x": 0.7}, {"v": 0.2}, {"low": -0.4, "high": -0.6}, {"x": 0.0, "low": -0.5}, {"speed": 1}])
def test_bad_reset_options_raise_a_clear_error(options):
    with pytest.raises(ValueError):
        make().reset(options=options)


def test_time_limit_is_1000_decisions_by_default_and_configurable():
    for limit in (1000, 37):
        env = make() if limit == 1000 else make(max_episode_steps=limit)
        env.reset()
        for steps in range(1, 2000):
            _, _, terminated, truncated, _ = env.step(1)
            if terminated or truncated:
                break
        assert truncated and not terminated and steps == limit


def test_unknown_reward_lists_the_valid_names():
    with pytest.raises(ValueError, match="standard, heuristic"):
        make(reward="shaped")


@pytest.mark.parametrize("reward, term", [("standard", "reward_time"), ("heuristic", "reward_heuristic")])
def test_info_carries_the_reward_term(reward, term):
    env = make(reward=reward)
    env.reset()
    _, r, _, _, info = env.step(2)
    assert info[term] == r


@pytest.mark.parametrize("action", [3, -1, 1e30, 2.7, -0.5, "2", True, np.float32(2.0)])
def test_an_action_outside_the_space_is_refused_by_name(action):
    env = make().unwrapped
    env.reset()
    with pytest.raises(ValueError, match="action must be 0, 1 or 2"):
        env.step(action)
    assert env.paper_state() == (X_BOTTOM, 0.0)  # and the state did not move


@pytest.mark.parametrize("action", [0, 1, 2, np.int64(2), np.int32(0)])
def test_integer_actions_of_python_or_numpy_type_are_taken(action):
    env = make().unwrapped
    env.reset()
    env.step(action)


def test_advance_is_step_without_the_observation():
    stepped, advanced = make().unwrapped, make().unwrapped
    for env in (stepped, advanced):
        env.reset(options={"x": -0.4, "v": 0.01})
    for action in np.random.default_rng(0).integers(0, 3, size=200):
        obs, reward, terminated, _, info = stepped.step(int(action))
        assert advanced.advance(int(action)) == (reward, terminated, info)
        assert tuple(obs) == tuple(np.float32(advanced.paper_state()))


def test_the_paper_models_constants_as_options_default_to_the_papers_and_are_checked():
    from selfrescue_mj.core import terrain

    actions = np.random.default_rng(2).integers(3, size=400).tolist()
    runs = []
    for kwargs in ({}, {"force": terrain.FORCE, "gravity": terrain.GRAVITY}):
        env = gym.make("selfrescue_mj/PaperMountainCar-v0", max_episode_steps=10**6, **kwargs).unwrapped
        env.reset()
        states = []
        for action in actions:
            env.advance(action)
            states.append(env.paper_state())
        runs.append(states)
    assert runs[0] == runs[1]
    for bad, message in (({"force": -0.001}, "force must be in [0, 0.005]"), ({"gravity": float("nan")}, "gravity must be in"),
                         ({"force": "strong"}, "force must be a number"), ({"friction": 1.0}, "takes no option friction")):
        with pytest.raises(ValueError) as caught:
            gym.make("selfrescue_mj/PaperMountainCar-v0", **bad)
        assert message in str(caught.value)


@pytest.mark.parametrize("gravity", [0.0025, 0.004])
def test_full_throttle_drives_out_of_equation_1_just_above_the_work_energy_threshold(gravity):
    from selfrescue_mj.core import terrain
    from selfrescue_mj.training.config import TrainConfig

    def drives_out(force: float) -> bool:  # full throttle from the bottom, given up when it rolls back
        config = TrainConfig(env_id="selfrescue_mj/PaperMountainCar-v0", env_kwargs={"force": force, "gravity": gravity})
        env = config.make_env().unwrapped
        try:
            env.reset(seed=config.seed, options={"x": terrain.X_BOTTOM, "v": 0.0})
            for _ in range(config.max_steps):
                _, terminated, info = env.advance(2)
                if terminated:
                    return bool(info["rescued"])
                if env.paper_state()[1] < 0.0:
                    return False
            return False
        finally:
            env.close()

    ratio = terrain.straight_out_thrust(paper=True)  # 0.725: along x, no plateau
    assert drives_out(1.03 * ratio * gravity) and not drives_out(0.97 * ratio * gravity)


def test_randomised_constants_are_drawn_per_reset_from_the_seed_and_reported():
    env = gym.make("selfrescue_mj/PaperMountainCar-v0", randomize="force=0.0008:0.0012,gravity=0.002:0.003").unwrapped
    _, info = env.reset(seed=3)
    drawn = info["physics"]
    assert 0.0008 <= drawn["force"] <= 0.0012 and 0.002 <= drawn["gravity"] <= 0.003
    assert (env.force, env.gravity) == (drawn["force"], drawn["gravity"]) and env.episode_physics() == drawn
    assert env.reset(seed=3)[1]["physics"] == drawn
    assert env.reset(seed=4)[1]["physics"] != drawn
    with pytest.raises(ValueError, match="cannot draw 'friction'"):
        gym.make("selfrescue_mj/PaperMountainCar-v0", randomize="friction=1:2")


def test_rgb_array_frames_show_the_car_where_it_is_and_another_mode_is_refused():
    from selfrescue_mj.envs.paper_mountain_car import FRAME

    env = gym.make(ENV_ID, render_mode="rgb_array")
    red = []
    for x in (-1.0, X_BOTTOM, 0.3):
        env.reset(seed=0, options={"x": x, "v": 0.0})
        frame = env.render()
        assert frame.shape == (*FRAME, 3) and frame.dtype == np.uint8
        red.append(np.argwhere((frame[..., 0] > 150) & (frame[..., 1] < 80)).mean(axis=0))  # the car's pixels
    assert red[0][1] < red[1][1] < red[2][1]  # left to right as x grows
    assert red[1][0] > red[0][0] and red[1][0] > red[2][0]  # and lowest at the bottom of the hill
    plain = gym.make(ENV_ID)
    plain.reset(seed=0)
    assert plain.render() is None
    with pytest.raises(ValueError, match="renders only rgb_array"):
        gym.make(ENV_ID, render_mode="ansi")  # ("human" Gymnasium serves itself, from rgb_array)
