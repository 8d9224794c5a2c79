"""The pit's profile as the one source says it: heights, slopes and curvatures that agree with each other, the plateau, the goal gate."""

from __future__ import annotations

import numpy as np
import pytest

from selfrescue_mj.core import terrain


def test_the_slope_and_curvature_are_the_profiles_derivatives_everywhere_the_rover_drives():
    xs = np.linspace(terrain.TERRAIN_X_MIN, terrain.TERRAIN_X_MAX, 2001)
    xs = xs[np.abs(xs - terrain.X_CREST) > 1e-3]  # the crest itself is where the second derivative jumps
    h = 1e-6
    for x in xs:
        x = float(x)
        slope = (terrain.pit_height(x + h) - terrain.pit_height(x - h)) / (2 * h)
        curvature = (terrain.pit_slope(x + h) - terrain.pit_slope(x - h)) / (2 * h)
        assert terrain.pit_slope(x) == pytest.approx(slope, abs=1e-6)
        assert terrain.pit_curvature(x) == pytest.approx(curvature, abs=1e-4)


def test_past_the_crest_the_pit_is_a_level_plateau_at_the_rims_height():
    for x in (terrain.X_CREST, 0.6, 0.8, terrain.TERRAIN_X_MAX):
        assert terrain.pit_slope(x) == 0.0 and terrain.pit_curvature(x) == 0.0
        assert terrain.pit_height(x) == terrain.height(terrain.X_CREST)
    assert terrain.pit_slope(0.0) == 1.0  # 45 degrees mid-wall


def test_along_applies_a_profile_to_each_point():
    xs = np.array([[-1.0, 0.0], [0.5, 0.9]])
    np.testing.assert_array_equal(terrain.along(terrain.pit_height, xs), [[terrain.pit_height(float(x)) for x in row] for row in xs])
    np.testing.assert_allclose(terrain.slope_array(xs.ravel()), [terrain.slope(float(x)) for x in xs.ravel()])


def test_the_goal_gate_stands_on_the_goal_line_across_the_trench():
    centre, half = terrain.goal_gate(4.0)
    assert centre[0] == 4.0 * terrain.X_GOAL and half[1] == terrain.TRENCH_HALF_WIDTH
    assert centre[2] - half[2] == pytest.approx(4.0 * terrain.pit_height(terrain.X_GOAL))  # its foot on the ground
