"""A non-editable install carries the MJCF models and finds them without the source tree."""

from __future__ import annotations

import os
import subprocess
import sys
import zipfile

from conftest import ROOT


def test_wheel_installs_the_models_and_the_package_finds_them(tmp_path):
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(tmp_path / "dist"), str(ROOT)],
        check=True, capture_output=True, timeout=300,
    )
    (wheel,) = (tmp_path / "dist").glob("selfrescue_mj-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    assert {"selfrescue_mj/models/rover.xml", "selfrescue_mj/models/scene.xml"} <= names
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(tmp_path / "site"), str(wheel)],
        check=True, capture_output=True, timeout=300,
    )
    probe = "from selfrescue_mj import assets; print(assets.model_path('scene.xml'))"
    out = subprocess.run(
        [sys.executable, "-c", probe], cwd=tmp_path, capture_output=True, text=True, check=True,
        env={**os.environ, "PYTHONPATH": str(tmp_path / "site")},
    ).stdout.strip()
    assert out.startswith(str(tmp_path / "site")), out
