"""A sweep run together with deep-baseline runs evaluated on its maps.

:func:`join_baselines` reads baseline run folders (:mod:`modarb.baselines.deep`), checks that
each played exactly the sweep's trials (same settings, map indices and seeds, same world),
and returns a :class:`~modarb.analysis.run.Run` whose trials hold the arbitrators' rows and
the baselines' rows side by side, so summaries and figures show them together.
What the modules cost to train is measured outside analysis
(:func:`modarb.studies.cost.module_cost`) and handed to the report. Nothing here needs
Stable-Baselines3 or PyTorch: it reads stored files only.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa

from modarb.analysis.run import Run
from modarb.baselines.deep import BaselineRun, load_baseline
from modarb.domain.config import WorldConfig
from modarb.experiments.config import REWARD_FIELDS, world_table

KEYS = ("p_obstacle", "p_chase", "map_index", "seed")
"""Columns that identify a trial of a sweep (for one arbitrator)."""
WORLD_KEYS = ("size", "p_prize", "max_steps")
THESIS_WORLD = world_table(WorldConfig(), ("rules", *REWARD_FIELDS))
"""The rule set and rewards a baseline's evaluation and the sweep must share, with the values
a record that lacks them had (the thesis's: evaluations made before they were recorded
played the standard rules and rewards)."""


@dataclass(frozen=True)
class Joint:
    """A sweep run, the baselines evaluated on its maps, and both together."""

    sweep: Run
    baselines: tuple[BaselineRun, ...]
    combined: Run
    """The sweep's manifest with the arbitrators' and the baselines' trials."""


def _keys(trials: pa.Table) -> dict[str, np.ndarray]:
    """The :data:`KEYS` columns, rows sorted by them."""
    cols = {k: trials.column(k).to_numpy(zero_copy_only=False) for k in KEYS}
    order = np.lexsort([cols[k] for k in reversed(KEYS)])
    return {k: v[order] for k, v in cols.items()}


def _sweep_keys(run: Run) -> dict[str, np.ndarray]:
    arb = np.asarray(run.trials.column("arbitrator").to_pylist(), dtype=object)
    first = run.arbitrators[0]
    return _keys(run.trials.filter(pa.array(arb == first)))


def join_baselines(run: Run, paths: Sequence[str | os.PathLike[str]]) -> Joint:
    """The sweep ``run`` with the baseline runs at ``paths`` (see the module docstring).

    Raises ``ValueError`` naming the baseline when it played other maps or another world
    than the sweep, or when its name is already an arbitrator of the run.
    """
    want = _sweep_keys(run)
    names = set(run.arbitrators)
    loaded = []
    for p in paths:
        b = load_baseline(p)
        where = f"baseline run {str(Path(p))!r}"
        if b.name in names:
            raise ValueError(
                f"{where} is named {b.name!r}, like an arbitrator or another baseline of this "
                f"report; train it with another --name"
            )
        names.add(b.name)
        spec = b.manifest.get("eval", {}).get("sweep", {})
        for k in WORLD_KEYS:
            ours = run.setting(k)
            if ours is not None and spec.get(k) is not None and float(spec[k]) != float(ours):
                raise ValueError(f"{where} was evaluated with {k} {spec[k]}, the sweep has {ours}")
        for k, earlier in THESIS_WORLD.items():
            # an evaluation recorded before its rules and rewards were had the thesis's
            theirs, ours = spec.get(k, earlier), run.setting(k, earlier)
            if theirs != ours:
                raise ValueError(
                    f"{where} was evaluated with {k} {theirs!r}, the sweep has {ours!r}; "
                    f"evaluate it again with: modarb baseline --out {p} --like {run.path}"
                )
        got = _keys(b.trials)
        if not all(np.array_equal(got[k], want[k]) for k in KEYS):
            raise ValueError(
                f"{where} was evaluated on other maps than the sweep {str(run.path)!r} "
                f"({b.trials.num_rows} trials against the sweep's {len(want['seed'])} per "
                f"arbitrator); "
                f"evaluate it on the sweep's maps with: modarb baseline --out {p} --like "
                f"{run.path}"
            )
        loaded.append(b)
    tables = [run.trials.replace_schema_metadata(None)]
    tables += [b.trials.cast(tables[0].schema) for b in loaded]
    combined = Run(path=run.path, trials=pa.concat_tables(tables), manifest=run.manifest)
    return Joint(sweep=run, baselines=tuple(loaded), combined=combined)


__all__ = ["KEYS", "Joint", "join_baselines"]
