"""Replay a trained run's greedy policy (or its saved episodes) to a Rerun .rrd; --serve hosts the web viewer on 127.0.0.1."""

from __future__ import annotations

import argparse
from pathlib import Path

from selfrescue_mj.core.errors import SetupError
from selfrescue_mj.core.terrain import START_RANGE

SUMMARY = "replay a run to Rerun (.rrd, the web viewer on 127.0.0.1, or the native viewer)"


def prepare(argv: list[str]) -> None:
    """Before the command line is parsed (its parser imports MuJoCo): with --video, the OpenGL
    platform that renders its frames (without it, replay renders nothing and needs none)."""
    if "--video" in argv:
        from selfrescue_mj.cli.animate import prefer_headless_gl

        prefer_headless_gl()


def add_arguments(p: argparse.ArgumentParser) -> None:
    from selfrescue_mj.viz.rerun_log.names import EPISODES_DIR

    p.add_argument("run_dir", type=Path, help="a folder written by train, or an open-loop policy file (.json, from min-time)")
    p.add_argument("--starts", type=int, default=0,
                   help=f"replay from N starts drawn in [{START_RANGE[0]}, {START_RANGE[1]}] at rest (0: one, from the bottom)")
    p.add_argument("--seed", type=int, default=0, help="seeds the starts and tie-breaking")
    p.add_argument("--from-npz", type=Path, nargs="*", default=None, metavar="NPZ",
                   help=f"replay saved episodes exactly, from their qpos (files or folders; none: RUN_DIR/{EPISODES_DIR})")
    p.add_argument("--save", type=Path, default=None, metavar="PATH", help="the .rrd to write (default: RUN_DIR/replay.rrd, or replay.1.rrd, ... if it exists)")
    p.add_argument("--force", action="store_true", help="let --save overwrite an existing file")
    p.add_argument("--serve", action="store_true", help="serve Rerun's web viewer on 127.0.0.1 until Ctrl-C")
    p.add_argument("--web-port", type=int, default=9090, help="web viewer port with --serve; 0 picks a free one")
    p.add_argument("--grpc-port", type=int, default=9876, help="data port with --serve; 0 picks a free one")
    p.add_argument("--spawn", action="store_true", help="open the native viewer (needs a display)")
    p.add_argument("--video", action="store_true",
                   help="also log the side camera's rendered frames (JPEG, one a step) on the same timelines as the 3D view; "
                        "the rover only, needs Pillow and OpenGL (MUJOCO_GL=egl, set where there is no display)")


def run(args: argparse.Namespace) -> int:
    if args.starts < 0:
        raise ValueError(f"--starts must be at least 1, got {args.starts}")
    if args.from_npz is not None and args.starts:
        raise ValueError("--starts and --from-npz exclude each other")
    for name in ("web_port", "grpc_port"):
        if not 0 <= getattr(args, name) <= 65535:
            raise ValueError(f"--{name.replace('_', '-')} must be a port number in [0, 65535] (0: a free one), got {getattr(args, name)}")
    if args.video:  # before MuJoCo is imported: its OpenGL platform is chosen then
        from selfrescue_mj.cli.animate import load_animation

        load_animation()
    # Rerun is imported here, after the arguments are known good.
    from selfrescue_mj.viz.replay import REPLAY_FILE, check_output, fresh_path, plan_replay, record_replay, summary
    from selfrescue_mj.viz.rerun_log.server import NO_DISPLAY, ViewerServer, has_display, spawn_native_viewer, wait_until_interrupted

    if args.spawn and not has_display():
        raise SetupError(NO_DISPLAY)
    from selfrescue_mj.training import run_folder as runs
    from selfrescue_mj.training.policies import is_policy_file
    from selfrescue_mj.viz.replay import plan_policy_replay

    if is_policy_file(args.run_dir):
        if args.starts or args.from_npz is not None:
            raise ValueError("an open-loop policy replays from its own start: drop --starts and --from-npz")
        default = fresh_path(args.run_dir.parent, f"{args.run_dir.stem}.rrd")
    else:
        runs.load_config(args.run_dir)  # a folder that holds no run is named before anything else
        default = fresh_path(args.run_dir, REPLAY_FILE)
    if args.save is not None:
        from selfrescue_mj.cli.outputs import refuse_own_file

        refuse_own_file(args.save, "--save", sources=[args.run_dir])  # even with --force
    save = check_output(args.save if args.save is not None else default, force=args.force)
    if is_policy_file(args.run_dir):
        replay = plan_policy_replay(args.run_dir)
    else:
        replay = plan_replay(args.run_dir, starts=args.starts, seed=args.seed, npz=args.from_npz)
    server = ViewerServer(args.web_port, args.grpc_port) if args.serve else None
    try:
        record_replay(replay, save, *([server.sink()] if server else []), force=args.force, video=args.video)
        for line in summary(replay):
            print(line)
        print(f"wrote {save}")
        if args.spawn:
            spawn_native_viewer(save)
        if server is not None:
            print(f"serving the replay at {server.viewer_url} (server pid {server.pid}; Ctrl-C to stop)", flush=True)
            wait_until_interrupted(server)
    finally:
        if server is not None:
            server.stop()
    return 0
