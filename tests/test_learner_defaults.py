"""Each learner brings its own hyperparameters: Sarsa(lambda) the book's, Q-learning the paper's; given ones win, and ones a learner cannot use are refused."""

from __future__ import annotations

import dataclasses

import pytest

from selfrescue_mj.learners.q_learning import QLearningConfig
from selfrescue_mj.learners.sarsa_lambda import SarsaLambdaConfig
from selfrescue_mj.training.config import PRESETS, ConfigError, TrainConfig, learner_defaults

HYPER = ("alpha", "gamma", "epsilon", "q_init")


def _defaults(cls) -> dict[str, float]:
    return {f.name: f.default for f in dataclasses.fields(cls) if f.name in (*HYPER, "lam")}


def test_sarsa_lambda_without_the_preset_takes_the_books_hyperparameters():
    config = TrainConfig(learner="sarsa_lambda", reward="standard")
    assert {name: getattr(config, name) for name in (*HYPER, "lam")} == _defaults(SarsaLambdaConfig)
    assert (config.alpha, config.gamma, config.epsilon) == (1.5, 1.0, 0.0)
    assert config.learning() == SarsaLambdaConfig()


def test_q_learning_keeps_the_papers_hyperparameters_and_its_config_json_is_unchanged():
    config = TrainConfig()
    assert {name: getattr(config, name) for name in HYPER} == _defaults(QLearningConfig)
    # The config.json of a default run is what it was before the defaults moved to the learners:
    # every hyperparameter written as a number, lam left out at its default.
    data = config.to_json()
    assert (data["alpha"], data["gamma"], data["epsilon"], data["q_init"]) == (0.5, 0.95, 0.1, 0.0)
    assert "lam" not in data
    assert TrainConfig.from_json(data) == config


def test_a_given_hyperparameter_wins_over_the_learners_default():
    assert TrainConfig(learner="sarsa_lambda", alpha=1.0).alpha == 1.0
    assert TrainConfig(learner="sarsa_lambda", epsilon=0.1).epsilon == 0.1
    assert TrainConfig(alpha=0.3).alpha == 0.3


def test_an_old_sarsa_config_with_every_value_written_loads_as_it_was():
    old = {**TrainConfig().to_json(), "learner": "sarsa_lambda", "alpha": 0.5, "gamma": 0.95, "epsilon": 0.1}
    config = TrainConfig.from_json(old)
    assert (config.alpha, config.gamma, config.epsilon, config.lam) == (0.5, 0.95, 0.1, 0.9)


def test_the_sarsa_preset_is_the_learner_and_its_reward_alone():
    assert PRESETS["sarsa_lambda"] == {"learner": "sarsa_lambda", "reward": "standard"}
    assert learner_defaults("sarsa_lambda")["alpha"] == SarsaLambdaConfig.alpha


@pytest.mark.parametrize(("options", "words"), [
    ({"learner": "sarsa_lambda", "bins": (10, 10)}, "bins does not apply"),
    ({"learner": "q_learning", "lam": 0.5}, "q_learning has no traces"),
    ({"learner": "dqn", "alpha": 0.3}, "not alpha"),
])
def test_an_option_the_learner_cannot_use_is_refused(options, words):
    with pytest.raises(ConfigError, match=words):
        TrainConfig(**options)


@pytest.mark.parametrize(("flags", "words"), [
    (["--learner", "sarsa_lambda", "--bins", "20"], "bins does not apply"),
    (["--lam", "0.9"], "q_learning has no traces"),
    (["--learner", "dqn", "--bins", "20", "20"], "not bins"),
])
def test_a_flag_the_learner_cannot_use_is_refused_even_at_its_default_value(flags, words):
    import argparse

    from selfrescue_mj.cli.options import add_config_arguments, config_from_args

    parser = argparse.ArgumentParser()
    add_config_arguments(parser)
    with pytest.raises(ConfigError, match=words):
        config_from_args(parser.parse_args(flags))
    assert config_from_args(parser.parse_args(["--learner", "sarsa_lambda", "--lam", "0.9"])).lam == 0.9  # its own option passes


def test_train_help_shows_each_learners_defaults():
    import argparse

    from selfrescue_mj.cli.options import add_config_arguments

    parser = argparse.ArgumentParser()
    add_config_arguments(parser)
    text = " ".join(parser.format_help().split())
    assert "(default: q_learning 0.5, sarsa_lambda 1.5)" in text
    assert "(default: q_learning 0.1, sarsa_lambda 0.0)" in text
    assert "(default: sarsa_lambda 0.9)" in text
