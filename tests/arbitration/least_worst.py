"""Three user arbitrators, registered on import (a plugin module for the tests).

Tests import it inside a fixture and call :func:`forget` afterwards, so that no other test
(nor the collection of one, which lists the registered arbitrators) sees these names.
"""

import sys
from pathlib import Path

import numpy as np
from numba import njit

from modarb.arbitration import ARBITRATORS, register, unregister
from modarb.domain.rng import argmax_random_tie, sample_softmax


@njit(cache=True)
def least_worst(q, w, n, tau, rng, scores):
    """Humphrys's 'minimize the worst unhappiness': the action whose largest loss
    ``max_b Q_i(b) - Q_i(a)`` over the instances is smallest; ties uniform."""
    for a in range(4):
        worst = 0.0
        for i in range(n):
            best = q[i, 0]
            for b in range(1, 4):
                best = max(best, q[i, b])
            worst = max(worst, best - q[i, a])
        scores[a] = -worst
    return argmax_random_tie(scores, rng)


@njit(cache=True)
def square_vote(q, w, n, tau, rng, scores):
    """Each instance votes its greedy action (ties uniform) with its weight squared; the
    softmax of the totals at tau > 0, the argmax at tau = 0."""
    for i in range(n):
        scores[argmax_random_tie(q[i], rng)] += w[i] * w[i]
    if tau > 0.0:
        return sample_softmax(scores, tau, rng)
    return argmax_random_tie(scores, rng)


def python_vote(q, w, n, tau, rng, scores):
    """``square_vote`` as plain Python (not compiled)."""
    for i in range(n):
        scores[int(np.argmax(q[i]))] += w[i]
    return int(np.argmax(scores))


def explain_least_worst(advice, w, trace, action, mode):
    n = len(advice)
    return "-worst loss", f"no instance loses more than {-trace[n + action]:.3f} by this action"


register(
    "least-worst",
    least_worst,
    summary="the action whose worst loss over the instances is smallest",
    explain=explain_least_worst,
    label="Least Worst",
    colour="#00a0a0",
)
register("square-vote", square_vote, summary="votes weighted by weight squared", default_tau=0.0)
register("python-vote", python_vote, summary="weighted vote in plain Python")

NAMES = ("least-worst", "square-vote", "python-vote")


def forget() -> None:
    """Unregister these arbitrators and drop this module (under any name it was imported
    as), so that the next import registers them again."""
    for name in NAMES:
        if name in ARBITRATORS:
            unregister(name)
    here = Path(__file__).resolve()
    for key, mod in list(sys.modules.items()):
        f = getattr(mod, "__file__", None)
        if f and Path(f).resolve() == here:
            del sys.modules[key]
