"""The literature's arbitrators (greatest-mass, top-q, negotiated-w, w-learning) on
hand-made Q rows, including ties, and W-learning's update worked out by hand."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from modarb.arbitration import get_arbitrator, greatest_mass, negotiated_w, top_q, w_learning
from modarb.arbitration.rules import AGENT_RULES
from modarb.domain.rng import new_rng
from modarb.engine.intask import w_loss, w_update

STD = AGENT_RULES["standard"].params()
UP, DOWN, LEFT, RIGHT = range(4)


def q_rows(*qs):
    return np.array(qs, dtype=np.float64)


def pick(fn, q, w, rng, trace=None):
    trace = np.empty(len(q) + 4) if trace is None else trace
    return fn(q, w, len(q), 0.0, rng, trace, STD, np.arange(len(q)))


def freq(fn, q, w, n=20000, seed=0):
    rng = new_rng(seed, 1)
    counts = np.zeros(4)
    for _ in range(n):
        counts[pick(fn, q, w, rng)] += 1
    return counts / n


def test_greatest_mass_is_the_argmax_of_the_sum_with_uniform_ties():
    q = q_rows([5, 0, 0, 0], [0, 0, 0, 3], [0, 1, 0, 1])
    assert pick(greatest_mass.choose, q, np.zeros(3), new_rng(0, 1)) == UP
    q = q_rows([2, 0, 0, 1], [0, 0, 0, 1])  # sums 2, 0, 0, 2: Up and Right tie
    f = freq(greatest_mass.choose, q, np.zeros(2))
    assert f[DOWN] == 0 and f[LEFT] == 0
    assert abs(f[UP] - 0.5) < 6 * np.sqrt(0.25 / 20000)


def test_top_q_follows_the_single_largest_q_value():
    # The sum prefers Up (6 vs 5), but the largest single value is instance 1's Right.
    q = q_rows([4, 0, 0, 0], [2, 0, 0, 5], [0, 0, 0, 0])
    w = q.max(axis=1)
    assert pick(top_q.choose, q, w, new_rng(0, 1)) == RIGHT
    # Two instances share the top value 3: each wins half the time.
    q = q_rows([3, 0, 0, 0], [0, 0, 3, 0])
    f = freq(top_q.choose, q, q.max(axis=1))
    assert f[DOWN] == 0 and f[RIGHT] == 0
    assert abs(f[UP] - 0.5) < 6 * np.sqrt(0.25 / 20000)


def test_negotiated_w_by_hand():
    # A wants Up (10), B wants Down (9). Whoever leads, A would lose 10 under Down and B
    # only 9 under Up: the negotiation ends with Up.
    q = q_rows([10, 0, 0, 0], [0, 9, 0, 0])
    f = freq(negotiated_w.choose, q, np.zeros(2), n=2000)
    assert f[UP] == 1.0
    # A: Up 5, Down 4; B: Down 4, Left 5. Leader A proposes Up: B loses 5 > 0 and leads
    # with W 5, proposes Left: A loses 5, not more than 5, so Left. Leader B first gives Up
    # by the same steps. Never the compromise Down that greatest-mass takes (sum 8).
    q = q_rows([5, 4, 0, 0], [0, 4, 5, 0])
    assert pick(greatest_mass.choose, q, np.zeros(2), new_rng(0, 1)) == DOWN
    f = freq(negotiated_w.choose, q, np.zeros(2))
    assert f[DOWN] == 0 and f[RIGHT] == 0
    assert abs(f[UP] - 0.5) < 6 * np.sqrt(0.25 / 20000)  # the first leader is uniform


def test_negotiated_w_trace_names_the_leader_and_its_w():
    q = q_rows([10, 0, 0, 0], [0, 9, 0, 0], [1, 1, 1, 1])
    trace = np.empty(7)
    for seed in range(20):
        a = pick(negotiated_w.choose, q, np.zeros(3), new_rng(seed, 1), trace)
        assert a == UP
        # Whoever leads first, A ends as leader with W 10 (what it loses under Down); the
        # indifferent third instance never objects (it loses 0).
        assert list(trace[:3]) == [UP, -1, -1]
        assert trace[3 + UP] == 10.0


def test_negotiated_w_single_instance_takes_its_greedy_action():
    q = q_rows([0, 0, 7, 0])
    assert pick(negotiated_w.choose, q, np.zeros(1), new_rng(0, 1)) == LEFT


def test_w_learning_runs_selection_on_learned_w():
    q = q_rows([9, 0, 0, 0], [0, 0, 0, 1])
    learned = np.array([0.5, 2.0])  # instance 1 has the larger W despite smaller Q
    assert pick(w_learning.choose, q, learned, new_rng(0, 1)) == RIGHT


def test_w_learning_update_on_a_two_instance_example_by_hand():
    # Instance 0 won and moved the agent; instance 1 (a prize, gamma 0.7) was not obeyed.
    # Its best value in x was 8; after the step it got r = 0 and its best value in y is 5,
    # so it lost 8 - (0 + 0.7 * 5) = 4.5.
    q1_x = np.array([8.0, 1.0, 2.0, 3.0])
    q1_y = np.array([5.0, 0.0, 4.0, 1.0])
    loss = w_loss(q1_x, 0.0, 0.7, q1_y, False)
    assert loss == pytest.approx(4.5)
    # Had the step ended its episode (the prize taken with r = 10): 8 - 10 = -2.
    assert w_loss(q1_x, 10.0, 0.7, q1_y, True) == pytest.approx(-2.0)
    w = np.array([0.0, 0.0])
    visits = np.zeros(2, dtype=np.int64)
    w_update(w, visits, 1, loss, 0.1)  # first visit: step 1 -> W = 4.5
    assert w[1] == pytest.approx(4.5) and visits[1] == 1
    w_update(w, visits, 1, 1.5, 0.1)  # second: step 1/2 -> (4.5 + 1.5) / 2 = 3.0
    assert w[1] == pytest.approx(3.0)
    for _ in range(18):
        w_update(w, visits, 1, 3.0, 0.1)
    w_update(w, visits, 1, 13.0, 0.1)  # 21st visit: 1/21 < 0.1, so step 0.1 -> 3 + 1 = 4
    assert w[1] == pytest.approx(4.0) and w[0] == 0.0


def test_fixed_temperature_and_missing_w_are_refused(modules5):
    with pytest.raises(ValueError, match="tau of arbitrator 'greatest-mass' is fixed at 0"):
        get_arbitrator("greatest-mass").tau(1.0)
    assert get_arbitrator("negotiated-w").tau(None) == 0.0
    with pytest.raises(ValueError, match="run 'modarb wlearn'"):
        get_arbitrator("w-learning").weights(modules5, "prize")
    assert not get_arbitrator("w-learning").ready(modules5)
    assert get_arbitrator("top-q").ready(modules5)


@settings(max_examples=200, deadline=None)
@given(
    st.lists(
        st.lists(st.integers(-20, 20).map(float), min_size=4, max_size=4), min_size=1, max_size=8
    ),
    st.integers(0, 2**32),
)
def test_winner_takes_all_arbitrators_take_some_instances_greedy_action(rows_, seed):
    q = q_rows(*rows_)
    greedy = {a for row in q for a in np.flatnonzero(row == row.max())}
    rng = new_rng(seed, 1)
    for fn, w in (
        (top_q.choose, q.max(axis=1)),
        (negotiated_w.choose, np.zeros(len(q))),
        (w_learning.choose, np.arange(len(q), dtype=np.float64)),
    ):
        assert pick(fn, q, w, rng) in greedy
    total = q.sum(axis=0)
    assert total[pick(greatest_mass.choose, q, np.zeros(len(q)), rng)] == total.max()
