"""Top Q (Humphrys 1997, W-learning with ``W = Q``).

Every instance's strength is its largest Q-value, ``W_i = max_a Q_i(s_i, a)``; the instance
of greatest strength takes control and its greedy action is taken. Ties between instances
and between that instance's best actions are broken uniformly at random.

This is Module Selection with the weight ``std(Q_i)`` replaced by ``max_a Q_i``, so it runs
the same code (:mod:`~modarb.arbitration.selection`) on per-state weights ``W = max Q``.
"""

from __future__ import annotations

from numba import njit

from modarb.arbitration import selection
from modarb.arbitration.explain import winner_reason

NAME = "top-q"
DEFAULT_TAU = 0.0
FIXED_TAU = True
SUMMARY = "the instance with the largest single Q-value takes its greedy action"
ENGINE = selection
WEIGHTS = "max_q"


@njit(cache=True)
def choose(q, w, n, tau, rng, trace, ap, order) -> int:
    """Action from per-instance Q rows ``q[:n]``; ``w[:n]`` must be ``max_a q[i, a]``
    (the agent and the engine pass it so); the trace is selection's."""
    return selection.choose(q, w, n, 0.0, rng, trace, ap, order)


def explain(advice, w, trace, action, mode) -> tuple[str, str]:
    """Label and sentence of a decision (:mod:`modarb.arbitration.explain`)."""
    return "winner's W", winner_reason(advice, w, trace, "largest Q-value")
