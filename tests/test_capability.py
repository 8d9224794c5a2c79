"""The capability maps: every policy in every cell over the same perturbed copies, resumable, with window scans that match the physics."""

from __future__ import annotations

import numpy as np
import pytest

from selfrescue_mj.core import terrain
from selfrescue_mj.experiments import capability
from selfrescue_mj.experiments.sweeps.backends import LocalBackend
from selfrescue_mj.training.config import TrainConfig


def test_the_copies_come_from_the_generator_within_a_millimetre_and_half_a_percent():
    copies = capability.perturbations(np.random.default_rng(5), 50)
    assert copies == capability.perturbations(np.random.default_rng(5), 50)
    assert copies != capability.perturbations(np.random.default_rng(6), 50)
    assert max(abs(c["dx"]) * terrain.DEFAULT_SCALE for c in copies) <= capability.START_JITTER
    assert max(max(abs(c["row"]), abs(c["column"])) for c in copies) <= capability.OPTION_JITTER
    assert len({c["dx"] for c in copies}) == 50  # every copy its own start


def test_a_copy_scales_the_cells_two_options_keeps_the_maps_motor_and_leaves_zero_at_zero():
    grid = capability.MAPS["resistance_motor"]
    options = capability.copy_options(grid, {"rolling_resistance": 0.0, "motor_free_speed": 200.0}, {"dx": 0.0, "row": 0.004, "column": -0.005})
    assert options == {"motor": "dc", "rolling_resistance": 0.0, "motor_free_speed": pytest.approx(199.0)}


def test_full_throttle_gives_up_at_the_stall():
    env = TrainConfig(**capability.BASE, env_kwargs={"thrust_to_weight": 0.4}).make_env()
    try:
        assert capability.full_throttle(env, terrain.X_BOTTOM, 1000) == (False, 1000, None)
    finally:
        env.close()


@pytest.mark.slow
def test_full_throttle_gets_out_of_every_copy_above_the_work_energy_threshold_and_of_none_below():
    copies = capability.perturbations(np.random.default_rng(0), 2)
    below, above = (capability.scan_point(("motor_surface", False, "full_throttle", 1.5, thrust, copies))
                    for thrust in (terrain.straight_out_thrust() - 0.05, 0.7))
    assert (below["escapes"], below["flips"]) == (0, 0)
    assert (above["escapes"], above["flips"]) == (2, 0)


@pytest.mark.slow
def test_a_quick_map_measures_every_policy_in_every_cell_over_its_copies_resumes_and_regenerates_from_its_data(tmp_path, monkeypatch):
    from selfrescue_mj.reports import capability as report
    from selfrescue_mj.reports.capability import page_text, results_from_data, write_from_results
    from selfrescue_mj.reports.data import load_data

    # The figures' names only (test_capability_page draws them; test_pages_from_data redraws the committed ones byte for byte).
    monkeypatch.setattr(report, "draw", lambda r, stats, folder: [folder / f"capability_{r['map'].name}{end}.png" for end in ("", "_windows")])

    backend = LocalBackend(1)  # in this process: no workers to start
    result = capability.capability("resistance_motor", tmp_path, backend, quick=True, progress=False)
    grid, budget = capability.map_of("resistance_motor", True), capability.QUICK
    seeds = {"full_throttle": 1, "rocking": 1, "nominal": budget.seeds, "randomized": budget.seeds, "scratch": budget.scratch_seeds}
    for cell in grid.cells():
        for policy in capability.POLICIES:
            rows = [r for r in result["rows"] if r["policy"] == policy and (r["row"], r["column"]) == (cell["rolling_resistance"], cell["motor_free_speed"])]
            assert len(rows) == seeds[policy]
            assert all(len(r["steps"]) == budget.copies and 0 <= r["escapes"] <= budget.copies for r in rows)
    assert len(result["scans"]) == len(capability.FIXED) * 2 * budget.scan_points
    folder = tmp_path / "resistance_motor"
    kept = {name: (folder / name).read_bytes() for name in ("evaluations.jsonl", "scans.jsonl")}
    again = capability.capability("resistance_motor", tmp_path, backend, quick=True, progress=False)
    assert {name: (folder / name).read_bytes() for name in kept} == kept  # nothing run twice
    assert again["rows"] == result["rows"]
    # The page from the data alone, and the same page again from the data read back.
    docs = tmp_path / "docs"
    written = write_from_results(docs, {"resistance_motor": result}, quick=True)
    assert (docs / "data" / "capability_resistance_motor.json").is_file() and written[0].name == "CAPABILITY.md"
    page = (docs / "CAPABILITY.md").read_text()
    assert "figures/capability_resistance_motor_windows.png" in page
    again = results_from_data(load_data(docs))
    assert page_text(again, {p.stem for p in written[1:]}, page.split("\n")[2].split(" Every map is on")[0]) == page
    assert "## rolling resistance against a DC motor's free speed" in page and "| rolling_resistance \\ motor_free_speed | 60 | 100 |" in page


@pytest.mark.slow
@pytest.mark.subprocess
def test_the_command_refuses_a_bad_jobs_count_in_one_line_before_running(tmp_path):
    from conftest import run_script

    out = run_script("capability.py", "--quick", "--jobs", "0", "--out", tmp_path / "maps", check=False)
    assert out.returncode != 0 and "Traceback" not in out.stderr
    assert out.stderr.strip().splitlines()[-1].endswith("--jobs must be a whole number of at least 1, got 0")
    assert not (tmp_path / "maps").exists()


def test_a_map_folder_held_by_another_run_is_refused_before_anything_runs(tmp_path):
    from selfrescue_mj.core.files import lock_folder
    from selfrescue_mj.experiments.sweeps.engine import SweepError

    held = lock_folder(tmp_path / "motor_surface", capability.LOCK_FILE)
    try:
        with pytest.raises(SweepError, match="in use by another capability run"):
            capability.capability("motor_surface", tmp_path, LocalBackend(1), quick=True, progress=False)
    finally:
        import os

        os.close(held)
    assert sorted(p.name for p in (tmp_path / "motor_surface").iterdir()) == [capability.LOCK_FILE]


def test_a_scanned_copy_run_twice_gives_the_same_outcome_so_a_scan_and_a_cell_differ_only_by_their_inputs():
    # CAPABILITY.md reads a scan point and a map cell whose options differ only in their last bits, yet whose outcomes
    # differ, as a sensitivity of the physics: that holds only if one copy's rollout is repeatable, which this checks on
    # two of the committed data's copies at one such point (rocking, thrust 0.5, friction 0.35).
    from conftest import ROOT

    from selfrescue_mj.reports.data import load_data

    copies = load_data(ROOT / "docs")["capability_motor_surface"]["extra"]["copies"][:2]
    item = ("motor_surface", False, "rocking", 0.35, 0.5, copies)
    first, second = capability.scan_point(item), capability.scan_point(item)
    assert {k: v for k, v in first.items() if k != "cpu_seconds"} == {k: v for k, v in second.items() if k != "cpu_seconds"}
