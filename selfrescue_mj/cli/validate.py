"""The rover against an independent rigid rolling model (selfrescue_mj.experiments.validation): docs/VALIDATION.md from docs/data/validation.json."""

from __future__ import annotations

import argparse
from pathlib import Path

SUMMARY = "the rover against an independent rigid rolling model: docs/VALIDATION.md"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--docs", type=Path, default=Path("docs"), help="folder of VALIDATION.md and data/validation.json")
    p.add_argument("--from-data", action="store_true", help="rewrite the page from docs/data/validation.json alone, without simulating")


def run(args: argparse.Namespace) -> int:
    from selfrescue_mj.cli.extras import need

    if not args.from_data:
        need("validation", "validate")
    from selfrescue_mj.experiments.validation import page_from_data, run_validation

    print(page_from_data(args.docs) if args.from_data else run_validation(args.docs))
    return 0
