"""``modarb irl``'s fit: class weights (and optionally discounts) that explain a demonstrations
file, by maximum likelihood under Module Combination's softmax.

The model (docs/irl.md): at decision ``i`` the demonstrator takes action ``a`` with
probability ``softmax_a(sum_c w_c G_c(i, a))``, ``G_c`` the sum over class ``c``'s instances
of its Q values (:mod:`modarb.irl.features`). The softmax temperature is fixed at 1: it is the
scale convention, since ``(w, tau)`` and ``(w / tau, 1)`` give the same policy; a demonstrator
at temperature ``tau`` with class weights ``v`` is fitted as ``w = v / tau``. Weights are
bounded ``0 <= w <= W_MAX``; discounts ``0 <= gamma <= GAMMA_MAX``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from modarb.demos.format import Demos
from modarb.irl.features import Instances, build_instances
from modarb.irl.fit import FitConfig, FitResult, fit_model
from modarb.irl.likelihood import LinearModel, evaluate
from modarb.irl.models import MODELS, GammaModel, gamma_names, weight_names
from modarb.irl.module_mdp import GammaTables
from modarb.modules.artifact import ModuleSet

SCALE_CONVENTION = (
    "the softmax temperature is fixed at 1 (the scale convention): a demonstrator at "
    "temperature tau with class weights v is fitted as w = v / tau"
)


@dataclass(frozen=True)
class IrlSetup:
    """What a fit reads: the file's instances and the modules."""

    demos: Demos
    modules: ModuleSet
    inst: Instances


def setup(demos: Demos, modules: ModuleSet, where: object = "demonstrations") -> IrlSetup:
    """Check ``demos`` against ``modules`` and build the instances
    (:class:`~modarb.demos.format.DemosError` naming ``where`` if they do not fit)."""
    return IrlSetup(demos, modules, build_instances(demos, modules, where))


def recorded_truth(demos: Demos, modules: ModuleSet) -> dict[str, float]:
    """The weights a file says it was generated with, when it can say: every episode from
    Module Combination with these modules (the checksum each episode records), one set of
    class weights ``v`` and one temperature ``tau > 0``; then ``w_c = v_c / tau`` (a class
    the file does not weight has weight 1). Otherwise nothing: a discount is never recorded
    (the modules' tables are SARSA's, not the exact solution at the class's discount)."""
    first = demos.settings[0]
    same = all(
        s.policy == "combination"
        and s.source == "arbitrator"
        and s.class_weights == first.class_weights
        and s.tau == first.tau
        and s.modules == modules.checksum
        for s in demos.settings
    )
    tau = 1.0 if first.tau is None else float(first.tau)
    if not same or tau <= 0:
        return {}
    cw = first.class_weights or {}
    return {f"w[{c}]": float(cw.get(c, 1.0)) / tau for c in modules.names}


def weights_model(s: IrlSetup) -> LinearModel:
    """Module Combination with per-class weights on the trained tables' features."""
    F = s.inst.features(s.modules.tables)
    return LinearModel(F, weight_names(s.inst.classes))


def fit_demos(
    s: IrlSetup,
    model: str = "q",
    fit_gamma: bool = False,
    config: FitConfig | None = None,
    tables: GammaTables | None = None,
    truth: dict[str, float] | None = None,
) -> tuple[FitResult, Any]:
    """Fit the class weights (and, with ``fit_gamma``, each class's discount) of ``model``
    (``"q"``: the modules' tables, or the exact solution of each class's MDP when
    discounts are fitted; ``"distance"``: the original driving code's ``w r gamma**d``).
    ``truth`` (default: :func:`recorded_truth`) gives parameters' known values, which the
    result compares with its intervals. Returns the result and the fitted model object."""
    if model not in MODELS:
        raise ValueError(f"model must be one of {', '.join(MODELS)}; got {model!r}")
    config = config or FitConfig()
    C = len(s.inst.classes)
    own = np.array([s.modules.by_name(c).gamma for c in s.inst.classes])
    if model == "q" and not fit_gamma:
        m: Any = weights_model(s)
        first = np.ones(C)
    elif model == "distance" and not fit_gamma:
        m = GammaModel(s.inst, s.modules, "distance", fixed_gamma=own)
        first = np.ones(C)
    else:
        m = GammaModel(s.inst, s.modules, model, tables=tables)
        first = np.concatenate([np.ones(C), np.clip(own, 0.0, 0.9)])
    if truth is None:
        # The recorded weights scale the modules' trained Q tables: the distance model's and
        # the exact solutions' (--fit-gamma) weights scale something else.
        same_tables = model == "q" and not fit_gamma
        truth = recorded_truth(s.demos, s.modules) if same_tables else {}
    label = model + ("+gamma" if fit_gamma else "")
    result = fit_model(m, s.inst.action, s.inst.episode, first, config, label, truth)
    result.notes.insert(0, SCALE_CONVENTION)
    if model == "distance":
        result.notes.append(
            "distance model: each instance contributes r * gamma ** d(a), d(a) the Manhattan "
            "distance after action a (the original driving code's approximation)"
        )
    return result, m


def surface(
    m: Any, action: np.ndarray, theta: np.ndarray, i: int, j: int, spans, points: int = 25
) -> dict[str, Any]:
    """The log-likelihood over parameters ``i`` and ``j`` on a ``points x points`` grid
    (``spans``: their two ranges), the other parameters at ``theta``."""
    xs = np.linspace(*spans[0], points)
    ys = np.linspace(*spans[1], points)
    ll = np.empty((points, points))
    for a, x in enumerate(xs):
        for b, y in enumerate(ys):
            t = theta.copy()
            t[i], t[j] = x, y
            z, D = m.logits(t)
            ll[b, a] = evaluate(z, D[:0], action).loglik
    return {"x": xs, "y": ys, "loglik": ll, "i": i, "j": j}


__all__ = ["SCALE_CONVENTION", "fit_demos", "gamma_names", "recorded_truth", "setup", "surface"]
