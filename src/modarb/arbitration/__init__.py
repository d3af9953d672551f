"""Arbitrators: turn the advice of module instances into one action.

Each arbitrator is one file with the same four members:

``choose(q, w, n, tau, rng)``
    the arbitrator over explicit per-instance Q rows ``q[:n]`` and weights ``w[:n]``, in
    modarb's canonical instance order: obstacles (row-major), predators, prizes (row-major).
    :class:`~modarb.arbitration.agent.ModularAgent` uses it.
``prepare(...)`` and ``decide(...)``
    the same decision for the rollout engine, with the static obstacles' share precomputed
    per agent cell of a map. ``decide`` receives ``tabs``, the nine arrays
    ``(q, w, g)`` of the obstacle, predator and prize classes in that order: Q table,
    weights and unique greedy actions. The engine's tests check both paths step for step.
``DEFAULT_TAU``, ``SUMMARY``
    the default temperature (0 = greedy) and a one-line description.

:data:`ARBITRATORS` lists them by name; its order gives each its engine id.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import ModuleType

from modarb.arbitration import combination, selection, voting
from modarb.domain.rng import argmax_random_tie


@dataclass(frozen=True)
class Arbitrator:
    """A registered arbitrator: its name, engine id and implementation module."""

    name: str
    kind: int
    impl: ModuleType

    @property
    def default_tau(self) -> float:
        return float(self.impl.DEFAULT_TAU)

    @property
    def summary(self) -> str:
        return str(self.impl.SUMMARY)


ARBITRATORS: dict[str, Arbitrator] = {
    m.NAME: Arbitrator(m.NAME, k, m) for k, m in enumerate((combination, selection, voting))
}
THESIS_ARBITRATORS = ("combination", "selection", "voting")


def get_arbitrator(name: str) -> Arbitrator:
    """The arbitrator called ``name``, or ``ValueError`` listing the known names."""
    try:
        return ARBITRATORS[name]
    except (KeyError, TypeError):
        raise ValueError(
            f"arbitrator must be one of {', '.join(ARBITRATORS)}; got {name!r}"
        ) from None


def check_tau(tau: object) -> float:
    """Return ``tau`` as a float >= 0 (0 = greedy), or raise ``ValueError``."""
    if isinstance(tau, bool) or not isinstance(tau, int | float):
        raise ValueError(f"tau must be a number >= 0 (0 = greedy), got {tau!r}")
    t = float(tau)
    if not t >= 0.0 or t == float("inf"):
        raise ValueError(f"tau must be a finite number >= 0 (0 = greedy), got {t!r}")
    return t


__all__ = [
    "ARBITRATORS",
    "THESIS_ARBITRATORS",
    "Arbitrator",
    "argmax_random_tie",
    "check_tau",
    "get_arbitrator",
]
