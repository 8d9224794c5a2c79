"""Sarsa(lambda) with tile coding: the tile coder, the update on hand-made transitions, its policy, its saved learners, and the book's learning curves."""

from __future__ import annotations

import json
import math
import re
import zipfile

import gymnasium as gym
import numpy as np
import pytest

import selfrescue_mj  # noqa: F401  (registers the envs)
from selfrescue_mj.core.grid import PaperGrid
from selfrescue_mj.core.terrain import V_MAX, X_GOAL, X_MIN
from selfrescue_mj.learners.q_learning import QLearner, QLearningConfig
from selfrescue_mj.learners.sarsa_lambda import TRACE_THRESHOLD, SarsaLambda, SarsaLambdaConfig
from selfrescue_mj.learners.tile_coding import TileCoder

ENV_ID = "selfrescue_mj/PaperMountainCar-v0"
BOOK_STARTS = {"low": -0.6, "high": -0.4}
"""Example 10.1's starts: x uniform in [-0.6, -0.4), at rest."""
STEP_CAP = 20_000
"""A bound on an episode in the learning-curve tests, which the book's episodes never reach (its
first ones take about 1000 to 1500 steps): a broken learner fails instead of hanging."""


# --- the tile coder ------------------------------------------------------------------------------
def box_points(n: int = 400, seed: int = 0) -> list[tuple[float, float]]:
    """Random points of the paper's box, its corners and edge midpoints."""
    rng = np.random.default_rng(seed)
    xs, vs = rng.uniform(X_MIN, X_GOAL, n), rng.uniform(-V_MAX, V_MAX, n)
    edges = [(x, v) for x in (X_MIN, (X_MIN + X_GOAL) / 2, X_GOAL) for v in (-V_MAX, 0.0, V_MAX)]
    return [(float(x), float(v)) for x, v in zip(xs, vs, strict=True)] + edges


@pytest.mark.parametrize("tilings, tiles", [(8, 8), (4, 3), (1, 1), (16, 10)])
def test_every_point_activates_one_distinct_feature_per_tiling(tilings, tiles):
    coder = TileCoder(tilings, tiles)
    assert coder.n_features == tilings * (tiles + 1) ** 2
    per_tiling = (tiles + 1) ** 2
    for x, v in box_points():
        features = coder.tiles(x, v)
        assert isinstance(features, tuple) and len(features) == tilings and len(set(features)) == tilings
        assert all(type(f) is int and 0 <= f < coder.n_features for f in features)
        assert [f // per_tiling for f in features] == list(range(tilings))  # one per tiling, in order


def test_the_tiles_are_those_of_suttons_tiles3_over_the_box():
    # tiles3 (the book's footnote to Example 10.1) quantizes each scaled float to 1/tilings of a
    # tile, q = floor(f * tilings), and gives tiling i the coordinates ((q_x + i) // tilings,
    # (q_v + 3i) // tilings), then hashes them. Over box-relative floats the coder's features
    # must partition the box exactly as those coordinates do, tiling by tiling.
    coder = TileCoder()
    seen: dict[tuple[int, int, int], int] = {}
    for x, v in box_points(3000, seed=1):
        fx, fv = 8 * (x - X_MIN) / (X_GOAL - X_MIN), 8 * (v + V_MAX) / (2 * V_MAX)
        qx, qv = math.floor(fx * 8), math.floor(fv * 8)
        for i, feature in enumerate(coder.tiles(x, v)):
            coords = (i, (qx + i) // 8, (qv + 3 * i) // 8)
            assert seen.setdefault(coords, feature) == feature
    assert len(set(seen.values())) == len(seen)  # one feature per tiles3 tile, and back


def test_nearby_points_share_most_tiles_and_far_points_none():
    coder = TileCoder()
    width_x, width_v = (X_GOAL - X_MIN) / 8, 2 * V_MAX / 8
    quantum_x, quantum_v = width_x / 8, width_v / 8
    x, v = X_MIN + 3.5 * quantum_x + 2 * width_x, -V_MAX + 4.5 * quantum_v + 3 * width_v  # mid-quantum: no edge nearby
    here = set(coder.tiles(x, v))
    for k in range(9):  # k quanta away along one dimension: exactly k tilings change their tile
        assert len(here & set(coder.tiles(x + k * quantum_x, v))) == 8 - k
        assert len(here & set(coder.tiles(x, v + k * quantum_v))) == 8 - k
    assert len(here & set(coder.tiles(x + 0.1 * width_x, v - 0.1 * width_v))) >= 6
    assert not here & set(coder.tiles(x + 1.01 * width_x, v))  # beyond a tile's width: nothing shared
    assert not here & set(coder.tiles(x, v - 1.01 * width_v))
    assert not here & set(coder.tiles(X_GOAL, V_MAX))


def test_the_offsets_are_asymmetric():
    coder = TileCoder()
    offsets = coder.offsets
    assert offsets[0] == (0.0, 0.0) and offsets[1] == (1 / 8, 3 / 8)  # displacement (1, 3), not (1, 1)
    assert offsets[3] == (3 / 8, 1 / 8)  # 9/8 mod 1
    assert sorted(o[0] for o in offsets) == sorted(o[1] for o in offsets) == [i / 8 for i in range(8)]
    # Behaviourally: stepping a quantum at a time across a tile, along x and then along v, the
    # tilings change tile in different orders (uniform offsets would give the same order, which
    # is what stretches their generalization along the diagonal).
    x0, v0 = X_MIN + 2.55 * (X_GOAL - X_MIN) / 8, -V_MAX + 3.55 * 2 * V_MAX / 8
    qx, qv = (X_GOAL - X_MIN) / 64, 2 * V_MAX / 64

    def order(dx, dv):
        changed = []
        for k in range(8):
            before, after = coder.tiles(x0 + k * dx, v0 + k * dv), coder.tiles(x0 + (k + 1) * dx, v0 + (k + 1) * dv)
            changed.append([i for i in range(8) if before[i] != after[i]])
        return changed

    along_x, along_v = order(qx, 0.0), order(0.0, qv)
    assert all(len(c) == 1 for c in along_x + along_v)
    assert along_x != along_v
    assert next(k for k, c in enumerate(along_x) if c == [1]) != next(k for k, c in enumerate(along_v) if c == [1])


def test_states_outside_the_box_are_clipped_to_its_edge():
    coder = TileCoder()
    assert coder.tiles(-5.0, 0.01) == coder.tiles(X_MIN, 0.01)
    assert coder.tiles(0.2, 1.0) == coder.tiles(0.2, V_MAX)
    assert coder.tiles(math.inf, -math.inf) == coder.tiles(X_GOAL, -V_MAX)
    assert coder.tiles(X_MIN - 1e-12, 0.0) == coder.tiles(X_MIN, 0.0)
    with pytest.raises(ValueError):
        coder.tiles(math.nan, 0.0)


@pytest.mark.parametrize("kwargs, message", [
    ({"tilings": 0}, "tilings"), ({"tiles": 2.5}, "tiles"), ({"tilings": True}, "tilings"),
    ({"low": (0.5, -0.07), "high": (0.5, 0.07)}, "low < high"), ({"tilings": 10_000, "tiles": 100}, "more than"),
])
def test_the_coder_refuses_bad_sizes(kwargs, message):
    with pytest.raises(ValueError, match=message):
        TileCoder(**kwargs)


# --- the learner on hand-made transitions -----------------------------------------------------------
# Two tilings of 2 x 2 tiles: 18 features per action, tiling 0 owns features 0-8 and tiling 1 9-17.
# The learner takes any tuple of one feature per tiling as a state.
S0, S1, S2 = (0, 9), (1, 10), (0, 11)
"""Hand-made states: S2 shares its first feature with S0."""


def small(weights: dict[tuple[int, int], float] | None = None, seed: int = 0, **config) -> SarsaLambda:
    """A learner of 2 tilings of 2 x 2, its weights set from {(action, feature): w} (the rest 0)."""
    config = {"alpha": 0.5, "lam": 0.8, "gamma": 0.9, "tilings": 2, "tiles": 2, **config}
    learner = SarsaLambda(SarsaLambdaConfig(**config), np.random.default_rng(seed))
    if weights:
        table = learner.weights
        for (a, f), w in weights.items():
            table[a, f] = w
        learner.weights = table
    return learner


def test_one_step_is_the_books_update_with_replacing_traces():
    learner = small({(0, 1): 2.0, (0, 10): 1.0, (2, 0): 0.5, (1, 1): 0.25})  # greedy in S1: action 0
    before = learner.weights
    assert learner.learn(S0, 2, -1.0, S1, terminated=False) == 0
    delta = -1.0 + 0.9 * (2.0 + 1.0) - (0.5 + 0.0)
    change = learner.weights - before
    assert change[2, 0] == pytest.approx(0.5 / 2 * delta) and change[2, 9] == pytest.approx(0.5 / 2 * delta)
    assert np.count_nonzero(change) == 2  # only the features of (S0, A) had a trace
    assert learner.traces == pytest.approx({(2, 0): 0.9 * 0.8, (2, 9): 0.9 * 0.8})  # set to 1, then decayed


def test_traces_are_replaced_cleared_for_the_other_actions_and_decayed():
    learner = small({(2, 0): 5.0, (2, 9): 5.0}, clear_other_actions=True)  # action 2 greedy wherever feature 0 or 9 is active
    decay = 0.9 * 0.8
    assert learner.learn(S0, 2, -1.0, S1, terminated=False) is not None
    learner.learn(S1, 1, -1.0, S2, terminated=False)
    assert learner.traces == pytest.approx({(2, 0): decay**2, (2, 9): decay**2, (1, 1): decay, (1, 10): decay})
    learner.learn(S2, 2, -1.0, S0, terminated=False)  # feature 0 again under action 2: replaced by 1, not 1 + decay**2
    assert learner.traces == pytest.approx({(2, 0): decay, (2, 9): decay**3, (2, 11): decay, (1, 1): decay**2, (1, 10): decay**2})
    learner.learn(S1, 0, -1.0, S2, terminated=False)  # S1's features under actions 1 and 2 cleared
    assert learner.traces == pytest.approx({(0, 1): decay, (0, 10): decay, (2, 0): decay**2, (2, 9): decay**4, (2, 11): decay**2})

    keeping = small({(2, 0): 5.0, (2, 9): 5.0}, clear_other_actions=False)  # the box's plain replacing traces
    keeping.learn(S0, 2, -1.0, S1, terminated=False)
    keeping.learn(S0, 1, -1.0, S1, terminated=False)
    assert keeping.traces == pytest.approx({(2, 0): decay**2, (2, 9): decay**2, (1, 0): decay, (1, 9): decay})


def dense_reference(transitions, config: SarsaLambdaConfig, n_features: int) -> list[np.ndarray]:
    """The book's box (section 12.7) written densely with numpy, one trace vector per action: the
    weights after each of ``transitions`` (state, action, reward, next_state, terminated, next_action)."""
    w = np.full((3, n_features), config.q_init / config.tilings)
    z = np.zeros_like(w)
    step = config.alpha / config.tilings
    out = []
    for state, action, reward, next_state, terminated, next_action in transitions:
        idx = list(state)
        delta = reward - w[action, idx].sum()
        if config.clear_other_actions:
            z[:, idx] = 0.0
        z[action, idx] = 1.0
        if not terminated:
            delta += config.gamma * w[next_action, list(next_state)].sum()
        w += step * delta * z
        z = np.zeros_like(z) if terminated else config.gamma * config.lam * z
        out.append(w.copy())
    return out


@pytest.mark.parametrize("clear", [True, False])
def test_many_steps_match_a_dense_reference_of_the_books_box(clear):
    # 30 steps at gamma lambda = 0.9: the oldest trace is 0.9**29 = 0.047 > TRACE_THRESHOLD, so
    # pruning plays no part and the sparse traces must give the dense box's weights.
    rng = np.random.default_rng(7)
    learner = small(seed=3, alpha=0.7, lam=0.9, gamma=1.0, q_init=-2.0, epsilon=0.5, clear_other_actions=clear)
    states = [(int(rng.integers(3)), 9 + int(rng.integers(3))) for _ in range(31)]  # few states: revisits
    transitions, weights = [], []
    action = learner.act(states[0])
    for t in range(30):
        reward, terminated = float(rng.normal()), t == 29
        next_action = learner.learn(states[t], action, reward, states[t + 1], terminated)
        transitions.append((states[t], action, reward, states[t + 1], terminated, next_action))
        weights.append(learner.weights)
        action = next_action
    assert action is None and not learner.traces
    assert len({tr[1] for tr in transitions}) == 3  # every action taken
    for ours, reference in zip(weights, dense_reference(transitions, learner.config, learner.n_features), strict=True):
        np.testing.assert_allclose(ours, reference, rtol=0, atol=1e-12)


def test_traces_below_the_threshold_are_dropped():
    learner = small(lam=0.5, gamma=1.0)
    learner.learn(S0, 2, -1.0, S1, terminated=False)
    steps = 1
    while (2, 0) in learner.traces:
        assert learner.traces[(2, 0)] == pytest.approx(0.5**steps) and 0.5**steps >= TRACE_THRESHOLD
        learner.learn(S1, 1, -1.0, S1, terminated=False)
        steps += 1
    assert 0.5**steps < TRACE_THRESHOLD <= 0.5 ** (steps - 1)
    assert {f for _, f in learner.traces} <= set(S1)  # only the state revisited keeps traces


def test_no_bootstrap_on_termination_and_the_traces_end_with_the_episode():
    learner = small({(a, f): 100.0 for a in range(3) for f in S1} | {(1, 0): 1.0, (1, 9): 1.0})
    learner.learn(S2, 2, -1.0, S0, terminated=False)  # a trace on (2, 0) and (2, 11)
    before, state = learner.weights, learner.rng.bit_generator.state
    assert learner.learn(S0, 1, 2.0, S1, terminated=True) is None
    delta = 2.0 - (1.0 + 1.0)  # the reward alone: S1's values of 300 play no part
    change = learner.weights - before
    assert change[1, 0] == pytest.approx(0.25 * delta) and change[1, 9] == pytest.approx(0.25 * delta)
    assert change[2, 11] == pytest.approx(0.25 * delta * 0.72)
    assert not learner.traces and learner.rng.bit_generator.state == state  # no next action drawn


def test_a_truncated_step_bootstraps():
    learner = small({(0, 1): 3.0})
    learner.learn(S0, 2, -1.0, S1, terminated=False)  # not terminated: the time limit is no part of the task
    assert learner.weights[2, 0] == pytest.approx(0.25 * (-1.0 + 0.9 * 3.0))


def test_begin_episode_clears_the_traces():
    learner = small()
    learner.learn(S0, 2, -1.0, S1, terminated=False)
    assert learner.traces
    learner.begin_episode()
    assert not learner.traces


def test_greedy_breaks_ties_as_numpy_choice_does_and_draws_nothing_without_a_tie():
    learner = small()  # every value 0: a three-way tie
    reference = np.random.default_rng(0)
    assert [learner.greedy(S0) for _ in range(200)] == [int(reference.choice([0, 1, 2])) for _ in range(200)]
    two = small({(0, 1): 1.0, (2, 1): 1.0}, seed=5)
    reference = np.random.default_rng(5)
    picks = [two.greedy(S1) for _ in range(200)]
    assert picks == [int(reference.choice([0, 2])) for _ in range(200)] and set(picks) == {0, 2}
    one = small({(1, 10): 0.5})
    state = one.rng.bit_generator.state
    assert {one.greedy(S1) for _ in range(50)} == {1} and one.rng.bit_generator.state == state


def test_epsilon_explores_uniformly_and_zero_epsilon_draws_nothing():
    explorer = small({(2, 0): 9.0}, epsilon=1.0)
    counts = np.bincount([explorer.act(S0) for _ in range(3000)], minlength=3)
    assert all(900 < c < 1100 for c in counts)
    greedy = small({(2, 0): 9.0}, epsilon=0.0)
    state = greedy.rng.bit_generator.state
    assert {greedy.act(S0) for _ in range(100)} == {2} and greedy.rng.bit_generator.state == state


@pytest.mark.parametrize("bad", [{"alpha": 0.0}, {"alpha": 2.0}, {"lam": 1.5}, {"gamma": -0.1}, {"epsilon": 2.0},
                                 {"q_init": math.inf}, {"tilings": 0}, {"tiles": 8.0}, {"clear_other_actions": 1}])
def test_hyperparameters_out_of_range_are_refused(bad):
    with pytest.raises(ValueError, match=next(iter(bad))):
        SarsaLambdaConfig(**bad)


def test_defaults_are_the_books_mountain_car():
    config = SarsaLambdaConfig()
    assert (config.alpha, config.lam, config.gamma, config.epsilon, config.q_init, config.tilings, config.tiles) == (1.5, 0.9, 1.0, 0.0, 0.0, 8, 8)
    learner = SarsaLambda(config, np.random.default_rng(0))
    assert learner.n_actions == 3 and learner.n_features == 8 * 81 and learner.weights.shape == (3, 648)


def test_observe_values_and_the_q_table_on_a_grid():
    learner = SarsaLambda(SarsaLambdaConfig(q_init=-3.0), np.random.default_rng(0))
    state = learner.observe(-0.5, 0.01)
    assert state == learner.coder.tiles(-0.5, 0.01)
    assert learner.values(state) == pytest.approx([-3.0] * 3) and learner.value(state, 1) == pytest.approx(-3.0)
    table = learner.weights
    table[2, list(state)] = 1.0  # Q(state, push right) = 8
    learner.weights = table
    grid = PaperGrid((5, 4))
    cx, cv = grid.centres()
    q = learner.q_table(cx, cv)
    assert q.shape == (grid.n, 3)
    for cell in range(grid.n):
        ix, iv = grid.cell_index(cell)
        assert q[cell].tolist() == pytest.approx(learner.values(learner.observe(float(cx[ix]), float(cv[iv]))))
    assert q[grid.cell(-0.5, 0.01), 2] > q[grid.cell(0.4, -0.06), 2]


def test_the_weights_are_a_copy_out_and_are_checked_in():
    learner = small()
    table = learner.weights
    table[:] = 99.0
    assert not learner.weights.any()
    with pytest.raises(ValueError, match="do not fit"):
        learner.weights = np.zeros((3, 17))
    with pytest.raises(ValueError, match="finite"):
        learner.weights = np.full((3, 18), np.nan)


# --- saved learners -------------------------------------------------------------------------------
def saved(tmp_path, name: str = "sarsa.npz") -> tuple[SarsaLambda, dict]:
    learner = SarsaLambda(SarsaLambdaConfig(alpha=0.8, lam=0.7, gamma=0.99, epsilon=0.1, q_init=1.5, tilings=4, tiles=5),
                          np.random.default_rng(42))
    learner.weights = np.random.default_rng(1).normal(size=learner.weights.shape)
    learner.rng.random(17)
    meta = {"env_id": ENV_ID, "seed": 42, "learner": "sarsa"}
    learner.save(tmp_path / name, meta)
    return learner, meta


def test_save_load_round_trip_keeps_weights_config_generator_and_metadata(tmp_path):
    learner, meta = saved(tmp_path)
    loaded, loaded_meta = SarsaLambda.load(tmp_path / "sarsa.npz")
    np.testing.assert_array_equal(loaded.weights, learner.weights)
    assert loaded.config == learner.config and loaded_meta == meta
    assert loaded.rng.random() == learner.rng.random()  # the generator continues where it was
    state = learner.observe(-0.3, 0.02)
    assert loaded.values(state) == learner.values(state)
    assert [p.name for p in tmp_path.iterdir()] == ["sarsa.npz"]  # no temporary file left behind


def _damage(path, how: str) -> None:
    data = bytearray(path.read_bytes())
    if how == "truncated":
        path.write_bytes(bytes(data[: len(data) // 2]))
    else:  # a bit flipped inside the weights' member
        info = zipfile.ZipFile(path).getinfo("weights.npy")
        data[info.header_offset + 30 + len(info.filename) + 200] ^= 0x10
        path.write_bytes(bytes(data))


def rewrite(path, **changes) -> None:
    """Rewrite a saved learner with some of its members replaced."""
    with np.load(path) as data:
        arrays = {key: data[key] for key in data.files}
    arrays.update(changes)
    np.savez(path, **arrays)


@pytest.mark.parametrize("damage, message", [
    ("truncated", "is not a saved Sarsa(lambda) learner"),
    ("bit flipped", "is not a saved Sarsa(lambda) learner"),
    ("junk", "is not a saved Sarsa(lambda) learner"),
    ("missing", "is not a saved Sarsa(lambda) learner"),
    ("a Q-table", "is not a saved Sarsa(lambda) learner"),
    ("pickled", "is not a saved Sarsa(lambda) learner"),
    ("wrong shape", "4 tilings of 5 x 5 tiles need 144 features for each action"),
    ("not finite", "no weights of finite values"),
    ("other version", "format version 7"),
    ("other learner", "'q_learning' learner"),
    ("bad hyperparameters", "damaged header"),
    ("bad generator", "unknown random generator"),
])
def test_load_refuses_damaged_files_in_one_line(tmp_path, damage, message):
    path = tmp_path / "sarsa.npz"
    saved(tmp_path)
    header = json.loads(str(np.load(path)["header"]))
    if damage in ("truncated", "bit flipped"):
        _damage(path, damage)
    elif damage == "junk":
        path.write_bytes(b"not a zip")
    elif damage == "missing":
        path.unlink()
    elif damage == "a Q-table":
        QLearner(4, 3, QLearningConfig(), np.random.default_rng(0)).save(path, {})
    elif damage == "pickled":
        np.savez(path, weights=np.array([{"a": 1}], dtype=object), header=np.array("{}"), rng_state=np.array("{}"))
    elif damage == "wrong shape":
        rewrite(path, weights=np.zeros((3, 17)))
    elif damage == "not finite":
        rewrite(path, weights=np.full((3, 144), np.inf))
    elif damage == "other version":
        rewrite(path, header=np.array(json.dumps({**header, "format_version": 7})))
    elif damage == "other learner":
        rewrite(path, header=np.array(json.dumps({**header, "learner": "q_learning"})))
    elif damage == "bad hyperparameters":
        rewrite(path, header=np.array(json.dumps({**header, "hyperparameters": {**header["hyperparameters"], "alpha": 5.0}})))
    elif damage == "bad generator":
        rewrite(path, rng_state=np.array(json.dumps({"bit_generator": "os.system"})))
    with pytest.raises(ValueError, match=re.escape(message)) as err:
        SarsaLambda.load(path)
    assert "\n" not in str(err.value)


# --- the book's learning curves ---------------------------------------------------------------------
def learning_curve(config: SarsaLambdaConfig, seed: int, episodes: int) -> list[int]:
    """Steps per episode of one run on the book's mountain car, as the training loop will drive it.

    PaperMountainCar-v0 is the book's task (equation (1) with its bounds, the inelastic wall, the
    goal at x = 0.5) with the standard reward, -1 per step but 0 on the step that reaches the
    goal where the book gives -1 there too: the same ranking of policies. The starts are
    Example 10.1's. The learner's and the env's generators are seeded with ``seed``.
    """
    env = gym.make(ENV_ID, reward="standard")
    base = env.unwrapped
    learner = SarsaLambda(config, np.random.default_rng(seed))
    curve = []
    for episode in range(episodes):
        base.reset(seed=seed if episode == 0 else None, options=BOOK_STARTS)
        learner.begin_episode()
        state = learner.observe(*base.paper_state())
        action = learner.act(state)
        steps, terminated = 0, False
        while not terminated and steps < STEP_CAP:
            reward, terminated, _ = base.advance(action)
            next_state = learner.observe(*base.paper_state())
            action = learner.learn(state, action, reward, next_state, terminated)
            state = next_state
            steps += 1
        assert terminated, f"run {seed} episode {episode} did not reach the goal in {STEP_CAP} steps"
        curve.append(steps)
    env.close()
    return curve


FIGURE_12_10_RUNS = 20
"""Runs per curve in the Figure 12.10 test (about 2 s each here); the book averages 100."""
FIGURE_10_2_RUNS = 10
"""Runs in the Figure 10.2 test, of 300 episodes (about 5 s here); the book averages 100 of 500."""


@pytest.mark.slow
@pytest.mark.parametrize("clear, low, high", [(False, 176.0, 205.0), (True, 195.0, 211.0)])
def test_early_performance_is_figure_12_10s(clear, low, high):
    """Sutton & Barto (2nd ed.), Figure 12.10 (left): Sarsa(lambda) with replacing traces on
    Mountain Car, steps per episode averaged over the first 50 episodes and 100 runs against
    alpha x number of tilings (8), for lambda = 0, 0.68, 0.84, 0.92, 0.96, 0.98, 0.99: about 200
    for lambda near 0.9 (its curves for 0.84 and 0.92) at their best step size, near alpha x 8
    = 1.5.

    Here the book's settings: lambda 0.9, alpha 1.5 (1.5/8 per tiling), 8 tilings of 8 x 8,
    epsilon 0, Q 0, gamma 1, Example 10.1's starts; 20 runs of 50 episodes, seeds 0-19. Over 30
    runs (seeds 0-29) this code measures 187.1 mean steps per episode (the runs' standard
    deviation 10.3) with the box's plain replacing traces, and 202.9 (7.4) with the other
    actions' traces cleared, which learns a little slower. A 20-run
    mean has a standard error of 2.3 and 1.7, so the bounds are the 30-run means +- 5 of those
    (the first widened up to the figure's 200); seeds 0-19 give 188.7 and 203.4. The curve must
    also have the figure's shape: a long first episode (849 and 1052 steps on average over the
    30 runs; Example 10.1's first episode is still circling the valley at step 428), falling
    to about 130 over episodes 41-50.
    """
    config = SarsaLambdaConfig(alpha=1.5, lam=0.9, gamma=1.0, epsilon=0.0, q_init=0.0, tilings=8, tiles=8, clear_other_actions=clear)
    curves = np.array([learning_curve(config, seed, 50) for seed in range(FIGURE_12_10_RUNS)])
    mean = curves.mean()
    assert low <= mean <= high, f"mean steps per episode over the first 50 episodes {mean:.1f}, expected {low}-{high}"
    assert 500 <= curves[:, 0].mean() <= 2000  # the optimistic start explores for a long first episode
    assert 100 <= curves[:, -10:].mean() <= 170


@pytest.mark.slow
def test_one_step_sarsa_learns_as_in_figure_10_2():
    """Sutton & Barto (2nd ed.), Figure 10.2: one-step semi-gradient Sarsa (lambda = 0 here) on
    Mountain Car, steps per episode (log scale) over 500 episodes, averaged over 100 runs, for
    alpha = 0.1/8, 0.2/8 and 0.5/8, 0.5/8 learning fastest: about 1000 or more in the first
    episodes, falling to about 120-200 from episode 100 to 500.

    Here alpha 0.5/8, 10 runs of 300 episodes. Over 30 runs of 500 this code measures a first
    episode of 1502 steps on average (runs' standard deviation 473), 282.0 steps per episode
    over episodes 1-50 (4.9), 146.9 over 51-100, 131.7 over 101-300 (2.7) and about 118 over
    episodes 481-500; at 0.2/8 and 0.1/8 (10 runs) the first episodes take 2514 and 3326 steps
    and episodes 101-500 137 and 153 (125 at 0.5/8): the figure's order. The bounds leave
    5 standard errors of a 10-run mean around those measurements (more for the first episode,
    whose bound is the figure's "about 1000"), inside the figure's ranges; seeds 0-9 give
    1471, 283.0 and 131.3.
    """
    config = SarsaLambdaConfig(alpha=0.5, lam=0.0)
    curves = np.array([learning_curve(config, seed, 300) for seed in range(FIGURE_10_2_RUNS)])
    assert curves[:, 0].mean() >= 800
    assert 274 <= curves[:, :50].mean() <= 290
    assert 127 <= curves[:, 100:].mean() <= 137
    assert curves[:, 250:].mean() < curves[:, 50:100].mean()  # still improving, as the figure's curve
