"""Equation (4)'s two readings: ``heuristic_geq`` (">= 0") differs from ``heuristic`` ("> 0") exactly where the product (x' - x) * u is zero, and every layer accepts it."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from selfrescue_mj.core.rewards import REWARDS
from selfrescue_mj.core.terrain import X_MIN
from selfrescue_mj.envs import PAPER_ENV_ID
from selfrescue_mj.training import compiled
from selfrescue_mj.training.config import TrainConfig

strict, geq = REWARDS["heuristic"], REWARDS["heuristic_geq"]

# (x, v, u, x_next, v_next, strict, geq, why)
ZERO_PRODUCT = [
    (-0.5, 0.01, 0, -0.49, 0.01, -1.0, 2.0, "coasting while moving right"),
    (-0.5, -0.01, 0, -0.51, -0.01, -1.0, 1.0, "coasting while moving left"),
    (-0.5, 0.0, 0, -0.5, 0.0, -1.0, 2.0, "coasting at rest"),
    (X_MIN, 0.0, -1, X_MIN, 0.0, -1.0, 2.0, "pushing into the wall, pinned: v = 0 is the goal side"),
    (X_MIN, -0.001, -1, X_MIN, 0.0, -1.0, 1.0, "pushing into the wall while still moving left"),
]


@pytest.mark.parametrize("x, v, u, xn, vn, want_strict, want_geq, why", ZERO_PRODUCT, ids=[r[-1] for r in ZERO_PRODUCT])
def test_the_readings_differ_on_coasting_and_on_pushes_that_do_not_move(x, v, u, xn, vn, want_strict, want_geq, why):
    assert strict(x, v, u, xn, vn)[0] == want_strict
    reward, terms = geq(x, v, u, xn, vn)
    assert reward == want_geq and terms == {"reward_heuristic_geq": want_geq}


@pytest.mark.slow
def test_the_readings_agree_wherever_the_product_is_not_zero():
    rng = np.random.default_rng(0)
    compared = 0
    for _ in range(5000):
        x, v = rng.uniform(-1.2, 0.5), rng.uniform(-0.07, 0.07)
        u = int(rng.integers(-1, 2))
        xn = x + rng.choice([rng.uniform(-0.07, 0.07), 0.0])
        if (xn - x) * u != 0.0:
            compared += 1
            assert strict(x, v, u, xn, v)[0] == geq(x, v, u, xn, v)[0]
        else:
            assert geq(x, v, u, xn, v)[0] in (1.0, 2.0) and strict(x, v, u, xn, v)[0] == -1.0
    assert compared > 1000


def test_the_env_and_the_config_accept_it():
    env = gym.make(PAPER_ENV_ID, reward="heuristic_geq")
    env.reset(seed=0, options={"x": -0.5, "v": 0.01})
    _, reward, *_, info = env.step(1)  # coast: action 1 is u = 0
    assert reward == 2.0 and info["reward_heuristic_geq"] == 2.0
    env.close()
    TrainConfig(reward="heuristic_geq")


def test_the_compiled_learner_runs_it_as_the_python_loop_does():
    configs = [TrainConfig(env_id=PAPER_ENV_ID, reward="heuristic_geq", bins=(13, 17), epsilon=0.1, episodes=6, max_steps=300, seed=s)
               for s in range(2)]
    fast = compiled.train_runs(configs, compiled=True)
    slow = compiled.train_runs(configs, compiled=False)
    for a, b in zip(fast, slow, strict=True):
        assert a.steps.tolist() == b.steps.tolist() and a.returns.tolist() == b.returns.tolist()
        assert np.array_equal(a.q, b.q)
    assert compiled.REWARD_IDS["heuristic"] == 1  # the strict reading keeps its kernel number
