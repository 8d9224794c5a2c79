"""The paper's grid over (x, v) and the PaperState mapping."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import selfrescue_mj  # noqa: F401
from selfrescue_mj.terrain import V_MAX, X_GOAL, X_MIN
from selfrescue_mj.wrappers import GridObservation, PaperState


def grid(bins) -> GridObservation:
    return GridObservation(PaperState(gym.make("selfrescue_mj/PaperMountainCar-v0")), bins=bins)


def test_grid_has_n_by_n_cells_of_the_papers_size():
    g = grid(20)
    assert g.observation_space == gym.spaces.Discrete(400)
    xs, vs = g.centres()
    np.testing.assert_allclose(np.diff(xs), 1.7 / 20, rtol=1e-5)
    np.testing.assert_allclose(np.diff(vs), 0.14 / 20, rtol=1e-5)


def test_pair_of_bins_and_cell_numbering_is_x_major():
    g = grid((5, 3))
    assert g.observation_space.n == 15
    assert g.cell(X_MIN, -V_MAX) == 0
    assert g.cell(X_MIN, V_MAX) == 2
    assert g.cell(X_MIN + 1.7 / 5 + 1e-4, -V_MAX) == 3
    assert g.cell(X_GOAL, V_MAX) == 14


def test_edges_and_outside_values_clip_to_the_edge_cells():
    g = grid(10)
    assert g.cell(X_GOAL, V_MAX) == 99
    assert g.cell(5.0, 1.0) == 99
    assert g.cell(-5.0, -1.0) == 0
    assert g.cell(-5.0, 1.0) == 9


@pytest.mark.parametrize("bins", [1, 0, (3,), (2, 2, 2), 2.5])
def test_bad_bins_are_refused(bins):
    with pytest.raises(ValueError):
        grid(bins)


@settings(max_examples=300, deadline=None)
@given(
    nx=st.integers(2, 60),
    nv=st.integers(2, 60),
    cell_fraction=st.floats(0, 1, exclude_max=True),
)
def test_cell_centre_round_trips(nx, nv, cell_fraction):
    g = grid((nx, nv))
    cell = int(cell_fraction * nx * nv)
    x, v = g.cell_centre(cell)
    assert g.cell(x, v) == cell
    assert X_MIN < x < X_GOAL and -V_MAX < v < V_MAX


@settings(max_examples=300, deadline=None)
@given(x=st.floats(X_MIN, X_GOAL), v=st.floats(-V_MAX, V_MAX))
def test_a_state_lies_within_half_a_cell_of_its_cell_centre(x, v):
    g = grid(20)
    cx, cv = g.cell_centre(g.cell(x, v))
    assert abs(cx - x) <= 1.7 / 40 + 1e-6 and abs(cv - v) <= 0.14 / 40 + 1e-6


def test_paper_state_clips_to_the_papers_box_and_needs_paper_state():
    env = PaperState(gym.make("selfrescue_mj/PaperMountainCar-v0"))
    obs, _ = env.reset(options={"x": -0.5, "v": 0.0})
    np.testing.assert_array_equal(obs, np.float32([-0.5, 0.0]))
    with pytest.raises(TypeError, match="paper_state"):
        PaperState(gym.make("MountainCar-v0"))
