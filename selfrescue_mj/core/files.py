"""Writing files so that a crash, a second writer or a planted symlink never leaves a torn or misplaced file."""

from __future__ import annotations

import errno
import fcntl
import os
import re
import secrets
import stat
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


def real_dir(path: str | os.PathLike) -> Path:
    """``path`` as a folder of its own, made if missing: ValueError if it is a symbolic link (or
    anything but a folder), so nothing written "in" it lands in a folder somewhere else."""
    path = Path(path)
    try:
        path.mkdir()
    except FileExistsError:
        pass
    mode = os.lstat(path).st_mode
    if stat.S_ISLNK(mode):
        raise ValueError(f"{path} is a symbolic link; refusing to follow it")
    if not stat.S_ISDIR(mode):
        raise ValueError(f"{path} is a file, not a folder")
    return path


class FolderInUse(Exception):
    """Another process holds the folder's lock; ``holder`` is its pid as it wrote it ("?" if unknown)."""

    def __init__(self, holder: str):
        super().__init__(holder)
        self.holder = holder


def lock_or_raise(folder: str | os.PathLike, pid_name: str, error: type[Exception], in_use: str) -> int:
    """``lock_folder``, its refusals raised as ``error``: ``in_use`` (its ``{holder}`` the holder's
    pid) when another process holds the folder, the refusal's own words otherwise."""
    try:
        return lock_folder(folder, pid_name)
    except FolderInUse as busy:
        raise error(in_use.replace("{holder}", busy.holder)) from None  # not format: a path may hold braces
    except ValueError as err:
        raise error(str(err)) from None


def lock_folder(folder: str | os.PathLike, pid_name: str) -> int:
    """Take the exclusive lock of ``folder`` (made if missing) and return the descriptor that holds it.

    The lock is a ``flock`` of the folder itself, not of a file in it: a lock file can be deleted
    while its holder runs, and a second process would then lock a new one beside it; a folder that
    holds files cannot be deleted, and one renamed away is noticed (the locked folder must still be
    the one at ``folder``). Never through a symbolic link (ValueError). The holder's pid goes to
    ``folder/pid_name`` for the message a second process gets (``FolderInUse``); the temporary
    files of writers that died there are removed (``remove_dead_temps``).
    """
    folder = real_dir(folder)
    fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        if not os.path.samestat(os.fstat(fd), os.lstat(folder)):
            raise ValueError(f"{folder} was replaced while it was being locked; try again")
        refuse_symlink(folder / pid_name)
        pid_fd = os.open(folder / pid_name, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_NOFOLLOW, 0o644)
        try:
            write_all(pid_fd, f"{os.getpid()}\n".encode())
        finally:
            os.close(pid_fd)
        remove_dead_temps(folder)
    except BlockingIOError:
        os.close(fd)
        raise FolderInUse(_holder(folder / pid_name)) from None
    except BaseException:
        os.close(fd)
        raise
    return fd


def _holder(pid_file: Path) -> str:
    try:
        fd = os.open(pid_file, os.O_RDONLY | os.O_NOFOLLOW)
    except OSError:
        return "?"
    try:
        return os.read(fd, 32).decode(errors="replace").strip() or "?"
    finally:
        os.close(fd)


TEMP_NAME = re.compile(r"^\..+\.(\d+)\.[0-9a-f]{8}\.tmp$")
"""The name ``write_atomic`` gives its temporary file: ``.<name>.<writer's pid>.<random>.tmp``."""


def remove_dead_temps(folder: str | os.PathLike) -> list[Path]:
    """Remove the temporary files in ``folder`` of writers no longer running (killed part-way
    through ``write_atomic``); a live writer's are left alone. The paths removed."""
    removed = []
    for entry in os.scandir(folder):
        match = TEMP_NAME.match(entry.name)
        if match and not entry.is_dir(follow_symlinks=False) and not _alive(int(match.group(1))):
            try:
                os.unlink(entry.path)
            except FileNotFoundError:
                continue
            removed.append(Path(entry.path))
    return removed


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):
        return True  # another user's process, or not a pid this system has: not ours to judge
    return True


def write_all(fd: int, data: bytes) -> None:
    """All of ``data`` to ``fd``: ``os.write`` may take only part of it (a disk filling up, a
    signal), so the rest is written until nothing is left; OSError (ENOSPC) if a write takes nothing."""
    view = memoryview(data)
    while view:
        written = os.write(fd, view)
        if written <= 0:
            raise OSError(errno.ENOSPC, f"{os.strerror(errno.ENOSPC)} (a write took nothing)")
        view = view[written:]


def append_synced(path: str | os.PathLike, data: str | bytes, header: str | bytes = "") -> None:
    """Append ``data`` to ``path`` whole or not at all, and fsync it (``header`` first if the
    file is new or empty); never through a symlink. If any write fails (a full disk) the file is
    cut back to its old length: a part line left there would be glued to the next append's first."""
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT | os.O_NOFOLLOW, 0o644)
    try:
        size = os.fstat(fd).st_size
        data = data.encode() if isinstance(data, str) else data
        if header and size == 0:
            data = (header.encode() if isinstance(header, str) else header) + data
        try:
            write_all(fd, data)
            os.fsync(fd)
        except BaseException:
            os.ftruncate(fd, size)
            raise
    finally:
        os.close(fd)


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
