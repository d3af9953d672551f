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


def _scipy_wilcoxon(d: np.ndarray) -> tuple[float, float]:
    """scipy's signed-rank test on the non-zero differences, with the method modarb
    documents (exact without ties up to 50, the permutation test with ties up to 13, else
    the normal approximation with the tie correction)."""
    from scipy import stats

    nz = d[d != 0]
    ties = np.unique(np.abs(nz)).size < nz.size
    if ties and nz.size <= 13:
        method = stats.PermutationMethod()
    else:
        method = "exact" if not ties and nz.size <= 50 else "asymptotic"
    res = stats.wilcoxon(nz, zero_method="wilcox", alternative="two-sided", method=method)
    return float(res.statistic), float(res.pvalue)


def _wilcoxon_cases():
    """(n, kind) for every kind and size; with ties, n = 13 and 14 (the two sides of the
    enumeration's limit, where scipy's permutation test, the reference, is slow) are slow
    runs: the fast loop has the enumeration at n = 5 and the approximation at n = 30."""
    return [
        pytest.param(
            n,
            kind,
            marks=pytest.mark.slow if kind != "untied" and n in (13, 14) else (),
            id=f"{kind}-{n}",
        )
        for kind in ("untied", "ties", "rewards")
        for n in (1, 2, 5, 13, 14, 30, 49, 50, 51, 80, 300, 2000)
    ]


@pytest.mark.parametrize(("n", "kind"), _wilcoxon_cases())
def test_wilcoxon_matches_scipy(n, kind):
    # Every branch (exact null, enumeration with ties, normal approximation with ties) on
    # samples like the report's: untied floats, small integers with many ties and zeros, and
    # reward-like values (multiples of 10 with a -100 now and then).
    rng = np.random.default_rng(n * 7 + len(kind))
    for _ in range(2 if 10 < n < 20 else 5):  # scipy's permutation test is slow near 13
        if kind == "untied":
            a, b = rng.normal(size=n), rng.normal(size=n) + 0.3
        elif kind == "ties":
            a, b = rng.integers(-3, 4, n).astype(float), rng.integers(-3, 4, n).astype(float)
        else:
            a = 10.0 * rng.integers(-5, 15, n) - 100.0 * (rng.random(n) < 0.2)
            b = 10.0 * rng.integers(-5, 12, n) - 100.0 * (rng.random(n) < 0.3)
        d = a - b
        t = wilcoxon_signed_rank(a, b)
        if not np.any(d):
            assert (t.statistic, t.p_value) == (0.0, 1.0)
            continue
        w, p = _scipy_wilcoxon(d)
        assert t.statistic == w
        assert t.p_value == pytest.approx(p, rel=1e-12, abs=1e-300)


def test_wilcoxon_exact_tails_from_either_end():
    # The exact null is summed from the nearer end; both sides of the mean, and the
    # orientation swapped, agree with scipy.
    from scipy import stats

    for n in (6, 20, 50):
        d = np.arange(1.0, n + 1)
        for flip in range(0, n + 1, max(1, n // 7)):
            e = d.copy()
            e[:flip] *= -1
            want = stats.wilcoxon(e, method="exact").pvalue
            assert wilcoxon_signed_rank(e, np.zeros(n)).p_value == pytest.approx(want, rel=1e-12)
            assert wilcoxon_signed_rank(np.zeros(n), e).p_value == pytest.approx(want, rel=1e-12)


def test_binomial_two_sided_matches_scipy():
    from scipy import stats

    for n in (1, 7, 40, 333):
        for k in range(0, n + 1, max(1, n // 9)):
            want = min(1.0, 2.0 * stats.binom.cdf(min(k, n - k), n, 0.5))
            assert binomial_two_sided(k, n) == pytest.approx(want, rel=1e-12)
    with pytest.raises(ValueError, match="0 <= k <= n"):
        binomial_two_sided(5, 4)
