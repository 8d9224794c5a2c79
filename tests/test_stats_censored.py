"""Censored medians and intervals, Kaplan-Meier survival, the permutation floor, the sign test, Holm's correction, goal verdicts, and evaluate's summary of stuck starts."""

from __future__ import annotations

import numpy as np
import pytest

from selfrescue_mj.core.stats import (
    censored_median,
    censored_median_ci,
    format_censored,
    format_censored_ci,
    format_p,
    goal_verdict,
    holm,
    kaplan_meier,
    permutation_test,
    sign_test_greater,
)


def test_a_median_on_a_censored_value_is_censored_and_never_averaged_with_the_cap():
    # One escape at 467 and one failure at the cap of 1000: the median is not 733.5, it is more than
    # that (the failure's own value is more than 1000), and not known to be more than 1000.
    assert censored_median([467, 1000], [False, True]) == (733.5, True)
    assert format_censored(censored_median([467, 1000], [False, True])) == "> 733.5"
    assert censored_median([467, 1000, 1000], [False, True, True]) == (1000.0, True)
    assert censored_median([3, 5, 1000], [False, False, True]) == (5.0, False)
    assert censored_median([3, 101, 101], [False, True, True]) == (101.0, True)


def test_a_censored_interval_end_is_a_lower_bound_from_the_runs_at_their_budget():
    # Half the runs out: every resampled median that reaches a censored run is only bounded below,
    # so the upper end is censored, and no higher than the budget.
    (median, low, high) = censored_median_ci([100.0] * 10 + [1000.0] * 10, [False] * 10 + [True] * 10, np.random.default_rng(0))
    assert median == (550.0, True) and not low[1] and high[1] and 550.0 <= high[0] <= 1000.0


def test_a_censored_interval_end_is_written_as_censored():
    rng = np.random.default_rng(0)
    text = format_censored_ci(censored_median_ci([101] * 17 + [60, 70, 80], [True] * 17 + [False] * 3, rng))
    assert text == "> 101 [> 101, > 101]"
    text = format_censored_ci(censored_median_ci([1, 2, 3, 4, 5], [False] * 5, np.random.default_rng(0)))
    assert ">" not in text and text.startswith("3 [")


def test_kaplan_meier_steps_down_at_each_escape_and_keeps_the_censored_at_risk():
    t, s = kaplan_meier([1, 1, 2, 5, 5], [True, True, True, False, False])
    assert t.tolist() == [0, 1, 2] and s == pytest.approx([1.0, 0.6, 0.4])
    t, s = kaplan_meier([3, 4], [False, False])  # no escape: the curve stays at 1
    assert t.tolist() == [0] and s.tolist() == [1.0]
    # A run censored at 2 leaves the risk set before the escape at 3.
    t, s = kaplan_meier([1, 2, 3], [True, False, True])
    assert s == pytest.approx([1.0, 2 / 3, 0.0])


def test_the_permutation_floor_is_reported_as_a_bound():
    result = permutation_test([1] * 10, [50] * 10, np.random.default_rng(0), resamples=500)
    assert result["hits"] == 0 and result["p"] == 1 / 501
    assert format_p(result["p"], result["hits"] == 0, result["resamples"]) == "p <= 1/501"
    assert format_p(result["p"], result["hits"] == 0) == "p <= 0.002"  # a bound with no count: a Holm-adjusted one
    assert format_p(0.0123, False) == "p = 0.012"


def test_holm_multiplies_the_smallest_by_the_family_size_and_stays_monotone():
    adjusted = holm({"a": 0.01, "b": 0.04, "c": 0.03})
    assert adjusted == pytest.approx({"a": 0.03, "b": 0.06, "c": 0.06})
    assert holm({"a": 0.6, "b": 0.9}) == pytest.approx({"a": 1.0, "b": 1.0})


def test_the_sign_test_counts_only_the_pairs_that_disagree():
    assert sign_test_greater(5, 0) == 1 / 32  # all 5 discordant pairs to the first side
    assert sign_test_greater(0, 0) == 1.0  # pairs that all agree: nothing to see
    assert sign_test_greater(3, 2) == pytest.approx(16 / 32)  # 3, 4 or 5 of 5: (10 + 5 + 1) / 32
    # One-sided: the first side losing is no evidence that it wins.
    assert sign_test_greater(0, 6) == 1.0 and sign_test_greater(6, 0) < 0.02


def test_a_goal_is_met_only_when_the_far_end_of_its_interval_is_within_it():
    assert goal_verdict((1.019, 1.058), 1.05) == "undecided"  # the median 1.048 alone would say "met"
    assert goal_verdict((1.015, 1.029), 1.05) == "met"
    assert goal_verdict((1.06, 1.2), 1.05) == "missed"
    assert goal_verdict((0.995, 1.0), 0.99, at_most=False) == "met"
    assert goal_verdict((0.95, 0.98), 0.99, at_most=False) == "missed"


def test_the_batched_permutation_test_agrees_with_the_one_at_a_time_test():
    from selfrescue_mj.core.stats import permutation_p_value

    rng = np.random.default_rng(3)
    a, b = rng.normal(0, 1, 12), rng.normal(0.8, 1, 15)
    batched = permutation_test(a, b, np.random.default_rng(0), resamples=5_000)["p"]
    single = permutation_p_value(a, b, np.random.default_rng(0), resamples=5_000)
    assert batched == pytest.approx(single, abs=0.01)


def test_evaluates_summary_writes_a_mean_or_median_a_stuck_start_enters_as_a_lower_bound():
    from selfrescue_mj.cli.evaluate import summary

    def report(steps: list[int], escaped: list[bool]) -> dict:
        counted = [s if e else 1000 for s, e in zip(steps, escaped, strict=True)]  # as evaluation counts them: a stuck start at the cap
        part = {"bottom_escaped": True, "bottom_steps": 120, "success_rate": float(np.mean(escaped)),
                "mean_steps": float(np.mean(counted)), "median_steps": float(np.median(counted)), "max_steps": 1000}
        episodes = [{"x0": -0.5, "escaped": e, "steps": s, "failure": None} for s, e in zip(steps, escaped, strict=True)]
        return {"run_dir": "run", "env_id": "env", "episodes_trained": 10, "start_range": [-0.6, -0.4], "seed": 0, **part,
                "episodes": episodes, "rocking": dict(part)}

    out = summary(report([100, 120, 140], [True, True, True]))[2]
    assert out.endswith("100% escaped, mean 120.0 steps, median 120") and ">" not in out
    stuck = summary(report([100, 1000, 40], [True, False, False]))  # the last ended by the env (a flip) after 40 decisions
    assert stuck[2].endswith("33% escaped, mean > 700.0 steps, median > 1,000 (a start that did not get out enters at its step cap: "
                             "a lower bound)")
    assert "escaped, mean > 700.0 steps (a start" in stuck[3]  # rocking's line: the same rule, without its starts' median


def test_the_sweeps_seed_table_writes_a_mean_a_stuck_start_entered_as_a_lower_bound():
    from selfrescue_mj.experiments.sweeps.tables import seed_table

    runs = [{"seed": s, "first_escape": 1, "bottom_escaped": True, "bottom_steps": 120, "success_rate": rate, "mean_steps": 130.0,
             "wall_seconds": 1.0} for s, rate in ((0, 1.0), (1, 0.99))]
    whole, stuck = seed_table(runs)[1:]
    assert "130.0" in whole and ">" not in whole
    assert "> 130.0" in stuck
