"""The fastest escape from a start, found by search and checked by replaying it: equation (1) by breadth-first search, the rover by bang-bang switching times.

The sequence is saved as an open-loop policy (JSON) that evaluate and replay take in place of a
run folder. On the paper's model from the bottom: 103 steps; on the rover: 104 decisions, pushing
left first (about 15 s of search). ``--reference`` searches the evaluations' per-start reference
(the bottom and 20 starts) and writes it into selfrescue_mj/training/minimum_times.json, which ``evaluate``
holds every policy against.
"""

from __future__ import annotations

import argparse
import shlex
from pathlib import Path

from selfrescue_mj.core.terrain import X_BOTTOM
from selfrescue_mj.envs import ENV_IDS, PAPER_ENV_ID

SUMMARY = "the fastest escape from a start, by search, saved as a policy that evaluate and replay take"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--env", default=ENV_IDS[0], help=f"one of {', '.join(ENV_IDS)} (with --reference also all)")
    p.add_argument("--x0", type=float, default=X_BOTTOM, help="start x, paper units (default: the bottom, -pi/6)")
    p.add_argument("--v0", type=float, default=0.0, help="start v, paper units per step")
    p.add_argument("--scale", type=float, default=None, help="PitEscape: S, metres per paper unit (default: the env's)")
    p.add_argument("--out", type=Path, default=None, help="the policy file to write (default: logs/min_time/<env>_x<x0>_v<v0>.json)")
    p.add_argument("--force", action="store_true", help="let --out overwrite an existing file")
    p.add_argument("--reference", action="store_true",
                   help="search every start of the evaluations' per-start reference (the bottom and 20 evenly in [-0.6, -0.4]) "
                        "on --env (or every nominal env with --env all) and write selfrescue_mj/training/minimum_times.json")


def search(env_id: str, start: tuple[float, float], env_kwargs: dict):
    """The fastest escape the search for ``env_id`` finds: (actions, how it was found)."""
    import selfrescue_mj  # noqa: F401  (registers the envs)
    from selfrescue_mj.training.config import TrainConfig
    from selfrescue_mj.training.optimal import fastest_bang_bang, minimum_time_escape

    if env_id == PAPER_ENV_ID:
        sequence = minimum_time_escape(*start)
        return [u + 1 for u in sequence], "breadth-first search over equation (1), one real state kept per cell of a 2000 x 2000 grid"
    env = TrainConfig(env_id=env_id, env_kwargs=env_kwargs).make_env()
    try:
        control, steps = fastest_bang_bang(env, start)
    finally:
        env.close()
    first = "right" if control.first == 2 else "left"
    return control.actions(steps), f"bang-bang switching-time search: push {first} first, reverse at decisions {list(control.switches)}"


def write_reference(env: str) -> None:
    """Search the per-start reference of ``env`` (or of both nominal envs) and merge it into the file."""
    import json

    from selfrescue_mj.core.files import write_text_atomic
    from selfrescue_mj.envs import ROVER_ENV_ID
    from selfrescue_mj.training.optimal import REFERENCE_FILE, reference_search

    env_ids = (ROVER_ENV_ID, PAPER_ENV_ID) if env == "all" else (env,)
    for env_id in env_ids:
        if env_id not in ENV_IDS:
            raise ValueError(f"unknown env {env_id!r}; choose one of: {', '.join(ENV_IDS)} or all")
    data = json.loads(REFERENCE_FILE.read_text()) if REFERENCE_FILE.is_file() else {}
    for env_id in env_ids:
        entry = data[env_id] = reference_search(env_id)
        print(f"{env_id}: {entry['how']}; from the bottom {entry['decisions'][0]}, from the 20 starts "
              f"{min(entry['decisions'][1:])} to {max(entry['decisions'][1:])} decisions")
        write_text_atomic(REFERENCE_FILE, json.dumps(data, indent=1, sort_keys=True) + "\n")
    print(f"wrote {REFERENCE_FILE}")


def run(args: argparse.Namespace) -> int:
    if args.reference:
        write_reference(args.env)
        return 0
    from selfrescue_mj.cli.outputs import refuse_own_file
    from selfrescue_mj.training.evaluation import evaluate_open_loop
    from selfrescue_mj.training.policies import OpenLoopPolicy
    from selfrescue_mj.viz.replay import check_output

    if args.out is not None:
        refuse_own_file(args.out, "--out")
    env_kwargs = {} if args.scale is None else {"scale": args.scale}
    name = f"{args.env.split('/')[-1]}_x{args.x0:+.4f}_v{args.v0:+.4f}.json"
    out = check_output(args.out if args.out is not None else Path("logs") / "min_time" / name, force=args.force, flag="--out")
    OpenLoopPolicy(args.env, (args.x0, args.v0), (1,), env_kwargs)  # the env, its options and the start checked now
    actions, note = search(args.env, (args.x0, args.v0), env_kwargs)
    policy = OpenLoopPolicy(args.env, (args.x0, args.v0), tuple(actions), env_kwargs, note)
    policy.save(out)
    report = evaluate_open_loop(out)  # replayed through a fresh env: the saved sequence really escapes
    if not report["escaped"] or report["steps"] != len(actions):
        raise RuntimeError(f"the sequence found does not replay to an escape in {len(actions)} decisions: {report}")
    print(f"{args.env} from (x, v) = ({args.x0:g}, {args.v0:g}): escapes in {report['steps']} decisions "
          f"({report['seconds']:.3f} s simulated); {note}")
    path = shlex.quote(str(out))  # commands to paste into a shell
    print(f"wrote {out} (selfrescue-mj evaluate {path}; selfrescue-mj replay {path})")
    return 0
