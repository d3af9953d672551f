"""Module Combination (thesis Chapter 3, 2.3, Algorithm 2).

``Q_global(a) = sum_i Q_i(s_i, a)`` over every instance of every class; the action is drawn
with probability ``exp(Q_global(a) / tau) / sum_b exp(Q_global(b) / tau)`` (the thesis writes
``exp(Q)``: ``tau = 1``), or taken greedily when ``tau == 0`` (ties uniform).

Fast path: obstacles never move, so their summed Q rows are precomputed for every agent
cell of a map (``field``); per step only the predator and the remaining prizes are added.
The sum is taken in the same order as :func:`choose` (obstacles, predator, prizes), so the
two paths give bit-identical totals.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from modarb.domain.rng import greedy_or_softmax

NAME = "combination"
DEFAULT_TAU = 1.0
SUMMARY = "sum the Q rows of all instances; softmax (tau > 0) or greedy (tau = 0)"


@njit(cache=True)
def choose(
    q: np.ndarray, w: np.ndarray, n: int, tau: float, rng: np.ndarray, trace: np.ndarray
) -> int:
    """Action from per-instance Q rows ``q[:n]`` (weights unused).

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
    return greedy_or_softmax(total, tau, rng)


@njit(cache=True, inline="always")
def prepare(
    q_obs: np.ndarray, w_obs: np.ndarray, obs_rows: np.ndarray, field: np.ndarray, slot: np.ndarray
) -> int:
    """For one agent cell: ``field = sum over obstacles of q_obs[obs_rows[j]]`` (in order)."""
    for a in range(4):
        field[a] = 0.0
    for j in range(obs_rows.shape[0]):
        r = obs_rows[j]
        for a in range(4):
            field[a] += q_obs[r, a]
    return 0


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
    """The decision of :func:`choose`, from the agent cell's precomputed ``field``."""
    _, _, _, q_pred, _, _, q_prize, _, _ = tabs
    for a in range(4):
        buf[a] = field[a] + q_pred[pred_row, a]
    for i in range(n_prize):
        r = prize_rows[i]
        for a in range(4):
            buf[a] += q_prize[r, a]
    return greedy_or_softmax(buf, tau, rng)
