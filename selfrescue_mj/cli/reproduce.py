"""Rebuild every figure and table of docs/RESULTS.md from nothing, through the sweep engine: the paper's claim, Fig. 3, Fig. 4, the minimum times and the single-life measure, on both envs.

Each experiment is a sweep under --out, so a second run only redraws. The full version's runs
take 4.2 CPU-hours, about 2 hours on a 2-core machine (1.9 of them the rover's Fig. 4,
--skip-rover-fig4 leaves it out; 2.0 the learners' comparison, --skip-learners); --quick (a few
seeds, two grids, short rover trials) a few minutes.
"""

from __future__ import annotations

import argparse
from pathlib import Path

SUMMARY = "every figure and table of docs/RESULTS.md, from nothing (--quick: a small version)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    from selfrescue_mj.experiments.sweeps.backends import BACKENDS

    p.add_argument("--quick", action="store_true", help="a few seeds, two grids, short rover trials: every figure and table, small")
    p.add_argument("--out", type=Path, default=None, help="where the experiments' sweeps go (default: logs/reproduce, or logs/reproduce_quick)")
    p.add_argument("--docs", type=Path, default=Path("docs"), help="where RESULTS.md and figures/ are written")
    p.add_argument("--skip-rover-fig4", action="store_true", help="leave out the rover's Fig. 4 (1.9 of the full version's 4.2 CPU-hours)")
    p.add_argument("--skip-learners", action="store_true", help="leave out the comparison of the field's learners (DQN and PPO the longest part)")
    p.add_argument("--backend", choices=BACKENDS, default="local", help="where the runs go, as for sweep")
    p.add_argument("--jobs", type=int, default=None, help="parallel runs (default: every core here)")
    p.add_argument("--address", default=None, help="with --backend ray: the cluster to join")
    p.add_argument("--quiet", action="store_true", help="no progress bars")


def run(args: argparse.Namespace) -> int:
    from selfrescue_mj.experiments.sweeps.backends import make_backend
    from selfrescue_mj.reports.reproduce import reproduce

    out = args.out or Path("logs") / ("reproduce_quick" if args.quick else "reproduce")
    args.docs.mkdir(parents=True, exist_ok=True)
    backend = make_backend(args.backend, jobs=args.jobs, address=args.address)
    try:
        reproduce(out, args.docs, backend, quick=args.quick, progress=not args.quiet, rover_fig4=not args.skip_rover_fig4,
                  learners=not args.skip_learners,
                  log=lambda line: print(line, flush=True))
    finally:
        close = getattr(backend, "close", None)
        if close is not None:
            close()
    return 0
