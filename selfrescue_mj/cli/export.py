"""Export a run's greedy policy for a robot: one dependency-free C99 file (the grid's edges and the action table as static const arrays, ``int selfrescue_action(float x, float v)``), or the same table as JSON.

    selfrescue-mj export logs/run --format c --out selfrescue_policy.c
    selfrescue-mj export logs/run --format json --out policy.json
    selfrescue-mj export logs/run --onboard --out controller.c    # with the onboard estimator: readings to action

Ties between equal Q values go to coast, else the lowest action index (training.export.TIE_RULE),
in both formats; docs/CONTROLLER.md says how to wire the function to a motor driver.
"""

from __future__ import annotations

import argparse
from pathlib import Path

SUMMARY = "a run's greedy table as one C99 file or JSON, for a robot's controller"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("run_dir", type=Path, help="a folder written by train (q_learning on the paper's grid)")
    p.add_argument("--format", choices=("c", "json"), default="c", help="C99 source or JSON")
    p.add_argument("--out", type=Path, required=True, help="the file to write")
    p.add_argument("--onboard", action="store_true", help="C only, the rover's runs: add the onboard estimator (IMU and encoder "
                   "readings to the paper's (x, v), envs/sensing.py), selfrescue_onboard_action and the stuck detector "
                   "(experiments/stuck.py); the file then needs <math.h> and -lm")
    p.add_argument("--force", action="store_true", help="let --out overwrite an existing file (never one of the run's own)")


def run(args: argparse.Namespace) -> int:
    from selfrescue_mj.cli.outputs import refuse_own_file
    from selfrescue_mj.experiments.stuck import DetectorSettings
    from selfrescue_mj.training.export import export_run

    refuse_own_file(args.out, "--out", sources=[args.run_dir])  # any run's or sweep's own file, even with --force

    detector = DetectorSettings() if args.onboard else None
    table = export_run(args.run_dir, args.out, args.format, force=args.force, onboard=args.onboard, detector=detector)
    nx, nv = table.bins
    counts = [table.actions.count(a) for a in range(3)]
    print(f"wrote {args.out}: {nx} x {nv} grid, {table.table_bytes()} bytes of table (actions uint8, edges float32); "
          f"cells push left {counts[0]}, coast {counts[1]}, push right {counts[2]}")
    return 0
