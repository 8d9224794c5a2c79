"""CONTROLLER.md from its data: a start that never got out stays censored, the success rates carry intervals, and the mission's sentences follow the missions (altered data flip them)."""

from __future__ import annotations

import copy

import pytest
from conftest import ROOT

from selfrescue_mj.experiments import stuck


@pytest.fixture(scope="module")
def data() -> dict:
    return stuck.read_controller_data(ROOT / "docs")


def page(data: dict) -> str:
    return stuck.controller_page(data)


def seed_row(text: str, seed: int) -> str:
    return next(line for line in text.splitlines() if line.startswith(f"| seed {seed} |"))


def test_a_start_that_never_got_out_is_counted_and_never_averaged_with_the_cap(data):
    altered = copy.deepcopy(data)
    part = altered["policies"][0]["true"]
    part["steps"] = [150] * 50 + [None] * 50  # half the starts stuck: the median is only a lower bound
    part["success_rate"] = 0.5
    row = seed_row(page(altered), 0)
    assert "50% [40, 60], > 575 (50 not out within 1,000)" in row  # (150 + 1000) / 2: the median with the stuck at the cap
    part["steps"] = [150] * 49 + [None] * 51
    assert "49% [39, 59], > 1,000 (51 not out within 1,000)" in seed_row(page(altered), 0)  # the median among the stuck
    part["steps"] = [150] * 100
    part["success_rate"] = 1.0
    assert "100% [96, 100], 150 | " in seed_row(page(altered), 0) and "not out" not in seed_row(page(altered), 0).split("|")[2]


def test_the_mission_sentences_follow_the_missions(data):
    text = page(data)
    assert "it stalls on the far wall in every nominal mission below" in text
    assert "In the shallow pits no mission stalls and every one reaches the goal." in text
    assert "0 firings in 6 missions on the climbable pits" in text and "at most 39% (95% Wilson upper bound)" in text
    altered = copy.deepcopy(data)
    nominal = next(m for m in altered["missions"] if not m["pit"])
    nominal["stall"], nominal["detect_after_stall"] = None, None
    shallow = next(m for m in altered["missions"] if m["pit"])
    shallow["stall"], shallow["detected"] = 3.0, {"time": 4.0, "test": "no progress"}
    text = page(altered)
    assert "stalls on the far wall" not in text and "no mission stalls" not in text
    assert "1 firings in 6 missions on the climbable pits" in text and "at most 56% (95% Wilson upper bound)" in text


def test_the_detector_is_counted_by_noise_seed_not_by_rescue(data):
    text = page(data)
    seeds = {m["sensor_seed"] for m in data["missions"] if not m["pit"]}
    nominal = [m for m in data["missions"] if not m["pit"]]
    assert f"over {len(seeds)} noise seeds (" in text and f"among the {len(nominal)} missions" in text
    distinct = len({(m["stall"], m["detect_after_stall"]) for m in nominal})
    assert f"({distinct} distinct stalls and firings" in text and distinct < len(nominal)
