"""Tile coding of the paper's (x, v) box: Sutton & Barto's grid tilings with asymmetric offsets, without numpy per call.

Sutton & Barto (2018), *Reinforcement Learning: An Introduction*, 2nd edition, section 9.5.4
(tile coding) and Example 10.1 (mountain car): several overlapping grid tilings of the state
box, each tile a binary feature, so a state activates exactly one tile per tiling. The
approximate value is the sum of the active tiles' weights: generalization reaches as far as
tiles are shared (up to one tile width), while resolution is a tile width over the number of
tilings.

The offsets are asymmetric, as section 9.5.4 recommends after Miller and Glanz (1996): with
uniform offsets (every tiling shifted by the same fraction along each dimension) all tilings
move along the diagonal, so states displaced along it share more tiles than states displaced
across it, and the generalization is stretched diagonally. The displacement vector (1, 3), the
first odd integers, spreads the tilings' corners over the tile and gives a nearly symmetric
generalization; 8 tilings is the power of 2 at least 4 times the dimension (2) that the book
pairs with it. This is the scheme of Sutton's tiles3 software, which the book's mountain car
uses (``tiles(iht, 8, [8*x/(0.5+1.2), 8*xdot/(0.07+0.07)], [A])``), with its tiles numbered
directly instead of through a hash table: over the box there are few enough to number them all.
"""

from __future__ import annotations

import math
import operator

from selfrescue_mj.core.terrain import V_MAX, X_GOAL, X_MIN

DISPLACEMENT = (1, 3)
"""Tiling i is offset by i * DISPLACEMENT[k] / tilings of a tile width along dimension k (mod 1):
the first odd integers, as section 9.5.4 recommends (and tiles3 does)."""
MAX_FEATURES = 10_000_000
"""The most features a coder may have: three actions' weights over them are 240 MB of float64."""


def _count(name: str, value) -> int:
    """``value`` (a Python or numpy integer) as an int >= 1; ValueError naming ``name`` otherwise.
    A float or a bool is a caller's mistake, never truncated to some count."""
    try:
        count = operator.index(value)
    except TypeError:
        count = None
    if isinstance(value, bool) or count is None or count < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    return count


class TileCoder:
    """``tilings`` grids of ``tiles`` x ``tiles`` tiles over the box [low, high], offset by ``DISPLACEMENT``.

    A tile is (high - low) / tiles wide in each dimension. Tiling i is shifted against the
    box by i/tilings of a tile width along x and by (3i mod tilings)/tilings along v, so under
    its offset it needs (tiles + 1)^2 tiles to cover the box; tiling i owns the features
    [i (tiles + 1)^2, (i + 1) (tiles + 1)^2), numbered ``ix * (tiles + 1) + iv`` within it.

    ``tiles`` works as tiles3 does, in integers: the state is quantized once to 1/tilings of a
    tile (``q = floor(s * tilings)``, s in tile widths from ``low``), and tiling i's tile is
    ``(q + offset_i) // tilings``. That equals floor(s + offset_i / tilings) exactly, so the
    offsets carry no rounding.
    """

    def __init__(self, tilings: int = 8, tiles: int = 8, low=(X_MIN, -V_MAX), high=(X_GOAL, V_MAX)):
        self.tilings = _count("tilings", tilings)
        """Number of tilings: the features active in every state."""
        self.tiles_per_dim = _count("tiles", tiles)
        """Tiles per dimension of each tiling over the box (the constructor's ``tiles``)."""
        self.low = tuple(float(b) for b in low)
        """The box's lower corner (x, v)."""
        self.high = tuple(float(b) for b in high)
        """The box's upper corner (x, v)."""
        if len(self.low) != 2 or len(self.high) != 2:
            raise ValueError(f"low and high must be (x, v) pairs, got {low!r} and {high!r}")
        if not all(math.isfinite(lo) and math.isfinite(hi) and lo < hi for lo, hi in zip(self.low, self.high, strict=True)):
            raise ValueError(f"the box must have finite low < high in both dimensions, got {low!r} and {high!r}")
        self._side = self.tiles_per_dim + 1
        self.n_features = self.tilings * self._side**2
        """tilings * (tiles + 1)^2: every tile of every tiling."""
        if self.n_features > MAX_FEATURES:
            raise ValueError(f"{self.tilings} tilings of {self.tiles_per_dim} x {self.tiles_per_dim} tiles have {self.n_features:,} features, more than {MAX_FEATURES:,}")
        self._quanta = self.tiles_per_dim * self.tilings  # the box's width in quanta of 1/tilings of a tile
        self._x_low, self._v_low = self.low
        self._x_high, self._v_high = self.high
        self._x_scale, self._v_scale = (self._quanta / (hi - lo) for lo, hi in zip(self.low, self.high, strict=True))
        # Per tiling: its first feature, then its offsets along x and v in quanta (mod one tile).
        self._tilings = tuple(
            (i * self._side**2, (i * DISPLACEMENT[0]) % self.tilings, (i * DISPLACEMENT[1]) % self.tilings) for i in range(self.tilings)
        )

    @property
    def offsets(self) -> tuple[tuple[float, float], ...]:
        """Each tiling's offset (along x, along v) in tile widths, in [0, 1): tiling i's is
        (i/tilings, (3i mod tilings)/tilings)."""
        return tuple((ox / self.tilings, ov / self.tilings) for _, ox, ov in self._tilings)

    def tiles(self, x: float, v: float) -> tuple[int, ...]:
        """The ``tilings`` active features of (x, v), one per tiling in tiling order, all distinct.

        Plain floats in, plain Python inside (no numpy: it runs every step). A state outside
        the box is clipped to its edge; NaN raises ValueError.
        """
        x = min(max(x, self._x_low), self._x_high)
        v = min(max(v, self._v_low), self._v_high)
        quanta = self._quanta
        qx = min(int((x - self._x_low) * self._x_scale), quanta)  # >= 0: int truncates, x >= low
        qv = min(int((v - self._v_low) * self._v_scale), quanta)
        n, side = self.tilings, self._side
        return tuple([first + (qx + ox) // n * side + (qv + ov) // n for first, ox, ov in self._tilings])
