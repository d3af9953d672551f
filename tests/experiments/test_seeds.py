"""Trial seeds: a function of (root seed, setting indices, map index) only."""

import numpy as np
import pytest

from modarb.experiments import trial_seed, trial_seeds


def test_seeds_follow_the_documented_rule():
    s = trial_seeds(42, 2, 3, 4)
    assert s.shape == (2, 3, 4) and s.dtype == np.int64
    for i, j, k in [(0, 0, 0), (1, 2, 3), (0, 1, 2)]:
        ss = np.random.SeedSequence(entropy=42, spawn_key=(i, j, k))
        assert s[i, j, k] == int(ss.generate_state(1, np.uint64)[0] >> np.uint64(1))
        assert s[i, j, k] == trial_seed(42, i, j, k)


def test_seeds_are_in_range_and_distinct():
    s = trial_seeds(0, 11, 11, 30)
    assert (s >= 0).all()
    assert len(np.unique(s)) == s.size


def test_a_bigger_sweep_keeps_the_seeds_of_a_smaller_one():
    np.testing.assert_array_equal(trial_seeds(5, 2, 2, 3), trial_seeds(5, 3, 4, 5)[:2, :2, :3])


def test_the_root_seed_changes_every_seed():
    a, b = trial_seeds(0, 2, 2, 5), trial_seeds(1, 2, 2, 5)
    assert not np.isin(a, b).any()


def test_bad_root_seed():
    with pytest.raises(ValueError, match="seed"):
        trial_seeds(-1, 1, 1, 1)
