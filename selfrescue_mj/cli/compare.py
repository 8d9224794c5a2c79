"""The paper's claim over many seeds: trials to the first escape under each reward, with a median, its bootstrap interval and a permutation test."""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import numpy as np

from selfrescue_mj.config import TrainConfig
from selfrescue_mj.envs import ENV_IDS
from selfrescue_mj.experiments import run_seeds, summarise_first_escapes

SUMMARY = "the paper's claim over many seeds: trials to the first escape under each reward"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--env", default="selfrescue_mj/PaperMountainCar-v0", help=f"one of {', '.join(ENV_IDS)}")
    p.add_argument("--rewards", nargs="+", default=["heuristic", "standard"])
    p.add_argument("--seeds", type=int, default=20, help="how many seeds")
    p.add_argument("--first-seed", type=int, default=0, help="seeds run from this one (e.g. held out from tuning)")
    p.add_argument("--episodes", type=int, default=100, help="trials per run (the budget)")
    p.add_argument("--bins", type=int, default=20)
    p.add_argument("--alpha", type=float, default=0.5)
    p.add_argument("--gamma", type=float, default=0.95)
    p.add_argument("--epsilon", type=float, default=0.1)
    p.add_argument("--starts", type=int, default=100, help="evaluation starts per run")
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    p.add_argument("--out", type=Path, default=Path("logs/compare_rewards"))
    p.add_argument("--json", type=Path, default=None)


def run(args: argparse.Namespace) -> int:
    if args.out.exists() and any(args.out.iterdir()):
        raise ValueError(f"{args.out} is not empty; choose another --out")
    by_reward = {}
    for reward in args.rewards:
        config = TrainConfig(env_id=args.env, reward=reward, bins=(args.bins, args.bins), episodes=args.episodes,
                             alpha=args.alpha, gamma=args.gamma, epsilon=args.epsilon)
        by_reward[reward] = run_seeds(config, range(args.first_seed, args.first_seed + args.seeds), args.out, starts=args.starts, jobs=args.jobs)
        print(f"{reward}: {args.episodes} trials per seed on {args.env}")
        print(f"{'seed':>6} {'first escape':>12} {'bottom steps':>12} {'success':>8} {'mean steps':>10} {'rocking bottom':>14} {'wall s':>7}")
        for r in by_reward[reward]:
            print(f"{r['seed']:>6} {r['first_escape']!s:>12} {r['bottom_steps'] if r['bottom_escaped'] else 'fail':>12} "
                  f"{r['success_rate']:>8.2f} {r['mean_steps']:>10.1f} {r['rocking_bottom_steps']:>14} {r['wall_seconds']:>7.1f}")
    summary = summarise_first_escapes(
        by_reward, args.episodes, np.random.default_rng(0), paper_model=args.env == "selfrescue_mj/PaperMountainCar-v0"
    )
    print(json.dumps(summary, indent=2))
    if args.json is not None:
        args.json.write_text(json.dumps({"runs": by_reward, "summary": summary}, indent=2) + "\n")
    return 0
