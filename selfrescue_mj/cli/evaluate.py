"""Evaluate a trained run's greedy policy from the valley bottom and from spread starts, beside the rocking reference.

Prints a summary; --json PATH writes the whole report (every start included), --json - prints it.
The report's keys: env_id, episodes_trained; bottom_escaped and bottom_steps (the greedy policy
from the bottom at rest); success_rate, mean_steps and median_steps over the starts (a start that
did not escape counts its full step cap, max_steps, even where the env ended it sooner); start_range and seed (where the starts were drawn);
rocking (the same for the hand-made policy u = sign(v), the reference every learned policy is
held against); episodes (each start: x0, escaped, steps, failure); minimum_time (on the nominal
envs: the policy from the bottom and 20 starts evenly in the start range against each start's
searched fastest escape, selfrescue_mj/training/minimum_times.json: ratios, mean_ratio, bottom_ratio).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from selfrescue_mj.cli.options import add_json_argument
from selfrescue_mj.core.stats import censored_median, format_censored
from selfrescue_mj.core.terrain import START_RANGE

SUMMARY = "the greedy policy of a run from the bottom and from spread starts, beside rocking"
STARTS = 100
"""Default number of evaluation starts."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("run_dir", type=Path, help="a folder written by train, a table exported as JSON (export --format json), or an open-loop policy file (.json, from min-time)")
    p.add_argument("--starts", type=int, default=STARTS, help=f"starts drawn uniformly in [{START_RANGE[0]}, {START_RANGE[1]}) at rest")
    p.add_argument("--seed", type=int, default=0, help="seeds the starts and tie-breaking")
    p.add_argument("--sensing", choices=("run", "onboard"), default="run",
                   help="act on what the run learned on (run), or on the rover's onboard estimate from its IMU and encoders (onboard)")
    p.add_argument("--sensors", default="", help="with --sensing onboard: the sensors' errors as name=value,... (SensorOptions in selfrescue_mj/envs/sensing.py)")
    add_json_argument(p, "write the whole report here as JSON (- prints it instead of the summary)")


def summary(report: dict) -> list[str]:
    """The report in a few lines."""
    def bottom(part: dict) -> str:
        return f"escaped in {part['bottom_steps']} steps" if part["bottom_escaped"] else f"did not escape in {part['bottom_steps']} steps"

    starts = len(report["episodes"])
    low, high = report["start_range"]
    rocking = report["rocking"]
    return [
        f"{report['run_dir']}: {report['env_id']}, {report['episodes_trained']} episodes trained, acting on "
        f"{'the onboard estimate' if report.get('sensing') == 'onboard' else 'the true state'}",
        f"greedy policy from the bottom at rest: {bottom(report)}",
        f"from {starts} starts x in [{low}, {high}) at rest (seed {report['seed']}): {report['success_rate']:.0%} escaped, "
        f"{_steps_words(report, report['episodes'])}",
        f"rocking u = sign(v), for reference: from the bottom {bottom(rocking)}; from the same starts {rocking['success_rate']:.0%} "
        f"escaped, {_steps_words(rocking)}",
        *minimum_time_lines(report.get("minimum_time")),
    ]


def _steps_words(part: dict, episodes: list[dict] | None = None) -> str:
    """The steps over the starts; where a start did not get out its steps are only its cap (the
    report's mean and median count it so), and a mean or median it enters is written "> x"."""
    stuck = part["success_rate"] < 1.0
    words = f"mean {format_censored((part['mean_steps'], stuck), 1)} steps"
    if episodes is not None:
        steps = [e["steps"] if e["escaped"] else part["max_steps"] for e in episodes]
        median = censored_median(steps, [not e["escaped"] for e in episodes])
        words += f", median {format_censored(median)}"
    return words + (" (a start that did not get out enters at its step cap: a lower bound)" if stuck else "")


def minimum_time_lines(part: dict | None) -> list[str]:
    """The policy against the per-start minimum times, if the env has them."""
    if part is None:
        return []
    return [f"against the minimum time ({part['how']}) from the bottom and {part['starts'] - 1} starts evenly in "
            f"[{START_RANGE[0]}, {START_RANGE[1]}]: {part['escaped']} of {part['starts']} escaped; decisions over the minimum "
            f"{part['bottom_ratio']:.2f} from the bottom, {part['mean_ratio']:.2f} on average"]


def run(args: argparse.Namespace) -> int:
    from selfrescue_mj.cli.outputs import check_json
    from selfrescue_mj.core.files import write_text_atomic
    from selfrescue_mj.training.evaluation import check_starts, evaluate_open_loop, evaluate_run
    from selfrescue_mj.training.export import evaluate_exported, is_exported_file
    from selfrescue_mj.training.policies import is_policy_file

    check_starts(args.starts)
    if args.sensors and args.sensing != "onboard":
        raise ValueError("--sensors sets the onboard sensors' errors: give --sensing onboard too")
    sensors = args.sensors if args.sensing == "onboard" else None
    to_stdout = args.json is not None and str(args.json) == "-"
    json_path = check_json(args, sources=(args.run_dir,))
    exported = is_exported_file(args.run_dir)  # before is_policy_file, which takes any .json
    open_loop = not exported and is_policy_file(args.run_dir)
    if open_loop and sensors is not None:
        raise ValueError("an open-loop policy reads no state: --sensing onboard is for a run or an exported table")
    if exported:
        report = evaluate_exported(args.run_dir, starts=args.starts, seed=args.seed, sensors=sensors)
    else:
        report = evaluate_open_loop(args.run_dir) if open_loop else evaluate_run(args.run_dir, starts=args.starts, seed=args.seed, sensors=sensors)
    text = json.dumps(report, indent=2) + "\n"
    if to_stdout:  # --json -: the report alone, for a pipe
        print(text, end="")
        return 0
    if json_path is not None:
        write_text_atomic(json_path, text)
    if open_loop:
        outcome = f"escapes in {report['steps']} decisions ({report['seconds']:.2f} s)" if report["escaped"] else "does not escape"
        print(f"{args.run_dir}: {report['env_id']}, from (x, v) = {tuple(report['start'])}: {outcome}; {report['note']}")
        return 0
    for line in summary(report):
        print(line)
    return 0
