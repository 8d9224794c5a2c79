"""docs/data: the compact tables the results pages are written from, one JSON file per study, each with what made it."""

from __future__ import annotations

import json
import platform
import shlex
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from selfrescue_mj.core.files import write_text_atomic
from selfrescue_mj.experiments.paper import machine
from selfrescue_mj.experiments.sweeps.engine import code_version

DATA_DIR = "data"
"""The data's folder under the docs folder."""
ROW_COLUMNS = ("env_id", "reward", "learner", "observation", "bins_x", "bins_v", "episodes", "alpha", "gamma", "epsilon", "q_init",
               "max_steps", "seed", "starts", "timesteps", "first_escape", "escapes", "trials", "steps", "first_escape_steps",
               "greedy_escape_steps", "bottom_escaped", "bottom_steps", "success_rate", "mean_steps", "median_steps", "cpu_seconds")
"""What a run keeps in the data: its options, what came of it, its CPU seconds (not the task key,
the engine or the wall time, which say nothing the pages use)."""
OPTION_COLUMNS = ROW_COLUMNS[:ROW_COLUMNS.index("seed")]
"""The columns that say what a run was (its seed aside)."""
PACKAGES = ("numpy", "numba", "gymnasium", "mujoco", "matplotlib")


def provenance(command: str, env_ids: Sequence[str]) -> dict[str, Any]:
    """What made a data file: ``command``, one that makes it again; ``invoked``, the command line
    that did (its flags may have left other studies out, which does not change this one); the
    code's version and commit, the envs, the packages, the date (UTC)."""
    from importlib.metadata import PackageNotFoundError, version

    packages = {}
    for name in PACKAGES:
        try:
            packages[name] = version(name)
        except PackageNotFoundError:
            packages[name] = None
    # ``python -m selfrescue_mj.cli`` runs as __main__.py: the same command as the installed one.
    program = Path(sys.argv[0]).name if sys.argv and sys.argv[0] else ""
    invoked = shlex.join(["selfrescue-mj" if program == "__main__.py" else program, *sys.argv[1:]]) if program else ""
    return {"command": command, "invoked": invoked, "code": code_version(), "envs": sorted(set(env_ids)), "packages": packages,
            "python": platform.python_version(), "machine": machine(), "date": time.strftime("%Y-%m-%d", time.gmtime())}


def compact_rows(rows: Sequence[dict[str, Any]], columns: Sequence[str] | None = None) -> tuple[list[str], list[list[Any]]]:
    """The runs as columns and value lists, in a fixed order. Sweep rows (no ``columns``): the
    ROW_COLUMNS any run has, ordered by their options, then seed, so the pages' resampling draws
    alike whatever order runs finished in. Other records: ``columns``, in the order given."""
    if columns is not None:
        return list(columns), [[row.get(c) for c in columns] for row in rows]
    columns = [c for c in ROW_COLUMNS if any(row.get(c) not in (None, "") for row in rows)]

    def key(row):
        return (*(str(row.get(c)) for c in OPTION_COLUMNS), row["seed"])

    ordered = sorted(rows, key=key)
    return columns, [[row.get(c) for c in columns] for row in ordered]


def study(rows: Sequence[dict[str, Any]], *, command: str, extra: dict[str, Any] | None = None,
          description: str = "", columns: Sequence[str] | None = None, envs: Sequence[str] = ()) -> dict[str, Any]:
    """One study's data: provenance, the runs (``compact_rows``), and anything else its page draws
    (curves, times); ``envs`` where the rows do not name theirs."""
    columns, values = compact_rows(rows, columns)
    envs = {row["env_id"] for row in rows if "env_id" in row} | set(envs)
    made = provenance(command, sorted(envs))
    ran = sorted({row["version"] for row in rows if row.get("version")})
    if ran:  # the code each run was trained with (a resumed study may span commits), beside the code that kept the data
        made["runs_code"] = ran
    return {"description": description, "provenance": made, "columns": columns, "rows": values, "extra": extra or {}}


def rows_of(data: dict[str, Any]) -> list[dict[str, Any]]:
    """A study's runs as dicts, with ``bins`` (n, or (nx, nv)) as the sweep tables have it."""
    out = []
    for values in data["rows"]:
        row = dict(zip(data["columns"], values, strict=True))
        if "bins_x" in row:
            row["bins"] = row["bins_x"] if row["bins_x"] == row["bins_v"] else (row["bins_x"], row["bins_v"])
        out.append(row)
    return out


def _dumps(data: dict[str, Any]) -> str:
    """JSON with one run per line: small diffs when a study is run again."""
    head = {k: v for k, v in data.items() if k not in ("rows", "extra")}
    lines = ["{"]
    for key, value in head.items():
        lines.append(f"{json.dumps(key)}: {json.dumps(value, sort_keys=True)},")
    lines.append('"rows": [')
    lines += [json.dumps(row) + ("," if i < len(data["rows"]) - 1 else "") for i, row in enumerate(data["rows"])]
    lines.append("],")
    lines.append(f'"extra": {json.dumps(data["extra"], sort_keys=True)}')
    lines.append("}")
    return "\n".join(lines) + "\n"


def write_study(docs: Path, name: str, data: dict[str, Any]) -> Path:
    """docs/data/<name>.json; its path."""
    path = Path(docs) / DATA_DIR / f"{name}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(path, _dumps(data))
    return path


STUDY_KEYS = ("provenance", "columns", "rows", "extra")
"""What makes a file of docs/data one of these studies (other pages keep data of their own there)."""


def load_data(docs: Path) -> dict[str, dict[str, Any]]:
    """Every study in docs/data, by name (none: an empty dict); files of another shape are other pages' and left out."""
    folder = Path(docs) / DATA_DIR
    found = {}
    for path in sorted(folder.glob("*.json")) if folder.is_dir() else ():
        data = json.loads(path.read_text())
        if isinstance(data, dict) and all(key in data for key in STUDY_KEYS):
            found[path.stem] = data
    return found
