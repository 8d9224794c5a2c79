"""The minimum-time reference: the search's action sequence really escapes, in the known number of steps."""

from __future__ import annotations

import gymnasium as gym
import pytest

import selfrescue_mj  # noqa: F401
from selfrescue_mj.core.terrain import X_BOTTOM
from selfrescue_mj.training.optimal import minimum_time_escape


def rollout(policy, x0=X_BOTTOM, *, reward="standard", max_steps=1000, gamma=0.95):
    """Run ``policy(step, v) -> u`` from (x0, 0): steps to escape (None if it does not within
    ``max_steps``) and the return of ``reward``, undiscounted and discounted."""
    env = gym.make("selfrescue_mj/PaperMountainCar-v0", reward=reward)
    env.reset(options={"x": x0, "v": 0.0})
    total = discounted = 0.0
    for i in range(max_steps):
        _, r, terminated, _, _ = env.step(policy(i, env.unwrapped.paper_state()[1]) + 1)
        total += r
        discounted += gamma**i * r
        if terminated:
            return i + 1, total, discounted
    return None, total, discounted


def steps_to_escape(sequence, x0):
    return rollout(lambda i, v: sequence[i], x0, max_steps=len(sequence))[0]


@pytest.mark.slow
@pytest.mark.parametrize("x0, known", [(X_BOTTOM, 103), (-0.5, 102)])
def test_minimum_time_sequence_escapes_in_the_known_time(x0, known):
    sequence = minimum_time_escape(x0, cells=1000)
    assert len(sequence) == known
    assert steps_to_escape(sequence, x0) == known  # replayed through the env, the same steps


def test_minimum_time_beats_pushing_along_the_motion():
    assert len(minimum_time_escape(X_BOTTOM, cells=500)) < 119


def test_the_heuristic_reward_ranks_rocking_above_the_minimum_time_escape():
    # Why its learners settle about 16% slower than minimum time: the fastest escape pushes against
    # the motion before each turning point, steps that equation (4) scores -1, so by the heuristic's
    # own measure rocking is the better policy, discounted or not.
    fastest = minimum_time_escape(X_BOTTOM, cells=1000)
    steps, total, discounted = rollout(lambda i, v: fastest[i], reward="heuristic", max_steps=len(fastest))
    rock_steps, rock_total, rock_discounted = rollout(lambda i, v: 1 if v >= 0 else -1, reward="heuristic")
    assert (steps, rock_steps) == (103, 119)
    assert rock_total > total and rock_discounted > discounted


@pytest.mark.slow
def test_the_switching_search_from_rocking_finds_the_breadth_first_minimum_on_the_papers_model():
    from selfrescue_mj.training.optimal import PUSH_RIGHT, fastest_bang_bang, rocking

    env = gym.make("selfrescue_mj/PaperMountainCar-v0")
    seed, steps = rocking(env, (X_BOTTOM, 0.0), 1000)
    assert steps == 119 and seed.first == PUSH_RIGHT and len(seed.switches) == 2
    control, best = fastest_bang_bang(env, (X_BOTTOM, 0.0))
    assert best == len(minimum_time_escape(X_BOTTOM, cells=2000)) == 103
    assert steps_to_escape([a - 1 for a in control.actions(best)], X_BOTTOM) == 103


@pytest.mark.slow
def test_the_rovers_fastest_escape_found_pushes_left_first_and_beats_rocking():
    from selfrescue_mj.training.optimal import PUSH_LEFT, escape_decisions, fastest_bang_bang

    env = gym.make("selfrescue_mj/PitEscape-v1")
    control, steps = fastest_bang_bang(env, (X_BOTTOM, 0.0), grid_step=8)
    assert control.first == PUSH_LEFT and steps <= 110  # 105 with the finer default grid
    assert escape_decisions(env, control.actions(steps), (X_BOTTOM, 0.0)) == steps  # replayed: the same escape


@pytest.mark.slow
@pytest.mark.parametrize("env_id", ["selfrescue_mj/PaperMountainCar-v0", "selfrescue_mj/PitEscape-v1"])
def test_the_per_start_reference_is_searched_and_no_slower_than_rocking_from_any_start(env_id):
    from selfrescue_mj.training.optimal import REFERENCE_STARTS, reference_times, rocking

    reference = reference_times(env_id)
    assert reference is not None, "selfrescue_mj/training/minimum_times.json lacks it: selfrescue-mj min-time --reference --env all"
    assert len(reference["decisions"]) == len(REFERENCE_STARTS) == 21
    env = gym.make(env_id)
    for x0, fastest in zip(REFERENCE_STARTS, reference["decisions"], strict=True):
        _, rocking_steps = rocking(env, (x0, 0.0), 1000)
        assert rocking_steps is not None and fastest <= rocking_steps
    env.close()


@pytest.mark.slow
def test_the_papers_reference_is_the_breadth_first_search_at_three_starts():
    from selfrescue_mj.training.optimal import REFERENCE_STARTS, reference_times

    reference = reference_times("selfrescue_mj/PaperMountainCar-v0")
    assert reference["decisions"][0] == 103
    for i in (1, 10, 20):
        assert len(minimum_time_escape(REFERENCE_STARTS[i], 0.0)) == reference["decisions"][i]


def test_evaluation_holds_a_policy_against_the_minimum_time_from_each_reference_start():
    from selfrescue_mj.training.config import TrainConfig
    from selfrescue_mj.training.evaluation import evaluate_policy
    from selfrescue_mj.training.run import learn

    config = TrainConfig(env_id="selfrescue_mj/PaperMountainCar-v0", episodes=100, seed=0)
    learner, _, _ = learn(config)
    report = evaluate_policy(config, learner, starts=5, reference=True)["minimum_time"]
    assert report["starts"] == 21 and report["escaped"] == 21
    assert all(r >= 0.99 for r in report["ratios"])  # the search's times are upper bounds: a policy may tie them
    assert report["bottom_ratio"] == report["ratios"][0] and report["mean_ratio"] == pytest.approx(sum(report["ratios"]) / 21)
    assert evaluate_policy(TrainConfig(env_id="selfrescue_mj/PaperMountainCar-v0", env_kwargs={"force": 0.0012}), learner, starts=2,
                           reference=True).get("minimum_time") is None  # another pit: no reference
