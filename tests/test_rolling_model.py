"""The independent rolling model against itself, against MuJoCo, and the validation page against its data.

Each agreement the fidelity table states (selfrescue_mj.experiments.validation.AGREEMENT) is pinned
here on fresh runs of both models; docs/VALIDATION.md must be what render() makes of
docs/data/validation.json.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from selfrescue_mj.core import terrain
from selfrescue_mj.envs.pit_escape import V2_CANDIDATE
from selfrescue_mj.experiments import validation
from selfrescue_mj.experiments.validation import AGREEMENT, Drive

DOCS = Path(__file__).resolve().parents[1] / "docs"


@pytest.fixture(scope="module")
def model():
    return validation.RollingModel(validation.nominal_rover())


@pytest.mark.slow
def test_the_independent_model_reads_the_rover_from_the_compiled_model(model):
    rover = model.rover
    assert rover.mass == pytest.approx(10.0) and rover.wheelbase == pytest.approx(0.3)
    assert rover.thrust_to_weight() == pytest.approx(terrain.THRUST_TO_WEIGHT)
    heavier = validation.nominal_rover(mass_scale=2.0)
    assert heavier.chassis_mass == pytest.approx(19.2) and heavier.chassis_pitch_inertia == pytest.approx(0.266)


@pytest.mark.slow
def test_coasting_keeps_its_energy_and_swings_back_to_its_mirror_point(model):
    sim = model.simulate(0.0, 3.0)
    energy = model.energy(sim.y[0], sim.y[1]) / model.rover.mass
    assert np.ptp(energy) < 1e-4  # J/kg, against 13 J/kg of swing
    first = validation.turning_points(sim.t, model.paper_x(sim.y[0]))[0][1]
    assert first == pytest.approx(2 * terrain.X_BOTTOM, abs=1e-4)  # the valley is symmetric about its floor


@pytest.mark.slow
def test_a_start_velocity_is_the_papers(model):
    dt = terrain.decision_period()
    sim = model.simulate(-0.6, dt, v0=0.03, samples=dt / 1000)
    x = model.paper_x(sim.y[0])
    assert (x[1] - x[0]) * 1000 == pytest.approx(0.03, rel=1e-3)


def test_at_rest_on_the_floor_the_axles_share_the_weight(model):
    q = model.q_of_x(terrain.X_BOTTOM)
    rear, front = model.normal_forces(model.at(q), 0.0, 0.0, 0.0)
    weight = model.rover.mass * model.rover.gravity
    _, grade, _ = validation.profile(model.rover, np.array([q]))  # the rear contact's slope, minus the front's
    assert rear + front == pytest.approx(weight * math.hypot(1.0, grade[0]), rel=1e-3)  # each normal tilts by 0.11 rad
    assert rear == pytest.approx(front, rel=1e-6)


@pytest.mark.slow
def test_the_small_oscillation_period_agrees_with_mujoco(model):
    p = validation.period(model)
    assert abs(p["mujoco"] - p["independent"]) / p["independent"] < AGREEMENT["period"]
    # The linear limit lies below the swing's own period, which the arc-length factor lengthens.
    assert p["linear"] < p["independent"] < p["linear"] * 1.03


@pytest.mark.slow
@pytest.mark.parametrize("x0", validation.COAST_RELEASES)
def test_mujocos_turning_point_is_where_its_energy_loss_puts_it_on_the_independent_models_potential(model, x0):
    coast = validation.coasting(model, x0)
    assert coast["mujoco_turning_points"][0] == pytest.approx(coast["independent_given_loss"], abs=AGREEMENT["turning_point"])
    lost = coast["mujoco_energy_lost_per_swing"]
    assert all(e > 0 for e in lost)
    # At most 11 % of the swing's energy per half swing (the first from x = 0, the fastest).
    available = terrain.STANDARD_GRAVITY * terrain.DEFAULT_SCALE * (terrain.pit_height(x0) - terrain.pit_height(terrain.X_BOTTOM))
    assert max(lost) < 0.12 * available


@pytest.mark.slow
def test_mujocos_loss_grows_with_speed_faster_than_a_rolling_resistance(model):
    small, wide = (validation.coasting(model, x0) for x0 in (-0.45, 0.0))
    crr = [validation.equivalent_rolling_resistance(model, c["release"], c["mujoco_energy_lost_per_swing"][0]) for c in (small, wide)]
    assert crr[1] > 5 * crr[0]  # a constant C_rr would give one number


@pytest.mark.slow
def test_the_stall_point_agrees_with_mujoco(model):
    stall = validation.stall(model)
    assert stall["mujoco"] == pytest.approx(stall["independent"], abs=AGREEMENT["stall"])
    assert stall["mujoco"] < stall["independent"]  # MuJoCo loses energy on the way; the rigid rover does not
    assert stall["equation_1"] == pytest.approx(-0.240, abs=1e-3)


@pytest.mark.slow
def test_the_dc_motors_stall_point_agrees_with_mujoco_where_the_tyres_do_not_slip(model):
    stall = validation.stall(model, "dc")
    assert stall["mujoco"] == pytest.approx(stall["independent"], abs=AGREEMENT["dc_stall"])
    assert stall["mujoco"] < stall["independent"]  # v1's slipping axle takes the dc motor's torque
    candidate = validation.mujoco_stall(motor="dc", **V2_CANDIDATE)
    assert candidate == pytest.approx(stall["independent"], abs=AGREEMENT["stall"])


@pytest.mark.slow
def test_the_full_throttle_escape_threshold_agrees_with_mujoco_and_with_work_and_energy(model):
    # Independent: 0.569; MuJoCo: 0.5725; work and energy along the profile: 0.575.
    assert not validation.independent_drives_out(model, 0.564)
    assert validation.independent_drives_out(model, 0.574)
    assert not validation.mujoco_drives_out(0.567)[0]
    assert validation.mujoco_drives_out(0.578)[0]
    assert terrain.straight_out_thrust() == pytest.approx(0.575, abs=AGREEMENT["threshold"])


@pytest.mark.slow
def test_a_pair_of_wheels_lifts_in_the_independent_model_from_about_sixty_four_hundredths_of_the_weight(model):
    below, above = (validation.least_normal_force(model, f) for f in (0.62, 0.66))
    assert below["escaped"] and above["escaped"]
    assert min(below["rear"], below["front"]) > 0.0
    assert above["front"] < 0.0 < above["rear"]  # the nose, on the convex approach to the crest
    assert above["front_x"] > 0.3


@pytest.mark.slow
def test_rolling_resistance_in_both_models_stops_a_small_swing_at_the_same_point(model):
    # Small swing: MuJoCo's facet loss is 0.007 J/kg there, and the normal load stays near the
    # static one MuJoCo's frictionloss assumes.
    def stopped(_t, y):  # released from the right, it stops when its speed turns positive
        return y[1]

    stopped.terminal, stopped.direction = True, 1.0
    sim = model.simulate(-0.45, 2.5, Drive(rolling_resistance=0.02), events=[stopped])
    independent = float(model.paper_x(sim.y[0, -1]))
    run = validation.mujoco_run(-0.45, 2.5, 0.0, rolling_resistance=0.02)
    mujoco_stop = validation.turning_points(run["t"], run["x"])[0][1]
    assert mujoco_stop == pytest.approx(independent, abs=0.002)
    assert independent > 2 * terrain.X_BOTTOM + 0.45 + 0.01  # well short of the lossless mirror point


def test_the_validation_page_is_rendered_from_its_data():
    data = json.loads((DOCS / validation.VALIDATION_JSON).read_text())
    assert (DOCS / validation.VALIDATION_MD).read_text() == validation.render(data)
    assert data["agreement"] == AGREEMENT
    p = data["period"]
    assert abs(p["mujoco"] - p["independent"]) / p["independent"] < AGREEMENT["period"]
    assert math.isfinite(data["lift"]["thrust"])


@pytest.mark.slow
def test_validate_from_data_rewrites_the_page_alone_and_a_missing_file_is_one_line(tmp_path):
    from conftest import ROOT, assert_one_line_error, run_script

    docs = tmp_path / "docs"
    (docs / "data").mkdir(parents=True)
    (docs / "data" / "validation.json").write_text((ROOT / "docs" / "data" / "validation.json").read_text())
    run_script("validate.py", "--from-data", "--docs", docs)
    assert (docs / "VALIDATION.md").read_text() == (ROOT / "docs" / "VALIDATION.md").read_text()
    assert_one_line_error(run_script("validate.py", "--from-data", "--docs", tmp_path / "none", check=False), "does not exist")
