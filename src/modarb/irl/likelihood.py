"""The softmax likelihood of demonstrated actions, its gradient and its observed information.

A behaviour model gives, per decision ``i`` and action ``a``, a logit ``z(i, a; theta)`` and
its derivatives ``D[k, a, i] = dz(i, a) / dtheta_k`` (parameter-major, then action-major:
every action's values of a parameter are one contiguous vector over the decisions); the
model's policy is
``p(a | i) = exp z(i, a) / sum_b exp z(i, b)`` and the log-likelihood of the actions
``a_i`` with per-decision counts ``c_i`` (1 for a plain fit; resampled for a bootstrap;
0 for held-out decisions) is ``sum_i c_i log p(a_i | i)``. Its gradient is
``sum_i c_i (D[:, a_i, i] - E_p D[:, ., i])``; when ``z`` is linear in ``theta`` its
Hessian is ``-sum_i c_i Cov_p(D[:, ., i])`` (:func:`information`). Logits and
probabilities are ``[4, n]``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np


class LogitModel(Protocol):
    """A behaviour model: parameters, their bounds and the logits they give."""

    names: tuple[str, ...]
    """One name per parameter, e.g. ``w[prize]`` or ``gamma[prize]``."""
    bounds: tuple[tuple[float, float], ...]
    linear: bool
    """Whether the logits are linear in the parameters (then :func:`information` is the
    exact observed information)."""

    def logits(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(z, D)``: ``float64[4, n]`` logits and ``float64[K, 4, n]`` their derivatives."""
        ...


@dataclass(frozen=True)
class Evaluation:
    loglik: float
    grad: np.ndarray
    """``float64[K]``: gradient of the log-likelihood."""
    p: np.ndarray
    """``float64[4, n]``: the model's action probabilities."""
    logp: np.ndarray
    """``float64[n]``: log-probability of each demonstrated action."""


def softmax(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(p, log p)`` of logits ``z`` (``[4, n]``), decision by decision, without overflow."""
    zs = z - np.maximum(np.maximum(z[0], z[1]), np.maximum(z[2], z[3]))
    e = np.exp(zs)
    s = e[0] + e[1] + e[2] + e[3]
    return e / s, zs - np.log(s)


def chosen(x: np.ndarray, action: np.ndarray) -> np.ndarray:
    """``x[action[i], i]`` for every decision ``i`` (``x``: ``[4, n]``)."""
    return x.reshape(-1)[action * x.shape[1] + np.arange(x.shape[1])]


def evaluate(
    z: np.ndarray, D: np.ndarray, action: np.ndarray, counts: np.ndarray | None = None
) -> Evaluation:
    """The log-likelihood of ``action`` (``int64[n]``) under logits ``z`` and its gradient
    from ``D``, each decision counted ``counts[i]`` times (default once)."""
    p, logp_all = softmax(z)
    logp = chosen(logp_all, action)
    c = np.ones(len(action)) if counts is None else counts
    grad = np.empty(len(D))
    # einsum, not @: a BLAS dot's threads cost more than they save on a busy machine.
    for k in range(len(D)):
        grad[k] = np.einsum("n,n->", c, chosen(D[k], action)) - np.einsum("an,an,n->", D[k], p, c)
    return Evaluation(float(np.einsum("n,n->", c, logp)), grad, p, logp)


def information(D: np.ndarray, p: np.ndarray, counts: np.ndarray | None = None) -> np.ndarray:
    """``float64[K, K]``: ``sum_i c_i Cov_p(D[:, ., i])``, minus the Hessian of the
    log-likelihood of a model whose logits are linear in its parameters (the observed
    information)."""
    c = np.ones(p.shape[1]) if counts is None else counts
    K = len(D)
    mean = np.stack([np.einsum("an,an->n", D[k], p) for k in range(K)])
    out = np.empty((K, K))
    for k in range(K):
        cp = D[k] * p * c
        for j in range(k, K):
            out[k, j] = out[j, k] = np.einsum("an,an->", cp, D[j]) - np.einsum(
                "n,n,n->", c, mean[k], mean[j]
            )
    return out


class LinearModel:
    """``z(i, a) = sum_k theta_k F[i, k, a]``: Module Combination with per-class weights on
    the features :meth:`~modarb.irl.features.Instances.features` (or any arbitrator's scores
    with a fitted inverse temperature: one feature)."""

    linear = True

    def __init__(
        self, F: np.ndarray, names: tuple[str, ...], upper: float = 1000.0, lower: float = 0.0
    ) -> None:
        """``F``: ``float64[K, 4, n]``, one slice per parameter."""
        F = np.ascontiguousarray(F, dtype=np.float64)
        if F.ndim != 3 or F.shape[0] != len(names) or F.shape[1] != 4:
            raise ValueError(f"features must be [{len(names)}, 4, n], got {F.shape}")
        self.F = F
        self.names = tuple(names)
        self.bounds = tuple((lower, upper) for _ in names)

    def logits(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        z = theta[0] * self.F[0]
        for k in range(1, len(theta)):
            z = z + theta[k] * self.F[k]
        return z, self.F


def varies(D: np.ndarray) -> np.ndarray:
    """``bool[K]``: whether parameter ``k`` moves any decision's probabilities at all
    (``D[k, ., i]`` not constant over the actions for some decision ``i``). A parameter that
    does not is not identified: the likelihood is flat in it."""
    spread = D.max(axis=1) - D.min(axis=1)
    return (spread > 1e-12 * np.maximum(1.0, np.abs(D).max(axis=1))).any(axis=1)
