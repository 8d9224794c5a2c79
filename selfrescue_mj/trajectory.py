"""One episode as data: the record from which logs and replays of an attempt are made."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np


class TrajectoryRecorder:
    """Collects an episode step by step: time, paper (x, v), actions, rewards and their terms,
    and for a MuJoCo env the full qpos, qvel and ctrl.

    States are recorded at reset and after every step (T + 1 rows); actions, rewards and ctrl per
    step (T rows). ``begin`` is called after reset and ``record`` after each step.
    """

    def __init__(self):
        self._rows: dict[str, list] = {}

    def begin(self, env: gym.Env) -> None:
        self._rows = {key: [] for key in ("time", "x", "v", "action", "reward", "qpos", "qvel", "ctrl")}
        self._terms: dict[str, list[float]] = {}
        self._step = 0
        self._state(env.unwrapped)

    def _state(self, env: gym.Env) -> None:
        x, v = env.paper_state()
        data = getattr(env, "data", None)
        self._rows["time"].append(float(data.time) if data is not None else self._step * env.dt)
        self._rows["x"].append(x)
        self._rows["v"].append(v)
        if data is not None:
            self._rows["qpos"].append(data.qpos.copy())
            self._rows["qvel"].append(data.qvel.copy())

    def record(self, env: gym.Env, action: int, reward: float, info: dict[str, Any]) -> None:
        self._step += 1
        self._rows["action"].append(int(action))
        self._rows["reward"].append(float(reward))
        for key, value in info.items():
            if key.startswith("reward_"):
                self._terms.setdefault(key, []).append(float(value))
        data = getattr(env.unwrapped, "data", None)
        if data is not None:
            self._rows["ctrl"].append(data.ctrl.copy())
        self._state(env.unwrapped)

    def __len__(self) -> int:
        return self._step

    def arrays(self) -> dict[str, np.ndarray]:
        """The episode as arrays; empty MuJoCo fields are left out for a non-MuJoCo env."""
        out = {
            "time": np.asarray(self._rows["time"], dtype=np.float64),
            "x": np.asarray(self._rows["x"], dtype=np.float64),
            "v": np.asarray(self._rows["v"], dtype=np.float64),
            "action": np.asarray(self._rows["action"], dtype=np.int64),
            "u": np.asarray(self._rows["action"], dtype=np.int64) - 1,
            "reward": np.asarray(self._rows["reward"], dtype=np.float64),
        }
        out.update({key: np.asarray(values, dtype=np.float64) for key, values in self._terms.items()})
        for key in ("qpos", "qvel", "ctrl"):
            if self._rows[key]:
                out[key] = np.stack(self._rows[key])
        return out


def save_trajectory(path: str | os.PathLike, arrays: dict[str, np.ndarray], metadata: dict[str, Any]) -> None:
    """Write an episode's arrays and JSON metadata to ``path`` (.npz), atomically."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        np.savez(f, **arrays, metadata=np.array(json.dumps(metadata, sort_keys=True)))
    os.replace(tmp, path)


def load_trajectory(path: str | os.PathLike) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """The arrays and metadata saved by ``save_trajectory``; ValueError names a bad file."""
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {key: data[key] for key in data.files if key != "metadata"}
            metadata = json.loads(str(data["metadata"]))
    except (OSError, KeyError, ValueError, EOFError) as err:
        raise ValueError(f"{path} is not a saved trajectory: {err}") from None
    return arrays, metadata
