"""docs/CAPABILITY.md as text: every map's tables and figure, its escape windows against the physics, and what the numbers say, computed from the rows."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from selfrescue_mj.core.files import write_text_atomic
from selfrescue_mj.experiments import capability
from selfrescue_mj.experiments.sweeps.tables import SUMMARY_SEED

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
    differences = np.array([summaries[("randomized", *c)]["success"] - summaries[("nominal", *c)]["success"]
                            for c in cells if ("randomized", *c) in summaries and ("nominal", *c) in summaries])
    both = [c for c in works["nominal"] if c in works["randomized"]]
    speed = np.array([summaries[("randomized", *c)]["bottom"] / summaries[("nominal", *c)]["bottom"] for c in both])
    lines.append(f"- **randomized against nominal**, success from the starts, mean over the {differences.size} cells of the paired "
                 f"difference [95% bootstrap interval over cells]: {_mean_ci(differences, rng)}; where both get out ({len(both)} "
                 f"cells), randomized's decisions from the bottom over nominal's, mean less 1: "
                 f"{_mean_ci(speed - 1.0, rng) if speed.size else '-'}.")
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
    lines = ["# Where self-rescue works", "",
             f"Made by `{command}` on {time.strftime('%Y-%m-%d')}, on {machine}; this invocation took {seconds / 60:.1f} minutes "
             "(every result is kept as it comes, so a second run only redraws). The learners are the paper's Q-learner with the "
             f"heuristic reward on its defaults, {next(iter(results.values()))['trials']} trials each; every policy is evaluated from the "
             f"bottom at rest and from {next(iter(results.values()))['starts']} starts in [-0.6, -0.4] at rest (the same starts in every "
             "cell). Policies: *full_throttle* drives straight out; *rocking* pushes along the motion, u = sign(v); *nominal* is "
             "trained in the nominal pit; *randomized* is trained with `randomize` over the map's ranges; *scratch* is trained in the cell "
             "itself. A cell reads success from the starts (mean over seeds) / median decisions from the bottom (never: some seed did "
             "not get out within the step cap) / for scratch, the median trial of the first escape.", "",
             "Rocking bounds every policy of the three throttles: at each instant its power |F v| is the most the motor can deliver, "
             "so where it cannot pump the energy to get out the learned policies cannot either, except by luck of a trajectory the "
             "pointwise argument does not cover; the maps check it against the learners.", ""]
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
    docs.mkdir(parents=True, exist_ok=True)
    path = docs / "CAPABILITY.md"
    write_text_atomic(path, "\n".join(lines) + "\n")
    return path
