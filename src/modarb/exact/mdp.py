"""The full MDP of one small fixed map, built from the rules and solved exactly.

State space
-----------
A state is ``(agent cell, predator cell, set of prizes still on the map)``: with ``m x m``
cells and the map's ``n`` prizes (numbered in row-major order), state index

``s = (mask * cells + agent_cell) * cells + predator_cell``, ``cell = row * m + column``,

where bit ``i`` of ``mask`` is set while prize ``i`` is on the map. Obstacles never change and
are part of the model, not of the state. There are ``cells**2 * 2**n`` states (160,000 for
m = 5 and 8 prizes). States that cannot occur (both pieces on one cell, the agent on a prize
it would have collected, no prize left) are kept: nothing reaches them, and they keep the
index arithmetic simple.

Transitions
-----------
For state ``s``, agent action ``a`` and predator action ``b``, :func:`build_model` calls
:func:`modarb.domain.rules.step_given` -- the very step the env and the engine play once the
predator has drawn ``b`` -- and records the next state (or ``CAPTURED`` / ``SUCCESS`` for a
step that ends the trial) and the step's reward. The predator's probabilities come from
:func:`modarb.domain.rules.predator_distribution`, the law of the draw that
:func:`~modarb.domain.rules.predator_action` makes; they depend on the two positions only,
never on the agent's action (the moves are simultaneous). No rule is restated here.

Objective
---------
The task's own: expected ``cum_reward`` over at most ``horizon`` steps (the trial's
``max_steps``; the step count is the time index of the finite-horizon problem, and truncation
ends it), optionally discounted by ``gamma`` (1.0: the plain sum, the metric the engine
reports). :func:`solve` finds an optimal time-dependent policy by backward induction;
:func:`evaluate` evaluates any stationary (time-independent) policy, such as an arbitrator's
or a learner's greedy one. Both also return the exact success probability and the exact
expected undiscounted ``cum_reward`` of the policy they follow.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from modarb.domain.config import WorldConfig, check_int, check_probability
from modarb.domain.layout import Map
from modarb.domain.rules import (
    AC,
    AR,
    F_CAPTURED,
    F_COLLECTED,
    F_SUCCESS,
    N_ACTIONS,
    N_PREDATOR_ACTIONS,
    N_STATE,
    PC,
    PR,
    PRIZES_LEFT,
    STEPS,
    Params,
    predator_distribution,
    step_given,
)

CAPTURED = -1
"""Next-state code of a step that ends the trial by capture."""
SUCCESS = -2
"""Next-state code of a step that collects the last prize (the trial ends, a success)."""

MAX_STATES = 4_000_000
"""Largest model :func:`build_model` accepts (about 0.8 GB of transition tables)."""

_NO_TRUNCATION = 2**62
"""``max_steps`` handed to ``step_given`` while enumerating: the horizon is the solver's."""

TIE_TOLERANCE = 1e-9
"""Actions whose values differ by at most this (relative to ``max(1, |value|)``) are tied."""


@njit(cache=True, inline="always")
def state_id(mask: int, agent_cell: int, predator_cell: int, cells: int) -> int:
    """The model's state index of a prizes-left ``mask`` and the two pieces' cells (see the
    module docstring); the one place that lays the state out."""
    return (mask * cells + agent_cell) * cells + predator_cell


@njit(cache=True, inline="always")
def trial_state_id(mask: int, state: np.ndarray, m: int) -> int:
    """:func:`state_id` of a trial's ``state`` vector."""
    return state_id(mask, state[AR] * m + state[AC], state[PR] * m + state[PC], m * m)


@njit(cache=True)
def _positions(m: int, p_chase: float, prob: np.ndarray) -> None:
    cells = m * m
    probs = np.zeros(N_PREDATOR_ACTIONS)
    for a_cell in range(cells):
        for p_cell in range(cells):
            predator_distribution(
                p_cell // m, p_cell % m, a_cell // m, a_cell % m, m, p_chase, probs
            )
            for b in range(N_PREDATOR_ACTIONS):
                prob[a_cell * cells + p_cell, b] = probs[b]


@njit(cache=True)
def _build(
    m: int,
    prize_cells: np.ndarray,
    obstacle: np.ndarray,
    params: Params,
    nxt: np.ndarray,
    rew: np.ndarray,
) -> None:
    cells = m * m
    n = prize_cells.shape[0]
    cell_prize = np.full(cells, -1, dtype=np.int64)
    for i in range(n):
        cell_prize[prize_cells[i]] = i
    state = np.zeros(N_STATE, dtype=np.int64)
    prize = np.zeros((m, m), dtype=np.uint8)
    comp = np.zeros(3)
    for mask in range(1 << n):
        left = 0
        for i in range(n):
            left += (mask >> i) & 1
        for a_cell in range(cells):
            for p_cell in range(cells):
                s = state_id(mask, a_cell, p_cell, cells)
                if left == 0:
                    # No prize left: never a state of a trial. Absorbing, worth 0.
                    for a in range(N_ACTIONS):
                        for b in range(N_PREDATOR_ACTIONS):
                            nxt[s, a, b] = SUCCESS
                            rew[s, a, b] = 0.0
                    continue
                for a in range(N_ACTIONS):
                    for b in range(N_PREDATOR_ACTIONS):
                        for i in range(n):
                            c = prize_cells[i]
                            prize[c // m, c % m] = (mask >> i) & 1
                        state[AR] = a_cell // m
                        state[AC] = a_cell % m
                        state[PR] = p_cell // m
                        state[PC] = p_cell % m
                        state[PRIZES_LEFT] = left
                        state[STEPS] = 0
                        flags = step_given(state, prize, obstacle, a, b, params, comp)
                        rew[s, a, b] = comp[0] + comp[1] + comp[2]
                        if flags & F_CAPTURED:
                            nxt[s, a, b] = CAPTURED
                        elif flags & F_SUCCESS:
                            nxt[s, a, b] = SUCCESS
                        else:
                            a2 = state[AR] * m + state[AC]
                            mask2 = mask
                            if flags & F_COLLECTED:
                                mask2 = mask & ~(1 << cell_prize[a2])
                            nxt[s, a, b] = state_id(mask2, a2, state[PR] * m + state[PC], cells)


@dataclass(frozen=True)
class Model:
    """The exact model of one fixed map under one ``p_chase`` (see the module docstring).

    ``next_state``: ``int32[S, N_ACTIONS, N_PREDATOR_ACTIONS]``, indexed ``[state, agent
    action, predator action]``: the next state, or :data:`CAPTURED` / :data:`SUCCESS`.
    ``reward``: ``float64[S, N_ACTIONS, N_PREDATOR_ACTIONS]``, the step's reward.
    ``predator``: ``float64[cells**2, N_PREDATOR_ACTIONS]``, the predator's action
    probabilities for position pair ``agent_cell * cells + predator_cell`` (``s % cells**2``).
    """

    size: int
    prize_cells: np.ndarray  # int64[n], row-major cell ids of the prizes, in mask-bit order
    obstacle: np.ndarray  # uint8[m, m]
    p_chase: float
    rewards: np.ndarray  # float64[3], [r_prize, r_obstacle, r_predator]
    start: int
    next_state: np.ndarray
    reward: np.ndarray
    predator: np.ndarray

    @property
    def n_prizes(self) -> int:
        return int(self.prize_cells.shape[0])

    @property
    def n_states(self) -> int:
        return int(self.next_state.shape[0])

    def index(self, state: np.ndarray, prize: np.ndarray) -> int:
        """The state index of a trial's ``state`` vector and ``prize`` mask (``uint8[m, m]``)."""
        m = self.size
        cells = m * m
        mask = 0
        for i, c in enumerate(self.prize_cells):
            if prize[c // m, c % m]:
                mask |= 1 << i
        a_cell = int(state[AR]) * m + int(state[AC])
        p_cell = int(state[PR]) * m + int(state[PC])
        return int(state_id.py_func(mask, a_cell, p_cell, cells))


def n_model_states(size: int, n_prizes: int) -> int:
    """States of the model of an ``size x size`` map with ``n_prizes`` prizes."""
    return (size * size) ** 2 * 2**n_prizes


def build_model(layout: Map, p_chase: float, world: WorldConfig | None = None) -> Model:
    """The exact model of ``layout`` with chase probability ``p_chase``.

    ``world`` gives the rewards (default: the thesis's); its ``size`` must be the layout's.
    Raises ``ValueError`` naming the field before any compiled code runs: a bad ``p_chase``,
    a layout of another size, or a model larger than :data:`MAX_STATES`.
    """
    if not isinstance(layout, Map):
        raise ValueError(f"layout must be a modarb.domain.layout.Map, got {type(layout).__name__}")
    p_chase = check_probability(p_chase, "p_chase")
    m = layout.size
    world = world if world is not None else WorldConfig(size=m)
    if world.size != m:
        raise ValueError(f"layout is {m} x {m} but world.size is {world.size}")
    n = layout.n_prizes
    if n < 1:
        raise ValueError("layout must hold at least one prize")
    n_states = n_model_states(m, n)
    if n_states > MAX_STATES:
        raise ValueError(
            f"layout: a {m} x {m} map with {n} prizes has {n_states:,} states, more than the "
            f"{MAX_STATES:,} the exact solver accepts; use a smaller map or fewer prizes"
        )
    state, prize, obstacle = layout.arrays()
    prize_cells = np.flatnonzero(prize.ravel()).astype(np.int64)
    obstacle = np.ascontiguousarray(obstacle, dtype=np.uint8)
    rewards = world.rewards
    nxt = np.empty((n_states, N_ACTIONS, N_PREDATOR_ACTIONS), dtype=np.int32)
    rew = np.empty((n_states, N_ACTIONS, N_PREDATOR_ACTIONS), dtype=np.float64)
    prob = np.empty((m**4, N_PREDATOR_ACTIONS), dtype=np.float64)
    _positions(m, p_chase, prob)
    params = world.params(p_chase, limit=_NO_TRUNCATION)
    _build(m, prize_cells, obstacle, params, nxt, rew)
    for a in (nxt, rew, prob, prize_cells, obstacle, rewards):
        a.flags.writeable = False
    model = Model(m, prize_cells, obstacle, p_chase, rewards, 0, nxt, rew, prob)
    object.__setattr__(model, "start", model.index(state, prize))
    return model


# --- backward induction and policy evaluation -------------------------------------------------


@njit(cache=True)
def _backward(nxt, rew, prob, horizon, gamma, success_only, policy, v, p, g) -> None:
    """Optimal finite-horizon values; ``policy[t, s]`` receives the chosen action.

    With ``success_only`` the reward is 1 on a step that ends in success and 0 otherwise
    (``v`` is then the largest success probability). Ties within TIE_TOLERANCE go to the
    action with the higher success probability, then to the lowest index.
    """
    n = nxt.shape[0]
    npos = prob.shape[0]
    v2 = np.zeros(n)
    p2 = np.zeros(n)
    g2 = np.zeros(n)
    v[:] = 0.0
    p[:] = 0.0
    g[:] = 0.0
    for t in range(horizon - 1, -1, -1):
        for s in range(n):
            pos = s % npos
            best = -np.inf
            best_p = 0.0
            best_g = 0.0
            best_a = 0
            for a in range(N_ACTIONS):
                q = 0.0
                ps = 0.0
                gs = 0.0
                for b in range(N_PREDATOR_ACTIONS):
                    pb = prob[pos, b]
                    if pb == 0.0:
                        continue
                    s2 = nxt[s, a, b]
                    r = rew[s, a, b]
                    if s2 >= 0:
                        q += pb * ((0.0 if success_only else r) + gamma * v[s2])
                        ps += pb * p[s2]
                        gs += pb * (r + g[s2])
                    else:
                        gs += pb * r
                        if s2 == SUCCESS:
                            ps += pb
                            q += pb * (1.0 if success_only else r)
                        elif not success_only:
                            q += pb * r
                tol = TIE_TOLERANCE * max(1.0, abs(best))
                if a == 0 or q > best + tol or (q >= best - tol and ps > best_p + 1e-12):
                    best = q
                    best_p = ps
                    best_g = gs
                    best_a = a
            v2[s] = best
            p2[s] = best_p
            g2[s] = best_g
            policy[t, s] = best_a
        v, v2 = v2, v
        p, p2 = p2, p
        g, g2 = g2, g
    if horizon % 2 == 1:
        # After an odd number of swaps the results sit in the caller's scratch arrays.
        v2[:] = v
        p2[:] = p
        g2[:] = g


@njit(cache=True)
def _evaluate(nxt, rew, prob, pi, horizon, gamma, v, p, g) -> None:
    """Values of the stationary policy ``pi[s, a]`` (action probabilities) over ``horizon``."""
    n = nxt.shape[0]
    npos = prob.shape[0]
    v2 = np.zeros(n)
    p2 = np.zeros(n)
    g2 = np.zeros(n)
    v[:] = 0.0
    p[:] = 0.0
    g[:] = 0.0
    for _ in range(horizon):
        for s in range(n):
            pos = s % npos
            vs = 0.0
            ps = 0.0
            gs = 0.0
            for a in range(N_ACTIONS):
                pa = pi[s, a]
                if pa == 0.0:
                    continue
                for b in range(N_PREDATOR_ACTIONS):
                    pb = prob[pos, b]
                    if pb == 0.0:
                        continue
                    w = pa * pb
                    s2 = nxt[s, a, b]
                    r = rew[s, a, b]
                    if s2 >= 0:
                        vs += w * (r + gamma * v[s2])
                        ps += w * p[s2]
                        gs += w * (r + g[s2])
                    else:
                        vs += w * r
                        gs += w * r
                        if s2 == SUCCESS:
                            ps += w
            v2[s] = vs
            p2[s] = ps
            g2[s] = gs
        v, v2 = v2, v
        p, p2 = p2, p
        g, g2 = g2, g
    if horizon % 2 == 1:
        v2[:] = v
        p2[:] = p
        g2[:] = g


@dataclass(frozen=True)
class Values:
    """Exact values of one policy at time 0, per state (``float64[S]`` each).

    ``value``: expected discounted return (the objective); ``success``: probability that the
    trial ends in success within the horizon; ``cum_reward``: expected undiscounted return.
    """

    value: np.ndarray
    success: np.ndarray
    cum_reward: np.ndarray
    horizon: int
    gamma: float

    def at(self, s: int) -> tuple[float, float, float]:
        """``(value, success, cum_reward)`` of state ``s``."""
        return float(self.value[s]), float(self.success[s]), float(self.cum_reward[s])


@dataclass(frozen=True)
class Solution(Values):
    """An optimal policy's :class:`Values`, with the policy: ``policy[t, s]`` (``int8[T, S]``)
    is its action at step ``t`` (0-based, ``t`` steps already taken) in state ``s``."""

    policy: np.ndarray


def _check(model: Model, horizon: int, gamma: float) -> tuple[int, float]:
    if not isinstance(model, Model):
        raise ValueError(f"model must be an exact.mdp.Model, got {type(model).__name__}")
    return check_int(horizon, "horizon", 1), check_probability(gamma, "gamma")


def solve(model: Model, horizon: int, gamma: float = 1.0, objective: str = "reward") -> Solution:
    """An optimal policy over ``horizon`` steps by backward induction, and its exact values.

    ``objective="reward"`` maximises the expected return discounted by ``gamma``
    (``gamma == 1``: expected ``cum_reward``); ``objective="success"`` maximises the success
    probability (reward 1 on success; ``gamma`` is then ignored). Among tied actions the one
    with the higher success probability is taken, then the lowest index, so ``success`` is
    the largest success probability among the optimal policies.
    """
    horizon, gamma = _check(model, horizon, gamma)
    if objective not in ("reward", "success"):
        raise ValueError(f"objective must be 'reward' or 'success', got {objective!r}")
    n = model.n_states
    policy = np.zeros((horizon, n), dtype=np.int8)
    v, p, g = np.zeros(n), np.zeros(n), np.zeros(n)
    success_only = objective == "success"
    _backward(
        model.next_state,
        model.reward,
        model.predator,
        horizon,
        1.0 if success_only else gamma,
        success_only,
        policy,
        v,
        p,
        g,
    )
    return Solution(v, p, g, horizon, 1.0 if success_only else gamma, policy)


def evaluate(model: Model, policy: np.ndarray, horizon: int, gamma: float = 1.0) -> Values:
    """Exact values of the stationary policy ``policy`` over ``horizon`` steps.

    ``policy`` is ``float64[S, 4]`` (each row the action probabilities in a state, summing to
    1) or ``int[S]`` (one action per state).
    """
    horizon, gamma = _check(model, horizon, gamma)
    n = model.n_states
    pi = np.asarray(policy)
    if pi.ndim == 1 and np.issubdtype(pi.dtype, np.integer):
        if pi.shape != (n,) or pi.min() < 0 or pi.max() >= N_ACTIONS:
            raise ValueError(f"policy must hold one action in 0..3 per state ({n} states)")
        rows = np.zeros((n, N_ACTIONS))
        rows[np.arange(n), pi] = 1.0
        pi = rows
    pi = np.ascontiguousarray(pi, dtype=np.float64)
    if pi.shape != (n, N_ACTIONS):
        raise ValueError(f"policy must have shape ({n}, 4) or ({n},), got {pi.shape}")
    if (pi < 0).any() or not np.allclose(pi.sum(axis=1), 1.0):
        raise ValueError("policy rows must be probabilities summing to 1")
    v, p, g = np.zeros(n), np.zeros(n), np.zeros(n)
    _evaluate(model.next_state, model.reward, model.predator, pi, horizon, gamma, v, p, g)
    return Values(v, p, g, horizon, gamma)


def uniform_policy(model: Model) -> np.ndarray:
    """``float64[S, 4]``: every action with probability 1/4 (the random agent)."""
    return np.full((model.n_states, N_ACTIONS), 1.0 / N_ACTIONS)


def greedy_policy(q: np.ndarray) -> np.ndarray:
    """``float64[S, 4]``: uniform over each row's largest entries, the law of
    :func:`~modarb.domain.rng.argmax_random_tie` on ``q[s]``."""
    q = np.asarray(q, dtype=np.float64)
    best = q == q.max(axis=1, keepdims=True)
    return best / best.sum(axis=1, keepdims=True)
