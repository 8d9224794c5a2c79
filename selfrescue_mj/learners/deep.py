"""The field's deep learners on the same benchmark: Stable-Baselines3's DQN, PPO, SAC and TD3, with the RL Zoo's mountain-car hyperparameters.

They train through SB3's own loop on the unmodified Gymnasium env (``TrainConfig.make_env``: the
same reward, options and step cap as the tabular learners), observing the paper's (x, v)
(``wrappers.PaperState``) or, on the rover, its full 7-number observation (``observation =
"full"``). What the project measures of every learner is measured of them too: a metrics row
per trial (steps, escape, return), the environment steps to the first escape, and the
environment steps of training before the greedy policy first escapes from the bottom.

The hyperparameters are the RL Zoo's tuned ones for Gymnasium's MountainCar-v0
(rl-baselines3-zoo, ``hyperparams/dqn.yml`` and ``ppo.yml``), taken unchanged except the budget:
our trial lasts up to 1000 decisions where MountainCar-v0's lasts 200, and this machine has two
cores, so both learners get the DQN entry's 120,000 environment steps unless a run sets
``timesteps`` (PPO's own entry asks for 1,000,000 over 16 envs); DQN's exploration schedule is a
fraction of that budget. Nothing was tuned here.

On the continuous envs (``envs.CONTINUOUS_ENV_IDS``: the throttle u in [-1, 1]) SAC, TD3 and PPO
train with the RL Zoo's entries for Gymnasium's MountainCarContinuous-v0 (``hyperparams/sac.yml``,
``td3.yml`` and ``ppo.yml``, read at rl-baselines3-zoo commit 22e3ff2, 2026-04-23), budget
included: 50,000 steps for SAC, 300,000 for TD3, 20,000 for PPO (``ZOO_CONTINUOUS_TIMESTEPS``).

A trained network is saved as plain arrays (its ``state_dict`` and, for PPO, the observation
normaliser's mean and variance) with a JSON header: no pickle is written or read, so SB3's own
``save``/``load`` (cloudpickle) are not used.
"""

from __future__ import annotations

import copy
import os
import time
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np

from selfrescue_mj.core import saved
from selfrescue_mj.core.errors import SetupError

CONTINUOUS_LEARNERS = ("sac", "td3")
"""The learners of a continuous action only: they train on the continuous envs."""
DEEP_LEARNERS = ("dqn", "ppo", *CONTINUOUS_LEARNERS)
"""The learners this module trains (PPO on either action: the discrete envs' three, or the continuous twins' throttle)."""
OBSERVATIONS = ("paper_state", "full")
"""What a deep learner observes: the paper's (x, v), or (the rover only) the env's own observation."""
DEFAULT_TIMESTEPS = 120_000
"""Environment steps of training when a run does not set ``timesteps``: the RL Zoo's DQN budget for
MountainCar-v0, given to PPO too so that both have the same."""
ZOO: dict[str, dict[str, Any]] = {
    "dqn": {"learning_rate": 4e-3, "batch_size": 128, "buffer_size": 10_000, "learning_starts": 1000, "gamma": 0.98,
            "target_update_interval": 600, "train_freq": 16, "gradient_steps": 8, "exploration_fraction": 0.2,
            "exploration_final_eps": 0.07, "policy_kwargs": {"net_arch": [256, 256]}},
    "ppo": {"n_steps": 16, "gae_lambda": 0.98, "gamma": 0.99, "n_epochs": 4, "ent_coef": 0.0},
}
"""The RL Zoo's MountainCar-v0 entries, less their budget; PPO's also normalises observations and
rewards (``normalize: true``) over 16 envs (``PPO_ENVS``)."""
ZOO_CONTINUOUS: dict[str, dict[str, Any]] = {
    "sac": {"learning_rate": 3e-4, "buffer_size": 50_000, "batch_size": 512, "ent_coef": 0.1, "train_freq": 32, "gradient_steps": 32,
            "gamma": 0.9999, "tau": 0.01, "learning_starts": 0, "use_sde": True,
            "policy_kwargs": {"log_std_init": -3.67, "net_arch": [64, 64]}},
    "td3": {"gradient_steps": 1, "train_freq": 1, "learning_rate": 1e-3, "batch_size": 256, "policy_kwargs": {"net_arch": [400, 300]}},
    "ppo": {"batch_size": 256, "n_steps": 8, "gamma": 0.9999, "learning_rate": 7.77e-05, "ent_coef": 0.00429, "clip_range": 0.1,
            "n_epochs": 10, "gae_lambda": 0.9, "max_grad_norm": 5, "vf_coef": 0.19, "use_sde": True,
            "policy_kwargs": {"log_std_init": -3.29, "ortho_init": False}},
}
"""The RL Zoo's MountainCarContinuous-v0 entries (rl-baselines3-zoo ``hyperparams/sac.yml``, ``td3.yml``,
``ppo.yml``), unchanged, less their budget (``ZOO_CONTINUOUS_TIMESTEPS``), TD3's noise
(``TD3_NOISE_STD``) and PPO's ``normalize: true`` and ``n_envs: 1``, which ``_vec_env`` applies.
Every other hyperparameter is SB3's default, as in the Zoo."""
ZOO_CONTINUOUS_TIMESTEPS = {"sac": 50_000, "td3": 300_000, "ppo": 20_000}
"""The RL Zoo's ``n_timesteps`` of those entries: a continuous learner's default budget."""
TD3_NOISE_STD = 0.5
"""The Zoo's TD3 entry: ``noise_type: 'ornstein-uhlenbeck'``, ``noise_std: 0.5``, which the Zoo
builds as SB3's OrnsteinUhlenbeckActionNoise of that sigma around 0."""
PPO_ENVS = 16
"""PPO's parallel envs (the RL Zoo's ``n_envs``), stepped in one process (``DummyVecEnv``)."""
PROBE_EVERY = 1000
"""Least environment steps between two greedy probes from the bottom during training: the
resolution of "steps until the greedy policy escapes", and a bound on what probing costs."""
FORMAT_VERSION = 1
INSTALL_HINT = "the deep learners need the baselines extra: pip install 'selfrescue_mj[baselines]'"


def _sb3():
    try:
        import stable_baselines3
        import torch
    except ImportError:
        raise SetupError(INSTALL_HINT) from None
    return stable_baselines3, torch


def observation_env(config, **render):
    """``config``'s env as the deep learner sees it: PaperState on (x, v), or the env itself."""
    from selfrescue_mj.envs.wrappers import PaperState

    env = config.make_env(**render)
    return env if config.observation == "full" else PaperState(env)


def _model(config, vec_env):
    from stable_baselines3.common.logger import Logger

    sb3, torch = _sb3()
    torch.set_num_threads(1)  # one core per run: a sweep runs one per core
    if config.continuous:
        model = _continuous_model(sb3, config, vec_env)
    elif config.learner == "dqn":
        model = sb3.DQN("MlpPolicy", vec_env, seed=config.seed, device="cpu", verbose=0, **ZOO["dqn"])
    else:
        model = sb3.PPO("MlpPolicy", vec_env, seed=config.seed, device="cpu", verbose=0, **ZOO["ppo"])
    # A logger that writes nowhere: SB3's default makes an empty folder in the temporary
    # directory at every learn() (one per run of a sweep), and the run folder holds the metrics.
    model.set_logger(Logger(folder=None, output_formats=[]))
    return model


def _continuous_model(sb3, config, vec_env):
    """SAC, TD3 or PPO on a throttle in [-1, 1], with the Zoo's MountainCarContinuous-v0 entry."""
    kwargs = copy.deepcopy(ZOO_CONTINUOUS[config.learner])  # SB3 writes into policy_kwargs
    if config.learner == "td3":
        from stable_baselines3.common.noise import OrnsteinUhlenbeckActionNoise

        n = vec_env.action_space.shape[0]
        kwargs["action_noise"] = OrnsteinUhlenbeckActionNoise(mean=np.zeros(n), sigma=TD3_NOISE_STD * np.ones(n))
    algorithm = {"sac": sb3.SAC, "td3": sb3.TD3, "ppo": sb3.PPO}[config.learner]
    with warnings.catch_warnings():  # PPO's batch of 256 over a rollout of 8 steps: the Zoo's own setting
        warnings.filterwarnings("ignore", "You have specified a mini-batch size", UserWarning)
        return algorithm("MlpPolicy", vec_env, seed=config.seed, device="cpu", verbose=0, **kwargs)


def default_timesteps(config) -> int:
    """The budget of a run that does not set ``timesteps``: the Zoo's MountainCarContinuous-v0
    budget on a continuous env, else ``DEFAULT_TIMESTEPS``."""
    return ZOO_CONTINUOUS_TIMESTEPS[config.learner] if config.continuous else DEFAULT_TIMESTEPS


def _vec_env(config, envs: int | None = None):
    """The vectorised env SB3 trains on: PPO's ``PPO_ENVS`` (or ``envs``) side by side, DQN's one;
    on a continuous env one (the Zoo's ``n_envs: 1``), normalised for PPO with its own gamma."""
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    n = envs or (PPO_ENVS if config.learner == "ppo" and not config.continuous else 1)
    vec = DummyVecEnv([lambda: Monitor(observation_env(config))] * n)
    vec.seed(config.seed)
    if config.learner == "ppo":
        vec = VecNormalize(vec, gamma=(ZOO_CONTINUOUS if config.continuous else ZOO)["ppo"]["gamma"])
    return vec


class DeepPolicy:
    """A trained network as the project's ``Policy``: ``greedy`` acts on what ``observe`` (the
    paper's (x, v)) or ``observe_env`` (the env's own observation) gives."""

    def __init__(self, learner: str, observation: str, policy, obs_mean: np.ndarray | None, obs_var: np.ndarray | None, low, high):
        self.learner, self.observation, self.policy = learner, observation, policy
        self._mean, self._std = obs_mean, None if obs_var is None else np.sqrt(obs_var + 1e-8)
        self._low, self._high = np.asarray(low, dtype=np.float64), np.asarray(high, dtype=np.float64)
        self.continuous = policy.action_space.shape == (1,) and policy.action_space.dtype.kind == "f"
        """Whether it acts with a throttle u in [-1, 1] (``greedy`` gives a float) rather than one of three actions."""
        self.rng = None  # the loop's tie-breaking generator: a network has no ties to break
        self.timesteps: int | None = None  # environment steps trained, when it has just been trained
        if observation == "full":
            self.observe_env = lambda base: self._normalise(base._get_obs())

    def _normalise(self, obs: np.ndarray) -> np.ndarray:
        obs = np.clip(np.asarray(obs, dtype=np.float64), self._low, self._high)
        if self._mean is not None:
            obs = np.clip((obs - self._mean) / self._std, -10.0, 10.0)  # as VecNormalize, clip_obs 10
        return obs.astype(np.float32)

    def observe(self, x: float, v: float) -> np.ndarray:
        return self._normalise(np.array((x, v)))

    def greedy(self, state) -> int | float:
        action, _ = self.policy.predict(state, deterministic=True)
        return float(action[0]) if self.continuous else int(action)

    def table(self, grid) -> np.ndarray | None:
        """DQN's Q at the centres of ``grid``'s cells (numbered as the grid numbers them), for the
        replay to draw; None for PPO (it learns no action values) and on the full observation
        (a cell is not a 7-number state)."""
        if self.learner != "dqn" or self.observation == "full":
            return None
        import torch

        xs, vs = grid.centres()
        obs = np.array([self.observe(x, v) for x in xs for v in vs])
        with torch.no_grad():
            return self.policy.q_net(torch.as_tensor(obs)).numpy().astype(np.float64)

    def state_arrays(self) -> dict[str, np.ndarray]:
        arrays = {f"param/{name}": value.detach().cpu().numpy() for name, value in self.policy.state_dict().items()}
        if self._mean is not None:
            arrays["obs_mean"], arrays["obs_var"] = self._mean, self._std**2 - 1e-8
        return arrays

    def save(self, path: str | os.PathLike, metadata: dict[str, Any]) -> None:
        """The network's parameters and normaliser as plain arrays, a JSON header; atomic."""
        header = {"format_version": FORMAT_VERSION, "learner": self.learner, "observation": self.observation, "metadata": metadata}
        saved.save(path, self.state_arrays(), header)

    @classmethod
    def load(cls, path: str | os.PathLike, config) -> tuple[DeepPolicy, dict[str, Any]]:
        """The network saved at ``path`` for ``config`` (built afresh, then its parameters set);
        ValueError with a one-line reason for a file that is not one."""
        _, torch = _sb3()
        arrays, header, _ = saved.load(path, f"{config.learner} network", FORMAT_VERSION)
        if header.get("learner") != config.learner or header.get("observation") != config.observation:
            raise ValueError(f"{path} holds a {header.get('learner')!r} network on {header.get('observation')!r}, "
                             f"not {config.learner!r} on {config.observation!r}")
        if config.learner == "ppo" and not {"obs_mean", "obs_var"} <= set(arrays):
            raise ValueError(f"{path} holds a PPO network without its observation normaliser")
        vec = _vec_env(config, envs=1)  # the network does not depend on how many envs trained it
        try:
            with warnings.catch_warnings():  # PPO's batch size against one env's rollout: nothing is trained here
                warnings.simplefilter("ignore", UserWarning)
                model = _model(config, vec)
            params = {name[len("param/"):]: torch.from_numpy(np.array(value)) for name, value in arrays.items() if name.startswith("param/")}
            try:
                model.policy.load_state_dict(params)
            except (RuntimeError, KeyError) as err:
                raise ValueError(f"{path} does not fit a {config.learner} network: {str(err).splitlines()[0]}") from None
            space = vec.observation_space
        finally:
            vec.close()
        if not all(np.isfinite(v).all() for v in arrays.values() if v.dtype.kind == "f"):
            raise ValueError(f"{path} holds non-finite parameters")
        policy = cls(config.learner, config.observation, model.policy, arrays.get("obs_mean"), arrays.get("obs_var"),
                     space.low, space.high)
        return policy, saved.metadata(path, header)


def _policy_of(model, vec_env, config) -> DeepPolicy:
    from stable_baselines3.common.vec_env import VecNormalize

    mean = var = None
    if isinstance(vec_env, VecNormalize):
        mean, var = vec_env.obs_rms.mean.copy(), vec_env.obs_rms.var.copy()
    space = vec_env.observation_space
    return DeepPolicy(config.learner, config.observation, model.policy, mean, var, space.low, space.high)


def learn(config, *, until_first_escape: bool = False, probe: bool = False, should_stop: Callable[[], bool] | None = None,
          on_trial: Callable[[dict[str, Any]], None] | None = None) -> tuple[DeepPolicy, list[dict[str, Any]], int | None]:
    """Train ``config``'s deep learner: for ``timesteps`` environment steps (or ``default_timesteps``),
    ending early after ``config.episodes`` trials, at the first escape with ``until_first_escape``,
    or when ``should_stop()``. Returns its policy, a metrics row per finished trial (as
    ``training.metrics_row``; epsilon is DQN's exploration rate then, 0 for PPO) and, with
    ``probe``, the environment steps trained before the greedy policy first escaped from the
    bottom (probed at trial ends, at most every ``PROBE_EVERY`` steps; None if it never did).
    Each row also holds ``env_steps``, the environment steps taken when its trial ended: PPO's 16
    envs run side by side, so its trials' steps do not add up to the steps taken. The policy's
    ``timesteps`` is the environment steps trained in all, trials cut off by the stop included.
    Trials that end at the same step past ``config.episodes`` (PPO's envs together) are dropped."""
    from stable_baselines3.common.callbacks import BaseCallback

    from selfrescue_mj.core.terrain import X_BOTTOM
    from selfrescue_mj.learners.rollout import run_episode

    vec = _vec_env(config)
    model = _model(config, vec)
    probe_env = config.make_env() if probe else None
    rows: list[dict[str, Any]] = []
    found = {"steps": None, "last_probe": -PROBE_EVERY}
    t0 = time.perf_counter()

    class Trials(BaseCallback):
        def _on_step(self) -> bool:
            ended = False
            for info in self.locals["infos"]:
                if "episode" in info:  # Monitor's record of a finished trial
                    ended = True
                    rows.append({"episode": len(rows), "steps": int(info["episode"]["l"]), "escaped": int(bool(info.get("rescued"))),
                                 "return": float(info["episode"]["r"]), "epsilon": float(getattr(self.model, "exploration_rate", 0.0)),
                                 "wall_seconds": round(time.perf_counter() - t0, 4), "env_steps": self.num_timesteps})
                    if on_trial is not None:
                        on_trial(rows[-1])
            if ended and probe_env is not None and found["steps"] is None and self.num_timesteps - found["last_probe"] >= PROBE_EVERY:
                found["last_probe"] = self.num_timesteps
                result = run_episode(probe_env, None, _policy_of(self.model, vec, config), max_steps=config.max_steps, learn=False,
                                     options={"x": X_BOTTOM, "v": 0.0})
                if result.escaped:
                    found["steps"] = self.num_timesteps
            if len(rows) >= config.episodes or (until_first_escape and any(r["escaped"] for r in rows)):
                del rows[config.episodes:]  # envs that ended together past the budget
                return False
            return not (should_stop is not None and should_stop())

    try:
        model.learn(total_timesteps=config.timesteps or default_timesteps(config), callback=Trials())
        policy = _policy_of(model, vec, config)
        policy.timesteps = int(model.num_timesteps)
    finally:
        vec.close()
        if probe_env is not None:
            probe_env.close()
    return policy, rows, found["steps"]


def check_installed() -> None:
    """SetupError naming the extra to install, when torch or stable-baselines3 is missing."""
    _sb3()
