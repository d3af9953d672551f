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
``explain(advice, w, trace, action, mode)``
    the label of the totals and one sentence of why the action was taken, for
    :meth:`~modarb.arbitration.agent.ModularAgent.explain` (:mod:`modarb.arbitration.explain`).

Optional members: ``FIXED_TAU = True`` (the arbitrator is greedy; only ``tau = 0`` is
accepted), ``WEIGHTS`` (the per-state strength it reads as ``w``: ``"std"``, the thesis's
module weight, the default; ``"max_q"``; ``"learned_w"``, W-learning's learned W),
``ENGINE`` (another arbitrator's file whose ``prepare``/``decide`` it runs, when it is that
arbitrator on other weights or at a fixed temperature; then it needs no code of its own in
the engine) and ``SINGLE_DECIDER = True`` (one instance takes control at every decision, and
``choose`` marks it alone in its trace: it is
:attr:`~modarb.arbitration.agent.Explanation.decider`; an ``ENGINE``'s value carries over).

:data:`ARBITRATORS` lists them by name; :data:`ENGINES` lists the files with engine code,
whose order gives the engine ids.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import ModuleType

import numpy as np

from modarb.arbitration import (
    combination,
    greatest_mass,
    negotiated_w,
    selection,
    top_q,
    voting,
    w_learning,
)
from modarb.domain.rng import argmax_random_tie

ENGINES: tuple[ModuleType, ...] = (combination, selection, voting, negotiated_w)
WEIGHT_KINDS = ("std", "max_q", "learned_w")


@dataclass(frozen=True)
class Arbitrator:
    """A registered arbitrator: its name, engine id and implementation module."""

    name: str
    impl: ModuleType

    @property
    def kind(self) -> int:
        """Engine id: the index in :data:`ENGINES` of the code that runs it."""
        return ENGINES.index(getattr(self.impl, "ENGINE", self.impl))

    @property
    def default_tau(self) -> float:
        return float(self.impl.DEFAULT_TAU)

    @property
    def fixed_tau(self) -> bool:
        return bool(getattr(self.impl, "FIXED_TAU", False))

    @property
    def weight_kind(self) -> str:
        return str(getattr(self.impl, "WEIGHTS", "std"))

    @property
    def single_decider(self) -> bool:
        """Whether one instance decides alone (the trace marks it), as in Module Selection."""
        engine = getattr(self.impl, "ENGINE", None)
        default = bool(getattr(engine, "SINGLE_DECIDER", False)) if engine else False
        return bool(getattr(self.impl, "SINGLE_DECIDER", default))

    @property
    def summary(self) -> str:
        return str(self.impl.SUMMARY)

    def tau(self, tau: object = None) -> float:
        """The temperature to use: ``tau`` checked, or the default when ``None``."""
        if tau is None:
            return self.default_tau
        t = check_tau(tau)
        if self.fixed_tau and t != self.default_tau:
            raise ValueError(
                f"tau of arbitrator {self.name!r} is fixed at {self.default_tau:g} "
                f"(it is greedy), got {t:g}"
            )
        return t

    def weights(self, modules, name: str) -> np.ndarray:
        """The per-state strengths ``w`` this arbitrator reads for module class ``name``."""
        kind = self.weight_kind
        if kind == "max_q":
            return np.ascontiguousarray(modules.tables[name].max(axis=1))
        if kind == "learned_w":
            if name not in modules.learned_w:
                raise ValueError(
                    f"arbitrator {self.name!r} needs learned W values, and these modules have "
                    f"none for class {name!r}: run 'modarb wlearn' on the modules file first"
                )
            return modules.learned_w[name]
        return modules.weights[name]

    def ready(self, modules) -> bool:
        """Whether ``modules`` carry what this arbitrator needs (learned W, if it uses W)."""
        if self.weight_kind != "learned_w":
            return True
        return all(n in modules.learned_w for n in modules.names)


ALL = (combination, selection, voting, greatest_mass, top_q, negotiated_w, w_learning)
ARBITRATORS: dict[str, Arbitrator] = {m.NAME: Arbitrator(m.NAME, m) for m in ALL}
THESIS_ARBITRATORS = ("combination", "selection", "voting")
LITERATURE_ARBITRATORS = ("greatest-mass", "top-q", "negotiated-w", "w-learning")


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
    "ENGINES",
    "LITERATURE_ARBITRATORS",
    "THESIS_ARBITRATORS",
    "Arbitrator",
    "argmax_random_tie",
    "check_tau",
    "get_arbitrator",
]
