"""Wrappers that turn any env into the paper's view: its (x, v) state and the uniform grid over it."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.wrappers import DiscretizeObservation

from selfrescue_mj.core.grid import PAPER_HIGH, PAPER_LOW, PaperGrid

PAPER_SPACE = spaces.Box(PAPER_LOW, PAPER_HIGH, dtype=np.float32)
"""The paper's (x, v) box, [-1.2, 0.5] x [-0.07, 0.07]."""


class PaperState(gym.ObservationWrapper):
    """Observe the paper's (x, v) of any env whose unwrapped env has ``sensed_state()``.

    ``sensed_state()`` returns (x, v) in paper units (v per decision, so one decision is one paper
    step) as the learner senses it: ``paper_state()`` with the env's sensor noise, if any. This
    wrapper clips it to the paper's box, the bounds equation (1) itself imposes. On
    PaperMountainCar-v0 it changes nothing; on PitEscape it maps the rover's state.
    """

    def __init__(self, env: gym.Env):
        if not callable(getattr(env.unwrapped, "sensed_state", None)):
            raise TypeError(f"{env.unwrapped!r} has no sensed_state(); PaperState needs one")
        super().__init__(env)
        self.observation_space = PAPER_SPACE

    def observation(self, observation):
        x, v = self.env.unwrapped.sensed_state()
        return np.clip(np.array((x, v), dtype=np.float32), PAPER_LOW, PAPER_HIGH)


class GridObservation(DiscretizeObservation):
    """The paper's uniform grid: a 2-D (x, v) Box observation becomes one ``Discrete(nx * nv)`` cell.

    ``bins`` is n (an n x n grid, dx = 1.7/n, dv = 0.14/n on the paper's box) or a pair
    (nx, nv). Cells are numbered ``ix * nv + iv`` (C order, as Gymnasium's
    ``DiscretizeObservation``, which does the mapping, with values outside the box clipped to the
    edge cells). ``grid`` is the same grid as a ``PaperGrid``, which the training loop uses on
    plain floats; ``cell_centre`` is the inverse of the mapping.
    """

    def __init__(self, env: gym.Env, bins: int | tuple[int, int]):
        space = env.observation_space
        if not isinstance(space, spaces.Box) or space.shape != (2,):
            raise TypeError(f"GridObservation needs a (2,) Box observation such as the paper's (x, v), got {space}")
        self.grid = PaperGrid(bins)  # validates bins
        super().__init__(env, bins=self.grid.shape)
        self.shape = self.grid.shape
        """(nx, nv): the grid's cells per dimension."""

    def cell(self, x: float, v: float) -> int:
        """The cell holding (x, v), clipped to the box like an observation."""
        return self.observation(np.array((x, v), dtype=self.env.observation_space.dtype))

    def cell_centre(self, cell: int) -> np.ndarray:
        """The (x, v) at the centre of ``cell``."""
        return self.grid.cell_centre(cell)

    def centres(self) -> tuple[np.ndarray, np.ndarray]:
        """The cell centres along x and along v: arrays of length nx and nv."""
        return self.grid.centres()
