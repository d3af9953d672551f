"""The core generator: streams, uniform draws and the one tie-breaking argmax."""

import numpy as np
import pytest

from modarb.domain.rng import (
    MAX_SEED,
    STREAM_AGENT,
    STREAM_TRAIN,
    STREAM_WORLD,
    TIE_COIN,
    TIE_UNIFORM,
    argmax4_tie,
    argmax_random_tie,
    argmax_tie,
    check_seed,
    draw_tied,
    greedy_sets,
    new_rng,
    randint,
    sample_softmax,
    softmax4,
    spawn_seeds,
    spawn_seeds_many,
    stream_state,
    uniform,
)

N = 40_000


def six_se(p: float, n: int = N) -> float:
    """Six standard errors of a frequency with probability ``p`` over ``n`` draws."""
    return 6.0 * (p * (1.0 - p) / n) ** 0.5


def test_new_rng_is_a_pure_function_of_seed_and_stream():
    a, b = new_rng(7, STREAM_WORLD), new_rng(7, STREAM_WORLD)
    assert a.dtype == np.uint64 and a.shape == (1,)
    assert [uniform(a) for _ in range(20)] == [uniform(b) for _ in range(20)]


def test_streams_and_seeds_start_apart():
    starts = {int(stream_state(s, k)) for s in range(50) for k in range(3)}
    assert len(starts) == 150
    assert len({STREAM_WORLD, STREAM_AGENT, STREAM_TRAIN}) == 3


def test_uniform_is_in_unit_interval_with_mean_one_half():
    rng = new_rng(1, STREAM_WORLD)
    u = np.array([uniform(rng) for _ in range(N)])
    assert u.min() >= 0.0 and u.max() < 1.0
    assert abs(u.mean() - 0.5) < 6.0 * (1.0 / 12.0 / N) ** 0.5


def test_randint_covers_its_range_uniformly():
    rng = new_rng(2, STREAM_WORLD)
    k = np.array([randint(rng, 5) for _ in range(N)])
    assert k.min() == 0 and k.max() == 4
    freq = np.bincount(k, minlength=5) / N
    assert np.all(np.abs(freq - 0.2) < six_se(0.2))


def test_argmax_with_a_unique_best_consumes_no_randomness():
    rng = new_rng(3, STREAM_WORLD)
    before = rng.copy()
    assert argmax_random_tie(np.array([1.0, 5.0, 2.0, -1.0]), rng) == 1
    assert rng[0] == before[0]


def test_argmax_breaks_ties_uniformly_among_the_best_only():
    rng = new_rng(4, STREAM_WORLD)
    values = np.array([3.0, 1.0, 3.0, 3.0])
    picks = np.array([argmax_random_tie(values, rng) for _ in range(N)])
    freq = np.bincount(picks, minlength=4) / N
    assert freq[1] == 0.0
    assert np.all(np.abs(freq[[0, 2, 3]] - 1.0 / 3.0) < six_se(1.0 / 3.0))


def test_sample_softmax_matches_its_probabilities():
    rng = new_rng(5, STREAM_AGENT)
    values = np.array([1.0, 0.0, -1.0, 1.0])
    tau = 0.7
    p = np.exp(values / tau) / np.exp(values / tau).sum()
    # sample_softmax overwrites its argument, so each draw gets a fresh copy.
    picks = np.array([sample_softmax(values.copy(), tau, rng) for _ in range(N)])
    freq = np.bincount(picks, minlength=4) / N
    for i in range(4):
        assert abs(freq[i] - p[i]) < six_se(p[i])


@pytest.mark.parametrize("bad", [-1, MAX_SEED + 1, 1.5, "3", True, None])
def test_bad_seeds_raise_naming_the_field(bad):
    with pytest.raises(ValueError, match="seed"):
        check_seed(bad)
    with pytest.raises(ValueError, match="seed"):
        new_rng(bad, STREAM_WORLD)


def test_extreme_seeds_are_accepted():
    assert check_seed(0) == 0
    assert check_seed(np.int64(MAX_SEED)) == MAX_SEED
    new_rng(MAX_SEED, STREAM_WORLD)


@pytest.mark.parametrize("root", [0, 1, 12345, 2**32, 2**40 + 7, 2**63 - 1])
@pytest.mark.parametrize("width", [1, 2, 3, 5])
def test_spawn_seeds_many_equals_spawn_seeds_row_by_row(root, width):
    rng = np.random.default_rng(root % 1000 + width)
    keys = rng.integers(0, 2**32, size=(150, width))
    keys[:3] = 0
    keys[3] = 2**32 - 1
    want = [spawn_seeds(root, tuple(int(x) for x in row))[0] for row in keys]
    np.testing.assert_array_equal(spawn_seeds_many(root, keys), want)


def test_spawn_seeds_many_refuses_keys_outside_uint32():
    with pytest.raises(ValueError, match="keys must be a 2-D array of integers in"):
        spawn_seeds_many(0, np.array([[2**32]]))
    with pytest.raises(ValueError, match="keys must be"):
        spawn_seeds_many(0, np.array([1, 2]))
    with pytest.raises(ValueError, match="root_seed must be an integer"):
        spawn_seeds_many(-1, np.zeros((1, 1), np.int64))


def test_softmax4_is_sample_softmax_on_four_values():
    gen = np.random.default_rng(0)
    for _ in range(5000):
        v = gen.normal(size=4) * gen.choice([1e-3, 1.0, 30.0, 1e3])
        if gen.random() < 0.3:  # ties with the maximum
            v[gen.integers(4)] = v.max()
        tau = float(gen.choice([0.05, 1.0, 5.0]))
        seed = int(gen.integers(0, 2**62))
        a = softmax4(v[0], v[1], v[2], v[3], tau, new_rng(seed, STREAM_AGENT))
        rng = new_rng(seed, STREAM_AGENT)
        assert a == sample_softmax(v.copy(), tau, rng)


def _rows_with_ties(gen: np.random.Generator, n: int) -> np.ndarray:
    """``n`` rows of four values, drawn from a few levels so that ties are common."""
    return gen.choice([-10.0, -1.0, 0.0, -0.0, 2.5, 7.0], size=(n, 4))


def test_greedy_sets_list_the_largest_entries_in_order():
    q = np.array([[1.0, 3.0, 3.0, 0.0], [5.0, 0.0, 0.0, 0.0], [2.0, 2.0, 2.0, 2.0]])
    assert greedy_sets(q).tolist() == [[2, 1, 2, -1, -1], [1, 0, -1, -1, -1], [4, 0, 1, 2, 3]]
    gen = np.random.default_rng(3)
    q = _rows_with_ties(gen, 2000).reshape(10, 200, 4)
    sets = greedy_sets(q)
    assert sets.shape == (10, 200, 5)
    for row, s in zip(q.reshape(-1, 4), sets.reshape(-1, 5), strict=True):
        assert s[1 : 1 + s[0]].tolist() == np.flatnonzero(row == row.max()).tolist()
        assert (s[1 + s[0] :] == -1).all()


@pytest.mark.parametrize("rule", [TIE_UNIFORM, TIE_COIN])
def test_draw_tied_is_argmax_tie_without_the_row(rule):
    gen = np.random.default_rng(4)
    q = _rows_with_ties(gen, 4000)
    sets = greedy_sets(q)
    drawn = 0
    for row, s in zip(q, sets, strict=True):
        if s[0] < 2:
            continue
        seed = int(gen.integers(0, 2**62))
        a, b = new_rng(seed, STREAM_AGENT), new_rng(seed, STREAM_AGENT)
        assert draw_tied(s, a, rule) == argmax_tie(row, b, rule)
        assert a[0] == b[0]  # the same draws
        drawn += 1
    assert drawn > 1000


@pytest.mark.parametrize("rule", [TIE_UNIFORM, TIE_COIN])
def test_argmax4_tie_is_argmax_tie_on_four_values(rule):
    gen = np.random.default_rng(5)
    rows = np.concatenate([_rows_with_ties(gen, 3000), gen.normal(size=(3000, 4))])
    for row in rows:
        seed = int(gen.integers(0, 2**62))
        a, b = new_rng(seed, STREAM_AGENT), new_rng(seed, STREAM_AGENT)
        buf = np.zeros(4)
        assert argmax4_tie(row[0], row[1], row[2], row[3], a, rule, buf) == argmax_tie(
            row.copy(), b, rule
        )
        assert a[0] == b[0]
