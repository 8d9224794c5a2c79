"""The compiled learner (selfrescue_mj.training.compiled) against train() itself: the same tables to the bit, the same trials, the same generator."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from selfrescue_mj.core.grid import PaperGrid
from selfrescue_mj.core.rewards import REWARDS
from selfrescue_mj.core.stats import permutation_p_value
from selfrescue_mj.core.terrain import V_MAX, X_BOTTOM, X_GOAL, X_MIN
from selfrescue_mj.envs import PAPER_ENV_ID, ROVER_ENV_ID
from selfrescue_mj.learners.rollout import run_episode
from selfrescue_mj.training import compiled as fast
from selfrescue_mj.training import run_folder as runs
from selfrescue_mj.training.config import TrainConfig
from selfrescue_mj.training.run import learn, train

SIGNIFICANCE = 0.01
"""The distribution tests' two-sided level: agreement must not be rejected at it, a 10% shift must be."""
RESAMPLES = 2_000
"""Permutations per test: p-values down to 1/2001, well below SIGNIFICANCE."""


def paper(**fields) -> TrainConfig:
    return TrainConfig(env_id=PAPER_ENV_ID, **fields)


def bits(table: np.ndarray) -> bytes:
    """A table's bytes: equal only if every value is, to the sign of its zeros."""
    return np.ascontiguousarray(table, dtype=np.float64).tobytes()


def assert_same_as_train(config: TrainConfig, tmp_path) -> None:
    """The compiled run of ``config`` equals train()'s: table, generator state and metrics.csv rows."""
    out = tmp_path / "run"
    train(config, out, progress=False)
    saved, _ = runs.load_table(out, config)
    rows = runs.read_metrics(out)
    (result,) = fast.train_runs([config], compiled=True)
    assert bits(result.q) == bits(saved.q), config
    assert result.rng_state == saved.rng.bit_generator.state
    assert result.steps.tolist() == [row["steps"] for row in rows]
    assert result.escaped.tolist() == [bool(row["escaped"]) for row in rows]
    assert result.returns.tolist() == [row["return"] for row in rows]  # exact: the CSV keeps a float's repr


# --- to the bit against train() --------------------------------------------------------------------
GREEDY_CONFIGS = [
    dict(reward="standard", bins=20, episodes=6),
    dict(reward="heuristic", bins=(13, 17), alpha=0.3, episodes=10),
    dict(reward="energy", bins=10, gamma=1.0, q_init=-2.0, episodes=8),
    dict(reward="energy_progress", bins=(40, 7), alpha=1.0, gamma=0.9, q_init=1.5, episodes=8),
    dict(reward="standard", bins=5, q_init=0.5, max_steps=150, episodes=12),  # every trial truncated
    dict(reward="heuristic", bins=2, max_steps=200, episodes=12),  # one edge per axis
]


@pytest.mark.slow
@pytest.mark.parametrize("fields", GREEDY_CONFIGS, ids=lambda f: "-".join(f"{k}={v}" for k, v in f.items()))
def test_without_exploration_the_table_and_trials_are_trains_to_the_bit(fields, tmp_path):
    assert_same_as_train(paper(epsilon=0.0, **fields), tmp_path)


@pytest.mark.parametrize("fields", [
    dict(reward="standard", bins=20, epsilon=0.1, episodes=12),
    dict(reward="heuristic", bins=(13, 17), epsilon=0.3, episodes=10, seed=7),
    dict(reward="energy_progress", bins=10, epsilon=0.3, max_steps=300, episodes=8, seed=3),
    dict(reward="energy", bins=80, epsilon=0.1, alpha=0.9, episodes=6, seed=11),
], ids=lambda f: "-".join(f"{k}={v}" for k, v in f.items()))
@pytest.mark.slow
def test_with_exploration_the_table_and_trials_are_trains_to_the_bit(fields, tmp_path):
    assert_same_as_train(paper(**fields), tmp_path)


def test_a_truncated_trial_is_bootstrapped_and_the_cap_is_exact(tmp_path):
    config = paper(reward="standard", bins=20, epsilon=0.1, max_steps=37, episodes=5, seed=2)
    assert_same_as_train(config, tmp_path)
    (result,) = fast.train_runs([config], compiled=True)
    assert result.steps.tolist() == [37] * 5 and not result.escaped.any()


# --- the pieces the kernel restates ----------------------------------------------------------------
def around(edges) -> list[float]:
    """Each float32 edge as a float and the floats either side of it: where a cell boundary is decided."""
    return [x for e in edges for x in (float(np.nextafter(float(e), -np.inf)), float(e), float(np.nextafter(float(e), np.inf)))]


@pytest.mark.slow
@pytest.mark.parametrize("bins", [2, 3, 10, (13, 17), 20, 80])
def test_the_kernels_cell_is_paper_grids_at_every_edge(bins):
    grid, cell = PaperGrid(bins), fast._compiled(fast._cell)
    x_edges, v_edges = fast._edges(grid.shape)
    for x in [X_MIN, X_GOAL, -2.0, 1.0, *around(x_edges)]:
        assert cell(x, 0.0, x_edges, v_edges) == grid.cell(x, 0.0), (bins, x)
    for v in [-V_MAX, V_MAX, -1.0, 1.0, *around(v_edges)]:
        assert cell(-0.3, v, x_edges, v_edges) == grid.cell(-0.3, v), (bins, v)
    rng = np.random.default_rng(0)
    for x, v in zip(rng.uniform(X_MIN, X_GOAL, 500).tolist(), rng.uniform(-V_MAX, V_MAX, 500).tolist(), strict=True):
        assert cell(x, v, x_edges, v_edges) == grid.cell(x, v)


@pytest.mark.slow
def test_the_generated_reward_sums_each_rewards_terms_in_order_to_the_bit():
    compiled = fast._compiled(fast._reward_total)
    rng = np.random.default_rng(0)
    transitions = [(X_BOTTOM, 0.0, 1, X_BOTTOM + 0.002, 0.002), (0.49, 0.02, 1, X_GOAL, 0.02), (X_MIN, 0.0, -1, X_MIN, 0.0)]
    transitions += [(x, v, int(u), x + v, v) for x, v, u in zip(rng.uniform(X_MIN, X_GOAL, 200).tolist(),
                                                                 rng.uniform(-V_MAX, V_MAX, 200).tolist(), rng.integers(-1, 2, 200), strict=True)]
    for name, reward in REWARDS.items():
        for transition in transitions:
            expected, _ = reward(*transition)
            for total in (fast._reward_total, compiled):
                got = total(fast.REWARD_IDS[name], *transition)
                assert got == expected and math.copysign(1.0, got) == math.copysign(1.0, expected), (name, transition)


# --- distributions over seeds ----------------------------------------------------------------------
def two_sided_p(a, b, seed: int = 0) -> float:
    """Two-sided permutation p-value of the Mann-Whitney U (stats.permutation_p_value is one-sided)."""
    smaller = permutation_p_value(a, b, np.random.default_rng(seed), resamples=RESAMPLES)
    larger = permutation_p_value(b, a, np.random.default_rng(seed + 1), resamples=RESAMPLES)
    return min(1.0, 2.0 * min(smaller, larger))


def outcomes(results) -> tuple[np.ndarray, np.ndarray]:
    """Trials to the first escape (budget + 1 when none) and the greedy policy's steps from the bottom
    (max_steps + 1 when it does not escape), per run, the greedy rollout run by the plain-Python loop."""
    config = results[0].config
    env, grid = config.make_env(), config.grid()
    first, greedy = [], []
    try:
        for result in results:
            first.append(result.first_escape or result.config.episodes + 1)
            rollout = run_episode(env, grid, result.learner(), max_steps=config.max_steps, learn=False, options={"x": X_BOTTOM, "v": 0.0})
            greedy.append(rollout.steps if rollout.escaped else config.max_steps + 1)
    finally:
        env.close()
    return np.array(first, dtype=float), np.array(greedy, dtype=float)


@pytest.mark.slow
@pytest.mark.parametrize(("fields", "seeds"), [
    # A budget of 6 trials for the plain path's sake: the standard reward's first escape takes 20 trials
    # of 1000 steps in the median, 10 s of Python over 100 seeds; in 6, almost every run is censored.
    (dict(reward="standard", bins=20, epsilon=0.1, episodes=6), 100),
    # Short trials spread both measures: first escapes from trial 1 to 11, greedy escapes of 107 to 200+ steps.
    (dict(reward="heuristic", bins=(13, 17), epsilon=0.3, max_steps=200, episodes=20), 200),
], ids=["standard", "heuristic"])
def test_trials_to_escape_and_greedy_escapes_agree_in_distribution_over_seeds(fields, seeds):
    configs = [paper(seed=seed, **fields) for seed in range(seeds)]
    compiled = outcomes(fast.train_runs(configs, stop_at_first_escape=True, compiled=True))
    plain = outcomes(fast.train_runs(configs, stop_at_first_escape=True, compiled=False))
    for ours, theirs in zip(compiled, plain, strict=True):
        assert two_sided_p(ours, theirs) > SIGNIFICANCE
        assert two_sided_p(1.1 * ours, theirs) < SIGNIFICANCE  # the same test sees a 10% shift
        np.testing.assert_array_equal(ours, theirs)  # and in fact the runs are the same


# --- runs, refusals and the plain path -------------------------------------------------------------
def test_stop_at_first_escape_ends_each_run_after_the_trial_of_its_first_escape():
    configs = [paper(reward="heuristic", bins=10, epsilon=0.1, episodes=30, seed=seed) for seed in range(4)]
    full = fast.train_runs(configs, compiled=True)
    for compiled in (True, False):
        for whole, stopped in zip(full, fast.train_runs(configs, stop_at_first_escape=True, compiled=compiled), strict=True):
            first = whole.first_escape
            assert first is not None and stopped.first_escape == first and len(stopped.steps) == first
            assert stopped.escaped.tolist() == [False] * (first - 1) + [True]
            assert stopped.steps.tolist() == whole.steps[:first].tolist()
            assert stopped.returns.tolist() == whole.returns[:first].tolist()


def test_a_run_that_never_escapes_has_no_first_escape_and_runs_every_trial():
    (result,) = fast.train_runs([paper(reward="standard", bins=20, max_steps=50, episodes=7)], stop_at_first_escape=True)
    assert result.first_escape is None and len(result.steps) == 7


def test_other_envs_are_refused_naming_the_env():
    with pytest.raises(ValueError, match=ROVER_ENV_ID):
        fast.train_runs([paper(), TrainConfig(env_id=ROVER_ENV_ID)])


def test_without_numba_the_plain_path_runs_and_gives_the_same_runs(monkeypatch):
    configs = [paper(reward="heuristic", bins=(13, 17), epsilon=0.3, episodes=5, seed=seed) for seed in range(2)]
    compiled = fast.train_runs(configs, compiled=True)
    monkeypatch.setattr(fast, "available", lambda: False)
    monkeypatch.setattr(fast, "_run_compiled", None)  # any use of the kernel would fail
    plain = fast.train_runs(configs)
    for a, b in zip(compiled, plain, strict=True):
        assert bits(a.q) == bits(b.q) and a.rng_state == b.rng_state
        assert a.steps.tolist() == b.steps.tolist() and a.returns.tolist() == b.returns.tolist()
    with pytest.raises(RuntimeError, match="numba"):
        fast.train_runs(configs, compiled=True)


def test_the_learner_holds_the_table_and_continues_the_generator_where_training_left_it():
    config = paper(reward="heuristic", bins=10, epsilon=0.1, episodes=5, seed=4)
    (result,) = fast.train_runs([config], compiled=True)
    reference, _, _ = learn(config)
    learner = result.learner()
    assert bits(learner.q) == bits(reference.q) and learner.config == reference.config
    assert learner.rng.random(5).tolist() == reference.rng.random(5).tolist()


# --- the cache ------------------------------------------------------------------------------------
def project_functions(tmp_path, sources: dict[str, str]) -> dict[str, object]:
    """Functions defined in files under ``tmp_path`` as if in modules of the package (so ``fast`` treats
    them as project functions); ``sources`` maps a file name to its code, later files seeing earlier ones."""
    namespace: dict[str, object] = {}
    for name, source in sources.items():
        path = tmp_path / name
        path.write_text(source)
        module = {"__name__": f"selfrescue_mj._test_{path.stem}", **namespace}
        exec(compile(source, str(path), "exec"), module)
        namespace.update({k: v for k, v in module.items() if callable(v) and not k.startswith("__")})
    return namespace


def test_the_cache_key_changes_with_the_source_of_any_compiled_dependency(tmp_path):
    functions = project_functions(tmp_path, {"low.py": "SCALE = 2.0\n\ndef g(x):\n    return SCALE * x\n",
                                             "high.py": "def f(x):\n    return g(x) + 1.0\n"})
    f, g = functions["f"], functions["g"]
    assert set(fast.dependencies(f)) == {f, g}
    key = fast.cache_key(fast.dependencies(f))
    assert fast.cache_key(fast.dependencies(f)) == key  # stable
    (tmp_path / "low.py").write_text("SCALE = 2.0\n\ndef g(x):\n    return SCALE * x  # edited\n")
    edited = fast.cache_key(fast.dependencies(f))
    assert edited != key
    g.__globals__["SCALE"] = 3.0  # a frozen constant's value, wherever it came from
    assert fast.cache_key(fast.dependencies(f)) not in (key, edited)


def test_the_kernels_key_covers_the_model_the_rewards_and_this_module():
    functions = fast.dependencies(fast._train)
    names = {f.__name__ for f in functions}
    assert {"paper_step", "slope", "height", "mechanical_energy", "_reward_total"} <= names
    assert {term.__name__ for reward in REWARDS.values() for _, term in reward.terms} <= names
    files = {os.path.basename(f.__code__.co_filename) for f in functions}
    assert {"compiled.py", "dynamics.py", "terrain.py", "rewards.py"} <= files


def test_the_cache_lives_in_the_users_cache_directory(monkeypatch, tmp_path):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert fast.cache_dir("k") == tmp_path / "xdg" / "selfrescue_mj" / "numba" / "k"
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "numba"))
    assert fast.cache_dir("k") == tmp_path / "numba" / "selfrescue_mj" / "numba" / "k"
    monkeypatch.delenv("NUMBA_CACHE_DIR")
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert fast.cache_dir("k") == tmp_path / "home" / ".cache" / "selfrescue_mj" / "numba" / "k"


FIRST_RUN = """
import json, time
t0 = time.perf_counter()
from selfrescue_mj.training import compiled as fast
from selfrescue_mj.training.config import TrainConfig
(result,) = fast.train_runs([TrainConfig(env_id=fast.PAPER_ENV_ID, reward="heuristic", episodes=3)], compiled=True)
kernel = fast._compiled(fast._train, entry=True)
print(json.dumps({"seconds": time.perf_counter() - t0, "path": kernel.stats.cache_path,
                  "hits": sum(kernel.stats.cache_hits.values()), "misses": sum(kernel.stats.cache_misses.values())}))
"""


@pytest.mark.slow
@pytest.mark.subprocess
def test_a_second_process_loads_the_compiled_kernel_from_the_cache(tmp_path):
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    first, second = (json.loads(subprocess.run([sys.executable, "-c", FIRST_RUN], env=env, capture_output=True, text=True,
                                               check=True, timeout=120).stdout) for _ in range(2))
    assert first["path"] == second["path"] and first["path"].startswith(str(tmp_path / "selfrescue_mj" / "numba"))
    assert (first["hits"], first["misses"]) == (0, 1)
    assert (second["hits"], second["misses"]) == (1, 0)
    assert second["seconds"] < first["seconds"]
