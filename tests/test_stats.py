"""The statistics behind the claims: bootstrap intervals, the Mann-Whitney U and its permutation test."""

from __future__ import annotations

import numpy as np

from selfrescue_mj.core.stats import bootstrap_median_ci, mann_whitney_u, permutation_p_value


def test_bootstrap_interval_brackets_the_median_and_narrows_with_more_data():
    rng = np.random.default_rng(0)
    small, large = rng.normal(10, 2, 15), rng.normal(10, 2, 500)
    lo_s, hi_s = bootstrap_median_ci(small, np.random.default_rng(1))
    lo_l, hi_l = bootstrap_median_ci(large, np.random.default_rng(1))
    assert lo_s <= np.median(small) <= hi_s and lo_l <= np.median(large) <= hi_l
    assert hi_l - lo_l < hi_s - lo_s


def test_mann_whitney_u_counts_pairs_and_half_ties():
    assert mann_whitney_u([1, 2], [3, 4]) == 4.0
    assert mann_whitney_u([3, 4], [1, 2]) == 0.0
    assert mann_whitney_u([1, 1], [1, 1]) == 2.0


def test_permutation_test_separates_shifted_groups_but_not_equal_ones():
    rng = np.random.default_rng(0)
    a, b = rng.normal(0, 1, 20), rng.normal(3, 1, 20)
    assert permutation_p_value(a, b, np.random.default_rng(2), resamples=2000) < 0.01
    same = rng.normal(0, 1, 20), rng.normal(0, 1, 20)
    assert permutation_p_value(*same, np.random.default_rng(2), resamples=2000) > 0.05
