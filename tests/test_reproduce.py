"""reproduce --quick makes every figure of docs/RESULTS.md, as PNG and SVG, and every table with its rows; a second run only redraws them, the same bytes."""

from __future__ import annotations

import hashlib
import re

import pytest
from conftest import ROOT, run_script

pytestmark = [pytest.mark.slow, pytest.mark.subprocess]

FIGURES = ("fig3_paper", "fig3_rover", "learning_paper", "learning_rover", "fig4_paper", "fig4_rover", "single_life_paper", "single_life_rover",
           "learners_paper", "learners_rover", "survival_paper", "fig4_survival_paper", "fig4_survival_rover")


def test_reproduce_quick_writes_every_figure_and_table_and_resumes(tmp_path):
    docs, out = tmp_path / "docs", tmp_path / "out"
    run_script("reproduce.py", "--quick", "--docs", docs, "--out", out, "--quiet", timeout=600)
    for name in FIGURES:
        png, svg = docs / "figures" / f"{name}.png", docs / "figures" / f"{name}.svg"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000, name
        assert svg.read_text().lstrip().startswith("<?xml") and "<svg" in svg.read_text()[:2000], name
    text = (docs / "RESULTS.md").read_text()
    for name in FIGURES:
        assert f"figures/{name}.png" in text
    # Every table has its rows: the claim's five rewards, Fig. 3's three on two envs and the single
    # lives' (both readings of equation (4) beside the standard reward), the gamma ablation's six,
    # the matched budget's three, Fig. 4's per grid, the minimum times'.
    assert len(re.findall(r"^\| (heuristic \(strict, \"> 0\"\)|heuristic \(\">= 0\"\)|standard|energy|energy_progress) \| [0-9>]", text, re.M)) == 5 + 3 * 2 * 2 + 2  # and the matched table's two readings
    assert len(re.findall(r"^\| (strict, \"> 0\"|\">= 0\") \| [0-9.]+ \| ", text, re.M)) == 6 * 2  # the gamma ablation on each env
    assert len(re.findall(r"^\| (energy \(the preset\)|heuristic \(strict, \"> 0\"\)|heuristic \(\">= 0\"\)) \| [0-9>]", text, re.M)) >= 3
    assert len(re.findall(r"^\| (5|10) \| ", text, re.M)) >= 16
    assert {p.stem for p in (docs / "data").glob("*.json")} >= {"claim_paper", "credit_paper", "credit_rover", "matched_paper", "fig4_rover",
                                                              "learners_rover"}
    assert re.search(r"^\| rover \| bang-bang: push (left|right) first", text, re.M)
    # The learners' tables: four tabular methods and two deep ones on each env, two more on the rover's full observation.
    methods = re.findall(r"^\| (Q-learning, \w+(?: \(strict\))?|Sarsa\(lambda\)|DQN|PPO)(, full obs\.)? \| 2 \|", text, re.M)
    assert len(methods) == 2 * (6 + 5) + 2  # the comparison and the single life (PPO has none), on both envs
    # reproduce writes every page and figure from docs/data alone (reproduce_from_data), and again
    # from it the same bytes: tests/test_pages_from_data.py checks that on the committed data.
    sums = {p: hashlib.sha256(p.read_bytes()).hexdigest() for p in (docs / "figures").iterdir()}  # (the pages carry the date)
    first = docs / "figures" / "fig4_paper.png"
    mtime = first.stat().st_mtime
    results = {p: p.read_bytes() for p in out.rglob("results.csv")}
    searches = {p: p.read_bytes() for p in out.glob("min_time_*.json")}
    # twelve sections (the claim, gamma, matched budget; the rover's gamma; Fig. 3, single life, Fig. 4 and its >= cells on two
    # envs), the learners' comparison and single life, tabular and deep, on two envs; the two searches and their cross-entropy checks
    assert len(results) == 3 + 1 + 4 * 2 + 2 * 4 and len(searches) == 4
    proc = run_script("reproduce.py", "--quick", "--docs", docs, "--out", out, "--quiet", timeout=600)
    assert first.stat().st_mtime > mtime and "wrote" in proc.stdout  # redrawn ...
    assert {p: p.read_bytes() for p in out.rglob("results.csv")} == results  # ... from the same runs, none trained again
    assert {p: p.read_bytes() for p in out.glob("min_time_*.json")} == searches
    assert {p: hashlib.sha256(p.read_bytes()).hexdigest() for p in (docs / "figures").iterdir()} == sums  # the same figures


def test_only_runs_the_named_studies_and_leaves_every_other_data_file_as_it_is(tmp_path):
    docs, out = tmp_path / "docs", tmp_path / "out"
    (docs / "data").mkdir(parents=True)
    kept = docs / "data" / "claim_paper.json"
    kept.write_bytes((ROOT / "docs" / "data" / "claim_paper.json").read_bytes())
    run_script("reproduce.py", "--quick", "--only", "credit_rover", "--docs", docs, "--out", out, "--quiet", timeout=600)
    assert {p.stem for p in (docs / "data").glob("*.json")} == {"claim_paper", "credit_rover"}
    assert kept.read_bytes() == (ROOT / "docs" / "data" / "claim_paper.json").read_bytes()
    assert [p.name for p in out.iterdir()] == ["credit_rover"]  # no other sweep ran
    assert "### the MuJoCo rover (PitEscape-v1)" in (docs / "RESULTS.md").read_text().split("## Credit assignment")[1].split("\n## ")[0]
    bad = run_script("reproduce.py", "--only", "credit_rovr", "--docs", docs, "--out", out, check=False)
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "no study 'credit_rovr'; the studies are claim_paper" in bad.stderr
