"""Aggregates of Agarwal et al. 2021 against hand-computed values on small arrays, the
bootstrap's resampling scheme, and determinism given the seed."""

import numpy as np
import pytest
from scipy import stats

from modarb.analysis.aggregate import (
    aggregate,
    bootstrap_indices,
    iqm,
    mean_score,
    median_score,
    performance_profile,
    probability_of_improvement,
    success_scores,
)

from .helpers import synthetic_trials

# Two seeds (rows) by four settings (columns).
X = np.array([[0.1, 0.4, 0.6, 0.9], [0.3, 0.4, 0.8, 0.7]])
Y = np.array([[0.2, 0.4, 0.5, 0.9], [0.2, 0.3, 0.9, 0.6]])


def test_mean_median_iqm_by_hand():
    assert mean_score(X) == pytest.approx(4.2 / 8)
    # Per-setting means 0.2, 0.4, 0.7, 0.8: median (0.4 + 0.7) / 2.
    assert median_score(X) == pytest.approx(0.55)
    # Eight values sorted 0.1 0.3 0.4 0.4 0.6 0.7 0.8 0.9: drop two at each end.
    assert iqm(X) == pytest.approx((0.4 + 0.4 + 0.6 + 0.7) / 4)
    assert iqm(X) == pytest.approx(stats.trim_mean(X.ravel(), 0.25))
    # Nine values: floor(9 / 4) = 2 dropped at each end, as scipy does.
    v = np.arange(9.0)
    assert iqm(v) == pytest.approx(4.0) == stats.trim_mean(v, 0.25)


def test_probability_of_improvement_by_hand():
    # Setting by setting, the 4 seed pairs (x_i, y_j): ties count one half.
    # t0: x {.1,.3} y {.2,.2}: .1<.2 twice, .3>.2 twice -> 2/4
    # t1: x {.4,.4} y {.4,.3}: ties 2 (1/2 each), wins 2 -> 3/4
    # t2: x {.6,.8} y {.5,.9}: .6>.5, .6<.9, .8>.5, .8<.9 -> 2/4
    # t3: x {.9,.7} y {.9,.6}: .9=.9, .9>.6, .7<.9, .7>.6 -> 2.5/4
    want = (2 / 4 + 3 / 4 + 2 / 4 + 2.5 / 4) / 4
    assert probability_of_improvement(X, Y) == pytest.approx(want)
    assert probability_of_improvement(Y, X) == pytest.approx(1 - want)
    assert probability_of_improvement(X, X) == pytest.approx(0.5)


def test_performance_profile_by_hand():
    got = performance_profile(X, [0.0, 0.4, 0.41, 0.9, 1.0])
    np.testing.assert_allclose(got, [1.0, 6 / 8, 4 / 8, 1 / 8, 0.0])


def test_bootstrap_indices_resample_what_they_say():
    si, ti = bootstrap_indices(3, 5, "seeds", reps=50, seed=1, n_groups=2)
    assert si.shape == (2, 50, 3, 5) and ti.shape == (50, 3, 5)
    assert (ti == np.arange(5)).all()  # settings fixed: the stratified bootstrap
    assert len(np.unique(si)) == 3 and not (si == np.arange(3)[:, None]).all()
    assert not (si[0] == si[1]).all()  # seeds drawn independently per arbitrator
    si, ti = bootstrap_indices(3, 5, "settings", reps=50, seed=1, n_groups=2)
    assert (si == np.arange(3)[:, None]).all()  # each drawn setting keeps its seeds
    assert (ti == ti[:, :1, :]).all()  # one draw per column, shared by the seeds
    assert not (ti == np.arange(5)).all()
    si, ti = bootstrap_indices(3, 5, "settings+seeds", reps=50, seed=1)
    assert (ti == ti[:, :1, :]).all() and not (si == np.arange(3)[:, None]).all()


def test_probability_of_improvement_interval_is_not_biased_by_seed_pairs():
    """x beats y by 0.2 on its own seed but not across seeds: P(X > Y) = 2/3 on the data,
    and the bootstrap's median stays near it."""
    y = np.array([[0.1], [0.5], [0.9]]) * np.ones((3, 10))
    x = y + 0.2
    a = aggregate({"combination": x, "voting": y}, over="seeds", reps=2000)
    e = a.improvement[("combination", "voting")]
    assert e.value == pytest.approx(2 / 3)
    assert e.lo < e.value < e.hi


def test_one_seed_resampled_over_seeds_has_zero_width():
    a = aggregate({"combination": X[:1], "voting": Y[:1]}, over="seeds", reps=200)
    for d in (a.mean, a.median, a.iqm):
        for e in d.values():
            assert e.lo == e.value == e.hi
    lo, hi = a.profile["combination"][1:]
    np.testing.assert_array_equal(lo, hi)


def test_intervals_contain_the_estimate_and_are_deterministic():
    s = {"combination": X, "voting": Y, "selection": X[::-1] * 0.5}
    a = aggregate(s, reps=300, seed=3)
    b = aggregate(s, reps=300, seed=3)
    c = aggregate(s, reps=300, seed=4)
    assert a.table().equals(b.table())
    assert not a.table().equals(c.table())
    assert a.arbitrators == ("combination", "voting", "selection")
    assert list(a.improvement) == [
        ("combination", "voting"),
        ("combination", "selection"),
        ("voting", "selection"),
    ]
    for d in (a.mean, a.median, a.iqm, a.improvement):
        for e in d.values():
            assert e.lo <= e.value + 1e-12 and e.value <= e.hi + 1e-12
    v, lo, hi = a.profile["voting"]
    assert (lo <= v + 1e-12).all() and (v <= hi + 1e-12).all()
    assert v[0] == 1.0 and np.all(np.diff(v) <= 0)


def test_settings_bootstrap_of_the_mean_matches_scipy():
    """Over settings with one seed, the mean's percentile interval is the plain bootstrap's:
    scipy's, up to Monte Carlo error (tolerance 0.01 at 20,000 replicates)."""
    rng = np.random.default_rng(0)
    x = rng.beta(2, 5, size=40)
    a = aggregate({"combination": x[None, :]}, over="settings", reps=20_000, seed=1)
    ref = stats.bootstrap(
        (x,), np.mean, n_resamples=20_000, method="percentile", random_state=2
    ).confidence_interval
    assert a.mean["combination"].lo == pytest.approx(ref.low, abs=0.01)
    assert a.mean["combination"].hi == pytest.approx(ref.high, abs=0.01)


def test_better_arbitrator_is_ahead_in_every_aggregate():
    rng = np.random.default_rng(5)
    base = rng.uniform(0.1, 0.7, size=(3, 30))
    a = aggregate({"combination": base + 0.2, "voting": base}, reps=500)
    assert a.improvement[("combination", "voting")].lo > 0.7
    assert a.iqm["combination"].lo > a.iqm["voting"].value


def test_bad_input_is_a_clear_error():
    with pytest.raises(ValueError, match="over must be one of"):
        aggregate({"combination": X}, over="maps")
    with pytest.raises(ValueError, match="same seeds and settings"):
        aggregate({"combination": X, "voting": Y[:, :3]})
    with pytest.raises(ValueError, match="finite"):
        aggregate({"combination": np.array([[0.1, np.nan]])})
    with pytest.raises(ValueError, match="confidence"):
        aggregate({"combination": X}, confidence=95)
    with pytest.raises(ValueError, match="reps"):
        aggregate({"combination": X}, reps=0)


def test_success_scores_from_trials_tables():
    t0 = synthetic_trials(maps=10, seed=0)
    t1 = synthetic_trials(maps=10, seed=1)
    s = success_scores([t0, t1])
    assert s.arbitrators == ("combination", "voting")
    assert s.settings == ((0.0, 0.5), (0.0, 1.0), (0.5, 0.5), (0.5, 1.0))
    assert s.values["voting"].shape == (2, 4)
    arb = np.asarray(t1.column("arbitrator").to_pylist())
    po = t1.column("p_obstacle").to_numpy()
    pc = t1.column("p_chase").to_numpy()
    ok = t1.column("success").to_numpy()
    sel = (arb == "voting") & (po == 0.5) & (pc == 0.5)
    assert s.values["voting"][1, 2] == pytest.approx(ok[sel].mean())
    other = synthetic_trials(maps=10, p_chase=(0.5,))
    with pytest.raises(ValueError, match="share a grid"):
        success_scores([t0, other])
    with pytest.raises(ValueError, match="no trials of arbitrator 'selection'"):
        success_scores([t0], arbitrators=("selection",))


def test_distinct_settings_equal_numpy_unique_of_the_stacked_pairs():
    from modarb.analysis.metrics import distinct_settings

    rng = np.random.default_rng(3)
    po = np.round(rng.choice([0.0, 0.05, 0.5, 0.25], size=500), 9)
    pc = np.round(rng.choice([1.0, 0.5, 0.75], size=500), 9)
    keys, inverse = distinct_settings(po, pc)
    want_keys, want_inverse = np.unique(np.stack([po, pc], axis=1), axis=0, return_inverse=True)
    assert np.array_equal(keys, want_keys)
    assert np.array_equal(inverse, want_inverse.ravel())
    assert np.array_equal(keys[inverse], np.stack([po, pc], axis=1))
