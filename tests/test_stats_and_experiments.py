"""The statistics behind the claims, and the reward comparison script on a tiny budget."""

from __future__ import annotations

import json

import numpy as np

from selfrescue_mj.stats import bootstrap_median_ci, mann_whitney_u, permutation_p_value


def test_bootstrap_interval_brackets_the_median_and_narrows_with_more_data():
    rng = np.random.default_rng(0)
    small, large = rng.normal(10, 2, 15), rng.normal(10, 2, 500)
    lo_s, hi_s = bootstrap_median_ci(small, np.random.default_rng(1))
    lo_l, hi_l = bootstrap_median_ci(large, np.random.default_rng(1))
    assert lo_s <= np.median(small) <= hi_s and lo_l <= np.median(large) <= hi_l
    assert hi_l - lo_l < hi_s - lo_s


def test_mann_whitney_u_counts_pairs_and_half_ties():
    assert mann_whitney_u([1, 2], [3, 4]) == 4.0
    assert mann_whitney_u([3, 4], [1, 2]) == 0.0
    assert mann_whitney_u([1, 1], [1, 1]) == 2.0


def test_permutation_test_separates_shifted_groups_but_not_equal_ones():
    rng = np.random.default_rng(0)
    a, b = rng.normal(0, 1, 20), rng.normal(3, 1, 20)
    assert permutation_p_value(a, b, np.random.default_rng(2), resamples=2000) < 0.01
    same = rng.normal(0, 1, 20), rng.normal(0, 1, 20)
    assert permutation_p_value(*same, np.random.default_rng(2), resamples=2000) > 0.05


def test_compare_rewards_script_reports_both_rewards(script, tmp_path):
    out = tmp_path / "cmp.json"
    script("compare_rewards.py", "--seeds", 3, "--episodes", 8, "--starts", 5, "--jobs", 1,
           "--out", tmp_path / "runs", "--json", out)
    report = json.loads(out.read_text())
    assert set(report["runs"]) == {"heuristic", "standard"}
    assert all(len(runs) == 3 for runs in report["runs"].values())
    summary = report["summary"]
    assert summary["heuristic"]["median_trials_to_first_escape"] == 1.0  # the heuristic escapes in its first trial
    assert 0.0 < summary["p_heuristic_escapes_in_fewer_trials"] <= 1.0


def test_compare_rewards_runs_held_out_seeds_from_first_seed(script, tmp_path):
    out = tmp_path / "cmp.json"
    script("compare_rewards.py", "--rewards", "heuristic", "energy_progress", "--seeds", 2, "--first-seed", 100, "--episodes", 3,
           "--starts", 3, "--jobs", 1, "--out", tmp_path / "runs", "--json", out)
    report = json.loads(out.read_text())
    assert [r["seed"] for r in report["runs"]["energy_progress"]] == [100, 101]
    assert sorted(p.name for p in (tmp_path / "runs").iterdir()) == ["energy_progress__seed100", "energy_progress__seed101", "heuristic__seed100", "heuristic__seed101"]
    assert 0.0 < report["summary"]["p_energy_progress_policy_faster_than_heuristic"] <= 1.0


def test_compare_rewards_refuses_a_negative_first_seed_before_writing_anything(script, tmp_path):
    proc = script("compare_rewards.py", "--seeds", 1, "--first-seed", -3, "--episodes", 2, "--jobs", 1, "--out", tmp_path / "runs", check=False)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "seed must be a whole number in [0, " in lines[0] and "got -3" in lines[0]
    assert not (tmp_path / "runs").exists()


def test_sweep_script_reports_a_cell_per_grid_and_value(script, tmp_path):
    out = tmp_path / "sweep.json"
    script("sweep.py", "--reward", "heuristic", "--seeds", 2, "--episodes", 3, "--bins", 5, 10, "--values", 0.1, 0.5,
           "--starts", 2, "--jobs", 1, "--out", tmp_path / "runs", "--json", out)
    table = json.loads(out.read_text())["table"]
    assert [(row["bins"], row["epsilon"]) for row in table] == [(5, 0.1), (5, 0.5), (10, 0.1), (10, 0.5)]
    assert all(len(row["trials"]) == 2 and 1 <= row["median"] <= 4 for row in table)
