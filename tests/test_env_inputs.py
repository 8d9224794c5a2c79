"""Bad inputs to both envs (make's options, randomize's ranges, reset's start) are one clear ValueError; good ones unchanged."""

from __future__ import annotations

import re

import gymnasium as gym
import numpy as np
import pytest

from selfrescue_mj.core.terrain import X_BOTTOM
from selfrescue_mj.envs import PAPER_ENV_ID, ROVER_ENV_ID, ROVER_V0_ID, assets, paper_mountain_car, pit_escape, randomize
from selfrescue_mj.envs.paper_mountain_car import PaperMountainCarEnv
from selfrescue_mj.envs.pit_escape import PitEscapeEnv

NAN, INF = float("nan"), float("inf")
ENV_CLASSES = {PAPER_ENV_ID: PaperMountainCarEnv, ROVER_ENV_ID: PitEscapeEnv, ROVER_V0_ID: PitEscapeEnv}
NOT_NUMBERS = ["0.4", b"0.4", None, True, np.bool_(True), [0.4], np.array([0.4]), 1 + 0j]
"""Values that are not one real number: each is refused wherever a number is asked for."""


@pytest.fixture
def no_model(monkeypatch):
    """Building a MuJoCo model fails the test: a bad option must be refused before any is built."""
    def refuse(*args, **kwargs):
        raise AssertionError("a model was built before the bad option was refused")
    monkeypatch.setattr(assets, "load_pit", refuse)


def numeric_options(env_id: str) -> list[str]:
    return [name for name in ENV_CLASSES[env_id].OPTIONS if name != "randomize"]


def randomizable(env_id: str) -> tuple[str, ...]:
    return tuple(paper_mountain_car.PHYSICS_OPTIONS) if env_id == PAPER_ENV_ID else pit_escape.RANDOMIZABLE


# --- randomize's ranges -------------------------------------------------------------------------
@pytest.mark.parametrize("bounds", ["13", b"13", bytearray(b"13"), {1, 3}, (1, "3"), ("1", "3"), (True, 2), (1, None),
                                    (1, 2, 3), (1,), 1.5, None, (NAN, 1), (1, INF), (-INF, 1), (INF, INF),
                                    np.array([[1, 2], [3, 4]]), np.array(1.5), (1 + 0j, 2)],
                         ids=repr)
def test_a_range_that_is_not_a_pair_of_finite_numbers_is_refused_naming_it(bounds):
    with pytest.raises(ValueError) as caught:
        randomize.ranges({"friction": bounds})
    message = str(caught.value)
    assert "friction" in message and repr(bounds) in message and "pair of finite numbers" in message


@pytest.mark.parametrize("bounds", [(0.5, 1.5), [0.5, 1.5], np.array([0.5, 1.5]), (np.float64(0.5), np.float32(1.5)),
                                    (np.int64(1), 2), (1, 1)], ids=repr)
def test_a_pair_of_real_numbers_is_a_range_of_floats(bounds):
    got = randomize.ranges({"friction": bounds})
    assert got == {"friction": [float(bounds[0]), float(bounds[1])]}
    assert all(type(end) is float for end in got["friction"])


@pytest.mark.parametrize("text", ["friction=nan:1", "friction=0.5:inf", "friction=-inf:1", "friction=1:x", "friction=1:2:3"])
def test_a_text_range_that_is_not_two_finite_numbers_is_refused_naming_it(text):
    with pytest.raises(ValueError, match="randomize's friction must be a pair of finite numbers"):
        randomize.ranges(text)


def test_a_text_range_reads_as_the_same_floats_as_before():
    assert randomize.ranges(" friction = 0.5:1.5, mass_scale=1:2 ") == {"friction": [0.5, 1.5], "mass_scale": [1.0, 2.0]}


@pytest.mark.parametrize("text", ["friction=0.5:1,friction=2:2.5", "friction=0.5:1, mass_scale=1:2, friction =0.5:1"])
def test_a_name_given_twice_is_refused_naming_it(text):
    with pytest.raises(ValueError, match="randomize gives 'friction' twice"):
        randomize.ranges(text)


def test_a_range_without_a_name_is_refused():
    with pytest.raises(ValueError, match="NAME=LOW:HIGH"):
        randomize.ranges("=1:2")


@pytest.mark.parametrize("env_id", ENV_CLASSES)
def test_each_env_refuses_a_range_given_as_text_in_a_mapping(env_id, no_model):
    name = randomizable(env_id)[0]
    with pytest.raises(ValueError, match=f"randomize's {name} must be a pair of finite numbers .*'13'"):
        gym.make(env_id, randomize={name: "13"})
    with pytest.raises(ValueError, match=f"randomize gives '{name}' twice"):
        gym.make(env_id, randomize=f"{name}=0.001:0.001,{name}=0.002:0.002")


# --- make's numeric options ---------------------------------------------------------------------
@pytest.mark.parametrize("bad", [NAN, INF, -INF, *NOT_NUMBERS], ids=repr)
@pytest.mark.parametrize("env_id", ENV_CLASSES)
def test_every_numeric_option_refuses_what_is_not_a_finite_number_before_building_a_model(env_id, bad, no_model):
    for name in numeric_options(env_id):
        with pytest.raises(ValueError) as caught:
            gym.make(env_id, **{name: bad})
        assert name in str(caught.value), str(caught.value)


@pytest.mark.parametrize("env_id", ENV_CLASSES)
def test_every_randomizable_option_refuses_a_range_with_an_end_not_finite_before_building_a_model(env_id, no_model):
    for name in randomizable(env_id):
        for bounds in [(NAN, NAN), (0.0, INF), f"{name}=nan:1", f"{name}=-inf:inf"]:
            value = bounds if isinstance(bounds, str) else {name: bounds}
            with pytest.raises(ValueError, match=f"randomize's {name} must be a pair of finite numbers"):
                gym.make(env_id, randomize=value)


@pytest.mark.parametrize("bad", [NAN, INF, "480", 0, -5, 480.5, 480.0, True, None], ids=repr)
@pytest.mark.parametrize("name", ["width", "height"])
def test_the_frame_size_is_a_positive_integer_checked_before_building_a_model(name, bad, no_model):
    with pytest.raises(ValueError, match=f"{name} must be a positive integer .*got {re.escape(repr(bad))}"):
        gym.make(ROVER_ENV_ID, **{name: bad})


def test_a_numpy_frame_size_is_taken():
    env = PitEscapeEnv(width=np.int64(160), height=120)
    assert env._render_size == (160, 120) and all(type(n) is int for n in env._render_size)


# --- reset's start ------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def envs():
    made = {env_id: gym.make(env_id).unwrapped for env_id in (PAPER_ENV_ID, ROVER_ENV_ID)}
    yield made
    for env in made.values():
        env.close()


BAD_STARTS = [NAN, INF, -INF, "-0.5", *NOT_NUMBERS, np.array([[-0.5]]), 10**400]


@pytest.mark.parametrize("bad", BAD_STARTS, ids=repr)
@pytest.mark.parametrize("name", ["x", "v", "low", "high"])
@pytest.mark.parametrize("env_id", [PAPER_ENV_ID, ROVER_ENV_ID])
def test_a_start_value_that_is_not_a_finite_number_is_one_clear_error(envs, env_id, name, bad):
    options = {name: bad, **({"low": -0.6} if name == "high" else {"high": -0.4} if name == "low" else {})}
    with pytest.raises(ValueError) as caught:
        envs[env_id].reset(options=options)
    message = str(caught.value)
    assert message.startswith(f"reset option {name!r} must be a finite real number") and f"got {bad!r}" in message


@pytest.mark.parametrize("good", [np.float64(-0.5), np.array(-0.5), np.float32(-0.5), np.int64(0), 0], ids=repr)
@pytest.mark.parametrize("env_id", [PAPER_ENV_ID, ROVER_ENV_ID])
def test_a_numpy_start_is_the_same_start_as_its_float(envs, env_id, good):
    env = envs[env_id]
    obs, _ = env.reset(options={"x": good})
    expected, _ = env.reset(options={"x": float(good)})
    np.testing.assert_array_equal(obs, expected)


@pytest.mark.parametrize("options", ["x", [("x", -0.5)], 0.5])
def test_reset_options_that_are_not_a_mapping_are_refused(envs, options):
    with pytest.raises(ValueError, match="reset options must be a mapping"):
        envs[PAPER_ENV_ID].reset(options=options)


def test_the_default_start_is_unchanged(envs):
    for options in (None, {}):
        envs[PAPER_ENV_ID].reset(options=options)
        assert envs[PAPER_ENV_ID].paper_state() == (X_BOTTOM, 0.0)
        envs[ROVER_ENV_ID].reset(options=options)
        assert envs[ROVER_ENV_ID].paper_state() == pytest.approx((X_BOTTOM, 0.0), abs=1e-4)
