"""Greatest Mass (Humphrys 1997, "maximize collective happiness"; Karlsson 1997, GM-Q).

``a = argmax_a sum_i Q_i(s_i, a)``, ties uniform: Module Combination with the softmax
replaced by the argmax. It is exactly :mod:`~modarb.arbitration.combination` at ``tau = 0``
and runs the same code; it exists under its own name because the literature compares it as
an arbitrator of its own. Its temperature is fixed at 0.
"""

from __future__ import annotations

from numba import njit

from modarb.arbitration import combination

NAME = "greatest-mass"
DEFAULT_TAU = 0.0
FIXED_TAU = True
SUMMARY = "argmax of the summed Q rows (combination without the softmax)"
ENGINE = combination
WEIGHTS = "std"


@njit(cache=True)
def choose(q, w, n, tau, rng, trace, ap, order) -> int:
    """Action from per-instance Q rows ``q[:n]``; the trace is combination's."""
    return combination.choose(q, w, n, 0.0, rng, trace, ap, order)


def explain(advice, w, trace, action, mode) -> tuple[str, str]:
    """Label and sentence of a decision (:mod:`modarb.arbitration.explain`)."""
    return "sum of Q", "greedy on the sum of Q"
