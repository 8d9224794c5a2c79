"""train --sensing onboard: the learner reads the rover's own estimate, the config says so, and what cannot be sensed is refused."""

from __future__ import annotations

import pytest

from selfrescue_mj.envs import PAPER_ENV_ID, ROVER_ENV_ID
from selfrescue_mj.envs.sensing import Onboard
from selfrescue_mj.training.config import ConfigError, TrainConfig


def test_an_onboard_config_makes_an_env_whose_sensed_state_is_the_estimate():
    config = TrainConfig(env_id=ROVER_ENV_ID, sensing="onboard", sensors="pitch_std=0.05", max_steps=50)
    env = config.make_env()
    assert isinstance(env, Onboard)
    env.reset(seed=3)
    for _ in range(20):
        env.step(2)
    true, sensed = env.unwrapped.paper_state(), env.unwrapped.sensed_state()
    assert sensed != pytest.approx(true, abs=0.0)  # the noisy estimate, not the simulator's state
    assert sensed == pytest.approx(true, abs=0.2)
    env.close()


def test_the_true_state_stays_the_default_and_old_configs_load_unchanged():
    config = TrainConfig(env_id=ROVER_ENV_ID)
    assert config.sensing == "true"
    assert "sensing" not in config.to_json() and "sensors" not in config.to_json()
    onboard = TrainConfig(env_id=ROVER_ENV_ID, sensing="onboard")
    assert TrainConfig.from_json(onboard.to_json()) == onboard


@pytest.mark.parametrize(("options", "words"), [
    ({"env_id": PAPER_ENV_ID, "sensing": "onboard"}, "has no sensors"),
    ({"env_id": ROVER_ENV_ID, "sensing": "onboard", "learner": "dqn"}, "tabular"),
    ({"env_id": ROVER_ENV_ID, "sensors": "latency=1"}, "give sensing onboard"),
    ({"env_id": ROVER_ENV_ID, "sensing": "onboard", "sensors": "latency=-1"}, "latency"),
    ({"env_id": ROVER_ENV_ID, "sensing": "imu"}, "unknown sensing"),
])
def test_what_cannot_be_sensed_is_refused_in_one_line(options, words):
    with pytest.raises(ConfigError, match=words):
        TrainConfig(**options)


@pytest.mark.slow
def test_evaluate_runs_a_true_state_run_and_its_exported_table_on_the_onboard_estimate(tmp_path):
    import json

    from conftest import assert_one_line_error, run_script

    run = tmp_path / "run"
    run_script("train.py", "--episodes", 3, "--max-steps", 300, "--out", run, "--quiet")
    true = json.loads(run_script("evaluate.py", run, "--starts", 2, "--json", "-").stdout)
    onboard = json.loads(run_script("evaluate.py", run, "--starts", 2, "--sensing", "onboard", "--sensors", "latency=1",
                                    "--json", "-").stdout)
    assert (true["sensing"], onboard["sensing"]) == ("true", "onboard")
    assert [e["x0"] for e in true["episodes"]] == [e["x0"] for e in onboard["episodes"]]  # the same starts, read otherwise
    exported = tmp_path / "policy.json"
    run_script("export.py", run, "--format", "json", "--out", exported)
    report = json.loads(run_script("evaluate.py", exported, "--starts", 2, "--sensing", "onboard", "--json", "-").stdout)
    assert report["sensing"] == "onboard" and len(report["episodes"]) == 2
    assert_one_line_error(run_script("evaluate.py", run, "--sensors", "latency=1", check=False), "give --sensing onboard")
