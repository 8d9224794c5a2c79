"""Where the MJCF models live, in a source checkout and in an installed wheel alike."""

from __future__ import annotations

from pathlib import Path


def model_dir() -> Path:
    """The folder holding the MJCF files.

    pyproject.toml installs the repository's top-level ``models/`` as ``selfrescue_mj/models``;
    in a source checkout (or an editable install) it is the sibling of the package.
    """
    installed = Path(__file__).resolve().parent / "models"
    if installed.is_dir():
        return installed
    return Path(__file__).resolve().parents[1] / "models"


def model_path(name: str) -> Path:
    """The path of ``models/<name>``; FileNotFoundError names the folder searched."""
    path = model_dir() / name
    if not path.is_file():
        raise FileNotFoundError(f"no model file {name!r} in {model_dir()}")
    return path
