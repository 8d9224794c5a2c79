"""The Rerun writer: the process that turns the episodes training sends into a .rrd and their .npz records.

Run as ``python -m selfrescue_mj.viz.rerun_log.writer PATH EPISODES_DIR`` by ``logger.TrainingLogger``,
which writes messages (``wire``) to its stdin.
"""

from __future__ import annotations

import os
import select
import signal
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from selfrescue_mj.core.trajectory import save_trajectory
from selfrescue_mj.training.config import TrainConfig
from selfrescue_mj.viz.rerun_log.layout import new_recording
from selfrescue_mj.viz.rerun_log.scene import LoggedEpisode, Outcomes, Scene
from selfrescue_mj.viz.rerun_log.wire import Q_KEY, read_message

FLUSH_PERIOD = 1.0
"""Seconds between flushes of the .rrd (and the writes of the .npz that wait for them)."""


def episode_file(directory: str | os.PathLike, episode: int) -> Path:
    return Path(directory) / f"episode_{episode:06d}.npz"


class EpisodeWriter:
    """The writing half of a TrainingLogger: the scene, the stream, the per-episode rows and the .npz."""

    def __init__(self, path: Path, config: TrainConfig, episodes_dir: Path, extra_sinks=()):
        env = config.make_env()
        try:
            self.scene = Scene.for_env(env, config.grid())
        finally:
            env.close()
        self.episodes_dir = episodes_dir
        self.rec = new_recording(path, *extra_sinks, scale=self.scene.scale)
        self.scene.log_static(self.rec)
        self.rec.flush()
        self.outcome_rows = Outcomes()
        self._pending: list[tuple[LoggedEpisode, dict[str, Any]]] = []
        self._last_flush = time.monotonic()

    def outcomes(self, rows: list[tuple]) -> None:
        """Episodes' (episode, end step, steps, escaped, return, epsilon, failure)."""
        for episode, end_step, steps, escaped, ret, epsilon, failure in rows:
            self.outcome_rows.add(episode, end_step, end_step * self.scene.dt, steps, escaped, ret, epsilon, failure)

    def episode(self, episode: int, step0: int, arrays: dict[str, np.ndarray], q: np.ndarray, metadata: dict[str, Any]) -> None:
        self._pending.append((LoggedEpisode(arrays, episode, step0, q), metadata))
        # Logging costs per call more than per row: the episodes of a FLUSH_PERIOD go in together.
        if self.flush_due_in() == 0.0:
            self.flush()

    def flush_due_in(self) -> float | None:
        """Seconds until the episodes waiting here are due in the files (0: now), None if none wait."""
        if not self._pending:
            return None
        return max(0.0, FLUSH_PERIOD - (time.monotonic() - self._last_flush))

    def flush(self) -> None:
        """Log the waiting episodes and outcomes, flush the .rrd, then save their .npz."""
        self.scene.log_episodes(self.rec, [ep for ep, _ in self._pending])
        self.outcome_rows.send(self.rec)
        # On disk before their .npz: a saved episode is always in the .rrd, whenever the writer dies.
        self.rec.flush()
        for ep, metadata in self._pending:
            save_trajectory(episode_file(self.episodes_dir, ep.episode), {**ep.arrays, "q": ep.q}, metadata)
        self._pending = []
        self._last_flush = time.monotonic()

    def close(self) -> None:
        self.flush()
        self.rec.disconnect()  # writes the footer: the file is complete from here on


WRITER_NICENESS = 10
"""How much lower than training the writer process is scheduled (``os.nice``)."""


def main(argv: list[str]) -> None:
    """The writer process (``python -m selfrescue_mj.viz.rerun_log.writer PATH EPISODES_DIR``): logs the
    messages training writes to its stdin until the pipe closes, then closes the file.

    Training holding the pipe's only write end, end of file means it stopped, normally or killed:
    either way what it sent is written and the file gets its footer.
    """
    # Ctrl-C reaches the whole process group; training decides when logging stops.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # Training comes first: on two cores this process and Rerun's threads otherwise take turns
    # with it, and a late .rrd costs nothing while a slower training run costs the user.
    os.nice(WRITER_NICENESS)
    path, episodes_dir = argv
    # Unbuffered, so that select sees every byte not yet read: no buffer hides a waiting message.
    stdin = open(sys.stdin.fileno(), "rb", buffering=0, closefd=False)  # noqa: SIM115 (the process's own stdin, open for its life)
    header, _ = read_message(stdin)
    writer = EpisodeWriter(Path(path), TrainConfig.from_json(header["config"]), Path(episodes_dir))
    try:
        while True:
            # Waiting episodes go in when due even if training sends nothing more for a while
            # (a first escape shortly after a logged episode, then long rover trials).
            due = writer.flush_due_in()
            if due is not None and not select.select([stdin], [], [], due)[0]:
                writer.flush()
                continue
            try:
                header, arrays = read_message(stdin)
            except EOFError:
                break
            if header["kind"] == "outcomes":
                writer.outcomes([tuple(row) for row in header["rows"]])
            else:
                q = arrays.pop(Q_KEY)
                writer.episode(header["episode"], header["step0"], arrays, q, header["metadata"])
    finally:
        writer.close()


if __name__ == "__main__":
    main(sys.argv[1:])
