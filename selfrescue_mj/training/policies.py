"""The hand-made policies: rocking (push along the motion), and open-loop action sequences from a given start, such as the fastest escape a search found, saved as JSON that evaluate and replay read."""

from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from selfrescue_mj.core.files import write_text_atomic
from selfrescue_mj.training.config import ConfigError, TrainConfig

FORMAT = "selfrescue_mj open-loop policy 1"
"""What the ``format`` key of a policy file says; anything else is not one."""


@dataclass(frozen=True)
class OpenLoopPolicy:
    """The actions to take, one a decision, from ``start`` in ``env_id`` (with ``env_kwargs``)."""

    env_id: str
    start: tuple[float, float]
    """Paper-unit (x, v) the sequence starts from."""
    actions: tuple[int, ...]
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    note: str = ""
    """How it was found, in words."""

    def __post_init__(self):
        TrainConfig(env_id=self.env_id, env_kwargs=dict(self.env_kwargs))  # the env and its options checked
        if not self.actions or any(isinstance(a, bool) or not isinstance(a, int) or not 0 <= a <= 2 for a in self.actions):
            raise ConfigError("an open-loop policy needs one or more actions, each 0, 1 or 2")
        object.__setattr__(self, "start", tuple(float(c) for c in self.start))
        object.__setattr__(self, "actions", tuple(self.actions))

    def make_env(self) -> gym.Env:
        """The env the sequence was found in, with room for all of it."""
        return TrainConfig(env_id=self.env_id, env_kwargs=dict(self.env_kwargs), max_steps=len(self.actions)).make_env()

    def save(self, path: str | os.PathLike) -> None:
        data = {"format": FORMAT, **asdict(self)}
        data["start"], data["actions"] = list(self.start), list(self.actions)
        write_text_atomic(path, json.dumps(data, indent=1) + "\n")

    @classmethod
    def load(cls, path: str | os.PathLike) -> OpenLoopPolicy:
        """The policy saved at ``path``; ValueError in one line if the file is not one."""
        try:
            data = json.loads(Path(path).read_text())
            if not isinstance(data, dict) or data.pop("format", None) != FORMAT:
                raise ValueError(f"it does not say format {FORMAT!r}")
            return cls(**data)
        except (OSError, UnicodeDecodeError, json.JSONDecodeError, TypeError, ValueError) as err:
            raise ValueError(f"{path} is not an open-loop policy: {err}") from None


def is_policy_file(path: str | os.PathLike) -> bool:
    """Whether ``path`` names a policy file rather than a run folder."""
    return Path(path).is_file() and Path(path).suffix == ".json"


class RockingPolicy:
    """The hand-made reference: push along the motion, u = +1 if v >= 0 else -1 (119 steps from the
    bottom on equation (1)). It reads the env's sensed state, not the grid. On a continuous env
    (a Box action, envs.continuous) it gives u itself, the same full throttle as actions 0 and 2."""

    def __init__(self, env: gym.Env):
        self._sensed_state = env.unwrapped.sensed_state
        continuous = isinstance(env.action_space, gym.spaces.Box)
        self._actions = (np.array([-1.0], dtype=np.float32), np.array([1.0], dtype=np.float32)) if continuous else (0, 2)

    def greedy(self, state: int):
        return self._actions[self._sensed_state()[1] >= 0.0]
