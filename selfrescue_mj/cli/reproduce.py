"""Rebuild every figure and table of docs/RESULTS.md from nothing, through the sweep engine: the paper's claim, Fig. 3, Fig. 4, the minimum times and the single-life measure, on both envs.

Each experiment is a sweep under --out, so a second run only redraws. The full version's runs
take 4.2 CPU-hours, about 2 hours on a 2-core machine (1.9 of them the rover's Fig. 4,
--skip-rover-fig4 leaves it out; 2.0 the learners' comparison, --skip-learners); --quick (a few
seeds, two grids, short rover trials) a few minutes.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from selfrescue_mj.cli.options import add_experiment_arguments, experiment_backend, experiment_out

SUMMARY = "every figure and table of docs/RESULTS.md, from nothing (--quick: a small version)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_experiment_arguments(p, quick="a few seeds, two grids, short rover trials: every figure and table, small",
                             out="where the experiments' sweeps go (default: logs/reproduce, or logs/reproduce_quick)",
                             docs="where RESULTS.md and figures/ are written", docs_default=Path("docs"))
    p.add_argument("--skip-rover-fig4", action="store_true", help="leave out the rover's Fig. 4 (1.9 of the full version's 4.2 CPU-hours)")
    p.add_argument("--skip-learners", action="store_true", help="leave out the comparison of the field's learners (DQN and PPO the longest part)")


def run(args: argparse.Namespace) -> int:
    from selfrescue_mj.cli.extras import need

    need("figures", "reproduce")  # its figures are its output: known before any run
    from selfrescue_mj.reports.reproduce import reproduce

    out = experiment_out(args, "reproduce")
    args.docs.mkdir(parents=True, exist_ok=True)
    with experiment_backend(args) as backend:
        reproduce(out, args.docs, backend, quick=args.quick, progress=not args.quiet, rover_fig4=not args.skip_rover_fig4,
                  learners=not args.skip_learners, log=lambda line: print(line, flush=True))
    return 0
