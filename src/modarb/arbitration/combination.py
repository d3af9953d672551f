"""Module Combination (thesis Chapter 3, 2.3, Algorithm 2).

``Q_global(a) = sum_i Q_i(s_i, a)`` over every instance of every class; the action is drawn
with probability ``exp(Q_global(a) / tau) / sum_b exp(Q_global(b) / tau)`` (the thesis writes
``exp(Q)``: ``tau = 1``), or taken greedily when ``tau == 0`` (ties by the rules' tie rule).

Fast path: obstacles never move, so their summed Q rows are precomputed for every agent
cell of a map (``field``); per step only the predator and the remaining prizes are added.
The sum is taken in the same order as :func:`choose` (obstacles, predator, prizes), so the
two paths give bit-identical totals.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from modarb.domain.rng import argmax4_tie, greedy_or_softmax, softmax4

NAME = "combination"
DEFAULT_TAU = 1.0
SUMMARY = "sum the Q rows of all instances; softmax (tau > 0) or greedy (tau = 0)"


@njit(cache=True)
def choose(q, w, n, tau, rng, trace, ap, order) -> int:
    """Action from per-instance Q rows ``q[:n]`` (weights and ``order`` unused).

    ``trace`` (``float64[n + 4]``) receives -1 per instance (no instance is singled out) and
    then ``Q_global``.
    """
    total = np.zeros(4)
    for i in range(n):
        trace[i] = -1.0
        for a in range(4):
            total[a] += q[i, a]
    for a in range(4):
        trace[n + a] = total[a]
    return greedy_or_softmax(total, tau, rng, ap.tie)


@njit(cache=True, inline="always")
def prepare(t, obs_rows, n_obs, field, slot) -> int:
    """For one agent cell: ``field = sum over the seen obstacles of Q[0, obs_rows[j]]``."""
    Q = t.Q
    for a in range(4):
        field[a] = 0.0
    for j in range(n_obs):
        r = obs_rows[j]
        for a in range(4):
            field[a] += Q[0, r, a]
    return 0


@njit(cache=True, inline="always")
def decide(t, field, slot, count, pred_row, prize_rows, n_prize, rng, buf, work) -> int:
    """The decision of :func:`choose`, from the agent cell's precomputed ``field``
    (``pred_row < 0``: no predator instance). The sums stay in registers (the additions in
    :func:`choose`'s order, so the same totals) and the softmax is
    :func:`~modarb.domain.rng.softmax4`, :func:`~modarb.domain.rng.sample_softmax` on four
    registers (the same draw); greedy, :func:`~modarb.domain.rng.argmax4_tie` of them."""
    Q = t.Q
    s0 = field[0]
    s1 = field[1]
    s2 = field[2]
    s3 = field[3]
    if pred_row >= 0:
        s0 += Q[1, pred_row, 0]
        s1 += Q[1, pred_row, 1]
        s2 += Q[1, pred_row, 2]
        s3 += Q[1, pred_row, 3]
    for i in range(n_prize):
        r = prize_rows[i]
        s0 += Q[2, r, 0]
        s1 += Q[2, r, 1]
        s2 += Q[2, r, 2]
        s3 += Q[2, r, 3]
    if t.tau > 0.0:
        return softmax4(s0, s1, s2, s3, t.tau, rng)
    return argmax4_tie(s0, s1, s2, s3, rng, t.ap.tie, buf)


def explain(advice, w, trace, action, mode) -> tuple[str, str]:
    """Label and sentence of a decision (:mod:`modarb.arbitration.explain`)."""
    return "sum of Q (Q_global)", f"{mode} on Q_global"
