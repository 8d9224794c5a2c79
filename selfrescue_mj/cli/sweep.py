"""Run a sweep, a grid of training runs times seeds, into a folder whose results.csv gains a row per finished run, and print its table.

A sweep is a packaged or written spec (--spec fig4_paper, --spec my.toml) or the training options
given here with one or more values each (--reward standard heuristic --bins 10 20 --epsilon 0.1
0.3). Re-running the same command resumes: finished runs are skipped, and with all done it only
prints the table. On a Ray cluster: --backend ray --address auto (the package installed on
every node).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from selfrescue_mj.cli.options import add_config_arguments, add_experiment_arguments, add_json_argument, experiment_backend, given_options

SUMMARY = "a grid of training runs times seeds (the paper's Fig. 4: --spec fig4_paper), resumable, on local cores or Ray"


def add_engine_arguments(p: argparse.ArgumentParser, command: str) -> None:
    """The flags every command over the sweep engine takes: where, on what, how many seeds."""
    p.add_argument("--seeds", type=int, default=None, help="seeds per grid point (default: the spec's, else 20)")
    p.add_argument("--first-seed", type=int, default=None, help="seeds run from this one, e.g. 100 for seeds held out from tuning (default: the spec's, else 0)")
    add_experiment_arguments(p, out=f"the sweep's folder; the same command again resumes it (default: logs/{command}/<name of the runs>, printed first)")
    add_json_argument(p, "also write the summary here")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--spec", default=None, help="a packaged spec's name (fig4_paper, fig4_rover) or a .toml/.json file")
    add_config_arguments(p, many=True, skip=("seed",))
    p.add_argument("--starts", type=int, default=None, help="evaluate each run's greedy policy from the bottom and this many starts (default: the spec's, else none)")
    p.add_argument("--stop-at-first-escape", action="store_true", help="end each run at its first escape (what Fig. 4 needs)")
    p.add_argument("--keep-trials", action="store_true", help="keep every trial of every run in trials.jsonl (learning curves)")
    p.add_argument("--save-runs", action="store_true", help="keep each run's folder under runs/ (to evaluate or replay it)")
    p.add_argument("--rows", default=None, metavar="OPTION", help="the table's rows (default: the spec's view, e.g. bins)")
    p.add_argument("--columns", default=None, metavar="OPTION", help="the table's columns (default: the last swept option)")
    add_engine_arguments(p, "sweep")


def spec_from_args(args: argparse.Namespace):
    """The sweep the flags describe: a spec, with --seeds/--first-seed over its own."""
    from selfrescue_mj.experiments.sweeps.spec import SweepSpec, load_spec, with_seeds

    grid = given_options(args)
    env_kwargs = grid.pop("env_kwargs", {})
    grid.update(env_kwargs)
    if args.spec is not None:
        if grid or args.starts is not None or args.stop_at_first_escape or args.keep_trials or args.save_runs:
            raise ValueError("--spec gives the whole sweep: only --seeds and --first-seed may change it")
        return with_seeds(load_spec(args.spec), args.seeds, args.first_seed)
    if "bins" in grid:
        grid["bins"] = [int(n) for n in grid["bins"]]
    spec = SweepSpec(grid=(grid,), seeds=20 if args.seeds is None else args.seeds, first_seed=args.first_seed or 0,
                     starts=args.starts or 0, stop_at_first_escape=args.stop_at_first_escape, keep_trials=args.keep_trials,
                     save_runs=args.save_runs, view={k: v for k, v in (("rows", args.rows), ("columns", args.columns)) if v})
    return spec


def out_dir(spec, args: argparse.Namespace, command: str) -> Path:
    """--out, or by default a folder that the runs name, so the same command finds its runs again
    and another command gets a folder of its own."""
    if args.out is not None:
        return args.out
    name = spec.digest() if getattr(args, "spec", None) is None else f"{Path(args.spec).stem}-{spec.digest()}"
    return Path("logs") / command / name


def execute(spec, args: argparse.Namespace) -> list[dict]:
    """Run ``spec`` into --out on --backend and return the typed rows of every run."""
    from selfrescue_mj.experiments.sweeps.engine import run_sweep
    from selfrescue_mj.experiments.sweeps.tables import typed

    with experiment_backend(args) as backend:
        def announce(total: int, pending: int) -> None:
            merged = spec.count() - total
            print(f"{args.out}: {total} runs" + (f" ({merged} shared by two grids, run once)" if merged else "")
                  + (f", {total - pending} done before" if pending < total else "")
                  + (f"; {pending} to run on {args.backend} with {backend.jobs} workers" if pending else ""), flush=True)

        return typed(run_sweep(spec, args.out, backend, progress=not args.quiet, announce=announce))


def run(args: argparse.Namespace) -> int:
    from selfrescue_mj.cli.outputs import check_json
    from selfrescue_mj.core.files import write_text_atomic
    from selfrescue_mj.experiments.sweeps.tables import cell_summaries, sweep_tables

    spec = spec_from_args(args)
    args.out = out_dir(spec, args, "sweep")
    json_path = check_json(args, sweeps=(args.out,))  # now, not after the runs
    rows = execute(spec, args)
    for line in sweep_tables(spec, rows, args.rows, args.columns):
        print(line)
    if json_path is not None:
        write_text_atomic(json_path, json.dumps({"spec": spec.to_json(), "cells": cell_summaries(spec, rows)}, indent=2) + "\n")
    return 0
