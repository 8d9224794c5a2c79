"""The figures of docs/RESULTS.md, drawn with matplotlib (Agg, no display) in one style, axes in the paper's units, each saved as PNG and SVG."""

from __future__ import annotations

import os
import textwrap
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # files only, never a window: this runs headless
import matplotlib.pyplot as plt
import numpy as np

from selfrescue_mj.core.terrain import V_MAX, X_BOTTOM, X_GOAL, X_MIN

STYLE = {
    "figure.dpi": 110,
    "savefig.dpi": 110,
    "font.size": 9,
    "axes.titlesize": 9,
    "axes.labelsize": 9,
    "legend.fontsize": 8,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "axes.spines.top": False,
    "axes.spines.right": False,
}
"""One look for every figure: small type, light grid, no top or right frame."""
REWARD_COLORS = {"standard": "#1f77b4", "heuristic": "#d62728", "energy": "#9467bd", "energy_progress": "#2ca02c", "heuristic_geq": "#ff7f0e"}
REFERENCE_STYLES = {"fastest escape found": dict(color="black", linestyle="--", linewidth=1.0),
                    "rocking u = sign(v)": dict(color="0.45", linestyle=":", linewidth=1.2)}
"""The two references every trajectory figure draws: the fastest escape found, and pushing along the motion."""
FORMATS = ("png", "svg")


def reward_color(label: str) -> str | None:
    """The colour of the reward a label starts with; equation (4)'s ">= 0" reading (``heuristic_geq``, or a label that says ">= 0") its own."""
    if label.startswith("heuristic_geq") or '">= 0"' in label:
        return REWARD_COLORS["heuristic_geq"]
    return REWARD_COLORS.get(label.split()[0]) if label else None


def save(fig, folder: str | os.PathLike, name: str) -> list[Path]:
    """``fig`` as folder/name.png and .svg (closed afterwards); the paths written."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for fmt in FORMATS:
        path = folder / f"{name}.{fmt}"
        # A fixed salt for the SVG's element ids (and no date): an unchanged figure is an unchanged file.
        with plt.rc_context({"svg.hashsalt": "selfrescue_mj"}):
            fig.savefig(path, bbox_inches="tight", metadata={"Date": None} if fmt == "svg" else None)
        paths.append(path)
    plt.close(fig)
    return paths


def _style():
    return plt.rc_context(STYLE)


def trajectories(curves: dict[str, dict[str, np.ndarray]], title: str, time_unit: str) -> plt.Figure:
    """Fig. 3 (a, b): x(t), v(t) and the (x, v) phase path of each named trajectory.

    ``curves`` maps a label to {"t", "x", "v"} arrays (paper units; t in ``time_unit``); labels in
    REFERENCE_STYLES are drawn as references, the others in their reward's colour.
    """
    with _style():
        fig, axes = plt.subplots(1, 3, figsize=(11, 3.2))
        for label, c in curves.items():
            style = REFERENCE_STYLES.get(label, dict(color=reward_color(label), linewidth=1.5))
            axes[0].plot(c["t"], c["x"], label=label, **style)
            axes[1].plot(c["t"], c["v"], **style)
            axes[2].plot(c["x"], c["v"], **style)
        axes[0].axhline(X_GOAL, color="green", linewidth=0.8)
        axes[0].text(0, X_GOAL, " goal", va="bottom", fontsize=7, color="green")
        axes[0].axhline(X_BOTTOM, color="0.6", linewidth=0.6)
        axes[0].set(xlabel=f"time ({time_unit})", ylabel="x (paper units)", ylim=(X_MIN, X_GOAL + 0.05))
        axes[1].set(xlabel=f"time ({time_unit})", ylabel="v (paper units per step)", ylim=(-V_MAX, V_MAX))
        axes[2].set(xlabel="x", ylabel="v", xlim=(X_MIN, X_GOAL + 0.05), ylim=(-V_MAX, V_MAX), title="phase path")
        axes[2].axvline(X_GOAL, color="green", linewidth=0.8)
        fig.suptitle(title)
        fig.tight_layout()
        handles, names = axes[0].get_legend_handles_labels()  # under the panels: inside it would hide the paths
        fig.legend(handles, names, loc="upper center", bbox_to_anchor=(0.5, 0.0), ncol=3, fontsize=7, frameon=False)
    return fig


def learning_curves(curves: dict[str, np.ndarray], title: str, cap: int) -> plt.Figure:
    """Steps per trial against the trial, per reward: the median over seeds and the band from the
    25th to the 75th percentile. ``curves`` maps a reward to an array (seeds, trials)."""
    with _style():
        fig, ax = plt.subplots(figsize=(6, 3.2))
        for reward, steps in curves.items():
            trials = np.arange(1, steps.shape[1] + 1)
            low, median, high = np.percentile(steps, [25, 50, 75], axis=0)
            color = reward_color(reward)
            ax.plot(trials, median, color=color, label=f"{reward} (median of {steps.shape[0]} seeds)")
            ax.fill_between(trials, low, high, color=color, alpha=0.2, linewidth=0)
        ax.axhline(cap, color="0.6", linewidth=0.6)
        ax.set(xlabel="trial", ylabel="decisions in the trial", yscale="log", title=title)
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))  # outside: the bands fill the axes
        fig.tight_layout()
    return fig


METHOD_COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf")


def learning_by_steps(curves: dict[str, dict[str, np.ndarray]], title: str, cap: int) -> plt.Figure:
    """Steps per trial against the environment steps trained, per method: median over seeds and the
    25-75% band (``learners.learning_curves``), so learners with trials of any length share an axis."""
    with _style():
        fig, ax = plt.subplots(figsize=(7, 3.6))
        for i, (name, c) in enumerate(curves.items()):
            # Past the palette the colours come round again, dashed, then dotted: every method is drawn and told apart.
            color, style = METHOD_COLORS[i % len(METHOD_COLORS)], ("-", "--", ":")[i // len(METHOD_COLORS) % 3]
            ax.plot(c["env_steps"], c["median"], color=color, linestyle=style, label=name)
            ax.fill_between(c["env_steps"], c["low"], c["high"], color=color, alpha=0.15, linewidth=0)
        ax.axhline(cap, color="0.6", linewidth=0.6)
        ax.set(xlabel="environment steps trained", ylabel="decisions in the trial", xscale="log", yscale="log", title=title)
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))  # outside: the curves fill the axes
        fig.tight_layout()
    return fig


def throttles(panels: dict[str, list[np.ndarray]], bang_bang: np.ndarray, title: str, full: float) -> plt.Figure:
    """The continuous policies' throttle against bang-bang control: one panel per method, each
    run's greedy u from the bottom at rest against the decision (a thin line each), over the
    fastest escape found (dashed), with the full-throttle band |u| >= ``full`` shaded."""
    with _style():
        fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 3.0), squeeze=False, sharey=True)
        for ax, (name, runs) in zip(axes[0], panels.items(), strict=True):
            for u in runs:
                ax.plot(np.arange(len(u)), u, color="#1f77b4", linewidth=0.8, alpha=0.7)
            ax.step(np.arange(len(bang_bang)), bang_bang, where="post", label="fastest escape found",
                    **REFERENCE_STYLES["fastest escape found"])
            for edge in (full, -full):
                ax.axhspan(edge, np.sign(edge) * 1.05, color="0.85", linewidth=0, zorder=0)
            ax.set(xlabel="decision", title=f"{name} ({len(runs)} runs)", ylim=(-1.1, 1.1))
        axes[0][0].set_ylabel("throttle u")
        axes[0][0].plot([], [], color="#1f77b4", linewidth=0.8, label="greedy policy, one line per run")
        fig.suptitle(title)
        fig.legend(*axes[0][0].get_legend_handles_labels(), loc="lower center", ncol=2, fontsize=7, bbox_to_anchor=(0.5, -0.02))
        fig.tight_layout(rect=(0, 0.08, 1, 1))  # the legend below the panels, outside the data
    return fig


def _n_positions(ns: Sequence[int]) -> dict[int, float]:
    return {n: float(i) for i, n in enumerate(sorted(ns))}


def fig4(panels: dict[tuple[str, str], list[dict[str, Any]]], budget: int, title: str) -> plt.Figure:
    """Fig. 4: trials to the first escape against the grid resolution n, one panel per (reward,
    swept parameter), one colour per value of it: every seed a dot (a run that never escaped an
    open triangle at budget + 1, censored), the median a line with its 95% bootstrap interval.

    ``panels`` maps (reward, parameter) to cells {"n", "value", "trials", "median", "ci95"}.
    """
    order = list(REWARD_COLORS)
    rewards = sorted({r for r, _ in panels}, key=lambda r: (order.index(r.split()[0]) if r.split()[0] in order else len(order), r))
    parameters = sorted({p for _, p in panels})
    with _style():
        fig, axes = plt.subplots(len(rewards), len(parameters), figsize=(5.2 * len(parameters), 3.3 * len(rewards)), squeeze=False)
        cmap = plt.get_cmap("viridis")
        rng = np.random.default_rng(0)  # jitter only: where the dots of one cell sit side by side
        for i, reward in enumerate(rewards):
            for j, parameter in enumerate(parameters):
                ax = axes[i][j]
                cells = panels.get((reward, parameter), [])
                values = sorted({c["value"] for c in cells})
                ns = sorted({c["n"] for c in cells})
                pos = _n_positions(ns)
                for k, value in enumerate(values):
                    color = cmap(k / max(1, len(values) - 1) * 0.85)
                    offset = (k - (len(values) - 1) / 2) * 0.17
                    mine = sorted((c for c in cells if c["value"] == value), key=lambda c: c["n"])
                    for c in mine:
                        trials = np.asarray(c["trials"], dtype=float)
                        x = pos[c["n"]] + offset + rng.uniform(-0.05, 0.05, trials.size)
                        censored = trials > budget
                        ax.scatter(x[~censored], trials[~censored], s=6, color=color, alpha=0.6, linewidths=0)
                        ax.scatter(x[censored], trials[censored], s=14, marker="^", facecolors="none", edgecolors=color, linewidths=0.7)
                    xs = [pos[c["n"]] + offset for c in mine]
                    med = [c["median"] for c in mine]
                    err = np.array([[c["median"] - c["ci95"][0], c["ci95"][1] - c["median"]] for c in mine]).T
                    ax.errorbar(xs, med, yerr=err, color=color, marker="o", markersize=3, linewidth=1.2, capsize=2,
                                label=f"{parameter} {value:g}")
                ax.axhline(budget + 1, color="0.5", linewidth=0.6, linestyle=":")
                ax.set_xticks([pos[n] for n in ns], [str(n) for n in ns])
                ax.set(xlabel="grid resolution n (n x n cells)", ylabel="trials to the first escape", yscale="log",
                       title=f"{reward} reward, {parameter} swept")
                ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7)  # outside: the dots fill the axes
        fig.suptitle(f"{title} (triangles: never escaped within {budget} trials)")
        fig.tight_layout()
    return fig


def single_life(decisions: dict[str, np.ndarray], references: dict[str, float], title: str, unit: str, cap: int) -> plt.Figure:
    """How long a robot stuck for the first time needs to get out, learning in one unbroken attempt:
    per reward, every seed's decisions (a run that never escaped at the cap, a triangle), with the
    references (the learned policy's escape after training, the minimum time) as lines."""
    with _style():
        fig, ax = plt.subplots(figsize=(6, 3.4))
        rng = np.random.default_rng(0)
        for k, (reward, values) in enumerate(decisions.items()):
            values = np.asarray(values, dtype=float)
            x = k + rng.uniform(-0.12, 0.12, values.size)
            censored = values >= cap
            color = reward_color(reward)
            ax.scatter(x[~censored], values[~censored], s=14, color=color, alpha=0.7, linewidths=0)
            ax.scatter(x[censored], values[censored], s=20, marker="^", facecolors="none", edgecolors=color)
            ax.hlines(np.median(values), k - 0.3, k + 0.3, color=color, linewidth=2)
        for label, value in references.items():
            ax.axhline(value, linewidth=0.9, **{k: v for k, v in REFERENCE_STYLES.get(label, {"color": "0.3", "linestyle": "-."}).items()
                                                if k != "linewidth"})
            ax.text(len(decisions) - 0.5, value, f" {label}", va="bottom", fontsize=7)
        ax.set_xticks(range(len(decisions)), list(decisions))
        ax.set(ylabel=f"{unit} until the first escape", yscale="log", title=title, xlim=(-0.6, len(decisions) - 0.4 + 0.9))
        fig.tight_layout()
    return fig


def capability_map(success: dict[str, np.ndarray], labels: dict[str, list[list[str]]], rows: tuple[str, Sequence[float]],
                   columns: tuple[str, Sequence[float]], lines: dict[str, tuple[np.ndarray, np.ndarray, dict]], title: str) -> plt.Figure:
    """One heat map per policy of the success from the starts (0 to 1) over a grid of two env
    options, each cell labelled (``labels``, e.g. the median escape from the bottom), with
    boundary ``lines`` (name: (column values, row values, plot style)) drawn on every panel.
    The axes are the options' values in grid order, evenly spaced; the lines are placed on them
    by interpolation, so a boundary between two values falls between their cells."""
    (row_name, row_values), (column_name, column_values) = rows, columns
    row_values, column_values = list(row_values), list(column_values)

    def place(values, axis_values):
        return np.interp(values, axis_values, np.arange(len(axis_values)), left=np.nan, right=np.nan)

    policies = list(success)
    with _style():
        fig, axes = plt.subplots(1, len(policies), figsize=(2.9 * len(policies) + 0.8, 3.2), squeeze=False, sharey=True)
        for ax, policy in zip(axes[0], policies, strict=True):
            image = ax.imshow(success[policy], origin="lower", cmap="RdYlGn", vmin=0.0, vmax=1.0, aspect="auto")
            for i in range(len(row_values)):
                for j in range(len(column_values)):
                    ax.text(j, i, labels[policy][i][j], ha="center", va="center", fontsize=6.5)
            for name, (xs, ys, style) in lines.items():
                ax.plot(place(np.asarray(xs, float), column_values), place(np.asarray(ys, float), row_values), label=name, **style)
            ax.set_xticks(range(len(column_values)), [f"{v:g}" for v in column_values])
            ax.set_yticks(range(len(row_values)), [f"{v:g}" for v in row_values])
            ax.set(xlabel=column_name, title=policy)
            ax.grid(False)
        axes[0][0].set_ylabel(row_name)
        if lines:  # one legend for every panel, under them
            handles, names = axes[0][0].get_legend_handles_labels()
            fig.legend(handles, names, loc="upper center", bbox_to_anchor=(0.5, -0.02), ncol=3, fontsize=7, frameon=False)
        fig.colorbar(image, ax=axes[0].tolist(), fraction=0.02, pad=0.01, label="success from the starts")
        fig.suptitle(title, y=1.1)  # above the panels' own titles (save() crops to what is drawn)
    return fig


POLICY_COLORS = {"rocking": "0.35", "nominal": "#d62728", "randomized": "#1f77b4"}
"""The transfer figure's colours: the rule, and the heuristic learner trained nominal or randomised."""


def transfer(panels: dict[str, dict[str, dict[str, list]]], cap: int, starts: int) -> plt.Figure:
    """Per condition axis (a column of panels): success from the starts (top) and decisions from
    the bottom (bottom, a failure at cap + 1) against the condition's value, one colour per
    policy, each seed a dot and the median a line. ``panels`` maps the axis title to policy ->
    {"x": values, "success": [per value, per seed], "bottom": [per value, per seed]}."""
    with _style():
        fig, axes = plt.subplots(2, len(panels), figsize=(4.6 * len(panels), 5.6), squeeze=False)
        for j, (title, policies) in enumerate(panels.items()):
            for k, (policy, data) in enumerate(policies.items()):
                color = POLICY_COLORS.get(policy, f"C{k}")
                xs = np.arange(len(data["x"])) + (k - 1) * 0.08
                for i, key in enumerate(("success", "bottom")):
                    ax = axes[i][j]
                    for x, seeds in zip(xs, data[key], strict=True):
                        ax.scatter(np.full(len(seeds), x), seeds, s=10, color=color, alpha=0.6, linewidths=0)
                    ax.plot(xs, [np.median(seeds) if seeds else np.nan for seeds in data[key]], color=color, marker="o",
                            markersize=3, label=policy)
            for i in range(2):
                axes[i][j].set_xticks(range(len(data["x"])), [f"{v:g}" for v in data["x"]])
                axes[i][j].set_xlabel(title)
            axes[0][j].set(ylabel=f"success from {starts} starts", ylim=(-0.05, 1.05))
            axes[1][j].set(ylabel="decisions from the bottom")
            axes[1][j].axhline(cap + 1, color="0.5", linewidth=0.6, linestyle=":")
            axes[0][j].legend(loc="lower left")
        fig.suptitle(f"The policies of the nominal pit elsewhere (dots: seeds; the dotted line: never within {cap})")
        fig.tight_layout()
    return fig


def near_optimal(per_seed: dict[str, dict[str, dict[str, list[float]]]], goals: dict[str, float], title: str,
                 cap: float, censored: dict[str, dict[str, dict[str, list[bool]]]]) -> plt.Figure:
    """Per env (columns) two strip plots (rows: ``goals``'s keys, e.g. the escape from the bottom
    and the mean per-start ratio, each over minimum time): one point per seed and method, jittered
    across, with the method's median as a bar and the goal as a dashed line. Values above ``cap``
    (a policy that fails from a start counts its step cap, ten times the minimum) are drawn at it
    as triangles, with their count, so that they do not flatten the rest. ``censored`` (the same
    nesting) marks the seeds whose value is only a lower bound (a policy that does not get out, from
    the bottom or from some start): they are counted apart, and a median they enter (``stats.censored_median``) is drawn dotted, a lower bound, not a value."""
    from selfrescue_mj.core.stats import censored_median

    envs = list(per_seed)
    keys = list(goals)
    words = {"bottom_ratio": "from the bottom / fastest found", "mean_ratio": "mean over starts of\nescape / fastest found"}
    jitter = np.random.default_rng(0)  # the points' spread only: the values are the seeds'
    with _style():
        fig, axes = plt.subplots(len(keys), len(envs), figsize=(6.0 * len(envs), 3.1 * len(keys)), squeeze=False)
        for j, env in enumerate(envs):
            methods = list(per_seed[env])
            for i, key in enumerate(keys):
                ax = axes[i][j]
                for k, method in enumerate(methods):
                    values = np.asarray(per_seed[env][method][key], dtype=float)
                    if not values.size:
                        continue
                    flags = np.asarray(censored[env][method][key], dtype=bool)
                    spread = k + jitter.uniform(-0.18, 0.18, values.size)
                    inside = values <= cap
                    ax.scatter(spread[inside], values[inside], s=9, alpha=0.6, color=f"C{k}")
                    if not inside.all():
                        ax.scatter(spread[~inside], np.full((~inside).sum(), cap), s=16, marker="^", color=f"C{k}")
                        stuck = f"\n({flags.sum()} censored)" if flags.any() else ""
                        ax.annotate(f"{(~inside).sum()} above{stuck}", (k, cap), textcoords="offset points", xytext=(0, 6), ha="center",
                                    fontsize=6.5)
                    median, bound = censored_median(values, flags)
                    ax.hlines(min(median, cap), k - 0.3, k + 0.3, color="k", lw=1.5, ls=":" if bound else "-")
                ax.axhline(goals[key], color="0.3", ls="--", lw=1)
                ax.annotate(f"goal {goals[key]:.2f}", (1.0, goals[key]), xycoords=("axes fraction", "data"), xytext=(2, 0),
                            textcoords="offset points", va="center", fontsize=7, color="0.3")
                ax.axhline(1.0, color="0.6", lw=0.8)
                ax.set_ylim(0.95, cap * 1.08)
                ax.set_xticks(range(len(methods)), [textwrap.fill(m, 15, break_long_words=False) for m in methods], fontsize=6.5)
                ax.set_ylabel(words.get(key, key))
                if i == 0:
                    ax.set_title(env)
        fig.subplots_adjust(wspace=0.3)  # room for the goal's label right of each panel
        fig.suptitle(title, y=1.02)
    return fig


def survival(panels: dict[str, dict[str, tuple[np.ndarray, np.ndarray]]], budget: int, title: str) -> plt.Figure:
    """Kaplan-Meier curves side by side: per panel title, per label, the (times, surviving
    fraction) of ``stats.kaplan_meier``, drawn as steps to the budget; one legend per panel,
    outside its axes so it hides no curve."""
    with _style():
        fig, axes = plt.subplots(1, len(panels), figsize=(4.6 * len(panels) + 1.2, 3.2), squeeze=False, sharey=True)
        for ax, (name, curves) in zip(axes[0], panels.items(), strict=True):
            for k, (label, (t, s)) in enumerate(curves.items()):
                color = reward_color(label) or f"C{k}"
                style = "--" if color == REWARD_COLORS["heuristic_geq"] else "-"
                ax.step(np.append(t, budget), np.append(s, s[-1]), where="post", color=color, linestyle=style, label=label)
            ax.set(xlabel="trial", xscale="symlog", xlim=(0, budget), ylim=(-0.03, 1.03), title=name)
            ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(0.0, -0.32), frameon=False)  # below the axis label
        axes[0][0].set_ylabel("fraction of seeds not yet escaped")
        fig.suptitle(title)
        fig.tight_layout()
    return fig
