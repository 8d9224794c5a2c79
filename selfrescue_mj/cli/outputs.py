"""Files a command is asked to write (--json, --save, --out): never one of a run's or a sweep's own files, nor any existing file without --force."""

from __future__ import annotations

import argparse
import os
from collections.abc import Iterable
from pathlib import Path

from selfrescue_mj.core.files import check_writable
from selfrescue_mj.experiments.sweeps import engine
from selfrescue_mj.training import run_folder

RUN_OWN = (*run_folder.RUN_FILES, run_folder.LOCK_FILE)
"""The files of a run folder that only training writes."""
SWEEP_OWN = (engine.SPEC_FILE, engine.RESULTS_FILE, engine.TRIALS_FILE, engine.LOCK_FILE)
"""The files of a sweep folder that only the sweep engine writes."""


def _same(a: Path, b: Path) -> bool:
    return os.path.realpath(a) == os.path.realpath(b)


def refuse_own_file(path: Path, flag: str, *, sources: Iterable[Path] = (), sweeps: Iterable[Path] = ()) -> None:
    """ValueError if writing ``path`` would replace what the project keeps: a run's own file (in a
    folder holding config.json), a sweep's (in a folder holding sweep.json, or one of ``sweeps``,
    the sweep folders this command is about to fill), or one of ``sources``, the files it reads."""
    path, folder = Path(path), Path(path).parent
    for source in sources:
        if _same(path, source):
            raise ValueError(f"{flag} {path} is the file this command reads; choose another {flag}")
    if path.name in RUN_OWN and (folder / run_folder.CONFIG_FILE).is_file():
        raise ValueError(f"{flag} {path} is one of the run {folder}'s own files; choose another {flag}")
    if path.name in SWEEP_OWN and ((folder / engine.SPEC_FILE).is_file() or any(_same(folder, s) for s in sweeps)):
        raise ValueError(f"{flag} {path} is one of the sweep {folder}'s own files; choose another {flag}")


def check_json(args: argparse.Namespace, *, sources: Iterable[Path] = (), sweeps: Iterable[Path] = ()) -> Path | None:
    """Before any work: --json PATH is none of the project's own files (``refuse_own_file``), can be
    written (``check_writable``), and is no existing file unless --force. None without --json, or for
    ``--json -`` (stdout)."""
    path = args.json
    if path is None or str(path) == "-":
        return None
    refuse_own_file(path, "--json", sources=sources, sweeps=sweeps)
    check_writable(path)
    if os.path.lexists(path) and not args.overwrite:
        raise ValueError(f"{path} exists; choose another --json, or pass --force to overwrite it")
    return path
