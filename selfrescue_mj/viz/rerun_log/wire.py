"""The pipe from training to the Rerun writer process: length-prefixed JSON headers and raw arrays, never pickles (no Rerun import)."""

from __future__ import annotations

import fcntl
import json
import os
import struct
from typing import Any

import numpy as np

LENGTH = struct.Struct("<Q")
_ARRAY_KINDS = "biuf"
"""The dtype kinds an episode message carries: booleans and numbers, so no bytes are ever
interpreted as objects."""


def encode_message(kind: str, header: dict[str, Any], arrays: dict[str, np.ndarray] | None = None) -> bytes:
    """One message to the writer process: a length-prefixed JSON header naming each array's dtype
    and shape, then the arrays' raw bytes, length-prefixed. Plain data both ways: nothing is
    pickled, and nothing is compressed (an .npz costs the sender more than the pipe does)."""
    arrays = {} if arrays is None else {key: np.ascontiguousarray(value) for key, value in arrays.items()}
    layout = [[key, value.dtype.str, list(value.shape)] for key, value in arrays.items()]
    head = json.dumps({"kind": kind, **header, "arrays": layout}).encode()
    blob = b"".join(value.tobytes() for value in arrays.values())
    return LENGTH.pack(len(head)) + head + LENGTH.pack(len(blob)) + blob


class Outbox:
    """The training side of the pipe to the writer process, which never blocks training.

    Whatever the pipe does not take at once (the writer is still starting, or busy) waits here and
    goes with the next ``send``; ``close`` waits for all of it. No thread: a second Python thread
    in the training process takes the GIL whenever a numpy call lets it go, and costs training
    far more than the writes themselves.
    """

    PIPE_SIZE = 1 << 20
    """Bytes the pipe itself holds, asked for with F_SETPIPE_SZ (Linux's default is 64 KiB)."""

    def __init__(self, pipe):
        self._pipe = pipe
        self._fd = pipe.fileno()
        self._buffer = bytearray()
        self._broken = False
        try:
            fcntl.fcntl(self._fd, fcntl.F_SETPIPE_SZ, self.PIPE_SIZE)
        except (AttributeError, OSError):
            pass  # not Linux, or over the system's limit: the default pipe still works
        os.set_blocking(self._fd, False)

    @property
    def pending(self) -> int:
        """Bytes sent but not yet in the pipe."""
        return len(self._buffer)

    def send(self, message: bytes) -> None:
        if not self._broken:
            self._buffer += message
            self._write()

    def _write(self) -> None:
        while self._buffer:
            try:
                written = os.write(self._fd, self._buffer)
            except BlockingIOError:
                return
            except OSError:  # the writer died; it said why on stderr
                self._broken = True
                self._buffer.clear()
                return
            del self._buffer[:written]

    def close(self) -> None:
        """Send what waits (blocking now), then close the pipe: end of file tells the writer to finish."""
        os.set_blocking(self._fd, True)
        self._write()
        try:
            self._pipe.close()
        except OSError:
            pass


def _read_exactly(stream, n: int) -> bytes:
    """``n`` bytes from ``stream``, buffered or not (an unbuffered pipe returns what is there)."""
    chunks, remaining = [], n
    while remaining:
        data = stream.read(remaining)
        if not data:
            raise EOFError
        chunks.append(data)
        remaining -= len(data)
    return b"".join(chunks)


def read_message(stream) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """The next message of ``encode_message``; EOFError when the pipe closed (even mid-message)."""
    (n,) = LENGTH.unpack(_read_exactly(stream, LENGTH.size))
    header = json.loads(_read_exactly(stream, n))
    (n,) = LENGTH.unpack(_read_exactly(stream, LENGTH.size))
    blob = memoryview(_read_exactly(stream, n))
    arrays, offset = {}, 0
    for key, dtype, shape in header.pop("arrays"):
        dtype = np.dtype(dtype)
        if dtype.kind not in _ARRAY_KINDS:
            raise ValueError(f"array {key!r} has dtype {dtype}, not a number")
        size = dtype.itemsize * int(np.prod(shape, dtype=np.int64))
        arrays[key] = np.frombuffer(blob[offset : offset + size], dtype=dtype).reshape(shape)
        offset += size
    if offset != n:
        raise ValueError(f"message of {n} bytes holds {offset} bytes of arrays")
    return header, arrays


Q_KEY = "__q_table__"
"""Where an episode message carries the Q-table among the episode's arrays."""
