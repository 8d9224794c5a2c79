"""Minimum-time escapes: on equation (1) by a pruned breadth-first search over real trajectories; on any env by a search over bang-bang switching times.

The rover's dynamics are deterministic but have no closed form, so its fastest escape is searched
for directly in the env: time-optimal control of a push-limited system is bang-bang (full push
one way, then the other), so a candidate is the first push's direction and the decisions at which
the push reverses. On equation (1) the switching search from rocking finds the breadth-first
search's 103 steps (tests/test_optimal.py), the check that it is not merely a local answer there.
"""

from __future__ import annotations

import itertools
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from selfrescue_mj.core.dynamics import paper_step_array
from selfrescue_mj.core.terrain import START_RANGE, V_MAX, X_BOTTOM, X_GOAL, X_MIN


def minimum_time_escape(x0: float, v0: float = 0.0, cells: int = 2000, max_steps: int = 1000) -> list[int]:
    """A shortest action sequence (u values) from (x0, v0) to x >= 0.5 that the search finds.

    Every step expands each frontier state by u in {-1, 0, +1} and keeps one real state per
    cell of a ``cells`` x ``cells`` grid over the box (the one reached first). The kept states
    are exact, so the sequence returned really escapes in its length: an upper bound on the
    minimum time that tightens as ``cells`` grows.
    """
    xs, vs = np.array([x0]), np.array([v0])
    parents: list[tuple[np.ndarray, np.ndarray]] = []
    seen = np.zeros(cells * cells, dtype=bool)
    actions = np.array([-1.0, 0.0, 1.0])
    for _ in range(max_steps):
        n = xs.size
        x_next, v_next = paper_step_array(np.repeat(xs, 3), np.repeat(vs, 3), np.tile(actions, n))
        origin, u = np.repeat(np.arange(n), 3), np.tile(actions, n)
        goal = np.flatnonzero(x_next >= X_GOAL)
        if goal.size:
            sequence, k = [int(u[goal[0]])], origin[goal[0]]
            for parent_origin, parent_u in reversed(parents):
                sequence.append(int(parent_u[k]))
                k = parent_origin[k]
            return sequence[::-1]
        ix = np.minimum(((x_next - X_MIN) / (X_GOAL - X_MIN) * cells).astype(np.int64), cells - 1)
        iv = np.minimum(((v_next + V_MAX) / (2 * V_MAX) * cells).astype(np.int64), cells - 1)
        key = ix * cells + iv
        _, first = np.unique(key, return_index=True)
        first = first[~seen[key[first]]]
        seen[key[first]] = True
        parents.append((origin[first], u[first]))
        xs, vs = x_next[first], v_next[first]
    raise ValueError(f"no escape from ({x0}, {v0}) within {max_steps} steps")


PUSH_LEFT, PUSH_RIGHT = 0, 2
"""The two actions of a bang-bang control (coasting is never time-optimal for a push-limited car)."""
SHIFTS = (-8, -5, -3, -2, -1, 1, 2, 3, 5, 8)
"""How far the local search moves one switch at a time, in decisions."""


@dataclass(frozen=True)
class BangBang:
    """A bang-bang control from a start: the first push and the decisions at which it reverses."""

    first: int
    """PUSH_RIGHT or PUSH_LEFT."""
    switches: tuple[int, ...]
    """Increasing decision indices (from 0) at which the push reverses."""

    def actions(self, length: int) -> list[int]:
        """The control's first ``length`` actions."""
        out, action, switches = [], self.first, set(self.switches)
        for t in range(length):
            if t in switches:
                action = PUSH_LEFT + PUSH_RIGHT - action
            out.append(action)
        return out


def escape_decisions(env: gym.Env, actions, start: tuple[float, float]) -> int | None:
    """Decisions until ``actions`` (a sequence) escapes from ``start`` in ``env``, or None if
    they run out, or the env fails, first."""
    base = env.unwrapped
    base.reset(options={"x": start[0], "v": start[1]})
    for t, action in enumerate(actions):
        _, terminated, info = base.advance(action)
        if terminated:
            return t + 1 if info["rescued"] else None
    return None


def rocking(env: gym.Env, start: tuple[float, float], cap: int) -> tuple[BangBang, int | None]:
    """Pushing along the motion, u = sign(v), from ``start`` as a bang-bang control, and its escape decisions."""
    base = env.unwrapped
    base.reset(options={"x": start[0], "v": start[1]})
    actions = []
    for t in range(cap):
        actions.append(PUSH_RIGHT if base.paper_state()[1] >= 0.0 else PUSH_LEFT)
        _, terminated, info = base.advance(actions[-1])
        if terminated:
            break
    switches = tuple(t for t in range(1, len(actions)) if actions[t] != actions[t - 1])
    steps = len(actions) if terminated and info["rescued"] else None
    return BangBang(actions[0], switches), steps


def fastest_bang_bang(env: gym.Env, start: tuple[float, float], cap: int = 1000, grid_step: int = 4) -> tuple[BangBang, int]:
    """The fastest bang-bang escape from ``start`` the search finds, and its decisions.

    Candidates: rocking's own switches, and every pair of switches on a grid of ``grid_step``
    decisions up to rocking's escape (the paper model's fastest escape reverses twice, as does
    the rover's best found); each is refined by moving one switch at a time (SHIFTS), dropping
    one, or adding one between two, and kept while it escapes sooner. An upper bound on the
    minimum time, and exact wherever the true optimum is a local optimum the moves reach.
    """
    seed, rocking_steps = rocking(env, start, cap)
    if rocking_steps is None:
        raise ValueError(f"pushing along the motion does not escape from {start} within {cap} decisions: no seed to search from")

    def cost(control: BangBang) -> int:
        steps = escape_decisions(env, control.actions(min(cap, best_steps)), start)
        return steps if steps is not None else cap + 1

    best, best_steps = seed, rocking_steps
    for t1, t2 in itertools.combinations(range(grid_step, rocking_steps, grid_step), 2):
        for first in (PUSH_RIGHT, PUSH_LEFT):
            candidate = BangBang(first, (t1, t2))
            steps = cost(candidate)
            if steps < best_steps:
                best, best_steps = candidate, steps
    improved = True
    while improved:
        improved = False
        switches = list(best.switches)
        moves = [[*switches[:i], switches[i] + d, *switches[i + 1:]] for i in range(len(switches)) for d in SHIFTS]
        moves += [switches[:i] + switches[i + 1:] for i in range(len(switches))]
        moves += [[*switches[:i + 1], (switches[i] + switches[i + 1]) // 2, *switches[i + 1:]] for i in range(len(switches) - 1)]
        for move in moves:
            if move != sorted(set(move)) or (move and move[0] <= 0):
                continue
            candidate = BangBang(best.first, tuple(move))
            steps = cost(candidate)
            # Sooner, or as soon with fewer reversals (a reversal after the escape is decided does nothing).
            if steps < best_steps or (steps == best_steps and len(move) < len(best.switches)):
                best, best_steps, improved = candidate, steps, True
                break
    return best, best_steps


# --- the per-start reference -------------------------------------------------------------------
REFERENCE_STARTS = (X_BOTTOM, *(float(x) for x in np.linspace(*START_RANGE, 20)))
"""The starts (at rest) whose fastest escapes every evaluation is held against: the bottom and 20
evenly over Gymnasium's start range [-0.6, -0.4]."""
REFERENCE_FILE = Path(__file__).with_name("minimum_times.json")
"""The searched minimum times, by env id, as ``selfrescue-mj min-time --reference`` writes them."""


def reference_search(env_id: str) -> dict[str, Any]:
    """The fastest escape from each of REFERENCE_STARTS in ``env_id`` (its nominal options):
    equation (1) by the breadth-first search, any other env by the switching-time search, each
    replayed through the env before it counts."""
    from selfrescue_mj.envs import PAPER_ENV_ID
    from selfrescue_mj.training.config import TrainConfig

    env = TrainConfig(env_id=env_id).make_env()
    decisions = []
    try:
        for x0 in REFERENCE_STARTS:
            if env_id == PAPER_ENV_ID:
                actions = [u + 1 for u in minimum_time_escape(x0, 0.0)]
            else:
                control, steps = fastest_bang_bang(env, (x0, 0.0))
                actions = control.actions(steps)
            steps = escape_decisions(env, actions, (x0, 0.0))
            if steps is None:
                raise RuntimeError(f"the escape found from x0 = {x0} does not replay to an escape in {env_id}")
            decisions.append(steps)
    finally:
        env.close()
    how = "breadth-first search over equation (1)" if env_id == PAPER_ENV_ID else "bang-bang switching-time search in the env"
    return {"starts": list(REFERENCE_STARTS), "decisions": decisions, "how": how}


def reference_times(env_id: str) -> dict[str, Any] | None:
    """``env_id``'s entry of REFERENCE_FILE (starts, decisions, how), or None if it has none."""
    if not REFERENCE_FILE.is_file():
        return None
    entry = json.loads(REFERENCE_FILE.read_text()).get(env_id)
    if entry is None or [round(x, 12) for x in entry["starts"]] != [round(x, 12) for x in REFERENCE_STARTS]:
        return None  # another set of starts: searched again before it counts
    return entry
