"""The thesis's stated numbers and qualitative claims, checked against a run.

Stated numbers (Chapter 3, 3; Module Combination): a success rate of 92.5 % at (p_obstacle,
p_chase) = (0.0, 0.5), 69.14 steps to succeed at (0.0, 1.0), and at (0.5, 1.0) a 2.5 % success
rate with at least 59.5 % of the prizes collected in failed trials. :func:`check_values` sets
each beside our estimate and its 95 % interval.

Claims (Chapter 4, 5), each tested with paired tests across arbitrators (every arbitrator
plays the same maps, see :mod:`modarb.analysis.compare`):

(a) combination has the highest cumulative reward in most settings;
(b) voting has a higher success rate than combination in medium and difficult tasks;
(c) selection is the worst overall, but does best at low p_obstacle and high p_chase;
(d) combination takes the fewest steps to succeed in most settings;
(e) combination collects the most prizes in failed trials in most settings.

How a claim becomes a verdict:

* "A is best in most settings" ((a), (d), (e)): in each setting, A is *best* when its paired
  mean difference against every other arbitrator favours A, and *behind* when the difference
  against some arbitrator favours that one; a setting where A only shares the lead is a tie
  and left out. Under the null "A is best in half the settings" the number of best settings
  among the n best-or-behind ones is Binomial(n, 1/2). The verdict is *agree* when A is best
  in more than half of them with a two-sided binomial p-value below
  :data:`~modarb.analysis.compare.ALPHA`, *differ* when it is best in fewer than half with p
  below alpha, else *inconclusive*. The per-setting paired tests (McNemar exact for a rate,
  Wilcoxon signed-rank otherwise) are reported as counts of significant wins.
* "A beats B on a set of settings" ((b), (c)): one paired test pooled over every map of those
  settings; *agree* when it is significant in the claimed direction, *differ* when it is
  significant in the other, else *inconclusive*.
* Task difficulty is ``p_obstacle + p_chase`` (Chapter 4, 5). Easy, medium and difficult are
  the lower, middle and upper thirds of the run's range of difficulty (thesis grid: 0.5-1.5,
  so easy < 0.833 <= medium < 1.167 <= difficult); equal-width thirds rather than equal-count
  terciles, so a band means the same difficulty whatever the grid's density.
* "Low p_obstacle and high p_chase" is p_obstacle <= 0.05 and p_chase >= 0.9 (the thesis grid's
  lowest two and highest three values); a grid without such settings uses its lowest
  p_obstacle and highest p_chase.

A claim with several parts agrees when all its primary parts agree, differs when one
differs, and is inconclusive otherwise; secondary parts are context and do not vote.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np
import pyarrow as pa

from modarb.analysis._memo import derived
from modarb.analysis.compare import ALPHA, Setting, compare_settings, pooled_test
from modarb.analysis.metrics import (
    CUM_REWARD,
    PERC_COLLECTED_FAILED,
    SETTING,
    STEPS_SUCCESS,
    SUCCESS,
    MIN_N,
    N_COLUMNS,
    Metric,
    arbitrator_codes,
    arbitrator_order,
)
from modarb.analysis.stats import PairedTest, binomial_two_sided
from modarb.schema import task_difficulty

AGREE, DIFFER, INCONCLUSIVE = "agree", "differ", "inconclusive"
TOO_FEW = "too few"
"""The verdict on a stated number whose estimate rests on fewer than :data:`MIN_N` trials:
its interval is too wide to agree or differ with anything (a rate from 2 trials spans
nearly 0-100 %)."""
LOW_P_OBSTACLE = 0.05
HIGH_P_CHASE = 0.9
"""Region of claim (c): p_obstacle <= LOW_P_OBSTACLE and p_chase >= HIGH_P_CHASE."""
BANDS = ("easy", "medium", "difficult")
_TOL = 1e-9


# --- stated numbers ---------------------------------------------------------------------------


@dataclass(frozen=True)
class ThesisValue:
    """A number the thesis states for one arbitrator at one setting."""

    text: str
    arbitrator: str
    metric: Metric
    p_obstacle: float
    p_chase: float
    value: float
    """In the metric's display unit (percent for rates)."""
    at_least: bool = False
    """The thesis says "at least" this value."""


THESIS_VALUES = (
    ThesisValue("success rate", "combination", SUCCESS, 0.0, 0.5, 92.5),
    ThesisValue("steps to succeed", "combination", STEPS_SUCCESS, 0.0, 1.0, 69.14),
    ThesisValue("success rate", "combination", SUCCESS, 0.5, 1.0, 2.5),
    ThesisValue(
        "prizes collected in failed trials",
        "combination",
        PERC_COLLECTED_FAILED,
        0.5,
        1.0,
        59.5,
        at_least=True,
    ),
)
"""Chapter 3, 3: the numbers stated for Module Combination (Figure 5)."""


@dataclass(frozen=True)
class ValueCheck:
    """A stated number beside ours. ``n`` counts the trials behind our estimate; the
    estimate and interval are nan when the setting is not in the run."""

    spec: ThesisValue
    in_grid: bool
    n: int
    ours: float
    lo: float
    hi: float
    verdict: str
    note: str


def _find(summary: pa.Table, arbitrator: str, p_obstacle: float, p_chase: float) -> int | None:
    arb = np.asarray(summary.column("arbitrator").to_pylist(), dtype=object)
    po = summary.column("p_obstacle").to_numpy(zero_copy_only=False)
    pc = summary.column("p_chase").to_numpy(zero_copy_only=False)
    rows = np.nonzero(
        (arb == arbitrator) & (np.abs(po - p_obstacle) < _TOL) & (np.abs(pc - p_chase) < _TOL)
    )[0]
    return int(rows[0]) if rows.size else None


def check_values(
    summary: pa.Table, values: Iterable[ThesisValue] = THESIS_VALUES
) -> list[ValueCheck]:
    """Each stated number beside our estimate at the same setting (from
    :func:`~modarb.analysis.summary.summarize`'s table).

    An exact number *agrees* when it lies inside our 95 % interval and *differs* otherwise;
    an "at least" number agrees when our whole interval is at or above it, differs when our
    whole interval is below it, else is inconclusive. A setting missing from the grid is
    inconclusive; an estimate from fewer than :data:`MIN_N` trials gets no verdict but
    :data:`TOO_FEW`.
    """
    out = []
    for v in values:
        r = _find(summary, v.arbitrator, v.p_obstacle, v.p_chase)
        where = f"(p_obstacle {v.p_obstacle:g}, p_chase {v.p_chase:g})"
        if r is None:
            out.append(
                ValueCheck(
                    v,
                    False,
                    0,
                    math.nan,
                    math.nan,
                    math.nan,
                    INCONCLUSIVE,
                    f"setting {where} of {v.arbitrator} is not in this run",
                )
            )
            continue
        m = v.metric
        n_col = N_COLUMNS[m.applies_to]
        n = int(summary.column(n_col)[r].as_py())
        ours, lo, hi = (
            float(summary.column(c)[r].as_py()) * m.scale for c in (m.mean_col, m.lo_col, m.hi_col)
        )
        if n < MIN_N or not (math.isfinite(lo) and math.isfinite(hi)):
            verdict, note = TOO_FEW, f"{n} trials, fewer than the {MIN_N} a check needs"
        elif v.at_least:
            verdict = AGREE if lo >= v.value else DIFFER if hi < v.value else INCONCLUSIVE
            note = (
                "our interval is at or above it"
                if verdict == AGREE
                else "our interval is below it"
                if verdict == DIFFER
                else "our interval contains it"
            )
        else:
            verdict = AGREE if lo <= v.value <= hi else DIFFER
            note = (
                "inside our interval"
                if verdict == AGREE
                else ("above our interval" if v.value > hi else "below our interval")
            )
        out.append(ValueCheck(v, True, n, ours, lo, hi, verdict, note))
    return out


# --- claims -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Part:
    """One tested statement of a claim: our numbers, the test, the verdict."""

    statement: str
    verdict: str
    evidence: str
    test: str
    primary: bool = True
    rows: list[list[str]] = field(default_factory=list)
    """Detail table rows (header first), may be empty."""


@dataclass(frozen=True)
class Claim:
    key: str
    """'a' .. 'e'."""
    title: str
    """The claim in one line, ours."""
    thesis: str
    """The claim in the thesis's words (Chapter 4, 5)."""
    parts: list[Part]
    explanation: str
    """What could explain a difference from the thesis."""

    @property
    def verdict(self) -> str:
        return combine([p.verdict for p in self.parts if p.primary])


def combine(verdicts: list[str]) -> str:
    """All agree -> agree; any differ -> differ; otherwise (or none) inconclusive."""
    if verdicts and all(v == AGREE for v in verdicts):
        return AGREE
    return DIFFER if DIFFER in verdicts else INCONCLUSIVE


def settings_of(trials: pa.Table) -> list[Setting]:
    """The distinct ``(p_obstacle, p_chase)`` of ``trials``, sorted (computed once per
    table)."""

    def compute() -> tuple[Setting, ...]:
        po, pc = (
            trials.column(c).to_numpy(zero_copy_only=False).astype(np.float64) for c in SETTING
        )
        order = np.lexsort((pc, po))
        po, pc = po[order], pc[order]
        new = np.ones(po.size, dtype=bool)
        new[1:] = (po[1:] != po[:-1]) | (pc[1:] != pc[:-1])
        return tuple(zip(po[new].tolist(), pc[new].tolist(), strict=True))

    return list(derived(trials, "settings", compute))


def difficulty_bands(
    settings: Iterable[Setting],
) -> tuple[dict[str, list[Setting]], tuple[float, float]]:
    """Settings split into easy / medium / difficult thirds of the range of ``p_obstacle +
    p_chase``, and the two cut points. A run of a single difficulty is all 'medium'."""
    s = sorted(settings)
    d = task_difficulty([x[0] for x in s], [x[1] for x in s])
    lo, hi = float(d.min()), float(d.max())
    cuts = (lo + (hi - lo) / 3.0, lo + 2.0 * (hi - lo) / 3.0)
    bands: dict[str, list[Setting]] = {b: [] for b in BANDS}
    for setting, x in zip(s, d.tolist(), strict=True):
        if hi - lo < _TOL:
            bands["medium"].append(setting)
        else:
            band = "easy" if x < cuts[0] - _TOL else "medium" if x < cuts[1] - _TOL else "difficult"
            bands[band].append(setting)
    return bands, cuts


def corner_region(settings: Iterable[Setting]) -> tuple[list[Setting], str]:
    """The settings of claim (c)'s second part, and how they were chosen."""
    s = sorted(settings)
    region = [x for x in s if x[0] <= LOW_P_OBSTACLE + _TOL and x[1] >= HIGH_P_CHASE - _TOL]
    if region:
        return region, f"p_obstacle <= {LOW_P_OBSTACLE:g} and p_chase >= {HIGH_P_CHASE:g}"
    po = min(x[0] for x in s)
    pc = max(x[1] for x in s)
    return [(po, pc)], (
        f"the grid has no setting with p_obstacle <= {LOW_P_OBSTACLE:g} and "
        f"p_chase >= {HIGH_P_CHASE:g}; used its corner ({po:g}, {pc:g})"
    )


def fmt_value(metric: Metric, x: float) -> str:
    """A value of ``metric`` in its display unit (rates in percent)."""
    if not math.isfinite(x):
        return "n/a"
    x = x * metric.scale
    return f"{x:.1f}%" if metric.scale == 100.0 else f"{x:.2f}"


def fmt_p(p: float) -> str:
    return "n/a" if not math.isfinite(p) else "< 0.001" if p < 0.001 else f"{p:.3f}"


def _diff_text(metric: Metric, t: PairedTest, a: str, b: str) -> str:
    if t.n == 0:
        return f"{a} vs {b}: no paired trials"
    unit = " points" if metric.scale == 100.0 else ""
    s = metric.scale
    return (
        f"{a} {fmt_value(metric, t.mean_a)} vs {b} {fmt_value(metric, t.mean_b)} "
        f"(difference {t.diff * s:+.2f}{unit}, 95% CI [{t.diff_lo * s:+.2f}, "
        f"{t.diff_hi * s:+.2f}], {t.n} pairs, {t.test} p {fmt_p(t.p_value)})"
    )


def _directional(
    t: PairedTest, metric: Metric, a_should_win: bool = True, alpha: float = ALPHA
) -> str:
    side = t.favours(alpha, metric.higher_is_better)
    if side is None:
        return INCONCLUSIVE
    return AGREE if (side == "a") == a_should_win else DIFFER


def best_in_most(
    trials: pa.Table,
    metric: Metric,
    a: str,
    rivals: list[str],
    settings: list[Setting] | None = None,
    alpha: float = ALPHA,
) -> Part:
    """Part "``a`` is best on ``metric`` in most settings" (see the module docstring)."""
    statement = (
        f"{a} has the {'highest' if metric.higher_is_better else 'lowest'} "
        f"{metric.noun} in most settings"
    )
    comps = [compare_settings(trials, metric, a, r, settings, alpha) for r in rivals]
    tested = sorted(set().union(*(c.tests for c in comps))) if comps else []
    best = [s for s in tested if all(c.favour(s) > 0 for c in comps if s in c.tests)]
    worse = [s for s in tested if any(c.favour(s) < 0 for c in comps)]
    hib = metric.higher_is_better
    sig_best = [
        s
        for s in tested
        if all(c.tests[s].favours(alpha, hib) == "a" for c in comps if s in c.tests)
    ]
    beaten = [
        s
        for s in tested
        if any(c.tests[s].favours(alpha, hib) == "b" for c in comps if s in c.tests)
    ]
    # A setting where `a` shares the lead (no rival ahead, one level with it) is a tie and is
    # left out, as a sign test drops ties.
    n = len(best) + len(worse)
    p = binomial_two_sided(len(best), n)
    if n == 0:
        verdict = INCONCLUSIVE
    elif 2 * len(best) > n and p < alpha:
        verdict = AGREE
    elif 2 * len(best) < n and p < alpha:
        verdict = DIFFER
    else:
        verdict = INCONCLUSIVE
    ties = len(tested) - n
    evidence = (
        f"{a} is best in {len(best)} of {n} settings and behind another arbitrator in "
        f"{len(worse)}{f' ({ties} tied settings left out)' if ties else ''}; "
        f"significantly better than every other arbitrator in {len(sig_best)}, "
        f"significantly worse than at least one in {len(beaten)}; binomial test "
        f"against half the settings: p {fmt_p(p)}."
    )
    if metric.applies_to != "all":
        which = "succeeded" if metric.applies_to == "success" else "failed"
        evidence += f" Pairs are the maps where both arbitrators {which}."
    rows = [
        [
            "against",
            "settings tested",
            f"{a} better",
            "rival better",
            f"{a} significantly better",
            "rival significantly better",
            "sign test p",
        ]
    ]
    for c in comps:
        rows.append(
            [
                c.b,
                str(c.n_settings),
                str(c.a_better),
                str(c.b_better),
                str(c.a_significant),
                str(c.b_significant),
                fmt_p(c.sign_p),
            ]
        )
    test = (
        f"per setting, paired {'McNemar exact' if metric.kind == 'binary' else 'Wilcoxon'} "
        f"test of {a} against each rival; across settings, binomial test of the number "
        f"of settings where {a} is best (alpha {alpha:g})"
    )
    return Part(statement, verdict, evidence, test, rows=rows)


def _pooled_part(
    trials: pa.Table,
    metric: Metric,
    a: str,
    b: str,
    settings: list[Setting],
    where: str,
    primary: bool = True,
    alpha: float = ALPHA,
) -> Part:
    better = "higher" if metric.higher_is_better else "lower"
    statement = f"{a} has a {better} {metric.noun} than {b} in {where}"
    if not settings:
        return Part(
            statement, INCONCLUSIVE, f"no setting of the run is in {where}", "none", primary
        )
    t = pooled_test(trials, metric, a, b, settings)
    verdict = _directional(t, metric, True, alpha) if t.n else INCONCLUSIVE
    test = (
        f"{t.test} test pooled over the paired trials of {len(settings)} settings (alpha {alpha:g})"
    )
    return Part(statement, verdict, _diff_text(metric, t, a, b) + ".", test, primary)


def _missing(names: list[str], have: list[str]) -> str | None:
    gone = [n for n in names if n not in have]
    return None if not gone else f"the run has no trials of {', '.join(gone)}"


TITLES = {
    "a": "combination has the highest cumulative reward in most settings",
    "b": "voting has a higher success rate than combination in medium and difficult tasks",
    "c": "selection is the worst overall, but does best at low p_obstacle and high p_chase",
    "d": "combination takes the fewest steps to succeed in most settings",
    "e": "combination collects the most prizes in failed trials in most settings",
}
_EXPLAIN_TRAINING = (
    "The thesis does not state lambda, the number of training episodes per placement, the "
    "step cap of a training episode or how exactly epsilon and alpha are annealed; modarb's "
    "defaults for these (see the Setup section) shape every module's Q values, hence the "
    "size of each module's vote."
)
EXPLANATIONS = {
    "a": (
        "Cumulative reward adds +10 per prize, -10 for every step that ends on an obstacle "
        "and -100 for a capture, so over long failed trials it mostly counts obstacle "
        "steps. "
        "Combination's softmax (whose temperature the thesis does not give) and the scale "
        "of the learned Q values decide how often it steps on obstacles. " + _EXPLAIN_TRAINING
    ),
    "b": (
        "Which arbitrator survives harder tasks depends on how strongly the predator "
        "module's Q values dominate the sum (combination) or the weighted vote (voting), "
        "which depends on training details the thesis leaves open, on combination's softmax "
        "temperature and on how ties between equal votes are broken (modarb: uniformly at "
        "random). Our easy/medium/difficult bands are our own definition."
    )
    + " "
    + _EXPLAIN_TRAINING,
    "c": (
        "Selection follows one module at a time, the one whose Q values spread most; how "
        "often the predator module wins that contest depends on the learned Q values "
        "(training details) and on the predator's behaviour at p_chase < 1. The region "
        "'very low p_obstacle, high p_chase' is our reading of the thesis's words. "
        + _EXPLAIN_TRAINING
    ),
    "d": (
        "Steps to succeed are averaged over successful trials only, so an arbitrator that "
        "succeeds only on easy maps looks fast; we compare on maps both arbitrators solved. "
        "Softmax exploration in combination adds detours; the step limit (1000) caps slow "
        "successes. " + _EXPLAIN_TRAINING
    ),
    "e": (
        "Prizes collected in failures depend on whether failures are captures (early) or "
        "time-outs (late, after long wandering); the thesis notes high p_chase leads to "
        "time-outs. We compare on maps both arbitrators failed. " + _EXPLAIN_TRAINING
    ),
}


QUOTES = {
    "a": (
        "For cumulative reward in Figure 7, Module Combination has the highest average "
        "reward under most settings."
    ),
    "b": (
        "For another important criterion success rate in Figure 8, although Module "
        "Combination (blue) has best performance for easy tasks, Module Voting (yellow) "
        "achieves higher overall success rate, for medium and difficult tasks."
    ),
    "c": (
        "Overall, Module Combination and Module Voting algorithms have better performance "
        "than Module Selection algorithm. [...] Module Selection (red) does the best when "
        "p_obstacle is very low while p_chase is high."
    ),
    "d": (
        "Figure 9 shows average number of steps needed to complete a successful trial. "
        "Module Combination (blue) takes the fewest steps in most situations. However, for "
        "difficult tasks, Module Voting algorithm requires fewer steps."
    ),
    "e": ("Module Combination collects more prizes than other two algorithms under most settings."),
}
"""The claims in the thesis's words (Chapter 4, 5)."""


def check_claims(trials: pa.Table, alpha: float = ALPHA) -> list[Claim]:
    """Test claims (a)-(e) of Chapter 4, 5 on ``trials`` (see the module docstring).

    A claim whose arbitrators are missing from the run is inconclusive, saying so. The
    claims are tested once per table and ``alpha`` (the run's report and ``modarb
    reproduce``'s overview both show them).
    """
    return list(derived(trials, ("claims", float(alpha)), lambda: _check_claims(trials, alpha)))


def _check_claims(trials: pa.Table, alpha: float) -> list[Claim]:
    have = arbitrator_order(arbitrator_codes(trials)[0])
    settings = settings_of(trials)
    bands, _ = difficulty_bands(settings)
    band_text = {b: f"{b} tasks ({len(bands[b])} settings)" for b in BANDS}

    def others(a: str) -> list[str]:
        return [x for x in have if x != a and x in ("combination", "voting", "selection")]

    def unavailable(subject: str, needs: list[str]) -> str | None:
        return _missing(needs, have) or (
            None if others(subject) else "the run has no other thesis arbitrator"
        )

    def claim(key: str, parts: list[Part]) -> Claim:
        return Claim(key, TITLES[key], QUOTES[key], parts, EXPLANATIONS[key])

    def parts_a() -> list[Part]:
        return [best_in_most(trials, CUM_REWARD, "combination", others("combination"), alpha=alpha)]

    def parts_b() -> list[Part]:
        parts = [
            _pooled_part(
                trials, SUCCESS, "voting", "combination", bands[b], band_text[b], alpha=alpha
            )
            for b in ("medium", "difficult")
        ]
        parts.append(
            _pooled_part(
                trials,
                SUCCESS,
                "combination",
                "voting",
                bands["easy"],
                band_text["easy"],
                primary=False,
                alpha=alpha,
            )
        )
        return parts

    def parts_c() -> list[Part]:
        rivals = others("selection")
        overall = [
            _pooled_part(
                trials,
                m,
                r,
                "selection",
                settings,
                f"all {len(settings)} settings pooled",
                alpha=alpha,
            )
            for r in rivals
            for m in (SUCCESS, CUM_REWARD)
        ]
        worst = Part(
            "selection is the worst overall (success rate and cumulative reward, "
            "against each other arbitrator)",
            combine([p.verdict for p in overall]),
            " ".join(p.evidence for p in overall),
            "McNemar exact (success) and Wilcoxon (cum_reward) tests pooled over "
            f"every paired trial of the run (alpha {alpha:g})",
        )
        region, how = corner_region(settings)
        corner = [
            _pooled_part(trials, SUCCESS, "selection", r, region, how, alpha=alpha) for r in rivals
        ]
        best = Part(
            f"selection has the highest success rate where {how}",
            combine([p.verdict for p in corner]),
            " ".join(p.evidence for p in corner),
            f"McNemar exact tests pooled over the {len(region)} settings (alpha {alpha:g})",
        )
        return [worst, best]

    def parts_d() -> list[Part]:
        parts = [
            best_in_most(trials, STEPS_SUCCESS, "combination", others("combination"), alpha=alpha)
        ]
        if "voting" in have:
            parts.append(
                _pooled_part(
                    trials,
                    STEPS_SUCCESS,
                    "voting",
                    "combination",
                    bands["difficult"],
                    band_text["difficult"],
                    primary=False,
                    alpha=alpha,
                )
            )
        return parts

    def parts_e() -> list[Part]:
        return [
            best_in_most(
                trials, PERC_COLLECTED_FAILED, "combination", others("combination"), alpha=alpha
            )
        ]

    plan = (
        ("a", "combination", ["combination"], parts_a),
        ("b", "voting", ["voting", "combination"], parts_b),
        ("c", "selection", ["selection"], parts_c),
        ("d", "combination", ["combination"], parts_d),
        ("e", "combination", ["combination"], parts_e),
    )
    claims = []
    for key, subject, needs, parts in plan:
        why = unavailable(subject, needs)
        claims.append(
            claim(
                key,
                [Part(TITLES[key], INCONCLUSIVE, f"Not testable: {why}.", "none")]
                if why
                else parts(),
            )
        )
    return claims


def band_description(trials: pa.Table) -> str:
    """One sentence: how the run's settings split into easy / medium / difficult."""
    bands, cuts = difficulty_bands(settings_of(trials))
    counts = ", ".join(f"{b} {len(bands[b])}" for b in BANDS)
    return (
        f"Task difficulty = p_obstacle + p_chase; easy < {cuts[0]:.3f} <= medium < "
        f"{cuts[1]:.3f} <= difficult (equal thirds of the run's range); settings per "
        f"band: {counts}."
    )
