"""Benchmarks, as ratios measured in one run: env step rates, training throughput against its references, the compiled learner, sweeps, logging cost.

Nothing here is asserted: tests check behaviour, this command reports speed, and says for each
target whether it was met. How each figure is timed: selfrescue_mj.experiments.bench.
"""

from __future__ import annotations

import argparse

from selfrescue_mj.cli.options import add_json_argument

SUMMARY = "speed ratios measured in one run: envs, training, the compiled learner, sweeps, the physics bound, logging"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--repeats", type=int, default=5, help="interleaved repeats of each rate (medians reported)")
    p.add_argument("--steps", type=int, default=50_000, help="paper env steps per repeat")
    p.add_argument("--rover-steps", type=int, default=3_000, help="rover decisions per repeat")
    p.add_argument("--fig4-rover-fraction", type=float, default=0.1, help="the fraction of the rover Fig. 4 to run and project from (0: skip)")
    p.add_argument("--skip-rover", action="store_true", help="skip the rover's figures")
    p.add_argument("--skip-rerun", action="store_true", help="skip the Rerun logging cost")
    p.add_argument("--rerun-every", type=int, default=10, help="k of the logged runs")
    add_json_argument(p, "also write the figures here")


def run(args: argparse.Namespace) -> int:
    import json

    from selfrescue_mj.cli.outputs import check_json
    from selfrescue_mj.core.files import write_text_atomic
    from selfrescue_mj.experiments.bench import benchmark

    json_path = check_json(args)  # now, not after minutes of measuring
    report = benchmark(repeats=args.repeats, steps=args.steps, rover_steps=args.rover_steps, fig4_rover_fraction=args.fig4_rover_fraction,
                       skip_rover=args.skip_rover, skip_rerun=args.skip_rerun, rerun_every=args.rerun_every,
                       log=lambda line: print(line, flush=True))
    if json_path is not None:
        write_text_atomic(json_path, json.dumps(report, indent=2) + "\n")
    return 0
