"""The rules of the predator-prize grid world (thesis Chapter 3, section 1), written once.

Every rule is a small compiled function over plain arrays. The Gymnasium env, the module
trainers, the in-task learners, the exact model and the batched rollout engine all call these
functions; nothing else in modarb moves an agent, moves the predator, decides a capture or
pays a reward.

Two rule sets
-------------
:class:`WorldRules` names every rule on which the thesis's text and the code that ran its
experiment differ (docs/domain.md gives each with its source). ``"standard"`` is the text as
modarb reads it; ``"original"`` is the experiment as it was run. Rules are runtime values of
the one set of functions below (integer codes in :class:`Params`), never a second copy.

State of one trial
------------------
``state``: ``int64[N_STATE]`` with the fields below (indices are module constants).

===============  =============================================================
``AR, AC``       agent row and column (row 0 is the top)
``PR, PC``       predator row and column
``PRIZES_LEFT``  prizes still on the map
``STEPS``        steps taken so far in the trial
===============  =============================================================

``prize``, ``obstacle``: ``uint8[m, m]`` masks, 1 where the cell holds a prize / an obstacle.
A cell never holds both. Obstacles never change; a collected prize is cleared.

``params``: a :class:`Params`, one trial's world parameters (chase probability, step limit,
rewards, rule codes), as gymnax's ``EnvParams``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import Any, NamedTuple

import numpy as np
from numba import njit

from modarb._named import named_value
from modarb.domain.rng import argmax_random_tie, randint, uniform

# The agent's actions, in the thesis's order (Chapter 3, section 1): the columns of every Q
# table, and what :func:`move` knows.
UP, DOWN, LEFT_ACTION, RIGHT = 0, 1, 2, 3
N_ACTIONS = 4
ACTION_NAMES = ("Up", "Down", "Left", "Right")
ACTION_DR = np.array([-1, 1, 0, 0], dtype=np.int64)
ACTION_DC = np.array([0, 0, -1, 1], dtype=np.int64)
# The predator's actions (what :func:`predator_move` knows): a set of its own, the thesis's
# predator moving as the agent does. Arrays of a predator choice (:func:`predator_action`'s
# scratch, :func:`predator_distribution`'s probabilities) hold N_PREDATOR_ACTIONS values.
PREDATOR_ACTION_NAMES = ACTION_NAMES
PREDATOR_DR = ACTION_DR.copy()
PREDATOR_DC = ACTION_DC.copy()
N_PREDATOR_ACTIONS = len(PREDATOR_ACTION_NAMES)

# Fields of the state vector.
AR, AC, PR, PC, PRIZES_LEFT, STEPS = 0, 1, 2, 3, 4, 5
N_STATE = 6

# Components of a step's reward: index into the component vector.
C_PRIZE, C_OBSTACLE, C_PREDATOR = 0, 1, 2

# Rule codes (fields of :class:`Params` and arguments of :func:`random_map`).
CAPTURE_SWAP, CAPTURE_CELL = 0, 1
MAP_EXCLUSIVE, MAP_INDEPENDENT = 0, 1
CAPTURES = ("swap", "cell")
MAP_DRAWS = ("exclusive", "independent")
MAX_REDRAWS = 1_000_000
"""Most draws of a random map before :func:`random_map` gives up (it then reports failure;
:meth:`~modarb.domain.config.WorldConfig.require_random_maps` refuses such settings first)."""


@dataclass(frozen=True)
class WorldRules:
    """The world's rules where the thesis's text and its experiment's code differ.

    Each field switches one difference alone; :data:`RULE_SETS` names the two coherent sets.
    Sources of the original rules: docs/domain.md.
    """

    capture: str = "swap"
    """'swap': a capture is the same cell after the simultaneous moves, or the two pieces
    swapping cells; 'cell': the same cell only (two pieces that swap pass each other)."""
    score_capture_step: bool = False
    """Whether the capture step still pays the agent's cell: its prize (collected, and a
    success if it was the last) or its obstacle. Otherwise a capture pays R_predator alone."""
    map_draw: str = "exclusive"
    """'exclusive': every cell but the two start cells gets one draw u, a prize if
    u < p_prize, an obstacle if p_prize <= u < p_prize + p_obstacle, and a map without a
    prize is drawn again; 'independent': every cell, start cells included, is a prize if a
    first draw is below p_prize, otherwise an obstacle if a second draw is below p_obstacle,
    and a map without prizes is kept (its trial succeeds after the first step)."""
    extra_step: bool = False
    """Whether one step more than max_steps is played (the original loop runs while the
    step count is <= max_steps: up to max_steps + 1 steps)."""

    def __post_init__(self) -> None:
        for name, allowed in (("capture", CAPTURES), ("map_draw", MAP_DRAWS)):
            if getattr(self, name) not in allowed:
                raise ValueError(
                    f"rules.{name} must be one of {', '.join(allowed)}; got {getattr(self, name)!r}"
                )
        for name in ("score_capture_step", "extra_step"):
            if not isinstance(getattr(self, name), bool | np.bool_):
                raise ValueError(f"rules.{name} must be true or false, got {getattr(self, name)!r}")
            object.__setattr__(self, name, bool(getattr(self, name)))

    @property
    def capture_code(self) -> int:
        return CAPTURES.index(self.capture)

    @property
    def map_code(self) -> int:
        return MAP_DRAWS.index(self.map_draw)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @property
    def name(self) -> str:
        """The rule set's name if it is one of :data:`RULE_SETS`, else ``"custom"``."""
        for name, rules in RULE_SETS.items():
            if rules == self:
                return name
        return "custom"

    def differences(self, other: WorldRules) -> tuple[str, ...]:
        """Names of the fields on which ``self`` and ``other`` differ."""
        return tuple(
            f.name for f in fields(self) if getattr(self, f.name) != getattr(other, f.name)
        )


RULE_SETS: dict[str, WorldRules] = {
    "standard": WorldRules(),
    "original": WorldRules(
        capture="cell", score_capture_step=True, map_draw="independent", extra_step=True
    ),
}
"""The named rule sets: 'standard' (the thesis's text as modarb reads it, the default) and
'original' (the rules of the code that produced the thesis's result tables)."""


def world_rules(value: object, field: str = "rules") -> WorldRules:
    """``value`` as :class:`WorldRules`: a rule set's name, a ``WorldRules``, or a mapping of
    its fields (optionally with ``"base"``, a rule set's name); ``ValueError`` otherwise."""
    return named_value(value, RULE_SETS, WorldRules, field)


class Params(NamedTuple):
    """One trial's world parameters, as the compiled rules take them (gymnax's
    ``EnvParams``); built by :meth:`~modarb.domain.config.WorldConfig.params`."""

    p_chase: float
    """Probability that the predator chases rather than moves at random."""
    limit: int
    """Steps after which a trial that has not ended is truncated."""
    r_prize: float
    r_obstacle: float
    r_predator: float
    capture: int
    """CAPTURE_SWAP or CAPTURE_CELL."""
    score_capture: bool
    """Whether a capture step still pays the agent's cell."""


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
def trial_params(base: Params, p_chase: float) -> Params:
    """``base`` with the chase probability of one trial."""
    return Params(
        p_chase,
        base.limit,
        base.r_prize,
        base.r_obstacle,
        base.r_predator,
        base.capture,
        base.score_capture,
    )


@njit(cache=True, inline="always")
def move(r: int, c: int, a: int, m: int) -> tuple[int, int]:
    """The cell the agent reaches from ``(r, c)`` by action ``a`` (0 .. N_ACTIONS - 1) on an
    ``m x m`` grid; ``ValueError`` for an action it does not know.

    A move off the grid leaves the mover where it is (thesis: T_prize, Chapter 3, 2.1).
    """
    if a < 0 or a >= N_ACTIONS:
        raise ValueError("move: the agent's action must be 0 (Up), 1 (Down), 2 (Left), 3 (Right)")
    return _clipped(r, c, r + ACTION_DR[a], c + ACTION_DC[a], m)


@njit(cache=True, inline="always")
def predator_move(r: int, c: int, a: int, m: int) -> tuple[int, int]:
    """The cell the predator reaches from ``(r, c)`` by its action ``a`` (0 ..
    N_PREDATOR_ACTIONS - 1, :data:`PREDATOR_ACTION_NAMES`); ``ValueError`` for an action it
    does not know. Off the grid it stays, as :func:`move`."""
    if a < 0 or a >= N_PREDATOR_ACTIONS:
        raise ValueError("predator_move: the predator's action is outside its action set")
    return _clipped(r, c, r + PREDATOR_DR[a], c + PREDATOR_DC[a], m)


@njit(cache=True, inline="always")
def _clipped(r: int, c: int, nr: int, nc: int, m: int) -> tuple[int, int]:
    """``(nr, nc)``, or ``(r, c)`` when that is off the ``m x m`` grid."""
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
    best actions, or for a random move) one more draw. ``scratch`` is a
    ``float64[N_PREDATOR_ACTIONS]`` work array (the hot path allocates nothing).
    :func:`predator_distribution` gives the probabilities of this draw, for exact
    enumeration.
    """
    if uniform(rng) < p_chase:
        chase_scores(pr, pc, ar, ac, m, scratch)
        return argmax_random_tie(scratch, rng)
    return randint(rng, N_PREDATOR_ACTIONS)


@njit(cache=True, inline="always")
def chase_scores(pr: int, pc: int, ar: int, ac: int, m: int, scores: np.ndarray) -> None:
    """Write into ``scores`` (``float64[N_PREDATOR_ACTIONS]``) how good each predator action
    is for a chase: minus the Manhattan distance from the cell it reaches to the agent's cell
    ``(ar, ac)``.

    The chasing predator takes a best-scoring action, ties uniform (:func:`predator_action`).
    """
    for a in range(N_PREDATOR_ACTIONS):
        nr, nc = predator_move(pr, pc, a, m)
        scores[a] = -float(abs(nr - ar) + abs(nc - ac))


@njit(cache=True)
def predator_distribution(
    pr: int, pc: int, ar: int, ac: int, m: int, p_chase: float, probs: np.ndarray
) -> None:
    """Write into ``probs`` (``float64[N_PREDATOR_ACTIONS]``) the probability of each
    predator action, the law of :func:`predator_action`'s draw: ``p_chase / k`` for each of
    the ``k`` tied best actions of :func:`chase_scores` (``argmax_random_tie`` picks a tied
    entry uniformly), plus ``(1 - p_chase) / N_PREDATOR_ACTIONS`` for every action (the
    random move). The entries sum to 1.
    """
    chase_scores(pr, pc, ar, ac, m, probs)
    best = probs[0]
    for a in range(1, N_PREDATOR_ACTIONS):
        if probs[a] > best:
            best = probs[a]
    k = 0
    for a in range(N_PREDATOR_ACTIONS):
        if probs[a] == best:
            k += 1
    rand = (1.0 - p_chase) / N_PREDATOR_ACTIONS
    for a in range(N_PREDATOR_ACTIONS):
        probs[a] = rand + (p_chase / k if probs[a] == best else 0.0)


@njit(cache=True, inline="always")
def is_capture(
    ar0: int, ac0: int, ar1: int, ac1: int, pr0: int, pc0: int, pr1: int, pc1: int, rule: int
) -> bool:
    """Capture after both moves: the same cell; under ``CAPTURE_SWAP`` also agent and predator
    swapping cells (under ``CAPTURE_CELL`` they pass each other)."""
    if ar1 == pr1 and ac1 == pc1:
        return True
    if rule == CAPTURE_CELL:
        return False
    return ar1 == pr0 and ac1 == pc0 and pr1 == ar0 and pc1 == ac0


@njit(cache=True, inline="always")
def object_move(
    orow: int,
    ocol: int,
    ar: int,
    ac: int,
    chase: bool,
    m: int,
    params: Params,
    rng: np.ndarray,
    scratch: np.ndarray,
) -> tuple[int, int]:
    """Where one object is after a step: a chasing object moves by :func:`predator_action`
    at ``params.p_chase`` (decided from the positions before the step, as in :func:`step`),
    a static one stays. Module training's two-object world (agent and one object) steps by
    this, :func:`move` and :func:`meets` under ``params.capture``, so that its world's
    params reach it as they reach :func:`step`."""
    if not chase:
        return orow, ocol
    oa = predator_action(orow, ocol, ar, ac, m, params.p_chase, rng, scratch)
    return predator_move(orow, ocol, oa, m)


@njit(cache=True, inline="always")
def meets(
    by_capture: bool,
    ar0: int,
    ac0: int,
    ar1: int,
    ac1: int,
    or0: int,
    oc0: int,
    or1: int,
    oc1: int,
    rule: int,
) -> bool:
    """Whether a step brings the agent into contact with one object: by the capture test
    (:func:`is_capture` under ``rule``) when ``by_capture``, else when the agent ends the step
    on the object's cell (a module class's contact 'capture' or 'enter')."""
    if by_capture:
        return is_capture(ar0, ac0, ar1, ac1, or0, oc0, or1, oc1, rule)
    return ar1 == or1 and ac1 == oc1


@njit(cache=True, inline="always")
def step(
    state: np.ndarray,
    prize: np.ndarray,
    obstacle: np.ndarray,
    action: int,
    params: Params,
    rng: np.ndarray,
    components: np.ndarray,
    scratch: np.ndarray,
) -> int:
    """Play one step of the trial in place and return its outcome flags.

    Agent and predator both decide from the positions before the step (the predator by
    :func:`predator_action`), then both move. A capture (:func:`is_capture` under
    ``params.capture``) pays ``R_predator`` and ends the trial; unless
    ``params.score_capture``, nothing else is paid then. Otherwise (and on a scored capture
    step) a prize on the agent's cell is collected (``R_prize``, the prize disappears; no
    prize left ends the trial as a success) and an obstacle under the agent pays
    ``R_obstacle`` (every step it ends there). When the step count reaches ``params.limit``
    and the trial has not ended, it is truncated.

    ``components`` (``float64[3]``) receives this step's reward split into
    ``[prize, obstacle, predator]``; the step's reward is their sum. ``scratch`` is a
    ``float64[N_PREDATOR_ACTIONS]`` work array for the predator's choice.
    """
    pa = predator_action(
        state[PR], state[PC], state[AR], state[AC], prize.shape[0], params.p_chase, rng, scratch
    )
    return step_given(state, prize, obstacle, action, pa, params, components)


@njit(cache=True, inline="always")
def step_given(
    state: np.ndarray,
    prize: np.ndarray,
    obstacle: np.ndarray,
    action: int,
    predator: int,
    params: Params,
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
    ar1, ac1 = move(ar0, ac0, action, m)
    pr1, pc1 = predator_move(pr0, pc0, predator, m)
    state[AR] = ar1
    state[AC] = ac1
    state[PR] = pr1
    state[PC] = pc1
    state[STEPS] += 1
    components[0] = 0.0
    components[1] = 0.0
    components[2] = 0.0
    flags = 0
    if is_capture(ar0, ac0, ar1, ac1, pr0, pc0, pr1, pc1, params.capture):
        components[C_PREDATOR] = params.r_predator
        if not params.score_capture:
            return F_CAPTURED
        flags = F_CAPTURED
    if prize[ar1, ac1] != 0:
        prize[ar1, ac1] = 0
        state[PRIZES_LEFT] -= 1
        components[C_PRIZE] = params.r_prize
        flags |= F_COLLECTED
    if state[PRIZES_LEFT] == 0:
        flags |= F_SUCCESS
    if obstacle[ar1, ac1] != 0:
        components[C_OBSTACLE] = params.r_obstacle
        flags |= F_ON_OBSTACLE
    if (flags & (F_SUCCESS | F_CAPTURED)) == 0 and state[STEPS] >= params.limit:
        flags |= F_TRUNCATED
    return flags


@njit(cache=True)
def random_map(
    m: int,
    p_prize: float,
    p_obstacle: float,
    draw: int,
    rng: np.ndarray,
    state: np.ndarray,
    prize: np.ndarray,
    obstacle: np.ndarray,
) -> bool:
    """Draw a random map in place (thesis Chapter 3, section 3); ``False`` if it failed.

    The agent starts at the centre ``(m//2, m//2)``, the predator at ``(0, 0)``. Under
    ``MAP_EXCLUSIVE`` every other cell, in row-major order, gets one uniform draw ``u``: a
    prize if ``u < p_prize``, an obstacle if ``p_prize <= u < p_prize + p_obstacle``, else
    empty; a map with no prize is drawn again from the same generator, at most
    :data:`MAX_REDRAWS` times (then ``False``: callers refuse such settings before). Under
    ``MAP_INDEPENDENT`` every cell, the start cells included, in row-major order: a prize
    if a first draw is below ``p_prize``, else an obstacle if a second draw is below
    ``p_obstacle``; the map is kept even without a prize.
    """
    ar = m // 2
    ac = m // 2
    n = 0
    for _ in range(MAX_REDRAWS):
        n = 0
        for r in range(m):
            for c in range(m):
                prize[r, c] = 0
                obstacle[r, c] = 0
                if draw == MAP_INDEPENDENT:
                    if uniform(rng) < p_prize:
                        prize[r, c] = 1
                        n += 1
                    elif uniform(rng) < p_obstacle:
                        obstacle[r, c] = 1
                    continue
                if (r == ar and c == ac) or (r == 0 and c == 0):
                    continue
                u = uniform(rng)  # without branches: the outcomes are random
                is_prize = u < p_prize
                prize[r, c] = is_prize
                obstacle[r, c] = (not is_prize) and u < p_prize + p_obstacle
                n += 1 if is_prize else 0
        if n > 0 or draw == MAP_INDEPENDENT:
            break
    state[AR] = ar
    state[AC] = ac
    state[PR] = 0
    state[PC] = 0
    state[PRIZES_LEFT] = n
    state[STEPS] = 0
    return n > 0 or draw == MAP_INDEPENDENT


class StartMap(NamedTuple):
    """The map a trial starts on, as the compiled trial loops take it: a fixed layout's
    arrays (``fixed``), or placeholders when every trial draws a random map."""

    fixed: bool
    state: np.ndarray
    """``int64[N_STATE]``: the start state."""
    prize: np.ndarray
    """``uint8[m, m]``: the prizes at the start."""
    obstacle: np.ndarray
    """``uint8[m, m]``: the obstacles."""


def random_start() -> StartMap:
    """The :class:`StartMap` of trials that draw random maps (its arrays are unused)."""
    return StartMap(False, np.zeros(N_STATE, np.int64), np.zeros((1, 1), np.uint8),
                    np.zeros((1, 1), np.uint8))  # fmt: skip


@njit(cache=True, inline="always")
def start_trial(
    start: StartMap,
    m: int,
    p_prize: float,
    p_obstacle: float,
    draw: int,
    rng: np.ndarray,
    state: np.ndarray,
    prize: np.ndarray,
    obstacle: np.ndarray,
) -> None:
    """Put a trial's start in ``state``, ``prize`` and ``obstacle``: ``start``'s arrays when
    it is fixed, else a :func:`random_map` drawn from ``rng`` (the world stream). The one
    trial start of the compiled loops (the rollout engine, the in-task learners, the flat
    Q-learner's episodes)."""
    if start.fixed:
        for j in range(N_STATE):
            state[j] = start.state[j]
        for r in range(m):
            for c in range(m):
                prize[r, c] = start.prize[r, c]
                obstacle[r, c] = start.obstacle[r, c]
    else:
        random_map(m, p_prize, p_obstacle, draw, rng, state, prize, obstacle)
