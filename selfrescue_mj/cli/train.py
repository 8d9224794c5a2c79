"""Train the paper's Q-learner headless: the rover in the MuJoCo pit by default, or the paper's car.

A run folder holds config.json, metrics.csv and q_table.npz, checkpointed every
--checkpoint-every trials. --resume RUN_DIR continues a stopped or killed run to the same table,
to the last bit, as a run never stopped; with --episodes N it extends the run to N trials.
"""

from __future__ import annotations

import argparse
import shlex
from dataclasses import replace
from pathlib import Path

from selfrescue_mj.cli.options import (
    add_config_arguments,
    add_preset_argument,
    config_from_args,
    config_from_options,
    given_options,
    refuse_typed,
)

SUMMARY = "train the Q-learner (the rover by default), with checkpoints and resume"
RERUN_EVERY = 10
"""Default k of --rerun-every."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_preset_argument(p)
    add_config_arguments(p)
    p.add_argument("--out", type=Path, default=None, help="run folder (default: logs/<env>__<reward>__<seed>__<time>/)")
    p.add_argument("--resume", type=Path, default=None, metavar="RUN_DIR", help="continue a stopped run (with --episodes N: to N trials)")
    p.add_argument("--rerun", nargs="?", const="", default=None, metavar="PATH",
                   help="log episodes to Rerun (default path: RUN_DIR/train.rrd, then train.1.rrd, ... on each resume)")
    p.add_argument("--rerun-every", type=int, default=RERUN_EVERY, metavar="K", help="with --rerun: log the first, every k-th, the first escape and the last episode")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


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


def _resumed(args: argparse.Namespace):
    from selfrescue_mj.training import run_folder as runs

    if args.out is not None:
        raise ValueError("--resume names the run folder itself; drop --out")
    if args.preset is not None:
        raise ValueError("--resume continues the run with its own settings; drop --preset")
    config = runs.load_config(args.resume)
    from selfrescue_mj.training.config import DEEP_LEARNERS

    if config.learner in DEEP_LEARNERS:  # before anything else is said about it
        raise ValueError(f"{args.resume}: a {config.learner} run cannot be resumed (its replay buffer and optimiser are not saved); start it anew")
    given = given_options(args)
    refuse_typed(config.learner, given)
    episodes = given.pop("episodes", config.episodes)
    asked = config_from_options({**_as_flags(config), **given})
    conflicts = config.differences(replace(asked, episodes=config.episodes))
    if conflicts:
        raise ValueError(f"{args.resume} was started with other settings; --resume continues it as it was ({'; '.join(conflicts)})")
    done = len(runs.read_metrics(args.resume))
    if episodes < done:
        raise ValueError(f"{args.resume} has {done} episodes done; {episodes} would shorten it (ask for more than {done})")
    return replace(config, episodes=episodes), args.resume


def _as_flags(config) -> dict:
    """A config's options as ``given_options`` would read them back."""
    values = {key: value for key, value in config.to_json().items() if key != "env_kwargs"}
    values.update(config.env_kwargs)
    values["bins"] = list(config.bins)
    return values


def run(args: argparse.Namespace) -> int:
    from selfrescue_mj.training import run_folder as runs
    from selfrescue_mj.training.config import DEEP_LEARNERS
    from selfrescue_mj.training.run import train

    if args.rerun_every < 1:
        raise ValueError(f"--rerun-every must be at least 1, got {args.rerun_every}")
    if args.resume is not None:
        config, out = _resumed(args)
    else:
        config = config_from_args(args)
        out = args.out or Path("logs") / config.run_name()
        runs.check_new_run_dir(out)  # before anything is made in it: a new or empty folder (run_folder refuses the rest)
        if config.learner in DEEP_LEARNERS:
            from selfrescue_mj.cli.extras import need

            need("baselines", f"the {config.learner} learner")  # one line naming the extra, before the folder gains a lock file
    with runs.RunLock(out) as lock:  # before the Rerun logger makes files in it
        if args.resume is not None:
            done = len(runs.read_metrics(out))
            if done == config.episodes and (out / runs.TABLE_FILE).is_file():
                print(f"{out} already has its {done} episodes; nothing to do (--episodes N goes on to N)")
                return 0
        observer = None
        if args.rerun is not None:
            from selfrescue_mj.viz.rerun_log.logger import TrainingLogger  # Rerun is imported only when asked for

            observer = TrainingLogger(rerun_path(args.rerun, out), config, every=args.rerun_every, episodes_dir=out / "episodes")
        result = train(config, out, resume=args.resume is not None, progress=not args.quiet, observer=observer, lock=lock)
    escaped = sum(row["escaped"] for row in result.rows)
    state = "interrupted" if result.interrupted else "done"
    print(f"{state}: {result.episodes_done} episodes, {escaped} escaped, first escape at trial {result.first_escape}; "
          f"run folder {result.out_dir}")
    path = shlex.quote(str(out))  # the lines are for pasting into a shell, whatever the folder's name holds
    print(f"next: selfrescue-mj evaluate {path}    # the greedy policy from the bottom and 100 starts\n"
          f"      selfrescue-mj replay {path} --serve    # watch it in Rerun's web viewer")
    if config.learner not in DEEP_LEARNERS:  # a deep learner's run cannot resume
        print(f"      selfrescue-mj train --resume {path} --episodes {max(result.episodes_done, config.episodes) + config.episodes}"
              f"    # {'finish' if result.interrupted else 'go on with'} the run")
    return 130 if result.interrupted else 0
