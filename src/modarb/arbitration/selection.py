"""Module Selection (thesis Chapter 4, section 3, Algorithm 3).

The instance with the highest weight (the standard deviation of its four Q-values) takes
control and its greedy action is taken. Under the standard rules, ties between instances and
between that instance's best actions are broken uniformly at random. The original rules
(:mod:`modarb.arbitration.rules`) give tied instances to the last in the order prizes,
obstacles, predator, break the greedy action's ties by coin flips, and (at ``tau > 0``) draw
the action from the softmax of ``[selection_score on the winner's action, 0 elsewhere] /
tau``.

Fast path: for every agent cell of a map, the obstacles' largest weight and the obstacles
that reach it are precomputed; per step they compete with the predator and the prizes. A step
at which the predator or a prize outweighs every obstacle state (:func:`outranked`) needs no
obstacle at all, so the cell is prepared only on a visit where an obstacle could win (Top Q's
obstacle states have max Q <= 0, so its agent rarely prepares one).
Instances are ordered obstacles, predator, prizes, as in :func:`choose`, so the random
tie-break draws the same instance on both paths.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from modarb.arbitration.explain import marked, winner_reason
from modarb.domain.rng import (
    argmax_random_tie,
    argmax_tie,
    greedy_action,
    greedy_or_softmax,
    randint,
    sample_softmax,
)
from modarb.domain.rules import ACTION_NAMES

NAME = "selection"
DEFAULT_TAU = 0.0
SUMMARY = "the instance of highest weight (std of its Q row) takes its greedy action"
SINGLE_DECIDER = True


@njit(cache=True)
def _scored(a, tau, ap, rng, buf) -> int:
    """``a``, or at ``tau > 0`` a draw from the softmax of the score vector."""
    if tau == 0.0:
        return a
    for b in range(4):
        buf[b] = 0.0
    buf[a] = ap.selection_score
    return sample_softmax(buf, tau, rng)


@njit(cache=True)
def choose(q, w, n, tau, rng, trace, ap, order) -> int:
    """Action from per-instance Q rows ``q[:n]`` and weights ``w[:n]``; ``order[i]`` is
    instance ``i``'s rank in the order prizes, obstacles, predator (for the 'last' tie).
    With no instance (``n == 0``) all four actions tie.

    ``trace`` (``float64[n + 4]``) receives the winner's greedy action at the winner's index
    and -1 elsewhere, then the winner's weight at the chosen action (0 elsewhere).
    """
    if n == 0:
        for b in range(4):
            trace[b] = 0.0
        return greedy_or_softmax(np.zeros(4), tau, rng, ap.tie)
    if ap.selection_tie == 1:
        best = w[0]
        for i in range(1, n):
            if w[i] > best:
                best = w[i]
        winner = -1
        for i in range(n):
            if w[i] == best and (winner < 0 or order[i] > order[winner]):
                winner = i
    else:
        winner = argmax_random_tie(w[:n], rng)
    g = argmax_tie(q[winner], rng, ap.tie)
    buf = np.zeros(4)
    a = _scored(g, tau, ap, rng, buf)
    for i in range(n + 4):
        trace[i] = -1.0 if i < n else 0.0
    trace[winner] = g
    trace[n + a] = w[winner]
    return a


@njit(cache=True, inline="always")
def prepare(t, obs_rows, n_obs, field, slot) -> int:
    """For one agent cell: ``field[0]`` = the seen obstacles' top weight (-inf if none);
    ``slot[:count]`` = the table rows of the obstacles holding it, in order."""
    W = t.W
    best = -np.inf
    for j in range(n_obs):
        v = W[0, obs_rows[j]]
        if v > best:
            best = v
    field[0] = best
    k = 0
    for j in range(n_obs):
        r = obs_rows[j]
        if W[0, r] == best:
            slot[k] = r
            k += 1
    return k


@njit(cache=True, inline="always")
def outranked(t, pred_row, prize_rows, n_prize) -> bool:
    """Whether the predator or a seen prize outweighs every obstacle state
    (``t.w_obstacle_max``): then no obstacle can win or tie at this step, and :func:`decide`
    needs no :func:`prepare` of the agent's cell (an idle field: ``-inf``, no slot)."""
    top = t.w_obstacle_max
    W = t.W
    if pred_row >= 0 and W[1, pred_row] > top:
        return True
    for i in range(n_prize):
        if W[2, prize_rows[i]] > top:
            return True
    return False


@njit(cache=True, inline="always")
def decide(t, field, slot, count, pred_row, prize_rows, n_prize, rng, buf, work) -> int:
    """The decision of :func:`choose`, from the agent cell's precomputed obstacle winners
    (``pred_row < 0``: no predator instance)."""
    W = t.W
    tau = t.tau
    ap = t.ap
    best = field[0]
    wp = -np.inf
    if pred_row >= 0:
        wp = W[1, pred_row]
        if wp > best:
            best = wp
    for i in range(n_prize):
        v = W[2, prize_rows[i]]
        if v > best:
            best = v
    if best == -np.inf:  # no instance: all four actions tie
        for b in range(4):
            buf[b] = 0.0
        return greedy_or_softmax(buf, tau, rng, ap.tie)
    n_obs_tied = count if field[0] == best else 0
    pred_tied = pred_row >= 0 and wp == best
    # The winner: class k, table row r.
    k = 0
    r = 0
    if ap.selection_tie == 1:
        # The last tied instance in the order prizes, obstacles, predator.
        if pred_tied:
            k = 1
            r = pred_row
        elif n_obs_tied > 0:
            r = slot[n_obs_tied - 1]
        else:
            k = 2
            for i in range(n_prize):
                if W[2, prize_rows[i]] == best:
                    r = prize_rows[i]
    else:
        ties = n_obs_tied + (1 if pred_tied else 0)
        for i in range(n_prize):
            if W[2, prize_rows[i]] == best:
                ties += 1
        j = 0
        if ties > 1:
            j = randint(rng, ties)
        if j < n_obs_tied:
            r = slot[j]
        else:
            j -= n_obs_tied
            if pred_tied and j == 0:
                k = 1
                r = pred_row
            else:
                if pred_tied:
                    j -= 1
                k = 2
                for i in range(n_prize):
                    if W[2, prize_rows[i]] == best:
                        if j == 0:
                            r = prize_rows[i]
                            break
                        j -= 1
    g = greedy_action(t.Q, t.G, k, r, rng, ap.tie)
    return _scored(g, tau, ap, rng, buf)


def explain(advice, w, trace, action, mode) -> tuple[str, str]:
    """Label and sentence of a decision (:mod:`modarb.arbitration.explain`)."""
    reason = winner_reason(advice, w, trace, "highest weight")
    k = marked(trace, len(advice))
    if mode != "greedy" and k is not None:
        reason += f"; the softmax over its score then draws {ACTION_NAMES[action]}"
    return "winner's weight", reason
