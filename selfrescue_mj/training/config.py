"""What determines a training run, checked in full before anything runs: the one place each training option, its default and its help are written."""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass, field, fields
from typing import Any

import gymnasium

import selfrescue_mj
from selfrescue_mj.core.grid import PAPER_HIGH, PAPER_LOW, PaperGrid
from selfrescue_mj.core.rewards import REWARDS, get_reward
from selfrescue_mj.core.terrain import X_BOTTOM
from selfrescue_mj.envs import CONTINUOUS_ENV_IDS, CONTINUOUS_TWINS, ENV_IDS, PAPER_CONTINUOUS_ID, PAPER_ENV_ID, ROVER_CONTINUOUS_ID
from selfrescue_mj.envs import continuous as continuous_actions
from selfrescue_mj.envs.sensing import SensorOptions, onboard_env
from selfrescue_mj.learners.deep import CONTINUOUS_LEARNERS, DEEP_LEARNERS
from selfrescue_mj.learners.q_learning import QLearningConfig
from selfrescue_mj.learners.sarsa_lambda import SarsaLambdaConfig

LEARNER_CONFIGS = {"q_learning": QLearningConfig, "sarsa_lambda": SarsaLambdaConfig}
"""The tabular learners and the config class whose defaults are theirs (the paper's for Q-learning,
Sutton & Barto's for Sarsa(lambda))."""
LEARNERS = (*LEARNER_CONFIGS, *DEEP_LEARNERS)
"""The learners a run can use: the paper's tabular Q-learning, Sutton & Barto's Sarsa(lambda)
with tile coding (selfrescue_mj.learners.sarsa_lambda), and Stable-Baselines3's DQN and PPO (selfrescue_mj.learners.deep),
and on the continuous envs its SAC, TD3 and PPO."""
ON_CONTINUOUS = ("ppo", *CONTINUOUS_LEARNERS)
"""The learners that act with a throttle u in [-1, 1], on the continuous envs (CONTINUOUS_ENV_IDS)."""
TRAINABLE_ENV_IDS = (*ENV_IDS, *CONTINUOUS_ENV_IDS)
"""Every env a run can train on: the discrete ones (ENV_IDS) and their continuous twins."""
PAPER_MODEL_IDS = (PAPER_ENV_ID, PAPER_CONTINUOUS_ID)
"""The paper's car, with either action: it has only (x, v), and no sensors."""
HYPERPARAMETERS = ("alpha", "gamma", "epsilon", "q_init", "lam")
"""The tabular learners' hyperparameters: left unset, each takes the chosen learner's default."""
TABULAR_OPTIONS = ("bins", "alpha", "gamma", "epsilon", "q_init", "lam", "select_every", "select_from")
"""The options of the tabular learners alone, which a deep learner's config leaves at their defaults."""
ADDED_FIELDS = {"learner": "q_learning", "lam": SarsaLambdaConfig.lam, "observation": "paper_state", "timesteps": 0, "select_every": 0,
                "select_from": "bottom", "sensing": "true", "sensors": ""}
"""Fields added after the first runs, with their defaults: a config writes them only when it sets
them otherwise, so the config.json of an earlier run, and the key of an earlier sweep's task,
stay what they were."""
PRESETS: dict[str, dict[str, Any]] = {
    "paper": {"learner": "q_learning", "reward": "heuristic", "bins": (20, 20), "alpha": 0.5, "gamma": 0.95, "epsilon": 0.1, "q_init": 0.0,
              "max_steps": 1000},
    "sarsa_lambda": {"learner": "sarsa_lambda", "reward": "standard"},
    "dqn": {"learner": "dqn", "reward": "standard"},
    "ppo": {"learner": "ppo", "reward": "standard"},
    "sac": {"learner": "sac", "reward": "continuous", "env_id": ROVER_CONTINUOUS_ID},
    "td3": {"learner": "td3", "reward": "continuous", "env_id": ROVER_CONTINUOUS_ID},
    "near_optimal": {"learner": "q_learning", "reward": "energy", "bins": (20, 20), "alpha": 0.3, "gamma": 0.95,
                     "epsilon": 0.05, "q_init": 0.0, "episodes": 6000, "select_every": 100},
}
"""Named sets of training options (``train --preset NAME``; flags given with it win):
``paper``, the paper's settings as this project reads them (docs/PAPER.md); ``sarsa_lambda``,
Sutton & Barto's mountain-car learner with its own defaults (SarsaLambdaConfig) on the -1 reward;
``dqn`` and ``ppo``, Stable-Baselines3's with the RL Zoo's MountainCar-v0 hyperparameters on the
-1 reward they were tuned for (selfrescue_mj.learners.deep); ``sac`` and ``td3``, with the RL
Zoo's MountainCarContinuous-v0 hyperparameters, on the rover's continuous twin and Gymnasium's
continuous reward they were tuned for (``--env`` given with them wins); ``near_optimal``, the fastest settling
of the paper's learner found (selfrescue_mj.experiments.near_optimal): the energy reward and the
table of the fastest greedy attempt (``select_every``), tuned on seeds apart from those it is
reported on (its tuning history: docs/NOTES.md)."""
SELECT_STARTS = {"bottom": (X_BOTTOM,), "sides": (X_BOTTOM, -0.58, -0.45)}
"""Where ``select_every``'s greedy attempts start (at rest), by ``select_from``: the bottom, where
every trial starts; or the bottom and one start either side of it in Gymnasium's start range,
where the fastest escapes differ from the bottom's (on equation (1) the starts right of -0.47 back
down to the left first, on the rover those left of -0.54 push right first). Neither side start is
one of the reference starts evaluations are held against (optimal.REFERENCE_STARTS)."""
SENSING = ("true", "onboard")
"""What a tabular learner may read: the simulator's true (x, v), or the rover's onboard estimate."""
MAX_EPISODES = 10_000_000
"""The most trials a run may ask for: far beyond any experiment here, short of a typo's 1e12."""
MAX_STEPS_PER_EPISODE = 1_000_000
"""The most decisions one trial may last before it is truncated."""


class ConfigError(ValueError):
    """A user's mistake in a training option: reported as one line, before anything is written."""


def env_class(env_id: str) -> type:
    """The class registered as ``env_id`` (ConfigError for an id this project does not train on)."""
    if env_id not in TRAINABLE_ENV_IDS:
        raise ConfigError(f"unknown env {env_id!r}; choose one of: {', '.join(TRAINABLE_ENV_IDS)}")
    return gymnasium.envs.registration.load_env_creator(gymnasium.spec(env_id).entry_point)


def env_options() -> dict[str, tuple[type, Any, str]]:
    """Every env's physical options (``OPTIONS`` of each env class), by name: (type, default, help)."""
    options = {}
    for env_id in ENV_IDS:
        options.update(env_class(env_id).OPTIONS)
    return options


def learner_defaults(learner: str) -> dict[str, float]:
    """The hyperparameters a learner takes when they are not given: its config class's defaults
    (a deep learner keeps Q-learning's, which it does not use)."""
    cls = LEARNER_CONFIGS.get(learner, QLearningConfig)
    values = {f.name: f.default for f in fields(cls) if f.name in HYPERPARAMETERS}
    values.setdefault("lam", ADDED_FIELDS["lam"])
    return values


def unused_options(learner: str) -> tuple[str, ...]:
    """The training options ``learner`` has no use for: a config that sets them is refused, so
    its config.json never claims them."""
    if learner in DEEP_LEARNERS:
        return TABULAR_OPTIONS
    return {"q_learning": ("lam",), "sarsa_lambda": ("bins",)}.get(learner, ())


def refuse_unused(learner: str, names: list[str]) -> None:
    """ConfigError naming what of ``names`` (options ``learner`` does not use) was set, and why."""
    if not names:
        return
    if learner in DEEP_LEARNERS:
        raise ConfigError(f"{learner} takes the RL Zoo's hyperparameters (selfrescue_mj.learners.deep), not {', '.join(names)}")
    if learner == "q_learning":
        raise ConfigError("lam is Sarsa(lambda)'s trace decay: q_learning has no traces")
    raise ConfigError("sarsa_lambda learns on its tile coding (8 tilings of 8 x 8), not on a grid: bins does not apply")


def _whole(name: str, value, low: int, high: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ConfigError(f"{name} must be a whole number in [{low:,}, {high:,}], got {value!r}")
    return value


@dataclass(frozen=True)
class TrainConfig:
    """Everything that determines a training run; the same config gives the same run, to the bit.

    Each field's docstring is its help text: the commands build their flags from these fields
    (``selfrescue_mj.cli.options``), so a default or a help line is written here and nowhere else.
    """

    env_id: str = ENV_IDS[0]
    """Gymnasium id of the env: the rover in the MuJoCo pit or the paper's mountain car."""
    reward: str = "heuristic"
    """The reward: standard (eq. 3), heuristic (eq. 4), energy or energy_progress (beyond the paper)."""
    bins: tuple[int, int] = (20, 20)
    """Grid cells along x and along v (one number n for an n x n grid)."""
    episodes: int = 200
    """Trials to run (on --resume: the new total)."""
    alpha: float | None = None
    """Learning rate of equation (2), in (0, 1] (Sarsa(lambda): the step size times the tilings, in (0, 2)); unset, the learner's default."""
    gamma: float | None = None
    """Discount of equation (2), in [0, 1]; unset, the learner's default."""
    epsilon: float | None = None
    """Probability of a random action, in [0, 1]; unset, the learner's default."""
    q_init: float | None = None
    """Initial value of every Q(s, a); unset, the learner's default."""
    seed: int = 0
    """Seeds the learner's generator and every trial's reset."""
    max_steps: int = selfrescue_mj.MAX_EPISODE_STEPS
    """Decisions per trial before it is cut short (the paper's 1000)."""
    checkpoint_every: int = 10
    """Trials between checkpoints of the table and the metrics."""
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    """The env's physical options (for the rover: scale)."""
    learner: str = "q_learning"
    """The learner: the paper's tabular Q-learning on the grid, or Sutton & Barto's sarsa_lambda with tile coding (8 tilings of 8 x 8; alpha is then the step size times the tilings, the book's best 1.5)."""
    lam: float | None = None
    """Sarsa(lambda)'s trace decay lambda, in [0, 1] (sarsa_lambda only); unset, the learner's default."""
    observation: str = "paper_state"
    """What dqn, ppo, sac and td3 observe: paper_state, the paper's (x, v), or full, the rover's own 7 numbers (the tabular learners: the grid over paper_state)."""
    timesteps: int = 0
    """Environment steps dqn, ppo, sac and td3 train for, ending sooner after --episodes trials (0: the RL Zoo's budget: MountainCar's 120,000 for dqn and ppo; MountainCarContinuous's 50,000 for sac, 300,000 for td3, 20,000 for ppo on a continuous env)."""
    select_every: int = 0
    """Every N trials (0: never) the greedy policy makes one attempt from the bottom at rest, and the run ends with the table of the fastest attempt that got out (the latest of equals), not the last table (q_learning only)."""
    select_from: str = "bottom"
    """Where select_every's attempts start, at rest: bottom, or sides (the bottom and one start either side of it, SELECT_STARTS in selfrescue_mj/training/config.py; the table kept is the one whose three attempts all got out in the fewest decisions in all)."""

    sensing: str = "true"
    """What the learner reads: true, the simulator's (x, v); or onboard, the rover's own estimate from its IMU and axle encoders (selfrescue_mj/envs/sensing.py). Rewards and the episode's end stay on the true state."""
    sensors: str = ""
    """With --sensing onboard: the sensors' errors as name=value,... (SensorOptions in selfrescue_mj/envs/sensing.py; empty: its defaults)."""

    def __post_init__(self):
        if self.learner not in LEARNERS:
            raise ConfigError(f"unknown learner {self.learner!r}; choose one of: {', '.join(LEARNERS)}")
        for name, default in learner_defaults(self.learner).items():
            if getattr(self, name) is None:
                object.__setattr__(self, name, default)
        for name in HYPERPARAMETERS:  # types first: a string compares with nothing
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ConfigError(f"{name} must be a finite number, got {value!r}")
        try:
            env_options = env_class(self.env_id).check_options
            object.__setattr__(self, "bins", PaperGrid(self.bins).shape)
            self._check_action()  # before the reward: a sac on a discrete env is told which env to use
            self._check_reward()
            if not isinstance(self.env_kwargs, dict):
                raise ValueError(f"env_kwargs must be a mapping of option names to values, got {self.env_kwargs!r}")
            object.__setattr__(self, "env_kwargs", env_options(self.env_kwargs))
            self.learning()
        except ConfigError:
            raise
        except (TypeError, ValueError) as err:
            raise ConfigError(str(err)) from None
        _whole("seed", self.seed, 0, 2**63 - 1)  # numpy's SeedSequence takes no negative seed
        _whole("episodes", self.episodes, 1, MAX_EPISODES)
        _whole("max_steps", self.max_steps, 1, MAX_STEPS_PER_EPISODE)
        _whole("checkpoint_every", self.checkpoint_every, 1, MAX_EPISODES)
        _whole("select_every", self.select_every, 0, MAX_EPISODES)
        self._check_learner_options()

    @property
    def continuous(self) -> bool:
        """Whether the env's action is a throttle u in [-1, 1] (a continuous twin), not one of three."""
        return self.env_id in CONTINUOUS_ENV_IDS

    def _check_reward(self) -> None:
        if not self.continuous and self.reward in set(continuous_actions.REWARDS) - set(REWARDS):
            raise ConfigError(f"reward {self.reward} is Gymnasium's continuous reward, for the continuous envs "
                              f"({', '.join(CONTINUOUS_ENV_IDS)}), not {self.env_id}")
        (continuous_actions.get_reward if self.continuous else get_reward)(self.reward)

    def _check_action(self) -> None:
        """A learner of three actions on a continuous env, or of a throttle on a discrete one, is refused."""
        if self.continuous and self.learner not in ON_CONTINUOUS:
            twin = next(discrete for discrete, continuous in CONTINUOUS_TWINS.items() if continuous == self.env_id)
            raise ConfigError(f"{self.learner} chooses among three actions; {self.env_id} takes a throttle in [-1, 1]: "
                              f"train ppo, sac or td3 on it, or {self.learner} on {twin}")
        if self.learner in CONTINUOUS_LEARNERS and not self.continuous:
            twin = CONTINUOUS_TWINS.get(self.env_id)
            where = f"--env {twin}" if twin else f"one of {', '.join(CONTINUOUS_ENV_IDS)}"
            raise ConfigError(f"{self.learner} acts with a throttle in [-1, 1], which {self.env_id} does not take: use {where}")

    def _check_learner_options(self) -> None:
        """Options that the learner would ignore are refused, so a config.json never claims them."""
        if self.observation not in ("paper_state", "full"):
            raise ConfigError(f"unknown observation {self.observation!r}; choose paper_state or full")
        defaults = {**{f.name: f.default for f in fields(TrainConfig)}, **learner_defaults(self.learner)}
        refuse_unused(self.learner, [name for name in unused_options(self.learner) if getattr(self, name) != defaults[name]])
        if self.learner in DEEP_LEARNERS:
            if self.observation == "full" and self.env_id in PAPER_MODEL_IDS:
                raise ConfigError("observation full is the rover's own observation; the paper's car has only (x, v)")
            _whole("timesteps", self.timesteps, 0, MAX_EPISODES * 100)
        else:
            if self.observation != "paper_state":
                raise ConfigError(f"{self.learner} learns on the paper's (x, v): observation full is for dqn and ppo (and sac and td3)")
            if self.timesteps != 0:
                raise ConfigError(f"{self.learner} trains for --episodes trials: timesteps is for dqn and ppo (and sac and td3)")
            if self.select_every and self.learner != "q_learning":
                raise ConfigError(f"select_every keeps a Q-table of q_learning, not a {self.learner} learner's")
        self._check_sensing()
        if not isinstance(self.select_from, str) or self.select_from not in SELECT_STARTS:
            raise ConfigError(f"unknown select_from {self.select_from!r}; choose one of: {', '.join(SELECT_STARTS)}")
        if self.select_from != ADDED_FIELDS["select_from"] and not self.select_every:
            raise ConfigError("select_from says where select_every's attempts start: give select_every too")

    def _check_sensing(self) -> None:
        if not isinstance(self.sensing, str) or self.sensing not in SENSING:
            raise ConfigError(f"unknown sensing {self.sensing!r}; choose one of: {', '.join(SENSING)}")
        if not isinstance(self.sensors, str):
            raise ConfigError(f"sensors must be text (name=value,...), got {self.sensors!r}")
        if self.sensing == "true":
            if self.sensors:
                raise ConfigError("sensors sets the onboard sensors' errors: give sensing onboard too")
            return
        if self.env_id in PAPER_MODEL_IDS:
            raise ConfigError("sensing onboard reads the rover's IMU and encoders; the paper's car has no sensors")
        if self.learner in DEEP_LEARNERS:
            raise ConfigError(f"sensing onboard is for the tabular learners, not {self.learner}")
        try:
            SensorOptions.parse(self.sensors)
        except ValueError as err:
            raise ConfigError(str(err)) from None

    def learning(self):
        """The learner's hyperparameters: a QLearningConfig, or a SarsaLambdaConfig."""
        if self.learner == "sarsa_lambda":
            return SarsaLambdaConfig(alpha=self.alpha, lam=self.lam, gamma=self.gamma, epsilon=self.epsilon, q_init=self.q_init)
        return QLearningConfig(alpha=self.alpha, gamma=self.gamma, epsilon=self.epsilon, q_init=self.q_init)

    def grid(self) -> PaperGrid:
        """The grid over the paper's (x, v) box that the table is indexed by."""
        return PaperGrid(self.bins)

    def make_env(self, **render) -> gymnasium.Env:
        """The env as ``gymnasium.make`` builds it: this reward, these options, this step cap."""
        env = gymnasium.make(self.env_id, reward=self.reward, max_episode_steps=self.max_steps, **self.env_kwargs, **render)
        return onboard_env(env, self.sensors, self.seed) if self.sensing == "onboard" else env

    def table_metadata(self) -> dict[str, Any]:
        """What a saved table must match to be used on an env: JSON-normalised for comparison."""
        meta = {
            **({"learner": self.learner} if self.learner != ADDED_FIELDS["learner"] else {}),
            **({"observation": self.observation} if self.observation != ADDED_FIELDS["observation"] else {}),
            "env_id": self.env_id,
            "env_kwargs": self.env_kwargs,
            "reward": self.reward,
            "bins": list(self.bins),
            "low": PAPER_LOW.tolist(),
            "high": PAPER_HIGH.tolist(),
            "seed": self.seed,
            "max_steps": self.max_steps,
        }
        return json.loads(json.dumps(meta))

    def to_json(self) -> dict[str, Any]:
        data = json.loads(json.dumps(asdict(self)))
        for name, default in ADDED_FIELDS.items():
            if data[name] == default:
                del data[name]
        return data

    @classmethod
    def from_json(cls, data: Any) -> TrainConfig:
        """The config a ``to_json`` dict describes; ConfigError names unknown fields or bad values."""
        if not isinstance(data, dict):
            raise ConfigError(f"a config must be a JSON object, got {type(data).__name__}")
        unknown = set(data) - {f.name for f in fields(cls)}
        if unknown:
            raise ConfigError(f"config has unknown fields {sorted(unknown)}")
        return cls(**data)

    def differences(self, other: TrainConfig) -> list[str]:
        """``"name: mine -> other's"`` for every field that differs."""
        mine, theirs = self.to_json(), other.to_json()
        return [f"{name}: {mine[name]!r} -> {theirs[name]!r}" for name in mine if mine[name] != theirs[name]]

    def run_name(self) -> str:
        """CleanRL's ``env__exp__seed__time``."""
        return f"{self.env_id.split('/')[-1]}__{self.reward}__{self.seed}__{time.strftime('%Y%m%d-%H%M%S')}"

