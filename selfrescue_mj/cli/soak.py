"""Soak the rover's physics: many decisions of random throttle from random starts over the whole paper box, counting MuJoCo's warnings, NaN, flips and resets.

Every start reset accepts is tried (starts it refuses are counted and drawn again); an episode
ends at the goal, at a failure or after the step cap. The README's figures are for 10^6 decisions.
"""

from __future__ import annotations

import argparse
import os

SUMMARY = "random throttle from random starts on the rover: MuJoCo warnings, NaN, failures"
DECISIONS = 1_000_000


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--decisions", type=int, default=DECISIONS, help="rover decisions in all")
    p.add_argument("--seed", type=int, default=0, help="seeds the starts and the throttle")
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="processes, each with a seed of its own")
    p.add_argument("--scale", type=float, default=None, help="S, metres per paper unit (default: the env's)")


def run(args: argparse.Namespace) -> int:
    from selfrescue_mj.envs.soak import soak_parallel

    if args.decisions < 1 or args.jobs < 1 or args.seed < 0:
        raise ValueError("--decisions and --jobs must be at least 1, --seed at least 0")
    report = soak_parallel(args.decisions, args.seed, args.jobs, args.scale)
    for line in report.lines():
        print(line)
    return 0 if not report.nan_states and not report.mujoco_warnings else 1
