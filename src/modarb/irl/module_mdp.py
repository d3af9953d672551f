"""A module class's own small MDP, solved exactly for any discount: Q tables for ``--fit-gamma``.

The MDP is the class's training world as :mod:`modarb.modules.training` defines it: the
placements of :func:`~modarb.modules.training.training_placements` (every agent cell times
every object cell of the ``m x m`` training world; under the original procedure the agent at
the four corners of a ``(vision + 1)``-sided one), the agent moving by
:func:`~modarb.domain.rules.move`, a chasing object by
:func:`~modarb.domain.rules.predator_distribution` (the law of the draw training makes), the
class's contact by :func:`~modarb.domain.rules.meets` under the capture rule training uses,
the class's reward on contact, and contact ending the episode for a ``terminal`` class.

Its state is the module's: the object's offset from the agent. Near the walls two placements
with one offset move differently (a move off the grid stays), so the offset alone is not
Markov; the relative-state MDP here averages each offset's transitions and rewards over the
training placements with that offset, uniformly. That is the model a table over offsets can
represent (state aggregation with uniform weights), and what SARSA's table approximates with
weights by visits; the test ``tests/irl/test_module_mdp.py`` measures how close it comes to
the trained tables at the classes' own discounts. Training's step cap is left out (an
infinite discounted horizon). Offsets that no placement has (the object's own cell, for a
terminal class) keep Q = 0, as training leaves them.

The solution is exact: policy iteration, each evaluation a linear solve. ``dQ/dgamma`` is
exact as well (differentiating ``Q = R + gamma P V`` at the greedy policy:
``dV = (I - gamma P_pi)^-1 (P V)_pi``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import spsolve

from modarb.domain.rules import (
    N_ACTIONS,
    N_PREDATOR_ACTIONS,
    meets,
    move,
    predator_distribution,
    predator_move,
)
from modarb.modules.artifact import ModuleSet
from modarb.modules.classes import ModuleClass
from modarb.modules.relstate import embed_table, state_index
from modarb.modules.training import training_placements

GAMMA_MAX = 0.99
"""Largest discount fitted (a module class's gamma is in [0, 1))."""
_MAX_ITER = 500


@dataclass(frozen=True)
class ModuleMDP:
    """One class's relative-state MDP: ``S = (2m - 1)**2`` offsets of an ``m``-sided world."""

    cls: ModuleClass
    m: int
    """Side of the training world."""
    embed: int | None
    """For the original procedure: the class's vision, to place the ``m``-sided table in the
    set's layout (:func:`~modarb.modules.relstate.embed_table`); ``None``: same layout."""
    size: int
    """The module set's size (its tables' layout)."""
    P: sp.csr_matrix
    """``float64[S * 4, S]`` (sparse: at most 4 next offsets): probability of each next
    offset after (offset, action) -- row ``4 s + a`` -- the episode continuing (a terminal
    contact leaves the row short of 1)."""
    R: np.ndarray
    """``float64[S, 4]``: expected reward of (offset, action)."""


def build_mdp(modules: ModuleSet, name: str) -> ModuleMDP:
    """The MDP of class ``name`` of ``modules``, as its training defined it."""
    cls = modules.by_name(name)
    original = modules.config.procedure == "original"
    m = (cls.vision + 1) if original and cls.vision is not None else modules.size
    placements = training_placements(m, cls.terminal, original)
    S = (2 * m - 1) ** 2
    P = np.zeros((S, N_ACTIONS, S))
    R = np.zeros((S, N_ACTIONS))
    count = np.zeros(S)
    probs = np.zeros(N_PREDATOR_ACTIONS)
    rule = modules.config.params(cls.p_chase).capture  # the capture rule it trained under
    capture = cls.contact == "capture"
    chase = cls.motion == "chase"
    for ar, ac, orow, ocol in placements.tolist():
        s = state_index(orow - ar, ocol - ac, m)
        count[s] += 1.0
        if chase:
            predator_distribution(orow, ocol, ar, ac, m, cls.p_chase, probs)
            moves = [
                (predator_move(orow, ocol, b, m), probs[b])
                for b in range(N_PREDATOR_ACTIONS)
                if probs[b] > 0
            ]
        else:
            moves = [((orow, ocol), 1.0)]
        for a in range(N_ACTIONS):
            nar, nac = move(ar, ac, a, m)
            for (nor, noc), pb in moves:
                contact = meets(capture, ar, ac, nar, nac, orow, ocol, nor, noc, rule)
                if contact:
                    R[s, a] += pb * cls.reward
                    if cls.terminal:
                        continue
                P[s, a, state_index(nor - nar, noc - nac, m)] += pb
    seen = count > 0
    P[seen] /= count[seen, None, None]
    R[seen] /= count[seen, None]
    P = sp.csr_matrix(P.reshape(S * N_ACTIONS, S))
    return ModuleMDP(cls, m, cls.vision if original else None, modules.size, P, R)


def solve(mdp: ModuleMDP, gamma: float) -> tuple[np.ndarray, np.ndarray]:
    """``(Q, dQ/dgamma)`` of ``mdp`` at discount ``gamma``, each ``float64[(2M-1)**2, 4]`` in
    the module set's layout (policy iteration: exact up to the linear solves)."""
    if not 0.0 <= gamma < 1.0:
        raise ValueError(f"gamma must be in [0, 1), got {gamma}")
    S = mdp.R.shape[0]
    rows = np.arange(S)
    pi = mdp.R.argmax(axis=1)
    eye = sp.identity(S, format="csc")
    # Sparse solves: the transitions have at most 4 entries a row, and a dense LAPACK solve's
    # threads cost far more than they save on a busy machine.
    for _ in range(_MAX_ITER):
        A = (eye - gamma * mdp.P[rows * N_ACTIONS + pi]).tocsc()
        V = spsolve(A, mdp.R[rows, pi])
        Q = mdp.R + gamma * (mdp.P @ V).reshape(S, N_ACTIONS)
        best = Q.argmax(axis=1)
        better = Q[rows, best] > Q[rows, pi] + 1e-12 * np.maximum(1.0, np.abs(Q[rows, pi]))
        if not better.any():
            break
        pi = np.where(better, best, pi)
    PV = (mdp.P @ V).reshape(S, N_ACTIONS)
    dV = spsolve(A, PV[rows, pi])
    dQ = PV + gamma * (mdp.P @ dV).reshape(S, N_ACTIONS)
    if mdp.embed is not None:
        return embed_table(Q, mdp.embed, mdp.size), embed_table(dQ, mdp.embed, mdp.size)
    return Q, dQ


class GammaTables:
    """Each class's ``(Q, dQ/dgamma)`` for candidate discounts, cached per (class, gamma);
    the MDPs are built once, on first use."""

    def __init__(self, modules: ModuleSet) -> None:
        self.modules = modules
        self._mdps: dict[str, ModuleMDP] = {}
        self._cache: dict[tuple[str, float], tuple[np.ndarray, np.ndarray]] = {}

    def mdp(self, name: str) -> ModuleMDP:
        if name not in self._mdps:
            self._mdps[name] = build_mdp(self.modules, name)
        return self._mdps[name]

    def __call__(self, name: str, gamma: float) -> tuple[np.ndarray, np.ndarray]:
        key = (name, float(gamma))
        if key not in self._cache:
            if len(self._cache) > 4096:
                self._cache.clear()
            self._cache[key] = solve(self.mdp(name), float(gamma))
        return self._cache[key]


def describe(mdp: ModuleMDP) -> str:
    """One line naming the MDP (for reports)."""
    return json.dumps({"class": mdp.cls.name, "world": mdp.m, "states": int(mdp.R.shape[0])})
