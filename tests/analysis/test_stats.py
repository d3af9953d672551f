"""Intervals and paired tests against values worked out by hand or read from tables."""

import math

import numpy as np
import pytest

from modarb.analysis.stats import (
    binomial_two_sided,
    mcnemar_exact,
    mean_interval,
    paired_t_test,
    sign_test,
    wilcoxon_signed_rank,
    wilson_interval,
)

# z = 1.959964 (95 %); t quantiles from a t table: t(0.975; 1) = 12.7062, t(0.975; 3) = 3.18245,
# t(0.975; 4) = 2.77645.


@pytest.mark.parametrize(
    ("k", "n", "lo", "hi"),
    [
        (0, 10, 0.0, 0.2775),  # z^2/(n+z^2) = 3.8415/13.8415
        (5, 10, 0.2366, 0.7634),
        (10, 10, 0.7225, 1.0),
        (2, 4, 0.1500, 0.8500),
        (1, 1, 0.2065, 1.0),  # 1/(1+z^2)
    ],
)
def test_wilson_interval_matches_hand_values(k, n, lo, hi):
    got = wilson_interval(k, n)
    assert got == pytest.approx((lo, hi), abs=5e-5)


def test_wilson_is_exact_at_the_ends_and_nan_without_trials():
    assert wilson_interval(0, 7)[0] == 0.0
    assert wilson_interval(7, 7)[1] == 1.0
    assert all(math.isnan(x) for x in wilson_interval(0, 0))


def test_wilson_rejects_impossible_counts():
    with pytest.raises(ValueError, match="successes <= n"):
        wilson_interval(11, 10)
    with pytest.raises(ValueError, match="confidence"):
        wilson_interval(1, 10, confidence=95)


def test_mean_interval_matches_t_table():
    # mean 3, s = sqrt(2.5), se = 0.70711, half = 2.77645 * 0.70711 = 1.96324
    assert mean_interval([1, 2, 3, 4, 5]) == pytest.approx((3.0, 1.03676, 4.96324), abs=1e-5)
    # mean 3, s = sqrt(2), se = 1, half = 12.7062
    assert mean_interval([2, 4]) == pytest.approx((3.0, -9.7062, 15.7062), abs=1e-4)


def test_mean_interval_degenerate_cases():
    m, lo, hi = mean_interval([7.0])
    assert m == 7.0 and math.isnan(lo) and math.isnan(hi)
    assert all(math.isnan(x) for x in mean_interval([]))
    assert mean_interval([4, 4, 4]) == (4.0, 4.0, 4.0)
    with pytest.raises(ValueError, match="nan"):
        mean_interval([1.0, float("nan")])


def test_binomial_and_sign_test():
    assert binomial_two_sided(2, 10) == pytest.approx(2 * 56 / 1024)  # 1 + 10 + 45 = 56
    assert binomial_two_sided(1, 10) == pytest.approx(2 * 11 / 1024)
    assert binomial_two_sided(5, 10) == 1.0
    assert binomial_two_sided(0, 0) == 1.0
    assert sign_test(8, 2) == pytest.approx(0.109375)
    assert sign_test(0, 6) == pytest.approx(2 / 64)


def test_mcnemar_uses_only_discordant_pairs():
    # 8 maps only a solved, 2 only b, 5 both, 3 neither.
    a = [1] * 8 + [0] * 2 + [1] * 5 + [0] * 3
    b = [0] * 8 + [1] * 2 + [1] * 5 + [0] * 3
    t = mcnemar_exact(a, b)
    assert (t.n, t.n_a_higher, t.n_b_higher) == (18, 8, 2)
    assert t.p_value == pytest.approx(0.109375)
    assert t.diff == pytest.approx(6 / 18)
    assert t.mean_a == pytest.approx(13 / 18) and t.mean_b == pytest.approx(7 / 18)
    assert mcnemar_exact([1, 0], [1, 0]).p_value == 1.0


def test_paired_t_against_hand_values():
    t = paired_t_test([1, 2, 3, 4, 5], [0, 0, 0, 0, 0])
    assert t.statistic == pytest.approx(3 / math.sqrt(0.5))  # 4.24264
    assert t.p_value == pytest.approx(0.013236, abs=2e-6)  # 2 * P(T_4 > 4.24264)
    assert (t.diff, t.diff_lo, t.diff_hi) == pytest.approx((3.0, 1.03676, 4.96324), abs=1e-5)
    assert paired_t_test([1, 2], [1, 2]).p_value == 1.0
    assert paired_t_test([3, 4, 5], [1, 2, 3]).p_value == 0.0  # constant, non-zero shift


def test_wilcoxon_exact_small_samples():
    # All five differences positive: P = 2 / 2^5.
    assert wilcoxon_signed_rank([1, 2, 3, 4, 5], [0] * 5).p_value == pytest.approx(0.0625)
    # Ranks 1..5, only rank 2 negative: W = 2; subsets of {1..5} summing to <= 2: {}, {1}, {2}.
    t = wilcoxon_signed_rank([1, -2, 3, 4, 5], [0] * 5)
    assert t.statistic == 2.0
    assert t.p_value == pytest.approx(2 * 3 / 32)
    # Zero differences carry no evidence and are dropped.
    assert wilcoxon_signed_rank([1, 2, 3, 4, 5, 7], [0, 0, 0, 0, 0, 7]).p_value == pytest.approx(
        0.0625
    )
    assert wilcoxon_signed_rank([1, 2], [1, 2]).p_value == 1.0


def test_favours_respects_direction():
    faster = wilcoxon_signed_rank(np.arange(20) + 10.0, np.arange(20) + 50.0)  # a lower
    assert faster.p_value < 0.05
    assert faster.favours(higher_is_better=True) == "b"
    assert faster.favours(higher_is_better=False) == "a"
    assert faster.favours(alpha=faster.p_value / 2) is None


def test_paired_samples_must_match():
    with pytest.raises(ValueError, match="same length"):
        paired_t_test([1, 2, 3], [1, 2])


def test_wilcoxon_with_ties_is_exact():
    # |d| = 1, 1, 2 have mid-ranks 1.5, 1.5, 3; all positive: only 1 of 8 sign patterns
    # reaches W+ = 6, so p = 2 / 8.
    t = wilcoxon_signed_rank([1, 1, 2], [0, 0, 0])
    assert t.p_value == pytest.approx(0.25)
    # Against scipy's own exact permutation test on a tied sample.
    from scipy import stats

    d = np.array([2.0, -1.0, 3.0, 1.0, 2.0, -2.0, 4.0, 1.0])
    want = stats.wilcoxon(d, method=stats.PermutationMethod()).pvalue
    assert wilcoxon_signed_rank(d, np.zeros_like(d)).p_value == pytest.approx(want)
