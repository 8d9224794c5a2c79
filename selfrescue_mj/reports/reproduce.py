"""``selfrescue-mj reproduce``: run (or resume) every experiment of docs/RESULTS.md, draw its figures and write the page."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from selfrescue_mj.core.terrain import decision_period
from selfrescue_mj.envs import SHORT_NAMES
from selfrescue_mj.experiments.paper import (
    actions_curve,
    cached_minimum_time,
    claim_spec,
    env_words,
    fig3_spec,
    fig4_panels,
    fig4_spec,
    greedy_curve,
    machine,
    rocking_actions,
    run_section,
    single_life_spec,
)
from selfrescue_mj.experiments.sweeps.engine import RUNS_DIR, read_trials
from selfrescue_mj.viz import figures


def reproduce(out: Path, docs: Path, backend, *, quick: bool = False, progress: bool = True,
              rover_fig4: bool = True, learners: bool = True, log: Callable[[str], None] = print) -> Path:
    """Run (or resume) every experiment into ``out``, draw the figures into ``docs/figures`` and
    write ``docs/RESULTS.md``; its path."""
    t_start = time.perf_counter()
    figdir = docs / "figures"
    flag = " --quick" if quick else ""
    data: dict[str, Any] = {"quick": quick, "sections": {}}

    log("the paper's claim (paper model)")
    claim = run_section(claim_spec(quick), out / "claim_paper", backend, progress, f"selfrescue-mj reproduce{flag}")
    data["claim"] = claim

    minimum = {}
    for env, env_id in SHORT_NAMES.items():
        log(f"minimum time from the bottom ({env})")
        t0 = time.perf_counter()
        actions, how = cached_minimum_time(out / f"min_time_{env}.json", env_id, quick)
        rock = rocking_actions(env_id)
        minimum[env] = {"actions": actions, "steps": len(actions), "how": how, "rocking": len(rock), "seconds": time.perf_counter() - t0,
                        "rocking_actions": rock}

    fig3, fig4_rows, single = {}, {}, {}
    for env, env_id in SHORT_NAMES.items():
        log(f"Fig. 3 runs ({env})")
        fig3[env] = run_section(fig3_spec(env_id, quick), out / f"fig3_{env}", backend, progress, f"selfrescue-mj reproduce{flag}")
        log(f"single-life runs ({env})")
        single[env] = run_section(single_life_spec(env_id, quick), out / f"single_life_{env}", backend, progress, f"selfrescue-mj reproduce{flag}")
        if env == "rover" and not rover_fig4:
            continue
        log(f"Fig. 4 runs ({env})")
        spec = fig4_spec(env, quick)
        fig4_rows[env] = (spec, run_section(spec, out / f"fig4_{env}", backend, progress, f"selfrescue-mj sweep --spec fig4_{env}"))

    log("figures")
    drawn = {}
    for env, env_id in SHORT_NAMES.items():
        scale = decision_period() if env == "rover" else 1.0
        unit = "s" if env == "rover" else "steps"
        section = fig3[env]
        folder = out / f"fig3_{env}"
        curves, greedy = {}, {}
        for reward in ("standard", "heuristic"):
            mine = sorted((r for r in section.rows if r["reward"] == reward), key=lambda r: r["seed"])
            curve, steps, escaped = greedy_curve(folder / RUNS_DIR / mine[0]["task"], scale)
            curves[f"{reward} (seed {mine[0]['seed']}, {'escapes in ' + str(steps) if escaped else 'no escape in ' + str(steps)})"] = curve
            greedy[reward] = [r["bottom_steps"] for r in mine if r["bottom_escaped"]]
        curves["minimum time"] = actions_curve(env_id, minimum[env]["actions"], scale)
        curves["rocking u = sign(v)"] = actions_curve(env_id, minimum[env]["rocking_actions"], scale)
        episodes = section.rows[0]["episodes"]
        drawn[f"fig3_{env}"] = figures.save(figures.trajectories(curves, f"Fig. 3 on the {env_words(env)}: the greedy policy after {episodes} "
                                                                  "trials, from the bottom at rest", unit), figdir, f"fig3_{env}")
        trials = read_trials(folder)
        learning = {}
        for reward in ("standard", "heuristic"):
            tasks = [r["task"] for r in section.rows if r["reward"] == reward]
            learning[reward] = np.array([trials[t]["steps"] for t in tasks if t in trials], dtype=float)
        drawn[f"learning_{env}"] = figures.save(figures.learning_curves(learning, f"Learning curves on the {env_words(env)}",
                                                                         section.rows[0]["max_steps"]), figdir, f"learning_{env}")
        fig3[env].extra = {"greedy": greedy, "learning": {r: np.median(v, axis=0).tolist() for r, v in learning.items()}}
        life = {reward: np.array([r["steps"] if r["first_escape"] else r["max_steps"] for r in single[env].rows if r["reward"] == reward])
                for reward in ("standard", "heuristic")}
        references = {"minimum time": minimum[env]["steps"]}
        for reward in ("heuristic", "standard"):
            if greedy[reward]:
                references[f"{reward}: learned policy after {episodes} trials (median)"] = float(np.median(greedy[reward]))
        drawn[f"single_life_{env}"] = figures.save(
            figures.single_life(life, references, f"Single life on the {env_words(env)}: learning from scratch in one unbroken attempt",
                                "decisions", single[env].rows[0]["max_steps"]), figdir, f"single_life_{env}")
        single[env].extra = {"decisions": {k: v.tolist() for k, v in life.items()}, "dt": decision_period() if env == "rover" else None}
        if env in fig4_rows:
            spec, section4 = fig4_rows[env]
            drawn[f"fig4_{env}"] = figures.save(figures.fig4(fig4_panels(spec, section4.rows), spec.base["episodes"],
                                                             f"Fig. 4 on the {env_words(env)}"), figdir, f"fig4_{env}")
    compared = {}
    if learners:
        from selfrescue_mj.core.errors import SetupError
        from selfrescue_mj.experiments import comparison as field

        try:
            from selfrescue_mj.learners.deep import check_installed

            check_installed()
            deep = True
        except SetupError as err:
            log(f"the deep learners are left out: {err}")
            deep = False
        for env in SHORT_NAMES:
            log(f"the field's learners ({env})")
            compared[env] = field.compare(env, out / f"learners_{env}", backend, quick=quick, deep=deep, progress=progress,
                                          figures_dir=figdir, minimum_time=minimum[env]["steps"], full_observation=env == "rover")
            drawn[f"learners_{env}"] = compared[env].pop("figure")
    total = time.perf_counter() - t_start
    from selfrescue_mj.reports.results import write_results

    path = write_results(docs, claim=claim, minimum=minimum, fig3=fig3, fig4=fig4_rows, single=single, drawn=drawn,
                         quick=quick, seconds=total, machine=machine(), learners=compared)
    log(f"wrote {path} and {sum(len(p) for p in drawn.values())} figure files in {figdir} ({total:.0f} s)")
    return path


