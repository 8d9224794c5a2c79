"""Writing files so that a crash, a second writer or a planted symlink never leaves a torn or misplaced file."""

from __future__ import annotations

import os
import secrets
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO


def refuse_symlink(path: str | os.PathLike) -> None:
    """ValueError if ``path`` is a symbolic link: a run file is written and read where it stands,
    never through a link to somewhere else."""
    if os.path.islink(path):
        raise ValueError(f"{path} is a symbolic link; refusing to follow it")


def check_writable(path: str | os.PathLike) -> Path:
    """Before any work: ``path`` can be written (an OSError or ValueError names why not): not a
    folder, not a symlink, in a folder that exists and this process may write."""
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{path} is a folder; give a file name")
    refuse_symlink(path)
    if not path.parent.is_dir():
        raise FileNotFoundError(f"no folder {path.parent} to write {path.name} in")
    if not os.access(path.parent, os.W_OK):
        raise PermissionError(f"cannot write in {path.parent}")
    return path


def check_page(docs: str | os.PathLike, name: str) -> Path:
    """Before any work: ``docs`` is a folder (made if missing) in which the page ``name`` can be
    written (``check_writable``); the page's path. ValueError if ``docs`` is a file."""
    docs = Path(docs)
    if docs.exists() and not docs.is_dir():
        raise ValueError(f"--docs {docs} is a file, not a folder")
    docs.mkdir(parents=True, exist_ok=True)
    return check_writable(docs / name)


def write_atomic(path: str | os.PathLike, write: Callable[[BinaryIO], None]) -> None:
    """Write ``path`` through ``write(file)``: all of it or, if anything fails, none of it.

    The bytes go to a temporary file of a name unique to this writer, beside ``path``, created
    anew (``O_EXCL``) and never through a symlink (``O_NOFOLLOW``); they are fsynced, then the
    file is renamed over ``path`` and the folder is fsynced, so after a crash ``path`` holds the
    old content or the new. On any error the temporary file is removed and ``path`` is untouched.
    """
    path = Path(path)
    refuse_symlink(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o644)
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    _fsync_dir(path.parent)


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    """``write_atomic`` of a UTF-8 text."""
    data = text.encode()
    write_atomic(path, lambda f: f.write(data))


def _fsync_dir(folder: Path) -> None:
    """Make a rename in ``folder`` durable (a no-op where folders cannot be opened)."""
    try:
        fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)
