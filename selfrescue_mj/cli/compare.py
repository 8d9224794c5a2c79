"""The paper's claim over many seeds: each reward trained and evaluated per seed, trials to the first escape and the greedy policies compared, with medians, bootstrap intervals and permutation tests.

A view over the sweep engine: the runs go to --out (results.csv, and each run's folder under
runs/), so the same command again only prints the tables.
"""

from __future__ import annotations

import argparse
import json

from selfrescue_mj.cli.options import add_config_arguments, add_preset_argument, given_options
from selfrescue_mj.cli.sweep import add_engine_arguments, execute, out_dir

SUMMARY = "the paper's claim over many seeds: trials to the first escape under each reward, and the greedy policies"
REWARDS = ("heuristic", "standard")
"""The two rewards the paper compares."""
STARTS = 100
"""Evaluation starts per run."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    from selfrescue_mj.core.rewards import REWARDS as ALL

    p.add_argument("--rewards", nargs="+", default=list(REWARDS), help=f"the rewards to compare, of: {', '.join(ALL)}")
    add_preset_argument(p)
    add_config_arguments(p, skip=("reward", "seed"))
    p.add_argument("--starts", type=int, default=STARTS, help="evaluation starts per run, drawn in [-0.6, -0.4] at rest")
    add_engine_arguments(p, "compare")


def run(args: argparse.Namespace) -> int:
    from selfrescue_mj.cli.options import config_from_args
    from selfrescue_mj.core.files import check_writable, write_text_atomic
    from selfrescue_mj.core.rewards import get_reward
    from selfrescue_mj.envs import PAPER_ENV_ID
    from selfrescue_mj.experiments.sweeps.spec import SweepSpec
    from selfrescue_mj.experiments.sweeps.tables import compare_rewards, group, seed_table
    from selfrescue_mj.training.evaluation import evaluate_policy

    if args.json is not None:
        check_writable(args.json)  # now, not after the runs
    if args.starts < 1:
        raise ValueError(f"--starts must be at least 1: compare evaluates every run, got {args.starts}")
    if len(set(args.rewards)) != len(args.rewards):
        raise ValueError(f"--rewards names a reward twice: {' '.join(args.rewards)}")
    for reward in args.rewards:
        get_reward(reward)
    base_config = config_from_args(args)  # checks every option now
    from selfrescue_mj.training.config import PRESETS

    chosen = {**PRESETS.get(args.preset or "", {}), **given_options(args)}
    base = {name: getattr(base_config, name) for name in chosen if name not in ("env_kwargs", "reward")}
    base.update(base_config.env_kwargs)
    spec = SweepSpec(base=base, grid=({"reward": tuple(args.rewards)},), seeds=20 if args.seeds is None else args.seeds,
                     first_seed=args.first_seed or 0, starts=args.starts, save_runs=True)
    args.out = out_dir(spec, args, "compare")
    rows = execute(spec, args)
    rocking = evaluate_policy(base_config, None, starts=1, seed=0)["rocking"]["bottom_steps"]
    for (reward,), runs in group(rows, ("reward",)).items():
        print(f"{reward}: {base_config.episodes} trials per seed on {base_config.env_id}; rocking u = sign(v) escapes from the bottom in {rocking}")
        for line in seed_table(runs):
            print(line)
    minimum_time = None
    if base_config.env_id == PAPER_ENV_ID:
        from selfrescue_mj.core.terrain import X_BOTTOM
        from selfrescue_mj.training.optimal import minimum_time_escape

        minimum_time = len(minimum_time_escape(X_BOTTOM, 0.0))
    summary = compare_rewards(rows, minimum_time)
    for reward in args.rewards:
        summary[reward].pop("trials", None)
    print(json.dumps(summary, indent=2))
    if args.json is not None:
        write_text_atomic(args.json, json.dumps({"spec": spec.to_json(), "runs": rows, "summary": summary}, indent=2, default=str) + "\n")
    return 0
