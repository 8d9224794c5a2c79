"""``selfrescue-mj reproduce``: run (or resume) every experiment of docs/RESULTS.md, keep what the page needs in docs/data, and write the page and its figures from that data alone."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from selfrescue_mj.core.files import write_text_atomic
from selfrescue_mj.core.terrain import decision_period
from selfrescue_mj.envs import PAPER_ENV_ID, SHORT_NAMES
from selfrescue_mj.experiments.paper import (
    actions_curve,
    cached_minimum_time,
    claim_spec,
    credit_spec,
    fig3_spec,
    fig4_geq_spec,
    fig4_spec,
    greedy_curve,
    matched_spec,
    rocking_actions,
    run_section,
    single_life_spec,
)
from selfrescue_mj.experiments.sweeps.engine import RUNS_DIR, read_trials
from selfrescue_mj.reports.capability import write_capability_from_data
from selfrescue_mj.reports.data import load_data, study, write_study
from selfrescue_mj.reports.learners_data import learners_studies
from selfrescue_mj.reports.near_optimal import readme_lines, write_near_optimal
from selfrescue_mj.reports.results import readme_block, write_results

COMMAND = "selfrescue-mj reproduce"
CREDIT_DESCRIPTION = "equation (4), both readings, at gamma 0 and 0.5"
"""The credit-assignment studies' description in their data files (one on each env)."""


def _command(quick: bool) -> str:
    return COMMAND + (" --quick" if quick else "")


def _minimum(out: Path, env: str, quick: bool) -> dict[str, Any]:
    """The fastest escape from the bottom found and rocking's, as data."""
    env_id = SHORT_NAMES[env]
    actions, how = cached_minimum_time(out / f"min_time_{env}.json", env_id, quick)
    rock = rocking_actions(env_id)
    scale = decision_period() if env == "rover" else 1.0
    curves = {"fastest escape found": actions_curve(env_id, actions, scale), "rocking u = sign(v)": actions_curve(env_id, rock, scale)}
    return {"steps": len(actions), "how": how, "rocking": len(rock), "dt": decision_period() if env == "rover" else None,
            "curves": {label: {k: np.asarray(v).tolist() for k, v in c.items()} for label, c in curves.items()}}


def _min_time_check(out: Path, env: str, quick: bool) -> dict[str, Any]:
    """The cross-entropy check of the reference times (experiments.min_time_check), searched once and kept in ``out``."""
    import json

    from selfrescue_mj.experiments import min_time_check

    path = out / f"min_time_check_{env}{'_quick' if quick else ''}.json"
    if path.is_file():
        return json.loads(path.read_text())
    if quick:
        budget = min_time_check.QUICK if env == "paper" else min_time_check.QUICK_ROVER
        starts = min_time_check.STARTS[:2] if env == "paper" else min_time_check.STARTS[:1]
    else:
        budget = min_time_check.Budget() if env == "paper" else min_time_check.ROVER
        starts = min_time_check.STARTS
    found = {"rows": min_time_check.check(SHORT_NAMES[env], budget, starts=starts), "budget": budget.__dict__}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(found, indent=1) + "\n")
    return found


def _fig3_extra(folder: Path, rows: list[dict[str, Any]], env: str) -> dict[str, Any]:
    """Fig. 3's drawing data: each reward's seed-0 greedy path and every seed's steps per trial."""
    scale = decision_period() if env == "rover" else 1.0
    trials = read_trials(folder)
    curves, learning = {}, {}
    for reward in sorted({r["reward"] for r in rows}):
        mine = sorted((r for r in rows if r["reward"] == reward), key=lambda r: r["seed"])
        curve, steps, escaped = greedy_curve(folder / RUNS_DIR / mine[0]["task"], scale)
        curves[reward] = {"seed": mine[0]["seed"], "steps": steps, "escaped": escaped, **{k: np.asarray(v).tolist() for k, v in curve.items()}}
        learning[reward] = [trials[r["task"]]["steps"] for r in mine if r["task"] in trials]
    return {"curves": curves, "learning": learning}


def _grid(spec) -> list[dict[str, list]]:
    return [{name: list(values) for name, values in options.items()} for options in spec.grid]


PAPER_ONLY = ("claim", "credit", "matched")
"""The studies of the paper's model alone (the rover's claim is its Fig. 3); credit is on both."""
PER_ENV = ("minimum", "min_time_check", "fig3", "single_life", "credit", "fig4", "learners")
"""The studies made on each env, in the order they run."""


def study_names(envs: tuple[str, ...] = tuple(SHORT_NAMES)) -> list[str]:
    """Every study's data file name (``docs/data/<name>.json``) on ``envs``, in the order they run."""
    names = [f"{stem}_paper" for stem in PAPER_ONLY if "paper" in envs]
    names += [f"{stem}_{env}" for env in envs for stem in PER_ENV if f"{stem}_{env}" not in names]
    return names


def run_studies(out: Path, backend, *, quick: bool, progress: bool, envs: tuple[str, ...], rover_fig4: bool,
                learners: bool, log: Callable[[str], None], deep: bool | None = None, continuous: bool = True,
                only: frozenset[str] | None = None) -> dict[str, dict[str, Any]]:
    """Run (or resume) every study into ``out``; each one's data, by the name of its file in docs/data.
    ``continuous`` puts SAC, TD3 and PPO on the throttle in the learners' comparison (never with
    ``quick``: a hundred of their gradient steps cost more than the rest of a quick run's learners).
    ``only``, a set of ``study_names()``, runs those and no other (the skip flags then do not apply)."""
    command = _command(quick)
    data: dict[str, dict[str, Any]] = {}

    def want(name: str) -> bool:
        return only is None or name in only

    def section(name: str, spec, what: str):
        log(what)
        return run_section(spec, out / name, backend, progress, command).rows

    if "paper" in envs and want("claim_paper"):
        claim = claim_spec(quick)
        data["claim_paper"] = study(section("claim_paper", claim, "the paper's claim, both readings (paper model)"), command=command,
                                    description=f"the claim: every reward, {claim.seeds} seeds, {claim.base['episodes']} trials")
    if "paper" in envs and want("credit_paper"):
        data["credit_paper"] = study(section("credit_paper", credit_spec(PAPER_ENV_ID, quick), "credit assignment: gamma 0 and 0.5 (paper)"),
                                     command=command, description=CREDIT_DESCRIPTION)
    if "paper" in envs and want("matched_paper"):
        # Its folder is named for both readings: "matched_paper" holds the sweep of the strict one alone.
        data["matched_paper"] = study(section("matched_paper_both", matched_spec(quick), "the matched budget"), command=command,
                                      description="equation (4), both readings, with the near_optimal preset's budget and selection, "
                                                  "beside the preset")
    for env in envs:
        env_id = SHORT_NAMES[env]
        if want(f"minimum_{env}"):
            log(f"minimum time from the bottom ({env})")
            minimum = _minimum(out, env, quick)
            data[f"minimum_{env}"] = {**study([], command=command, description="the fastest escape found, and rocking's"),
                                      "extra": minimum}
            data[f"minimum_{env}"]["provenance"]["envs"] = [env_id]
        if want(f"min_time_check_{env}"):
            log(f"a second search for the fastest escapes ({env})")
            found = _min_time_check(out, env, quick)
            data[f"min_time_check_{env}"] = study(found["rows"], command=command, columns=tuple(found["rows"][0]), envs=[env_id],
                                                  extra={"budget": found["budget"]},
                                                  description="cross-entropy over switching times, against the reference times")
        if want(f"fig3_{env}"):
            rows = section(f"fig3_{env}", fig3_spec(env_id, quick), f"Fig. 3 runs ({env})")
            data[f"fig3_{env}"] = study(rows, command=command, extra=_fig3_extra(out / f"fig3_{env}", rows, env),
                                        description="Fig. 3 and the learning curves")
        if want(f"single_life_{env}"):
            data[f"single_life_{env}"] = study(section(f"single_life_{env}", single_life_spec(env_id, quick), f"single lives ({env})"),
                                               command=command, description="single life: one unbroken attempt")
        if env == "rover" and want("credit_rover"):
            data["credit_rover"] = study(section("credit_rover", credit_spec(env_id, quick), "credit assignment: gamma 0 and 0.5 (rover)"),
                                         command=command, description=CREDIT_DESCRIPTION)
        if want(f"fig4_{env}") and (only is not None or env != "rover" or rover_fig4):
            spec = fig4_spec(env, quick)
            rows = section(f"fig4_{env}", spec, f"Fig. 4 runs ({env})")
            grid = _grid(spec)
            geq = fig4_geq_spec(env, quick)
            rows += section(f"fig4_{env}_geq", geq, f"Fig. 4's heuristic cells, read as >= 0 ({env})")
            grid += _grid(geq)
            data[f"fig4_{env}"] = study(rows, command=command,
                                        extra={"grid": grid, "budget": spec.base["episodes"]}, description="Fig. 4")
    compared = tuple(env for env in envs if want(f"learners_{env}") and (only is not None or learners))
    if compared:
        data.update(learners_studies(out, backend, quick=quick, progress=progress, envs=compared, command=command, log=log, deep=deep,
                                     continuous=continuous and not quick))
    return data


def reproduce(out: Path, docs: Path, backend, *, quick: bool = False, progress: bool = True, rover: bool = True,
              rover_fig4: bool = True, learners: bool = True, deep: bool | None = None, continuous: bool = True,
              only: frozenset[str] | None = None, log: Callable[[str], None] = print) -> Path:
    """Run (or resume) every experiment into ``out``, keep their data in ``docs/data`` and write
    ``docs/RESULTS.md`` and its figures from that data (``reproduce_from_data``); the page's path.
    ``rover`` False leaves the rover out (its data files, if any, stay as they were); ``deep``
    False leaves DQN and PPO out of the learners (None: in where their extra is installed), and
    ``continuous`` False SAC, TD3 and PPO on the throttle. ``only`` (names of ``study_names()``)
    runs those studies alone, whatever the other flags say, and leaves every other data file as it is."""
    envs = tuple(env for env in SHORT_NAMES if env == "paper" or rover or only is not None)
    data = run_studies(out, backend, quick=quick, progress=progress, envs=envs, rover_fig4=rover_fig4, learners=learners, log=log,
                       deep=deep, continuous=continuous, only=only)
    for name, values in data.items():
        write_study(docs, name, values)
    log(f"wrote {len(data)} data files in {docs / 'data'}")
    written = reproduce_from_data(docs)
    log(f"wrote {len(written)} files from the data")
    return Path(docs) / "RESULTS.md"


def reproduce_from_data(docs: Path) -> list[Path]:
    """Every page and figure, from docs/data alone (no training): the same data, the same bytes."""

    data = load_data(docs)
    written = write_results(Path(docs), data) + write_near_optimal(Path(docs), data) + write_capability_from_data(Path(docs), data)
    readme = write_readme_results(Path(docs).resolve().parent / "README.md", data)
    return written + ([readme] if readme is not None else [])


README_MARKERS = ("<!-- results:begin -->", "<!-- results:end -->")
"""The lines of README.md between which its results table is written from docs/data."""


def write_readme_results(readme: Path, data: dict[str, dict[str, Any]]) -> Path | None:
    """README.md's results block (``results.readme_block``) rewritten between ``README_MARKERS``,
    the rest of the file untouched; None where there is no such README or no data for it."""
    lines = readme_block(data)
    lines += readme_lines(data) if lines else []
    if not lines or not readme.is_file():
        return None
    text = readme.read_text()
    begin, end = README_MARKERS
    if begin not in text or end not in text:
        return None
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    write_text_atomic(readme, head + begin + "\n" + "\n".join(lines) + "\n" + end + tail)
    return readme
