"""The reward table of equations (3) and (4) on hand-made transitions."""

from __future__ import annotations

import itertools

import pytest

from selfrescue_mj.core.rewards import ENERGY_SCALE, PROGRESS_SCALE, REWARDS, get_reward, mechanical_energy
from selfrescue_mj.core.terrain import X_BOTTOM, X_GOAL, X_MIN

standard, heuristic, energy, energy_progress = (REWARDS[name] for name in ("standard", "heuristic", "energy", "energy_progress"))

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
    assert set(REWARDS) == {"standard", "heuristic", "energy", "energy_progress", "heuristic_geq"}
    assert get_reward("heuristic") is heuristic
    with pytest.raises(ValueError, match="unknown reward 'potential'; choose one of: standard, heuristic, energy, energy_progress, heuristic_geq"):
        get_reward("potential")


def test_energy_reward_is_the_standard_reward_plus_the_energy_gain():
    reward, terms = energy(-0.5, 0.01, 1, -0.49, 0.011)
    assert terms["reward_time"] == -1.0
    assert terms["reward_energy"] > 0  # climbing and speeding up gains energy
    assert reward == pytest.approx(sum(terms.values()))
    # rising from the bottom at rest to the rim at rest earns exactly ENERGY_SCALE
    gap = mechanical_energy(X_GOAL, 0.0) - mechanical_energy(X_BOTTOM, 0.0)
    _, terms = energy(X_BOTTOM, 0.0, 0, X_GOAL, 0.0)
    assert terms["reward_energy"] == pytest.approx(ENERGY_SCALE) and gap > 0


def test_energy_shaping_telescopes_so_a_loop_earns_nothing():
    states = [(-0.5, 0.0), (-0.45, 0.02), (-0.6, -0.03), (-0.5, 0.0)]
    total = sum(energy(x, v, 0, xn, vn)[1]["reward_energy"] for (x, v), (xn, vn) in itertools.pairwise(states))
    assert total == pytest.approx(0.0, abs=1e-9)
    shaping = sum(r - t["reward_time"] for r, t in (energy_progress(x, v, 0, xn, vn) for (x, v), (xn, vn) in itertools.pairwise(states)))
    assert shaping == pytest.approx(0.0, abs=1e-9)


def test_energy_progress_is_the_energy_reward_plus_progress_toward_the_goal():
    for u in (-1, 0, 1):
        for (x, v, xn, vn) in [(-0.5, 0.01, -0.49, 0.011), (-0.6, -0.02, -0.62, -0.021), (-1.2, 0.0, -1.2, 0.0)]:
            reward, terms = energy_progress(x, v, u, xn, vn)
            base, base_terms = energy(x, v, u, xn, vn)
            assert terms == {**base_terms, "reward_progress": pytest.approx(PROGRESS_SCALE * (xn - x))}
            assert reward == pytest.approx(sum(terms.values())) and reward == pytest.approx(base + PROGRESS_SCALE * (xn - x))
    # At the bottom at rest the energy term cannot tell left from right; the progress term can.
    right, left = energy_progress(X_BOTTOM, 0.0, 1, X_BOTTOM + 0.001, 0.001), energy_progress(X_BOTTOM, 0.0, -1, X_BOTTOM - 0.001, -0.001)
    assert right[1]["reward_energy"] == pytest.approx(left[1]["reward_energy"], rel=1e-3)
    assert right[0] > left[0]


@pytest.mark.parametrize("name", sorted(REWARDS))
def test_every_reward_is_the_sum_of_its_terms_in_order(name):
    reward = REWARDS[name]
    total, terms = reward(-0.4, 0.02, 1, -0.38, 0.021)
    assert list(terms) == [f"reward_{key}" for key, _ in reward.terms]
    running = 0.0
    for value in terms.values():
        running += value
    assert total == running  # the same float sum, to the bit
