"""The four performance criteria of the thesis (Chapter 3, 1) and the trials table they read.

A run's ``trials.parquet`` holds one row per trial (see :data:`TRIAL_COLUMNS`). Each
:class:`Metric` says which column it reads, which trials it applies to (steps count only
successful trials, prizes collected only failed ones), whether higher is better, and the names
of its columns in :func:`modarb.analysis.summary.summarize`'s table. Figures, the report and the
paired comparisons all take their definitions from here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pyarrow as pa
import pyarrow.compute as pac

from modarb import schema
from modarb.analysis._memo import derived

TRIAL_COLUMNS: dict[str, pa.DataType] = schema.TRIAL_COLUMNS
"""Columns of ``trials.parquet`` and their types (:data:`modarb.schema.TRIAL_COLUMNS`): every
rate and share a fraction in [0, 1], as in every table derived from it (summaries,
comparisons, aggregates)."""

SETTING = ("p_obstacle", "p_chase")
"""The two swept parameters that make a setting (thesis Chapter 3, 3)."""


MIN_N = 10
"""The fewest trials an estimate may rest on to be judged: below it a stated number of the
thesis gets the verdict 'too few' (:func:`modarb.analysis.claims.check_values`) and a
heatmap cell is hatched (:mod:`modarb.analysis.figures`)."""

N_COLUMNS = {"all": "n", "success": "n_success", "failed": "n_failed"}
"""The summary column that counts the trials behind a metric, by its ``applies_to``."""


@dataclass(frozen=True)
class Metric:
    """One performance criterion, as read from the trials table."""

    name: str
    """Short name used in file names and tables."""
    column: str
    """Trials column the metric averages."""
    applies_to: str
    """Which trials count: 'all', 'success' (successful only) or 'failed' (failed only)."""
    kind: str
    """'binary' (a rate, paired test: McNemar) or 'continuous' (paired test: Wilcoxon)."""
    higher_is_better: bool
    label: str
    """Axis label, with unit."""
    mean_col: str
    lo_col: str
    hi_col: str
    """Columns of the summary table: estimate and 95 % interval."""
    short: str
    """Axis label of a 3D plot, with unit."""
    noun: str
    """The criterion in a sentence, without unit."""
    scale: float = 1.0
    """Factor from the trials' and the summary's unit to the label's (100 turns a rate into
    percent)."""
    bounds: tuple[float, float] = (-math.inf, math.inf)
    """Possible range in the label's unit; figures clip interval bands to it (a t interval of
    two step counts can reach below 0). Steps are also capped by the run's max_steps."""

    def applies(self, success: np.ndarray) -> np.ndarray:
        """Boolean mask of the trials the metric applies to, from their ``success`` column."""
        s = np.asarray(success, dtype=bool)
        if self.applies_to == "all":
            return np.ones_like(s)
        return s if self.applies_to == "success" else ~s


CUM_REWARD = Metric(
    "cum_reward",
    "cum_reward",
    "all",
    "continuous",
    True,
    "cumulative reward per trial",
    "cum_reward_mean",
    "cum_reward_lo",
    "cum_reward_hi",
    short="cum_reward",
    noun="cumulative reward",
)
CUM_REWARD_PUBLISHED = Metric(
    "cum_reward_published",
    "cum_reward_published",
    "all",
    "continuous",
    True,
    "cumulative reward per trial, as published (a capture +100)",
    "cum_reward_published_mean",
    "cum_reward_published_lo",
    "cum_reward_published_hi",
    short="cum_reward (published)",
    noun="cumulative reward as the original tables count it",
)
"""cum_reward as the original experiment's result tables count it (a capture counted
``-r_predator`` instead of ``r_predator``): the run's stored column, derived once with the
run's own ``r_predator`` (:func:`modarb.schema.published_reward`)."""


SUCCESS = Metric(
    "success",
    "success",
    "all",
    "binary",
    True,
    "success rate (%)",
    "success_rate",
    "success_lo",
    "success_hi",
    short="success (%)",
    noun="success rate",
    scale=100.0,
    bounds=(0.0, 100.0),
)
STEPS_SUCCESS = Metric(
    "steps_success",
    "steps",
    "success",
    "continuous",
    False,
    "steps to succeed (successful trials)",
    "steps_success_mean",
    "steps_success_lo",
    "steps_success_hi",
    short="steps",
    noun="number of steps to succeed",
    bounds=(0.0, math.inf),
)
PERC_COLLECTED_FAILED = Metric(
    "perc_collected_failed",
    "collected_fraction",
    "failed",
    "continuous",
    True,
    "prizes collected in failed trials (%)",
    "collected_failed_mean",
    "collected_failed_lo",
    "collected_failed_hi",
    short="collected (%)",
    noun="share of prizes collected in failed trials",
    scale=100.0,
    bounds=(0.0, 100.0),
)
"""The mean ``collected_fraction`` of failed trials; the summary's ``collected_failed_*`` are
fractions of the map's prizes (summaries written before they were fractions named them
``perc_collected_failed_*`` and held percent). The name stays the figures' file name."""

METRICS: dict[str, Metric] = {
    m.name: m for m in (CUM_REWARD, SUCCESS, STEPS_SUCCESS, PERC_COLLECTED_FAILED)
}
"""The thesis's four criteria in the order of Figures 7-10."""


def check_trials(trials: pa.Table) -> pa.Table:
    """Return ``trials`` if it has every column of :data:`TRIAL_COLUMNS` with a usable type.

    Integer columns may be any integer type and float columns any float type (they are cast);
    a missing column or a column of another kind raises ``ValueError`` naming it.
    """
    if not isinstance(trials, pa.Table):
        raise ValueError(f"trials must be a pyarrow.Table, got {type(trials).__name__}")
    missing = [c for c in TRIAL_COLUMNS if c not in trials.column_names]
    if missing:
        raise ValueError(
            f"trials table lacks column(s) {', '.join(missing)}; "
            f"a run's trials.parquet has {', '.join(TRIAL_COLUMNS)}"
        )
    kinds = {
        "string": (pa.types.is_string, pa.types.is_large_string),
        "bool": (pa.types.is_boolean,),
        "int": (pa.types.is_integer,),
        "float": (pa.types.is_floating, pa.types.is_integer),
    }
    for name, want in TRIAL_COLUMNS.items():
        kind = (
            "string"
            if pa.types.is_string(want)
            else "bool"
            if pa.types.is_boolean(want)
            else "int"
            if pa.types.is_integer(want)
            else "float"
        )
        got = trials.schema.field(name).type
        if not any(check(got) for check in kinds[kind]):
            raise ValueError(f"trials column {name!r} must be {kind}, got {got}")
    if trials.num_rows:
        for name in ("arbitrator", *SETTING, "map_index", "success"):
            if trials.column(name).null_count:
                raise ValueError(f"trials column {name!r} has missing values")
    return trials


def column_floats(table: pa.Table, name: str) -> np.ndarray:
    """Column ``name`` of ``table`` as a ``float64`` array (nulls NaN): the one reader of a
    numeric column for the tables and figures."""
    return table.column(name).to_numpy(zero_copy_only=False).astype(np.float64)


def arbitrator_order(names) -> list[str]:
    """Distinct arbitrator names: the thesis's three first (combination, voting, selection),
    then the others in order of first appearance."""
    seen = list(dict.fromkeys(map(str, names)))
    thesis = [n for n in ("combination", "voting", "selection") if n in seen]
    return thesis + [n for n in seen if n not in thesis]


def arbitrator_codes(table: pa.Table) -> tuple[tuple[str, ...], np.ndarray]:
    """``(names, codes)``: the distinct values of ``table``'s ``arbitrator`` column in order
    of first appearance, and each row's index into ``names`` (``int64``, read-only).
    Computed once per table (a trials table has 10**5 rows, whose names as Python strings
    cost tens of milliseconds each time they are listed)."""

    def compute() -> tuple[tuple[str, ...], np.ndarray]:
        col = table.column("arbitrator")
        if pa.types.is_dictionary(col.type):
            col = col.cast(pa.string())
        names = pac.unique(col)
        codes = pac.index_in(col, value_set=names).to_numpy(zero_copy_only=False)
        codes = codes.astype(np.int64)
        codes.setflags(write=False)
        return tuple(map(str, names.to_pylist())), codes

    return derived(table, "arbitrator codes", compute)


def distinct_settings(po: np.ndarray, pc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(keys, inverse)``: the distinct ``(po, pc)`` pairs as rows of ``keys``, sorted by
    ``po`` then ``pc``, and each trial's row in it (``np.unique`` of the stacked pairs along
    axis 0, on two 1-D ``np.unique`` calls: several times faster on 10**5 trials)."""
    u_po, i_po = np.unique(po, return_inverse=True)
    u_pc, i_pc = np.unique(pc, return_inverse=True)
    flat, inverse = np.unique(i_po.ravel() * u_pc.size + i_pc.ravel(), return_inverse=True)
    keys = np.stack([u_po[flat // u_pc.size], u_pc[flat % u_pc.size]], axis=1)
    return keys, inverse.ravel()
