"""The Q-learner: equation (2) on hand-made transitions, its policy, and its saved tables."""

from __future__ import annotations

import numpy as np
import pytest

from selfrescue_mj.learners.q_learning import QLearner, QLearningConfig


def learner(rows: dict[int, list[float]] | None = None, **config) -> QLearner:
    """A 4-state learner, its rows set from ``rows`` (the rest at q_init)."""
    agent = QLearner(4, 3, QLearningConfig(**config), np.random.default_rng(0))
    if rows:
        q = agent.q
        for state, values in rows.items():
            q[state] = values
        agent.q = q
    return agent


def test_update_is_equation_2():
    agent = learner({1: [1.0, 3.0, 2.0], 0: [0.0, 0.0, 4.0]}, alpha=0.5, gamma=0.95)
    agent.update(0, 2, reward=-1.0, next_state=1, terminated=False)
    assert agent.q[0, 2] == pytest.approx(0.5 * 4.0 + 0.5 * (-1.0 + 0.95 * 3.0))


def test_no_bootstrap_on_termination():
    agent = learner({1: [100.0] * 3}, alpha=0.5, gamma=0.95)
    agent.update(0, 0, reward=2.0, next_state=1, terminated=True)
    assert agent.q[0, 0] == pytest.approx(0.5 * 2.0)


def test_alpha_one_replaces_the_value():
    agent = learner({0: [0.0, 7.0, 0.0], 3: [0.0, -2.0, 4.0]}, alpha=1.0, gamma=0.5)
    agent.update(0, 1, reward=1.0, next_state=3, terminated=False)
    assert agent.q[0, 1] == pytest.approx(1.0 + 0.5 * 4.0)


def test_greedy_breaks_ties_at_random_and_never_picks_a_worse_action():
    agent = learner({0: [1.0, 1.0, 0.0], 2: [0.0, 0.0, 0.5]})
    picks = [agent.greedy(0) for _ in range(400)]
    assert set(picks) == {0, 1}
    assert 150 < picks.count(0) < 250
    assert {agent.greedy(2) for _ in range(50)} == {2}


def test_epsilon_explores_uniformly_and_zero_epsilon_is_greedy():
    agent = learner({0: [0.0, 0.0, 9.0]}, epsilon=1.0)
    counts = np.bincount([agent.act(0) for _ in range(3000)], minlength=3)
    assert all(900 < c < 1100 for c in counts)
    greedy = learner({0: [0.0, 0.0, 9.0]}, epsilon=0.0)
    assert {greedy.act(0) for _ in range(100)} == {2}


@pytest.mark.parametrize("bad", [{"alpha": 0.0}, {"alpha": 1.5}, {"gamma": -0.1}, {"gamma": 1.01}, {"epsilon": 2.0}])
def test_hyperparameters_out_of_range_are_refused(bad):
    with pytest.raises(ValueError, match=next(iter(bad))):
        QLearningConfig(**bad)


def test_save_load_round_trip_keeps_table_config_generator_and_metadata(tmp_path):
    agent = QLearner(6, 3, QLearningConfig(alpha=0.3, gamma=0.9, epsilon=0.2, q_init=1.5), np.random.default_rng(42))
    agent.q = np.random.default_rng(1).normal(size=agent.q.shape)
    agent.rng.random(17)
    meta = {"env_id": "selfrescue_mj/PaperMountainCar-v0", "bins": [2, 3], "seed": 42}
    agent.save(tmp_path / "q.npz", meta)
    loaded, loaded_meta = QLearner.load(tmp_path / "q.npz")
    np.testing.assert_array_equal(loaded.q, agent.q)
    assert loaded.config == agent.config and loaded_meta == meta
    assert loaded.rng.random() == agent.rng.random()  # the generator continues where it was
    assert [p.name for p in tmp_path.iterdir()] == ["q.npz"]  # no temporary file left behind


def test_load_refuses_pickles_and_non_tables(tmp_path):
    np.save(tmp_path / "obj.npy", np.array([{"a": 1}], dtype=object), allow_pickle=True)
    np.savez(tmp_path / "pickled.npz", q=np.array([{"a": 1}], dtype=object), header=np.array("{}"))
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    for name in ("pickled.npz", "junk.npz", "missing.npz"):
        with pytest.raises(ValueError, match="is not a saved Q-table"):
            QLearner.load(tmp_path / name)


def test_the_table_is_a_copy_out_and_is_checked_in():
    agent = learner({0: [1.0, 2.0, 3.0]})
    table = agent.q
    table[0] = 99.0
    assert agent.q[0].tolist() == [1.0, 2.0, 3.0]  # changing the copy changes nothing
    with pytest.raises(ValueError, match="does not fit"):
        agent.q = np.zeros((5, 3))


def test_ties_draw_as_numpy_choice_does_so_a_seed_gives_the_papers_runs():
    # The learner breaks ties with rng.integers(k) over the tied actions; numpy's rng.choice over
    # the same list draws the same number, so runs match the earlier numpy implementation.
    for k, row in ((2, [1.0, 1.0, 0.0]), (3, [0.5, 0.5, 0.5])):
        agent = learner({0: row})
        reference = np.random.default_rng(0)
        ties = [a for a, q in enumerate(row) if q == max(row)]
        assert len(ties) == k
        assert [agent.greedy(0) for _ in range(300)] == [int(reference.choice(ties)) for _ in range(300)]
