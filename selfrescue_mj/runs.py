"""A run folder on disk: its config, metrics and Q-table, read and written whole."""

from __future__ import annotations

import csv
import io
import json
import os
from pathlib import Path
from typing import Any

import selfrescue_mj
from selfrescue_mj.agent import QLearner, metadata_mismatch
from selfrescue_mj.config import ConfigError, TrainConfig
from selfrescue_mj.files import refuse_symlink, write_text_atomic

CONFIG_FILE, METRICS_FILE, TABLE_FILE = "config.json", "metrics.csv", "q_table.npz"
RUN_FILES = (CONFIG_FILE, METRICS_FILE, TABLE_FILE)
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
    writer = csv.DictWriter(buffer, fieldnames=METRICS_COLUMNS, lineterminator="\n")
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
    """q_table.npz: the learner, its generator and what it was trained on."""
    learner.save(_checked(out / TABLE_FILE), {**config.table_metadata(), "episodes_done": episodes_done})


def load_table(run_dir: str | os.PathLike, config: TrainConfig) -> tuple[QLearner, dict[str, Any]]:
    """A run's Q-table, checked against its config; RunError says what differs."""
    path = _checked(Path(run_dir) / TABLE_FILE)
    if not path.is_file():
        raise RunError(f"{run_dir} has no {TABLE_FILE} yet")
    try:
        learner, meta = QLearner.load(path)
    except ValueError as err:
        raise RunError(str(err)) from None
    problems = metadata_mismatch(meta, config.table_metadata())
    cells = config.bins[0] * config.bins[1]
    if learner.q.shape != (cells, 3):
        problems.append(f"the table has shape {learner.q.shape}, the grid needs {(cells, 3)}")
    if problems:
        raise RunError(f"{path} does not fit this env: " + "; ".join(problems))
    return learner, meta
