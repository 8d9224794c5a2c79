"""The paper's claim over many seeds: each reward trained and evaluated per seed, trials to the first escape and the greedy policies compared, with medians, bootstrap intervals and permutation tests.

A view over the sweep engine: the runs go to --out (results.csv, and each run's folder under
runs/), so the same command again only prints the tables: each reward's seeds, then the rewards
side by side (as the README shows them) and the permutation tests; --json PATH writes the runs
and that summary.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

from selfrescue_mj.cli.options import add_config_arguments, add_preset_argument, given_options
from selfrescue_mj.cli.sweep import add_engine_arguments, execute, out_dir

SUMMARY = "the paper's claim over many seeds: trials to the first escape under each reward, and the greedy policies"
REWARDS = ("heuristic", "standard")
"""The two rewards the paper compares."""
STARTS = 100
"""Evaluation starts per run."""
EQUATIONS = {"standard": "eq. 3", "heuristic": "eq. 4"}
"""The paper's rewards, by their equation; the others are beyond the paper."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    from selfrescue_mj.core.rewards import REWARDS as ALL

    p.add_argument("--rewards", nargs="+", default=list(REWARDS), help=f"the rewards to compare, of: {', '.join(ALL)}")
    add_preset_argument(p)
    add_config_arguments(p, skip=("reward", "seed"))
    p.add_argument("--starts", type=int, default=STARTS, help="evaluation starts per run, drawn in [-0.6, -0.4] at rest")
    add_engine_arguments(p, "compare")


def reward_table(summary: dict[str, Any], rewards: list[str], starts: int) -> list[str]:
    """The rewards side by side, a Markdown table as the README has it, then the permutation tests."""
    lines = ["| reward | median trials to the first escape [95% bootstrap CI] | greedy policy escapes from the bottom "
             f"| median greedy steps from the bottom | median success from {starts} starts |", "|---|---|---|---|---|"]
    for reward in rewards:
        part = summary[reward]
        low, high = part["ci95"]
        never = f" ({part['never_escaped']} never escaped)" if part["never_escaped"] else ""
        steps = f"{part['median_greedy_bottom_steps']:g}"
        if "median_slowdown_over_minimum_time" in part:
            steps += f" ({part['median_slowdown_over_minimum_time']:+.0%} over minimum time)"
        lines.append(f"| {reward} ({EQUATIONS.get(reward, 'beyond the paper')}) | {part['median_trials_to_first_escape']:g} "
                     f"[{low:g}, {high:g}]{never} | {part['greedy_escapes_from_bottom']} of {part['runs']} | {steps} "
                     f"| {part['median_success_rate']:.2f} |")
    if "minimum_time_bottom_steps" in summary:
        lines.append(f"\nminimum time from the bottom: {summary['minimum_time_bottom_steps']} steps")
    if "p_heuristic_escapes_in_fewer_trials" in summary:
        lines.append(f"p = {summary['p_heuristic_escapes_in_fewer_trials']:.2g} that heuristic needs fewer trials than standard "
                     "(permutation test on the Mann-Whitney U)")
    for reward in rewards:
        key = f"p_{reward}_policy_faster_than_heuristic"
        if key in summary:
            lines.append(f"p = {summary[key]:.2g} that {reward}'s greedy policies escape from the bottom in fewer steps than heuristic's")
    return lines


def run(args: argparse.Namespace) -> int:
    from selfrescue_mj.cli.options import config_from_args
    from selfrescue_mj.cli.outputs import check_json
    from selfrescue_mj.core.files import write_text_atomic
    from selfrescue_mj.core.rewards import get_reward
    from selfrescue_mj.envs import PAPER_ENV_ID
    from selfrescue_mj.experiments.sweeps.spec import SweepSpec
    from selfrescue_mj.experiments.sweeps.tables import compare_rewards, group, seed_table
    from selfrescue_mj.training.evaluation import check_starts, evaluate_policy

    check_starts(args.starts, "compare evaluates every run")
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
    json_path = check_json(args, sweeps=(args.out,))  # now, not after the runs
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
    print()
    for line in reward_table(summary, args.rewards, args.starts):
        print(line)
    if json_path is not None:
        write_text_atomic(json_path, json.dumps({"spec": spec.to_json(), "runs": rows, "summary": summary}, indent=2, default=str) + "\n")
    return 0
