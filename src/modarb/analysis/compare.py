"""Paired comparisons of two arbitrators on a trials table.

Every arbitrator of a sweep plays the same maps: the trial ``(p_obstacle, p_chase,
map_index)`` of one arbitrator and of another share a seed, hence a map and a predator start.
Differences are therefore taken pair by pair. A metric that applies to some trials only is
compared on the pairs where it applies to both (steps to succeed: maps both arbitrators
solved; prizes collected in failure: maps both failed), which keeps the pairing at the price
of conditioning on an outcome (see docs/reproduce.md).

* :func:`paired_samples` gives the paired values;
* :func:`pooled_test` runs one paired test over the pairs of a set of settings;
* :func:`compare_settings` runs one paired test per setting and a sign test across settings.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import pyarrow as pa
import pyarrow.compute as pac

from modarb.analysis._memo import derived
from modarb.analysis.metrics import Metric, check_trials
from modarb.analysis.stats import PAIRED_TESTS, PairedTest, sign_test
from modarb.schema import task_difficulty

ALPHA = 0.05
"""Significance level of every test in the report (two-sided)."""

Setting = tuple[float, float]


_KEY_NAMES = ("p_obstacle", "p_chase", "map_index")


def _trial_keys(trials: pa.Table) -> np.ndarray:
    """One int64 per trial, ordered as its ``(p_obstacle, p_chase, map_index)``: the three
    columns' ranks among their distinct values, combined (computed once per table)."""

    def compute() -> np.ndarray:
        key = np.zeros(trials.num_rows, dtype=np.int64)
        for name in _KEY_NAMES:
            values, code = np.unique(
                trials.column(name).to_numpy(zero_copy_only=False), return_inverse=True
            )
            key = key * values.size + code.ravel()
        key.setflags(write=False)
        return key

    return derived(trials, "trial keys", compute)


def _key_text(trials: pa.Table, row: int) -> tuple:
    return tuple(trials.column(name)[int(row)].as_py() for name in _KEY_NAMES)


def _keyed(trials: pa.Table, arbitrator: str) -> tuple[np.ndarray, np.ndarray]:
    """``(rows, keys)``: the rows of ``arbitrator``'s trials and their keys
    (:func:`_trial_keys`), sorted by key; ``ValueError`` for a repeated key."""

    def compute() -> tuple[np.ndarray, np.ndarray]:
        arb = pac.equal(trials.column("arbitrator"), arbitrator)
        rows = np.nonzero(arb.to_numpy(zero_copy_only=False))[0]
        if rows.size == 0:
            have = sorted(set(trials.column("arbitrator").unique().to_pylist()))
            raise ValueError(f"no trials of arbitrator {arbitrator!r}; the table has {have}")
        keys = _trial_keys(trials)[rows]
        order = np.argsort(keys, kind="stable")
        rows, keys = rows[order], keys[order]
        same = np.nonzero(keys[1:] == keys[:-1])[0]
        if same.size:
            key = _key_text(trials, rows[same[0]])
            raise ValueError(
                f"arbitrator {arbitrator!r} has two trials at (p_obstacle, p_chase, "
                f"map_index) = {key}"
            )
        return rows, keys

    return derived(trials, ("keyed", arbitrator), compute)


@dataclass(frozen=True)
class Pairs:
    """Paired values of one metric: ``a[i]`` and ``b[i]`` are the same map, in setting
    ``(p_obstacle[i], p_chase[i])``."""

    a: np.ndarray
    b: np.ndarray
    p_obstacle: np.ndarray
    p_chase: np.ndarray

    def select(self, mask: np.ndarray) -> Pairs:
        return Pairs(self.a[mask], self.b[mask], self.p_obstacle[mask], self.p_chase[mask])


def paired_samples(trials: pa.Table, metric: Metric, a: str, b: str) -> Pairs:
    """The values of ``metric`` for ``a`` and ``b`` on the maps both played and where the
    metric applies to both, in a fixed order (by setting, then map index).

    Raises ``ValueError`` if an arbitrator is absent, or two paired trials have different
    seeds (then they did not play the same map and no paired test is valid).
    """
    check_trials(trials)
    if a == b:
        raise ValueError(f"compare two different arbitrators, got {a!r} twice")
    (rows_a, keys_a), (rows_b, keys_b) = _keyed(trials, a), _keyed(trials, b)
    _, ia, ib = np.intersect1d(keys_a, keys_b, assume_unique=True, return_indices=True)
    ra, rb = rows_a[ia], rows_b[ib]
    seed = trials.column("seed").to_numpy(zero_copy_only=False)
    bad = np.nonzero(seed[ra] != seed[rb])[0]
    if bad.size:
        raise ValueError(
            f"arbitrators {a!r} and {b!r} played different seeds at (p_obstacle, "
            f"p_chase, map_index) = {_key_text(trials, ra[int(bad[0])])}: trials are not paired"
        )
    success = trials.column("success").to_numpy(zero_copy_only=False).astype(bool)
    keep = metric.applies(success[ra]) & metric.applies(success[rb])
    ra, rb = ra[keep], rb[keep]
    col = trials.column(metric.column).to_numpy(zero_copy_only=False)
    dtype = bool if metric.kind == "binary" else np.float64
    po = trials.column("p_obstacle").to_numpy(zero_copy_only=False)
    pc = trials.column("p_chase").to_numpy(zero_copy_only=False)
    return Pairs(
        col[ra].astype(dtype),
        col[rb].astype(dtype),
        po[ra].astype(np.float64),
        pc[ra].astype(np.float64),
    )


def _test(metric: Metric, a: np.ndarray, b: np.ndarray) -> PairedTest:
    return PAIRED_TESTS[metric.kind](a, b)


def _in(pairs: Pairs, settings: Iterable[Setting] | None) -> Pairs:
    if settings is None:
        return pairs
    wanted = {(float(p), float(c)) for p, c in settings}
    want = np.array([complex(p, c) for p, c in wanted], dtype=np.complex128)
    have = np.empty(pairs.a.size, dtype=np.complex128)
    have.real, have.imag = pairs.p_obstacle, pairs.p_chase
    return pairs.select(np.isin(have, want))


def pooled_test(
    trials: pa.Table, metric: Metric, a: str, b: str, settings: Iterable[Setting] | None = None
) -> PairedTest:
    """One paired test (McNemar exact for a rate, Wilcoxon for the rest) over every pair of
    the given settings (all settings if None). ``diff`` is ``a - b`` in the metric's unit."""
    pairs = _in(paired_samples(trials, metric, a, b), settings)
    return _test(metric, pairs.a, pairs.b)


@dataclass(frozen=True)
class SettingsComparison:
    """Arbitrator ``a`` against ``b`` on one metric, setting by setting.

    ``tests`` maps each setting with at least one pair to its paired test. ``a_better`` /
    ``b_better`` count settings where the mean paired difference favours that side (taking
    into account whether higher is better), ``a_significant`` / ``b_significant`` those where
    the per-setting test is also significant at ``alpha`` (not corrected for multiplicity:
    these counts describe, the sign test decides). ``sign_p`` is the two-sided sign test of
    ``a_better`` against ``b_better`` across settings (ties dropped).
    """

    metric: Metric
    a: str
    b: str
    alpha: float
    tests: dict[Setting, PairedTest]

    def _favour(self, t: PairedTest) -> int:
        if t.n == 0 or t.diff == 0.0 or t.diff != t.diff:
            return 0
        return 1 if (t.diff > 0.0) == self.metric.higher_is_better else -1

    @property
    def n_settings(self) -> int:
        return len(self.tests)

    @property
    def a_better(self) -> int:
        return sum(self._favour(t) > 0 for t in self.tests.values())

    @property
    def b_better(self) -> int:
        return sum(self._favour(t) < 0 for t in self.tests.values())

    def significant(self, side: str) -> int:
        """Settings where ``side`` ('a' or 'b') is significantly better."""
        hib = self.metric.higher_is_better
        return sum(t.favours(self.alpha, hib) == side for t in self.tests.values())

    @property
    def a_significant(self) -> int:
        return self.significant("a")

    @property
    def b_significant(self) -> int:
        return self.significant("b")

    @property
    def sign_p(self) -> float:
        return sign_test(self.a_better, self.b_better)

    def favour(self, setting: Setting) -> int:
        """+1 if the setting's mean difference favours ``a``, -1 if ``b``, 0 if tied/untested."""
        t = self.tests.get(setting)
        return 0 if t is None else self._favour(t)

    def table(self) -> pa.Table:
        """One row per tested setting: pairs, means, difference with interval, p-value."""
        keys = sorted(self.tests)
        t = [self.tests[k] for k in keys]
        po = np.asarray([k[0] for k in keys], dtype=np.float64)
        pc = np.asarray([k[1] for k in keys], dtype=np.float64)
        hib = self.metric.higher_is_better
        return pa.table(
            {
                "p_obstacle": po,
                "p_chase": pc,
                "task_difficulty": task_difficulty(po, pc),
                "n_pairs": pa.array([x.n for x in t], pa.int64()),
                f"mean_{self.a}": [x.mean_a for x in t],
                f"mean_{self.b}": [x.mean_b for x in t],
                "diff": [x.diff for x in t],
                "diff_lo": [x.diff_lo for x in t],
                "diff_hi": [x.diff_hi for x in t],
                "p_value": [x.p_value for x in t],
                "significantly_better": pa.array(
                    [
                        {"a": self.a, "b": self.b}.get(x.favours(self.alpha, hib) or "", "")
                        for x in t
                    ],
                    pa.string(),
                ),
            }
        )


def compare_settings(
    trials: pa.Table,
    metric: Metric,
    a: str,
    b: str,
    settings: Iterable[Setting] | None = None,
    alpha: float = ALPHA,
) -> SettingsComparison:
    """Paired test of ``a`` against ``b`` in each setting (restricted to ``settings`` if given);
    settings without a single pair (e.g. steps where the two never both succeeded) are left
    out."""
    pairs = _in(paired_samples(trials, metric, a, b), settings)
    tests: dict[Setting, PairedTest] = {}
    if pairs.a.size:
        po, pc = pairs.p_obstacle, pairs.p_chase
        order = np.lexsort((pc, po))  # by setting, each setting's pairs in their order
        po_s, pc_s = po[order], pc[order]
        new = np.ones(order.size, dtype=bool)
        new[1:] = (po_s[1:] != po_s[:-1]) | (pc_s[1:] != pc_s[:-1])
        starts = np.flatnonzero(new)
        for start, m in zip(starts.tolist(), np.split(order, starts[1:]), strict=True):
            tests[(float(po_s[start]), float(pc_s[start]))] = _test(metric, pairs.a[m], pairs.b[m])
    return SettingsComparison(metric=metric, a=a, b=b, alpha=float(alpha), tests=tests)
