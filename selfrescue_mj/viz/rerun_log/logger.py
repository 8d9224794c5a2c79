"""The training side of Rerun logging: which episodes to log, handed to the writer process without blocking training."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np

from selfrescue_mj.core.trajectory import TrajectoryRecorder
from selfrescue_mj.learners.rollout import EpisodeResult
from selfrescue_mj.training.config import TrainConfig
from selfrescue_mj.viz.rerun_log.names import EPISODES_DIR
from selfrescue_mj.viz.rerun_log.wire import Q_KEY, Outbox, encode_message

WRITER_MODULE = "selfrescue_mj.viz.rerun_log.writer"

class TrainingLogger:
    """A ``training.EpisodeObserver`` logging chosen training episodes to a Rerun .rrd file.

    Logs episode 0, every ``every``-th, the first escape and the last (``config.episodes - 1``),
    each sent in bulk after it ends; each logged episode is also saved as .npz in
    ``episodes_dir`` (default: ``episodes/`` beside ``path``). Every episode's outcome goes in too.

    With ``background`` (the default) a separate process does the logging, so training only pays
    for handing over the arrays (an ``Outbox``, which never blocks): Rerun's Python layer costs
    a few ms per call, as much as a short episode of the paper's car. That process logs and
    flushes what it was sent at most once a ``FLUSH_PERIOD`` and, if training is killed, still
    writes what it was sent and closes the file with its footer. ``close`` waits for it.
    """

    def __init__(self, path: str | os.PathLike, config: TrainConfig, every: int = 10, *, episodes_dir: str | os.PathLike | None = None, background: bool = True):
        if every < 1:
            raise ValueError(f"every must be at least 1, got {every}")
        self.path = Path(path)
        self.config = config
        self._grid = config.grid()  # the cells the learner's values are drawn on
        self.every = every
        self.episodes_dir = Path(episodes_dir) if episodes_dir is not None else self.path.parent / EPISODES_DIR
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.episodes_dir.mkdir(parents=True, exist_ok=True)
        self.escaped_once = False
        self.next_step = 0
        self.logged: list[int] = []
        self._closed = False
        self._outcomes: list[tuple] = []
        self._writer: EpisodeWriter | None = None
        self._process = None
        if background:
            # A fresh interpreter, not multiprocessing: no fork of Rerun's threads, and no
            # re-import of the caller's __main__ (which spawn would do).
            self._process = subprocess.Popen([sys.executable, "-m", WRITER_MODULE, str(self.path), str(self.episodes_dir)], stdin=subprocess.PIPE)
            self._outbox = Outbox(self._process.stdin)
            self._outbox.send(encode_message("config", {"config": config.to_json()}))
        else:
            from selfrescue_mj.viz.rerun_log.writer import EpisodeWriter  # imports Rerun

            self._writer = EpisodeWriter(self.path, config, self.episodes_dir)

    @property
    def writer_pid(self) -> int | None:
        return self._process.pid if self._process is not None else None

    def _send_outcomes(self) -> None:
        if not self._outcomes:
            return
        if self._writer is not None:
            self._writer.outcomes(self._outcomes)
        else:
            self._outbox.send(encode_message("outcomes", {"rows": self._outcomes}))
        self._outcomes = []

    def _send_episode(self, episode: int, step0: int, arrays: dict[str, np.ndarray], q: np.ndarray, metadata: dict[str, Any]) -> None:
        if self._writer is not None:
            self._writer.episode(episode, step0, arrays, q, metadata)
        else:
            self._outbox.send(encode_message("episode", {"episode": episode, "step0": step0, "metadata": metadata}, {**arrays, Q_KEY: q}))

    def begin(self, done: list[dict[str, Any]]) -> None:
        """Go on from the trials a resumed run has done: their steps on the timeline, their escapes."""
        self.escaped_once = any(row["escaped"] for row in done)
        self.next_step = sum(row["steps"] + 1 for row in done)

    def scheduled(self, episode: int) -> bool:
        """Logged whatever happens: the first, every k-th and the last episode."""
        return episode % self.every == 0 or episode == self.config.episodes - 1

    def wants_trajectory(self, episode: int) -> bool:
        # Until the first escape any episode may turn out to be it, and that is known only after.
        return not self.escaped_once or self.scheduled(episode)

    def on_episode(self, episode: int, result: EpisodeResult, trajectory: TrajectoryRecorder | None, learner) -> None:
        step0 = self.next_step
        self.next_step += result.steps + 1
        first_escape = result.escaped and not self.escaped_once
        self.escaped_once |= result.escaped
        # Outcomes wait for the next logged episode: one message per logged episode, not per episode.
        self._outcomes.append((episode, step0 + result.steps, result.steps, result.escaped, result.ret, self.config.epsilon, result.failure))
        if trajectory is None or not (self.scheduled(episode) or first_escape):
            return
        self._send_outcomes()
        metadata = {
            "episode": episode,
            "step0": step0,
            "steps": result.steps,
            "escaped": result.escaped,
            "return": result.ret,
            "epsilon": self.config.epsilon,
            "first_escape": first_escape,
            "config": self.config.to_json(),
            "q_note": "q is the table when the episode ended",
            **({"physics": trajectory.physics} if trajectory.physics is not None else {}),
        }
        self._send_episode(episode, step0, trajectory.arrays(), learner.table(self._grid), metadata)
        self.logged.append(episode)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._send_outcomes()
        if self._writer is not None:
            self._writer.close()
            return
        self._outbox.close()
        self._process.wait()
