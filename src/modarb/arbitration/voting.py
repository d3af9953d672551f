"""Module Voting (thesis Chapter 4, section 4, Algorithm 4).

Every instance votes for its greedy action with its weight (the standard deviation of its
Q row); the action with the most weight wins (greedy, ``tau == 0``, as the thesis found best)
or is drawn by a softmax over the vote totals (``tau > 0``). An instance of weight 0 has all
four actions tied and casts no vote. Ties, within an instance and between totals, are broken
by the rules' tie rule (uniform under the standard rules, coin flips under the original).

Fast path: every state's vote is a row of four numbers (:func:`votes`), so the totals are
sums of rows, as Module Combination's are. For every agent cell of a map, the seen
obstacles' votes are totalled once (in row-major order, so the totals are the same; when one
of them has tied greedy actions they are listed instead, and voted step by step with their
draws); voters are taken obstacles, predator, prizes, as in :func:`choose`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from modarb.domain.rng import argmax4_tie, argmax_tie, draw_tied, greedy_or_softmax

NAME = "voting"
DEFAULT_TAU = 0.0
SUMMARY = "each instance votes its greedy action with its weight; most weight wins"


@njit(cache=True)
def choose(q, w, n, tau, rng, trace, ap, order) -> int:
    """Action from per-instance Q rows ``q[:n]`` and weights ``w[:n]`` (``order`` unused).

    ``trace`` (``float64[n + 4]``) receives each instance's vote (-1: no vote), then the
    vote totals.
    """
    votes = np.zeros(4)
    for i in range(n):
        trace[i] = -1.0
        if w[i] > 0.0:
            a = argmax_tie(q[i], rng, ap.tie)
            votes[a] += w[i]
            trace[i] = a
    for a in range(4):
        trace[n + a] = votes[a]
    return greedy_or_softmax(votes, tau, rng, ap.tie)


@njit(cache=True, inline="always")
def prepare(t, obs_rows, n_obs, field, slot) -> int:
    """For one agent cell: when no seen obstacle of non-zero weight has tied greedy actions
    (no draw to make), ``field`` = their vote totals (added in row-major order, as
    :func:`decide` would) and no slot; otherwise ``field`` = 0 and ``slot[:count]`` = their
    rows, to be voted step by step (the draws in order)."""
    W, G = t.W, t.G
    for a in range(4):
        field[a] = 0.0
    k = 0
    tied = False
    for j in range(n_obs):
        r = obs_rows[j]
        if W[0, r] > 0.0:
            slot[k] = r
            k += 1
            if G[0, r] < 0:
                tied = True
    if tied:
        return k
    for j in range(k):
        r = slot[j]
        field[G[0, r]] += W[0, r]
    return 0


def votes(W: np.ndarray, G: np.ndarray) -> np.ndarray:
    """``float64[..., 4]``: every state's vote (``Tables.V``): its weight ``W`` on its
    unique greedy action ``G`` and 0 elsewhere (all 0 where ``W`` is 0); ``[-1, 0, 0, 0]``
    where ``W > 0`` and the greedy actions tie (``G < 0``: the vote is drawn at each step)."""
    V = np.zeros((*W.shape, 4))
    cast = (W > 0.0) & (G >= 0)
    idx = np.nonzero(cast)
    V[(*idx, G[cast])] = W[cast]
    V[..., 0][(W > 0.0) & (G < 0)] = -1.0
    return V


@njit(cache=True)
def _drawn(tied, v, tie, rng, s0, s1, s2, s3):
    """The totals with the vote ``v`` of a state whose greedy actions ``tied`` tie (a row of
    ``Tables.T``), drawn by the tie rule ``tie`` as :func:`choose`'s ``argmax_tie`` draws it
    and added to that total alone, without a branch on the action drawn (which a branch
    would mispredict)."""
    a = draw_tied(tied, rng, tie)
    s0 = s0 + v if a == 0 else s0
    s1 = s1 + v if a == 1 else s1
    s2 = s2 + v if a == 2 else s2
    s3 = s3 + v if a == 3 else s3
    return s0, s1, s2, s3


@njit(cache=True, inline="always")
def _cast(t, k, r, rng, s0, s1, s2, s3):
    """The totals with the vote of state ``r`` of class ``k``: its row of ``t.V`` added, or
    for a state whose greedy actions tie, its vote drawn (:func:`_drawn`, out of line)."""
    V = t.V
    if V[k, r, 0] < 0.0:
        return _drawn(t.T[k, r], t.W[k, r], t.ap.tie, rng, s0, s1, s2, s3)
    return s0 + V[k, r, 0], s1 + V[k, r, 1], s2 + V[k, r, 2], s3 + V[k, r, 3]


@njit(cache=True, inline="always")
def decide(t, field, slot, count, pred_row, prize_rows, n_prize, rng, buf, work) -> int:
    """The decision of :func:`choose`, from the agent cell's obstacle votes (see
    :func:`prepare`; ``pred_row < 0``: no predator instance). The totals stay in registers:
    each instance adds its row of ``t.V`` (0 on the actions it does not vote for, so the
    totals are :func:`choose`'s to the bit), and a tied instance draws its vote in its turn.
    Greedy (``tau == 0``), the winner is :func:`~modarb.domain.rng.argmax4_tie` of the
    registers."""
    s0 = field[0]
    s1 = field[1]
    s2 = field[2]
    s3 = field[3]
    for j in range(count):
        s0, s1, s2, s3 = _cast(t, 0, slot[j], rng, s0, s1, s2, s3)
    if pred_row >= 0:
        s0, s1, s2, s3 = _cast(t, 1, pred_row, rng, s0, s1, s2, s3)
    for i in range(n_prize):
        s0, s1, s2, s3 = _cast(t, 2, prize_rows[i], rng, s0, s1, s2, s3)
    if t.tau == 0.0:
        return argmax4_tie(s0, s1, s2, s3, rng, t.ap.tie, buf)
    buf[0] = s0
    buf[1] = s1
    buf[2] = s2
    buf[3] = s3
    return greedy_or_softmax(buf, t.tau, rng, t.ap.tie)


def explain(advice, w, trace, action, mode) -> tuple[str, str]:
    """Label and sentence of a decision (:mod:`modarb.arbitration.explain`)."""
    return "weighted votes", f"{mode} on the vote totals"
