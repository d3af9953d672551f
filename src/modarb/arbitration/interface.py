"""What an arbitrator provides: the interfaces of an arbitrator file and of a user decision.

An arbitrator file (``combination.py``, ``selection.py``, ...) is a module that satisfies
:class:`ArbitratorFile`; the four whose code the rollout engine runs also satisfy
:class:`EngineCode`, whose ``prepare`` and ``decide`` read one :class:`Tables` value. A user
arbitrator (:func:`modarb.arbitration.register`) gives a :class:`Decision` over explicit
rows instead, which both :class:`~modarb.arbitration.agent.ModularAgent` and the engine call.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple, Protocol, runtime_checkable

import numpy as np

from modarb.arbitration.rules import ArbParams


class Tables(NamedTuple):
    """What every engine decision of a run reads, the same at every step: the stacked tables
    of the obstacle, predator and prize classes (modarb's instance order) and the run's
    constants. Compiled code takes it as one value (numba keeps a NamedTuple of arrays as a
    plain struct)."""

    kind: int
    """Engine id of the code that decides (:attr:`~modarb.arbitration.Arbitrator.kind`)."""
    Q: np.ndarray
    """``float64[3, S, 4]``: the classes' Q tables."""
    W: np.ndarray
    """``float64[3, S]``: the per-state strengths the arbitrator reads (std of Q, max Q or
    learned W)."""
    G: np.ndarray
    """``int64[3, S]``: each state's unique greedy action, -1 where actions tie."""
    T: np.ndarray
    """``int64[3, S, 5]``: each state's greedy actions, how many then which
    (:func:`~modarb.domain.rng.greedy_sets`), from which
    :func:`~modarb.domain.rng.draw_tied` draws among tied ones without scanning ``Q``."""
    V: np.ndarray
    """``float64[3, S, 4]``: each state's vote, as Module Voting casts it: ``W`` on the
    unique greedy action and 0 elsewhere (all 0 where ``W`` is 0), or ``[-1, 0, 0, 0]`` where
    ``W > 0`` and the greedy actions tie (the vote is then drawn at each step). Empty
    (``S = 0``) for the other arbitrators."""
    w_obstacle_max: float
    """The largest weight in ``W[0]`` (-inf if empty): an instance of greater weight
    outranks every obstacle instance."""
    tau: float
    """Temperature (0 = greedy)."""
    ap: ArbParams
    """The agent's rule codes (tie rules)."""


@runtime_checkable
class ArbitratorFile(Protocol):
    """One arbitrator file of :mod:`modarb.arbitration` (its members, module level).

    Optional members, read with these defaults by
    :meth:`~modarb.arbitration.Arbitrator.from_file`: ``FIXED_TAU = False`` (``True``: the
    arbitrator is greedy and only ``tau = 0`` is accepted), ``WEIGHTS = "std"`` (the
    per-state strength it reads as ``w``: ``"std"``, the thesis's module weight; ``"max_q"``;
    ``"learned_w"``, W-learning's learned W) and ``ENGINE`` (another file, satisfying
    :class:`EngineCode`, whose engine code it runs, when it is that arbitrator on other
    weights or at a fixed temperature; without it the file itself satisfies
    :class:`EngineCode`) and ``SINGLE_DECIDER = False`` (``True``: one instance takes control
    at every decision and ``choose`` marks it alone in its trace; an ``ENGINE``'s value
    carries over).
    """

    NAME: str
    """Registry name, e.g. ``"combination"``."""
    DEFAULT_TAU: float
    """Default temperature (0 = greedy)."""
    SUMMARY: str
    """One line: what it does."""

    def choose(
        self,
        q: np.ndarray,
        w: np.ndarray,
        n: int,
        tau: float,
        rng: np.ndarray,
        trace: np.ndarray,
        ap: ArbParams,
        order: np.ndarray,
    ) -> int:
        """The action from explicit per-instance Q rows ``q[:n]`` (``float64[n, 4]``) and
        weights ``w[:n]`` in modarb's instance order (obstacles row-major, predators,
        prizes row-major), drawing from ``rng`` (``uint64[1]``) under the rule codes ``ap``;
        ``order[i]`` is instance ``i``'s rank in the order prizes, obstacles, predator.
        ``trace`` (``float64[n + 4]``) receives per instance the action it pressed for (-1:
        none) and then the four totals the decision was made on.
        :class:`~modarb.arbitration.agent.ModularAgent` calls it."""
        ...

    def explain(
        self, advice: Sequence[Any], w: np.ndarray, trace: np.ndarray, action: int, mode: str
    ) -> tuple[str, str]:
        """``(label of the totals, one sentence of why action was taken)`` of a decision:
        ``advice`` are the instances'
        :class:`~modarb.arbitration.agent.InstanceAdvice`, ``trace`` what :meth:`choose`
        wrote, ``mode`` ``"greedy"`` or ``"softmax with tau T"``
        (helpers: :mod:`modarb.arbitration.explain`)."""
        ...


@runtime_checkable
class EngineCode(Protocol):
    """The decision of :meth:`ArbitratorFile.choose`, split for the rollout engine.

    Obstacles never move, so ``prepare`` computes their share once per map and agent cell
    (on the agent's first visit), and ``decide`` adds the predator and the prizes at every
    step. Both are ``@njit(inline="always")`` functions that allocate nothing (the engine's
    step loop is compiled without reference counting, so they use the ``buf`` and
    ``work`` scratch given); the engine's tests check that they
    make the same draws as ``choose`` step for step.
    """

    def prepare(
        self,
        t: Tables,
        obs_rows: np.ndarray,
        n_obs: int,
        field: np.ndarray,
        slot: np.ndarray,
    ) -> int:
        """For one agent cell, from the table rows ``obs_rows[:n_obs]`` of the obstacles seen
        there (row-major): fill ``field`` (``float64[12]``) and ``slot`` (``int64[>= n_obs]``)
        and return a count, all three handed back to :meth:`decide` at that cell."""
        ...

    def decide(
        self,
        t: Tables,
        field: np.ndarray,
        slot: np.ndarray,
        count: int,
        pred_row: int,
        prize_rows: np.ndarray,
        n_prize: int,
        rng: np.ndarray,
        buf: np.ndarray,
        work: np.ndarray,
    ) -> int:
        """The action at one step: the cell's prepared ``field``, ``slot`` and ``count``, the
        predator's table row (``pred_row < 0``: no predator instance) and the seen prizes'
        rows ``prize_rows[:n_prize]`` (row-major); ``buf`` is ``float64[4]`` scratch,
        ``work`` ``float64[>= 5 n]`` scratch for a decision on the ``n`` instances in
        sight."""
        ...


class Decision(Protocol):
    """A user arbitrator's decision (:func:`modarb.arbitration.register`).

    ``decide(q, w, n, tau, rng, scores) -> action`` over the Q rows ``q[:n]``
    (``float64[n, 4]``, C order) and weights ``w[:n]`` (``float64[n]``) of the ``n`` instances
    in sight, in modarb's instance order (obstacles row-major, the predator, prizes
    row-major). ``tau`` is the temperature, ``rng`` the agent's generator (``uint64[1]``): every
    random draw must come from it through :mod:`modarb.domain.rng` (``uniform``, ``randint``,
    ``argmax_random_tie``, ``sample_softmax``), which makes the decision a function of the
    trial seed. ``scores`` (``float64[4]``, zeroed) may receive the per-action totals the
    decision was made on (``explain`` shows them). The action is an integer in 0..3 (Up,
    Down, Left, Right). The engine runs it when it is a numba ``@njit`` function.
    """

    def __call__(
        self,
        q: np.ndarray,
        w: np.ndarray,
        n: int,
        tau: float,
        rng: np.ndarray,
        scores: np.ndarray,
    ) -> int: ...


__all__ = ["ArbitratorFile", "Decision", "EngineCode", "Tables"]
