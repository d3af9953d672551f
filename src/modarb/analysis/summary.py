"""Per-setting summaries of a trials table, with 95 % intervals.

:func:`summarize` is the table behind Figures 5 and 7-10 (a): one row per arbitrator and
setting ``(p_obstacle, p_chase)``. :func:`summarize_by_difficulty` pools the settings of equal
task difficulty (the (b) panels) and :func:`headline` pools every setting of a run. Because
every setting of a sweep holds the same number of maps, a pooled mean is also the mean of the
setting means.

Columns (:data:`modarb.schema.SUMMARY_COLUMNS`; every rate and share is a fraction in [0, 1],
as in the trials; steps in agent steps):

=============================== ==============================================================
``n``                           trials in the group
``n_success``, ``n_failed``     successful / failed trials
``success_rate``, ``_lo, _hi``  fraction of successes, Wilson 95 % interval
``cum_reward_mean``, ``_lo/_hi`` mean cumulative reward, 95 % t interval
``steps_success_mean``, ...     mean steps of successful trials (nan if none)
``collected_failed_mean``       mean fraction of the map's prizes collected in failed trials
                                (nan if none; ``trials.parquet``'s ``collected_fraction``)
``cum_reward_published_mean``   mean of the run's stored ``cum_reward_published``, t interval
``captured_rate``               fraction of trials ended by a capture
``truncated_rate``              fraction of trials ended by the step limit
``obstacle_hits_mean``          mean obstacle hits per trial
=============================== ==============================================================
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq

from modarb._atomic import atomic_write
from modarb.analysis._memo import derived
from modarb.analysis.metrics import (
    CUM_REWARD,
    CUM_REWARD_PUBLISHED,
    PERC_COLLECTED_FAILED,
    STEPS_SUCCESS,
    SUCCESS,
    arbitrator_codes,
    arbitrator_order,
    check_trials,
)
from modarb.analysis.stats import mean_interval, wilson_interval
from modarb.schema import SUMMARY_COLUMNS, task_difficulty

_ORDER = (SUCCESS, CUM_REWARD, STEPS_SUCCESS, PERC_COLLECTED_FAILED, CUM_REWARD_PUBLISHED)


def _columns(trials: pa.Table) -> dict[str, np.ndarray]:
    check_trials(trials)
    out: dict[str, np.ndarray] = {}
    for name in (
        "p_obstacle",
        "p_chase",
        "success",
        "captured",
        "truncated",
        "steps",
        "cum_reward",
        "collected_fraction",
        "obstacle_hits",
        "cum_reward_published",
    ):
        col = trials.column(name)
        if name in ("success", "captured", "truncated"):
            out[name] = col.to_numpy(zero_copy_only=False).astype(bool)
        else:
            out[name] = col.to_numpy(zero_copy_only=False).astype(np.float64)
    out["task_difficulty"] = task_difficulty(out["p_obstacle"], out["p_chase"])
    return out


def _aggregate(trials: pa.Table, keys: tuple[str, ...]) -> pa.Table:
    """One row per distinct value of ``keys`` (arbitrator first), sorted."""
    cols = _columns(trials)
    names, codes = arbitrator_codes(trials)
    order = arbitrator_order(names)
    arb_rank = np.array([order.index(a) for a in names], dtype=np.int64)[codes]
    rest = [np.asarray(cols[k], dtype=np.float64) for k in keys[1:]]
    # Group by (arbitrator rank, *keys), groups in sorted key order, each group's trials in
    # table order (lexsort is stable).
    perm = np.lexsort((*reversed(rest), arb_rank))
    change = np.zeros(perm.size, dtype=bool)
    if perm.size:
        change[0] = True
        for col in (arb_rank, *rest):
            c = col[perm]
            change[1:] |= c[1:] != c[:-1]
    starts = np.flatnonzero(change)
    bounds = np.append(starts, perm.size)
    groups: dict[tuple, np.ndarray] = {}
    for b, e in itertools.pairwise(bounds):
        first = perm[b]
        key = (int(arb_rank[first]), *(float(r[first]) for r in rest))
        groups[key] = perm[b:e]
    rows: dict[str, list] = {k: [] for k in keys}
    stats: dict[str, list] = {}

    def put(name: str, value) -> None:
        stats.setdefault(name, []).append(value)

    for key in groups:
        idx = groups[key]
        rows["arbitrator"].append(order[key[0]])
        for k, v in zip(keys[1:], key[1:], strict=True):
            rows[k].append(v)
        success = cols["success"][idx]
        n, k_s = idx.size, int(success.sum())
        put("n", n)
        put("n_success", k_s)
        put("n_failed", n - k_s)
        for m in _ORDER:
            if m is SUCCESS:
                lo, hi = wilson_interval(k_s, n)
                put(m.mean_col, k_s / n)
            else:
                sel = idx[m.applies(success)]
                mean, lo, hi = mean_interval(cols[m.column][sel])
                put(m.mean_col, mean)
            put(m.lo_col, lo)
            put(m.hi_col, hi)
        put("captured_rate", float(cols["captured"][idx].mean()))
        put("truncated_rate", float(cols["truncated"][idx].mean()))
        put("obstacle_hits_mean", float(cols["obstacle_hits"][idx].mean()))
    arrays = {k: pa.array(v, type=SUMMARY_COLUMNS[k]) for k, v in rows.items()}
    if not stats:  # an empty trials table: keep the schema
        names = ["n", "n_success", "n_failed"]
        for m in _ORDER:
            names += [m.mean_col, m.lo_col, m.hi_col]
        stats = {n: [] for n in [*names, "captured_rate", "truncated_rate", "obstacle_hits_mean"]}
    for name, values in stats.items():
        arrays[name] = pa.array(values, type=SUMMARY_COLUMNS[name])
    return pa.table(arrays)


def summarize(trials: pa.Table) -> pa.Table:
    """One row per arbitrator and setting, sorted by arbitrator (thesis order), p_obstacle,
    p_chase; columns as in the module docstring plus ``task_difficulty``.

    Raises ``ValueError`` if ``trials`` lacks a column of a run's ``trials.parquet``.
    Computed once per table (the figures, the report and the overview all read it).
    """
    return derived(trials, "summarize", lambda: _summarize(trials))


def _summarize(trials: pa.Table) -> pa.Table:
    t = _aggregate(trials, ("arbitrator", "p_obstacle", "p_chase"))
    diff = pa.array(
        task_difficulty(
            t.column("p_obstacle").to_numpy(zero_copy_only=False),
            t.column("p_chase").to_numpy(zero_copy_only=False),
        ),
        type=pa.float64(),
    )
    return t.add_column(3, "task_difficulty", diff)


def summarize_by_difficulty(trials: pa.Table) -> pa.Table:
    """One row per arbitrator and task difficulty ``p_obstacle + p_chase`` (all settings of
    that difficulty pooled): the data of the (b) panels of Figures 7-10."""
    keys = ("arbitrator", "task_difficulty")
    return derived(trials, keys, lambda: _aggregate(trials, keys))


def headline(trials: pa.Table) -> pa.Table:
    """One row per arbitrator over every trial of the run (the report's headline table)."""
    keys = ("arbitrator",)
    return derived(trials, keys, lambda: _aggregate(trials, keys))


def write_summary(
    run_dir: str | os.PathLike[str],
    baselines: Sequence[str | os.PathLike[str]] = (),
    out_dir: str | os.PathLike[str] | None = None,
) -> Path:
    """Write ``summary.parquet`` and ``summary.csv`` (same table) into ``out_dir`` (default
    ``run_dir``); ``baselines`` are baseline run folders evaluated on the run's maps, whose
    rows join the arbitrators' (:func:`modarb.analysis.joint.join_baselines`).

    Returns the parquet path. Reads only the stored ``trials.parquet`` files.
    """
    from modarb.analysis.run import load_run

    run = load_run(run_dir)
    trials = run.trials
    if baselines:
        from modarb.analysis.joint import join_baselines

        trials = join_baselines(run, list(baselines)).combined.trials
    out = run.path if out_dir is None else Path(out_dir)
    table = summarize(trials)
    atomic_write(out / "summary.csv", lambda fh: pacsv.write_csv(table, fh))
    return atomic_write(out / "summary.parquet", lambda fh: pq.write_table(table, fh))
