"""Evaluate a trained run's greedy policy from the valley bottom and from spread starts; prints JSON (--json writes it with every start)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from selfrescue_mj.terrain import START_RANGE

SUMMARY = "the greedy policy of a run from the bottom and from spread starts"
STARTS = 100
"""Default number of evaluation starts."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("run_dir", type=Path, help="a folder written by train")
    p.add_argument("--starts", type=int, default=STARTS, help=f"starts drawn uniformly in [{START_RANGE[0]}, {START_RANGE[1]}] at rest")
    p.add_argument("--seed", type=int, default=0, help="seeds the starts and tie-breaking")
    p.add_argument("--json", type=Path, default=None, metavar="PATH", help="also write the report, every start included, here")


def run(args: argparse.Namespace) -> int:
    from selfrescue_mj.evaluation import evaluate_run
    from selfrescue_mj.files import write_text_atomic

    report = evaluate_run(args.run_dir, starts=args.starts, seed=args.seed)
    if args.json is not None:
        write_text_atomic(args.json, json.dumps(report, indent=2) + "\n")
    # The per-start list goes to --json only; the terminal gets the summary.
    print(json.dumps({key: value for key, value in report.items() if key != "episodes"}, indent=2))
    return 0
