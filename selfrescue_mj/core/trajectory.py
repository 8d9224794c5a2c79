"""One episode as data: the record from which logs and replays of an attempt are made."""

from __future__ import annotations

import json
import os
import zipfile
from typing import Any

import gymnasium as gym
import numpy as np

from selfrescue_mj.core.files import write_atomic

REWARD_TERM_PREFIX = "reward_"
"""Keys of ``info`` that hold a reward term (Gymnasium's MuJoCo convention, see ``rewards``)."""
STATE_KEYS = ("time", "x", "v", "qpos", "qvel")
"""Arrays with one row per state: T + 1 rows, the reset state first."""
STEP_KEYS = ("action", "u", "reward", "ctrl")
"""Arrays with one row per decision: T rows (reward terms too)."""


class TrajectoryRecorder:
    """Collects an episode step by step: time, paper (x, v), actions, rewards and their terms,
    and for a MuJoCo env the full qpos, qvel and ctrl.

    States are recorded at reset and after every step (T + 1 rows); actions, rewards and ctrl per
    step (T rows). ``begin`` is called after reset and ``record`` after each step.

    Training records every episode until the first escape, so ``record`` only appends what it is
    handed (the env builds a fresh ``info`` per step, so keeping it is safe) and copies the MuJoCo
    buffers, which change in place; all conversion waits for ``arrays``.
    """

    def __init__(self):
        self.physics = None
        self._env = None
        self._data = None
        self._states: list[tuple] = []
        self._steps: list[tuple] = []

    def begin(self, env: gym.Env) -> None:
        self._env = env.unwrapped  # looked up once: ``unwrapped`` walks every wrapper
        self._data = getattr(self._env, "data", None)
        self._dt = float(getattr(self._env, "dt", 1.0))
        self._continuous = isinstance(self._env.action_space, gym.spaces.Box)
        physics = getattr(self._env, "episode_physics", None)
        self.physics = physics() if physics is not None else None
        """What the env's reset drew for this episode (randomised options, the bumps' seed), or None."""
        self._states = []
        self._steps = []
        self._state()

    def _state(self) -> None:
        x, v = self._env.paper_state()
        data = self._data
        if data is None:
            self._states.append((x, v))
        else:
            self._states.append((x, v, data.time, data.qpos.copy(), data.qvel.copy()))

    def record(self, env: gym.Env, action: int, reward: float, info: dict[str, Any]) -> None:
        data = self._data
        self._steps.append((action, reward, info, None if data is None else data.ctrl.copy()))
        self._state()

    def __len__(self) -> int:
        return len(self._steps)

    def arrays(self) -> dict[str, np.ndarray]:
        """The episode as arrays; the MuJoCo fields are left out for a non-MuJoCo env.

        ``time`` is the simulator's clock for a MuJoCo env, else the step index times the env's
        ``dt``; ``u = action - 1`` is the paper's control; each ``reward_<term>`` of ``info``
        becomes an array of its own. On a continuous env (a Box action) ``action`` is the throttle
        the env applied (clipped to [-1, 1]) plus 1, a float in [0, 2], so that ``u = action - 1``
        holds there too and -1, 0, +1 are the discrete actions' 0, 1, 2.
        """
        states, steps = self._states, self._steps
        out = {
            "x": np.fromiter((s[0] for s in states), np.float64, len(states)),
            "v": np.fromiter((s[1] for s in states), np.float64, len(states)),
        }
        if self._data is None:
            out["time"] = np.arange(len(states), dtype=np.float64) * self._dt
        else:
            out["time"] = np.fromiter((s[2] for s in states), np.float64, len(states))
        if self._continuous:
            action = np.clip(np.array([np.asarray(s[0], dtype=np.float64).reshape(-1)[0] for s in steps], dtype=np.float64), -1.0, 1.0) + 1.0
        else:
            action = np.fromiter((s[0] for s in steps), np.int64, len(steps))
        out["action"] = action
        out["u"] = action - 1
        out["reward"] = np.fromiter((s[1] for s in steps), np.float64, len(steps))
        terms = sorted({key for s in steps for key in s[2] if key.startswith(REWARD_TERM_PREFIX)})
        for key in terms:
            out[key] = np.array([float(s[2].get(key, np.nan)) for s in steps], dtype=np.float64)
        if self._data is not None:
            out["qpos"] = np.stack([s[3] for s in states])
            out["qvel"] = np.stack([s[4] for s in states])
            model = getattr(self._env, "model", None)
            nu = int(model.nu) if model is not None else (steps[0][3].size if steps else 0)
            out["ctrl"] = np.stack([s[3] for s in steps]) if steps else np.zeros((0, nu))
        return out


def reward_terms(arrays: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The ``reward_<term>`` arrays of a trajectory, by term name (without the prefix)."""
    return {key[len(REWARD_TERM_PREFIX):]: value for key, value in sorted(arrays.items()) if key.startswith(REWARD_TERM_PREFIX)}


def check_trajectory(arrays: dict[str, np.ndarray]) -> None:
    """Raise ValueError unless ``arrays`` is a consistent episode: T + 1 states, T steps."""
    for key in ("x", "v", "time", "action", "reward"):
        if key not in arrays:
            raise ValueError(f"it has no {key!r} array")
    states = len(arrays["x"])
    if states < 1:
        raise ValueError("it holds no state")
    for key, value in arrays.items():
        if key in STATE_KEYS and len(value) != states:
            raise ValueError(f"{key!r} has {len(value)} rows, 'x' has {states}")
        if (key in STEP_KEYS or key.startswith(REWARD_TERM_PREFIX)) and len(value) != states - 1:
            raise ValueError(f"{key!r} has {len(value)} rows for {states - 1} steps")


def save_trajectory(path: str | os.PathLike, arrays: dict[str, np.ndarray], metadata: dict[str, Any]) -> None:
    """Write an episode's arrays and JSON metadata to ``path`` (.npz), atomically."""
    header = np.array(json.dumps(metadata, sort_keys=True))
    write_atomic(path, lambda f: np.savez(f, **arrays, metadata=header))


def load_trajectory(path: str | os.PathLike) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """The arrays and metadata saved by ``save_trajectory``; ValueError names a bad file."""
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {key: data[key] for key in data.files if key != "metadata"}
            metadata = json.loads(str(data["metadata"]))
        if not isinstance(metadata, dict):
            raise ValueError("its metadata is not a JSON object")
        check_trajectory(arrays)
    except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile) as err:
        raise ValueError(f"{path} is not a saved trajectory: {err}") from None
    return arrays, metadata
