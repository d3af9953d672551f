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
def negotiate(q: np.ndarray, n: int, rng: np.ndarray, loss: np.ndarray) -> tuple[int, int, float]:
    """``(action, leader, W_leader)`` of the negotiation over rows ``q[:n]`` (``n >= 1``);
    ``loss`` is ``float64[>= n]`` scratch."""
    k = randint(rng, n) if n > 1 else 0
    wk = 0.0
    a = argmax_random_tie(q[k], rng)
    while n > 1:
        for i in range(n):
            if i == k:
                loss[i] = -np.inf
            else:
                best = q[i, 0]
                for b in range(1, 4):
                    if q[i, b] > best:
                        best = q[i, b]
                loss[i] = best - q[i, a]
        j = argmax_random_tie(loss[:n], rng)
        if not loss[j] > wk:
            break
        k = j
        wk = loss[j]
        a = argmax_random_tie(q[k], rng)
    return a, k, wk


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
    a, k, wk = negotiate(q, n, rng, loss)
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
    Q = t.Q
    has_pred = 1 if pred_row >= 0 else 0
    n = count + has_pred + n_prize
    if n == 0:
        for b in range(4):
            buf[b] = 0.0
        return argmax_random_tie(buf, rng)
    q = work[: 4 * n].reshape((n, 4))
    for j in range(count):
        for b in range(4):
            q[j, b] = Q[0, slot[j], b]
    if has_pred:
        for b in range(4):
            q[count, b] = Q[1, pred_row, b]
    for i in range(n_prize):
        for b in range(4):
            q[count + has_pred + i, b] = Q[2, prize_rows[i], b]
    a, _, _ = negotiate(q, n, rng, work[4 * n : 5 * n])
    return a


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
