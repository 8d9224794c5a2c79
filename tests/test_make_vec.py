"""Vectorised envs: ``gymnasium.make_vec`` builds every env the package registers, sync and async, each sub-env the single env of its seed; Stable-Baselines3 trains on a vector of 4."""

from __future__ import annotations

import warnings

import gymnasium
import numpy as np
import pytest

import selfrescue_mj  # noqa: F401  (registers the envs)
from selfrescue_mj.envs import CONTINUOUS_ENV_IDS, ENV_IDS, PAPER_CONTINUOUS_ID, PAPER_ENV_ID

PACKAGE_ENVS = sorted(env_id for env_id in gymnasium.registry if env_id.startswith("selfrescue_mj/"))
SEED = 5
STEPS = 12
N_ENVS = 3


def actions_for(space: gymnasium.Space, n_envs: int) -> list[np.ndarray]:
    """STEPS batched actions for ``n_envs`` sub-envs of ``space``'s single env, the same every call."""
    rng = np.random.default_rng(0)
    if isinstance(space, gymnasium.spaces.Discrete):
        return [rng.integers(0, 3, n_envs) for _ in range(STEPS)]
    return [rng.uniform(-1.0, 1.0, (n_envs, 1)).astype(np.float32) for _ in range(STEPS)]


def vector_run(env_id: str, mode: str) -> list[np.ndarray]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # PitEscape-v0 is out of date, on purpose
        vec = gymnasium.make_vec(env_id, num_envs=N_ENVS, vectorization_mode=mode)
    try:
        obs, _ = vec.reset(seed=SEED)
        out = [obs]
        single = vec.single_action_space
        for action in actions_for(single, N_ENVS):
            obs, reward, terminated, truncated, _ = vec.step(action)
            out += [obs, reward, terminated, truncated]
        return out
    finally:
        vec.close()


def single_runs(env_id: str) -> list[list[np.ndarray]]:
    """Each sub-env's run alone: make_vec seeds sub-env i with SEED + i."""
    runs = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        envs = [gymnasium.make(env_id) for _ in range(N_ENVS)]
    batched = actions_for(envs[0].action_space, N_ENVS)
    for i, env in enumerate(envs):
        obs, _ = env.reset(seed=SEED + i)
        out = [obs]
        for action in batched:
            obs, reward, terminated, truncated, _ = env.step(action[i])
            out += [obs, reward, terminated, truncated]
        runs.append(out)
        env.close()
    return runs


def test_every_env_the_package_trains_on_is_registered_and_listed():
    assert set(PACKAGE_ENVS) == {*ENV_IDS, *CONTINUOUS_ENV_IDS}


@pytest.mark.parametrize("env_id", [PAPER_ENV_ID, PAPER_CONTINUOUS_ID])
def test_make_vec_sync_gives_each_sub_env_the_single_envs_run_of_its_seed(env_id):
    batched = vector_run(env_id, "sync")
    for i, alone in enumerate(single_runs(env_id)):
        for got, want in zip(batched, alone, strict=True):
            assert np.array_equal(np.asarray(got)[i], want)


@pytest.mark.slow
@pytest.mark.parametrize("env_id", PACKAGE_ENVS)
def test_make_vec_async_runs_every_env_as_sync_does(env_id):
    sync, asynchronous = vector_run(env_id, "sync"), vector_run(env_id, "async")
    assert all(np.array_equal(a, b) for a, b in zip(sync, asynchronous, strict=True))
    assert sync[0].shape[0] == N_ENVS


@pytest.mark.slow
@pytest.mark.parametrize("env_id", [e for e in PACKAGE_ENVS if e not in (PAPER_ENV_ID, PAPER_CONTINUOUS_ID)])
def test_make_vec_sync_gives_each_rover_sub_env_the_single_envs_run_of_its_seed(env_id):
    batched = vector_run(env_id, "sync")
    for i, alone in enumerate(single_runs(env_id)):
        for got, want in zip(batched, alone, strict=True):
            assert np.array_equal(np.asarray(got)[i], want)


def _trained_on_four(vec_env_cls, **vec_kwargs):
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    from selfrescue_mj.learners.deep import ZOO_CONTINUOUS

    # make_vec_env asks for render_mode="rgb_array" unless told otherwise, as a researcher's script would leave it
    vec = make_vec_env(PAPER_CONTINUOUS_ID, n_envs=4, seed=SEED, vec_env_cls=vec_env_cls, **vec_kwargs)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # the Zoo's batch of 256 over a rollout of 4 x 8
            model = PPO("MlpPolicy", vec, seed=SEED, device="cpu", **ZOO_CONTINUOUS["ppo"])
        before = [p.detach().clone() for p in model.policy.parameters()]
        n_steps = ZOO_CONTINUOUS["ppo"]["n_steps"]
        model.learn(total_timesteps=4 * n_steps * 2)
        after = list(model.policy.parameters())
    finally:
        vec.close()
    return model, before, after, n_steps


@pytest.mark.slow
def test_sb3_trains_on_a_vector_of_four_continuous_envs(tmp_path, monkeypatch):
    from stable_baselines3.common.vec_env import DummyVecEnv

    monkeypatch.setenv("SB3_LOGDIR", str(tmp_path))  # SB3's default logger makes a folder at every learn(), in /tmp unless told
    model, before, after, n_steps = _trained_on_four(DummyVecEnv)
    assert model.n_envs == 4
    assert model.num_timesteps == 4 * n_steps * 2  # two rollouts of n_steps on each of the 4
    assert any(not np.array_equal(b.numpy(), a.detach().numpy()) for b, a in zip(before, after, strict=True))


@pytest.mark.slow
def test_sb3_trains_on_four_continuous_envs_in_subprocesses(tmp_path, monkeypatch):
    from stable_baselines3.common.vec_env import SubprocVecEnv

    monkeypatch.setenv("SB3_LOGDIR", str(tmp_path))
    model, before, after, n_steps = _trained_on_four(SubprocVecEnv, vec_env_kwargs={"start_method": "fork"})
    assert model.n_envs == 4 and model.num_timesteps == 4 * n_steps * 2
    assert any(not np.array_equal(b.numpy(), a.detach().numpy()) for b, a in zip(before, after, strict=True))
