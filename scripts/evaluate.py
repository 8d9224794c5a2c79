"""Evaluate a trained run's greedy policy from the valley bottom and from spread starts; prints JSON (--json adds every start)."""

from __future__ import annotations

import json
from pathlib import Path

from selfrescue_mj.cli import Parser, run_main
from selfrescue_mj.evaluation import evaluate_run


def main(argv=None) -> int:
    p = Parser(prog="evaluate.py", description=__doc__)
    p.add_argument("run_dir", type=Path, help="a folder written by train.py")
    p.add_argument("--starts", type=int, default=100, help="starts drawn in [-0.6, -0.4] (default %(default)s)")
    p.add_argument("--seed", type=int, default=0, help="seeds the starts and tie-breaking (default %(default)s)")
    p.add_argument("--json", type=Path, default=None, metavar="PATH", help="also write the report here")
    args = p.parse_args(argv)
    report = evaluate_run(args.run_dir, starts=args.starts, seed=args.seed)
    if args.json is not None:
        args.json.write_text(json.dumps(report, indent=2) + "\n")
    # The per-start list goes to --json only; the terminal gets the summary.
    print(json.dumps({key: value for key, value in report.items() if key != "episodes"}, indent=2))
    return 0


if __name__ == "__main__":
    run_main(main, "evaluate.py")
