"""Open-loop policies: the minimum-time command writes one that replays to its escape, and evaluate and replay take it in place of a run."""

from __future__ import annotations

import json

import pytest
from conftest import PAPER, assert_one_line_error, scalars

from selfrescue_mj.core.terrain import X_BOTTOM
from selfrescue_mj.training.policies import OpenLoopPolicy
from selfrescue_mj.viz.rerun_log import names as rn

pytestmark = pytest.mark.subprocess


@pytest.mark.slow
def test_min_time_writes_the_papers_103_steps_and_evaluate_and_replay_take_it(script, tmp_path):
    policy = tmp_path / "fastest.json"
    proc = script("min_time.py", "--env", PAPER, "--out", policy)
    assert "escapes in 103 decisions" in proc.stdout
    saved = OpenLoopPolicy.load(policy)
    assert saved.env_id == PAPER and saved.start == (X_BOTTOM, 0.0) and len(saved.actions) == 103
    report = json.loads(script("evaluate.py", policy, "--json", "-").stdout)
    assert report["escaped"] and report["steps"] == 103
    assert "escapes in 103 decisions" in script("evaluate.py", policy).stdout
    script("replay.py", policy, "--save", tmp_path / "fastest.rrd")
    x = scalars(tmp_path / "fastest.rrd", rn.SERIES_X)
    assert len(x["values"]) == 104 and x["values"][-1] >= 0.5
    assert_one_line_error(script("min_time.py", "--env", PAPER, "--out", policy, check=False), "exists")


@pytest.mark.slow
def test_a_file_that_is_not_a_policy_is_one_line(script, tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"format": "something else"}))
    assert_one_line_error(script("evaluate.py", bad, check=False), "is not an open-loop policy")
    bad.write_text(json.dumps({"format": "selfrescue_mj open-loop policy 1", "env_id": PAPER, "start": [0, 0], "actions": [1, 7]}))
    assert_one_line_error(script("replay.py", bad, check=False), "each 0, 1 or 2")
