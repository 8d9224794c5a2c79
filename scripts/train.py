"""Train the paper's Q-learner headless: the rover in the MuJoCo pit by default, or the paper's car."""

from __future__ import annotations

from pathlib import Path

from selfrescue_mj.cli import Parser, run_main
from selfrescue_mj.training import ENV_IDS, TrainConfig, check_new_run_dir, resume_config, train

DEFAULTS = TrainConfig()


def parse_args(argv=None):
    p = Parser(prog="train.py", description=__doc__)
    p.add_argument("--env", default=DEFAULTS.env_id, help=f"one of {', '.join(ENV_IDS)} (default %(default)s)")
    p.add_argument("--reward", default=DEFAULTS.reward, help="standard or heuristic (default %(default)s)")
    p.add_argument("--bins", type=int, nargs="+", default=list(DEFAULTS.bins), help="n, or nx nv (default 20)")
    p.add_argument("--episodes", type=int, default=None, help=f"trials (default {DEFAULTS.episodes})")
    p.add_argument("--alpha", type=float, default=DEFAULTS.alpha, help="learning rate (default %(default)s)")
    p.add_argument("--gamma", type=float, default=DEFAULTS.gamma, help="discount (default %(default)s)")
    p.add_argument("--epsilon", type=float, default=DEFAULTS.epsilon, help="exploration (default %(default)s)")
    p.add_argument("--q-init", type=float, default=DEFAULTS.q_init, help="initial Q (default %(default)s)")
    p.add_argument("--seed", type=int, default=DEFAULTS.seed)
    p.add_argument("--max-steps", type=int, default=DEFAULTS.max_steps, help="decisions per trial (default %(default)s)")
    p.add_argument("--checkpoint-every", type=int, default=DEFAULTS.checkpoint_every, help="episodes (default %(default)s)")
    p.add_argument("--scale", type=float, default=None, help="PitEscape-v0: metres per paper unit (default 4)")
    p.add_argument("--out", type=Path, default=None, help="run folder (default logs/<run-name>/)")
    p.add_argument("--resume", type=Path, default=None, metavar="RUN_DIR", help="continue a stopped run")
    p.add_argument("--rerun", nargs="?", const="", default=None, metavar="PATH", help="log episodes to Rerun (default RUN_DIR/train.rrd)")
    p.add_argument("--rerun-every", type=int, default=10, help="log every k-th episode (default %(default)s)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    return p.parse_args(argv)


def rerun_path(asked: str, out: Path) -> Path:
    """Where --rerun writes: the path given, never over an existing file, or by default
    RUN_DIR/train.rrd, then train.1.rrd, train.2.rrd... for each resumption."""
    if asked:
        path = Path(asked)
        if path.exists():
            raise ValueError(f"{path} exists; choose another --rerun path")
        return path
    path, n = out / "train.rrd", 0
    while path.exists():
        n += 1
        path = out / f"train.{n}.rrd"
    return path


def main(argv=None) -> int:
    args = parse_args(argv)
    if len(args.bins) not in (1, 2):
        raise ValueError(f"--bins takes one or two numbers, got {len(args.bins)}")
    if args.resume is not None:
        if args.out is not None:
            raise ValueError("--resume names the run folder itself; drop --out")
        config, out = resume_config(args.resume, args.episodes), args.resume
    else:
        config = TrainConfig(
            env_id=args.env,
            reward=args.reward,
            bins=tuple(args.bins * 2 if len(args.bins) == 1 else args.bins),
            episodes=DEFAULTS.episodes if args.episodes is None else args.episodes,
            alpha=args.alpha,
            gamma=args.gamma,
            epsilon=args.epsilon,
            q_init=args.q_init,
            seed=args.seed,
            max_steps=args.max_steps,
            checkpoint_every=args.checkpoint_every,
            env_kwargs={} if args.scale is None else {"scale": args.scale},
        )
        out = args.out or Path("logs") / config.run_name()
        check_new_run_dir(out)  # before the Rerun logger makes files in it
    observer = None
    if args.rerun is not None:
        from selfrescue_mj.rerun_log import TrainingLogger  # Rerun is imported only when asked for

        if args.rerun_every < 1:
            raise ValueError(f"--rerun-every must be at least 1, got {args.rerun_every}")
        observer = TrainingLogger(rerun_path(args.rerun, out), config, every=args.rerun_every, episodes_dir=out / "episodes")
    result = train(config, out, resume=args.resume is not None, progress=not args.quiet, observer=observer)
    escaped = sum(row["escaped"] for row in result.rows)
    state = "interrupted" if result.interrupted else "done"
    print(
        f"{state}: {result.episodes_done} episodes, {escaped} escaped, first escape at trial {result.first_escape}; "
        f"run folder {result.out_dir}"
    )
    return 130 if result.interrupted else 0


if __name__ == "__main__":
    run_main(main, "train.py")
