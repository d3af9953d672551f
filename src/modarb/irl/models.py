"""Behaviour models of module weights and discounts over one file's instances.

``z(i, a) = sum_c w_c G_c(i, a; gamma_c)``, the softmax temperature fixed at 1 (the scale
convention: a demonstrator at temperature ``tau`` with class weights ``v_c`` has
``w_c = v_c / tau``). ``G_c`` is

- ``"q"``: the feature of the class's Q table, ``N_c @ Q_c``: the trained table for a weights
  fit, the exact solution of the class's own MDP at ``gamma_c`` (:mod:`modarb.irl.module_mdp`)
  when discounts are fitted;
- ``"distance"``: the original driving code's approximation (``inverseRL.py`` of
  corgiTrax/Modular-Reinforcement-Learning-Driving): each instance contributes
  ``r_c * gamma_c ** d(a)``, ``d(a)`` the Manhattan distance from the cell action ``a`` leads
  to to the object, ``r_c`` the class's reward.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from modarb.irl.features import Instances
from modarb.irl.module_mdp import GAMMA_MAX, GammaTables
from modarb.modules.artifact import ModuleSet

MODELS = ("q", "distance")
W_MAX = 1000.0
"""Upper bound of a fitted class weight (the lower bound is 0)."""


def weight_names(classes: tuple[str, ...]) -> tuple[str, ...]:
    return tuple(f"w[{c}]" for c in classes)


def gamma_names(classes: tuple[str, ...]) -> tuple[str, ...]:
    return tuple(f"gamma[{c}]" for c in classes)


class GammaModel:
    """Weights and discounts of every class: ``theta = (w_1 .. w_C, gamma_1 .. gamma_C)``.

    ``fixed_gamma`` (one per class) fixes the discounts instead, leaving the weights: the
    distance model with the classes' own discounts, for a weights-only fit."""

    def __init__(
        self,
        inst: Instances,
        modules: ModuleSet,
        model: str = "q",
        fixed_gamma: np.ndarray | None = None,
        tables: GammaTables | None = None,
    ) -> None:
        if model not in MODELS:
            raise ValueError(f"model must be one of {', '.join(MODELS)}; got {model!r}")
        self.inst, self.model = inst, model
        self.classes = inst.classes
        C = len(self.classes)
        self.fixed_gamma = None if fixed_gamma is None else np.asarray(fixed_gamma, dtype=float)
        self.names = weight_names(self.classes) + (
            () if fixed_gamma is not None else gamma_names(self.classes)
        )
        self.bounds = ((0.0, W_MAX),) * C + (
            () if fixed_gamma is not None else ((0.0, GAMMA_MAX),) * C
        )
        self.linear = fixed_gamma is not None
        self.reward = np.array([modules.by_name(c).reward for c in self.classes])
        if model == "q":
            self.tables = tables or GammaTables(modules)
            self.counts = [inst.counts(c) for c in range(C)]
        else:
            # Per class: how many instances lie at distance d after each action, as a sparse
            # [n * 4, d_max + 1] matrix.
            self.d_max = int(inst.dist.max()) if len(inst.dist) else 0
            self.hist = []
            for c in range(C):
                keep = inst.cls == c
                # row a * n + i: action a at decision i (action-major, as the logits).
                dec = (np.arange(4)[None, :] * inst.n + inst.decision[keep][:, None]).ravel()
                d = inst.dist[keep].ravel()
                self.hist.append(
                    sp.csr_matrix((np.ones(len(d)), (dec, d)), shape=(inst.n * 4, self.d_max + 1))
                )

    def class_features(self, c: int, gamma: float) -> tuple[np.ndarray, np.ndarray]:
        """``(G_c, dG_c/dgamma_c)``, each ``float64[4, n]``."""
        if self.model == "q":
            Q, dQ = self.tables(self.classes[c], gamma)
            both = (self.counts[c] @ np.hstack([Q, dQ])).T  # one pass over the instances
            return both[:4], both[4:]
        d = np.arange(self.d_max + 1, dtype=float)
        basis = self.reward[c] * gamma**d
        dbasis = self.reward[c] * np.where(d > 0, d * gamma ** np.maximum(d - 1, 0), 0.0)
        n = self.inst.n
        return (self.hist[c] @ basis).reshape(4, n), (self.hist[c] @ dbasis).reshape(4, n)

    def logits(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        C = len(self.classes)
        w = theta[:C]
        gamma = self.fixed_gamma if self.fixed_gamma is not None else theta[C:]
        n = self.inst.n
        D = np.zeros((len(self.names), 4, n))
        z = np.zeros((4, n))
        for c in range(C):
            G, dG = self.class_features(c, float(gamma[c]))
            D[c] = G
            z += w[c] * G
            if self.fixed_gamma is None:
                D[C + c] = w[c] * dG
        return z, D
