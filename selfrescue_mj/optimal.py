"""Minimum-time escapes on equation (1), found by a pruned breadth-first search over real trajectories."""

from __future__ import annotations

import numpy as np

from selfrescue_mj.dynamics import paper_step_array
from selfrescue_mj.terrain import V_MAX, X_GOAL, X_MIN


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
