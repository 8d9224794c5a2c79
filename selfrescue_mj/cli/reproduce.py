"""Rebuild every figure and table of docs/RESULTS.md from nothing, through the sweep engine: the paper's claim under both readings of equation (4), the gamma ablation, the matched budget, Fig. 3, Fig. 4, the minimum times and the single-life measure, on both envs.

Each experiment is a sweep under --out, so a second run only redraws; its compact results go to
DOCS/data, from which every page is written. --from-data rewrites the pages, their figures and the
README's results table from DOCS/data alone, without training. --quick (a few seeds, two grids,
short rover trials) makes every figure and table small.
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
    p.add_argument("--skip-rover-fig4", action="store_true", help="leave out the rover's Fig. 4 (1,400 rover trainings, the longest study)")
    p.add_argument("--skip-learners", action="store_true", help="leave out the comparison of the field's learners (DQN and PPO the longest part)")
    p.add_argument("--skip-rover", action="store_true", help="leave out every study of the rover (its data files, if any, stay as they are)")
    p.add_argument("--skip-deep", action="store_true", help="leave DQN and PPO out of the learners' comparison (and the throttle's learners)")
    p.add_argument("--skip-continuous", action="store_true",
                   help="leave SAC, TD3 and PPO on the throttle out of the learners' comparison (--quick always does)")
    p.add_argument("--only", nargs="+", metavar="STUDY",
                   help="run only these studies, by their data file's name (claim_paper, credit_rover, fig4_rover, learners_paper, ...), "
                        "whatever the skip flags say; every other data file stays as it is")
    p.add_argument("--from-data", action="store_true", help="rewrite every page and figure (and the README's results table) from DOCS/data alone: no training")


def run(args: argparse.Namespace) -> int:
    from selfrescue_mj.cli.extras import need

    need("figures", "reproduce")  # its figures are its output: known before any run
    from selfrescue_mj.reports.reproduce import reproduce, reproduce_from_data, study_names

    if args.only:
        unknown = [name for name in args.only if name not in study_names()]
        if unknown:
            raise ValueError(f"--only: no study {', '.join(map(repr, unknown))}; the studies are " + ", ".join(study_names()))
    if args.from_data:
        for path in reproduce_from_data(args.docs):
            print(f"wrote {path}")
        return 0
    out = experiment_out(args, "reproduce")
    args.docs.mkdir(parents=True, exist_ok=True)
    with experiment_backend(args) as backend:
        reproduce(out, args.docs, backend, quick=args.quick, progress=not args.quiet, rover_fig4=not args.skip_rover_fig4,
                  learners=not args.skip_learners, rover=not args.skip_rover, deep=False if args.skip_deep else None,
                  continuous=not args.skip_continuous, only=frozenset(args.only) if args.only else None,
                  log=lambda line: print(line, flush=True))
    return 0
