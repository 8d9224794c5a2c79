"""How close the learned escapes come to minimum time: the paper's learner, energy_progress and the near_optimal preset over held-out seeds.

Per env (the paper's model, 40 seeds from 100; the rover, 10 seeds from 100): the trial of the
first escape, the greedy escape from the bottom over minimum time, success from 100 starts, and
the mean over the reference starts of each start's escape over its minimum time
(selfrescue_mj/training/minimum_times.json). The runs go through the sweep engine into --out, so a second
run resumes and, once done, only prints and draws.
"""

from __future__ import annotations

import argparse
from pathlib import Path

SUMMARY = "the learned escapes against minimum time over held-out seeds (issue 13's figure of merit)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--env", choices=("paper", "rover", "all"), default="all", help="which env")
    p.add_argument("--quick", action="store_true", help="two seeds of a few short trials per method: a smoke test")
    p.add_argument("--out", type=Path, default=None, help="where the sweeps go (default: logs/near_optimal)")
    p.add_argument("--docs", type=Path, default=None, metavar="DIR",
                   help="also write DIR/NEAR_OPTIMAL.md and its figure in DIR/figures (with --env all)")
    p.add_argument("--jobs", type=int, default=None, help="parallel runs (default: every core here)")
    p.add_argument("--quiet", action="store_true", help="no progress bars")


def run(args: argparse.Namespace) -> int:
    import time

    from selfrescue_mj.experiments import near_optimal
    from selfrescue_mj.experiments.sweeps.backends import LocalBackend

    if args.docs is not None and args.env != "all":
        raise ValueError("--docs writes both envs' page: use it with --env all")
    if args.docs is not None:  # before any run: a page that cannot be written is known now
        from selfrescue_mj.core.files import check_page

        check_page(args.docs, "NEAR_OPTIMAL.md")
    started = time.perf_counter()
    backend = LocalBackend(args.jobs)
    out = args.out or Path("logs") / ("near_optimal_quick" if args.quick else "near_optimal")
    results = {}
    for env in near_optimal.ENVS if args.env == "all" else (args.env,):
        result = results[env] = near_optimal.figure_of_merit(env, out, backend, quick=args.quick, progress=not args.quiet)
        print(f"\n## {result['env_id']}\n")
        for line in near_optimal.table(result):
            print(line)
        for name in near_optimal.GRADED:
            print(f"\n{name}:", *near_optimal.verdicts(result, name), sep="\n  ")
    if args.docs is not None:
        from selfrescue_mj.core.files import write_text_atomic
        from selfrescue_mj.experiments.paper import machine

        drawn = near_optimal.draw(results, args.docs / "figures")
        for path in drawn:
            print(f"wrote {path}")
        path = args.docs / "NEAR_OPTIMAL.md"
        write_text_atomic(path, near_optimal.page(results, machine=machine(), seconds=time.perf_counter() - started, quick=args.quick))
        print(f"wrote {path}")
    return 0
