"""The rover's mission on its own sensors: it drives toward a goal beyond the pit under a cruise controller, falls in, notices from its IMU and encoders that it is stuck (no progress under throttle, as Nav2's progress checker, or its pitch oscillating in place), rescues itself with a learned policy (or rocking) acting on its onboard estimate, and drives on.

    selfrescue-mj mission logs/run                     # the run's greedy table as the rescue
    selfrescue-mj mission policy.json --rrd m.rrd      # an exported table; a Rerun recording
    selfrescue-mj mission --depth-scale 0.3            # rocking; a pit it can climb: no alarm
    selfrescue-mj mission --page                       # docs/CONTROLLER.md and docs/data/controller.json, computed

Prints the mission's time, when the detector fired and on which test, the time from the first
stall to detection, and the alarms raised before any stall (false alarms).
"""

from __future__ import annotations

import argparse
from pathlib import Path

SUMMARY = "drive toward a goal beyond the pit, detect being stuck from the onboard sensors, self-rescue, drive on"


def prepare(argv: list[str]) -> None:
    """Before the command line is parsed (its parser imports MuJoCo): with --video, the OpenGL
    platform that renders its frames."""
    if "--video" in argv:
        from selfrescue_mj.cli.animate import prefer_headless_gl

        prefer_headless_gl()


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("policy", type=Path, nargs="?", default=None,
                   help="the rescue: a run folder (q_learning) or an exported JSON table (default: rocking, u = sign of the estimated v)")
    p.add_argument("--sensors", default="", help="onboard sensor options, name=value,... (envs/sensing.py SensorOptions: "
                   "pitch_std, pitch_bias, gyro_std, gyro_bias, accel_std, accel_bias, counts_per_rev, latency)")
    p.add_argument("--seed", type=int, default=0, help="seeds the sensors' noise")
    p.add_argument("--depth-scale", type=float, default=None, help="PitEscape: the pit's depth over the paper's (0.3: a slope it can climb)")
    p.add_argument("--thrust-to-weight", type=float, default=None, help="PitEscape: the motor's full force over the weight")
    p.add_argument("--rrd", type=Path, default=None, help="write a Rerun recording of the mission here")
    p.add_argument("--video", type=Path, default=None, help="film the mission from the side of the pit: .gif, .webp, or .mp4/.webm with ffmpeg")
    p.add_argument("--force", action="store_true", help="let --rrd and --video overwrite an existing file")
    p.add_argument("--page", action="store_true", help="instead of one mission: compute every figure of docs/CONTROLLER.md "
                   "(trains the paper preset's seeds into --work, a few minutes) and write it with docs/data/controller.json")
    p.add_argument("--from-data", action="store_true", help="with --page: rewrite the page from docs/data/controller.json, computing nothing")
    p.add_argument("--work", type=Path, default=Path("logs/controller"), help="with --page: where the trained runs go (reused when there)")
    p.add_argument("--docs", type=Path, default=Path("docs"), help="with --page: the docs folder")


def run(args: argparse.Namespace) -> int:
    from selfrescue_mj.envs.pit_escape import PitEscapeEnv
    from selfrescue_mj.envs.sensing import SensorOptions
    from selfrescue_mj.experiments.stuck import mission_lines, record_mission, rescue_policy, run_mission
    from selfrescue_mj.training.export import check_out

    if args.seed < 0:
        raise ValueError("--seed must be at least 0")
    if args.page:
        from selfrescue_mj.experiments.stuck import controller_data, read_controller_data, write_controller_page

        data = read_controller_data(args.docs) if args.from_data else controller_data(args.work)
        for path in write_controller_page(data, args.docs):
            print(f"wrote {path}")
        return 0
    sensors = SensorOptions.parse(args.sensors)
    from selfrescue_mj.cli.outputs import refuse_own_file

    for flag, path in (("--rrd", args.rrd), ("--video", args.video)):
        if path is not None:
            refuse_own_file(path, flag, sources=[args.policy] if args.policy is not None else [])  # even with --force
            check_out(path, force=args.force)
    if args.video is not None:
        from selfrescue_mj.cli.animate import load_animation

        check_output_format = load_animation().check_output_format
        check_output_format(args.video)
    rescue = rescue_policy(args.policy) if args.policy is not None else None
    physics = {k: v for k, v in (("depth_scale", args.depth_scale), ("thrust_to_weight", args.thrust_to_weight)) if v is not None}
    env = PitEscapeEnv(**physics)
    try:
        log = run_mission(env, rescue, sensing=sensors, seed=args.seed, record_qpos=args.rrd is not None or args.video is not None)
        if args.rrd is not None:
            record_mission(log, env, args.rrd)
        if args.video is not None:
            from selfrescue_mj.cli.animate import DEFAULT_FPS, DEFAULT_SIZE
            from selfrescue_mj.experiments.stuck import film_mission

            print(film_mission(log, env, args.video, size=DEFAULT_SIZE, fps=DEFAULT_FPS, force=args.force).line())
    finally:
        env.close()
    for line in mission_lines(log.outcome):
        print(line)
    if args.rrd is not None:
        print(f"recording: {args.rrd}")
    return 0 if log.outcome["reached"] else 1
