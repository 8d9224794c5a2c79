"""Where self-rescue works: heat maps of the rover's escapes over motor x tyre friction and pit depth x payload, for rules and learned policies.

Per cell of each map (selfrescue_mj.experiments.capability.MAPS): full throttle, rocking u = sign(v), the
paper's Q-learner (heuristic reward) trained in the nominal pit, the same trained with the
map's ranges randomised, and the same trained in that cell from scratch; from the bottom and
from 100 starts. The learners run on the sweep engine; every result is appended as it comes,
so a second run resumes (and, once done, only prints and draws).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from selfrescue_mj.cli.options import add_experiment_arguments, check_docs_page, experiment_backend, experiment_out

SUMMARY = "heat maps of where the rover escapes (motor x friction, depth x payload) for rules and learned policies"


def add_arguments(p: argparse.ArgumentParser) -> None:
    from selfrescue_mj.experiments.capability import MAPS

    p.add_argument("--map", choices=(*MAPS, "transfer", "all"), default="all",
                   help="which map (transfer: the first map's policies at other scales and with sensor noise)")
    p.add_argument("--figures", type=Path, default=None, metavar="DIR", help="also draw the heat maps into DIR (--docs draws them into DOCS/figures from the data it keeps)")
    add_experiment_arguments(p, quick="2 x 2 cells, one seed of a few short trials: a smoke test",
                             out="where the sweeps and evaluations go (default: logs/capability)",
                             docs="also write DIR/CAPABILITY.md, every map's tables, escape windows and findings (with --map all)", backend=False)


def run(args: argparse.Namespace) -> int:
    from selfrescue_mj.cli.extras import need

    check_docs_page(args, "CAPABILITY.md", whole=args.map == "all", needs="every map's page: use it with --map all")
    if args.figures is not None:
        need("figures", "--figures")
    with experiment_backend(args) as backend:
        results, transfers = _maps(args, backend)
    if args.docs is not None:
        from selfrescue_mj.reports.capability import write_from_results

        for path in write_from_results(args.docs, results, transfers, quick=args.quick):
            print(f"wrote {path}")
    return 0


def _maps(args: argparse.Namespace, backend) -> tuple[dict, dict | None]:
    """Each map asked for, run (or resumed), printed and drawn: (results, transfers)."""
    import numpy as np

    from selfrescue_mj.experiments.capability import (
        MAPS,
        TRANSFER_POLICIES,
        capability,
        cell_summaries,
        draw,
        draw_transfer,
        table,
        transfer,
    )
    from selfrescue_mj.reports.capability import window_lines

    out = experiment_out(args, "capability")
    figures = args.figures  # with --docs the page's writer draws them into DOCS/figures, from the data
    results = {}
    for name in MAPS if args.map == "all" else () if args.map == "transfer" else (args.map,):
        result = results[name] = capability(name, out, backend, quick=args.quick, progress=not args.quiet)
        summaries = cell_summaries(result, np.random.default_rng(0))
        print(f"\n## {result['map'].title}")
        for line in [*table(result, summaries), *window_lines(result)]:
            print(line)
        if figures is not None:
            for path in draw(result, summaries, figures):
                print(f"wrote {path}")
    transfers = None
    if args.map in ("transfer", "all"):
        transfers = transfer(out, backend, quick=args.quick, progress=not args.quiet)
        for result in transfers.values():
            print(f"\n## {result['map'].title}")
            for line in table(result, cell_summaries(result, np.random.default_rng(0)), TRANSFER_POLICIES):
                print(line)
        if figures is not None:
            for path in draw_transfer(transfers, figures):
                print(f"wrote {path}")
    return results, transfers
