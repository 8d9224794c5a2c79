"""Replay a trained run's greedy policy (or its saved episodes) to a Rerun .rrd; --serve hosts the web viewer on 127.0.0.1."""

from __future__ import annotations

from pathlib import Path

from selfrescue_mj.cli import Parser, run_main


def parse_args(argv=None):
    p = Parser(prog="replay.py", description=__doc__)
    p.add_argument("run_dir", type=Path, help="a folder written by train.py")
    p.add_argument("--starts", type=int, default=0, help="replay from N starts drawn in [-0.6, -0.4] at rest (default: one, from the bottom)")
    p.add_argument("--seed", type=int, default=0, help="seeds the starts and tie-breaking (default %(default)s)")
    p.add_argument("--from-npz", type=Path, nargs="*", default=None, metavar="NPZ",
                   help="replay saved episodes exactly, from their qpos (files or folders; none: RUN_DIR/episodes)")
    p.add_argument("--save", type=Path, default=None, metavar="PATH", help="the .rrd to write (default RUN_DIR/replay.rrd)")
    p.add_argument("--serve", action="store_true", help="serve Rerun's web viewer on 127.0.0.1 until Ctrl-C")
    p.add_argument("--web-port", type=int, default=9090, help="web viewer port with --serve; 0 picks a free one (default %(default)s)")
    p.add_argument("--grpc-port", type=int, default=9876, help="data port with --serve; 0 picks a free one (default %(default)s)")
    p.add_argument("--spawn", action="store_true", help="open the native viewer (needs a display)")
    return p.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    if args.starts < 0:
        raise ValueError(f"--starts must be at least 1, got {args.starts}")
    if args.from_npz is not None and args.starts:
        raise ValueError("--starts and --from-npz exclude each other")
    # Rerun is imported here, after the arguments are known good.
    from selfrescue_mj.replay import NO_DISPLAY, REPLAY_FILE, ViewerServer, has_display, plan_replay, record_replay, spawn_native_viewer, summary, wait_until_interrupted

    if args.spawn and not has_display():
        raise ValueError(NO_DISPLAY)
    replay = plan_replay(args.run_dir, starts=args.starts, seed=args.seed, npz=args.from_npz)
    save = args.save or args.run_dir / REPLAY_FILE
    server = ViewerServer(args.web_port, args.grpc_port) if args.serve else None
    try:
        record_replay(replay, save, *([server.sink()] if server else []))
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


if __name__ == "__main__":
    run_main(main, "replay.py")
