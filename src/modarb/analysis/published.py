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

import math
import os
from dataclasses import dataclass

import numpy as np
import pyarrow as pa

from modarb.analysis.metrics import PERC_COLLECTED_FAILED, STEPS_SUCCESS, column_floats
from modarb.analysis.stats import fisher_two_sided, holm
from modarb.reference import read_original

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
            zip(column_floats(ours, "p_obstacle"), column_floats(ours, "p_chase"), strict=True)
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
    "parse_published",
    "published_table",
]
