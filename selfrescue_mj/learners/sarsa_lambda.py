"""The field's classic learner for mountain car: semi-gradient Sarsa(lambda) with tile coding and replacing traces.

Sutton & Barto (2018), *Reinforcement Learning: An Introduction*, 2nd edition: the linear
action values of section 10.1 (equation 10.3) over the tile coding of Example 10.1
(``tile_coding.TileCoder``), learned by the Sarsa(lambda) of section 12.7 as its box "Sarsa(λ)
with binary features and linear function approximation" gives it, with replacing traces.
Figure 10.2 is its lambda = 0 case (one-step semi-gradient Sarsa), Figure 12.10 (left) its
early performance against alpha and lambda.

A state is the tuple of its active tiles (``observe``); Q(s, a) is the sum of action a's weights
over them, so a weight vector per action. The box's step, per transition (S, A, R, S'):

    delta = R - Q(S, A)
    z_i = 1 for the features i of (S, A)                  (replacing traces)
    [z of the same features under the other actions = 0]  (the clearing variant, see below)
    if S' is terminal: w += (alpha / tilings) delta z; the episode ends
    A' = epsilon-greedy in S'; delta += gamma Q(S', A')
    w += (alpha / tilings) delta z;  z *= gamma lambda

with z cleared at the start of each episode. ``alpha`` is the figures' "alpha x number of
tilings": the step per weight is alpha / tilings, so one update moves Q(S, A) by alpha delta.
"""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from selfrescue_mj.core import saved
from selfrescue_mj.learners.q_learning import check_hyperparameters, check_in
from selfrescue_mj.learners.tile_coding import TileCoder

FORMAT_VERSION = 1
"""Bumped when the layout of a saved learner changes."""
LEARNER = "sarsa_lambda"
"""What a saved file's header names as its learner, so no other learner's file is read as one."""
TRACE_THRESHOLD = 0.01
"""Traces that decay below this are dropped (pruned to exactly 0). All traces decay by the same
gamma * lambda, so this cuts each trace's geometric tail at 1% of its total credit, and bounds the
live traces, and with them the cost of a step, to tilings * log(0.01) / log(gamma lambda): 352 at
0.9. Smaller thresholds learn the same (docs/NOTES.md)."""


@dataclass(frozen=True)
class SarsaLambdaConfig:
    """Hyperparameters of Sarsa(lambda), its tile coding and its behaviour policy; the defaults are
    the book's mountain car (Example 10.1 and Figure 12.10)."""

    alpha: float = 1.5
    """Step size times the number of tilings (the figures' "alpha x number of tilings (8)"), in
    (0, 2): one update moves Q(S, A) by alpha * delta, so at 2 it would overshoot by the whole
    error. 1.5 is near the best of Figure 12.10 (left) for lambda about 0.9, and of this code's own
    sweep (docs/NOTES.md)."""
    lam: float = 0.9
    """Trace decay lambda, in [0, 1]; 0 is one-step semi-gradient Sarsa (Figure 10.2)."""
    gamma: float = 1.0
    """Discount, in [0, 1]; the book's mountain car is undiscounted (an episodic task)."""
    epsilon: float = 0.0
    """Probability of a uniformly random action, in [0, 1]. The book uses 0: the initial values
    are optimistic, which explores by itself (Example 10.1)."""
    q_init: float = 0.0
    """Initial Q(s, a) everywhere (each weight q_init / tilings). 0 is optimistic under the
    standard reward, whose returns are all negative."""
    tilings: int = 8
    """Number of tilings: the book's 8, a power of 2 at least four times the dimension (2)."""
    tiles: int = 8
    """Tiles per dimension in each tiling: the book's 8 x 8, each 1/8 of the box per dimension."""
    clear_other_actions: bool = False
    """Clear the traces of the state's features under the actions not taken, on each step: the
    replacing-trace variant of Figure 12.11 ("the traces for the state and the actions not
    selected were set to zero"), so the features of a state revisited carry credit only for the
    action last taken there. False is the box's plain replacing trace, which Figure 12.10 uses; on
    the book's mountain car clearing learns a little slower (docs/NOTES.md)."""

    def __post_init__(self):
        check_hyperparameters(self, alpha="(0, 2)", alpha_why=" (it is the step size times the number of tilings)")
        check_in("lam", self.lam, "[0, 1]")
        for name in ("tilings", "tiles"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        if not isinstance(self.clear_other_actions, bool):
            raise ValueError(f"clear_other_actions must be True or False, got {self.clear_other_actions!r}")


class SarsaLambda:
    """Sarsa(lambda) over the tile coding of the paper's box, one weight vector per action.

    Knows nothing of envs: ``observe(x, v)`` makes the state it acts on, the tuple of active
    tiles. All randomness (exploration and tie-breaking) comes from the ``rng`` passed in, drawn
    exactly as ``QLearner`` draws, so a seed fixes a run and the generator's state can be saved.

    The training loop, per episode::

        learner.begin_episode()
        state = learner.observe(*env.sensed_state())
        action = learner.act(state)
        while ...:
            reward, terminated, info = env.advance(action)
            next_state = learner.observe(*env.sensed_state())
            action = learner.learn(state, action, reward, next_state, terminated)  # None on termination
            state = next_state

    Weights are Python lists of floats, one per action, and the traces a dict per action from
    feature to trace, holding only the live ones (``TRACE_THRESHOLD``): a step reads 8 weights
    per action and updates a few hundred, which on lists and dicts costs less than numpy's
    per-call overhead, with the same float64 arithmetic. ``weights`` gives them as an array.
    """

    def __init__(self, config: SarsaLambdaConfig, rng: np.random.Generator, n_actions: int = 3):
        if isinstance(n_actions, bool) or int(n_actions) != n_actions or n_actions < 1:
            raise ValueError(f"n_actions must be an integer >= 1, got {n_actions!r}")
        self.config = config
        self.rng = rng
        self.coder = TileCoder(config.tilings, config.tiles)
        """The tile coding of the paper's box that ``observe`` applies."""
        self._n_actions = int(n_actions)
        self._step = config.alpha / config.tilings
        self._decay = config.gamma * config.lam
        self._weights = [[config.q_init / config.tilings] * self.coder.n_features for _ in range(self._n_actions)]
        self._traces: list[dict[int, float]] = [{} for _ in range(self._n_actions)]

    @property
    def n_actions(self) -> int:
        return self._n_actions

    @property
    def n_features(self) -> int:
        """Features per action: the tile coder's."""
        return self.coder.n_features

    @property
    def weights(self) -> np.ndarray:
        """The weights, (n_actions, n_features) float64: a copy, so changing it changes nothing here."""
        return np.array(self._weights, dtype=np.float64).reshape(self._n_actions, self.coder.n_features)

    @weights.setter
    def weights(self, table) -> None:
        table = np.asarray(table, dtype=np.float64)
        if table.shape != (self._n_actions, self.coder.n_features):
            raise ValueError(f"weights of shape {table.shape} do not fit {self._n_actions} actions x {self.coder.n_features} features")
        if not np.isfinite(table).all():
            raise ValueError("weights must be finite")
        self._weights = table.tolist()

    @property
    def traces(self) -> dict[tuple[int, int], float]:
        """The live eligibility traces, {(action, feature): trace}: a copy (the rest are 0)."""
        return {(a, f): z for a, traces in enumerate(self._traces) for f, z in traces.items()}

    # --- the interface of the training loop -----------------------------------------------
    def observe(self, x: float, v: float) -> tuple[int, ...]:
        """The state the learner acts on: the active tiles of (x, v), paper units."""
        return self.coder.tiles(x, v)

    def begin_episode(self) -> None:
        """Clear the traces: credit never flows back across an episode's start."""
        for traces in self._traces:
            traces.clear()

    def value(self, state: tuple[int, ...], action: int) -> float:
        """Q(state, action): the sum of ``action``'s weights over the active tiles."""
        return sum(map(self._weights[action].__getitem__, state))

    def values(self, state: tuple[int, ...]) -> list[float]:
        """Q(state, a) for every action."""
        return [sum(map(weights.__getitem__, state)) for weights in self._weights]

    def greedy(self, state: tuple[int, ...]) -> int:
        """An action of highest value in ``state``, ties broken uniformly at random."""
        row = self.values(state)
        best = max(row)
        if row.count(best) == 1:  # only a real tie draws from the generator
            return row.index(best)
        ties = [a for a, value in enumerate(row) if value == best]
        # The same draw as rng.choice(ties), without its conversion to an array (as QLearner).
        return ties[int(self.rng.integers(len(ties)))]

    def act(self, state: tuple[int, ...]) -> int:
        """Epsilon-greedy: greedy with probability 1 - epsilon, else uniform over all actions.
        With epsilon = 0 nothing is drawn for exploration."""
        epsilon = self.config.epsilon
        if epsilon > 0.0 and self.rng.random() < epsilon:
            return int(self.rng.integers(self._n_actions))
        return self.greedy(state)

    def learn(self, state: tuple[int, ...], action: int, reward: float, next_state: tuple[int, ...], terminated: bool) -> int | None:
        """The Sarsa(lambda) update for the transition; the next action, or None on termination.

        Unless ``terminated``, chooses A' = ``act(next_state)`` (with the weights before this
        update, as the book's box does), bootstraps on gamma Q(S', A') and returns A' for the
        loop to take. On termination the target is the reward alone (the goal's future value is
        0), the traces are cleared and it returns None. A truncated step is not terminated: it
        bootstraps, since the time limit is not part of the task.
        """
        weights, traces = self._weights, self._traces
        taken = traces[action]
        for f in state:
            taken[f] = 1.0  # replacing: a revisited feature's trace is 1, never more
        if self.config.clear_other_actions:
            for other, other_traces in enumerate(traces):
                if other != action and other_traces:
                    for f in state:
                        other_traces.pop(f, None)
        delta = reward - sum(map(weights[action].__getitem__, state))
        if terminated:
            next_action = None
        else:
            next_action = self.act(next_state)
            delta += self.config.gamma * sum(map(weights[next_action].__getitem__, next_state))
        step, decay = self._step * delta, self._decay
        for a, action_traces in enumerate(traces):
            if not action_traces:
                continue
            action_weights = weights[a]
            for f, z in action_traces.items():
                action_weights[f] += step * z
            if not terminated:
                traces[a] = {f: z * decay for f, z in action_traces.items() if z * decay >= TRACE_THRESHOLD}
        if terminated:
            self.begin_episode()
        return next_action

    def table(self, grid) -> np.ndarray:
        """Q at the centres of ``grid``'s cells, numbered as the grid numbers them (as QLearner.table)."""
        return self.q_table(*grid.centres())

    def q_table(self, centres_x, centres_v) -> np.ndarray:
        """Q at each cell centre of a grid, (len(centres_x) * len(centres_v), n_actions) float64.

        Cell ``ix * nv + iv`` is (centres_x[ix], centres_v[iv]), as ``grid.PaperGrid`` numbers
        its cells (``PaperGrid.centres()`` gives its centres), so what draws or evaluates a
        Q-table can take this learner's values.
        """
        xs, vs = [float(x) for x in np.ravel(centres_x)], [float(v) for v in np.ravel(centres_v)]
        rows = [self.values(self.coder.tiles(x, v)) for x in xs for v in vs]
        return np.array(rows, dtype=np.float64).reshape(len(xs) * len(vs), self._n_actions)

    # --- persistence ----------------------------------------------------------------------
    def save(self, path: str | os.PathLike, metadata: dict[str, Any]) -> None:
        """Write the weights, hyperparameters, generator state and ``metadata`` to ``path`` (.npz).

        Written atomically (``files.write_atomic``); plain arrays and JSON text, so loading needs
        no pickle. The traces are not saved: save between episodes, where ``begin_episode``
        clears them anyway (a learner loaded mid-episode starts its traces afresh).
        """
        header = {"format_version": FORMAT_VERSION, "learner": LEARNER, "hyperparameters": asdict(self.config), "metadata": metadata}
        saved.save(path, {"weights": self.weights}, header, self.rng)

    @classmethod
    def load(cls, path: str | os.PathLike) -> tuple[SarsaLambda, dict[str, Any]]:
        """The learner saved at ``path`` (generator state included) and its metadata.

        Raises ValueError with a one-line reason when the file is not a whole saved learner: not
        a zip, truncated, a member whose CRC fails (a flipped bit), another learner's file,
        weights of the wrong shape for its tilings or with non-finite values, or a header that
        does not say what this version writes.
        """
        arrays, header, rng_state = saved.load(path, "Sarsa(lambda) learner", FORMAT_VERSION, members=("weights",))
        weights = arrays["weights"]
        if header.get("learner") != LEARNER:
            raise ValueError(f"{path} holds a {header.get('learner')!r} learner, not {LEARNER!r}")
        if weights.ndim != 2 or weights.dtype.kind != "f" or not np.isfinite(weights).all():
            raise ValueError(f"{path} holds no weights of finite values (shape {weights.shape}, dtype {weights.dtype})")
        rng = saved.generator(path, rng_state)
        try:
            config = SarsaLambdaConfig(**header["hyperparameters"])
            n_features = TileCoder(config.tilings, config.tiles).n_features
        except (KeyError, TypeError, ValueError) as err:
            raise ValueError(f"{path} has a damaged header: {err}") from None
        metadata = saved.metadata(path, header)
        if weights.shape[0] < 1 or weights.shape[1] != n_features:
            raise ValueError(f"{path} holds weights of shape {weights.shape}, but {config.tilings} tilings of "
                             f"{config.tiles} x {config.tiles} tiles need {n_features} features for each action")
        learner = cls(config, rng, n_actions=weights.shape[0])
        learner.weights = weights
        return learner, metadata

