"""CAPABILITY.md from its data: every finding's sentence follows the rows (altered data flip it), censored values stay censored, and the page regenerates byte for byte."""

from __future__ import annotations

import numpy as np
import pytest

from selfrescue_mj.core.stats import bootstrap_difference_ci, wilson_interval
from selfrescue_mj.experiments import capability
from selfrescue_mj.reports import capability as page
from selfrescue_mj.reports.data import load_data, write_study

K = 20
SEEDS = {"full_throttle": 1, "rocking": 1, "nominal": 3, "randomized": 3, "scratch": 1}


def _steps(escapes: int, decisions: int = 150) -> list[int | None]:
    return [decisions] * escapes + [None] * (K - escapes)


def result(escapes=None, flips=None, scans=None, name: str = "motor_surface", seeds: dict[str, int] | None = None) -> dict:
    """A quick map's result as the data give it: ``escapes(policy, seed, row, column)`` copies of
    ``K`` get out (default 10 for every policy, none on ice), ``flips`` likewise (default none);
    ``seeds`` overrides SEEDS' training seeds per policy."""
    counts = {**SEEDS, **(seeds or {})}
    escapes = escapes or (lambda policy, seed, a, b: 0 if b <= page.ICE_FRICTION else 10)
    flips = flips or (lambda policy, seed, a, b: 0)
    grid = capability.map_of(name, True)
    rows = []
    for cell in grid.cells():
        a, b = cell[grid.rows[0]], cell[grid.columns[0]]
        for policy in capability.POLICIES:
            for seed in range(counts[policy]):
                rows.append({"map": name, "policy": policy, "seed": seed, "row": a, "column": b, "escapes": escapes(policy, seed, a, b),
                             "flips": flips(policy, seed, a, b), "steps": _steps(escapes(policy, seed, a, b)),
                             "first_escape": 1 if policy == "scratch" else None, "cpu_seconds": 1.0})
    budget = capability.Budget(trials=200, seeds=3, scratch_seeds=1, copies=K, max_steps=1000, scan_points=3)
    other = grid.other_axis()[1]
    values = capability.scan_values(grid.boundary_axis, budget)
    scans = scans or (lambda rule, other, i: (20 if i == 1 else 0, 0))
    points = [{"map": name, "rule": rule, "other": o, "value": v, "escapes": scans(rule, o, i)[0], "flips": scans(rule, o, i)[1],
               "cpu_seconds": 1.0} for rule in capability.FIXED for o in other for i, v in enumerate(values)]
    copies = capability.perturbations(np.random.default_rng(0), K)
    raw = {"map": grid, "rows": rows, "scans": points, "copies": copies, "budget": budget, "training_cpu_seconds": 60.0}
    data = page.data_of({name: raw}, quick=True)
    return page.results_from_data(data)[name]


def text(r: dict) -> str:
    return "\n".join(page.map_lines(r, set()))


def test_rocking_is_said_unbeaten_only_while_no_trained_policy_beats_it_after_holm():
    unbeaten = text(result())
    # 4 cells x (3 nominal + 3 randomized + 1 scratch seeds) on the quick map, each against rocking in its cell.
    assert "**No trained policy is shown to beat rocking on this map**: in none of 28 (trained policy, cell) comparisons" in unbeaten
    assert "Holm-adjusted over the 28 comparisons" in unbeaten and "None would pass even uncorrected (p < 0.05)." in unbeaten
    beaten = result(lambda p, s, a, b: 20 if (p, s, a, b) == ("nominal", 1, 0.3, 0.2) else 5 if p == "rocking" else 10)
    written = text(beaten)
    assert "**Rocking does not bound every policy on this map**: in 1 of 28 (trained policy, cell) comparisons" in written
    # 20 of 20 against 5 of 20 on the same copies: 15 pairs it wins, none it loses, p = 2^-15, times 28 comparisons.
    assert ("nominal (seed 1) at thrust_to_weight 0.3 / friction 0.2: 100% [84, 100] against rocking's 25% [11, 47] "
            "(adjusted p = 0.00085)") in written
    # Pooled over its seeds the nominal learner would not beat rocking there: the check is per trained policy.
    assert "randomized (seed" not in written
    # 13 of 20 against 5 of 20 (8 pairs won, none lost) passes alone, p = 2^-8, but not Holm's correction over the 28.
    chance = text(result(lambda p, s, a, b: 13 if (p, s, a, b) == ("nominal", 1, 0.3, 0.2) else 5))
    assert "**No trained policy is shown to beat rocking on this map**" in chance
    assert "Before the correction 1 of them would pass (p < 0.05); the strongest, nominal (seed 1)" in chance
    assert "has p = 0.0039, adjusted 0.11." in chance


def test_ice_is_said_to_stop_everything_only_while_no_copy_gets_out_on_it():
    assert "**On ice (friction 0.1) nothing gets out**" in text(result())
    thawed = text(result(lambda p, s, a, b: 8 if (p, a, b) == ("rocking", 0.25, 0.1) else 0 if b <= 0.1 else 10))
    assert "**On ice (friction 0.1) some copies get out**" in thawed and "rocking at thrust_to_weight 0.25 / friction 0.1: 40%" in thawed
    assert "On ice" not in text(result(name="resistance_motor"))  # no tyre axis, no ice


def test_a_window_that_closes_is_written_as_none_and_said_to_reach_the_level_nowhere():
    opened = text(result())
    assert "| 0.1 | 0.525 |" in opened and "reaches 0.95 at no scanned" not in opened
    closed = text(result(scans=lambda rule, other, i: (18 if i == 1 else 0, 0)))  # 18 of 20: below 0.95
    assert "| 0.1 | none of the 3 values |" in closed
    assert "full throttle's escape probability reaches 0.95 at no scanned thrust_to_weight at friction 0.1, 0.2." in closed


def test_a_window_is_said_to_end_where_the_rover_flips_only_when_the_next_value_flips():
    flipping = text(result(scans=lambda rule, other, i: (20 if i == 1 else 0, 9 if i == 2 and rule == "full_throttle" else 0)))
    assert ("full throttle's window ends where the rover flips over at the next scanned value, at friction 0.1 (after 0.525; 45% of "
            "copies flip at 1)") in flipping and "flips begin inside" not in flipping
    early = text(result(scans=lambda rule, other, i: (20 if i == 1 else 0, (9 if i == 2 else 1 if i == 1 else 0) if rule == "full_throttle" else 0)))
    assert "(after 0.525; 45% of copies flip at 1; flips begin inside the window, at 0.525)" in early
    assert "1 (the scan's last) (up to 45%)" in flipping  # the flip band, in the table
    assert "flips over at the next" not in text(result())


def test_full_throttles_opening_is_checked_against_the_work_energy_threshold():
    # The scan is 0.05, 0.525, 1: a window opening at 0.525 does not hold 0.575 within its step; one opening at 1 does.
    assert "does not open within a scan step of the work-and-energy threshold 0.575 at friction 0.1 (opens at 0.525)" in text(result())
    late = text(result(scans=lambda rule, other, i: (20 if i == 2 else 0, 0)))
    assert "opens within a scan step of the work-and-energy threshold 0.575 at friction 0.1 (opens at 1)" in late


def test_a_learned_policy_beating_rocking_over_the_training_seeds_is_said_only_when_the_interval_excludes_zero():
    five = {"nominal": 5, "randomized": 5}

    def line(r: dict, pair: str) -> str:
        return text(r).split(f"**{pair}**")[1].split("\n")[0]

    assert "no difference shown" in line(result(seeds=five), "nominal against rocking")
    better = result(lambda p, s, a, b: 16 + s if p == "nominal" else 10, seeds=five)  # 16 to 20 of the 20 copies
    assert "nominal escapes more often than rocking" in line(better, "nominal against rocking")
    worse = result(lambda p, s, a, b: 2 + s if p == "randomized" else 10, seeds=five)
    assert "randomized escapes less often than nominal" in line(worse, "randomized against nominal")
    # With 3 seeds, however far apart, no verdict: the seeds are counted.
    few = line(result(lambda p, s, a, b: 18 + s if p == "nominal" else 10), "nominal against rocking")
    assert "no verdict from 3 seeds (3 above rocking's, 0 below; all 3 on one side would have p = 1/8 by a sign test)" in few
    assert "escapes more often" not in few


def test_a_scan_point_on_a_map_cell_is_said_to_agree_or_to_differ_with_it():
    assert "Where a scanned value and a map cell coincide" not in text(result())  # the quick scan misses the quick cells
    r = result()
    stats = page.cell_stats(r)
    cell = stats[("rocking", 0.3, 0.2)]
    point = next(p for p in r["scans"] if p["rule"] == "rocking" and p["other"] == 0.2 and p["value"] == 0.525)
    point.update(value=0.3 + 5e-17, escapes=cell["escapes"], flips=cell["flips"])
    assert "(1 points, the same rule and copies" in text(r) and "flips agree at every one." in text(r)
    point.update(escapes=cell["escapes"] + 1)
    differ = text(r)
    assert "agree at 0 and differ at 1: rocking at thrust_to_weight 0.3 / friction 0.2" in differ
    assert "a window's edge is known only to a scan step and to that sensitivity" in differ
    point.update(value=0.3)  # the cell's own value: no rounding to blame
    same = text(r)
    assert "the scan's values are the cells' exactly" in same and "did not run the same thing" in same and "sensitivity" not in same


def test_cells_where_the_rover_flipped_are_listed_and_the_median_of_mostly_stuck_copies_is_censored():
    assert "No copy of any policy flipped" in text(result())
    flipped = text(result(flips=lambda p, s, a, b: 3 if (p, a, b) == ("full_throttle", 0.3, 0.2) else 0))
    assert "full_throttle in 1 cell (0.3 / 0.2 3 of 20)" in flipped and "/ flips 15%" in flipped
    # 0 of 20 copies out: the median is censored at the cap. 10 of 20: it lies between the 10th copy's 150 and a copy that
    # never got out, so it is more than (150 + 1000) / 2. 11 of 20: the 11th copy's 150.
    assert "| 0.25 | 0% [0, 16] / > 1000 | 50% [30, 70] / > 575 |" in text(result())
    assert "| 0.25 | 0% [0, 16] / > 1000 | 55% [34, 74] / 150 |" in text(result(lambda p, s, a, b: 0 if b <= 0.1 else 11))


def test_the_wilson_interval_and_the_seed_bootstrap_hold_known_values():
    assert wilson_interval(20, 20) == pytest.approx((0.8389, 1.0), abs=1e-4)
    assert wilson_interval(0, 20) == pytest.approx((0.0, 0.1611), abs=1e-4)
    with pytest.raises(ValueError):
        wilson_interval(3, 2)
    diff, low, high = bootstrap_difference_ci([0.9, 0.8, 1.0], [0.5], np.random.default_rng(0))
    assert diff == pytest.approx(0.4) and 0.3 <= low < diff < high <= 0.5


def test_the_page_is_written_from_the_data_alone_the_same_twice_and_names_a_map_without_data(tmp_path, monkeypatch):
    # The figures are drawn (and regenerated byte for byte) in test_capability's quick map; here only their names.
    monkeypatch.setattr(page, "draw", lambda r, stats, folder: [folder / f"capability_{r['map'].name}{end}.png" for end in ("", "_windows")])
    r = result()
    raw = {**r, "budget": capability.Budget(**r["budget"])}
    write_study(tmp_path, "capability_motor_surface", page.data_of({"motor_surface": raw}, quick=True)["capability_motor_surface"])
    page.write_capability_from_data(tmp_path, load_data(tmp_path))
    first = (tmp_path / "CAPABILITY.md").read_bytes()
    page.write_capability_from_data(tmp_path, load_data(tmp_path))
    assert (tmp_path / "CAPABILITY.md").read_bytes() == first
    written = first.decode()
    assert "so not on this page: resistance_motor." in written and "figures/capability_motor_surface_windows.png" in written
    assert written == page.page_text({"motor_surface": page.results_from_data(load_data(tmp_path))["motor_surface"]},
                                     {"capability_motor_surface", "capability_motor_surface_windows"},
                                     written.split("\n")[2].split(" Every map is on")[0])


@pytest.mark.slow
def test_the_figures_are_drawn_with_flipped_cells_hatched_and_the_flip_band_in_the_legend(tmp_path):
    r = result(flips=lambda p, s, a, b: 3 if p == "rocking" else 0, scans=lambda rule, other, i: (20 if i == 1 else 0, 5 if i == 2 else 0))
    r = {**r, "rows": [row for row in r["rows"] if row["policy"] in capability.FIXED], "scans": [p for p in r["scans"] if p["other"] == 0.1]}
    paths = page.draw(r, page.cell_stats(r), tmp_path)
    assert [p.name for p in paths] == ["capability_motor_surface.png", "capability_motor_surface.svg",
                                       "capability_motor_surface_windows.png", "capability_motor_surface_windows.svg"]
    assert paths[0].read_bytes()[:4] == b"\x89PNG"
    windows = paths[3].read_text()
    assert "rocking: flip band (some copy flipped)" in windows and "straight out by work and energy (0.575)" in windows
    assert "some copy flipped the rover" in paths[1].read_text()


def test_an_interval_end_just_past_zero_is_printed_with_its_digits_not_as_minus_zero():
    assert [page._signed(x) for x in (-0.0033, -0.11, 0.0, 0.2)] == ["-0.0033", "-0.11", "+0.00", "+0.20"]
