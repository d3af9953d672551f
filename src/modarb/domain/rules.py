"""The rules of the predator-prize grid world (thesis Chapter 3, section 1), written once.

Every rule is a small compiled function over plain arrays. The Gymnasium env, the module
trainers and the batched rollout engine all call these functions; nothing else in modarb
moves an agent, moves the predator, decides a capture or pays a reward.

State of one trial
------------------
``state``: ``int64[N_STATE]`` with the fields below (indices are module constants).

==============  ==============================================================
``AR, AC``      agent row and column (row 0 is the top)
``PR, PC``      predator row and column
``LEFT``        prizes still on the map
``STEPS``       steps taken so far in the trial
==============  ==============================================================

``prize``, ``obstacle``: ``uint8[m, m]`` masks, 1 where the cell holds a prize / an obstacle.
A cell never holds both. Obstacles never change; a collected prize is cleared.

``rewards``: ``float64[3]``, ``[R_prize, R_obstacle, R_predator]``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from modarb.domain.rng import argmax_random_tie, randint, uniform

# Actions, in the thesis's order (Chapter 3, section 1).
UP, DOWN, LEFT_ACTION, RIGHT = 0, 1, 2, 3
N_ACTIONS = 4
ACTION_NAMES = ("Up", "Down", "Left", "Right")
ACTION_DR = np.array([-1, 1, 0, 0], dtype=np.int64)
ACTION_DC = np.array([0, 0, -1, 1], dtype=np.int64)

# Fields of the state vector.
AR, AC, PR, PC, LEFT, STEPS = 0, 1, 2, 3, 4, 5
N_STATE = 6

# Components of a step's reward: index into ``rewards`` and into the component vector.
C_PRIZE, C_OBSTACLE, C_PREDATOR = 0, 1, 2

# Outcome flags returned by :func:`step`.
F_CAPTURED = 1
"""The agent was captured this step (the trial ends, a failure)."""
F_COLLECTED = 2
"""The agent collected a prize this step."""
F_ON_OBSTACLE = 4
"""The agent ended this step on an obstacle (and paid R_obstacle)."""
F_SUCCESS = 8
"""The last prize was collected (the trial ends, a success)."""
F_TRUNCATED = 16
"""``max_steps`` was reached without the trial ending otherwise (a failure)."""
F_DONE = F_CAPTURED | F_SUCCESS | F_TRUNCATED


@njit(cache=True, inline="always")
def move(r: int, c: int, a: int, m: int) -> tuple[int, int]:
    """The cell reached from ``(r, c)`` by action ``a`` on an ``m x m`` grid.

    A move off the grid leaves the mover where it is (thesis: T_prize, Chapter 3, 2.1).
    """
    nr = r
    nc = c
    if a == 0:
        nr = r - 1
    elif a == 1:
        nr = r + 1
    elif a == 2:
        nc = c - 1
    else:
        nc = c + 1
    if nr < 0 or nr >= m or nc < 0 or nc >= m:
        return r, c
    return nr, nc


@njit(cache=True, inline="always")
def predator_action(
    pr: int, pc: int, ar: int, ac: int, m: int, p_chase: float, rng: np.ndarray, scratch: np.ndarray
) -> int:
    """The predator's action (thesis Chapter 3, section 1, p_chase).

    With probability ``p_chase`` the predator takes an action whose resulting cell
    minimises the Manhattan distance to the agent's cell *before* the move, ties broken
    uniformly at random; otherwise a uniformly random action. It ignores prizes and
    obstacles. Draw order: one uniform for the chase decision, then (for a chase with tied
    best actions, or for a random move) one more draw. ``scratch`` is a ``float64[4]``
    work array (the hot path allocates nothing). :func:`predator_distribution` gives the
    probabilities of this draw, for exact enumeration.
    """
    if uniform(rng) < p_chase:
        chase_scores(pr, pc, ar, ac, m, scratch)
        return argmax_random_tie(scratch, rng)
    return randint(rng, N_ACTIONS)


@njit(cache=True, inline="always")
def chase_scores(pr: int, pc: int, ar: int, ac: int, m: int, scores: np.ndarray) -> None:
    """Write into ``scores`` (``float64[4]``) how good each predator action is for a chase:
    minus the Manhattan distance from the cell it reaches to the agent's cell ``(ar, ac)``.

    The chasing predator takes a best-scoring action, ties uniform (:func:`predator_action`).
    """
    for a in range(N_ACTIONS):
        nr, nc = move(pr, pc, a, m)
        scores[a] = -float(abs(nr - ar) + abs(nc - ac))


@njit(cache=True)
def predator_distribution(
    pr: int, pc: int, ar: int, ac: int, m: int, p_chase: float, probs: np.ndarray
) -> None:
    """Write into ``probs`` (``float64[4]``) the probability of each predator action, the
    law of :func:`predator_action`'s draw: ``p_chase / k`` for each of the ``k`` tied best
    actions of :func:`chase_scores` (``argmax_random_tie`` picks a tied entry uniformly),
    plus ``(1 - p_chase) / 4`` for every action (the random move). The entries sum to 1.
    """
    chase_scores(pr, pc, ar, ac, m, probs)
    best = probs[0]
    for a in range(1, N_ACTIONS):
        if probs[a] > best:
            best = probs[a]
    k = 0
    for a in range(N_ACTIONS):
        if probs[a] == best:
            k += 1
    rand = (1.0 - p_chase) / N_ACTIONS
    for a in range(N_ACTIONS):
        probs[a] = rand + (p_chase / k if probs[a] == best else 0.0)


@njit(cache=True, inline="always")
def is_capture(
    ar0: int, ac0: int, ar1: int, ac1: int, pr0: int, pc0: int, pr1: int, pc1: int
) -> bool:
    """Capture after a simultaneous move: same cell, or agent and predator swapped cells."""
    if ar1 == pr1 and ac1 == pc1:
        return True
    return ar1 == pr0 and ac1 == pc0 and pr1 == ar0 and pc1 == ac0


@njit(cache=True, inline="always")
def step(
    state: np.ndarray,
    prize: np.ndarray,
    obstacle: np.ndarray,
    action: int,
    p_chase: float,
    max_steps: int,
    rewards: np.ndarray,
    rng: np.ndarray,
    components: np.ndarray,
    scratch: np.ndarray,
) -> int:
    """Play one step of the trial in place and return its outcome flags.

    Agent and predator move simultaneously. Then: capture (same cell or swap) pays
    ``R_predator`` and ends the trial; otherwise a prize on the agent's cell is collected
    (``R_prize``, the prize disappears, the last one ends the trial as a success), and an
    obstacle under the agent pays ``R_obstacle`` (every step it ends there). When the step
    count reaches ``max_steps`` and the trial has not ended, it is truncated.

    ``components`` (``float64[3]``) receives this step's reward split into
    ``[prize, obstacle, predator]``; the step's reward is their sum. ``scratch`` is a
    ``float64[4]`` work array for the predator's choice.
    """
    pa = predator_action(
        state[PR], state[PC], state[AR], state[AC], prize.shape[0], p_chase, rng, scratch
    )
    return step_given(state, prize, obstacle, action, pa, max_steps, rewards, components)


@njit(cache=True, inline="always")
def step_given(
    state: np.ndarray,
    prize: np.ndarray,
    obstacle: np.ndarray,
    action: int,
    predator: int,
    max_steps: int,
    rewards: np.ndarray,
    components: np.ndarray,
) -> int:
    """:func:`step` once the predator's action ``predator`` is known (drawn by
    :func:`predator_action`, or enumerated with :func:`predator_distribution`): the moves,
    capture, prize, obstacle and truncation, in place; returns the outcome flags.
    """
    m = prize.shape[0]
    ar0 = state[AR]
    ac0 = state[AC]
    pr0 = state[PR]
    pc0 = state[PC]
    pa = predator
    ar1, ac1 = move(ar0, ac0, action, m)
    pr1, pc1 = move(pr0, pc0, pa, m)
    state[AR] = ar1
    state[AC] = ac1
    state[PR] = pr1
    state[PC] = pc1
    state[STEPS] += 1
    components[0] = 0.0
    components[1] = 0.0
    components[2] = 0.0
    if is_capture(ar0, ac0, ar1, ac1, pr0, pc0, pr1, pc1):
        components[C_PREDATOR] = rewards[C_PREDATOR]
        return F_CAPTURED
    flags = 0
    if prize[ar1, ac1] != 0:
        prize[ar1, ac1] = 0
        state[LEFT] -= 1
        components[C_PRIZE] = rewards[C_PRIZE]
        flags |= F_COLLECTED
        if state[LEFT] == 0:
            flags |= F_SUCCESS
    if obstacle[ar1, ac1] != 0:
        components[C_OBSTACLE] = rewards[C_OBSTACLE]
        flags |= F_ON_OBSTACLE
    if (flags & F_SUCCESS) == 0 and state[STEPS] >= max_steps:
        flags |= F_TRUNCATED
    return flags


@njit(cache=True)
def random_map(
    m: int,
    p_prize: float,
    p_obstacle: float,
    rng: np.ndarray,
    state: np.ndarray,
    prize: np.ndarray,
    obstacle: np.ndarray,
) -> None:
    """Draw a random map in place (thesis Chapter 3, section 3).

    The agent starts at the centre ``(m//2, m//2)``, the predator at ``(0, 0)``. Every other
    cell, in row-major order, gets one uniform draw ``u``: a prize if ``u < p_prize``, an
    obstacle if ``p_prize <= u < p_prize + p_obstacle``, else empty. A map with no prize is
    drawn again from the same generator. Requires ``p_prize > 0``.
    """
    ar = m // 2
    ac = m // 2
    while True:
        n = 0
        for r in range(m):
            for c in range(m):
                prize[r, c] = 0
                obstacle[r, c] = 0
                if (r == ar and c == ac) or (r == 0 and c == 0):
                    continue
                u = uniform(rng)
                if u < p_prize:
                    prize[r, c] = 1
                    n += 1
                elif u < p_prize + p_obstacle:
                    obstacle[r, c] = 1
        if n > 0:
            break
    state[AR] = ar
    state[AC] = ac
    state[PR] = 0
    state[PC] = 0
    state[LEFT] = n
    state[STEPS] = 0
