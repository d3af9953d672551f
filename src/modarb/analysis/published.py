"""Our results beside the thesis's published result tables, setting by setting.

The experiment behind the thesis wrote one result table per arbitrator (repository
:data:`~modarb.reference.ORIGINAL_REPOSITORY`, commit :data:`~modarb.reference.ORIGINAL_COMMIT`;
packaged in :mod:`modarb.reference`): ``ModuleCombination`` (121 settings x 200 maps, the data
of Figure 5 and of every number of Chapter 4, 3) and ``ModuleSelection`` (121 x 300).
``ModuleVoting`` is a 5-trial test run, not the experiment: voting has no published table and
nothing here reads that file.

:func:`published_table` reads a table; :func:`compare_published` tests a run's per-setting
summary against it; :func:`draw_published` draws the difference heatmap and Figures 5 and
7-10 with the published values beside ours; :func:`published_section` is the report's section.
Analysis only: nothing here runs the engine.

**Axes.** The original loop swept the predator's *chase probability* over 0, 0.05, ..., 0.5;
the thesis labels that axis p_chase = chase probability + 0.5 (0.5 ... 1.0). modarb's
``p_chase`` column of a run under the original rules *is* the chase probability, so settings
are matched on ``(p_obstacle, p_chase)`` and shown on the thesis's axis
``p_chase_thesis = p_chase + 0.5``. A run under the standard rules (p_chase on the text's
axis) must not be compared here.

**Published columns and their sentinels** (one row per setting):

========================= ==================================================================
``p_obstacle``            obstacle probability per cell
``p_chase``               chase probability, 0 .. 0.5 (``ModuleSelection``'s file column is
                          chase + 0.25, ``ModuleCombination``'s the chase probability itself)
``p_chase_thesis``        the thesis's axis label, ``p_chase + 0.5``
``n_maps``                trials of the setting (200 or 300)
``successes``             ``success_rate * n_maps``, checked to be a whole number
``success_rate``          fraction of successful trials
``cum_reward_published``  mean cumulative reward *as published*: the original code added
                          +100 for a capture (``cumReward -= R_PREDATOR``, R_PREDATOR = -100)
``steps_to_succeed``      mean steps of the successful trials; NaN where the file holds its
                          sentinel 1000 for "no success"
``collected_in_failures`` mean fraction (0-1) of the map's prizes collected in the failed
                          trials; NaN where the file holds its sentinel 1.0 for "no failure"
========================= ==================================================================

**The test.** Per setting, our success count ``k1 / n1`` against the published ``k2 / n2``
(both n known): Fisher's exact test on the 2 x 2 table ``[[k1, n1 - k1], [k2, n2 - k2]]``,
two-sided (scipy's: the probability of every table with the same margins that is no more
likely than the observed one). The settings that differ are counted at alpha = 0.05 and after
Holm's step-down correction over the settings of one arbitrator (:func:`holm`). Two runs of
the same experiment differ at 5 % in about 5 % of the settings by chance alone (6 of 121).
"""

from __future__ import annotations

import functools
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa

from modarb.analysis.metrics import PERC_COLLECTED_FAILED, STEPS_SUCCESS, SUCCESS
from modarb.reference import ORIGINAL_COMMIT, ORIGINAL_REPOSITORY, read_original

ALPHA = 0.05
"""Significance level of the per-setting tests."""
THESIS_AXIS_SHIFT = 0.5
"""The thesis's p_chase axis is the chase probability + 0.5."""
NO_SUCCESS_STEPS = 1000.0
"""Sentinel of ``steps_to_succeed``: the setting had no successful trial."""
NO_FAILURE_COLLECTED = 1.0
"""Sentinel of ``collected_in_failures``: the setting had no failed trial."""
PUBLISHED_AXIS_LABEL = "p_chase (thesis axis; chase probability = p_chase - 0.5)"
"""Axis label of the thesis's p_chase, with the chase probability it stands for."""
_DECIMALS = 6
"""Grid values are rounded to this many decimals before settings are matched."""


@dataclass(frozen=True)
class PublishedSource:
    """Where an arbitrator's published table is and how to read its p_chase column."""

    file: str
    maps: int
    """Trials per setting."""
    chase_column_offset: float
    """The file's p_chase column minus the chase probability."""


PUBLISHED: dict[str, PublishedSource] = {
    "combination": PublishedSource("ModuleCombination", 200, 0.0),
    "selection": PublishedSource("ModuleSelection", 300, 0.25),
}
"""The arbitrators with a published table (voting has none: ModuleVoting is a 5-trial test)."""

PUBLISHED_COLUMNS: dict[str, pa.DataType] = {
    "arbitrator": pa.string(),
    "p_obstacle": pa.float64(),
    "p_chase": pa.float64(),
    "p_chase_thesis": pa.float64(),
    "n_maps": pa.int64(),
    "successes": pa.int64(),
    "success_rate": pa.float64(),
    "cum_reward_published": pa.float64(),
    "steps_to_succeed": pa.float64(),
    "collected_in_failures": pa.float64(),
}
"""Columns of :func:`published_table` (module docstring)."""


def _check_arbitrator(arbitrator: str) -> PublishedSource:
    if arbitrator == "voting":
        raise ValueError(
            "arbitrator 'voting' has no published table (ModuleVoting is a 5-trial test run, "
            f"not the experiment); choose one of {tuple(PUBLISHED)}"
        )
    if arbitrator not in PUBLISHED:
        raise ValueError(
            f"arbitrator must be one of {tuple(PUBLISHED)} (those with a published table), "
            f"got {arbitrator!r}"
        )
    return PUBLISHED[arbitrator]


def parse_published(data: bytes, where: str, source: PublishedSource) -> dict[str, list]:
    """Columns of :data:`PUBLISHED_COLUMNS` (without ``arbitrator``) from a result table's
    bytes; ``ValueError`` naming ``where`` and the line for anything malformed."""
    try:
        text = data.decode("ascii")
    except UnicodeDecodeError:
        raise ValueError(f"{where} is not a text table (it holds non-ASCII bytes)") from None
    cols: dict[str, list] = {k: [] for k in PUBLISHED_COLUMNS if k != "arbitrator"}
    seen: set[tuple[float, float]] = set()
    n = source.maps
    for i, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        parts = line.split()
        if len(parts) != 6:
            raise ValueError(
                f"{where}: line {i} holds {len(parts)} fields, expected 6 (p_obstacle p_chase "
                "cum_reward success_rate steps_to_succeed collected_in_failures)"
            )
        try:
            po, pc_col, reward, rate, steps, collected = (float(p) for p in parts)
        except ValueError:
            raise ValueError(f"{where}: line {i} holds a field that is not a number") from None
        if not all(math.isfinite(x) for x in (po, pc_col, reward, rate, steps, collected)):
            raise ValueError(f"{where}: line {i} holds a field that is not a finite number")
        if not (0.0 <= po <= 1.0 and 0.0 <= rate <= 1.0 and 0.0 <= collected <= 1.0):
            raise ValueError(
                f"{where}: line {i}: p_obstacle, success_rate and collected_in_failures must "
                "lie in [0, 1]"
            )
        k = rate * n
        if abs(k - round(k)) > 1e-6:
            raise ValueError(
                f"{where}: line {i}: success rate {parts[3]} is not a multiple of 1/{n} "
                f"(the table's {n} maps per setting)"
            )
        k = round(k)
        pc = round(pc_col - source.chase_column_offset, _DECIMALS)
        if not 0.0 <= pc <= 1.0:
            raise ValueError(f"{where}: line {i}: chase probability {pc:g} is outside [0, 1]")
        key = (round(po, _DECIMALS), pc)
        if key in seen:
            raise ValueError(f"{where}: line {i} repeats the setting {key}")
        seen.add(key)
        if k == 0:
            if steps != NO_SUCCESS_STEPS:
                raise ValueError(
                    f"{where}: line {i}: no success but steps_to_succeed {parts[4]}, expected "
                    f"the sentinel {NO_SUCCESS_STEPS:g}"
                )
            steps = math.nan
        elif not 1.0 <= steps <= 1001.0:
            raise ValueError(f"{where}: line {i}: steps_to_succeed {parts[4]} is not in 1 .. 1001")
        if k == n:
            if collected != NO_FAILURE_COLLECTED:
                raise ValueError(
                    f"{where}: line {i}: no failure but collected_in_failures {parts[5]}, "
                    f"expected the sentinel {NO_FAILURE_COLLECTED:g}"
                )
            collected = math.nan
        cols["p_obstacle"].append(key[0])
        cols["p_chase"].append(pc)
        cols["p_chase_thesis"].append(round(pc + THESIS_AXIS_SHIFT, _DECIMALS))
        cols["n_maps"].append(n)
        cols["successes"].append(k)
        cols["success_rate"].append(k / n)
        cols["cum_reward_published"].append(reward)
        cols["steps_to_succeed"].append(steps)
        cols["collected_in_failures"].append(collected)
    if not seen:
        raise ValueError(f"{where} holds no rows")
    return cols


def published_table(arbitrator: str, folder: str | os.PathLike[str] | None = None) -> pa.Table:
    """The published result table of ``arbitrator`` ('combination' or 'selection'), one row
    per setting sorted by p_obstacle, p_chase; columns :data:`PUBLISHED_COLUMNS`.

    ``folder=None`` reads the copy packaged in :mod:`modarb.reference`. Raises ``ValueError``
    for another arbitrator (voting has no published table) or a malformed file.

    >>> t = published_table("combination")
    >>> row = t.slice(0, 1).to_pylist()[0]
    >>> row["p_chase_thesis"], row["successes"], row["n_maps"], row["success_rate"]
    (0.5, 185, 200, 0.925)
    """
    source = _check_arbitrator(arbitrator)
    data, where = read_original(source.file, folder)
    cols = parse_published(data, where, source)
    order = np.lexsort((np.asarray(cols["p_chase"]), np.asarray(cols["p_obstacle"])))
    arrays = {"arbitrator": pa.array([arbitrator] * len(order), type=pa.string())}
    for name, values in cols.items():
        arrays[name] = pa.array([values[j] for j in order], type=PUBLISHED_COLUMNS[name])
    return pa.table(arrays)


# --- tests ------------------------------------------------------------------------------------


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


# --- the comparison ---------------------------------------------------------------------------

_NEEDED = (
    "arbitrator",
    "p_obstacle",
    "p_chase",
    "n",
    "n_success",
    "success_lo",
    "success_hi",
    STEPS_SUCCESS.mean_col,
    STEPS_SUCCESS.lo_col,
    STEPS_SUCCESS.hi_col,
    PERC_COLLECTED_FAILED.mean_col,
    PERC_COLLECTED_FAILED.lo_col,
    PERC_COLLECTED_FAILED.hi_col,
    "cum_reward_published_mean",
    "cum_reward_published_lo",
    "cum_reward_published_hi",
)
PUBLISHED_REWARD_COLS = _NEEDED[-3:]
"""Summary columns of our cum_reward counted as published: the summary of the run's stored
``cum_reward_published`` (:mod:`modarb.schema`), never derived here."""


@dataclass(frozen=True)
class PublishedComparison:
    """One arbitrator's settings beside its published table.

    ``table`` has one row per setting both hold (sorted by p_obstacle, p_chase): the setting
    (``p_obstacle``, ``p_chase`` = chase probability, ``p_chase_thesis``); ours (``n``,
    ``n_success``, ``success_rate``, ``success_lo``, ``success_hi``; ``steps_mean/_lo/_hi``,
    ``collected_mean/_lo/_hi`` as fractions, ``cum_reward_published_mean/_lo/_hi``); the
    published values (``published_n``, ``published_successes``, ``published_success_rate``,
    ``published_steps``, ``published_collected``, ``published_cum_reward``); and the test
    (``difference`` = ours - published success rate, ``p_value`` of Fisher's exact test,
    ``p_holm`` Holm-adjusted over this table's rows, ``differs``, ``differs_holm``,
    ``steps_inside`` / ``collected_inside``: the published value lies in our 95 % interval,
    null where either is undefined).
    """

    arbitrator: str
    table: pa.Table
    alpha: float
    n_published: int
    """Settings in the published table."""
    missing: tuple[tuple[float, float], ...]
    """Published settings ``(p_obstacle, p_chase)`` that our summary lacks."""

    def _count(self, name: str) -> int:
        return int(np.asarray(self.table.column(name).to_pylist(), dtype=bool).sum())

    @property
    def n_settings(self) -> int:
        """Settings compared."""
        return self.table.num_rows

    @property
    def n_differ(self) -> int:
        """Settings whose success counts differ at ``alpha``."""
        return self._count("differs")

    @property
    def n_differ_holm(self) -> int:
        """Settings that differ after Holm's correction (family-wise level ``alpha``)."""
        return self._count("differs_holm")

    @property
    def expected_by_chance(self) -> float:
        """Settings expected to differ at ``alpha`` if ours and the published are the same
        experiment (``alpha * n_settings``; Fisher's test is conservative, so fewer)."""
        return self.alpha * self.n_settings


def _col(table: pa.Table, name: str) -> np.ndarray:
    return np.asarray(table.column(name).to_pylist(), dtype=np.float64)


def _key(po: float, pc: float) -> tuple[float, float]:
    return (round(float(po), _DECIMALS), round(float(pc), _DECIMALS))


def _inside(value: float, lo: float, hi: float) -> bool | None:
    if not (math.isfinite(value) and math.isfinite(lo) and math.isfinite(hi)):
        return None
    return bool(lo <= value <= hi)


def compare_published(
    summary: pa.Table,
    arbitrator: str,
    published: pa.Table | None = None,
    alpha: float = ALPHA,
) -> PublishedComparison:
    """Test ``arbitrator``'s rows of ``summary`` (:func:`~modarb.analysis.summary.summarize`
    of a run under the original rules, p_chase = chase probability) against its published
    table (default: the packaged :func:`published_table`), setting by setting.

    Raises ``ValueError`` if the summary lacks a needed column, has no row of
    ``arbitrator``, or shares no setting with the published table.
    """
    source = _check_arbitrator(arbitrator)
    if not isinstance(summary, pa.Table):
        raise ValueError(f"summary must be a pyarrow.Table, got {type(summary).__name__}")
    if not 0.0 < float(alpha) < 1.0:
        raise ValueError(f"alpha must be in (0, 1), got {alpha!r}")
    missing_cols = [c for c in _NEEDED if c not in summary.column_names]
    if missing_cols:
        raise ValueError(
            f"summary lacks column(s) {', '.join(missing_cols)}; pass the table of "
            "modarb.analysis.summarize"
        )
    pub = published_table(arbitrator) if published is None else published
    if set(pub.column("arbitrator").to_pylist()) != {arbitrator}:
        raise ValueError(f"published must be the published table of {arbitrator!r}")
    arb = np.asarray(summary.column("arbitrator").to_pylist(), dtype=object)
    ours = summary.filter(pa.array(arb == arbitrator))
    if ours.num_rows == 0:
        raise ValueError(
            f"summary has no rows of arbitrator {arbitrator!r}; it has {sorted(set(arb.tolist()))}"
        )
    at = {
        _key(po, pc): r
        for r, (po, pc) in enumerate(
            zip(_col(ours, "p_obstacle"), _col(ours, "p_chase"), strict=True)
        )
    }
    pub_rows = pub.to_pylist()
    common = [row for row in pub_rows if _key(row["p_obstacle"], row["p_chase"]) in at]
    missing = tuple(
        _key(row["p_obstacle"], row["p_chase"])
        for row in pub_rows
        if _key(row["p_obstacle"], row["p_chase"]) not in at
    )
    if not common:
        raise ValueError(
            f"summary shares no setting with {source.file}: its p_chase must be the chase "
            "probability 0 .. 0.5 (a run under the original rules), the published grid is "
            "p_obstacle 0 .. 0.5 x chase probability 0 .. 0.5"
        )
    out: dict[str, list] = {}

    def put(name: str, value) -> None:
        out.setdefault(name, []).append(value)

    def val(r: int, name: str) -> float:
        v = ours.column(name)[r].as_py()
        return math.nan if v is None else float(v)

    p_values = []
    for row in common:
        r = at[_key(row["p_obstacle"], row["p_chase"])]
        n, k = int(ours.column("n")[r].as_py()), int(ours.column("n_success")[r].as_py())
        p = fisher_two_sided(k, n, row["successes"], row["n_maps"])
        p_values.append(p)
        put("p_obstacle", row["p_obstacle"])
        put("p_chase", row["p_chase"])
        put("p_chase_thesis", row["p_chase_thesis"])
        put("n", n)
        put("n_success", k)
        put("success_rate", k / n)
        put("success_lo", val(r, "success_lo"))
        put("success_hi", val(r, "success_hi"))
        put("published_n", row["n_maps"])
        put("published_successes", row["successes"])
        put("published_success_rate", row["success_rate"])
        put("difference", k / n - row["success_rate"])
        put("p_value", p)
        steps = [
            val(r, c) for c in (STEPS_SUCCESS.mean_col, STEPS_SUCCESS.lo_col, STEPS_SUCCESS.hi_col)
        ]
        coll = [
            val(r, c)
            for c in (
                PERC_COLLECTED_FAILED.mean_col,
                PERC_COLLECTED_FAILED.lo_col,
                PERC_COLLECTED_FAILED.hi_col,
            )
        ]
        reward = [val(r, c) for c in PUBLISHED_REWARD_COLS]
        for prefix, values in (
            ("steps", steps),
            ("collected", coll),
            ("cum_reward_published", reward),
        ):
            for suffix, v in zip(("mean", "lo", "hi"), values, strict=True):
                put(f"{prefix}_{suffix}", v)
        put("published_steps", row["steps_to_succeed"])
        put("published_collected", row["collected_in_failures"])
        put("published_cum_reward", row["cum_reward_published"])
        put("steps_inside", _inside(row["steps_to_succeed"], steps[1], steps[2]))
        put("collected_inside", _inside(row["collected_in_failures"], coll[1], coll[2]))
    adjusted = holm(p_values)
    out["p_holm"] = adjusted.tolist()
    out["differs"] = [p < alpha for p in p_values]
    out["differs_holm"] = [bool(p < alpha) for p in adjusted]
    ints = {"n", "n_success", "published_n", "published_successes"}
    bools = {"differs", "differs_holm", "steps_inside", "collected_inside"}
    table = pa.table(
        {
            k: pa.array(
                v, type=pa.int64() if k in ints else pa.bool_() if k in bools else pa.float64()
            )
            for k, v in out.items()
        }
    )
    return PublishedComparison(
        arbitrator=arbitrator,
        table=table,
        alpha=float(alpha),
        n_published=pub.num_rows,
        missing=missing,
    )


def compare_all(summary: pa.Table, alpha: float = ALPHA) -> list[PublishedComparison]:
    """:func:`compare_published` for every arbitrator of ``summary`` that has a published
    table, in the order of :data:`PUBLISHED` (empty when it has none of them)."""
    if not isinstance(summary, pa.Table) or "arbitrator" not in summary.column_names:
        raise ValueError("summary must be the table of modarb.analysis.summarize")
    arbs = set(summary.column("arbitrator").to_pylist())
    return [compare_published(summary, a, alpha=alpha) for a in PUBLISHED if a in arbs]


# --- figures ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Shown:
    """A criterion as the published figures show it."""

    name: str
    ours: str
    """Column prefix (or column) of ours in a comparison table."""
    published: str
    """Column of the published value in a comparison table."""
    label: str
    scale: float
    thesis: str
    stem: str
    cmap: str


_SHOWN = {
    "cum_reward": _Shown(
        "cum_reward",
        "cum_reward_published_mean",
        "published_cum_reward",
        "cumulative reward (capture +100, as published)",
        1.0,
        "Figure 7",
        "published_fig7_cum_reward",
        "viridis",
    ),
    "success": _Shown(
        "success",
        "success_rate",
        "published_success_rate",
        "success rate (%)",
        100.0,
        "Figure 8",
        "published_fig8_success",
        "viridis",
    ),
    "steps_success": _Shown(
        "steps_success",
        "steps_mean",
        "published_steps",
        "steps to succeed (successful trials)",
        1.0,
        "Figure 9",
        "published_fig9_steps_success",
        "viridis_r",
    ),
    "perc_collected_failed": _Shown(
        "perc_collected_failed",
        "collected_mean",
        "published_collected",
        "prizes collected in failed trials (%)",
        100.0,
        "Figure 10",
        "published_fig10_perc_collected_failed",
        "viridis",
    ),
}
"""Figures 7-10 in thesis order; Figure 5 shows success, steps and collected."""
DIFFERENCES_STEM = "published_differences"
_GREY_NOTE = "grey cell: no value (no success for steps, no failure for prizes collected)"
FIG5_STEM = "published_fig5_combination"


def _edges(values: np.ndarray) -> np.ndarray:
    """Cell edges around sorted grid values (midpoints; half a step beyond the ends)."""
    if values.size == 1:
        return np.array([values[0] - 0.025, values[0] + 0.025])
    mid = (values[1:] + values[:-1]) / 2.0
    return np.concatenate(([2 * values[0] - mid[0]], mid, [2 * values[-1] - mid[-1]]))


def _axes_grid(table: pa.Table) -> tuple[np.ndarray, np.ndarray]:
    return np.unique(_col(table, "p_obstacle")), np.unique(_col(table, "p_chase_thesis"))


def _on_grid(table: pa.Table, column: str, po: np.ndarray, pc: np.ndarray) -> np.ndarray:
    """``z[i, j]`` at ``(po[i], pc[j])`` (NaN where the table has no such row)."""
    z = np.full((po.size, pc.size), np.nan)
    i = np.searchsorted(po, _col(table, "p_obstacle"))
    j = np.searchsorted(pc, _col(table, "p_chase_thesis"))
    z[i, j] = _col(table, column)
    return z


def _heat(ax, po, pc, z, vmin, vmax, cmap, title):
    ax.set_facecolor("#d9d9d9")  # NaN cells: no value
    mesh = ax.pcolormesh(
        _edges(pc), _edges(po), np.ma.masked_invalid(z), cmap=cmap, vmin=vmin, vmax=vmax
    )
    ax.set_title(title, fontsize=9)
    ax.set_xlabel(PUBLISHED_AXIS_LABEL, fontsize=8)
    ax.set_ylabel("p_obstacle", fontsize=8)
    ticks_x = pc if pc.size <= 6 else pc[::2]
    ticks_y = po if po.size <= 6 else po[::2]
    ax.tick_params(labelsize=7)  # before the ticks exist: each is made with it
    ax.set_xticks(ticks_x, [f"{v:g}" for v in ticks_x])
    ax.set_yticks(ticks_y, [f"{v:g}" for v in ticks_y])
    return mesh


def _limits(*arrays: np.ndarray) -> tuple[float, float]:
    values = np.concatenate([a[np.isfinite(a)] for a in arrays])
    if values.size == 0:
        return 0.0, 1.0
    lo, hi = float(values.min()), float(values.max())
    return (lo, hi) if hi > lo else (lo - 0.5, hi + 0.5)


def _values(comp: PublishedComparison, shown: _Shown) -> tuple[np.ndarray, np.ndarray]:
    """Ours and the published values of ``shown`` on the comparison's grid."""
    po, pc = _axes_grid(comp.table)
    return (
        _on_grid(comp.table, shown.ours, po, pc) * shown.scale,
        _on_grid(comp.table, shown.published, po, pc) * shown.scale,
    )


def _pair(
    fig,
    grid_cell,
    comp: PublishedComparison,
    shown: _Shown,
    title: str,
    xlabel: bool,
    limits: tuple[float, float],
):
    """Ours and the published values of one criterion side by side on the colour scale
    ``limits``; panel titles ``'{title}: ours'`` and ``'{title}: published'``."""
    from modarb.analysis.figures import _axes

    po, pc = _axes_grid(comp.table)
    ours, pub = _values(comp, shown)
    vmin, vmax = limits
    sub = grid_cell.subgridspec(1, 3, width_ratios=(1, 1, 0.05), wspace=0.3)
    mesh = None
    for k, (z, who) in enumerate(((ours, "ours"), (pub, "published"))):
        ax = _axes(fig, sub[0, k])
        mesh = _heat(ax, po, pc, z, vmin, vmax, shown.cmap, f"{title}: {who}")
        if not xlabel:
            ax.set_xlabel("")
        if k:
            ax.set_ylabel("")
    cax = fig.add_subplot(sub[0, 2])
    cb = fig.colorbar(mesh, cax=cax)
    cb.ax.tick_params(labelsize=7)
    cb.set_label(shown.label, fontsize=7)


def figure_differences(comparisons: Sequence[PublishedComparison], path: Path) -> Path:
    """Heatmap of ours - published success rate (percentage points) per setting, one panel
    per arbitrator; a dot marks a setting that differs at 5 %, a black frame one that still
    differs after Holm's correction."""
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch, Rectangle

    from modarb.analysis.figures import _axes, _save, display_name

    if not comparisons:
        raise ValueError("nothing to draw: no arbitrator with a published table")
    span = max(
        [5.0] + [float(np.nanmax(np.abs(_col(c.table, "difference")))) * 100.0 for c in comparisons]
    )
    m = len(comparisons)
    fig = Figure(figsize=(6.0 * m + 1.2, 6.0))
    gs = fig.add_gridspec(1, m + 1, width_ratios=(*([1.0] * m), 0.05), wspace=0.25)
    axes = [_axes(fig, gs[0, k]) for k in range(m)]
    mesh = None
    for ax, comp in zip(axes, comparisons, strict=True):
        po, pc = _axes_grid(comp.table)
        z = _on_grid(comp.table, "difference", po, pc) * 100.0
        mesh = _heat(
            ax,
            po,
            pc,
            z,
            -span,
            span,
            "RdBu_r",
            f"{display_name(comp.arbitrator)}: {comp.n_differ} of {comp.n_settings} differ "
            f"at 5%, {comp.n_differ_holm} after Holm",
        )
        differs = _on_grid(comp.table, "differs", po, pc) == 1.0
        holm_ = _on_grid(comp.table, "differs_holm", po, pc) == 1.0
        ex, ey = _edges(pc), _edges(po)
        for i, j in zip(*np.nonzero(holm_), strict=True):
            # add_artist: a frame lies inside the mesh, so the data limits need no update
            ax.add_artist(
                Rectangle(
                    (ex[j], ey[i]), ex[j + 1] - ex[j], ey[i + 1] - ey[i], fill=False, lw=1.6,
                    ec="black",
                )
            )  # fmt: skip
        i, j = np.nonzero(differs)
        if i.size:  # one line of dots (drawn above the frames, as lines are)
            ax.plot(pc[j], po[i], "o", color="black", ms=3.5, ls="")
    assert mesh is not None
    cb = fig.colorbar(mesh, cax=fig.add_subplot(gs[0, m]))
    cb.set_label("ours - published success rate (percentage points)", fontsize=8)
    cb.ax.tick_params(labelsize=7)
    fig.legend(
        handles=[
            Line2D([], [], marker="o", ls="", color="black", ms=4, label="differs at 5% (Fisher)"),
            Patch(fill=False, ec="black", lw=1.6, label="differs after Holm's correction"),
            Patch(color="#d9d9d9", label="no value"),
        ],
        loc="lower center",
        ncol=3,
        frameon=False,
        fontsize=8,
    )
    fig.suptitle("Success rate: ours minus the published tables, setting by setting", fontsize=11)
    fig.subplots_adjust(left=0.07, right=0.93, top=0.88, bottom=0.2)
    return _save(fig, path)


def figure5_published(comparison: PublishedComparison, path: Path) -> Path:
    """Figure 5 (Module Combination's success rate, steps to succeed and prizes collected in
    failed trials) for ours beside the published table, one colour scale per criterion."""
    from matplotlib.figure import Figure

    from modarb.analysis.figures import _save

    fig = Figure(figsize=(9.0, 11.5))
    gs = fig.add_gridspec(3, 1, hspace=0.4)
    for k, name in enumerate(("success", "steps_success", "perc_collected_failed")):
        shown = _SHOWN[name]
        limits = _limits(*_values(comparison, shown))
        _pair(fig, gs[k], comparison, shown, shown.label, True, limits)
    fig.suptitle("Figure 5 beside the published table: Module Combination", fontsize=12)
    fig.text(0.5, 0.012, _GREY_NOTE, ha="center", fontsize=8)
    fig.subplots_adjust(left=0.08, right=0.9, top=0.93, bottom=0.06)
    return _save(fig, path)


def _pooled_published(comp: PublishedComparison, shown: _Shown) -> tuple[np.ndarray, np.ndarray]:
    """Published values pooled by thesis task difficulty ``p_obstacle + p_chase_thesis``,
    weighted by the trials each mean is over (all, successful or failed ones)."""
    t = comp.table
    diff = np.round(_col(t, "p_obstacle") + _col(t, "p_chase_thesis"), 9)
    n = _col(t, "published_n")
    k = _col(t, "published_successes")
    weight = {"success": n, "cum_reward": n, "steps_success": k}.get(shown.name, n - k)
    value = _col(t, shown.published) * shown.scale
    xs = np.unique(diff)
    ys = []
    for x in xs:
        sel = (diff == x) & (weight > 0) & np.isfinite(value)
        ys.append(np.sum(value[sel] * weight[sel]) / np.sum(weight[sel]) if sel.any() else np.nan)
    return xs, np.asarray(ys)


def _ours_pooled(by_difficulty: pa.Table, arbitrator: str, shown: _Shown):
    arb = np.asarray(by_difficulty.column("arbitrator").to_pylist(), dtype=object)
    t = by_difficulty.filter(pa.array(arb == arbitrator))
    x = _col(t, "task_difficulty") + THESIS_AXIS_SHIFT
    metric = {
        "success": SUCCESS,
        "steps_success": STEPS_SUCCESS,
        "perc_collected_failed": PERC_COLLECTED_FAILED,
    }.get(shown.name)
    if metric is not None:
        cols = (metric.mean_col, metric.lo_col, metric.hi_col)
        y, lo, hi = (_col(t, c) * metric.scale for c in cols)
        low, high = metric.bounds
        return x, y, np.clip(lo, low, high), np.clip(hi, low, high)
    y, lo, hi = (_col(t, c) for c in PUBLISHED_REWARD_COLS)
    return x, y, lo, hi


def figure_metric_published(
    comparisons: Sequence[PublishedComparison],
    by_difficulty: pa.Table,
    name: str,
    path: Path,
) -> Path:
    """Figures 7-10 for criterion ``name`` (a key of ``_SHOWN``): (a) ours beside the
    published values over p_obstacle x p_chase (thesis axis), per arbitrator with a table;
    (b) against task difficulty p_obstacle + p_chase (thesis axis): ours as lines with 95 %
    bands (every arbitrator of ``by_difficulty``), published as dashed lines."""
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    from modarb.analysis.figures import _axes, _save, colour, display_name

    shown = _SHOWN[name]
    rows = max(1, len(comparisons))
    fig = Figure(figsize=(16.0, 4.3 * rows + 1.6))
    gs = fig.add_gridspec(rows, 2, width_ratios=(1.55, 1.0), wspace=0.16, hspace=0.5)
    for k, comp in enumerate(comparisons):
        # One colour scale per arbitrator (ours and published share it): arbitrators can
        # differ by far more than ours from the published, which a common scale would hide.
        limits = _limits(*_values(comp, shown))
        _pair(fig, gs[k, 0], comp, shown, display_name(comp.arbitrator), k == rows - 1, limits)
    bx = _axes(fig, gs[:, 1])
    order = list(dict.fromkeys(by_difficulty.column("arbitrator").to_pylist()))
    for arb in order:
        x, y, lo, hi = _ours_pooled(by_difficulty, arb, shown)
        c = colour(arb, order)
        bx.plot(x, y, color=c, marker="o", ms=3, lw=1.5)
        if np.isfinite(lo).any():
            bx.fill_between(x, lo, hi, color=c, alpha=0.2, lw=0)
    for comp in comparisons:
        x, y = _pooled_published(comp, shown)
        bx.plot(x, y, color=colour(comp.arbitrator, order), ls="--", marker="x", ms=5, lw=1.2)
    bx.set_xlabel("task difficulty = p_obstacle + p_chase (thesis axis)", fontsize=9)
    bx.set_ylabel(shown.label, fontsize=9)
    bx.grid(alpha=0.3)
    bx.tick_params(labelsize=8)
    bx.set_title("(b) against task difficulty; bands: our 95% intervals", fontsize=10)
    handles = [
        Line2D([], [], color=colour(a, order), lw=2, label=f"{display_name(a)} (ours)")
        for a in order
    ] + [
        Line2D(
            [],
            [],
            color=colour(c.arbitrator, order),
            ls="--",
            marker="x",
            label=f"{display_name(c.arbitrator)} (published)",
        )
        for c in comparisons
    ]
    bx.legend(handles=handles, fontsize=8, loc="best")
    fig.text(0.3, 0.91, "(a) ours beside the published table", fontsize=10, ha="center")
    if name in ("steps_success", "perc_collected_failed"):
        fig.text(0.3, 0.015, _GREY_NOTE, ha="center", fontsize=8)
    fig.suptitle(f"{shown.thesis} beside the published tables: {shown.label}", fontsize=12)
    fig.subplots_adjust(left=0.05, right=0.98, top=0.88, bottom=0.1)
    return _save(fig, path)


def draw_published(
    comparisons: Sequence[PublishedComparison],
    by_difficulty: pa.Table,
    out_dir: str | os.PathLike[str],
) -> list[Path]:
    """Write the difference heatmap, Figure 5 (when combination is compared) and Figures
    7-10 beside the published values into ``out_dir`` (PNG files named ``published_*.png``);
    returns their paths. ``by_difficulty`` is
    :func:`~modarb.analysis.summary.summarize_by_difficulty` of the same run."""
    paths = published_figure_paths(comparisons, out_dir)
    figure_differences(comparisons, paths[0])
    rest = iter(paths[1:])
    for comp in comparisons:
        if comp.arbitrator == "combination":
            figure5_published(comp, next(rest))
    for name, path in zip(_SHOWN, rest, strict=True):
        figure_metric_published(comparisons, by_difficulty, name, path)
    return paths


def published_figure_paths(
    comparisons: Sequence[PublishedComparison], out_dir: str | os.PathLike[str]
) -> list[Path]:
    """The files :func:`draw_published` writes for ``comparisons``, in its order."""
    out = Path(out_dir)
    paths = [out / f"{DIFFERENCES_STEM}.png"]
    paths += [out / f"{FIG5_STEM}.png" for c in comparisons if c.arbitrator == "combination"]
    return paths + [out / f"{shown.stem}.png" for shown in _SHOWN.values()]


# --- the report's section ---------------------------------------------------------------------


def _pct(x: float) -> str:
    return "n/a" if not math.isfinite(x) else f"{100.0 * x:.1f}%"


def _steps(x: float) -> str:
    return "n/a" if not math.isfinite(x) else f"{x:.2f}"


def _p(x: float) -> str:
    return f"{x:.3g}" if x >= 0.001 else f"{x:.1e}"


def counts_rows(comparisons: Sequence[PublishedComparison]) -> tuple[list[str], list[list[str]]]:
    """Header and rows of the counts table: per arbitrator, the settings compared and how
    many differ at 5 % and after Holm."""
    from modarb.analysis.figures import display_name

    header = [
        "arbitrator",
        "settings compared",
        "maps per setting (ours / published)",
        "differ at 5%",
        "differ after Holm",
        "expected by chance at 5%",
        "published steps inside our 95% CI",
        "published collected inside our 95% CI",
        "success, settings pooled (ours / published)",
    ]
    rows = []
    for c in comparisons:
        t = c.table
        ours_n = sorted({int(v) for v in t.column("n").to_pylist()})
        pub_n = sorted({int(v) for v in t.column("published_n").to_pylist()})
        inside = []
        for name in ("steps_inside", "collected_inside"):
            v = [x for x in t.column(name).to_pylist() if x is not None]
            inside.append(f"{sum(v)} of {len(v)}")
        k1, n1 = sum(t.column("n_success").to_pylist()), sum(t.column("n").to_pylist())
        k2, n2 = (
            sum(t.column("published_successes").to_pylist()),
            sum(t.column("published_n").to_pylist()),
        )
        compared = f"{c.n_settings} of {c.n_published}"
        rows.append(
            [
                display_name(c.arbitrator),
                compared,
                f"{'/'.join(map(str, ours_n))} / {'/'.join(map(str, pub_n))}",
                str(c.n_differ),
                str(c.n_differ_holm),
                f"{c.expected_by_chance:.1f}",
                *inside,
                f"{_pct(k1 / n1)} / {_pct(k2 / n2)}",
            ]
        )
    return header, rows


def setting_rows(comparison: PublishedComparison) -> tuple[list[str], list[list[str]]]:
    """Header and rows of one arbitrator's per-setting table."""
    from modarb.analysis.report import estimate

    header = [
        "p_obstacle",
        "p_chase (thesis)",
        "chase prob.",
        "ours: successes",
        "published: successes",
        "ours - published",
        "Fisher p",
        "Holm p",
        "differs",
        "ours: steps [95% CI]",
        "published steps",
        "ours: collected [95% CI]",
        "published collected",
    ]
    rows = []
    for r in comparison.table.to_pylist():

        def f(name: str, row: dict = r) -> float:
            v = row[name]
            return math.nan if v is None else float(v)

        differs = "yes, after Holm" if r["differs_holm"] else "yes, at 5%" if r["differs"] else ""
        rows.append(
            [
                f"{r['p_obstacle']:g}",
                f"{r['p_chase_thesis']:g}",
                f"{r['p_chase']:g}",
                f"{r['n_success']}/{r['n']} ({_pct(f('success_rate'))})",
                f"{r['published_successes']}/{r['published_n']} "
                f"({_pct(f('published_success_rate'))})",
                f"{100.0 * f('difference'):+.1f} pp",
                _p(f("p_value")),
                _p(f("p_holm")),
                differs,
                estimate(STEPS_SUCCESS, f("steps_mean"), f("steps_lo"), f("steps_hi")),
                _steps(f("published_steps")),
                estimate(
                    PERC_COLLECTED_FAILED, f("collected_mean"), f("collected_lo"), f("collected_hi")
                ),
                _pct(f("published_collected")),
            ]
        )
    return header, rows


def published_section(
    summary: pa.Table,
    by_difficulty: pa.Table,
    out_dir: str | os.PathLike[str],
    title: str = "Beside the published tables of the original experiment",
    level: int = 2,
    alpha: float = ALPHA,
    draw: bool = True,
) -> list:
    """The report's blocks (:mod:`modarb.analysis.report`'s document model) comparing every
    arbitrator of ``summary`` that has a published table: an explanation, the counts table,
    the difference heatmap, one per-setting table per arbitrator and Figures 5 and 7-10
    beside the published values. Figures are written to ``out_dir/figures/`` (with ``draw``
    False they are not: the caller knows the ones there are up to date).
    ``by_difficulty`` is :func:`~modarb.analysis.summary.summarize_by_difficulty` of the run
    behind ``summary``."""
    from modarb.analysis import document as doc
    from modarb.analysis.figures import display_name

    blocks: list = [doc.Heading(level, title)]
    comparisons = []
    arbs = set(summary.column("arbitrator").to_pylist())
    for arb in (a for a in PUBLISHED if a in arbs):
        try:
            comparisons.append(compare_published(summary, arb, alpha=alpha))
        except ValueError as exc:  # e.g. a grid without a published setting: say so
            blocks.append(doc.Para(f"{display_name(arb)}: not compared: {exc}."))
    if not comparisons:
        if len(blocks) == 1:
            blocks.append(
                doc.Para(
                    "This run has neither Module Combination nor Module Selection, the two "
                    "arbitrators with a published table (Module Voting has none), so there "
                    "is nothing to compare."
                )
            )
        return blocks
    blocks.append(
        doc.Para(
            f"The experiment behind the thesis wrote its results per setting to "
            f"ModuleCombination (200 maps per setting) and ModuleSelection (300), kept in "
            f"{ORIGINAL_REPOSITORY} at commit {ORIGINAL_COMMIT[:12]} and packaged with modarb "
            "(ModuleVoting is a 5-trial test run: voting has no published table). Its p_chase "
            "was the predator's chase probability 0 ... 0.5, which the thesis labels 0.5 ... "
            "1.0 (chase probability + 0.5); the tables here use the thesis's label and name "
            "the chase probability beside it. Per setting, our success count is tested "
            "against the published count with Fisher's exact test on the 2 x 2 table "
            f"(two-sided; both numbers of maps known), at alpha {alpha:g} and after Holm's "
            "step-down correction over the settings of one arbitrator. If ours and the "
            "published were two runs of one experiment, about "
            f"{100 * alpha:g}% of the settings would differ at {alpha:g} by chance (Fisher's "
            "test is conservative: somewhat fewer) and none after Holm, in most runs. Steps "
            "and prizes collected are shown beside our 95% t intervals, not tested. The "
            "published steps_to_succeed holds 1000 where a setting had no success and "
            "collected_in_failures 1.0 where it had no failure: those sentinels are read as "
            "'n/a'."
        )
    )
    header, rows = counts_rows(comparisons)
    blocks.append(doc.Table(header, rows))
    missing = [c for c in comparisons if c.missing]
    for c in missing:
        blocks.append(
            doc.Para(
                f"{display_name(c.arbitrator)}: {len(c.missing)} published settings are not in "
                "this run's grid and are left out."
            )
        )
    fig_dir = Path(out_dir) / "figures"
    if draw:
        paths = draw_published(comparisons, by_difficulty, fig_dir)
    else:
        paths = published_figure_paths(comparisons, fig_dir)
    blocks.append(
        doc.Image(
            paths[0],
            "Ours minus the published success rate per setting (percentage points); a dot "
            "marks a setting that differs at 5%, a frame one that differs after Holm.",
        )
    )
    for c in comparisons:
        header, rows = setting_rows(c)
        blocks += [
            doc.Heading(level + 1, f"{display_name(c.arbitrator)}, setting by setting"),
            doc.Table(header, rows),
        ]
    blocks.append(doc.Heading(level + 1, "Figures beside the published values"))
    captions = [
        "Figure 5 beside the published table: Module Combination's success rate, steps to "
        "succeed and prizes collected in failed trials, ours (left) and published (right)."
    ] * (len(paths) - 5) + [
        f"{s.thesis} beside the published tables: {s.label}; (a) ours and published per "
        "arbitrator, (b) against task difficulty on the thesis's axis, ours with 95% bands, "
        "published dashed."
        for s in _SHOWN.values()
    ]
    for path, caption in zip(paths[1:], captions, strict=True):
        blocks.append(doc.Image(path, caption))
    return blocks


def published_markdown(
    summary: pa.Table,
    by_difficulty: pa.Table,
    out_dir: str | os.PathLike[str],
    **options,
) -> str:
    """:func:`published_section` as Markdown (figures linked relative to ``out_dir``)."""
    from modarb.analysis import document as doc

    blocks = published_section(summary, by_difficulty, out_dir, **options)
    return doc.to_markdown(blocks, Path(out_dir))


__all__ = [
    "ALPHA",
    "NO_FAILURE_COLLECTED",
    "NO_SUCCESS_STEPS",
    "PUBLISHED",
    "PUBLISHED_AXIS_LABEL",
    "PUBLISHED_COLUMNS",
    "PublishedComparison",
    "compare_all",
    "compare_published",
    "counts_rows",
    "draw_published",
    "figure5_published",
    "figure_differences",
    "figure_metric_published",
    "fisher_two_sided",
    "holm",
    "parse_published",
    "published_markdown",
    "published_section",
    "published_table",
    "setting_rows",
]
