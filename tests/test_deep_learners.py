"""The deep learners (SB3's DQN and PPO) and the comparison of every learner: options refused that a learner would ignore, short real runs on both envs, their saved networks, the greedy probe, and the comparison command."""

from __future__ import annotations

import csv
import importlib.util
import json
import sys

import numpy as np
import pytest
from conftest import PAPER, ROVER, assert_one_line_error

from selfrescue_mj.envs import PAPER_CONTINUOUS_ID
from selfrescue_mj.experiments.sweeps import engine
from selfrescue_mj.experiments.sweeps.backends import LocalBackend
from selfrescue_mj.experiments.sweeps.spec import SweepSpec
from selfrescue_mj.experiments.sweeps.tables import typed
from selfrescue_mj.training.config import ConfigError, TrainConfig
from selfrescue_mj.training.run import learn

HAVE_SB3 = importlib.util.find_spec("stable_baselines3") is not None and importlib.util.find_spec("torch") is not None
needs_sb3 = pytest.mark.skipif(not HAVE_SB3, reason='the baselines extra is not installed (pip install -e ".[baselines]")')


# --- options -------------------------------------------------------------------------------------
@pytest.mark.parametrize("changes, message", [
    ({"learner": "dqn", "alpha": 0.3}, "dqn takes the RL Zoo's hyperparameters"),
    ({"learner": "ppo", "bins": (10, 10)}, "not bins"),
    ({"learner": "q_learning", "observation": "full"}, "observation full is for dqn and ppo"),
    ({"learner": "sarsa_lambda", "timesteps": 5000}, "timesteps is for dqn and ppo"),
    ({"learner": "dqn", "observation": "full", "env_id": PAPER}, "the paper's car has only (x, v)"),
    ({"learner": "dqn", "observation": "pixels"}, "unknown observation 'pixels'"),
    ({"learner": "dqn", "timesteps": -1}, "timesteps must be a whole number"),
])
def test_an_option_the_learner_would_ignore_is_refused(changes, message):
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(")", r"\)")):
        TrainConfig(**changes)


def test_the_added_fields_leave_earlier_configs_and_their_keys_as_they_were():
    data = TrainConfig().to_json()
    assert not {"observation", "timesteps"} & set(data)
    assert TrainConfig(learner="dqn", timesteps=5000).to_json()["timesteps"] == 5000


# --- the greedy probe ------------------------------------------------------------------------------
def test_probing_the_greedy_policy_changes_no_training_and_finds_the_heuristics_escape():
    config = TrainConfig(env_id=PAPER, episodes=40, seed=3)
    _, plain, _ = learn(config)
    _, probed, greedy_steps = learn(config, probe=True)
    assert [r["steps"] for r in probed] == [r["steps"] for r in plain]
    assert greedy_steps is not None and 0 < greedy_steps <= sum(r["steps"] for r in plain)


# --- results.csv before the deep learners ----------------------------------------------------------
def test_a_results_file_in_the_first_columns_is_read_and_rewritten_in_todays(tmp_path):
    spec = SweepSpec(base={"env_id": PAPER, "episodes": 10}, grid=({"learner": ("q_learning", "sarsa_lambda")},), seeds=1)
    out = tmp_path / "sweep"
    rows = engine.run_sweep(spec, out, LocalBackend(1), progress=False)
    old = [{**{c: r[c] for c in engine.COLUMNS if c in engine.FIRST_COLUMNS}, "learner": r["engine"]} for r in rows]
    with open(out / engine.RESULTS_FILE, "w", newline="") as f:
        writer = csv.DictWriter(f, engine.FIRST_COLUMNS, lineterminator="\n")
        writer.writeheader()
        writer.writerows(old)
    read = engine.read_results(out)  # without the sweep's tasks: every row the paper's Q-learner, the only one then
    assert [r["learner"] for r in read] == ["q_learning"] * 2 and [r["engine"] for r in read] == [r["engine"] for r in rows]
    again = engine.run_sweep(spec, out, LocalBackend(1), progress=False)  # nothing to run: the rows are there
    assert sorted(r["learner"] for r in again) == ["q_learning", "sarsa_lambda"]  # rewritten from the sweep's own tasks
    assert [{k: r[k] for k in ("task", "steps", "first_escape")} for r in again] == [{k: r[k] for k in ("task", "steps", "first_escape")} for r in rows]
    with open(out / engine.RESULTS_FILE, newline="") as f:
        assert tuple(next(csv.reader(f))) == engine.COLUMNS


# --- the deep learners ---------------------------------------------------------------------------
@needs_sb3
@pytest.mark.slow
@pytest.mark.parametrize("learner", ["dqn", "ppo"])
def test_a_deep_learner_trains_on_the_paper_model_and_its_saved_network_acts_the_same(learner, tmp_path):
    from selfrescue_mj.training import run_folder as runs
    from selfrescue_mj.training.evaluation import evaluate_run
    from selfrescue_mj.training.run import train

    budget = 2000 if learner == "dqn" else 6000  # past DQN's 1,000 of learning_starts; PPO steps 16 envs at once: each needs a whole trial within its share
    config = TrainConfig(env_id=PAPER, learner=learner, reward="standard", timesteps=budget, max_steps=300, seed=1)
    result = train(config, tmp_path / "run", progress=False)
    assert result.rows and all(1 <= r["steps"] <= 300 for r in result.rows)
    assert sum(r["steps"] for r in result.rows) <= budget + 256  # PPO rounds up to whole rollouts of 16 x 16
    assert all(r["escaped"] == (r["steps"] < 300) for r in result.rows)  # the -1 reward ends a trial only by escaping
    assert runs.read_metrics(tmp_path / "run") == [{k: v for k, v in r.items() if k != "env_steps"} for r in result.rows]
    assert [r["env_steps"] for r in result.rows] == sorted(r["env_steps"] for r in result.rows)
    with np.load(tmp_path / "run" / runs.TABLE_FILE, allow_pickle=False) as data:  # plain arrays, no pickle
        assert json.loads(str(data["header"]))["learner"] == learner
    loaded, _ = runs.load_table(tmp_path / "run", config)
    trained, _, _ = learn(config)  # the same run again in memory: the policy as training left it
    points = [(x, v) for x in np.linspace(-1.2, 0.5, 9) for v in np.linspace(-0.07, 0.07, 5)]
    assert [loaded.greedy(loaded.observe(*p)) for p in points] == [trained.greedy(trained.observe(*p)) for p in points]
    assert np.array_equal(np.array([loaded.observe(*p) for p in points]), np.array([trained.observe(*p) for p in points]))  # the normaliser too
    report = evaluate_run(tmp_path / "run", starts=3)
    assert report["episodes_trained"] == len(result.rows) and 0.0 <= report["success_rate"] <= 1.0


@pytest.mark.slow
@needs_sb3
def test_ppos_trials_that_end_together_past_the_budget_are_dropped():
    config = TrainConfig(env_id=PAPER, learner="ppo", reward="standard", episodes=3, max_steps=40, timesteps=2000, seed=0)
    policy, rows, _ = learn(config)
    assert len(rows) == 3 and policy.timesteps >= 16 * 40  # all 16 envs ended their first trial at step 40 together


@needs_sb3
@pytest.mark.slow
def test_ppo_on_the_rovers_full_observation_trains_and_is_evaluated_on_it():
    from selfrescue_mj.training.evaluation import evaluate_policy

    config = TrainConfig(env_id=ROVER, learner="ppo", observation="full", reward="standard", timesteps=3500, max_steps=150, seed=0)
    policy, rows, greedy_steps = learn(config, probe=True)
    assert rows and all(r["steps"] <= 150 for r in rows)
    assert greedy_steps is None or 0 < greedy_steps <= policy.timesteps
    assert policy.observation == "full" and policy.table(config.grid()) is None
    report = evaluate_policy(config, policy, starts=2, rocking=False)
    assert report["bottom_steps"] >= 1 and len(report["episodes"]) == 2


@needs_sb3
@pytest.mark.subprocess
@pytest.mark.slow
def test_a_damaged_network_file_and_a_resume_are_one_line_each(script, tmp_path):
    from selfrescue_mj.training import run_folder as runs

    out = tmp_path / "run"
    args = ("--env", PAPER, "--learner", "dqn", "--reward", "standard", "--timesteps", "1200", "--max-steps", "200")
    script("train.py", *args, "--out", out, "--quiet")
    assert_one_line_error(script("train.py", "--resume", out, "--quiet", check=False), "cannot be resumed")
    data = bytearray((out / runs.TABLE_FILE).read_bytes())
    data[len(data) // 2] ^= 0xFF
    (out / runs.TABLE_FILE).write_bytes(bytes(data))
    assert_one_line_error(script("evaluate.py", out, check=False), "is not a saved dqn network")


# --- the comparison ------------------------------------------------------------------------------
@needs_sb3
@pytest.mark.subprocess
@pytest.mark.slow
def test_the_comparison_command_puts_every_learner_in_one_table(script, tmp_path):
    from selfrescue_mj.experiments.comparison import CONTINUOUS, DEEP, TABULAR

    proc = script("learners.py", "--env", "paper", "--quick", "--continuous", "--out", tmp_path / "cmp", "--json", tmp_path / "cmp.json",
                  "--figures", tmp_path / "fig", "--jobs", "1", "--quiet")
    comparison, life = proc.stdout.split("single life")
    table = [line for line in comparison.splitlines() if line.startswith("| ") and not line.startswith("| method")]
    assert len(table) == len(TABULAR) + len(DEEP) + len(CONTINUOUS)
    lives = [line for line in life.splitlines() if line.startswith("| ") and not line.startswith("| method")]
    assert [line.split(" | ")[0] for line in lives] == [line.split(" | ")[0] for line in table if line.split(" | ")[0][2:] not in
                                                        ("PPO", "SAC", "TD3", "PPO, throttle")]
    assert all(line.split(" | ")[1] == "2" for line in lives)  # two seeds of each, as asked
    assert {line.split(" | ")[0][2:].split(",")[0] for line in table} == {"Q-learning", "Sarsa(lambda)", "DQN", "PPO", "SAC", "TD3"}
    assert "| PPO, throttle | 2 | " in comparison  # one env, so its trials come one after another
    summary = json.loads((tmp_path / "cmp.json").read_text())
    assert summary["minimum_time"] == 103 and len(summary["summaries"]) == len(table)
    for name in ("learners_paper", "learners_throttle_paper"):
        assert (tmp_path / "fig" / f"{name}.png").stat().st_size > 10_000
    assert {p.parent.name for p in (tmp_path / "cmp").rglob("results.csv")} == {"tabular", "deep", "continuous", "single_life_tabular",
                                                                              "single_life_deep"}
    rows = typed(engine.read_results(tmp_path / "cmp" / "deep"))
    assert {r["engine"] for r in rows} == {"sb3"} and all(r["probe"] == 1 for r in rows)
    # The throttle learners: on the continuous twin, each run's greedy throttle from the bottom kept, as long as its attempt.
    rows = typed(engine.read_results(tmp_path / "cmp" / "continuous"))
    kept = engine.read_trials(tmp_path / "cmp" / "continuous")
    assert {r["env_id"] for r in rows} == {PAPER_CONTINUOUS_ID} and {r["reward"] for r in rows} == {"continuous"}
    assert all(len(kept[r["task"]]["greedy_u"]) == r["bottom_steps"] and max(map(abs, kept[r["task"]]["greedy_u"])) <= 1 for r in rows)
    findings = proc.stdout.split("against bang-bang")[1].splitlines()[1:]
    assert [line.split(":")[0].strip() for line in findings] == ["SAC", "TD3", "PPO, throttle"]


def test_without_the_extra_a_deep_run_says_in_one_line_what_to_install(monkeypatch, tmp_path):
    from selfrescue_mj.core.errors import SetupError
    from selfrescue_mj.training.run import train

    monkeypatch.setitem(sys.modules, "stable_baselines3", None)  # an import of it now fails, as on a machine without it
    with pytest.raises(SetupError, match=r"pip install 'selfrescue_mj\[baselines\]'"):
        train(TrainConfig(env_id=PAPER, learner="dqn", reward="standard"), tmp_path / "run", progress=False)
    assert not (tmp_path / "run").exists() or not any((tmp_path / "run").iterdir())  # nothing written
