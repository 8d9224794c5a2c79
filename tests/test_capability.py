"""The capability maps: every policy in every cell, resumable, with boundaries that match the physics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from selfrescue_mj import capability, terrain
from selfrescue_mj.config import TrainConfig
from selfrescue_mj.sweeps.backends import LocalBackend


def test_the_bisected_straight_out_boundary_is_the_work_energy_threshold():
    # Full throttle from the bottom on the nominal tyres: the bisection's motor against
    # terrain.straight_out_thrust (0.575; the chassis' own path makes the rover's 0.572).
    found = capability.boundary(capability.MAPS["motor_surface"], "full_throttle", 1.5, capability.BRACKETS["thrust_to_weight"], 1000)
    assert found == pytest.approx(terrain.straight_out_thrust(), abs=0.01)


def test_rocking_escapes_with_a_weaker_motor_than_driving_straight_out():
    grid = capability.MAPS["motor_surface"]
    straight = capability.boundary(grid, "full_throttle", 1.5, capability.BRACKETS["thrust_to_weight"], 1000)
    rocking = capability.boundary(grid, "rocking", 1.5, capability.BRACKETS["thrust_to_weight"], 1000)
    assert rocking < terrain.THRUST_TO_WEIGHT < straight  # the paper's motor is between the two


def test_full_throttle_gives_up_at_the_stall_and_escapes_with_a_strong_motor():
    weak = TrainConfig(**capability.BASE, env_kwargs={"thrust_to_weight": 0.4})
    strong = TrainConfig(**capability.BASE, env_kwargs={"thrust_to_weight": 0.8})
    assert capability.full_throttle_escape(weak) == (False, weak.max_steps)
    escaped, decisions = capability.full_throttle_escape(strong)
    assert escaped and decisions < 100


def _square(x: int) -> int:
    return x * x


def test_the_local_backend_maps_any_importable_function_over_workers():
    assert sorted(LocalBackend(2).map(_square, [1, 2, 3, 4])) == [1, 4, 9, 16]
    assert list(LocalBackend(1).map(_square, [3])) == [9]


@pytest.mark.slow
def test_a_quick_map_measures_every_policy_in_every_cell_and_resumes(tmp_path):
    backend = LocalBackend(2)
    result = capability.capability("pit_load", tmp_path, backend, quick=True, progress=False)
    grid = capability._map("pit_load", quick=True)
    summaries = capability.cell_summaries(result, np.random.default_rng(0))
    for policy in capability.POLICIES:
        for cell in grid.cells():
            assert (policy, cell["depth_scale"], cell["mass_scale"]) in summaries
    evaluations = (tmp_path / "pit_load" / "evaluations.csv").read_bytes()
    again = capability.capability("pit_load", tmp_path, backend, quick=True, progress=False)
    assert (tmp_path / "pit_load" / "evaluations.csv").read_bytes() == evaluations  # nothing run twice
    assert len(again["rows"]) == len(result["rows"])
    # Full throttle and rocking are rules: the light rover in the shallow pit drives straight out.
    light = summaries[("full_throttle", 0.75, 0.5)]
    assert light["bottom_escaped"] == 1 and light["bottom"] < 100
    # Boundaries bisected on the payload: full throttle gives out at a lighter load than rocking.
    points = {(p["rule"], p["other"]): p["value"] for p in result["boundaries"]}
    assert points[("full_throttle", 1.0)] < points[("rocking", 1.0)]
    paths = capability.draw(result, summaries, tmp_path / "figures")
    assert [p.suffix for p in paths] == [".png", ".svg"] and paths[0].read_bytes()[:4] == b"\x89PNG"
    table = capability.table(result, summaries)
    assert sum(line.startswith("**") for line in table) == len(capability.POLICIES)
    assert not any(math.isnan(s["success"]) for s in summaries.values())
    from selfrescue_mj.capability_text import write_capability

    page = write_capability(tmp_path / "docs", {"pit_load": result}, None, {"capability_pit_load"}, quick=True, machine="here",
                            seconds=1.0).read_text()
    assert "## pit depth against payload" in page and "figures/capability_pit_load.png" in page
    assert f"Of {len(grid.cells())} cells, each gets out" in page and "| 1 | " in page  # the boundary row at depth 1
