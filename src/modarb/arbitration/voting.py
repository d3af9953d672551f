"""Module Voting (thesis Chapter 4, section 4, Algorithm 4).

Every instance votes for its greedy action with its weight (the standard deviation of its
Q row); the action with the most weight wins (greedy, ``tau == 0``, as the thesis found best)
or is drawn by a softmax over the vote totals (``tau > 0``). An instance of weight 0 has all
four actions tied and casts no vote. Ties, within an instance and between totals, are broken
uniformly at random.

Fast path: for every agent cell of a map, the obstacles of non-zero weight are listed in
row-major order; voters are taken obstacles, predator, prizes, as in :func:`choose`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from modarb.domain.rng import argmax_random_tie, greedy_action, greedy_or_softmax

NAME = "voting"
DEFAULT_TAU = 0.0
SUMMARY = "each instance votes its greedy action with its weight; most weight wins"


@njit(cache=True)
def choose(
    q: np.ndarray, w: np.ndarray, n: int, tau: float, rng: np.ndarray, trace: np.ndarray
) -> int:
    """Action from per-instance Q rows ``q[:n]`` and weights ``w[:n]``.

    ``trace`` (``float64[n + 4]``) receives each instance's vote (-1: no vote), then the
    vote totals.
    """
    votes = np.zeros(4)
    for i in range(n):
        trace[i] = -1.0
        if w[i] > 0.0:
            a = argmax_random_tie(q[i], rng)
            votes[a] += w[i]
            trace[i] = a
    for a in range(4):
        trace[n + a] = votes[a]
    return greedy_or_softmax(votes, tau, rng)


@njit(cache=True, inline="always")
def prepare(
    q_obs: np.ndarray, w_obs: np.ndarray, obs_rows: np.ndarray, field: np.ndarray, slot: np.ndarray
) -> int:
    """For one agent cell: ``slot[:count]`` = rows of the obstacles of non-zero weight."""
    k = 0
    for j in range(obs_rows.shape[0]):
        r = obs_rows[j]
        if w_obs[r] > 0.0:
            slot[k] = r
            k += 1
    return k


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
    """The decision of :func:`choose`, from the agent cell's precomputed obstacle voters."""
    q_obs, w_obs, g_obs, q_pred, w_pred, g_pred, q_prize, w_prize, g_prize = tabs
    for a in range(4):
        buf[a] = 0.0
    for j in range(count):
        r = slot[j]
        buf[greedy_action(q_obs, g_obs, r, rng)] += w_obs[r]
    wp = w_pred[pred_row]
    if wp > 0.0:
        buf[greedy_action(q_pred, g_pred, pred_row, rng)] += wp
    for i in range(n_prize):
        r = prize_rows[i]
        v = w_prize[r]
        if v > 0.0:
            buf[greedy_action(q_prize, g_prize, r, rng)] += v
    return greedy_or_softmax(buf, tau, rng)
