"""Module Voting (thesis Chapter 4, section 4, Algorithm 4).

Every instance votes for its greedy action with its weight (the standard deviation of its
Q row); the action with the most weight wins (greedy, ``tau == 0``, as the thesis found best)
or is drawn by a softmax over the vote totals (``tau > 0``). An instance of weight 0 has all
four actions tied and casts no vote. Ties, within an instance and between totals, are broken
by the rules' tie rule (uniform under the standard rules, coin flips under the original).

Fast path: for every agent cell of a map, the seen obstacles' votes are totalled once (in
row-major order, so the totals are the same; when one of them has tied greedy actions they are
listed instead, and voted step by step with their draws); voters are taken obstacles,
predator, prizes, as in :func:`choose`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from modarb.domain.rng import argmax_tie, greedy_action, greedy_or_softmax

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


@njit(cache=True, inline="always")
def decide(t, field, slot, count, pred_row, prize_rows, n_prize, rng, buf, work) -> int:
    """The decision of :func:`choose`, from the agent cell's obstacle votes (see
    :func:`prepare`; ``pred_row < 0``: no predator instance)."""
    Q, W, G, tie = t.Q, t.W, t.G, t.ap.tie
    for a in range(4):
        buf[a] = field[a]
    for j in range(count):
        r = slot[j]
        buf[greedy_action(Q, G, 0, r, rng, tie)] += W[0, r]
    if pred_row >= 0:
        wp = W[1, pred_row]
        if wp > 0.0:
            buf[greedy_action(Q, G, 1, pred_row, rng, tie)] += wp
    for i in range(n_prize):
        r = prize_rows[i]
        v = W[2, r]
        if v > 0.0:
            buf[greedy_action(Q, G, 2, r, rng, tie)] += v
    return greedy_or_softmax(buf, t.tau, rng, tie)


def explain(advice, w, trace, action, mode) -> tuple[str, str]:
    """Label and sentence of a decision (:mod:`modarb.arbitration.explain`)."""
    return "weighted votes", f"{mode} on the vote totals"
