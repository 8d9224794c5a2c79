"""The field's learners on one benchmark: the paper's Q-learner (standard, heuristic, energy_progress), Sarsa(lambda) with tile coding, and SB3's DQN and PPO, trained and measured alike on either env.

Two sweeps under --out (tabular/ with 20 seeds, deep/ with 10; the deep learners need the
baselines extra) and two of single lives (single_life_tabular/, single_life_deep/: one attempt
from scratch, no reset), then the tables: trials and environment steps to the first escape,
environment steps until the greedy policy escapes from the bottom, greedy escape steps against
the minimum time, success from 100 starts, CPU seconds; medians with 95% bootstrap intervals.
A second run only prints (the sweeps resume).
"""

from __future__ import annotations

import argparse
from pathlib import Path

SUMMARY = "the field's learners side by side (Q-learning, Sarsa(lambda), DQN, PPO): escapes, speed and cost, on either env"


def add_arguments(p: argparse.ArgumentParser) -> None:
    from selfrescue_mj.experiments.sweeps.backends import BACKENDS

    p.add_argument("--env", choices=("paper", "rover"), default="paper", help="the env (default: the paper's model)")
    p.add_argument("--tabular-only", action="store_true", help="leave out the deep learners (no baselines extra needed)")
    p.add_argument("--full-observation", action="store_true", help="on the rover, also DQN and PPO on its full 7-number observation (twice the deep runs)")
    p.add_argument("--quick", action="store_true", help="two seeds of a few short runs per method: a smoke test of the whole comparison")
    p.add_argument("--out", type=Path, default=None, help="where the two sweeps go (default: logs/learners_ENV)")
    p.add_argument("--figures", type=Path, default=None, metavar="DIR", help="also draw the learning curves into DIR")
    p.add_argument("--json", type=Path, default=None, metavar="PATH", help="also write the summaries here")
    p.add_argument("--backend", choices=BACKENDS, default="local", help="where the runs go, as for sweep")
    p.add_argument("--jobs", type=int, default=None, help="parallel runs (default: every core here)")
    p.add_argument("--address", default=None, help="with --backend ray: the cluster to join")
    p.add_argument("--quiet", action="store_true", help="no progress bars")


def run(args: argparse.Namespace) -> int:
    import json

    from selfrescue_mj.core.files import check_writable, write_text_atomic
    from selfrescue_mj.experiments.comparison import compare
    from selfrescue_mj.experiments.sweeps.backends import make_backend

    if args.json is not None:
        check_writable(args.json)
    if not args.tabular_only:
        from selfrescue_mj.learners.deep import check_installed

        check_installed()  # before any run: one line naming the extra
    out = args.out or Path("logs") / f"learners_{args.env}{'_quick' if args.quick else ''}"
    backend = make_backend(args.backend, jobs=args.jobs, address=args.address)
    try:
        result = compare(args.env, out, backend, quick=args.quick, deep=not args.tabular_only, progress=not args.quiet,
                         figures_dir=args.figures, full_observation=args.full_observation)
    finally:
        close = getattr(backend, "close", None)
        if close is not None:
            close()
    for line in result["table"]:
        print(line)
    print("\nsingle life: one unbroken attempt from scratch, no reset")
    for line in result["single_life"]:
        print(line)
    if args.json is not None:
        write_text_atomic(args.json, json.dumps({k: v for k, v in result.items() if k not in ("curves", "rows")}, indent=2, default=str) + "\n")
    return 0
