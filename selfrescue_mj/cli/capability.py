"""Where self-rescue works, as probabilities: escape and flip probabilities of the rover over motor x tyre friction and rolling resistance x a DC motor's free speed, for rules and learned policies.

Per cell of each map (selfrescue_mj.experiments.capability.MAPS): full throttle, rocking u = sign(v), the
paper's Q-learner (heuristic reward) trained in the map's nominal cell, the same trained with the
map's ranges randomised, and the same trained in that cell from scratch, each over the same
perturbed copies of the cell; and the rules' escape windows scanned along one axis. Every result
is appended as it comes, so a second run resumes (and, once done, only prints and draws).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from selfrescue_mj.cli.options import add_experiment_arguments, check_docs_page, experiment_backend, experiment_out

SUMMARY = "escape and flip probabilities of the rover (motor x friction, rolling resistance x motor free speed) for rules and learned policies"


def add_arguments(p: argparse.ArgumentParser) -> None:
    from selfrescue_mj.experiments.capability import MAPS

    p.add_argument("--map", choices=(*MAPS, "all"), default="all", help="which map")
    p.add_argument("--figures", type=Path, default=None, metavar="DIR",
                   help="also draw the maps' figures into DIR (--docs draws them into DOCS/figures from the data it keeps)")
    add_experiment_arguments(p, quick="2 x 2 cells, two seeds of two short trials, two copies: a smoke test",
                             out="where the sweeps and evaluations go (default: logs/capability)",
                             docs="also keep each map run in DIR/data/capability_<map>.json and write DIR/CAPABILITY.md from "
                                  "all the capability data there", backend=False)


def run(args: argparse.Namespace) -> int:
    from selfrescue_mj.cli.extras import need

    check_docs_page(args, "CAPABILITY.md", whole=True, needs="")
    if args.figures is not None:
        need("figures", "--figures")
    from selfrescue_mj.experiments.capability import MAPS, capability
    from selfrescue_mj.reports.capability import cell_stats, data_of, draw, results_from_data, table, window_lines

    out = experiment_out(args, "capability")
    results = {}
    with experiment_backend(args) as backend:
        for name in MAPS if args.map == "all" else (args.map,):
            results[name] = capability(name, out, backend, quick=args.quick, progress=not args.quiet)
    for name, result in results_from_data(data_of(results, quick=args.quick)).items():
        stats = cell_stats(result)
        print(f"\n## {result['map'].title}")
        for line in [*table(result, stats), "", *window_lines(result)]:
            print(line)
        if args.figures is not None:
            for path in draw(result, stats, args.figures):
                print(f"wrote {path}")
    if args.docs is not None:
        from selfrescue_mj.reports.capability import write_from_results

        for path in write_from_results(args.docs, results, quick=args.quick):
            print(f"wrote {path}")
    return 0
