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
    add_experiment_arguments(p, quick="two seeds of a few short trials per method: a smoke test", out="where the sweeps go (default: logs/near_optimal)",
                             docs="also write DIR/NEAR_OPTIMAL.md and its figure in DIR/figures (with --env all)", backend=False)


def run(args: argparse.Namespace) -> int:
    from selfrescue_mj.envs import SHORT_NAMES
    from selfrescue_mj.experiments import near_optimal

    check_docs_page(args, "NEAR_OPTIMAL.md", whole=args.env == "all", needs="both envs' page: use it with --env all")
    out = experiment_out(args, "near_optimal")
    results = {}
    with experiment_backend(args) as backend:
        for env in SHORT_NAMES if args.env == "all" else (args.env,):  # each env's table as soon as it is done
            result = results[env] = near_optimal.figure_of_merit(env, out, backend, quick=args.quick, progress=not args.quiet)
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
