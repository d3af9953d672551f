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

Engine path: the instances' Q rows are gathered per step in the canonical order (obstacles
of the agent's cell, listed once per cell by :func:`prepare`, then predator and prizes) and
the same :func:`negotiate` runs on them, so both paths make the same draws.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from modarb.arbitration.explain import marked
from modarb.domain.rng import argmax_random_tie, randint

NAME = "negotiated-w"
DEFAULT_TAU = 0.0
FIXED_TAU = True
SUMMARY = "a leader proposes; the instance that would lose most (W) takes over, until none objects"
SINGLE_DECIDER = True
WEIGHTS = "std"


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
    """For one agent cell: ``slot[:count]`` = the seen obstacles' table rows, in order."""
    for j in range(n_obs):
        slot[j] = obs_rows[j]
    return n_obs


@njit(cache=True, inline="always")
def decide(t, field, slot, count, pred_row, prize_rows, n_prize, rng, buf, work) -> int:
    """The decision of :func:`choose`, on the rows gathered in the canonical order
    (``pred_row < 0``: no predator instance) into ``work``."""
    has_pred = 1 if pred_row >= 0 else 0
    n = count + has_pred + n_prize
    if n == 0:
        for b in range(4):
            buf[b] = 0.0
        return argmax_random_tie(buf, rng)
    q = work[: 4 * n].reshape((n, 4))
    top = work[5 * n : 6 * n]
    for j in range(count):
        _gather(t, 0, slot[j], q[j], top, j)
    if has_pred:
        _gather(t, 1, pred_row, q[count], top, count)
    for i in range(n_prize):
        _gather(t, 2, prize_rows[i], q[count + has_pred + i], top, count + has_pred + i)
    a, _, _ = negotiate(q, top, n, rng, work[4 * n : 5 * n])
    return a


@njit(cache=True, inline="always")
def _gather(t, k, r, dest, top, i) -> None:
    """Copy ``Q[k, r]`` into ``dest`` and its largest value into ``top[i]``: read at the
    greedy action ``G[k, r]`` when that is unique (the same value :func:`row_max` finds)."""
    Q = t.Q
    for b in range(4):
        dest[b] = Q[k, r, b]
    g = t.G[k, r]
    top[i] = Q[k, r, g] if g >= 0 else row_max(Q[k, r])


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
