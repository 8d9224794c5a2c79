"""The paper's uniform grid over its (x, v) box, cell for cell as Gymnasium's DiscretizeObservation, without numpy per call."""

from __future__ import annotations

import bisect
import functools

import numpy as np

from selfrescue_mj.core.terrain import V_MAX, X_GOAL, X_MIN

PAPER_LOW = np.array([X_MIN, -V_MAX], dtype=np.float32)
PAPER_HIGH = np.array([X_GOAL, V_MAX], dtype=np.float32)
"""The paper's (x, v) box, [-1.2, 0.5] x [-0.07, 0.07], as the float32 bounds of its observation space."""
MAX_CELLS = 10_000_000
"""The most cells a grid may have: a Q-table of 3 actions over them is 240 MB of float64."""


def _float32_threshold(edge: np.float32) -> float:
    """The smallest float x whose float32 rounding is at least ``edge`` (a float32).

    A state is observed as float32, so its cell is decided by float32(x) >= edge. Rounding to
    nearest is monotonic, so that holds exactly for x at or above the midpoint between ``edge``
    and the float32 below it, the midpoint itself included when ties round up to ``edge``
    (round half to even: when its last mantissa bit is 0).
    """
    below = np.nextafter(edge, np.float32(-np.inf))
    midpoint = (float(below) + float(edge)) / 2.0  # exact: both are float32 values
    ties_up = int(np.array(edge, dtype=np.float32).view(np.uint32)) & 1 == 0
    return midpoint if ties_up else float(np.nextafter(midpoint, np.inf))


def _bins_pair(bins) -> tuple[int, int]:
    pair = (bins, bins) if np.isscalar(bins) else tuple(bins)
    if len(pair) != 2 or any(isinstance(b, bool) or int(b) != b or b < 2 for b in pair):
        raise ValueError(f"bins must be an int >= 2 or a pair of them, got {bins!r}")
    nx, nv = (int(b) for b in pair)
    if nx * nv > MAX_CELLS:
        raise ValueError(f"a {nx} x {nv} grid has {nx * nv:,} cells, more than the {MAX_CELLS:,} a table may hold")
    return nx, nv


@functools.lru_cache(maxsize=64)
def _edges(shape: tuple[int, int]) -> tuple[tuple[np.ndarray, np.ndarray], tuple[float, ...], tuple[float, ...]]:
    """DiscretizeObservation's own edges of a grid (linspace of the float32 bounds, interior ones
    only) and their float thresholds: kept per shape, since every TrainConfig builds its grid and a
    sweep's spec builds thousands of configs."""
    edges = tuple(np.linspace(PAPER_LOW[i], PAPER_HIGH[i], shape[i] + 1)[1:-1] for i in range(2))
    return edges, *(tuple(_float32_threshold(e) for e in axis) for axis in edges)


class PaperGrid:
    """n x n cells (or nx x nv) over the paper's box: dx = 1.7/nx, dv = 0.14/nv.

    Cells are numbered ``ix * nv + iv`` and a state is placed exactly as Gymnasium's
    ``DiscretizeObservation`` places the float32 observation ``PaperState`` makes of it: the same
    float32 edges, values outside the box in the edge cells. ``cell`` takes plain floats and uses
    ``bisect`` on precomputed float thresholds (``_float32_threshold``), so a step costs no numpy
    call; tests/test_wrappers.py checks it against the wrapper, edges included.
    """

    def __init__(self, bins):
        self.shape = _bins_pair(bins)
        """(nx, nv): the cells per dimension."""
        self.n = self.shape[0] * self.shape[1]
        """The number of cells."""
        edges, self._x_thresholds, self._v_thresholds = _edges(self.shape)
        self.edges = tuple(e.copy() for e in edges)
        """The float32 interior edges along x and along v."""
        self._nv = self.shape[1]

    def cell(self, x: float, v: float) -> int:
        """The cell holding the state (x, v), in paper units."""
        return bisect.bisect_right(self._x_thresholds, x) * self._nv + bisect.bisect_right(self._v_thresholds, v)

    def cell_index(self, cell: int) -> tuple[int, int]:
        """(ix, iv) of ``cell``; ValueError outside the grid."""
        if isinstance(cell, bool) or int(cell) != cell or not 0 <= cell < self.n:
            raise ValueError(f"cell {cell!r} is outside the grid of {self.n} cells")
        return divmod(int(cell), self._nv)

    def bounds(self, i: int) -> np.ndarray:
        """All nx + 1 (i = 0) or nv + 1 (i = 1) cell boundaries, float32, the box's own included."""
        return np.linspace(PAPER_LOW[i], PAPER_HIGH[i], self.shape[i] + 1)

    def cell_centre(self, cell: int) -> np.ndarray:
        """The (x, v) at the centre of ``cell``."""
        ix, iv = self.cell_index(cell)
        xb, vb = self.bounds(0), self.bounds(1)
        return np.array([(float(xb[ix]) + float(xb[ix + 1])) / 2.0, (float(vb[iv]) + float(vb[iv + 1])) / 2.0])

    def centres(self) -> tuple[np.ndarray, np.ndarray]:
        """The cell centres along x and along v: arrays of length nx and nv."""
        return tuple((b[:-1].astype(float) + b[1:].astype(float)) / 2.0 for b in (self.bounds(0), self.bounds(1)))
