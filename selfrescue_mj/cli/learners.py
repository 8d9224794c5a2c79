"""The field's learners on one benchmark: the paper's Q-learner (standard, heuristic, energy_progress), Sarsa(lambda) with tile coding, and SB3's DQN and PPO, trained and measured alike on either env.

Two sweeps under --out (tabular/ with 20 seeds, deep/ with 10; the deep learners need the
baselines extra), with --continuous a third (continuous/: SAC, TD3 and PPO on the env's
continuous twin, 5 seeds), and two of single lives (single_life_tabular/, single_life_deep/: one
attempt from scratch, no reset), then the tables: trials and environment steps to the first escape,
environment steps until the greedy policy escapes from the bottom, greedy escape steps against
the minimum time, success from 100 starts, CPU seconds; medians with 95% bootstrap intervals.
A second run only prints (the sweeps resume).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from selfrescue_mj.cli.options import add_experiment_arguments, add_json_argument, experiment_backend, experiment_out

SUMMARY = "the field's learners side by side (Q-learning, Sarsa(lambda), DQN, PPO; SAC and TD3 on the throttle): escapes, speed and cost, on either env"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--env", choices=("paper", "rover"), default="paper", help="the env (default: the paper's model)")
    p.add_argument("--tabular-only", action="store_true", help="leave out the deep learners (no baselines extra needed)")
    p.add_argument("--continuous", action="store_true",
                   help="also SAC, TD3 and PPO on the env's continuous twin, the throttle in [-1, 1] (5 seeds, hours of CPU)")
    p.add_argument("--full-observation", action="store_true", help="on the rover, also DQN and PPO on its full 7-number observation (twice the deep runs)")
    p.add_argument("--figures", type=Path, default=None, metavar="DIR", help="also draw the learning curves into DIR")
    add_experiment_arguments(p, quick="two seeds of a few short runs per method: a smoke test of the whole comparison",
                             out="where the two sweeps go (default: logs/learners_ENV)")
    add_json_argument(p, "also write the summaries here")


def run(args: argparse.Namespace) -> int:
    import json

    from selfrescue_mj.cli.extras import need
    from selfrescue_mj.cli.outputs import check_json
    from selfrescue_mj.core.files import write_text_atomic
    from selfrescue_mj.experiments.comparison import compare

    out = experiment_out(args, f"learners_{args.env}")
    sweeps = [out / f"{life}{kind}" for life in ("", "single_life_") for kind in ("tabular", "deep")] + [out / "continuous"]
    json_path = check_json(args, sources=(out / f"min_time_{args.env}.json",), sweeps=sweeps)
    if args.continuous and args.tabular_only:
        raise ValueError("--continuous adds the deep learners of the throttle; --tabular-only leaves the deep learners out")
    if not args.tabular_only:  # before any run: one line naming the extra
        need("baselines", "the deep learners (--tabular-only leaves them out)")
    if args.figures is not None:
        need("figures", "--figures")
    with experiment_backend(args) as backend:
        result = compare(args.env, out, backend, quick=args.quick, deep=not args.tabular_only, continuous=args.continuous, progress=not args.quiet,
                         figures_dir=args.figures, full_observation=args.full_observation)
    for line in result["table"]:
        print(line)
    print("\nsingle life: one unbroken attempt from scratch, no reset")
    for line in result["single_life"]:
        print(line)
    if result["throttles"]:
        import numpy as np

        from selfrescue_mj.experiments.comparison import bang_bang
        from selfrescue_mj.experiments.sweeps.tables import SUMMARY_SEED
        from selfrescue_mj.reports.learners_data import throttle_findings

        print(f"\nthe throttle learners against bang-bang control (the fastest escape found, {result['minimum_time']} decisions):")
        for line in throttle_findings(bang_bang(result["throttles"], result["rows"], result["minimum_time"], np.random.default_rng(SUMMARY_SEED))):
            print(f"  {line}")
    if json_path is not None:
        write_text_atomic(json_path, json.dumps({k: v for k, v in result.items() if k not in ("curves", "rows")}, indent=2, default=str) + "\n")
    return 0
