"""The minimum-time reference: the search's action sequence really escapes, in the known number of steps."""

from __future__ import annotations

import gymnasium as gym
import pytest

import selfrescue_mj  # noqa: F401
from selfrescue_mj.optimal import minimum_time_escape
from selfrescue_mj.terrain import X_BOTTOM


def steps_to_escape(sequence, x0):
    env = gym.make("selfrescue_mj/PaperMountainCar-v0")
    env.reset(options={"x": x0, "v": 0.0})
    for i, u in enumerate(sequence, start=1):
        _, _, terminated, _, _ = env.step(u + 1)
        if terminated:
            return i
    return None


@pytest.mark.parametrize("x0, known", [(X_BOTTOM, 103), (-0.5, 102)])
def test_minimum_time_sequence_escapes_in_the_known_time(x0, known):
    sequence = minimum_time_escape(x0, cells=1000)
    assert len(sequence) == known
    assert steps_to_escape(sequence, x0) == known  # replayed through the env, the same steps


def test_minimum_time_beats_pushing_along_the_motion():
    assert len(minimum_time_escape(X_BOTTOM, cells=500)) < 119


def heuristic_returns(policy, x0=X_BOTTOM, gamma=0.95):
    """Steps to escape and the heuristic reward's (undiscounted, discounted) return of ``policy(step, v)``."""
    env = gym.make("selfrescue_mj/PaperMountainCar-v0", reward="heuristic")
    env.reset(options={"x": x0, "v": 0.0})
    total = discounted = 0.0
    for i in range(1000):
        u = policy(i, env.unwrapped.paper_state()[1])
        _, reward, terminated, _, _ = env.step(u + 1)
        total += reward
        discounted += gamma**i * reward
        if terminated:
            return i + 1, total, discounted
    raise AssertionError("the policy did not escape")


def test_the_heuristic_reward_ranks_rocking_above_the_minimum_time_escape():
    # Why its learners settle about 16% slower than minimum time: the fastest escape pushes against
    # the motion before each turning point, steps that equation (4) scores -1, so by the heuristic's
    # own measure rocking is the better policy, discounted or not.
    fastest = minimum_time_escape(X_BOTTOM, cells=1000)
    steps, total, discounted = heuristic_returns(lambda i, v: fastest[i])
    rock_steps, rock_total, rock_discounted = heuristic_returns(lambda i, v: 1 if v >= 0 else -1)
    assert (steps, rock_steps) == (103, 119)
    assert rock_total > total and rock_discounted > discounted
