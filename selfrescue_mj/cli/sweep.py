"""The paper's Fig. 4 measured: trials to the first escape against the grid resolution n, for several values of alpha or epsilon, over many seeds."""

from __future__ import annotations

import argparse
import json
import os
from dataclasses import replace
from pathlib import Path

import numpy as np

from selfrescue_mj.config import TrainConfig
from selfrescue_mj.envs import ENV_IDS
from selfrescue_mj.experiments import run_seeds
from selfrescue_mj.stats import bootstrap_median_ci

SUMMARY = "the paper's Fig. 4: trials to the first escape against grid size and alpha or epsilon"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--env", default="selfrescue_mj/PaperMountainCar-v0", help=f"one of {', '.join(ENV_IDS)}")
    p.add_argument("--reward", default="standard")
    p.add_argument("--param", choices=("alpha", "epsilon"), default="epsilon", help="the swept parameter (the copy lost which)")
    p.add_argument("--values", type=float, nargs="+", default=[0.1, 0.3, 0.5, 0.7])
    p.add_argument("--bins", type=int, nargs="+", default=[10, 15, 20, 30, 40])
    p.add_argument("--seeds", type=int, default=20)
    p.add_argument("--episodes", type=int, default=100, help="trials per run (the budget)")
    p.add_argument("--starts", type=int, default=10, help="evaluation starts per run")
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    p.add_argument("--out", type=Path, default=Path("logs/sweep"))
    p.add_argument("--json", type=Path, default=None)


def run(args: argparse.Namespace) -> int:
    if args.out.exists() and any(args.out.iterdir()):
        raise ValueError(f"{args.out} is not empty; choose another --out")
    base = TrainConfig(env_id=args.env, reward=args.reward, episodes=args.episodes)
    rng = np.random.default_rng(0)
    table = []
    print(f"median trials to the first escape [95% CI] ({args.reward} reward, {args.seeds} seeds, budget {args.episodes}; "
          f"a run that never escaped counts as {args.episodes + 1})")
    print(f"{'n':>4} " + " ".join(f"{args.param + '=' + str(v):>20}" for v in args.values))
    for n in args.bins:
        cells = []
        for value in args.values:
            config = replace(base, bins=(n, n), **{args.param: value})
            runs = run_seeds(config, range(args.seeds), args.out / f"n{n}_{args.param}{value}", starts=args.starts, jobs=args.jobs)
            trials = np.array([r["first_escape"] or args.episodes + 1 for r in runs], dtype=float)
            low, high = bootstrap_median_ci(trials, rng)
            table.append({"bins": n, args.param: value, "median": float(np.median(trials)), "ci95": [low, high],
                          "never_escaped": int(np.sum(trials > args.episodes)), "trials": trials.tolist()})
            cells.append(f"{np.median(trials):>6.1f} [{low:>4.1f}, {high:>5.1f}]")
        print(f"{n:>4} " + " ".join(f"{c:>20}" for c in cells), flush=True)
    if args.json is not None:
        args.json.write_text(json.dumps({"args": {k: str(v) for k, v in vars(args).items()}, "table": table}, indent=2) + "\n")
    return 0
