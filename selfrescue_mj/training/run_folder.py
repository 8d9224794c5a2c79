"""A run folder on disk: its config, metrics and Q-table, read and written whole."""

from __future__ import annotations

import csv
import io
import json
import os
import sys
from dataclasses import asdict
from pathlib import Path
from typing import Any

import selfrescue_mj
from selfrescue_mj.core.files import lock_or_raise, refuse_symlink, write_text_atomic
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

    ``files.lock_folder``: a lock of the folder itself, taken before anything else is written
    there, which deleting the lock file cannot break: a second process (a second ``train --out``
    or ``--resume`` of the same folder, or a sweep writing a run there) is refused in one line
    naming the holder's pid, and the lock goes with its holder, however that process ends. The
    folder is made if it does not exist (and left empty if the lock is refused); one that is a
    symbolic link is refused. The temporary files of writers killed there are removed.
    """

    def __init__(self, run_dir: str | os.PathLike):
        self.path = Path(run_dir)
        self._fd = None
        if self.path.exists() and not self.path.is_dir():
            raise RunError(f"{self.path} is a file, not a run folder")
        _checked(self.path)
        self.path.mkdir(parents=True, exist_ok=True)
        self._fd = lock_or_raise(self.path, LOCK_FILE, RunError, f"{self.path} is in use by another process (pid {{holder}}); wait for it to finish")

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> RunLock:
        return self

    def __exit__(self, *exc) -> None:
        self.release()


SWEEP_FILES = ("sweep.json", "results.csv")
"""What marks a sweep's folder (``experiments.sweeps.engine``): never a run's."""


def check_new_run_dir(out: str | os.PathLike) -> None:
    """RunError unless ``out`` can take a new run: a new or empty folder, or one a run's writer
    holds (its lock file there) and has begun, not one that holds a run, a sweep or anything else.

    Called before anything is made in ``out``, and again once the run's writer has the lock (and
    may have made files of its own, a Rerun log): a folder with a lock file is one a writer of
    runs made, so only a run or a sweep in it is refused then.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise RunError(f"{out} is a file, not a run folder")
    if not out.exists():
        return
    if any(os.path.lexists(out / name) for name in RUN_FILES):
        raise RunError(f"{out} already holds a run; pass --resume {out} to continue it, or choose another --out")
    if any(os.path.lexists(out / name) for name in SWEEP_FILES):
        raise RunError(f"{out} is a sweep's folder, not a run's; choose another --out")
    names = [entry.name for entry in os.scandir(out)]
    if names and LOCK_FILE not in names:
        raise RunError(f"{out} holds other files ({', '.join(sorted(names)[:3])}{', ...' if len(names) > 3 else ''}) and no run; "
                       "choose a new or empty --out")


def write_config(out: Path, config: TrainConfig) -> None:
    """config.json: the config, the folder's name and the code version that made it."""
    record = {"config": config.to_json(), "run_name": out.name, "version": selfrescue_mj.__version__}
    write_text_atomic(_checked(out / CONFIG_FILE), json.dumps(record, indent=2) + "\n")


def load_config(run_dir: str | os.PathLike) -> TrainConfig:
    """The TrainConfig a run folder was made with."""
    if not os.path.lexists(run_dir):
        raise RunError(f"{run_dir} does not exist")
    path = _checked(Path(run_dir) / CONFIG_FILE)
    if not path.is_file():
        raise RunError(f"{run_dir} holds no run ({CONFIG_FILE} is missing)")
    try:
        return TrainConfig.from_json(json.loads(path.read_text(), parse_constant=_no_constant)["config"])
    except (json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError, OverflowError) as err:
        raise RunError(f"{path} is not a run config: {err}") from None
    except ConfigError as err:
        raise RunError(f"{path} is not a valid run config: {err}") from None
    except ValueError as err:
        raise RunError(f"{path} is not a run config: {err}") from None


def _no_constant(name: str):
    """JSON has no Infinity or NaN (Python's json reads them): no value of a config is one."""
    raise ValueError(f"{name} is not a JSON number")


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


class _Unfit(RunError):
    """A table that was read whole but does not fit the run's config: no checkpoint before it is
    a way out (it was made with the same config)."""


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
    except _Unfit:
        raise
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
    done = meta.get("episodes_done")
    if isinstance(done, bool) or not isinstance(done, int) or done < 0:
        # Checked here, before a resume writes anything from it.
        raise RunError(f"{path} has a damaged header: episodes_done is {done!r}, not a whole number of at least 0")
    problems = metadata_mismatch(meta, config.table_metadata())
    cells = config.bins[0] * config.bins[1]
    if config.learner == "q_learning" and learner.q.shape != (cells, 3):
        problems.append(f"the table has shape {learner.q.shape}, the grid needs {(cells, 3)}")
    if problems:
        raise _Unfit(f"{path} does not fit this env: " + "; ".join(problems))
    if config.learner in ("q_learning", "sarsa_lambda"):
        problems = _hyperparameter_mismatch(learner.config, config.learning())
        if problems:
            raise _Unfit(f"{path} does not fit its run's {CONFIG_FILE}: " + "; ".join(problems))
    return learner, meta


def _hyperparameter_mismatch(found, expected) -> list[str]:
    """A table's hyperparameters against its run's config.json, one phrase each: a hand-edited
    config is named, not silently overruled by the table."""
    found, expected = asdict(found), asdict(expected)
    return [f"{name} is {expected[name]!r} in {CONFIG_FILE} but {found.get(name)!r} in the table"
            for name in expected if found.get(name) != expected[name]]
