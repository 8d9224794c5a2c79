"""A run folder on disk: its config, metrics and Q-table, read and written whole."""

from __future__ import annotations

import csv
import fcntl
import io
import json
import os
import sys
from pathlib import Path
from typing import Any

import selfrescue_mj
from selfrescue_mj.core.files import refuse_symlink, write_text_atomic
from selfrescue_mj.learners.q_learning import QLearner, metadata_mismatch
from selfrescue_mj.training.config import DEEP_LEARNERS, ConfigError, TrainConfig

CONFIG_FILE, METRICS_FILE, TABLE_FILE = "config.json", "metrics.csv", "q_table.npz"
PREVIOUS_TABLE_FILE = "q_table.prev.npz"
"""The checkpoint before the last: what a resume falls back to if the last cannot be read."""
KEPT_TABLE_FILE = "q_table.kept.npz"
"""With ``select_every``: the table of the fastest greedy attempt so far, which the run ends with."""
LOCK_FILE = ".lock"
"""Held (flock) by the one process that writes into a run folder; it holds that process's pid."""
RUN_FILES = (CONFIG_FILE, METRICS_FILE, TABLE_FILE, PREVIOUS_TABLE_FILE, KEPT_TABLE_FILE)
METRICS_COLUMNS = ("episode", "steps", "escaped", "return", "epsilon", "wall_seconds")
"""One row per trial: its index from 0, decisions, 1 if it escaped, return, exploration, and the
run's wall-clock seconds when it ended (counted across resumes)."""
_METRIC_TYPES = {"episode": int, "steps": int, "escaped": int, "return": float, "epsilon": float, "wall_seconds": float}


class RunError(ValueError):
    """A run folder that does not fit what was asked: one line, no traceback."""


def _checked(path: Path) -> Path:
    try:
        refuse_symlink(path)
    except ValueError as err:
        raise RunError(str(err)) from None
    return path


class RunLock:
    """The exclusive right to write into a run folder, for as long as it is held.

    ``flock`` on the folder's lock file, taken before anything else is written there: a second
    process (a second ``train --out`` or ``--resume`` of the same folder) is refused in one line
    naming the holder's pid, and the lock goes with its holder, however that process ends. The
    folder is made if it does not exist (and left empty if the lock is refused).
    """

    def __init__(self, run_dir: str | os.PathLike):
        self.path = Path(run_dir)
        if self.path.exists() and not self.path.is_dir():
            raise RunError(f"{self.path} is a file, not a run folder")
        self.path.mkdir(parents=True, exist_ok=True)
        lock = _checked(self.path / LOCK_FILE)
        self._fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o644)
        try:
            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(self._fd, 32, 0).decode(errors="replace").strip() or "?"
            os.close(self._fd)
            self._fd = None
            raise RunError(f"{self.path} is in use by another process (pid {holder}); wait for it to finish") from None
        os.ftruncate(self._fd, 0)
        os.pwrite(self._fd, f"{os.getpid()}\n".encode(), 0)

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> RunLock:
        return self

    def __exit__(self, *exc) -> None:
        self.release()


def check_new_run_dir(out: str | os.PathLike) -> None:
    """RunError unless ``out`` can take a new run: it must not hold one already."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise RunError(f"{out} is a file, not a run folder")
    if out.exists() and any(os.path.lexists(out / name) for name in RUN_FILES):
        raise RunError(f"{out} already holds a run; pass --resume {out} to continue it, or choose another --out")


def write_config(out: Path, config: TrainConfig) -> None:
    """config.json: the config, the folder's name and the code version that made it."""
    record = {"config": config.to_json(), "run_name": out.name, "version": selfrescue_mj.__version__}
    write_text_atomic(_checked(out / CONFIG_FILE), json.dumps(record, indent=2) + "\n")


def load_config(run_dir: str | os.PathLike) -> TrainConfig:
    """The TrainConfig a run folder was made with."""
    path = _checked(Path(run_dir) / CONFIG_FILE)
    if not path.is_file():
        raise RunError(f"{run_dir} holds no run ({CONFIG_FILE} is missing)")
    try:
        return TrainConfig.from_json(json.loads(path.read_text())["config"])
    except (json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError) as err:
        raise RunError(f"{path} is not a run config: {err}") from None
    except ConfigError as err:
        raise RunError(f"{path} is not a valid run config: {err}") from None


def metrics_text(rows: list[dict[str, Any]]) -> str:
    buffer = io.StringIO()
    # extrasaction: a learner's rows may carry more than the file keeps (the deep learners' env_steps)
    writer = csv.DictWriter(buffer, fieldnames=METRICS_COLUMNS, lineterminator="\n", extrasaction="ignore")
    writer.writeheader()
    writer.writerows(rows)
    return buffer.getvalue()


def write_metrics(out: Path, rows: list[dict[str, Any]]) -> None:
    write_text_atomic(_checked(out / METRICS_FILE), metrics_text(rows))


def read_metrics(run_dir: str | os.PathLike) -> list[dict[str, Any]]:
    """The rows of a run's metrics.csv, typed ([] before the first checkpoint)."""
    path = _checked(Path(run_dir) / METRICS_FILE)
    if not path.is_file():
        return []
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
        return [{key: _METRIC_TYPES[key](row[key]) for key in METRICS_COLUMNS} for row in rows]
    except (KeyError, TypeError, ValueError, UnicodeDecodeError, csv.Error):
        raise RunError(f"{path} is not a metrics file of this project") from None


def save_table(out: Path, learner: QLearner, config: TrainConfig, episodes_done: int) -> None:
    """q_table.npz: the learner, its generator and what it was trained on. The table it replaces
    becomes q_table.prev.npz (a rename, atomic), the checkpoint a resume falls back to."""
    table, previous = _checked(out / TABLE_FILE), _checked(out / PREVIOUS_TABLE_FILE)
    if table.is_file():
        os.replace(table, previous)
    learner.save(table, {**config.table_metadata(), "episodes_done": episodes_done})


def save_kept(out: Path, learner: QLearner, config: TrainConfig, episodes_done: int, attempt_steps: int) -> None:
    """q_table.kept.npz: ``learner`` (a copy holding the kept table) and the attempt that chose it."""
    learner.save(_checked(out / KEPT_TABLE_FILE), {**config.table_metadata(), "episodes_done": episodes_done, "attempt_steps": attempt_steps})


def load_kept(run_dir: str | os.PathLike, config: TrainConfig) -> tuple[QLearner, dict[str, Any]] | None:
    """The kept table of an unfinished ``select_every`` run and its metadata, or None if it has none."""
    path = _checked(Path(run_dir) / KEPT_TABLE_FILE)
    return _fitting_table(path, config) if path.is_file() else None


def load_table(run_dir: str | os.PathLike, config: TrainConfig, *, fall_back: bool = False) -> tuple[QLearner, dict[str, Any]]:
    """A run's Q-table, checked against its config; RunError says what differs or what is wrong
    with the file. With ``fall_back`` a table that cannot be read (truncated, corrupt, missing
    after a crash between the two renames of a checkpoint) gives way to the previous checkpoint,
    with a line on stderr: a resume from it ends with the same table, since every trial is
    determined by the seed."""
    run_dir = Path(run_dir)
    path, previous = _checked(run_dir / TABLE_FILE), _checked(run_dir / PREVIOUS_TABLE_FILE)
    try:
        if not path.is_file():
            raise RunError(f"{run_dir} has no {TABLE_FILE} yet")
        return _fitting_table(path, config)
    except RunError as err:
        if not (fall_back and previous.is_file()):
            if previous.is_file():
                raise RunError(f"{err} ({previous.name} holds the checkpoint before it; train --resume falls back to it)") from None
            raise
        print(f"warning: {err}; falling back to the checkpoint before it, {previous}", file=sys.stderr)
        return _fitting_table(previous, config)


def _fitting_table(path: Path, config: TrainConfig) -> tuple[QLearner, dict[str, Any]]:
    try:
        if config.learner == "sarsa_lambda":
            from selfrescue_mj.learners.sarsa_lambda import SarsaLambda

            learner, meta = SarsaLambda.load(path)
        elif config.learner in DEEP_LEARNERS:
            from selfrescue_mj.learners.deep import DeepPolicy

            learner, meta = DeepPolicy.load(path, config)
        else:
            learner, meta = QLearner.load(path)
    except ValueError as err:
        raise RunError(str(err)) from None
    problems = metadata_mismatch(meta, config.table_metadata())
    cells = config.bins[0] * config.bins[1]
    if config.learner == "q_learning" and learner.q.shape != (cells, 3):
        problems.append(f"the table has shape {learner.q.shape}, the grid needs {(cells, 3)}")
    if config.learner == "sarsa_lambda" and learner.config != config.learning():
        problems.append(f"its hyperparameters {learner.config} are not the config's {config.learning()}")
    if problems:
        raise RunError(f"{path} does not fit this env: " + "; ".join(problems))
    return learner, meta
