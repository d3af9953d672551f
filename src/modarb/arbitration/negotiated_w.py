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

from modarb.domain.rng import argmax_random_tie, randint

NAME = "negotiated-w"
DEFAULT_TAU = 0.0
FIXED_TAU = True
SUMMARY = "a leader proposes; the instance that would lose most (W) takes over, until none objects"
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
def choose(
    q: np.ndarray, w: np.ndarray, n: int, tau: float, rng: np.ndarray, trace: np.ndarray
) -> int:
    """Action from per-instance Q rows ``q[:n]`` (weights unused).

    ``trace`` (``float64[n + 4]``) receives the final leader's action at its index and -1
    elsewhere, then the leader's ``W`` at the chosen action (0 elsewhere).
    """
    loss = np.empty(max(n, 1))
    a, k, wk = negotiate(q, n, rng, loss)
    for i in range(n + 4):
        trace[i] = -1.0 if i < n else 0.0
    trace[k] = a
    trace[n + a] = wk
    return a


@njit(cache=True, inline="always")
def prepare(
    q_obs: np.ndarray, w_obs: np.ndarray, obs_rows: np.ndarray, field: np.ndarray, slot: np.ndarray
) -> int:
    """For one agent cell: ``slot[:count]`` = the obstacles' table rows, in order."""
    for j in range(obs_rows.shape[0]):
        slot[j] = obs_rows[j]
    return obs_rows.shape[0]


@njit(cache=True, inline="always")
def decide(
    field: np.ndarray,
    slot: np.ndarray,
    count: int,
    tabs: tuple,
    pred_row: int,
    prize_rows: np.ndarray,
    n_prize: int,
    tau: float,
    rng: np.ndarray,
    buf: np.ndarray,
) -> int:
    """The decision of :func:`choose`, on the rows gathered in the canonical order."""
    q_obs, _, _, q_pred, _, _, q_prize, _, _ = tabs
    n = count + 1 + n_prize
    q = np.empty((n, 4))
    for j in range(count):
        for b in range(4):
            q[j, b] = q_obs[slot[j], b]
    for b in range(4):
        q[count, b] = q_pred[pred_row, b]
    for i in range(n_prize):
        for b in range(4):
            q[count + 1 + i, b] = q_prize[prize_rows[i], b]
    loss = np.empty(n)
    a, _, _ = negotiate(q, n, rng, loss)
    return a
