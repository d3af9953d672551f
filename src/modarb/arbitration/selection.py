"""Module Selection (thesis Chapter 4, section 3, Algorithm 3).

The instance with the highest weight (the standard deviation of its four Q-values) takes
control and its greedy action is taken. Ties between instances, and between that
instance's best actions, are broken uniformly at random.

Fast path: for every agent cell of a map, the obstacles' largest weight and the obstacles
that reach it are precomputed; per step they compete with the predator and the prizes.
Instances are ordered obstacles, predator, prizes, as in :func:`choose`, so the random
tie-break draws the same instance on both paths.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from modarb.domain.rng import argmax_random_tie, greedy_action, randint

NAME = "selection"
DEFAULT_TAU = 0.0
SUMMARY = "the instance of highest weight (std of its Q row) takes its greedy action"


@njit(cache=True)
def choose(
    q: np.ndarray, w: np.ndarray, n: int, tau: float, rng: np.ndarray, trace: np.ndarray
) -> int:
    """Action from per-instance Q rows ``q[:n]`` and weights ``w[:n]``.

    ``trace`` (``float64[n + 4]``) receives the winner's action at the winner's index and -1
    elsewhere, then the winner's weight at the chosen action (0 elsewhere).
    """
    winner = argmax_random_tie(w[:n], rng)
    a = argmax_random_tie(q[winner], rng)
    for i in range(n + 4):
        trace[i] = -1.0 if i < n else 0.0
    trace[winner] = a
    trace[n + a] = w[winner]
    return a


@njit(cache=True, inline="always")
def prepare(
    q_obs: np.ndarray, w_obs: np.ndarray, obs_rows: np.ndarray, field: np.ndarray, slot: np.ndarray
) -> int:
    """For one agent cell: ``field[0]`` = the obstacles' top weight (-inf if none);
    ``slot[:count]`` = the table rows of the obstacles holding it, in order."""
    best = -np.inf
    for j in range(obs_rows.shape[0]):
        v = w_obs[obs_rows[j]]
        if v > best:
            best = v
    field[0] = best
    k = 0
    for j in range(obs_rows.shape[0]):
        r = obs_rows[j]
        if w_obs[r] == best:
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
    """The decision of :func:`choose`, from the agent cell's precomputed obstacle winners."""
    q_obs, _, g_obs, q_pred, w_pred, g_pred, q_prize, w_prize, g_prize = tabs
    best = field[0]
    wp = w_pred[pred_row]
    if wp > best:
        best = wp
    for i in range(n_prize):
        v = w_prize[prize_rows[i]]
        if v > best:
            best = v
    n_obs_tied = count if field[0] == best else 0
    ties = n_obs_tied + (1 if wp == best else 0)
    for i in range(n_prize):
        if w_prize[prize_rows[i]] == best:
            ties += 1
    k = 0
    if ties > 1:
        k = randint(rng, ties)
    if k < n_obs_tied:
        return greedy_action(q_obs, g_obs, slot[k], rng)
    k -= n_obs_tied
    if wp == best:
        if k == 0:
            return greedy_action(q_pred, g_pred, pred_row, rng)
        k -= 1
    for i in range(n_prize):
        r = prize_rows[i]
        if w_prize[r] == best:
            if k == 0:
                return greedy_action(q_prize, g_prize, r, rng)
            k -= 1
    return 0  # unreachable: ties >= 1
