"""The paper's grid over (x, v), the fast grid against Gymnasium's, and the PaperState mapping."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import selfrescue_mj  # noqa: F401
from selfrescue_mj.core.grid import MAX_CELLS, PaperGrid
from selfrescue_mj.core.terrain import V_MAX, X_GOAL, X_MIN
from selfrescue_mj.envs.wrappers import GridObservation, PaperState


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


@pytest.mark.parametrize("bins", [1, 0, (3,), (2, 2, 2), 2.5, True, (MAX_CELLS, 2)])
def test_bad_bins_are_refused(bins):
    with pytest.raises(ValueError):
        grid(bins)


def _float32_neighbours(edge) -> list[float]:
    """Floats around a float32 edge where float32 rounding decides the cell: the edge, its float32
    neighbours, and the float64 midpoints between them with the floats either side."""
    points = []
    f = np.float32(edge)
    for step in (-2, -1, 0, 1, 2):
        g = f
        for _ in range(abs(step)):
            g = np.nextafter(g, np.float32(np.inf if step > 0 else -np.inf))
        below = np.nextafter(g, np.float32(-np.inf))
        mid = (float(g) + float(below)) / 2.0
        points += [float(g), mid, float(np.nextafter(mid, np.inf)), float(np.nextafter(mid, -np.inf))]
    return points


@pytest.mark.slow
@pytest.mark.parametrize("bins", [(20, 20), (10, 10), (5, 3), (13, 17), (80, 80), (2, 2)])
def test_fast_grid_places_every_state_as_gymnasiums_wrapper_does(bins):
    wrapper, fast = grid(bins), PaperGrid(bins)
    for x_edge in fast.edges[0]:
        for x in _float32_neighbours(x_edge):
            assert fast.cell(x, 0.01) == wrapper.cell(x, 0.01), (bins, x)
    for v_edge in fast.edges[1]:
        for v in _float32_neighbours(v_edge):
            assert fast.cell(-0.3, v) == wrapper.cell(-0.3, v), (bins, v)
    rng = np.random.default_rng(sum(bins))
    for x, v in zip(rng.uniform(-1.6, 0.9, 3000), rng.uniform(-0.1, 0.1, 3000), strict=True):
        assert fast.cell(float(x), float(v)) == wrapper.cell(x, v)
    for x, v in ((np.inf, np.inf), (-np.inf, -np.inf), (np.nan, 0.0)):
        assert fast.cell(x, v) == wrapper.cell(x, v)


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore:overflow encountered in cast")  # the wrapper's float32 cast of huge floats
@settings(max_examples=500, deadline=None)
@given(x=st.floats(allow_nan=False), v=st.floats(allow_nan=False))
def test_fast_grid_agrees_with_the_wrapper_on_any_float(x, v):
    assert PaperGrid(20).cell(x, v) == grid(20).cell(x, v)


@pytest.mark.parametrize("cell", [-1, 400, 400.5, True])
def test_a_cell_outside_the_grid_has_no_centre(cell):
    with pytest.raises(ValueError, match="outside the grid"):
        PaperGrid(20).cell_centre(cell)


@settings(max_examples=300, deadline=None)
@given(
    nx=st.integers(2, 60),
    nv=st.integers(2, 60),
    cell_fraction=st.floats(0, 1, exclude_max=True),
)
@pytest.mark.slow
def test_cell_centre_round_trips(nx, nv, cell_fraction):
    g = grid((nx, nv))
    cell = int(cell_fraction * nx * nv)
    x, v = g.cell_centre(cell)
    assert g.cell(x, v) == cell
    assert X_MIN < x < X_GOAL and -V_MAX < v < V_MAX


@pytest.mark.slow
@settings(max_examples=300, deadline=None)
@given(x=st.floats(X_MIN, X_GOAL), v=st.floats(-V_MAX, V_MAX))
def test_a_state_lies_within_half_a_cell_of_its_cell_centre(x, v):
    g = grid(20)
    cx, cv = g.cell_centre(g.cell(x, v))
    assert abs(cx - x) <= 1.7 / 40 + 1e-6 and abs(cv - v) <= 0.14 / 40 + 1e-6


def test_paper_state_clips_to_the_papers_box_and_needs_sensed_state():
    env = PaperState(gym.make("selfrescue_mj/PaperMountainCar-v0"))
    obs, _ = env.reset(options={"x": -0.5, "v": 0.0})
    np.testing.assert_array_equal(obs, np.float32([-0.5, 0.0]))
    # A rover's mapped state can leave the box (its end wall stops it at x = -1.15, but a fast
    # rover passes v = 0.07 on the plateau): the observation stays inside.
    env.unwrapped.sensed_state = lambda: (-1.5, 0.2)
    assert env.observation(None).tolist() == pytest.approx([X_MIN, V_MAX])
    env.unwrapped.sensed_state = lambda: (0.9, -0.3)
    assert env.observation(None).tolist() == pytest.approx([X_GOAL, -V_MAX])
    with pytest.raises(TypeError, match="sensed_state"):
        PaperState(gym.make("MountainCar-v0"))
