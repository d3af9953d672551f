"""Each arbitrator's formula on hand-made Q rows, including ties."""

import numpy as np
import pytest

from modarb.arbitration import (
    ARBITRATORS,
    check_tau,
    combination,
    get_arbitrator,
    selection,
    voting,
)
from modarb.arbitration.rules import AGENT_RULES
from modarb.domain.rng import new_rng

STD = AGENT_RULES["standard"].params()
UP, DOWN, LEFT, RIGHT = range(4)


def rows(*qs):
    q = np.array(qs, dtype=np.float64)
    return q, q.std(axis=1)


def pick(fn, q, w, tau, rng):
    return fn(q, w, len(w), tau, rng, np.empty(len(w) + 4), STD, np.arange(len(w)))


def freq(fn, q, w, tau, n=20000, seed=0):
    rng = new_rng(seed, 1)
    counts = np.zeros(4)
    for _ in range(n):
        counts[pick(fn, q, w, tau, rng)] += 1
    return counts / n


def test_combination_greedy_takes_argmax_of_the_sum():
    # Instance 1 prefers Up strongly, instance 2 Right mildly; the sum prefers Up.
    q, w = rows([5, 0, 0, 0], [0, 0, 0, 3], [0, 1, 0, 1])
    assert pick(combination.choose, q, w, 0.0, new_rng(0, 1)) == UP


def test_combination_softmax_matches_its_probabilities():
    q, w = rows([1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.5])
    total = q.sum(axis=0)
    for tau in (1.0, 2.0):
        p = np.exp(total / tau) / np.exp(total / tau).sum()
        f = freq(combination.choose, q, w, tau)
        se = np.sqrt(p * (1 - p) / 20000)
        assert np.all(np.abs(f - p) < 6 * se), (tau, f, p)


def test_combination_greedy_tie_is_uniform():
    q, w = rows([1, 0, 0, 1])
    f = freq(combination.choose, q, w, 0.0)
    assert f[DOWN] == 0 and f[LEFT] == 0
    assert abs(f[UP] - 0.5) < 6 * np.sqrt(0.25 / 20000)


def test_selection_obeys_the_instance_of_highest_weight():
    # [10, 10, 10, 10] is indifferent (weight 0); [0, 1, 0, 0] wins (thesis Chapter 4, 2).
    q, w = rows([10, 10, 10, 10], [0, 1, 0, 0], [0, 0, 0.2, 0])
    assert w[0] == 0
    assert pick(selection.choose, q, w, 0.0, new_rng(0, 1)) == DOWN


def test_selection_ties_between_instances_are_uniform():
    # Two instances with equal weight and different greedy actions.
    q, w = rows([0, 0, 0, 4], [4, 0, 0, 0])
    assert w[0] == w[1]
    f = freq(selection.choose, q, w, 0.0)
    assert f[DOWN] == 0 and f[LEFT] == 0
    assert abs(f[RIGHT] - 0.5) < 6 * np.sqrt(0.25 / 20000)


def test_voting_weighted_votes_win_over_head_count():
    # Two light voters for Left are outweighed by one heavy voter for Up.
    q, w = rows([10, 0, 0, 0], [0, 0, 1, 0], [0, 0, 1, 0])
    assert w[0] > w[1] + w[2]
    assert pick(voting.choose, q, w, 0.0, new_rng(0, 1)) == UP
    # Three light voters for Left outweigh it when their weights add up to more.
    q, w = rows([2, 0, 0, 0], [0, 0, 1.5, 0], [0, 0, 1.5, 0])
    assert w[1] + w[2] > w[0]
    assert pick(voting.choose, q, w, 0.0, new_rng(0, 1)) == LEFT


def test_voting_indifferent_instance_casts_no_vote_and_split_voter_is_random():
    # Instance 0 is flat (weight 0); instance 1 ties Up and Down, so it votes for each
    # half of the time.
    q, w = rows([3, 3, 3, 3], [1, 1, 0, 0])
    f = freq(voting.choose, q, w, 0.0)
    assert f[LEFT] == 0 and f[RIGHT] == 0
    assert abs(f[UP] - 0.5) < 6 * np.sqrt(0.25 / 20000)


def test_voting_softmax_over_totals():
    q, w = rows([2, 0, 0, 0], [0, 0, 0, 1])
    votes = np.array([w[0], 0, 0, w[1]])
    p = np.exp(votes) / np.exp(votes).sum()
    f = freq(voting.choose, q, w, 1.0)
    assert np.all(np.abs(f - p) < 6 * np.sqrt(p * (1 - p) / 20000))


def test_registry_and_errors():
    assert list(ARBITRATORS) == [
        "combination",
        "selection",
        "voting",
        "greatest-mass",
        "top-q",
        "negotiated-w",
        "w-learning",
    ]
    # Engine ids: greatest-mass runs combination's code, top-q and w-learning selection's.
    assert [a.kind for a in ARBITRATORS.values()] == [0, 1, 2, 0, 1, 3, 1]
    with pytest.raises(ValueError, match="arbitrator must be one of combination"):
        get_arbitrator("majority")
    for bad in (-1.0, float("nan"), "1", True):
        with pytest.raises(ValueError, match="tau"):
            check_tau(bad)
    assert check_tau(0) == 0.0


def test_trace_records_votes_and_totals():
    q, w = rows([10, 0, 0, 0], [0, 0, 1, 0], [3, 3, 3, 3])
    trace = np.empty(7)
    a = voting.choose(q, w, 3, 0.0, new_rng(0, 1), trace, STD, np.arange(3))
    assert a == UP
    assert list(trace[:3]) == [UP, LEFT, -1]
    np.testing.assert_allclose(trace[3:], [w[0], 0, w[1], 0])
    a = selection.choose(q, w, 3, 0.0, new_rng(0, 1), trace, STD, np.arange(3))
    assert list(trace[:3]) == [UP, -1, -1] and trace[3 + UP] == w[0]
    combination.choose(q, w, 3, 0.0, new_rng(0, 1), trace, STD, np.arange(3))
    np.testing.assert_allclose(trace[3:], q.sum(axis=0))
