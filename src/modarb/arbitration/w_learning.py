"""W-learning (Humphrys 1997, chapter 8; the W values learned online in the task).

Every instance ``i`` has a learned strength ``W_i(x_i)`` per relative state; the instance of
greatest ``W`` takes control and its greedy action is taken (ties uniform). ``W`` is learned
by :func:`modarb.engine.intask.learn_w` (``modarb wlearn``): after every step, each instance
that was *not* obeyed moves its ``W_i(x_i)`` towards what it lost by not being obeyed,

    ``d_i = Q_i(x_i, a_i*) - (r_i + gamma_i * max_b Q_i(y_i, b))``,

with ``a_i*`` its own greedy action, ``r_i`` and ``y_i`` its reward and next relative state
(``max_b Q_i(y_i, b) = 0`` when the step ended its module episode). The winner's W is not
updated. The learned W is stored in the modules file (``w/<class>`` arrays).

At run time this is Module Selection on weights ``W`` instead of ``std(Q)``, so it runs the
same code (:mod:`~modarb.arbitration.selection`).
"""

from __future__ import annotations

from numba import njit

from modarb.arbitration import selection
from modarb.arbitration.explain import winner_reason

NAME = "w-learning"
DEFAULT_TAU = 0.0
FIXED_TAU = True
SUMMARY = "the instance of highest learned W takes its greedy action (needs modarb wlearn)"
ENGINE = selection
WEIGHTS = "learned_w"


@njit(cache=True)
def choose(q, w, n, tau, rng, trace, ap, order) -> int:
    """Action from per-instance Q rows ``q[:n]`` and learned strengths ``w[:n]``."""
    return selection.choose(q, w, n, 0.0, rng, trace, ap, order)


def explain(advice, w, trace, action, mode) -> tuple[str, str]:
    """Label and sentence of a decision (:mod:`modarb.arbitration.explain`)."""
    return "winner's W", winner_reason(advice, w, trace, "highest learned W")
