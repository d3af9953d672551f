"""Negotiated W-learning (Humphrys 1997, section 8.4), computed from the Q tables.

No W is stored: the strengths are worked out afresh at every step by a negotiation.

1. A leader ``k`` is drawn uniformly among the instances, with ``W_k = 0``; it proposes its
   greedy action ``a_k``.
2. Every other instance ``i`` states what it would lose if ``a_k`` were taken:
   ``W_i = max_a Q_i(s_i, a) - Q_i(s_i, a_k)``.
3. If the largest of these exceeds ``W_k``, that instance (ties uniform) becomes the leader
   with ``W_k`` set to its loss, and proposes its own greedy action; go to 2. Otherwise the
   leader's action is taken.

``W_k`` strictly increases and takes one of finitely many values, so the negotiation ends
(it usually takes one to three rounds). Greedy ties are broken uniformly at random.

The per-state strength it reads (``WEIGHTS``) is ``max_a Q``, the value every loss is taken
from. Engine path: :func:`prepare` summarises the obstacles of an agent cell once (per
action: their largest loss, how many reach it, the first), and :func:`decide` negotiates on
that summary, the predator and the prizes, in the canonical order (obstacles, predator,
prizes), making :func:`negotiate`'s draws.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from modarb.arbitration.explain import marked
from modarb.domain.rng import TIE_UNIFORM, argmax_random_tie, draw_tied, randint

NAME = "negotiated-w"
DEFAULT_TAU = 0.0
FIXED_TAU = True
SUMMARY = "a leader proposes; the instance that would lose most (W) takes over, until none objects"
SINGLE_DECIDER = True
WEIGHTS = "max_q"


@njit(cache=True)
def negotiate(
    q: np.ndarray, top: np.ndarray, n: int, rng: np.ndarray, loss: np.ndarray
) -> tuple[int, int, float]:
    """``(action, leader, W_leader)`` of the negotiation over rows ``q[:n]`` (``n >= 1``)
    whose largest values are ``top[:n]`` (:func:`row_max`); ``loss`` is ``float64[>= n]``
    scratch."""
    k = randint(rng, n) if n > 1 else 0
    wk = 0.0
    a = argmax_random_tie(q[k], rng)
    while n > 1:
        for i in range(n):
            loss[i] = -np.inf if i == k else top[i] - q[i, a]
        j = argmax_random_tie(loss[:n], rng)
        if not loss[j] > wk:
            break
        k = j
        wk = loss[j]
        a = argmax_random_tie(q[k], rng)
    return a, k, wk


@njit(cache=True, inline="always")
def row_max(row: np.ndarray) -> float:
    """The largest of a Q row's four values."""
    best = row[0]
    for b in range(1, 4):
        if row[b] > best:
            best = row[b]
    return best


@njit(cache=True)
def choose(q, w, n, tau, rng, trace, ap, order) -> int:
    """Action from per-instance Q rows ``q[:n]`` (weights, rules and ``order`` unused; with
    no instance all four actions tie).

    ``trace`` (``float64[n + 4]``) receives the final leader's action at its index and -1
    elsewhere, then the leader's ``W`` at the chosen action (0 elsewhere).
    """
    if n == 0:
        for b in range(4):
            trace[b] = 0.0
        return argmax_random_tie(np.zeros(4), rng)
    loss = np.empty(max(n, 1))
    top = np.empty(max(n, 1))
    for i in range(n):
        top[i] = row_max(q[i])
    a, k, wk = negotiate(q, top, n, rng, loss)
    for i in range(n + 4):
        trace[i] = -1.0 if i < n else 0.0
    trace[k] = a
    trace[n + a] = wk
    return a


@njit(cache=True, inline="always")
def prepare(t, obs_rows, n_obs, field, slot) -> int:
    """For one agent cell: ``slot[:count]`` = the seen obstacles' table rows, in order, and
    per action ``a`` what they would lose if ``a`` were taken, ``max Q - Q[a]`` (``t.W`` is
    max Q): ``field[a]`` the largest loss (-inf without obstacles), ``field[4 + a]`` how many
    reach it and ``field[8 + a]`` the first of them (its index in ``slot``)."""
    Q = t.Q
    W = t.W
    for a in range(4):
        field[a] = -np.inf
        field[4 + a] = 0.0
        field[8 + a] = 0.0
    for j in range(n_obs):
        r = obs_rows[j]
        slot[j] = r
        for a in range(4):
            loss = W[0, r] - Q[0, r, a]
            if loss > field[a]:
                field[a] = loss
                field[4 + a] = 1.0
                field[8 + a] = j
            elif loss == field[a]:
                field[4 + a] += 1.0
    return n_obs


@njit(cache=True, inline="always")
def _row(slot, count, pred_row, prize_rows, has_pred, i) -> tuple[int, int]:
    """``(class, table row)`` of instance ``i`` in the canonical order."""
    if i < count:
        return 0, slot[i]
    if has_pred and i == count:
        return 1, pred_row
    return 2, prize_rows[i - count - has_pred]


@njit(cache=True, inline="always")
def decide(t, field, slot, count, pred_row, prize_rows, n_prize, rng, buf, work) -> int:
    """The decision of :func:`choose` (``pred_row < 0``: no predator instance), same draws.

    ``t.W`` is each state's max Q. Every round takes the largest loss from the cell's
    obstacle summary (:func:`prepare`) and the predator's and prizes' losses; the instances
    are scanned again only to find the one a uniform tie draws. The leader's own loss is 0
    (its greedy action holds its max Q), so it can be counted: when the largest loss is
    above 0 the leader is not among the tied, and when it is 0 every instance ties at 0 and
    :func:`negotiate`'s draw among the ``n - 1`` others is made (no one objects)."""
    Q = t.Q
    W = t.W
    has_pred = 1 if pred_row >= 0 else 0
    n = count + has_pred + n_prize
    if n == 0:
        for b in range(4):
            buf[b] = 0.0
        return argmax_random_tie(buf, rng)
    k = randint(rng, n) if n > 1 else 0
    wk = 0.0
    while True:
        c, r = _row(slot, count, pred_row, prize_rows, has_pred, k)
        a = t.G[c, r]
        if a < 0:  # tied greedy actions: negotiate's uniform draw, from the state's list
            a = draw_tied(t.T[c, r], rng, TIE_UNIFORM)
        if n == 1:
            return a
        best = field[a]
        ties = int(field[4 + a])
        first = int(field[8 + a])
        if has_pred:
            loss = W[1, pred_row] - Q[1, pred_row, a]
            if loss > best:
                best = loss
                ties = 1
                first = count
            elif loss == best:
                ties += 1
        for i in range(n_prize):
            r = prize_rows[i]
            loss = W[2, r] - Q[2, r, a]
            if loss > best:
                best = loss
                ties = 1
                first = count + has_pred + i
            elif loss == best:
                ties += 1
        if best == 0.0:  # all tie at 0: the draw among the others, then no objection
            if n > 2:
                randint(rng, n - 1)
            return a
        j = first
        if ties > 1:
            kk = randint(rng, ties)
            j = _tied(t, slot, count, pred_row, prize_rows, has_pred, n, a, best, first, kk)
        if not best > wk:
            return a
        k = j
        wk = best


@njit(cache=True)
def _tied(t, slot, count, pred_row, prize_rows, has_pred, n, a, best, first, kk) -> int:
    """Index of the ``kk``-th instance (from 0, canonical order, from ``first`` on) whose
    loss under action ``a`` is ``best``."""
    for i in range(first, n):
        c, r = _row(slot, count, pred_row, prize_rows, has_pred, i)
        if t.W[c, r] - t.Q[c, r, a] == best:
            if kk == 0:
                return i
            kk -= 1
    return n - 1  # unreachable


def explain(advice, w, trace, action, mode) -> tuple[str, str]:
    """Label and sentence of a decision (:mod:`modarb.arbitration.explain`)."""
    k = marked(trace, len(advice))
    if k is None:
        return "leader's W", "no instance is in sight: all four actions tie"
    n = len(advice)
    return "leader's W", (
        f"after negotiation {advice[k].cls} at {advice[k].position} leads with W "
        f"{trace[n + action]:.3f}; no other instance would lose more"
    )
