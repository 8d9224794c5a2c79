"""End to end in headless Chromium: the web viewer served by replay.py loads the replay's recording and draws it."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import numpy as np
import pytest
from conftest import PAPER, ROOT, SCRIPTS, entity_rows, scalars

from selfrescue_mj.viz.rerun_log import names as rn

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")

pytestmark = [
    pytest.mark.browser,
    pytest.mark.slow,
    pytest.mark.subprocess,
    pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (Debian: apt-get install -y chromium)"),
]


def test_served_viewer_in_headless_chromium_holds_the_replayed_recording(tmp_path):
    run = tmp_path / "run"
    subprocess.run([sys.executable, str(SCRIPTS / "train.py"), "--env", PAPER, "--episodes", "20", "--out", str(run), "--quiet"],
                   cwd=ROOT, check=True, capture_output=True, timeout=120)
    shot, report_path, seen = tmp_path / "shot.png", tmp_path / "report.json", tmp_path / "seen.rrd"
    proc = subprocess.run(
        [sys.executable, str(SCRIPTS / "screenshot.py"), str(run), "--out", str(shot), "--report", str(report_path),
         "--dump-recording", str(seen), "--settle", "2", "--timeout", "60"],
        cwd=ROOT, capture_output=True, text=True, timeout=150,
    )
    report = json.loads(report_path.read_text()) if report_path.exists() else {}
    assert proc.returncode == 0, f"{proc.stdout}\n{proc.stderr}\nbrowser report: {json.dumps(report)[:3000]}"
    # The page and its wasm came from the loopback server, and the viewer pulled the recording from it.
    statuses = {url.split("?")[0].rsplit("/", 1)[-1]: status for status, url in report["responses"]}
    assert statuses.get("re_viewer_bg.wasm") == 200 and statuses.get("ReadMessages") == 200, report["responses"]
    assert not report["exceptions"], report["exceptions"]
    assert report["replay_exit_status"] == 0
    # What the browser holds is the replay itself: the same entities and the same x.
    rows = entity_rows(seen)
    assert {rn.TERRAIN, rn.SERIES_X, rn.PHASE_POLICY, rn.PHASE_PATH, rn.CAR} <= set(rows)
    served = scalars(seen, rn.SERIES_X)
    assert len(served["values"]) > 50
    # The served .rrd is written to a temporary folder by screenshot.py; the greedy replay is
    # deterministic, so a second replay to a file gives the x the viewer should hold.
    subprocess.run([sys.executable, str(SCRIPTS / "replay.py"), str(run), "--save", str(tmp_path / "again.rrd")], cwd=ROOT, check=True, capture_output=True, timeout=120)
    np.testing.assert_array_equal(served["values"], scalars(tmp_path / "again.rrd", rn.SERIES_X)["values"])
    assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and shot.stat().st_size > 30_000
