"""The compiled learner with ``select_every`` (the near_optimal preset's table selection) against train() itself, to the bit."""

from __future__ import annotations

import numpy as np
import pytest

from selfrescue_mj.envs import PAPER_ENV_ID
from selfrescue_mj.experiments.sweeps.engine import _train
from selfrescue_mj.experiments.sweeps.spec import Task
from selfrescue_mj.training import compiled as fast
from selfrescue_mj.training import run_folder as runs
from selfrescue_mj.training.config import PRESETS, TrainConfig
from selfrescue_mj.training.run import learn, train

pytestmark = pytest.mark.skipif(not fast.available(), reason="numba is not installed here")


def near_optimal(**fields) -> TrainConfig:
    """The near_optimal preset on the paper's model, shortened to ``fields``."""
    return TrainConfig(**{**PRESETS["near_optimal"], "env_id": PAPER_ENV_ID, **fields})


def bits(table: np.ndarray) -> bytes:
    return np.ascontiguousarray(table, dtype=np.float64).tobytes()


SELECTING = [
    dict(episodes=400, select_every=40, seed=3),
    dict(episodes=330, select_every=50, seed=11, select_from="sides"),  # a last stretch shorter than select_every
    dict(episodes=200, select_every=25, seed=5, reward="heuristic", epsilon=0.1, alpha=0.5),
]


@pytest.mark.slow
@pytest.mark.parametrize("fields", SELECTING)
def test_a_select_every_run_compiled_ends_with_trains_kept_table_generator_and_trials(fields, tmp_path):
    config = near_optimal(**fields)
    out = tmp_path / "run"
    train(config, out, progress=False)
    saved, _ = runs.load_table(out, config)
    rows = runs.read_metrics(out)
    (result,) = fast.train_runs([config], compiled=True)
    assert bits(result.q) == bits(saved.q)
    assert result.rng_state == saved.rng.bit_generator.state
    assert result.steps.tolist() == [row["steps"] for row in rows]
    assert result.escaped.tolist() == [bool(row["escaped"]) for row in rows]
    assert result.returns.tolist() == [row["return"] for row in rows]


@pytest.mark.slow
def test_the_selection_is_not_the_last_table_so_the_comparison_above_can_fail():
    """Of the runs above, some keep a table other than their last: a kernel that ignored
    select_every would then differ from train() and the test above would catch it."""
    differs = []
    for fields in SELECTING:
        config = near_optimal(**fields)
        (kept,) = fast.train_runs([config], compiled=True)
        (last,) = fast.train_runs([near_optimal(**{**fields, "select_every": 0, "select_from": "bottom"})], compiled=True)
        assert kept.steps.tolist() == last.steps.tolist()  # the attempts change no trial
        differs.append(bits(kept.q) != bits(last.q))
    assert any(differs)


@pytest.mark.slow
def test_a_select_every_run_stopped_at_its_first_escape_is_learns_own():
    config = near_optimal(episodes=300, select_every=1, reward="standard", epsilon=0.1, seed=7)
    learner, rows, _ = learn(config, until_first_escape=True)
    (result,) = fast.train_runs([config], stop_at_first_escape=True, compiled=True)
    assert result.steps.tolist() == [row["steps"] for row in rows]
    assert len(rows) < config.episodes and result.escaped[-1]
    assert bits(result.q) == bits(learner.q)


def test_the_sweep_engine_runs_a_select_every_task_on_the_compiled_learner():
    config = near_optimal(episodes=60, select_every=20)
    rows, learner, _, engine = _train(Task(config=config))
    assert engine == "compiled"
    assert len(rows) == 60
    assert bits(learner().q) == bits(learn(config)[0].q)
