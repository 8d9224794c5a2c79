"""docs/CAPABILITY.md as text: every map's tables and figure, its escape windows against the physics, and what the numbers say, computed from the rows."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from selfrescue_mj.core.files import write_text_atomic
from selfrescue_mj.experiments import capability
from selfrescue_mj.experiments.sweeps.tables import SUMMARY_SEED
from selfrescue_mj.reports.data import load_data, rows_of, study, write_study

SUCCESS = 0.99
"""The success from the starts that counts as "gets out" in the findings."""
LEARNED = ("nominal", "randomized", "scratch")


def _cells(grid: capability.CapabilityMap) -> list[tuple[float, float]]:
    (_, rows), (_, columns) = grid.rows, grid.columns
    return [(a, b) for a in rows for b in columns]


def _works(summary: dict[str, Any] | None, cap: int) -> bool:
    """Every seed escaped from the bottom and the mean success from the starts is at least SUCCESS."""
    return summary is not None and summary["bottom"] <= cap and summary["bottom_escaped"] == summary["runs"] and summary["success"] >= SUCCESS


def _mean_ci(values: np.ndarray, rng: np.random.Generator) -> str:
    if values.size == 0:
        return "-"
    means = rng.choice(values, size=(10_000, values.size), replace=True).mean(axis=1)
    return f"{values.mean():+.2f} [{np.quantile(means, 0.025):+.2f}, {np.quantile(means, 0.975):+.2f}]"


def findings(result: dict[str, Any], summaries: dict) -> list[str]:
    """What the map shows, each sentence counted from the rows."""
    grid, cap = result["map"], result["max_steps"]
    cells = _cells(grid)
    rng = np.random.default_rng(SUMMARY_SEED)
    works = {policy: [cell for cell in cells if _works(summaries.get((policy, *cell)), cap)] for policy in capability.POLICIES}
    lines = [f"- Of {len(cells)} cells, each gets out (every seed from the bottom, at least {SUCCESS:.0%} from the starts) in: "
             + "; ".join(f"{policy} {len(works[policy])}" for policy in capability.POLICIES) + "."]
    rocking = works["rocking"]
    for policy in LEARNED:
        both = [c for c in rocking if c in works[policy]]
        faster = [c for c in both if summaries[(policy, *c)]["bottom"] < summaries[("rocking", *c)]["bottom"]]
        lost = [c for c in rocking if c not in works[policy]]
        beyond = [c for c in works[policy] if c not in rocking]
        ratios = [summaries[(policy, *c)]["bottom"] / summaries[("rocking", *c)]["bottom"] for c in both]
        text = (f"- **{policy}**: where rocking gets out ({len(rocking)} cells) it does too in {len(both)}, faster from the bottom in "
                f"{len(faster)}")
        if ratios:
            text += f" (its decisions over rocking's: median {np.median(ratios):.2f}, from {min(ratios):.2f} to {max(ratios):.2f})"
        text += f"; it fails in {len(lost)} of rocking's cells"
        if lost:
            text += " (" + ", ".join(f"{grid.rows[0]} {a:g} / {grid.columns[0]} {b:g}" for a, b in lost) + ")"
        text += f", and gets out in {len(beyond)} where rocking does not."
        lines.append(text)
    per_seed = _seed_differences(result, cells)
    both = [c for c in works["nominal"] if c in works["randomized"]]
    speed = np.array([summaries[("randomized", *c)]["bottom"] / summaries[("nominal", *c)]["bottom"] for c in both])
    if per_seed.size:
        text = (f"- **randomized against nominal**, success from the starts: seed by seed, the mean over the {len(cells)} cells of "
                f"randomized's less nominal's, then the mean over the {per_seed.size} training seeds [95% bootstrap interval over those "
                f"seeds, which every cell shares]: {_mean_ci(per_seed, rng)}" + (" (so few seeds make the interval crude)" if per_seed.size < 5 else ""))
        if speed.size:
            text += (f"; where both get out ({len(both)} cells), randomized's decisions from the bottom over nominal's, mean less 1: "
                     f"{speed.mean() - 1:+.2f} (not resampled: the cells share the seeds)")
        lines.append(text + ".")
    nominal_cell = _nominal_cell(grid)
    if nominal_cell in cells:
        speeds = {policy: summaries.get((policy, *nominal_cell)) for policy in ("rocking", "nominal", "randomized")}
        if all(speeds.values()):
            lines.append("- In the nominal cell, decisions from the bottom (median over seeds [95% interval]): "
                         + "; ".join(f"{p} {s['bottom']:g} [{s['bottom_ci'][0]:g}, {s['bottom_ci'][1]:g}]" for p, s in speeds.items())
                         + ".")
    firsts = [summaries[("scratch", *c)]["first_escape"] for c in cells if ("scratch", *c) in summaries]
    escaped = [f for f in firsts if f <= result["trials"]]
    if firsts:
        lines.append(f"- **scratch**: the learner trained in the cell first escaped in {len(escaped)} of {len(firsts)} cells within "
                     f"{result['trials']} trials" + (f", after a median of {np.median(escaped):g} trials (at most {max(escaped):g})" if escaped else "")
                     + ".")
    return lines


def _seed_differences(result: dict[str, Any], cells: list[tuple[float, float]]) -> np.ndarray:
    """Per training seed, the mean over ``cells`` of the randomised learner's success from the
    starts less the nominal learner's (seed k of each): one number a seed, the unit resampled."""
    by = {(r["policy"], r["seed"], r["row"], r["column"]): r["success_rate"] for r in result["rows"]}
    seeds = sorted({r["seed"] for r in result["rows"] if r["policy"] == "nominal"})
    out = []
    for seed in seeds:
        pairs = [(by[("randomized", seed, *c)], by[("nominal", seed, *c)]) for c in cells
                 if ("randomized", seed, *c) in by and ("nominal", seed, *c) in by]
        if pairs:
            out.append(float(np.mean([a - b for a, b in pairs])))
    return np.array(out)


def bound_check(results: dict[str, dict[str, Any]]) -> str:
    """Whether rocking bounds the learned policies on the maps' data: the cells where a learned
    policy gets out and rocking does not, counted (the sentence says what the data show)."""
    beyond = []
    for name, result in results.items():
        summaries = capability.cell_summaries(result, np.random.default_rng(SUMMARY_SEED))
        cap = result["max_steps"]
        for cell in _cells(result["map"]):
            if _works(summaries.get(("rocking", *cell)), cap):
                continue
            for policy in LEARNED:
                if _works(summaries.get((policy, *cell)), cap):
                    (r, _), (c, _) = result["map"].rows, result["map"].columns
                    beyond.append(f"{policy} in {name} at {r} {cell[0]:g} / {c} {cell[1]:g}")
    argument = ("Pushing along the motion delivers, at each instant, the most power |F v| the motor can; the argument is pointwise, "
                "not a proof for trajectories that differ, so the maps check it.")
    if not beyond:
        return argument + " On these data no learned policy gets out in a cell where rocking does not."
    return (argument + f" It does not hold on these data: a learned policy gets out where rocking does not in {len(beyond)} cell(s) "
            "(" + "; ".join(beyond) + "), so rocking is not a bound on the learned policies here.")


def _nominal_cell(grid: capability.CapabilityMap) -> tuple[float, float]:
    """The map's cell of the env's own defaults (the nominal pit, or the paper's constants)."""
    from selfrescue_mj.training.config import env_class

    options = env_class(grid.env_id).OPTIONS
    return options[grid.rows[0]][1], options[grid.columns[0]][1]


def window_lines(result: dict[str, Any]) -> list[str]:
    """The rules' escape windows beside the work-energy threshold of driving straight out."""
    grid = result["map"]
    (r, _), (c, _) = grid.rows, grid.columns
    other = c if grid.boundary_axis == r else r
    low, high = capability.BRACKETS[grid.boundary_axis]
    windows = result["windows"]
    if not windows:
        return []

    def text(w: dict[str, Any] | None) -> str:
        if w is None:
            return "-"
        if not w["found"]:
            return f"never in [{low:g}, {high:g}]"
        start = f"< {low:g}" if w["low"] is None else f"{w['low']:.4g}"
        end = f"> {high:g}" if w["high"] is None else f"{w['high']:.4g}"
        return f"{start} to {end}" + (" (and again above)" if w["more"] else "")

    lines = [f"| {other} | full throttle gets out for {grid.boundary_axis} | straight out by work and energy | "
             f"rocking gets out for {grid.boundary_axis} |", "|---|---|---|---|"]
    for value in sorted({w["other"] for w in windows}):
        found = {w["rule"]: w for w in windows if w["other"] == value}
        analytic = float(capability.analytic_straight_out(grid, np.array([value]))[0])
        lines.append(f"| {value:g} | {text(found.get('full_throttle'))} | {analytic:.4g} | {text(found.get('rocking'))} |")
    return lines


def write_capability(docs: Path, results: dict[str, dict[str, Any]], transfers: dict[str, dict[str, Any]] | None, drawn: set[str],
                     *, quick: bool, machine: str, seconds: float) -> Path:
    """docs/CAPABILITY.md from the maps' results (``capability.capability``) and the transfer's."""
    command = "selfrescue-mj capability --docs docs" + (" --quick" if quick else "")
    made = (f"Made by `{command}` on {time.strftime('%Y-%m-%d')}, on {machine}; this invocation took {seconds / 60:.1f} minutes "
            "(every result is kept as it comes, so a second run only redraws).")
    docs.mkdir(parents=True, exist_ok=True)
    path = docs / "CAPABILITY.md"
    write_text_atomic(path, page_text(results, transfers, drawn, made))
    return path


def page_text(results: dict[str, dict[str, Any]], transfers: dict[str, dict[str, Any]] | None, drawn: set[str], made: str) -> str:
    """CAPABILITY.md's text: ``made`` says what made the numbers."""
    lines = ["# Where self-rescue works", "",
             made + " The learners are the paper's Q-learner with the "
             f"heuristic reward on its defaults, {next(iter(results.values()))['trials']} trials each; every policy is evaluated from the "
             f"bottom at rest and from {next(iter(results.values()))['starts']} starts in [-0.6, -0.4] at rest (the same starts in every "
             "cell). Policies: *full_throttle* drives straight out; *rocking* pushes along the motion, u = sign(v); *nominal* is "
             "trained in the nominal pit; *randomized* is trained with `randomize` over the map's ranges; *scratch* is trained in the cell "
             "itself. A cell reads success from the starts (mean over seeds) / median decisions from the bottom (never: some seed did "
             "not get out within the step cap) / for scratch, the median trial of the first escape.", "",
             bound_check(results), "",
             "An escape window's edge is where one trajectory, from rest at the bottom, stops getting out; escaping is not monotone "
             "along an axis, and an edge found by bisection is a knife edge, not a probability (perturbed copies per cell are for the "
             "re-run).", ""]
    for name, result in results.items():
        grid = result["map"]
        summaries = capability.cell_summaries(result, np.random.default_rng(SUMMARY_SEED))
        lines += [f"## {grid.title}", "", f"`selfrescue-mj capability --map {name}` ({len(_cells(grid))} cells; "
                  f"seeds: {result['seeds']} of the nominal and randomised learners, {result['scratch_seeds']} in each cell; "
                  f"the learners' training and the scratch learners' evaluation took {result['learner_cpu_seconds'] / 60:.0f} "
                  "CPU-minutes, as the sweep engine counts them, the other evaluations and the windows not counted).", ""]
        figure = f"capability_{name}"
        if figure in drawn:
            lines += [f"![{grid.title}](figures/{figure}.png) ([SVG](figures/{figure}.svg))", ""]
        lines += findings(result, summaries)
        lines += ["", f"Escape windows from the bottom at rest, along {grid.boundary_axis} ({capability.SCAN_POINTS} values scanned, "
                  "each edge bisected; the work-and-energy threshold assumes the tyres grip):", "", *window_lines(result)]
        lines += capability.table(result, summaries)
        lines.append("")
    if transfers:
        lines += ["## The nominal pit's policies elsewhere", "",
                  "`selfrescue-mj capability --map transfer`: the first map's nominal and randomised learners, and rocking, at other pit "
                  "sizes S (trained at S = 4) and with Gaussian sensor noise on the (x, v) they see, in cells of the 20 x 20 grid.", ""]
        if "capability_transfer" in drawn:
            lines += ["![transfer](figures/capability_transfer.png) ([SVG](figures/capability_transfer.svg))", ""]
        for result in transfers.values():
            summaries = capability.cell_summaries(result, np.random.default_rng(SUMMARY_SEED))
            lines += [f"### {result['map'].title}", *capability.table(result, summaries, capability.TRANSFER_POLICIES), ""]
    return "\n".join(lines) + "\n"


# --- through docs/data ---------------------------------------------------------------------------
ROW_COLUMNS = (*capability.EVALUATION_COLUMNS, "first_escape")
RESULT_KEYS = ("trials", "starts", "max_steps", "seeds", "scratch_seeds", "learner_cpu_seconds")
"""What a map keeps in its data beside its rows and windows."""


def data_of(results: dict[str, dict[str, Any]], transfers: dict[str, dict[str, Any]] | None, *, quick: bool) -> dict[str, dict[str, Any]]:
    """Each map (and transfer) as a study of docs/data: its rows, windows and sizes."""
    command = "selfrescue-mj capability --docs docs" + (" --quick" if quick else "")
    out = {}
    for name, result in {**results, **(transfers or {})}.items():
        extra = {key: result.get(key, 0) for key in RESULT_KEYS}
        out[f"capability_{name}"] = study(result["rows"], command=command, columns=ROW_COLUMNS, envs=[result["map"].env_id],
                                          description=f"capability: {result['map'].title}",
                                          extra={**extra, "windows": result["windows"], "quick": quick, "transfer": name in (transfers or {})})
    return out


def results_from_data(data: dict[str, dict[str, Any]]) -> tuple[dict[str, dict[str, Any]], dict[str, dict[str, Any]]]:
    """The maps' and the transfers' results as ``capability.capability`` returns them, from the data."""
    results, transfers = {}, {}
    for name in capability.GRIDS:
        store = data.get(f"capability_{name}")
        if store is None:
            continue
        extra = store["extra"]
        grid = capability.TRANSFERS[name] if extra["transfer"] else capability.map_of(name, extra["quick"])
        result = {"map": grid, "rows": rows_of(store), "windows": extra["windows"], "provenance": store["provenance"],
                  **{key: extra[key] for key in RESULT_KEYS}}
        (transfers if extra["transfer"] else results)[name] = result
    return results, transfers


def write_capability_from_data(docs: Path, data: dict[str, dict[str, Any]]) -> list[Path]:
    """CAPABILITY.md and its figures from docs/data; the paths written (none without capability data)."""
    results, transfers = results_from_data(data)
    if not results:
        return []
    figdir = Path(docs) / "figures"
    paths: list[Path] = []
    for name, result in results.items():
        paths += capability.draw(result, capability.cell_summaries(result, np.random.default_rng(SUMMARY_SEED)), figdir)
    if transfers:
        paths += capability.draw_transfer(transfers, figdir)
    made = ("Computed by `reproduce_from_data` from docs/data: " + "; ".join(
        f"[capability_{name}.json](data/capability_{name}.json) (`{r['provenance']['command']}`, code {r['provenance']['code']}, "
        f"{r['provenance']['date']})" for name, r in {**results, **transfers}.items()) + ".")
    absent = [name for name in capability.MAPS if name not in results]
    if absent:
        made += " Maps with no data in docs/data at this commit, so not on this page: " + ", ".join(absent) + "."
    drawn = {f"capability_{name}" for name in results} | ({"capability_transfer"} if transfers else set())
    path = Path(docs) / "CAPABILITY.md"
    write_text_atomic(path, page_text(results, transfers or None, drawn, made))
    return [path, *paths]


def write_from_results(docs: Path, results: dict[str, dict[str, Any]], transfers: dict[str, dict[str, Any]] | None, *,
                       quick: bool) -> list[Path]:
    """Keep the maps in docs/data, then write the page and figures from the data (the CLI's --docs)."""
    for name, values in data_of(results, transfers, quick=quick).items():
        write_study(docs, name, values)
    return write_capability_from_data(docs, load_data(docs))
