"""The reward table of equations (3) and (4) on hand-made transitions."""

from __future__ import annotations

import pytest

from selfrescue_mj.rewards import REWARDS, get_reward, heuristic, standard
from selfrescue_mj.terrain import X_MIN

# (x, v, u, x_next, v_next, expected heuristic reward, why)
HEURISTIC_TABLE = [
    (-0.5, 0.01, +1, -0.49, 0.01, 2.0, "push right, moving right"),
    (-0.5, 0.00, +1, -0.499, 0.001, 2.0, "v = 0 counts as the goal side (v >= 0)"),
    (-0.5, -0.01, -1, -0.51, -0.01, 1.0, "push left along a leftward motion"),
    (-0.5, 0.01, -1, -0.491, 0.009, -1.0, "push against the motion"),
    (-0.5, -0.01, +1, -0.509, -0.009, -1.0, "push right while moving left"),
    (-0.5, 0.01, 0, -0.49, 0.01, -1.0, "coasting (u = 0) is 'otherwise'"),
    (-0.5, -0.01, 0, -0.51, -0.01, -1.0, "coasting while moving left"),
    (X_MIN, 0.0, -1, X_MIN, 0.0, -1.0, "pinned against the wall: no displacement"),
    (-1.19, -0.02, -1, X_MIN, 0.0, 1.0, "hitting the wall while pushing into it still moved left"),
    (0.45, 0.06, +1, 0.5, 0.06, 2.0, "the goal step is rewarded like any other"),
]


@pytest.mark.parametrize("x, v, u, x_next, v_next, expected, why", HEURISTIC_TABLE, ids=[row[-1] for row in HEURISTIC_TABLE])
def test_heuristic_reward_table(x, v, u, x_next, v_next, expected, why):
    reward, terms = heuristic(x, v, u, x_next, v_next)
    assert reward == expected
    assert sum(terms.values()) == reward


@pytest.mark.parametrize(
    "x_next, expected", [(-0.5, -1.0), (0.4999, -1.0), (0.5, 0.0)], ids=["inside", "just short", "goal"]
)
def test_standard_reward_is_minus_one_until_the_goal(x_next, expected):
    for u in (-1, 0, 1):
        reward, terms = standard(0.45, 0.05, u, x_next, 0.05)
        assert reward == expected and terms == {"reward_time": expected}


def test_reward_lookup_by_name_and_unknown_names():
    assert set(REWARDS) == {"standard", "heuristic"}
    assert get_reward("heuristic") is heuristic
    with pytest.raises(ValueError, match="unknown reward 'potential'; choose one of: standard, heuristic"):
        get_reward("potential")
