"""A saved learner on disk: named arrays and a JSON header in one .npz, written atomically, read back without pickle, every defect one line.

The Q-learner, Sarsa(lambda) and the deep learners' networks all save this way; each adds its
own arrays and header fields and checks their shapes itself.
"""

from __future__ import annotations

import json
import os
import zipfile
import zlib
from collections.abc import Sequence
from typing import Any

import numpy as np

from selfrescue_mj.core.files import write_atomic

BIT_GENERATORS = {cls.__name__: cls for cls in (np.random.PCG64, np.random.PCG64DXSM, np.random.Philox, np.random.SFC64, np.random.MT19937)}
"""The generators a saved state may name: looked up here, never by a name read from a file."""


def save(path: str | os.PathLike, arrays: dict[str, np.ndarray], header: dict[str, Any], rng: np.random.Generator | None = None) -> None:
    """``arrays``, ``header`` (as JSON text) and, given ``rng``, its generator's state, to ``path``
    (.npz), atomically (``files.write_atomic``): a crash leaves the old file or the new one."""
    data = {**arrays, "header": np.array(json.dumps(header, sort_keys=True))}
    if rng is not None:
        data["rng_state"] = np.array(json.dumps(rng.bit_generator.state, sort_keys=True))
    write_atomic(path, lambda f: np.savez(f, **data))


def load(path: str | os.PathLike, what: str, format_version: int, members: Sequence[str] | None = None
         ) -> tuple[dict[str, np.ndarray], dict[str, Any], Any]:
    """The arrays (``members``, or every one but the header and generator state), the header and
    the generator state (None if the file has none) of a file ``save`` wrote.

    ValueError with a one-line reason when it is not one: not a zip, truncated, a member whose CRC
    fails (a flipped bit), a member missing, a header that is not JSON, or another format version.
    ``what`` names what the file should hold ("Q-table") in the message.
    """
    try:
        with np.load(path, allow_pickle=False) as data:
            names = members if members is not None else [n for n in data.files if n not in ("header", "rng_state")]
            arrays = {name: data[name] for name in names}
            header = json.loads(str(data["header"]))
            rng_state = json.loads(str(data["rng_state"])) if "rng_state" in data.files else None
    except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile, zlib.error) as err:
        raise ValueError(f"{path} is not a saved {what}: {err}") from None
    if not isinstance(header, dict) or header.get("format_version") != format_version:
        version = header.get("format_version") if isinstance(header, dict) else None
        raise ValueError(f"{path} has format version {version}, expected {format_version}")
    return arrays, header, rng_state


def generator(path: str | os.PathLike, rng_state: Any) -> np.random.Generator:
    """The generator a saved state describes (ValueError naming an unknown or damaged one)."""
    name = rng_state.get("bit_generator") if isinstance(rng_state, dict) else None
    if name not in BIT_GENERATORS:
        raise ValueError(f"{path} has an unknown random generator {name!r}")
    bit_generator = BIT_GENERATORS[name]()
    try:
        bit_generator.state = rng_state
    except (KeyError, TypeError, ValueError) as err:
        raise ValueError(f"{path} has a damaged header: {err}") from None
    return np.random.Generator(bit_generator)


def metadata(path: str | os.PathLike, header: dict[str, Any]) -> dict[str, Any]:
    """The header's ``metadata`` object (ValueError when it is missing or not an object)."""
    value = header.get("metadata")
    if not isinstance(value, dict):
        raise ValueError(f"{path} has a damaged header: its metadata is not a JSON object")
    return value
