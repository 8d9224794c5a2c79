"""How close the learned escapes come to minimum time: the paper's learner, energy_progress and the near_optimal preset over held-out seeds.

Per env (the paper's model, 40 seeds from 100; the rover, 10 seeds from 100): the trial of the
first escape, the greedy escape from the bottom over minimum time, success from 100 starts, and
the mean over the reference starts of each start's escape over its minimum time
(selfrescue_mj/training/minimum_times.json). The runs go through the sweep engine into --out, so a second
run resumes and, once done, only prints and draws.
"""

from __future__ import annotations

import argparse

from selfrescue_mj.cli.options import add_experiment_arguments, check_docs_page, experiment_backend, experiment_out

SUMMARY = "the learned escapes against minimum time over held-out seeds (issue 13's figure of merit)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--env", choices=("paper", "rover", "all"), default="all", help="which env")
    p.add_argument("--final", action="store_true",
                   help="the final look: the frozen methods and the paper's learner on fresh seeds (1000 on), once; needs --docs, "
                        "where it is recorded, and refuses a second look")
    add_experiment_arguments(p, quick="two seeds of a few short trials per method: a smoke test", out="where the sweeps go (default: logs/near_optimal)",
                             docs="also write DIR/NEAR_OPTIMAL.md and its figure in DIR/figures (with --env all, or --final)", backend=False)


def run(args: argparse.Namespace) -> int:
    from selfrescue_mj.envs import SHORT_NAMES
    from selfrescue_mj.experiments import near_optimal

    envs = tuple(SHORT_NAMES) if args.env == "all" else (args.env,)
    if args.final:
        _check_first_look(args, envs)
    check_docs_page(args, "NEAR_OPTIMAL.md", whole=args.env == "all" or args.final, needs="both envs' page: use it with --env all")
    out = experiment_out(args, "near_optimal")
    results = {}
    with experiment_backend(args) as backend:
        for env in envs:  # each env's table as soon as it is done
            result = results[env] = near_optimal.figure_of_merit(env, out, backend, quick=args.quick, progress=not args.quiet,
                                                                 final=args.final)
            print(f"\n## {result['env_id']}\n")
            for line in near_optimal.table(result):
                print(line)
            for name in near_optimal.GRADED:
                print(f"\n{name}:", *near_optimal.verdicts(result, name), sep="\n  ")
    if args.docs is not None:
        from selfrescue_mj.reports.near_optimal import write_from_results

        for path in write_from_results(args.docs, results, quick=args.quick):
            print(f"wrote {path}")
    return 0


def _check_first_look(args: argparse.Namespace, envs: tuple[str, ...]) -> None:
    """A final look is recorded in DOCS/data and made once: refused without --docs, or where one is recorded."""
    from selfrescue_mj.reports.data import DATA_DIR
    from selfrescue_mj.reports.near_optimal import data_name

    if args.docs is None:
        raise ValueError("--final records its one look in DIR/data: give --docs DIR")
    for env in envs:
        path = args.docs / DATA_DIR / f"{data_name(env, final=True)}.json"
        if path.exists():
            raise ValueError(f"{path} holds the final look on {env} already: a second look at its seeds is no longer held out")
