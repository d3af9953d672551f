"""Intervals and paired tests for trial metrics.

Everything here works on plain numpy arrays; :mod:`modarb.analysis.compare` applies it to a
trials table. Conventions:

* Confidence levels are fractions (``0.95`` for 95 %); p-values are two-sided.
* An interval is returned as ``(lo, hi)`` in the unit of the data; where it cannot be
  computed (no data, or one value for a t interval) its ends are ``nan``, never an error, so
  that a sparse cell of a sweep still gets a row.
* Paired tests take two equally long arrays where ``a[i]`` and ``b[i]`` are the same map
  played by two arbitrators (thesis Chapter 4, 5: every arbitrator meets the same maps).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

# scipy.stats is imported where a function needs it (it takes most of a second to load, and
# the CLI imports this module for commands that never compute an interval).

CONFIDENCE = 0.95
"""Default confidence level of every interval (thesis figures show means only; we add 95 %)."""


def _check_confidence(confidence: float) -> float:
    c = float(confidence)
    if not 0.0 < c < 1.0:
        raise ValueError(f"confidence must be a fraction in (0, 1), got {confidence!r}")
    return c


def wilson_interval(successes: int, n: int, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """Wilson score interval for a proportion ``successes / n``, as fractions in [0, 1].

    Unlike the normal (Wald) interval it stays inside [0, 1] and does not collapse to a point
    at 0 or n successes: ``wilson_interval(0, 10)`` is ``(0.0, 0.2775...)``. ``n == 0`` gives
    ``(nan, nan)``.

    >>> [round(x, 4) for x in wilson_interval(5, 10)]
    [0.2366, 0.7634]
    """
    c = _check_confidence(confidence)
    k, n = int(successes), int(n)
    if n < 0 or not 0 <= k <= max(n, 0):
        raise ValueError(f"need 0 <= successes <= n, got successes={successes}, n={n}")
    if n == 0:
        return (math.nan, math.nan)
    z = _normal_quantile(0.5 + c / 2.0)
    p = k / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2.0 * n)) / denom
    half = z / denom * math.sqrt(p * (1.0 - p) / n + z * z / (4.0 * n * n))
    # The ends are exactly 0 at k == 0 and 1 at k == n; clamp away the rounding error there.
    lo = 0.0 if k == 0 else max(0.0, centre - half)
    hi = 1.0 if k == n else min(1.0, centre + half)
    return (lo, hi)


@functools.lru_cache(maxsize=64)
def _normal_quantile(q: float) -> float:
    """Standard normal quantile (scipy's, computed once per q: a summary asks for one per
    setting)."""
    from scipy import stats

    return float(stats.norm.ppf(q))


@functools.lru_cache(maxsize=4096)
def _t_quantile(q: float, dof: int) -> float:
    """Student t quantile (scipy's, computed once per (q, dof): summaries ask for thousands)."""
    from scipy import stats

    return float(stats.t.ppf(q, dof))


def mean_interval(values, confidence: float = CONFIDENCE) -> tuple[float, float, float]:
    """``(mean, lo, hi)``: the sample mean with its Student t interval (``n - 1`` dof).

    ``nan`` values are not allowed (a metric that does not apply to a trial must be filtered
    out before). No values gives three ``nan``; one value gives ``(x, nan, nan)``; constant
    values give a zero-width interval.

    >>> [round(x, 4) for x in mean_interval([1, 2, 3, 4, 5])]
    [3.0, 1.0368, 4.9632]
    """
    c = _check_confidence(confidence)
    x = np.asarray(values, dtype=np.float64).ravel()
    if np.isnan(x).any():
        raise ValueError("mean_interval: values contain nan; filter them out first")
    n = x.size
    if n == 0:
        return (math.nan, math.nan, math.nan)
    m = float(x.mean())
    if n == 1:
        return (m, math.nan, math.nan)
    se = float(x.std(ddof=1)) / math.sqrt(n)
    half = _t_quantile(0.5 + c / 2.0, n - 1) * se
    return (m, m - half, m + half)


def binomial_two_sided(k: int, n: int) -> float:
    """Exact two-sided p-value of ``k`` heads in ``n`` fair coin flips (1.0 when ``n == 0``).

    The basis of the sign test and of McNemar's exact test:
    ``min(1, 2 * P[X <= min(k, n - k)])`` with ``X ~ Binomial(n, 1/2)``.
    """
    k, n = int(k), int(n)
    if n < 0 or not 0 <= k <= n:
        raise ValueError(f"need 0 <= k <= n, got k={k}, n={n}")
    return _binomial_two_sided(min(k, n - k), n)


@functools.lru_cache(maxsize=65536)
def _binomial_two_sided(k: int, n: int) -> float:
    """:func:`binomial_two_sided` of ``k <= n - k`` (computed once per (k, n): a report asks
    for the same counts many times)."""
    if n == 0:
        return 1.0
    from scipy import stats

    return float(min(1.0, 2.0 * stats.binom.cdf(k, n, 0.5)))


def sign_test(n_plus: int, n_minus: int) -> float:
    """Two-sided sign test p-value for ``n_plus`` wins against ``n_minus`` losses (ties dropped)."""
    return binomial_two_sided(int(n_plus), int(n_plus) + int(n_minus))


@dataclass(frozen=True)
class PairedTest:
    """The result of one paired comparison of arbitrator ``a`` with ``b`` on the same maps.

    ``diff`` is the mean of ``a - b`` over the ``n`` pairs, with its 95 % t interval
    ``(diff_lo, diff_hi)`` in the metric's unit (for a 0/1 metric: a difference of rates).
    ``n_a_higher`` / ``n_b_higher`` count the pairs where ``a`` (``b``) has the larger value;
    the rest are ties. ``p_value`` is the test's two-sided p-value (1.0 when there is no
    evidence at all, e.g. no pairs or only ties).
    """

    test: str
    n: int
    mean_a: float
    mean_b: float
    diff: float
    diff_lo: float
    diff_hi: float
    n_a_higher: int
    n_b_higher: int
    statistic: float
    p_value: float

    def favours(self, alpha: float = 0.05, higher_is_better: bool = True) -> str | None:
        """``'a'`` or ``'b'`` when that side is significantly better at ``alpha``, else None."""
        if not self.p_value < alpha or not self.diff == self.diff or self.diff == 0.0:
            return None
        a_ahead = (self.diff > 0.0) == higher_is_better
        return "a" if a_ahead else "b"


def _pairs(a, b, dtype) -> tuple[np.ndarray, np.ndarray]:
    x = np.asarray(a, dtype=dtype).ravel()
    y = np.asarray(b, dtype=dtype).ravel()
    if x.shape != y.shape:
        raise ValueError(f"paired samples must have the same length, got {x.size} and {y.size}")
    if dtype is np.float64 and (np.isnan(x).any() or np.isnan(y).any()):
        raise ValueError("paired samples contain nan; filter them out first")
    return x, y


def _paired(test: str, x: np.ndarray, y: np.ndarray, statistic: float, p: float) -> PairedTest:
    d = x.astype(np.float64) - y.astype(np.float64)
    diff, lo, hi = mean_interval(d)
    return PairedTest(
        test=test,
        n=int(d.size),
        mean_a=float(x.mean()) if x.size else math.nan,
        mean_b=float(y.mean()) if y.size else math.nan,
        diff=diff,
        diff_lo=lo,
        diff_hi=hi,
        n_a_higher=int((d > 0).sum()),
        n_b_higher=int((d < 0).sum()),
        statistic=float(statistic),
        p_value=float(p),
    )


def mcnemar_exact(a, b) -> PairedTest:
    """McNemar's exact test for paired 0/1 outcomes (e.g. ``success``).

    Only discordant pairs carry evidence: with ``n_a_higher`` pairs where only ``a`` succeeded
    and ``n_b_higher`` where only ``b`` did, the p-value is the two-sided binomial test of
    those counts against 1/2. ``statistic`` is ``n_a_higher``.
    """
    x, y = _pairs(a, b, bool)
    only_a = int((x & ~y).sum())
    only_b = int((~x & y).sum())
    return _paired("McNemar exact", x, y, only_a, binomial_two_sided(only_a, only_a + only_b))


def paired_t_test(a, b) -> PairedTest:
    """Student's paired t-test of ``mean(a - b) == 0``; ``statistic`` is t.

    Fewer than two pairs, or all differences equal to zero, give p = 1 (no evidence);
    differences that are all equal and non-zero give p = 0.
    """
    x, y = _pairs(a, b, np.float64)
    d = x - y
    if d.size < 2 or not np.any(d):
        return _paired("paired t", x, y, math.nan if d.size < 2 else 0.0, 1.0)
    sd = float(d.std(ddof=1))
    if sd == 0.0:
        return _paired("paired t", x, y, math.copysign(math.inf, float(d[0])), 0.0)
    t = float(d.mean()) / (sd / math.sqrt(d.size))
    from scipy import stats

    p = 2.0 * float(stats.t.sf(abs(t), d.size - 1))
    return _paired("paired t", x, y, t, p)


EXACT_TIES_MAX = 13
"""Up to this many non-zero differences with ties, the Wilcoxon p-value is computed from all
2**n sign patterns (exact, as scipy's own permutation choice, but in one numpy pass)."""
EXACT_MAX = 50
"""Up to this many non-zero differences without ties, the Wilcoxon p-value comes from the
exact null distribution (as scipy's ``method="exact"``)."""


def _abs_ranks(nz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(ranks, sizes)``: average ranks of ``|nz|`` (ties share the mean of their ranks, as
    ``scipy.stats.rankdata``) and the size of each group of equal magnitudes. Ranks are whole
    or half numbers, exact in float64."""
    a = np.abs(nz)
    order = np.argsort(a, kind="mergesort")
    s = a[order]
    first = np.empty(s.size, dtype=bool)
    first[0] = True
    np.not_equal(s[1:], s[:-1], out=first[1:])
    starts = np.flatnonzero(first)
    ends = np.append(starts[1:], s.size)
    group_rank = (starts + ends + 1) / 2.0  # mean of ranks starts+1 .. ends
    ranks = np.empty(s.size, dtype=np.float64)
    ranks[order] = np.repeat(group_rank, ends - starts)
    return ranks, (ends - starts).astype(np.float64)


@functools.lru_cache(maxsize=EXACT_MAX + 1)
def _null_pmf(n: int) -> np.ndarray:
    """P[W+ = r], r = 0 .. n(n+1)/2, of the signed-rank statistic of ``n`` untied non-zero
    differences under the null (each sign a fair coin): the recursion adding one rank at a
    time, as scipy builds it, so that the p-values are scipy's to the last bit."""
    c = np.ones(1, dtype=np.float64)
    for k in range(1, n + 1):
        prev = c
        c = np.zeros(k * (k + 1) // 2 + 1, dtype=np.float64)
        m = prev.size
        c[:m] = prev * 0.5
        c[-m:] += prev * 0.5
    c.setflags(write=False)
    return c


def _exact_p(r_plus: float, n: int) -> float:
    """Two-sided exact p-value of ``W+ = r_plus`` (untied, ``n`` differences):
    ``2 min(P[W+ >= r], P[W+ <= r])`` clipped to 1, each tail summed from the nearer end
    (scipy's ``WilcoxonDistribution``)."""
    pmf = _null_pmf(n)
    mean = n * (n + 1) / 4
    lo, hi = math.floor(r_plus), math.ceil(r_plus)
    sf = pmf[lo:].sum() if lo <= mean else 1 - pmf[:lo].sum()
    cdf = pmf[: hi + 1].sum() if hi <= mean else 1 - pmf[hi + 1 :].sum()
    return float(min(max(2 * min(float(sf), float(cdf)), 0.0), 1.0))


def _normal_p(r_plus: float, n: int, sizes: np.ndarray) -> float:
    """Two-sided p-value of ``W+ = r_plus`` by the normal approximation with the tie
    correction of the variance and no continuity correction (scipy's
    ``method="asymptotic"`` with its default ``correction=False``, operation for
    operation)."""
    count = float(n)
    mn = count * (count + 1.0) * 0.25
    se = count * (count + 1.0) * (2.0 * count + 1.0)
    tie_correct = float(np.sum(sizes**3 - sizes))
    se = math.sqrt((se - tie_correct / 2) / 24)
    z = (r_plus - mn) / se
    from scipy.special import ndtr

    return float(2 * ndtr(-abs(z)))


def _signed_rank_ties_p(ranks: np.ndarray, positive: np.ndarray) -> float:
    """Two-sided p-value of the signed-rank test by full enumeration of the 2**n sign
    patterns, valid with ties (``ranks`` of ``|d|``, ``positive`` where ``d > 0``)."""
    w_plus = float(ranks[positive].sum())
    n = ranks.size
    signs = ((np.arange(2**n)[:, None] >> np.arange(n)) & 1).astype(bool)
    null = (signs * ranks).sum(axis=1)
    tol = 1e-9 * max(1.0, float(ranks.sum()))
    lower = float(np.mean(null <= w_plus + tol))
    upper = float(np.mean(null >= w_plus - tol))
    return min(1.0, 2.0 * min(lower, upper))


def signed_rank_p(d) -> tuple[float, float]:
    """``(W, p)`` of the two-sided Wilcoxon signed-rank test of differences ``d`` (zeros
    dropped; W the smaller rank sum; ``(0, 1)`` when none is left), by the method
    :func:`wilcoxon_signed_rank` documents."""
    d = np.asarray(d, dtype=np.float64).ravel()
    nz = d[d != 0.0]
    if nz.size == 0:
        return 0.0, 1.0
    ranks, sizes = _abs_ranks(nz)
    positive = nz > 0
    r_plus = float(ranks[positive].sum())
    r_minus = float(ranks[~positive].sum())
    w = min(r_plus, r_minus)
    n = nz.size
    ties = sizes.size < n
    if ties and n <= EXACT_TIES_MAX:
        return w, _signed_rank_ties_p(ranks, positive)
    if not ties and n <= EXACT_MAX:
        return w, _exact_p(r_plus, n)
    return w, _normal_p(r_plus, n, sizes)


def wilcoxon_signed_rank(a, b) -> PairedTest:
    """Wilcoxon signed-rank test of paired values (zero differences dropped, as Wilcoxon did).

    Used for ``cum_reward``, steps and prizes collected, whose distributions are far from
    normal (a capture costs -100 at once). ``statistic`` is W, the smaller rank sum. The
    p-value is exact for up to :data:`EXACT_MAX` differences without ties (the exact null
    distribution) and for up to :data:`EXACT_TIES_MAX` with ties (enumeration), else the
    normal approximation with the tie correction of the variance (no continuity correction,
    scipy's default). No non-zero difference gives
    p = 1. The p-values are ``scipy.stats.wilcoxon``'s (``zero_method="wilcox"``, the exact
    or asymptotic method as above), computed here without its per-call overhead (the report
    runs thousands of these tests).
    """
    x, y = _pairs(a, b, np.float64)
    w, p = signed_rank_p(x - y)
    return _paired("Wilcoxon signed-rank", x, y, w, p)


PAIRED_TESTS = {"binary": mcnemar_exact, "continuous": wilcoxon_signed_rank}
"""The paired test used for each kind of metric (see :mod:`modarb.analysis.metrics`)."""


# --- counts against counts, and many tests at once ----------------------------------------


def holm(p_values: Sequence[float]) -> np.ndarray:
    """Holm's step-down adjusted p-values, in the input's order.

    Sorted ascending, ``p_(i)`` (i = 1 .. m) becomes ``max_{j <= i} min(1, (m - j + 1) p_(j))``;
    a hypothesis is rejected at family-wise level alpha when its adjusted p-value is below
    alpha. Controls the chance of any false rejection among the m without assuming
    independence.

    >>> holm([0.01, 0.04, 0.03]).round(4).tolist()
    [0.03, 0.06, 0.06]
    """
    p = np.asarray(p_values, dtype=np.float64).ravel()
    if p.size == 0:
        return p.copy()
    if np.isnan(p).any() or (p < 0).any() or (p > 1).any():
        raise ValueError("p-values must lie in [0, 1]")
    m = p.size
    order = np.argsort(p, kind="stable")
    scaled = np.minimum(1.0, (m - np.arange(m)) * p[order])
    adjusted = np.maximum.accumulate(scaled)
    out = np.empty(m, dtype=np.float64)
    out[order] = adjusted
    return out


def fisher_two_sided(k1: int, n1: int, k2: int, n2: int) -> float:
    """Two-sided p-value of Fisher's exact test that ``k1 / n1`` and ``k2 / n2`` are draws of
    one success probability (the 2 x 2 table ``[[k1, n1 - k1], [k2, n2 - k2]]``)."""
    for k, n in ((k1, n1), (k2, n2)):
        if n < 1 or not 0 <= k <= n:
            raise ValueError(f"need 0 <= successes <= n and n >= 1, got {k} of {n}")
    return _fisher_two_sided(int(k1), int(n1), int(k2), int(n2))


@functools.lru_cache(maxsize=16384)
def _fisher_two_sided(k1: int, n1: int, k2: int, n2: int) -> float:
    """:func:`fisher_two_sided`, computed once per table (the report and the overview test
    the same counts)."""
    try:
        from scipy.special._ufuncs import _hypergeom_cdf, _hypergeom_pmf, _hypergeom_sf
    except ImportError:  # a scipy without them: its own test, slower
        from scipy.stats import fisher_exact

        return float(fisher_exact([[k1, n1 - k1], [k2, n2 - k2]]).pvalue)
    return _fisher_steps(k1, n1, k2, n2, _hypergeom_pmf, _hypergeom_cdf, _hypergeom_sf)


def _fisher_steps(k1, n1, k2, n2, pmf_, cdf_, sf_) -> float:
    """``scipy.stats.fisher_exact([[k1, n1 - k1], [k2, n2 - k2]]).pvalue`` (two-sided),
    step by step as scipy 1.17 computes it, on the hypergeometric kernels its distribution
    object calls (``pmf_``, ``cdf_``, ``sf_``: Boost's, argument order ``(k, good, draws,
    total)``), without that object's argument handling (about 0.1 ms a call, a dozen calls
    a table): the same p-value to the bit (tests/analysis/test_published.py compares them
    on thousands of tables)."""
    if n1 == 0 or n2 == 0 or k1 + k2 == 0 or k1 + k2 == n1 + n2:
        return 1.0  # a row or a column of the table sums to 0
    total, good, draws = n1 + n2, n1, k1 + k2
    lo, hi = max(draws - (total - good), 0), min(good, draws)  # the support

    def pmf(x: int) -> float:
        return float(np.clip(pmf_(x, good, draws, total), 0, 1)) if lo <= x <= hi else 0.0

    def cdf(x: int) -> float:
        if x >= hi:
            return 1.0
        return float(np.clip(cdf_(x, good, draws, total), 0, 1)) if x >= lo else 0.0

    def sf(x: int) -> float:
        if x < lo:
            return 1.0
        return float(np.clip(sf_(x, good, draws, total), 0, 1)) if x < hi else 0.0

    def search(f, d: float, a: int, b: int) -> int:  # scipy's _binary_search
        while a < b:
            mid = a + (b - a) // 2
            v = f(mid)
            if v < d:
                a = mid + 1
            elif v > d:
                b = mid - 1
            else:
                return mid
        return a if f(a) <= d else a - 1

    mode = int((draws + 1) * (n1 + 1) / (total + 2))
    pexact = pmf(k1)
    pmode = pmf(mode)
    gamma = 1 + 1e-14
    if abs(pexact - pmode) / max(pexact, pmode) <= 1e-14:
        return 1.0
    if k1 < mode:
        p = cdf(k1)
        if pmf(draws) > pexact * gamma:
            return min(p, 1.0)
        p += sf(search(lambda x: -pmf(x), -pexact * gamma, mode, draws))
    else:
        p = sf(k1 - 1)
        if pmf(0) > pexact * gamma:
            return min(p, 1.0)
        p += cdf(search(pmf, pexact * gamma, 0, mode))
    return min(p, 1.0)
