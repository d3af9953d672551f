"""The columns of a run's tables, and every column derived from others: one copy.

A sweep's ``trials.parquet`` (and each of its chunks, and a deep baseline's evaluation) holds
one row per trial in :data:`TRIAL_SCHEMA`; ``summary.parquet`` one row per arbitrator and
setting in :data:`SUMMARY_COLUMNS`. **Every rate and share is a fraction in [0, 1]**, in the
trials as in the summaries (the figures and the report show them in percent).

A derived column is computed here, once, when a trial's row is made (:func:`trial_columns`),
from the run's own world (its ``r_predator``), and stored; the readers read the stored
column and never derive it again with a constant of their own:

=========================  ====================================================================
``collected_fraction``     ``collected / n_prizes``; 1 on a map without prizes (nothing was
                           left to collect)
``cum_reward_published``   ``cum_reward`` as the original experiment's result tables count it:
                           its code added ``-R_PREDATOR`` on capture where the env's reward is
                           ``R_PREDATOR`` (main.py, ``cumReward -= R_PREDATOR``), so it is
                           ``cum_reward - 2 r_predator`` per capture, with the run's own
                           ``r_predator`` (+200 at the thesis's -100)
=========================  ====================================================================

Files written before these columns were stored are read through :func:`upgrade_trials`:
``perc_collected`` (percent, the earlier column) gives way to ``collected_fraction`` from the
same counts, and a missing ``cum_reward_published`` is derived from the ``r_predator`` the
run recorded. Imports nothing else of modarb (the engine, the baselines, the sweeps and the
analysis all read it).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    import pyarrow as pa

TRIAL_TYPES: dict[str, str] = {
    "arbitrator": "string",
    "p_obstacle": "float64",
    "p_chase": "float64",
    "map_index": "int64",
    "seed": "int64",
    "n_prizes": "int64",
    "n_obstacles": "int64",
    "success": "bool",
    "captured": "bool",
    "truncated": "bool",
    "steps": "int64",
    "cum_reward": "float64",
    "collected": "int64",
    "collected_fraction": "float64",
    "obstacle_hits": "int64",
    "cum_reward_published": "float64",
}
"""Columns of ``trials.parquet`` and their types (pyarrow's names): the setting and map of a
trial, its seed, and its outcome (thesis Chapter 3, 1; steps in agent moves). The
last-but-one and the last are derived (module docstring). :data:`TRIAL_COLUMNS` holds the
same with pyarrow's types and :data:`TRIAL_SCHEMA` as a schema (both made on first use, so
that the engine, which imports this module, does not load pyarrow)."""
DERIVED = ("collected_fraction", "cum_reward_published")
"""The trial columns computed from the others (:func:`trial_columns`)."""
LEGACY_PERCENT = "perc_collected"
"""The column of earlier files that held ``collected_fraction`` in percent (0-100)."""

DIFFICULTY_DECIMALS = 9
"""``task_difficulty = p_obstacle + p_chase`` is rounded to this many decimals, so that
0.05 + 0.9 and 0.1 + 0.85 fall on the same difficulty."""

_MEANS = ("cum_reward", "steps_success", "collected_failed", "cum_reward_published")
SUMMARY_TYPES: dict[str, str] = {
    "arbitrator": "string",
    "p_obstacle": "float64",
    "p_chase": "float64",
    "task_difficulty": "float64",
    **{n: "int64" for n in ("n", "n_success", "n_failed")},
    **{n: "float64" for n in ("success_rate", "success_lo", "success_hi")},
    **{f"{m}_{s}": "float64" for m in _MEANS for s in ("mean", "lo", "hi")},
    "captured_rate": "float64",
    "truncated_rate": "float64",
    "obstacle_hits_mean": "float64",
}
"""Columns of ``summary.parquet`` (one row per arbitrator and setting; a summary pooled by
difficulty lacks the setting, one pooled over the run lacks the setting and the difficulty):
counts, the success rate with its Wilson interval, the means of cumulative reward, steps of
successful trials, ``collected_fraction`` of failed trials and ``cum_reward_published`` with
their t intervals, the capture and truncation rates and the mean obstacle hits
(:mod:`modarb.analysis.summary` says how each is computed). :data:`SUMMARY_COLUMNS` holds
pyarrow's types."""


def __getattr__(name: str) -> Any:
    # TRIAL_COLUMNS, TRIAL_SCHEMA and SUMMARY_COLUMNS: pyarrow's types, made on first use
    import pyarrow as pa

    made = {
        "TRIAL_COLUMNS": {n: pa.type_for_alias(t) for n, t in TRIAL_TYPES.items()},
        "SUMMARY_COLUMNS": {n: pa.type_for_alias(t) for n, t in SUMMARY_TYPES.items()},
    }
    made["TRIAL_SCHEMA"] = pa.schema(list(made["TRIAL_COLUMNS"].items()))
    if name not in made:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals().update(made)
    return made[name]


def collected_fraction(collected: Any, n_prizes: Any) -> np.ndarray:
    """``float64``: the fraction of each trial's prizes collected; 1 on a map without prizes."""
    c = np.asarray(collected, dtype=np.float64)
    n = np.asarray(n_prizes)
    return np.where(n > 0, c / np.maximum(n, 1), 1.0)


def published_reward(cum_reward: Any, captured: Any, r_predator: float) -> np.ndarray:
    """``float64``: ``cum_reward - 2 r_predator`` per capture (module docstring)."""
    return np.asarray(cum_reward, dtype=np.float64) - 2.0 * float(r_predator) * np.asarray(
        captured, dtype=np.float64
    )


def task_difficulty(p_obstacle: Any, p_chase: Any) -> np.ndarray:
    """``p_obstacle + p_chase`` (thesis Chapter 4, 5), rounded to :data:`DIFFICULTY_DECIMALS`."""
    return np.round(
        np.asarray(p_obstacle, dtype=np.float64) + np.asarray(p_chase, dtype=np.float64),
        DIFFICULTY_DECIMALS,
    )


def trial_columns(columns: Mapping[str, Any], r_predator: float) -> dict[str, Any]:
    """The :data:`TRIAL_COLUMNS` of a trial's row, in order: the recorded ones from
    ``columns`` (an engine result's or a baseline's), the :data:`DERIVED` ones computed from
    them with the run's ``r_predator`` (whatever ``columns`` holds under those names)."""
    missing = [n for n in TRIAL_TYPES if n not in DERIVED and n not in columns]
    if missing:
        raise ValueError(f"a trial's row lacks column(s) {', '.join(missing)}")
    derived = {
        "collected_fraction": collected_fraction(columns["collected"], columns["n_prizes"]),
        "cum_reward_published": published_reward(
            columns["cum_reward"], columns["captured"], r_predator
        ),
    }
    return {n: derived[n] if n in derived else columns[n] for n in TRIAL_TYPES}


def trials_table(columns: Mapping[str, Any], r_predator: float) -> pa.Table:
    """:func:`trial_columns` as a table in :data:`TRIAL_SCHEMA`."""
    import pyarrow as pa

    schema = __getattr__("TRIAL_SCHEMA")
    return pa.table(trial_columns(columns, r_predator), schema=schema)


def upgrade_trials(table: pa.Table, r_predator: float) -> pa.Table:
    """A trials table of an earlier file in :data:`TRIAL_SCHEMA` (its metadata dropped):
    ``perc_collected`` replaced by ``collected_fraction`` from the same counts, a missing
    ``cum_reward_published`` derived with ``r_predator``, the run's own. A table already in
    the schema comes back as it is; one that lacks a recorded column is a ``ValueError``."""
    import pyarrow as pa

    schema = __getattr__("TRIAL_SCHEMA")
    table = table.replace_schema_metadata(None)
    if table.schema == schema:
        return table
    cols = {n: table.column(n) for n in table.column_names}
    if "collected_fraction" not in cols and LEGACY_PERCENT not in cols:
        raise ValueError(f"a trials table needs collected_fraction (or {LEGACY_PERCENT})")
    have = {n: c.to_numpy(zero_copy_only=False) for n, c in cols.items() if n != "arbitrator"}
    derived = trial_columns({**have, "arbitrator": cols.get("arbitrator")}, r_predator)
    keep = {n: cols[n] for n in ("collected_fraction", "cum_reward_published") if n in cols}
    data = {n: keep.get(n, derived[n]) for n in TRIAL_TYPES}
    return pa.table(data).cast(schema)


# and, made on first use (module __getattr__): SUMMARY_COLUMNS, TRIAL_COLUMNS, TRIAL_SCHEMA
__all__ = [
    "DERIVED",
    "DIFFICULTY_DECIMALS",
    "LEGACY_PERCENT",
    "SUMMARY_TYPES",
    "TRIAL_TYPES",
    "collected_fraction",
    "published_reward",
    "task_difficulty",
    "trial_columns",
    "trials_table",
    "upgrade_trials",
]
