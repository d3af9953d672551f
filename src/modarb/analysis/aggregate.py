"""Aggregate statistics over settings and training seeds (Agarwal et al. 2021).

"Deep Reinforcement Learning at the Edge of the Statistical Precipice" (Agarwal, Schwarzer,
Castro, Courville, Bellemare; NeurIPS 2021) asks for aggregates that are robust to a few
outlying tasks and carry their uncertainty: the **median** and the **interquartile mean**
(IQM) over tasks, the **probability of improvement** of one algorithm over another and
**performance profiles**, each with a bootstrap interval. Here a *task* is a setting
``(p_obstacle, p_chase)`` of a sweep and a *run* one set of modules trained with one training
seed, so a score matrix has shape ``(n_seeds, n_settings)`` and holds each setting's success
rate as a fraction in [0, 1] (one value per setting when a run has one training seed).

=========================== ===================================================================
statistic                   definition, for a score matrix ``x[s, t]`` (seed s, setting t)
=========================== ===================================================================
mean                        mean of every ``x[s, t]``
median                      median over settings of the per-setting mean over seeds
IQM                         mean of the middle 50 % of every ``x[s, t]`` pooled (the lowest and
                            highest ``floor(n / 4)`` of the ``n`` values dropped, as
                            ``scipy.stats.trim_mean(x, 0.25)``)
P(X > Y)                    mean over settings of ``P(x_t > y_t)``, each the share of seed
                            pairs ``(i, j)`` with ``x[i, t] > y[j, t]``, ties counting 1/2
                            (the Mann-Whitney U statistic over ``n_x n_y``)
profile at tau              share of every ``x[s, t]`` with ``x[s, t] >= tau``
=========================== ===================================================================

**Intervals.** Percentile intervals of a bootstrap (:func:`bootstrap_indices`) that resamples
``over``:

* ``"seeds"``: within each setting, the seeds with replacement: the stratified bootstrap of
  Agarwal et al. (strata are the settings, which stay fixed); zero width with one seed;
* ``"settings"``: the settings with replacement (each drawn setting keeps its seeds): how much
  an aggregate depends on which settings the grid holds;
* ``"settings+seeds"``: both, settings first and then seeds within each drawn setting.

The settings drawn are the same for every arbitrator (they play the same settings); seeds
are drawn independently per arbitrator (rliable's stratified independent bootstrap), as
P(X > Y) treats every pair of runs as independent. No level resamples maps: the noise of a
setting's success rate over its maps is in the per-setting Wilson intervals of the summary,
not here. Everything is computed with numpy on arrays of shape ``(reps, ...)`` at once,
deterministic given ``seed``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pyarrow as pa

from modarb.analysis.metrics import (
    SETTING,
    arbitrator_codes,
    arbitrator_order,
    check_trials,
    distinct_settings,
)

REPS = 2000
"""Bootstrap replicates of every interval (rliable's default for interval estimates)."""
CONFIDENCE = 0.95
OVER = ("seeds", "settings", "settings+seeds")
"""What a bootstrap may resample (module docstring)."""
TAUS = np.round(np.linspace(0.0, 1.0, 101), 9)
"""Thresholds of the performance profiles: success rates 0, 0.01, ..., 1."""


# --- the statistics, on arrays whose last axes are (seeds, settings) --------------------------


def _scores(x) -> np.ndarray:
    a = np.asarray(x, dtype=np.float64)
    if a.ndim == 1:
        a = a[None, :]
    if a.ndim != 2 or a.shape[0] < 1 or a.shape[1] < 1:
        raise ValueError(
            f"scores must be a (n_seeds, n_settings) array with at least one value, got shape "
            f"{a.shape}"
        )
    if not np.isfinite(a).all():
        raise ValueError("scores must be finite numbers (a setting without a score has no place)")
    return a


def mean_score(x) -> float:
    """Mean of every score (seeds and settings pooled)."""
    return float(_scores(x).mean())


def median_score(x) -> float:
    """Median over settings of the per-setting mean over seeds.

    >>> median_score([[0.1, 0.5, 0.9], [0.3, 0.5, 0.7]])
    0.5
    """
    return float(np.median(_scores(x).mean(axis=0)))


def _trim_sorted(v: np.ndarray) -> np.ndarray:
    """IQM along the last axis of ``v`` (values sorted along it)."""
    n = v.shape[-1]
    cut = int(0.25 * n)  # as scipy.stats.trim_mean: floor(proportion * n) from each end
    return v[..., cut : n - cut].mean(axis=-1)


def iqm(x) -> float:
    """Interquartile mean of every score pooled: the mean of the middle 50 %.

    >>> iqm([[0.0, 0.2, 0.4, 1.0]])  # drops 0.0 and 1.0
    0.30000000000000004
    """
    v = np.sort(_scores(x).ravel())
    return float(_trim_sorted(v))


def _poi(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """P(X > Y) over the last two axes ``(seeds, settings)``; leading axes are kept."""
    gt = x[..., :, None, :] > y[..., None, :, :]
    eq = x[..., :, None, :] == y[..., None, :, :]
    per_setting = gt.mean(axis=(-3, -2)) + 0.5 * eq.mean(axis=(-3, -2))
    return per_setting.mean(axis=-1)


def probability_of_improvement(x, y) -> float:
    """P(X > Y): the mean over settings of the chance that a run of X beats a run of Y there
    (ties 1/2). ``x`` and ``y`` are ``(seeds, settings)`` arrays on the same settings (their
    seed counts may differ).

    >>> probability_of_improvement([[0.5, 0.2, 0.9]], [[0.4, 0.2, 1.0]])  # (1 + 0.5 + 0) / 3
    0.5
    """
    a, b = _scores(x), _scores(y)
    if a.shape[1] != b.shape[1]:
        raise ValueError(f"x and y must cover the same settings, got {a.shape[1]} and {b.shape[1]}")
    return float(_poi(a, b))


def performance_profile(x, taus=TAUS) -> np.ndarray:
    """The share of scores at or above each ``tau`` (seeds and settings pooled).

    >>> performance_profile([[0.0, 0.5, 1.0]], [0.0, 0.5, 0.75]).tolist()
    [1.0, 0.6666666666666666, 0.3333333333333333]
    """
    v = _scores(x).ravel()
    t = np.asarray(taus, dtype=np.float64).ravel()
    return (v[:, None] >= t[None, :]).mean(axis=0)


# --- the bootstrap ----------------------------------------------------------------------------


def _check_over(over: str) -> str:
    if over not in OVER:
        raise ValueError(f"over must be one of {OVER}, got {over!r}")
    return over


def bootstrap_indices(
    n_seeds: int,
    n_settings: int,
    over: str,
    reps: int = REPS,
    seed: int = 0,
    n_groups: int = 1,
) -> tuple[np.ndarray, np.ndarray]:
    """Resampling indices ``(seed_index, setting_index)`` of shapes ``(n_groups, reps,
    n_seeds, n_settings)`` and ``(reps, n_seeds, n_settings)``: replicate r of group g holds
    score ``x_g[seed_index[g, r, s, t], setting_index[r, s, t]]`` at position ``(s, t)``.

    Settings are drawn once per position t and shared by every group (the arbitrators play
    the same settings) and by every seed there (a drawn setting keeps its seeds). Seeds are
    drawn within the drawn setting, independently per group, as rliable's stratified
    independent bootstrap does: P(X > Y) compares every pair of runs as independent, and
    shared seed draws would bias it toward pairs of the same seed. Deterministic given
    ``seed`` (one :func:`numpy.random.default_rng` stream)."""
    _check_over(over)
    if int(reps) < 1:
        raise ValueError(f"reps must be an integer >= 1, got {reps}")
    rng = np.random.default_rng(int(seed))
    g, r, s, t = int(n_groups), int(reps), int(n_seeds), int(n_settings)
    if "settings" in over:
        setting = np.broadcast_to(rng.integers(0, t, size=(r, 1, t)), (r, s, t))
    else:
        setting = np.broadcast_to(np.arange(t)[None, None, :], (r, s, t))
    if "seeds" in over and s > 1:
        seed_i = rng.integers(0, s, size=(g, r, s, t))
    else:
        seed_i = np.broadcast_to(np.arange(s)[None, None, :, None], (g, r, s, t))
    return np.ascontiguousarray(seed_i), np.ascontiguousarray(setting)


@dataclass(frozen=True)
class Estimate:
    """A statistic on the data and its bootstrap percentile interval."""

    value: float
    lo: float
    hi: float


def _interval(value: float, reps: np.ndarray, confidence: float) -> Estimate:
    lo, hi = np.quantile(reps, [(1.0 - confidence) / 2.0, (1.0 + confidence) / 2.0])
    return Estimate(float(value), float(lo), float(hi))


@dataclass(frozen=True)
class Aggregates:
    """:func:`aggregate`'s result: per arbitrator (thesis order) the mean, median and IQM of
    its success rates over settings, P(a > b) for every pair of arbitrators, ``a`` before
    ``b`` in that order (P(b > a) is 1 - P(a > b)), and the performance profile at
    :attr:`taus` with its pointwise interval (arrays ``(value, lo, hi)``, each of shape
    ``(len(taus),)``). Rates are fractions."""

    arbitrators: tuple[str, ...]
    n_seeds: int
    n_settings: int
    over: str
    reps: int
    confidence: float
    seed: int
    mean: dict[str, Estimate]
    median: dict[str, Estimate]
    iqm: dict[str, Estimate]
    improvement: dict[tuple[str, str], Estimate]
    taus: np.ndarray
    profile: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]

    def table(self) -> pa.Table:
        """One row per arbitrator and statistic (mean, median, IQM) and per pair
        (``P(a > b)``, arbitrator ``a``, other ``b``): ``value``, ``lo``, ``hi``."""
        rows: dict[str, list] = {k: [] for k in ("statistic", "arbitrator", "other")}
        vals: dict[str, list] = {"value": [], "lo": [], "hi": []}

        def put(stat: str, a: str, b: str, e: Estimate) -> None:
            rows["statistic"].append(stat)
            rows["arbitrator"].append(a)
            rows["other"].append(b)
            vals["value"].append(e.value)
            vals["lo"].append(e.lo)
            vals["hi"].append(e.hi)

        for a in self.arbitrators:
            for name, d in (("mean", self.mean), ("median", self.median), ("IQM", self.iqm)):
                put(name, a, "", d[a])
        for (a, b), e in self.improvement.items():
            put("P(a > b)", a, b, e)
        return pa.table(
            {
                **{k: pa.array(v, pa.string()) for k, v in rows.items()},
                **{k: pa.array(v, pa.float64()) for k, v in vals.items()},
            }
        )


def aggregate(
    scores: Mapping[str, np.ndarray],
    over: str = "settings+seeds",
    reps: int = REPS,
    confidence: float = CONFIDENCE,
    seed: int = 0,
    taus=TAUS,
) -> Aggregates:
    """Mean, median, IQM, probability of improvement and performance profiles of ``scores``
    (arbitrator -> ``(n_seeds, n_settings)`` success rates, all on the same settings and
    seeds), with ``confidence`` percentile intervals of ``reps`` bootstrap replicates
    resampling ``over`` (module docstring). Deterministic given ``seed``.

    Raises ``ValueError`` for no arbitrator, arrays of different shapes or non-finite
    values, a bad ``over``, ``reps`` or ``confidence``.
    """
    _check_over(over)
    c = float(confidence)
    if not 0.0 < c < 1.0:
        raise ValueError(f"confidence must be a fraction in (0, 1), got {confidence!r}")
    if not scores:
        raise ValueError("scores: need at least one arbitrator")
    names = tuple(arbitrator_order(list(scores)))
    x = {a: _scores(scores[a]) for a in names}
    shape = x[names[0]].shape
    for a in names:
        if x[a].shape != shape:
            raise ValueError(
                f"scores of {a!r} have shape {x[a].shape}, those of {names[0]!r} {shape}: every "
                "arbitrator needs the same seeds and settings"
            )
    s, t = shape
    t_arr = np.asarray(taus, dtype=np.float64).ravel()
    si, ti = bootstrap_indices(s, t, over, reps, seed, n_groups=len(names))
    boot = {a: x[a][si[k], ti] for k, a in enumerate(names)}  # (reps, seeds, settings)
    mean, median, iqm_, profile = {}, {}, {}, {}
    for a in names:
        b = boot[a]
        mean[a] = _interval(mean_score(x[a]), b.mean(axis=(1, 2)), c)
        median[a] = _interval(median_score(x[a]), np.median(b.mean(axis=1), axis=1), c)
        flat = np.sort(b.reshape(b.shape[0], -1), axis=1)
        iqm_[a] = _interval(iqm(x[a]), _trim_sorted(flat), c)
        # Share of scores >= tau per replicate: a binary search of the thresholds in each
        # replicate's sorted values (exact; the loop is over replicates, the search in C).
        n = flat.shape[1]
        below = np.stack([np.searchsorted(row, t_arr, side="left") for row in flat])
        reps_profile = 1.0 - below / n
        lo, hi = np.quantile(reps_profile, [(1.0 - c) / 2.0, (1.0 + c) / 2.0], axis=0)
        profile[a] = (performance_profile(x[a], t_arr), lo, hi)
    improvement = {}
    for i, a in enumerate(names):
        for b_ in names[i + 1 :]:
            improvement[(a, b_)] = _interval(
                probability_of_improvement(x[a], x[b_]), _poi(boot[a], boot[b_]), c
            )
    return Aggregates(
        arbitrators=names,
        n_seeds=s,
        n_settings=t,
        over=over,
        reps=int(reps),
        confidence=c,
        seed=int(seed),
        mean=mean,
        median=median,
        iqm=iqm_,
        improvement=improvement,
        taus=t_arr,
        profile=profile,
    )


# --- scores from trials tables ----------------------------------------------------------------


@dataclass(frozen=True)
class Scores:
    """Success rates per arbitrator, training seed and setting, from trials tables."""

    arbitrators: tuple[str, ...]
    settings: tuple[tuple[float, float], ...]
    """``(p_obstacle, p_chase)`` of each column, sorted."""
    values: dict[str, np.ndarray]
    """Arbitrator -> ``(n_seeds, n_settings)`` success rates (fractions)."""


def success_scores(trials: Sequence[pa.Table], arbitrators: Sequence[str] | None = None) -> Scores:
    """Each setting's success rate per arbitrator, one row per trials table (one table per
    training seed, e.g. the standard run of each seed). ``arbitrators`` defaults to those of
    the first table; every table must hold each of them on the same settings.

    Raises ``ValueError`` naming the table and what it lacks otherwise.
    """
    if isinstance(trials, pa.Table):
        trials = [trials]
    if not trials:
        raise ValueError("trials: need at least one trials table")
    per_table = []
    for table in trials:
        check_trials(table)
        present, codes = arbitrator_codes(table)
        po = table.column(SETTING[0]).to_numpy(zero_copy_only=False).astype(np.float64)
        pc = table.column(SETTING[1]).to_numpy(zero_copy_only=False).astype(np.float64)
        ok = table.column("success").to_numpy(zero_copy_only=False).astype(np.float64)
        per_table.append((present, codes, np.round(po, 9), np.round(pc, 9), ok))
    names = tuple(arbitrator_order(per_table[0][0]) if arbitrators is None else arbitrators)
    if not names:
        raise ValueError("arbitrators: need at least one")
    settings: tuple[tuple[float, float], ...] | None = None
    values: dict[str, list[np.ndarray]] = {a: [] for a in names}
    for k, (present, codes, po, pc, ok) in enumerate(per_table):
        for a in names:
            sel = codes == present.index(a) if a in present else np.zeros(0, dtype=bool)
            if not sel.any():
                raise ValueError(f"trials table {k} has no trials of arbitrator {a!r}")
            keys, inverse = distinct_settings(po[sel], pc[sel])
            here = tuple((float(p), float(q)) for p, q in keys.tolist())
            if settings is None:
                settings = here
            elif here != settings:
                raise ValueError(
                    f"trials table {k}: arbitrator {a!r} has {len(here)} settings that differ "
                    f"from the {len(settings)} of table 0's {names[0]!r}: seeds must share a grid"
                )
            inverse = inverse.ravel()
            rate = np.bincount(inverse, weights=ok[sel], minlength=len(here)) / np.bincount(
                inverse, minlength=len(here)
            )
            values[a].append(rate)
    assert settings is not None
    return Scores(names, settings, {a: np.stack(v) for a, v in values.items()})


def format_estimate(e: Estimate, percent: bool = True) -> str:
    """``value [lo, hi]``: as percent with one decimal (``percent``), else with two decimals."""
    if not math.isfinite(e.value):
        return "n/a"
    if percent:
        return f"{100 * e.value:.1f}% [{100 * e.lo:.1f}, {100 * e.hi:.1f}]"
    return f"{e.value:.2f} [{e.lo:.2f}, {e.hi:.2f}]"


# --- the figure -------------------------------------------------------------------------------

AGGREGATES_STEM = "aggregates"
"""File name (without .png) of :func:`figure_aggregates` in a run's ``figures/``."""


def figure_aggregates(agg: Aggregates, path, seeds_only: Aggregates | None = None):
    """Three panels: the median and IQM of each arbitrator's success rates with their
    intervals, the performance profiles with pointwise bands, and P(a > b) of every pair with
    its interval. ``seeds_only`` (the same statistics resampled over seeds only) adds thinner
    inner bars. Writes a PNG at ``path`` and returns it."""
    from pathlib import Path

    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    from modarb.analysis.plotstyle import colour, display_name, save_png

    order = list(agg.arbitrators)

    def short(a: str) -> str:
        return display_name(a).removeprefix("Module ")

    fig = Figure(figsize=(16.0, 5.2))
    gs = fig.add_gridspec(1, 3, width_ratios=(1.0, 1.15, 1.0), wspace=0.5)
    ax = fig.add_subplot(gs[0, 0])
    n = len(order)
    for row, (_name, d, inner) in enumerate(
        (
            ("median", agg.median, seeds_only.median if seeds_only else None),
            ("IQM", agg.iqm, seeds_only.iqm if seeds_only else None),
        )
    ):
        for k, a in enumerate(order):
            y = row * (n + 1) + k
            e = d[a]
            c = colour(a, order)
            ax.plot([100 * e.lo, 100 * e.hi], [y, y], color=c, lw=7, alpha=0.45,
                    solid_capstyle="butt")  # fmt: skip
            if inner is not None:
                ax.plot([100 * inner[a].lo, 100 * inner[a].hi], [y, y], color=c, lw=2.5)
            ax.plot([100 * e.value], [y], "|", color="black", ms=14, mew=2)
    ax.set_yticks(
        [row * (n + 1) + k for row in range(2) for k in range(n)],
        [f"{s}: {short(a)}" for s in ("median", "IQM") for a in order],
        fontsize=8,
    )
    ax.invert_yaxis()
    ax.set_xlabel("success rate over settings (%)", fontsize=9)
    ax.grid(axis="x", alpha=0.3)
    ax.tick_params(axis="x", labelsize=8)
    ax.set_title("median and interquartile mean", fontsize=10)

    bx = fig.add_subplot(gs[0, 1])
    for a in order:
        v, lo, hi = agg.profile[a]
        c = colour(a, order)
        bx.plot(100 * agg.taus, v, color=c, lw=1.6, drawstyle="steps-post", label=display_name(a))
        bx.fill_between(100 * agg.taus, lo, hi, color=c, alpha=0.2, lw=0, step="post")
    bx.set_xlabel("tau: success rate (%)", fontsize=9)
    bx.set_ylabel("fraction of settings with success >= tau", fontsize=9)
    bx.set_ylim(-0.02, 1.02)
    bx.grid(alpha=0.3)
    bx.tick_params(labelsize=8)
    bx.legend(fontsize=8, loc="lower left")
    bx.set_title("performance profiles; bands: pointwise intervals", fontsize=10)

    cx = fig.add_subplot(gs[0, 2])
    pairs = list(agg.improvement)
    for k, (a, b) in enumerate(pairs):
        e = agg.improvement[(a, b)]
        c = colour(a, order)
        cx.plot([e.lo, e.hi], [k, k], color=c, lw=7, alpha=0.45, solid_capstyle="butt")
        if seeds_only is not None:
            i = seeds_only.improvement[(a, b)]
            cx.plot([i.lo, i.hi], [k, k], color=c, lw=2.5)
        cx.plot([e.value], [k], "|", color="black", ms=14, mew=2)
    cx.axvline(0.5, color="grey", lw=1, ls="--")
    cx.set_yticks(
        range(len(pairs)), [f"P({short(a)} > {short(b)})" for a, b in pairs],
        fontsize=8,
    )  # fmt: skip
    cx.invert_yaxis()
    cx.set_xlim(-0.02, 1.02)
    cx.set_xlabel("probability of improvement", fontsize=9)
    cx.grid(axis="x", alpha=0.3)
    cx.tick_params(axis="x", labelsize=8)
    cx.set_title("probability of improvement", fontsize=10)

    what = {
        "settings": "settings",
        "seeds": "training seeds within each setting",
        "settings+seeds": "settings and training seeds" if agg.n_seeds > 1 else "settings",
    }[agg.over]
    handles = [
        Line2D([], [], color="grey", lw=7, alpha=0.45,
               label=f"{100 * agg.confidence:g}% interval, bootstrap over {what}"),
        Line2D([], [], color="black", marker="|", ls="", ms=12, mew=2, label="estimate"),
    ]  # fmt: skip
    if seeds_only is not None:
        handles.insert(
            1,
            Line2D([], [], color="grey", lw=2.5, label="over training seeds only (stratified)"),
        )
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), frameon=False, fontsize=9)
    fig.suptitle(
        f"Aggregate success over {agg.n_settings} settings x {agg.n_seeds} training seed(s) "
        f"(Agarwal et al. 2021; {agg.reps} bootstrap replicates)",
        fontsize=12,
    )
    fig.subplots_adjust(left=0.1, right=0.98, top=0.86, bottom=0.2)
    return save_png(fig, Path(path))


__all__ = [
    "AGGREGATES_STEM",
    "CONFIDENCE",
    "OVER",
    "REPS",
    "TAUS",
    "Aggregates",
    "Estimate",
    "Scores",
    "aggregate",
    "bootstrap_indices",
    "figure_aggregates",
    "format_estimate",
    "iqm",
    "mean_score",
    "median_score",
    "performance_profile",
    "probability_of_improvement",
    "success_scores",
]
