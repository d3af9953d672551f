"""Words for a decision: what each arbitrator file's ``explain`` builds its sentence from.

An arbitrator's ``explain(advice, w, trace, action, mode)`` returns ``(label, reason)``: the
label of the totals row of :class:`~modarb.arbitration.agent.Explanation` and one sentence
saying why ``action`` was taken. ``advice`` are the instances' :class:`InstanceAdvice`, ``w``
their weights, ``trace`` what the arbitrator's ``choose`` wrote, ``mode`` "greedy" or
"softmax with tau T".
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np


def marked(trace: np.ndarray, n: int) -> int | None:
    """The instance ``choose`` marked in ``trace[:n]`` (the winner or leader), if any."""
    for i in range(n):
        if trace[i] >= 0:
            return i
    return None


def winner_reason(advice: Sequence[Any], w: np.ndarray, trace: np.ndarray, what: str) -> str:
    """'<class> at <cell> has the <what> <w> and takes its greedy action', or that no
    instance is in sight."""
    k = marked(trace, len(advice))
    if k is None:
        return "no instance is in sight: all four actions tie"
    return (
        f"{advice[k].cls} at {advice[k].position} has the {what} {w[k]:.3f} and takes its "
        f"greedy action"
    )
