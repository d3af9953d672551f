"""The thesis's claims over several sweep seeds: one verdict per seed, a combined verdict,
and which verdicts change with the seed.

A sweep seed draws the maps and the predator's moves of every trial
(:mod:`modarb.experiments.seeds`); a claim whose verdict flips from one seed to the next
rests on the maps drawn, not on the arbitrators. The **combined verdict** is the claim tested
once on every seed's trials together: each seed's maps join the others' as further maps of
the same settings, every pair of arbitrators stays paired within its own seed (same maps,
same seeds), so the tests of :mod:`modarb.analysis.claims` run unchanged on k times the maps.
A claim is **seed-sensitive** when its per-seed verdicts are not all the same.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pyarrow as pa

from modarb.analysis.claims import check_claims


@dataclass(frozen=True)
class SeedVerdicts:
    """One claim over the sweep seeds."""

    key: str
    """'a' .. 'e'."""
    title: str
    per_seed: dict[int, str]
    """Sweep seed -> the claim's verdict on that seed's trials alone."""
    combined: str
    """The verdict on every seed's trials together (module docstring)."""

    @property
    def seed_sensitive(self) -> bool:
        """Whether the per-seed verdicts differ."""
        return len(set(self.per_seed.values())) > 1


def pooled_trials(by_seed: Mapping[int, pa.Table]) -> pa.Table:
    """The trials of several sweeps of one grid as one table: seed ``k``'s maps numbered
    after seed ``k - 1``'s (``map_index`` offset), so that trials of different seeds never
    pair; every other column unchanged. ``ValueError`` for fewer than one table or tables
    of different columns."""
    if not by_seed:
        raise ValueError("sweep seeds: need the trials of at least one seed")
    tables = list(by_seed.values())
    names = tables[0].column_names
    out, offset = [], 0
    for seed, t in by_seed.items():
        if t.column_names != names:
            raise ValueError(f"sweep seed {seed}: its trials have other columns than the first's")
        maps = t.column("map_index").to_numpy(zero_copy_only=False).astype(np.int64)
        i = names.index("map_index")
        out.append(t.set_column(i, "map_index", pa.array(maps + offset, type=pa.int64())))
        offset += int(maps.max()) + 1 if maps.size else 0
    return pa.concat_tables(out)


def claims_over_seeds(
    by_seed: Mapping[int, pa.Table], per_seed: Mapping[int, Mapping[str, str]] | None = None
) -> list[SeedVerdicts]:
    """Claims (a)-(e) on each sweep seed's trials (on the thesis's axis already, e.g.
    :func:`~modarb.analysis.run.on_thesis_axis`) and on all of them together.
    ``per_seed``: verdicts already checked on some seeds' trials (seed -> claim key ->
    verdict), which are not checked again."""
    known = dict(per_seed or {})
    verdicts = {
        seed: dict(known[seed]) if seed in known else {c.key: c.verdict for c in check_claims(t)}
        for seed, t in by_seed.items()
    }
    return [
        SeedVerdicts(
            key=c.key,
            title=c.title,
            per_seed={seed: v[c.key] for seed, v in verdicts.items()},
            combined=c.verdict,
        )
        for c in check_claims(pooled_trials(by_seed))
    ]


def seed_rows(label: str, verdicts: list[SeedVerdicts]) -> list[list[str]]:
    """Table rows: the run's label, the claim, each seed's verdict, the combined verdict and
    whether it is seed-sensitive."""
    return [
        [
            label,
            f"({v.key}) {v.title}",
            *v.per_seed.values(),
            v.combined,
            "yes" if v.seed_sensitive else "no",
        ]
        for v in verdicts
    ]


__all__ = ["SeedVerdicts", "claims_over_seeds", "pooled_trials", "seed_rows"]
