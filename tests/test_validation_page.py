"""VALIDATION.md from its data: each agreement is checked against its tolerance, not asserted, and each finding's sentence follows the numbers (altered data flip it)."""

from __future__ import annotations

import copy
import json

import pytest
from conftest import ROOT

from selfrescue_mj.experiments import validation


@pytest.fixture(scope="module")
def data() -> dict:
    return json.loads((ROOT / "docs" / validation.VALIDATION_JSON).read_text())


def row(text: str, start: str) -> str:
    return next(line for line in text.splitlines() if line.startswith(f"| {start}"))


def test_an_agreement_is_outside_its_tolerance_when_the_numbers_are(data):
    text = validation.render(data)
    assert "within 0.01 (is 0.0091; tolerance set with this result, 8113e42)" in row(text, "stall point, full throttle")
    assert "The stall point and the escape threshold agree within their tolerances" in text
    far = copy.deepcopy(data)
    far["stall"]["mujoco"] = far["stall"]["independent"] - 0.012
    far["period"]["mujoco"] = far["period"]["independent"] * 1.03
    text = validation.render(far)
    assert "**outside** 0.01 (is 0.0120" in row(text, "stall point, full throttle")
    assert "The escape threshold agrees within its tolerance; the stall point falls outside its" in text
    assert "The period differs by 3.00%, beyond its 2%." in text and "The period agrees" not in text


def test_the_threshold_counts_its_bisection_step_against_the_tolerance(data):
    near = copy.deepcopy(data)
    near["threshold"]["mujoco"] = near["threshold"]["independent"] + 0.0098  # within 0.01 alone, not with the 0.0005 step
    assert "**outside** 0.01 (is 0.0098 +- 0.0005)" in row(validation.render(near), "full-throttle escape threshold")


def test_a_turning_point_is_held_to_its_tolerance_raw_not_after_mujocos_own_loss(data):
    text = validation.render(data)
    assert "**outside** 0.002 (is 0.0358); given MuJoCo's loss it is 0.0000" in row(text, "first turning point from x = 0.00")
    assert "from x = -0.45 within 0.002; from x = -0.20 outside 0.002" in text
    lossless = copy.deepcopy(data)
    for c in lossless["coasting"]:
        c["mujoco_turning_points"][0] = c["independent_turning_points"][0]
    assert "outside 0.002" not in validation.render(lossless)


def test_the_energy_accounting_says_where_its_runs_end_and_what_its_columns_leave(data):
    text = validation.render(data)
    assert "coasting: 1 s from x = 0 at rest, short of the first turning point (at 1.74 s)" in text
    later = copy.deepcopy(data)
    next(c for c in later["coasting"] if c["release"] == 0.0)["mujoco_turning_times"][0] = 0.8
    assert "past the first turning point (at 0.80 s)" in validation.render(later)
    coasting = data["dissipation"]["coasting"]
    left = coasting["energy_change"] - coasting["motor_work"] - coasting["normal"] - coasting["tangential"] - coasting["elsewhere"]
    assert f"{left:.2f} J/kg of coasting's {coasting['energy_change']:+.2f}" in text


def test_the_rolling_resistance_is_said_to_grow_only_where_it_does(data):
    assert "it grows with the swing, so no constant coefficient reproduces it" in validation.render(data)
    flat = copy.deepcopy(data)
    for c in flat["coasting"]:
        c["equivalent_rolling_resistance"] = 0.005
    assert "grows with the swing" not in validation.render(flat)


def test_the_threshold_and_flip_explanations_are_printed_only_where_the_data_bear_them_out(data):
    text = validation.render(data)
    assert "so it needs less thrust than work and energy along the profile say (0.569 against 0.575)" in text
    assert "so the two agree only that no flip is possible below the lift thrust." in text
    other = copy.deepcopy(data)
    other["threshold"]["work_energy"] = 0.56
    other["flip_scan"]["0.62"] = "flipped"
    text = validation.render(other)
    assert "needs no less thrust than work and energy along the profile say (0.569 against 0.560)" in text
    assert "needs less thrust" not in text and "agree only that no flip" not in text
    assert "they disagree even below the lift thrust: MuJoCo flips at 0.62" in text


def test_the_candidates_words_follow_its_row(data):
    text = validation.render(data)
    assert "slip less (2% of full throttle's work against 56%), stall nearer the rigid rover" in text
    assert "in 1 band(s) of the scan, v1 in 2" in text
    assert "(v1 from 0.88 on this scan; the finer scan below first flips it at 0.83)" in text  # 0.83 is between its steps
    coarse = copy.deepcopy(data)
    coarse["flip_scan"] = {t: o for t, o in coarse["flip_scan"].items() if float(t) >= 0.88}
    assert "(v1 from 0.88 on this scan) in" in validation.render(coarse)
    worse = copy.deepcopy(data)
    worse["candidates"][1]["slip_share"], worse["candidates"][1]["stall"] = 0.7, -0.3
    text = validation.render(worse)
    assert "slip more (70% of full throttle's work against 56%), stall no nearer the rigid rover" in text
