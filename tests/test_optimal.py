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
