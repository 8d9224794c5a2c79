"""A non-editable install carries the models, the console command and the packaged data, and works away from the source tree."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zipfile

import pytest
from conftest import ROOT

pytestmark = [pytest.mark.slow, pytest.mark.subprocess]

NOT_SOURCE = shutil.ignore_patterns(".git", ".venv", "logs", "build", "dist", "*.egg-info", "__pycache__", ".pytest_cache", ".hypothesis")


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """The project built as a wheel from a copy of the tree (so the checkout gains no build/) and
    installed into a folder of its own, console script included."""
    tmp = tmp_path_factory.mktemp("install")
    source = tmp / "source"
    shutil.copytree(ROOT, source, ignore=NOT_SOURCE)
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(tmp / "dist"), str(source)],
                   check=True, capture_output=True, timeout=300)
    (wheel,) = (tmp / "dist").glob("selfrescue_mj-*.whl")
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(tmp / "site"), str(wheel)],
                   check=True, capture_output=True, timeout=300)
    return wheel, tmp / "site"


def _run(site, *cmd, cwd):
    return subprocess.run(list(map(str, cmd)), cwd=cwd, capture_output=True, text=True, timeout=300,
                          env={**os.environ, "PYTHONPATH": str(site), "PYTHONUNBUFFERED": "1"})


def test_the_wheel_holds_the_models_and_the_package_finds_them(installed, tmp_path):
    wheel, site = installed
    names = set(zipfile.ZipFile(wheel).namelist())
    assert {"selfrescue_mj/models/rover.xml", "selfrescue_mj/models/scene.xml"} <= names
    out = _run(site, sys.executable, "-c", "from selfrescue_mj.envs import assets; print(assets.model_path('scene.xml'))", cwd=tmp_path)
    assert out.stdout.strip().startswith(str(site)), out.stderr


def test_the_console_command_trains_evaluates_and_replays_the_rover_away_from_the_source(installed, tmp_path):
    _, site = installed
    command = site / "bin" / "selfrescue-mj"
    assert command.is_file()
    proc = _run(site, command, "train", "--episodes", 2, "--max-steps", 200, "--out", "run", "--quiet", cwd=tmp_path)
    assert proc.returncode == 0 and "done: 2 episodes" in proc.stdout, proc.stderr
    config = json.loads((tmp_path / "run" / "config.json").read_text())["config"]
    assert config["env_id"] == "selfrescue_mj/PitEscape-v1"
    proc = _run(site, command, "evaluate", "run", "--starts", 2, "--json", "-", cwd=tmp_path)
    assert proc.returncode == 0 and json.loads(proc.stdout)["env_id"] == "selfrescue_mj/PitEscape-v1", proc.stderr
    proc = _run(site, command, "replay", "run", cwd=tmp_path)
    assert proc.returncode == 0 and (tmp_path / "run" / "replay.rrd").stat().st_size > 0, proc.stderr
    proc = _run(site, command, "train", "--help", cwd=tmp_path)
    text = " ".join(proc.stdout.split())
    assert "--episodes EPISODES Trials to run" in text and "(default: 200)" in text


def test_a_plain_install_brings_the_compiled_learner():
    # A plain `pip install .` once left numba out, and the paper's sweeps then ran 40 times slower without a word.
    import tomllib

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert any(dep.startswith("numba") for dep in project["dependencies"])
    assert "numba" not in " ".join(project["optional-dependencies"]["fast"])
