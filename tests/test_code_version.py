"""The code version a run and a data file record: the package version and the commit, marked ".dirty" when the package differs from that commit."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

import selfrescue_mj
from selfrescue_mj.experiments.sweeps import engine

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def clone(tmp_path, monkeypatch):
    """A clone of this checkout's commit, taken for the package's home by code_version."""
    if not (ROOT / ".git").exists():
        pytest.skip("not a git checkout: code_version records the package version alone")
    path = tmp_path / "clone"
    subprocess.run(["git", "clone", "-q", str(ROOT), str(path)], check=True)
    monkeypatch.setattr(selfrescue_mj, "__file__", str(path / "selfrescue_mj" / "__init__.py"))
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=path, capture_output=True, text=True, check=True).stdout.strip()
    return path, commit


def test_a_clean_checkout_records_its_commit_and_an_edit_outside_the_package_leaves_it_clean(clone):
    path, commit = clone
    assert engine.code_version() == f"{selfrescue_mj.__version__}+{commit}"
    (path / "README.md").write_text("edited\n")
    (path / "selfrescue_mj" / "untracked.py").write_text("")  # not part of any commit: not what the version tells
    assert engine.code_version() == f"{selfrescue_mj.__version__}+{commit}"


def test_an_edited_package_file_marks_the_version_dirty(clone):
    path, commit = clone
    with (path / "selfrescue_mj" / "core" / "terrain.py").open("a") as f:
        f.write("\n# an edit not yet committed\n")
    assert engine.code_version() == f"{selfrescue_mj.__version__}+{commit}.dirty"
