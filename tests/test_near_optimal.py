"""select_every (the run ends with the table of its fastest greedy attempt) and the near-optimal figure of merit."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import PAPER, assert_one_line_error

from selfrescue_mj.training import run_folder as runs
from selfrescue_mj.training.config import SELECT_STARTS, ConfigError, TrainConfig
from selfrescue_mj.training.run import greedy_attempt, learn, train

SETTINGS = {"env_id": PAPER, "reward": "energy_progress", "alpha": 0.3, "epsilon": 0.05, "seed": 0}
"""A run whose fastest greedy attempts (from the bottom: 115 after 200 trials; with the sides too:
362) are not its last (118 and 363 after 240), so that keeping the last table fails the test."""


def _greedy_steps(config: TrainConfig, learner, x0: float) -> tuple[bool, int]:
    env = config.make_env()
    try:
        result = greedy_attempt(env, config.grid(), learner, config, x0)
    finally:
        env.close()
    return result.escaped, result.steps


@pytest.mark.slow
@pytest.mark.parametrize("select_from", ["bottom", "sides"])
def test_select_every_ends_with_the_table_of_the_fastest_greedy_attempts_and_changes_no_training(select_from):
    every, episodes = 40, 240
    kept, rows, _ = learn(TrainConfig(**SETTINGS, episodes=episodes, select_every=every, select_from=select_from))
    # The attempts leave training as it was: the same trials as a run without them.
    _, plain_rows, _ = learn(TrainConfig(**SETTINGS, episodes=episodes))
    assert [r["steps"] for r in rows] == [r["steps"] for r in plain_rows]
    # Training stops after every `every` trials: each table a round of attempts saw, and how it did.
    attempts = []
    for done in range(every, episodes + 1, every):
        config = TrainConfig(**SETTINGS, episodes=done)
        learner, _, _ = learn(config)
        results = [_greedy_steps(config, learner, x0) for x0 in SELECT_STARTS[select_from]]
        attempts.append((all(ok for ok, _ in results), sum(steps for _, steps in results), learner.q))
    escaped = [(steps, i) for i, (ok, steps, _) in enumerate(attempts) if ok]
    assert escaped, "no attempt got out: the test has nothing to choose between"
    fastest = min(steps for steps, _ in escaped)
    latest = max(i for steps, i in escaped if steps == fastest)
    assert latest != len(attempts) - 1, "the fastest attempt was the last: keeping the last table would pass"
    np.testing.assert_array_equal(kept.q, attempts[latest][2])
    assert not np.array_equal(kept.q, attempts[-1][2])


@pytest.mark.slow
def test_a_select_every_run_killed_mid_way_resumes_to_the_table_of_an_uninterrupted_one(tmp_path):
    # Attempts every 20 trials; the last, after 180, is the fastest, and no attempt comes after the
    # crash at trial 185: a resume that forgot the kept table would end with the last one.
    config = TrainConfig(**SETTINGS, episodes=190, select_every=20, checkpoint_every=10)

    class Crash:
        def begin(self, done):
            pass

        def wants_trajectory(self, episode):
            return False

        def on_episode(self, episode, result, trajectory, learner):
            if episode == 184:
                raise RuntimeError("the process dies here")

        def close(self):
            pass

    with pytest.raises(RuntimeError):
        train(config, tmp_path / "part", progress=False, observer=Crash())
    assert (tmp_path / "part" / runs.KEPT_TABLE_FILE).is_file()  # the kept table so far survived the crash
    train(config, tmp_path / "part", resume=True, progress=False)
    train(config, tmp_path / "whole", progress=False)
    part, _ = runs.load_table(tmp_path / "part", config)
    whole, _ = runs.load_table(tmp_path / "whole", config)
    np.testing.assert_array_equal(part.q, whole.q)
    in_memory, _, _ = learn(config)
    np.testing.assert_array_equal(whole.q, in_memory.q)
    last, _, _ = learn(TrainConfig(**SETTINGS, episodes=190))
    assert not np.array_equal(whole.q, last.q)  # the kept table is not the last


@pytest.mark.parametrize("options, message", [
    ({"select_every": -1}, "select_every must be a whole number"),
    ({"select_every": 10, "learner": "sarsa_lambda"}, "select_every keeps a Q-table of q_learning"),
    ({"select_every": 10, "learner": "dqn", "reward": "standard"}, "dqn takes the RL Zoo's hyperparameters"),
    ({"select_every": 10, "select_from": "left"}, "unknown select_from 'left'; choose one of: bottom, sides"),
    ({"select_every": 10, "select_from": ["sides"]}, "unknown select_from"),
    ({"select_from": "sides"}, "give select_every too"),
])
def test_select_every_is_refused_where_it_cannot_apply(options, message):
    with pytest.raises(ConfigError, match=message):
        TrainConfig(env_id=PAPER, **{"reward": "heuristic", **options})


@pytest.mark.slow
def test_select_every_is_a_flag_of_train_and_a_bad_value_is_one_line(script, tmp_path):
    out = tmp_path / "run"
    script("train.py", "--env", PAPER, "--episodes", 30, "--select-every", 10, "--out", out, "--quiet")
    assert json.loads((out / "config.json").read_text())["config"]["select_every"] == 10
    assert_one_line_error(script("train.py", "--env", PAPER, "--select-every", "-3", "--out", tmp_path / "bad", check=False),
                          "select_every must be a whole number")
    assert not (tmp_path / "bad").exists()


@pytest.mark.slow
def test_near_optimal_quick_writes_the_page_its_table_and_figure(script, tmp_path):
    proc = script("near_optimal.py", "--quick", "--out", tmp_path / "runs", "--docs", tmp_path / "docs", "--quiet", timeout=600)
    page = (tmp_path / "docs" / "NEAR_OPTIMAL.md").read_text()
    for env_id in ("PaperMountainCar-v0", "PitEscape-v1"):
        assert env_id in page
    for method in ("heuristic (paper)", "energy_progress", "energy_progress, 3,000 kept", "near_optimal",
                   "near_optimal, attempts from the sides"):
        assert page.count(f"| {method} |") == 2  # one row per env
    assert "(fastest found 103;" in page and "(fastest found 104;" in page  # against minimum_times.json
    assert (tmp_path / "docs" / "figures" / "near_optimal.svg").stat().st_size > 1000
    ratios = json.loads((tmp_path / "runs" / "paper" / "per_start.json").read_text())["runs"]
    assert len(ratios) == 10 and all(len(r["ratios"]) == 21 and min(r["ratios"]) >= 0.99 for r in ratios.values())
    assert "met:" in proc.stdout or "missed:" in proc.stdout or "undecided:" in proc.stdout
    # A second run resumes: nothing trained again, the same page, even with its cache torn (measured again).
    (tmp_path / "runs" / "paper" / "per_start.json").write_text('{"reference": [1, 2')
    again = script("near_optimal.py", "--quick", "--out", tmp_path / "runs", "--docs", tmp_path / "docs", "--quiet")
    assert "0 to run" in again.stdout or "to run" not in again.stdout
    assert (tmp_path / "docs" / "NEAR_OPTIMAL.md").read_text().split("\n", 3)[3] == page.split("\n", 3)[3]
