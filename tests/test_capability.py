"""The capability maps: every policy in every cell, resumable, with escape windows that match the physics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from selfrescue_mj.core import terrain
from selfrescue_mj.experiments import capability
from selfrescue_mj.experiments.sweeps.backends import LocalBackend
from selfrescue_mj.training.config import TrainConfig


@pytest.mark.slow
def test_full_throttles_window_opens_at_the_work_energy_threshold_and_closes_where_the_rover_flips():
    # On the nominal tyres: the least motor that drives out against terrain.straight_out_thrust
    # (0.575; the chassis' own path makes the rover's 0.573); the strongest in the flips' chaotic
    # band, 0.83 to 0.94, where a motor 0.005 stronger may or may not flip the rover.
    grid = capability.MAPS["motor_surface"]
    found = capability.window(grid, "full_throttle", 1.5, capability.BRACKETS["thrust_to_weight"], 1000)
    assert found["found"] and found["low"] == pytest.approx(terrain.straight_out_thrust(), abs=0.01)
    assert 0.82 < found["high"] < 0.95


@pytest.mark.slow
def test_rocking_gets_out_with_a_weaker_motor_than_driving_straight_out_and_not_on_ice():
    grid = capability.MAPS["motor_surface"]
    rocking = capability.window(grid, "rocking", 1.5, capability.BRACKETS["thrust_to_weight"], 1000)
    assert rocking["low"] < terrain.THRUST_TO_WEIGHT < terrain.straight_out_thrust()  # the paper's motor is between the two
    ice = capability.window(grid, "rocking", 0.05, capability.BRACKETS["thrust_to_weight"], 1000)
    assert not ice["found"]


def test_full_throttle_gives_up_at_the_stall_and_escapes_with_a_strong_motor():
    weak = TrainConfig(**capability.BASE, env_kwargs={"thrust_to_weight": 0.4})
    strong = TrainConfig(**capability.BASE, env_kwargs={"thrust_to_weight": 0.8})
    assert capability.full_throttle_escape(weak) == (False, weak.max_steps)
    escaped, decisions = capability.full_throttle_escape(strong)
    assert escaped and decisions < 100


def _square(x: int) -> int:
    return x * x


@pytest.mark.slow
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
    # Windows along the payload: full throttle gives out at a lighter load than rocking.
    windows = {(w["rule"], w["other"]): w for w in result["windows"]}
    assert windows[("full_throttle", 1.0)]["high"] <= windows[("rocking", 1.0)]["high"]
    paths = capability.draw(result, summaries, tmp_path / "figures")
    assert [p.suffix for p in paths] == [".png", ".svg"] and paths[0].read_bytes()[:4] == b"\x89PNG"
    table = capability.table(result, summaries)
    assert sum(line.startswith("**") for line in table) == len(capability.POLICIES)
    assert not any(math.isnan(s["success"]) for s in summaries.values())
    from selfrescue_mj.reports.capability import write_capability

    page = write_capability(tmp_path / "docs", {"pit_load": result}, None, {"capability_pit_load"}, quick=True, machine="here",
                            seconds=1.0).read_text()
    assert "## pit depth against payload" in page and "figures/capability_pit_load.png" in page
    assert f"Of {len(grid.cells())} cells, each gets out" in page and "| 1 | " in page  # the window row at depth 1
