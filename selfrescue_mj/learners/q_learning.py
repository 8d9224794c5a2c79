"""The paper's learner: tabular Q-learning with an epsilon-greedy policy (equation 2)."""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from selfrescue_mj.core import saved

FORMAT_VERSION = 1
"""Bumped when the layout of a saved table changes."""

def check_in(name: str, value: float, interval: str, why: str = "") -> None:
    """ValueError unless ``value`` lies in ``interval``, written as the message shows it: "(0, 1]"
    is open at 0 and closed at 1."""
    low, high = (float(end) for end in interval[1:-1].split(","))
    above = value > low if interval[0] == "(" else value >= low
    below = value < high if interval[-1] == ")" else value <= high
    if not (above and below):
        raise ValueError(f"{name} must be in {interval}{why}, got {value}")


def check_hyperparameters(config, alpha: str = "(0, 1]", alpha_why: str = "") -> None:
    """The checks every tabular learner's config shares: the step size in ``alpha``, gamma and
    epsilon in [0, 1], a finite initial value."""
    check_in("alpha", config.alpha, alpha, alpha_why)
    check_in("gamma", config.gamma, "[0, 1]")
    check_in("epsilon", config.epsilon, "[0, 1]")
    if not np.isfinite(config.q_init):
        raise ValueError(f"q_init must be finite, got {config.q_init}")


@dataclass(frozen=True)
class QLearningConfig:
    """Hyperparameters of equation (2) and of the behaviour policy."""

    alpha: float = 0.5
    """Learning rate, in (0, 1]; the paper's 0.5."""
    gamma: float = 0.95
    """Discount, in [0, 1]; the paper's 0.95."""
    epsilon: float = 0.1
    """Probability of a uniformly random action, in [0, 1]. Lost from the paper's copy; 0.1 is one
    of the values its Fig. 4 sweeps."""
    q_init: float = 0.0
    """Initial value of every Q(s, a). Lost from the copy; 0 is the usual choice (optimistic for
    the standard reward, whose returns are all negative)."""

    def __post_init__(self):
        check_hyperparameters(self)


class QLearner:
    """A Q-table over ``n_states`` discrete states and ``n_actions`` actions.

    Knows nothing of envs: states are ints (the cells of ``grid.PaperGrid``). All randomness
    (exploration and tie-breaking) comes from the ``rng`` passed in, so a seed fixes a run and the
    generator's state can be checkpointed.

    The table is kept as Python lists of floats, one per state: each step reads one row and writes
    one value, which on lists costs a fraction of numpy's per-call overhead, with the same float64
    arithmetic. ``q`` gives it as an array (a copy) and takes one.
    """

    def __init__(self, n_states: int, n_actions: int, config: QLearningConfig, rng: np.random.Generator):
        self.config = config
        self.rng = rng
        self._n_actions = int(n_actions)
        self._rows = [[float(config.q_init)] * self._n_actions for _ in range(int(n_states))]

    @property
    def n_actions(self) -> int:
        return self._n_actions

    @property
    def q(self) -> np.ndarray:
        """The table, (n_states, n_actions) float64: a copy, so changing it changes nothing here."""
        return np.array(self._rows, dtype=np.float64).reshape(len(self._rows), self._n_actions)

    @q.setter
    def q(self, table) -> None:
        table = np.asarray(table, dtype=np.float64)
        if table.shape != (len(self._rows), self._n_actions):
            raise ValueError(f"a table of shape {table.shape} does not fit {len(self._rows)} states x {self._n_actions} actions")
        self._rows = table.tolist()

    def table(self, grid) -> np.ndarray:
        """Q over the cells of ``grid``: the table itself (its states are the grid's cells). The
        same call on a Sarsa(lambda) learner evaluates its features at the cells' centres, so logs
        and replays draw either the same way."""
        return self.q

    def values(self, state: int) -> list[float]:
        """Q(state, a) for every action (the row itself: read, do not change)."""
        return self._rows[state]

    def greedy(self, state: int) -> int:
        """An action of highest value in ``state``, ties broken uniformly at random."""
        row = self._rows[state]
        best = max(row)
        if row.count(best) == 1:  # only a real tie draws from the generator
            return row.index(best)
        ties = [a for a, value in enumerate(row) if value == best]
        # The same draw as rng.choice(ties), without its conversion to an array.
        return ties[int(self.rng.integers(len(ties)))]

    def act(self, state: int) -> int:
        """Epsilon-greedy: greedy with probability 1 - epsilon, else uniform over all actions."""
        epsilon = self.config.epsilon
        if epsilon > 0.0 and self.rng.random() < epsilon:
            return int(self.rng.integers(self._n_actions))
        return self.greedy(state)

    def learn(self, state: int, action: int, reward: float, next_state: int, terminated: bool) -> None:
        """The training loop's call (``rollout.Policy``): the update, and no next action chosen (the
        loop asks ``act`` for it, as equation (2) is off-policy)."""
        self.update(state, action, reward, next_state, terminated)

    def update(self, state: int, action: int, reward: float, next_state: int, terminated: bool) -> None:
        """Equation (2): Q(s,a) <- (1 - alpha) Q(s,a) + alpha (r + gamma max_a' Q(s',a')).

        No bootstrap on termination (the goal ends the task: its future value is 0). A truncated
        step is bootstrapped: the time limit is not part of the task.
        """
        alpha = self.config.alpha
        target = reward if terminated else reward + self.config.gamma * max(self._rows[next_state])
        row = self._rows[state]
        row[action] = (1.0 - alpha) * row[action] + alpha * target

    # --- persistence ----------------------------------------------------------------------
    def save(self, path: str | os.PathLike, metadata: dict[str, Any]) -> None:
        """Write the table, hyperparameters, generator state and ``metadata`` to ``path`` (.npz).

        Written atomically (``files.write_atomic``), so a crash leaves the old file or the new one,
        never a truncated one. Everything is plain arrays and JSON text: loading needs no pickle.
        """
        header = {"format_version": FORMAT_VERSION, "hyperparameters": asdict(self.config), "metadata": metadata}
        saved.save(path, {"q": self.q}, header, self.rng)

    @classmethod
    def load(cls, path: str | os.PathLike) -> tuple[QLearner, dict[str, Any]]:
        """The learner saved at ``path`` (generator state included) and its metadata.

        Raises ValueError with a one-line reason when the file is not a whole saved table: not a
        zip, truncated, a member whose CRC fails (a flipped bit), a table of the wrong shape or
        with non-finite values, or a header that does not say what this version writes.
        """
        arrays, header, rng_state = saved.load(path, "Q-table", FORMAT_VERSION, members=("q",))
        q = arrays["q"]
        if q.ndim != 2 or q.dtype.kind != "f" or not np.isfinite(q).all():
            raise ValueError(f"{path} holds no table of finite values (shape {q.shape}, dtype {q.dtype})")
        rng = saved.generator(path, rng_state)
        try:
            config = QLearningConfig(**header["hyperparameters"])
        except (KeyError, TypeError, ValueError) as err:
            raise ValueError(f"{path} has a damaged header: {err}") from None
        learner = cls(q.shape[0], q.shape[1], config, rng)
        learner.q = q
        return learner, saved.metadata(path, header)


def metadata_mismatch(found: dict[str, Any], expected: dict[str, Any]) -> list[str]:
    """What differs between a saved table's metadata and what an env needs, one phrase a key."""
    return [
        f"{key} is {found.get(key)!r} in the table but {value!r} here"
        for key, value in expected.items()
        if found.get(key) != value
    ]
