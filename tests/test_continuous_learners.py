"""SAC, TD3 and PPO on a continuous throttle: which learner trains on which env (one line refusing the rest), the RL Zoo's MountainCarContinuous-v0 hyperparameters as SB3 receives them, short real runs, and their saved networks."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from selfrescue_mj.cli import main
from selfrescue_mj.envs import PAPER_CONTINUOUS_ID, PAPER_ENV_ID, ROVER_CONTINUOUS_ID, ROVER_ENV_ID, ROVER_V0_ID
from selfrescue_mj.learners import deep
from selfrescue_mj.training import run_folder as runs
from selfrescue_mj.training.config import PRESETS, ConfigError, TrainConfig
from selfrescue_mj.training.run import learn, train

TINY = {"env_id": PAPER_CONTINUOUS_ID, "reward": "continuous", "timesteps": 64, "max_steps": 32, "episodes": 1000}
"""A run of 64 environment steps in trials of 32 decisions: two trials."""


# --- which learner on which env ------------------------------------------------------------------
@pytest.mark.parametrize("changes, message", [
    ({"learner": "sac", "env_id": PAPER_ENV_ID}, f"sac acts with a throttle in [-1, 1], which {PAPER_ENV_ID} does not take: "
                                                 f"use --env {PAPER_CONTINUOUS_ID}"),
    ({"learner": "td3", "env_id": ROVER_ENV_ID}, f"use --env {ROVER_CONTINUOUS_ID}"),
    ({"learner": "sac", "env_id": ROVER_V0_ID}, f"use one of {ROVER_CONTINUOUS_ID}, {PAPER_CONTINUOUS_ID}"),
    ({**PRESETS["td3"], "env_id": PAPER_ENV_ID}, f"td3 acts with a throttle in [-1, 1], which {PAPER_ENV_ID} does not take"),  # not the reward
    ({"learner": "q_learning", "env_id": PAPER_CONTINUOUS_ID, "reward": "continuous"},
     f"q_learning chooses among three actions; {PAPER_CONTINUOUS_ID} takes a throttle in [-1, 1]: train ppo, sac or td3 on it, "
     f"or q_learning on {PAPER_ENV_ID}"),
    ({"learner": "dqn", "env_id": ROVER_CONTINUOUS_ID, "reward": "standard"}, f"or dqn on {ROVER_ENV_ID}"),
    ({"learner": "sarsa_lambda", "env_id": ROVER_CONTINUOUS_ID}, "sarsa_lambda chooses among three actions"),
    ({"learner": "dqn", "env_id": PAPER_ENV_ID, "reward": "continuous"}, "reward continuous is Gymnasium's continuous reward, for the continuous envs"),
    ({"learner": "sac", "env_id": PAPER_CONTINUOUS_ID, "reward": "potential"}, "unknown reward 'potential'; choose one of: standard"),
    ({"learner": "sac", "env_id": PAPER_CONTINUOUS_ID, "observation": "full"}, "the paper's car has only (x, v)"),
    ({"learner": "sac", "env_id": PAPER_CONTINUOUS_ID, "alpha": 0.3}, "sac takes the RL Zoo's hyperparameters"),
    ({"learner": "td3", "env_id": ROVER_CONTINUOUS_ID, "sensing": "onboard"}, "sensing onboard is for the tabular learners, not td3"),
])
def test_a_learner_on_an_env_whose_action_it_cannot_take_is_refused(changes, message):
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(")", r"\)").replace("[", r"\[").replace("]", r"\]")):
        TrainConfig(**changes)


def test_the_sac_and_td3_presets_train_on_the_rovers_continuous_twin_with_gymnasiums_reward():
    for name in ("sac", "td3"):
        config = TrainConfig(**PRESETS[name])
        assert (config.learner, config.env_id, config.reward, config.continuous) == (name, ROVER_CONTINUOUS_ID, "continuous", True)
    assert not TrainConfig(**PRESETS["ppo"]).continuous


@pytest.mark.slow
def test_a_wrong_learner_for_the_env_is_one_line_from_train(capsys, tmp_path):
    with pytest.raises(SystemExit) as exit_:
        main(["train", "--learner", "sac", "--env", PAPER_ENV_ID, "--out", str(tmp_path / "run")])
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"selfrescue-mj: error: sac acts with a throttle in [-1, 1], which {PAPER_ENV_ID} does not take: use --env {PAPER_CONTINUOUS_ID}"]
    assert not (tmp_path / "run").exists()


# --- the Zoo's hyperparameters as SB3 receives them --------------------------------------------------
def _model(learner: str):
    config = TrainConfig(learner=learner, **TINY)
    vec = deep._vec_env(config)
    return config, vec, deep._model(config, vec)


@pytest.mark.slow
def test_sac_gets_the_zoos_mountain_car_continuous_entry():
    config, vec, model = _model("sac")
    assert (model.learning_rate, model.buffer_size, model.batch_size, model.gamma, model.tau, model.learning_starts) == (
        3e-4, 50_000, 512, 0.9999, 0.01, 0)
    assert (model.train_freq.frequency, model.gradient_steps, model.use_sde, float(model.ent_coef_tensor)) == (32, 32, True, pytest.approx(0.1))
    assert [layer.out_features for layer in model.actor.latent_pi if hasattr(layer, "out_features")] == [64, 64]
    assert float(model.actor.log_std.detach().mean()) == pytest.approx(-3.67)  # gSDE's log_std, from log_std_init
    assert vec.num_envs == 1 and deep.default_timesteps(config) == 50_000
    assert "use_sde" not in deep.ZOO_CONTINUOUS["sac"]["policy_kwargs"]  # the constant is not written into by SB3
    vec.close()


@pytest.mark.slow
def test_td3_gets_the_zoos_entry_with_its_ornstein_uhlenbeck_noise():
    from stable_baselines3.common.noise import OrnsteinUhlenbeckActionNoise

    config, vec, model = _model("td3")
    assert isinstance(model.action_noise, OrnsteinUhlenbeckActionNoise)
    assert np.array_equal(model.action_noise._sigma, [0.5]) and np.array_equal(model.action_noise._mu, [0.0])
    assert (model.learning_rate, model.batch_size, model.train_freq.frequency, model.gradient_steps) == (1e-3, 256, 1, 1)
    assert [layer.out_features for layer in model.actor.mu if hasattr(layer, "out_features")] == [400, 300, 1]
    assert deep.default_timesteps(config) == 300_000
    vec.close()


@pytest.mark.slow
def test_ppo_on_a_continuous_env_gets_the_zoos_continuous_entry_on_one_normalised_env():
    from stable_baselines3.common.vec_env import VecNormalize

    config, vec, model = _model("ppo")
    assert isinstance(vec, VecNormalize) and vec.num_envs == 1 and vec.gamma == 0.9999
    assert (model.n_steps, model.batch_size, model.n_epochs, model.gamma, model.gae_lambda, model.ent_coef, model.vf_coef) == (
        8, 256, 10, 0.9999, 0.9, 0.00429, 0.19)
    assert (model.max_grad_norm, model.use_sde, model.learning_rate, model.clip_range(1.0)) == (5, True, 7.77e-05, 0.1)
    assert model.policy.ortho_init is False
    assert deep.default_timesteps(config) == 20_000
    vec.close()
    discrete = TrainConfig(learner="ppo", env_id=PAPER_ENV_ID, reward="standard")
    plain = deep._vec_env(discrete)
    assert plain.num_envs == deep.PPO_ENVS and plain.gamma == deep.ZOO["ppo"]["gamma"]  # PPO on three actions as before
    assert deep.default_timesteps(discrete) == deep.DEFAULT_TIMESTEPS
    plain.close()


# --- short real runs ------------------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("learner", ["sac", "td3", "ppo"])
def test_a_short_continuous_run_trains_its_budget_and_acts_with_a_throttle(learner, tmp_path, monkeypatch):
    monkeypatch.setenv("SB3_LOGDIR", str(tmp_path / "sb3"))  # where SB3's default logger would make its folder
    config = TrainConfig(learner=learner, **TINY)
    policy, rows, greedy = learn(config, probe=True)
    assert not (tmp_path / "sb3").exists()  # the learners log nowhere: the run folder keeps the metrics
    assert policy.timesteps == 64 and [r["steps"] for r in rows] == [32, 32]
    assert [r["env_steps"] for r in rows] == [32, 64]
    assert all(r["return"] <= 0.0 for r in rows)  # no goal in 32 decisions: only the -0.1 u^2 costs
    u = policy.greedy(policy.observe(-0.5, 0.01))
    assert isinstance(u, float) and -1.0 <= u <= 1.0
    assert policy.table(config.grid()) is None  # no three-action table to draw
    assert greedy is None


@pytest.mark.slow
def test_a_sac_run_folder_holds_a_network_that_loads_to_the_same_throttles(tmp_path):
    config = TrainConfig(learner="sac", **TINY)
    result = train(config, tmp_path / "run", progress=False)
    assert result.episodes_done == 2
    loaded, meta = runs.load_table(tmp_path / "run", config)
    again, _, _ = learn(config)
    states = [(-0.5, 0.0), (-0.9, 0.03), (0.2, -0.05)]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        throttles = [loaded.greedy(loaded.observe(x, v)) for x, v in states]
    assert throttles == [again.greedy(again.observe(x, v)) for x, v in states]  # same seed, same network
    assert meta["episodes_done"] == 2 and loaded.continuous


@pytest.mark.slow
def test_sac_trains_on_the_rovers_continuous_twin_on_its_full_observation():
    config = TrainConfig(learner="sac", observation="full", **{**TINY, "env_id": ROVER_CONTINUOUS_ID})
    policy, rows, _ = learn(config)
    assert policy.timesteps == 64 and [r["steps"] for r in rows] == [32, 32]
    env = config.make_env()
    env.reset(seed=0)
    u = policy.greedy(policy.observe_env(env.unwrapped))  # on the rover's 7 numbers, not (x, v)
    assert isinstance(u, float) and -1.0 <= u <= 1.0
    env.close()


# --- against bang-bang -----------------------------------------------------------------------------
def _throttle_store(u_of_seed, escaped=True):
    """A learners data file as reproduce writes it, with SAC's throttles (one run per seed) only."""
    rows = [{"env_id": PAPER_CONTINUOUS_ID, "learner": "sac", "reward": "continuous", "observation": "paper_state", "seed": seed,
             "bottom_escaped": escaped, "bottom_steps": len(u) if escaped else 1000} for seed, u in u_of_seed.items()]
    throttles = [{"method": "SAC", "seed": seed, "u": list(u)} for seed, u in u_of_seed.items()]
    return rows, {"minimum_time": 103, "throttles": throttles, "bang_bang_u": [1] * 40 + [-1] * 40 + [1] * 23}


@pytest.mark.parametrize(("level", "share", "verdict"), [(1.0, "100%", "its control is bang-bang"), (0.94, "0%", "its control is not bang-bang")])
def test_the_page_says_whether_the_throttle_is_bang_bang_as_its_data_say(level, share, verdict):
    from selfrescue_mj.reports.learners_data import throttle_lines

    rng = np.random.default_rng(0)
    rows, extra = _throttle_store({seed: level * np.sign(rng.normal(size=110)) for seed in range(5)})
    text = "\n".join(throttle_lines("paper", "the paper's model", {"extra": extra}, rows))
    assert f"SAC: full throttle in {share} [{share}, {share}] of its greedy decisions, so {verdict}" in text
    assert "| SAC | 5 | " in text and "5 of 5 greedy policies escape" in text
    assert "stands still" not in text
    assert "the fastest escape found is bang-bang." in text
    extra["bang_bang_u"][40:43] = [0, 0, 0]
    assert "is bang-bang but for 3 decisions of coasting (u = 0)" in "\n".join(throttle_lines("paper", "the paper's model", {"extra": extra}, rows))


def test_a_policy_that_holds_the_throttle_near_zero_is_said_to_stand_still():
    from selfrescue_mj.reports.learners_data import throttle_lines

    rng = np.random.default_rng(0)
    rows, extra = _throttle_store({seed: 0.01 * rng.normal(size=1000).clip(-3, 3) for seed in range(5)}, escaped=False)
    text = "\n".join(throttle_lines("paper", "the paper's model", {"extra": extra}, rows))
    assert "| SAC | 5 | 0% [0%, 0%] | 0 | 100% [100%, 100%] | 0 of 5 |" in text
    assert "It holds the throttle near zero (|u| <= 0.05) in 100% [100%, 100%] of them: it stands still" in text
    rows, extra = _throttle_store({seed: 0.2 * np.ones(1000) for seed in range(5)}, escaped=False)  # slow, but not still
    assert "stands still" not in "\n".join(throttle_lines("paper", "the paper's model", {"extra": extra}, rows))


def test_a_share_whose_interval_crosses_the_line_is_undecided_and_a_failure_is_censored():
    from selfrescue_mj.reports.learners_data import throttle_lines

    shares = {0: 0.7, 1: 0.8, 2: 0.9, 3: 1.0, 4: 1.0}
    rows, extra = _throttle_store({seed: [1.0] * round(100 * share) + [0.2] * round(100 * (1 - share)) for seed, share in shares.items()},
                                  escaped=False)
    text = "\n".join(throttle_lines("paper", "the paper's model", {"extra": extra}, rows))
    assert "is undecided" in text and "0 of 5 greedy policies escape" in text
    assert "> 9.71" in text  # the failures' decisions over the minimum, censored at the cap (1000 / 103)


def test_without_throttle_data_the_page_says_how_to_measure_it():
    from selfrescue_mj.reports.learners_data import throttle_lines

    assert "`selfrescue-mj learners --continuous`" in throttle_lines("rover", "the MuJoCo rover", {"extra": {"minimum_time": 104}}, [])[0]
