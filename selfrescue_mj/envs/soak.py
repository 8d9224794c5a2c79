"""A physics soak of the rover: many decisions of random throttle from random accepted starts, counting MuJoCo's warnings, NaN, failures and resets."""

from __future__ import annotations

import math
import multiprocessing
from collections import Counter
from dataclasses import dataclass, field

import mujoco
import numpy as np

from selfrescue_mj import MAX_EPISODE_STEPS
from selfrescue_mj.core.terrain import V_MAX, X_GOAL, X_MIN

FAILURES_KEPT = 20
"""The failed episodes whose start and length the report lists."""
TURNED_DEGREES = 45.0
"""A rover whose heading passes this has turned in its trench (PitEscape-v0's defect)."""


@dataclass
class SoakReport:
    """What a soak saw."""

    decisions: int = 0
    episodes: int = 0
    """Resets that the env accepted (each a start drawn at random)."""
    refused_starts: int = 0
    """Starts drawn that ``reset`` refused (outside what the env is made for), drawn again."""
    rescues: int = 0
    truncations: int = 0
    failures: Counter = field(default_factory=Counter)
    """Episodes ended by a failure, by kind ("flipped", "off_terrain")."""
    cut_short: int = 0
    """Episodes the decision budget ended before the goal, a failure or the step cap: with rescues,
    truncations and failures, every episode is counted once."""
    nan_states: int = 0
    """Decisions after which qpos, qvel or the observation held a NaN or an infinity."""
    mujoco_warnings: Counter = field(default_factory=Counter)
    """MuJoCo's warnings (mjtWarning names), counted over every substep."""
    failed_starts: list = field(default_factory=list)
    """(x0, v0, kind, decisions) of the first FAILURES_KEPT failed episodes."""
    largest_heading: float = 0.0
    """The most the rover turned from the track at the end of any decision, degrees."""
    turned: int = 0
    """Episodes in which the heading passed TURNED_DEGREES."""

    def merge(self, other: SoakReport) -> SoakReport:
        self.decisions += other.decisions
        self.episodes += other.episodes
        self.refused_starts += other.refused_starts
        self.rescues += other.rescues
        self.truncations += other.truncations
        self.failures.update(other.failures)
        self.cut_short += other.cut_short
        self.nan_states += other.nan_states
        self.mujoco_warnings.update(other.mujoco_warnings)
        self.failed_starts = (self.failed_starts + other.failed_starts)[:FAILURES_KEPT]
        self.largest_heading = max(self.largest_heading, other.largest_heading)
        self.turned += other.turned
        return self

    def lines(self) -> list[str]:
        failures = ", ".join(f"{kind} {n}" for kind, n in sorted(self.failures.items())) or "none"
        warnings = ", ".join(f"{kind} {n}" for kind, n in sorted(self.mujoco_warnings.items())) or "none"
        out = [f"{self.decisions:,} decisions in {self.episodes:,} episodes ({self.refused_starts:,} starts refused and drawn again)",
               f"rescues {self.rescues:,}, time limits {self.truncations:,}, cut short by the decision budget {self.cut_short:,}, "
               f"failures: {failures}",
               f"MuJoCo warnings: {warnings}; decisions with NaN or infinite state: {self.nan_states}",
               f"largest heading off the track: {self.largest_heading:.1f} degrees; episodes turned past {TURNED_DEGREES:g}: {self.turned}"]
        out += [f"  failed: start x0 = {x:+.4f}, v0 = {v:+.4f}: {kind} after {n} decisions" for x, v, kind, n in self.failed_starts]
        return out


def _warning_counts(data: mujoco.MjData) -> np.ndarray:
    return np.array([w.number for w in data.warning])


def soak(decisions: int, seed: int, scale: float | None = None, max_steps: int = MAX_EPISODE_STEPS) -> SoakReport:
    """``decisions`` random decisions of one rover, each episode from a start (x, v) uniform over
    the paper's box that ``reset`` accepts, until it ends or ``max_steps``."""
    from selfrescue_mj.envs.pit_escape import PitEscapeEnv

    env = PitEscapeEnv(**({} if scale is None else {"scale": scale}))
    rng = np.random.default_rng(seed)
    report = SoakReport()
    names = [mujoco.mjtWarning(i).name for i in range(len(env.data.warning))]
    while report.decisions < decisions:
        x0, v0 = float(rng.uniform(X_MIN, X_GOAL)), float(rng.uniform(-V_MAX, V_MAX))
        try:
            env.reset(seed=int(rng.integers(2**32)), options={"x": x0, "v": v0})
        except ValueError:
            report.refused_starts += 1
            continue
        report.episodes += 1
        before = _warning_counts(env.data)
        heading = 0.0
        for step in range(1, max_steps + 1):
            obs, _, terminated, _, info = env.step(int(rng.integers(3)))
            report.decisions += 1
            heading = max(heading, env.heading_degrees())
            if not (np.isfinite(obs).all() and np.isfinite(env.data.qpos).all() and np.isfinite(env.data.qvel).all()):
                report.nan_states += 1
            if terminated or step == max_steps or report.decisions >= decisions:
                break
        report.largest_heading = max(report.largest_heading, heading)
        report.turned += heading > TURNED_DEGREES
        counts = _warning_counts(env.data)
        for name, n in zip(names, counts - before, strict=True):
            if n > 0:
                report.mujoco_warnings[name] += int(n)
        if info["failure"] is not None:
            report.failures[info["failure"]] += 1
            if len(report.failed_starts) < FAILURES_KEPT:
                report.failed_starts.append((x0, v0, info["failure"], step))
        elif info["rescued"]:
            report.rescues += 1
        elif step == max_steps:
            report.truncations += 1
        else:  # the budget ran out mid-episode: counted apart, so the outcomes add up to the episodes
            report.cut_short += 1
    env.close()
    return report


def _soak_part(args) -> SoakReport:
    return soak(*args)


def soak_parallel(decisions: int, seed: int, jobs: int, scale: float | None = None) -> SoakReport:
    """``soak`` split over ``jobs`` processes, each with a seed of its own from ``seed``."""
    seeds = np.random.SeedSequence(seed).generate_state(jobs).tolist()
    share = math.ceil(decisions / jobs)
    parts = [(min(share, decisions - i * share), s, scale) for i, s in enumerate(seeds) if decisions - i * share > 0]
    if jobs == 1:
        return _soak_part(parts[0])
    with multiprocessing.get_context("spawn").Pool(len(parts)) as pool:
        reports = pool.map(_soak_part, parts)
    total = SoakReport()
    for r in reports:
        total.merge(r)
    return total
