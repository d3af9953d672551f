"""Which arbitrator explains a behaviour: each family fitted as a behaviour model, ranked by
held-out log-likelihood per decision (``modarb irl --compare``).

The families, each a softmax over per-action scores of one decision's instances:

- ``combination``: ``sum_c w_c F_c(a)`` (:mod:`modarb.irl.features`), the class weights fitted;
- ``selection``: ``beta * S(a)``, ``S(a)`` the probability that Module Selection's greedy rule
  takes ``a`` (the instance of highest weight -- ties by the rules' instance tie rule -- and
  its greedy action, ties by the rules' tie rule); ``beta`` fitted (Module Selection at
  temperature ``tau`` with score ``s`` is ``beta = s / tau``);
- ``voting``: ``beta * V(a)``, ``V(a)`` the expected vote total of ``a`` (each instance of
  non-zero weight votes its greedy action with its weight); ``beta`` fitted;

and two references on the same decisions: the uniform policy (``log 1/4`` per decision) and
behavioural cloning, a multinomial logistic regression from the per-class features of all
four actions (``4 C`` numbers and a constant) to the action, with a small ridge penalty.
Every model is scored on the same folds of episodes (:func:`modarb.irl.fit.folds_of`).
The other registered arbitrators, plugins included, declare no free parameters in the
plugin interface, so they are left out (docs/irl.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import optimize

from modarb.arbitration import get_arbitrator
from modarb.irl.features import Instances
from modarb.irl.fit import FitConfig, _episode_se, cross_validate, folds_of, held_out_scores, maximise
from modarb.irl.likelihood import LinearModel, softmax
from modarb.irl.run import IrlSetup, weights_model
from modarb.modules.artifact import ModuleSet

BETA_MAX = 200.0
"""Upper bound of a fitted inverse temperature."""
FAMILIES = ("combination", "selection", "voting")
REFERENCES = ("behavioural cloning", "uniform")
BC_RIDGE = 1e-4
"""Ridge penalty per decision of behavioural cloning's coefficients (standardised features)."""


def tie_probs(q: np.ndarray, rule: str) -> np.ndarray:
    """``float64[..., 4]``: the probability that a greedy choice from each row of ``q`` takes
    each action: ``1/k`` on each of ``k`` tied best actions ('uniform'), or the original's
    sequential coin flips ('coin': the last tied 1/2, the one before 1/4, ..., the first two
    ``2**-(k-1)`` each; :func:`~modarb.domain.rng.argmax_coin`)."""
    q = np.asarray(q, dtype=np.float64)
    top = q == q.max(axis=-1, keepdims=True)
    if rule == "uniform":
        return top / top.sum(axis=-1, keepdims=True)
    # Among the tied entries, counted from the last: 1/2, 1/4, ..., and the first the rest.
    from_last = np.cumsum(top[..., ::-1], axis=-1)[..., ::-1]  # 1 at the last tied, ...
    k = top.sum(axis=-1, keepdims=True)
    p = np.where(top, 0.5**from_last, 0.0)
    first = top & (from_last == k)
    p = np.where(first, 0.5 ** (k - 1), p)
    return p


def _weights(modules: ModuleSet, inst: Instances, arbitrator: str) -> np.ndarray:
    arb = get_arbitrator(arbitrator)
    w = {c: arb.weights(modules, c) for c in inst.classes}
    out = np.empty(len(inst.row))
    for c, name in enumerate(inst.classes):
        keep = inst.cls == c
        out[keep] = w[name][inst.row[keep]]
    return out


def _greedy(modules: ModuleSet, inst: Instances) -> np.ndarray:
    g = np.empty((len(inst.row), 4))
    rule = inst.agent_rules.tie
    for c, name in enumerate(inst.classes):
        keep = inst.cls == c
        g[keep] = tie_probs(modules.tables[name], rule)[inst.row[keep]]
    return g


def selection_scores(modules: ModuleSet, inst: Instances) -> np.ndarray:
    """``float64[4, n]``: ``S(a)``, the probability of each action under Module Selection's
    greedy rule (all four ``1/4`` with no instance in sight)."""
    w = _weights(modules, inst, "selection")
    g = _greedy(modules, inst)
    n = inst.n
    best = np.full(n, -np.inf)
    np.maximum.at(best, inst.decision, w)
    win = w == best[inst.decision]
    if inst.agent_rules.selection_tie == "last":
        # The last of the tied instances in the original order takes control.
        rank = np.where(win, inst.rank, -1)
        top = np.full(n, -1)
        np.maximum.at(top, inst.decision, rank)
        win = win & (inst.rank == top[inst.decision])
    share = win / np.maximum(np.bincount(inst.decision, weights=win, minlength=n), 1)[inst.decision]
    S = np.zeros((4, n))
    for a in range(4):
        S[a] = np.bincount(inst.decision, weights=share * g[:, a], minlength=n)
    S[:, np.bincount(inst.decision, minlength=n) == 0] = 0.25
    return S


def voting_scores(modules: ModuleSet, inst: Instances) -> np.ndarray:
    """``float64[4, n]``: ``V(a)``, each action's expected vote total."""
    w = _weights(modules, inst, "voting")
    g = _greedy(modules, inst) * (w > 0)[:, None] * w[:, None]
    V = np.zeros((4, inst.n))
    for a in range(4):
        V[a] = np.bincount(inst.decision, weights=g[:, a], minlength=inst.n)
    return V


@dataclass(frozen=True)
class Candidate:
    name: str
    reference: bool
    params: dict[str, float]
    loglik: float
    """In-sample maximised log-likelihood."""
    heldout: float
    """Held-out log-likelihood per decision."""
    heldout_se: float
    accuracy: float
    converged: bool

    def row(self) -> dict[str, Any]:
        return dict(self.__dict__)


def _linear(name: str, model: LinearModel, first, s: IrlSetup, config: FitConfig) -> Candidate:
    action, episode = s.inst.action, s.inst.episode
    starts = [np.asarray(first, dtype=float)]
    opt = maximise(model, action, np.ones(len(action)), starts)
    cv = cross_validate(model, action, episode, first, config)
    return Candidate(
        name, False, dict(zip(model.names, map(float, opt.theta), strict=True)), opt.loglik,
        cv["loglik_per_decision"], cv["loglik_per_decision_se"], cv["accuracy"],
        bool(opt.converged and cv["converged"]),
    )  # fmt: skip


def _bc_design(F: np.ndarray) -> np.ndarray:
    C, _, n = F.shape
    return np.concatenate([np.ones((1, n)), F.reshape(C * 4, n)]).T  # [n, 1 + 4C]


def _bc_fit(X: np.ndarray, action: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Coefficients ``[4, J]`` (action 0's fixed at 0) of the ridge-penalised multinomial
    logit, standardised features; returns them for the raw features."""
    mu = (counts @ X) / counts.sum()
    sd = np.sqrt((counts @ (X - mu) ** 2) / counts.sum())
    sd[sd < 1e-12] = 1.0
    mu[0], sd[0] = 0.0, 1.0
    Xs = (X - mu) / sd
    J = X.shape[1]
    Y = np.zeros((len(action), 4))
    Y[np.arange(len(action)), action] = 1.0
    scale = counts.sum()

    def f(b):
        B = np.vstack([np.zeros(J), b.reshape(3, J)])
        z = (Xs @ B.T).T
        p, lp = softmax(z)
        ll = float(np.einsum("n,an,na->", counts, lp, Y))
        g = ((Y - p.T) * counts[:, None]).T @ Xs  # [4, J]
        pen = BC_RIDGE * scale
        return (-ll + 0.5 * pen * (b @ b)) / scale, (-g[1:].ravel() + pen * b) / scale

    res = optimize.minimize(f, np.zeros(3 * J), jac=True, method="L-BFGS-B",
                            options={"maxiter": 2000})  # fmt: skip
    Bs = np.vstack([np.zeros(J), res.x.reshape(3, J)])
    B = Bs / sd
    B[:, 0] = Bs[:, 0] - (Bs[:, 1:] * (mu[1:] / sd[1:])).sum(axis=1)
    return B


def _bc(s: IrlSetup, F: np.ndarray, config: FitConfig) -> Candidate:
    X = _bc_design(F)
    action, episode = s.inst.action, s.inst.episode
    B = _bc_fit(X, action, np.ones(len(action)))
    p, lp = softmax((X @ B.T).T)
    loglik = float(lp[action, np.arange(len(action))].sum())
    n_ep = int(episode.max()) + 1
    k = min(config.folds or 5, n_ep)
    fold = folds_of(n_ep, k, config.seed)[episode]
    logp = np.zeros(len(action))
    acc = np.zeros(len(action))
    for f_ in range(k):
        train = (fold != f_).astype(float)
        Bf = _bc_fit(X, action, train)
        pf, _ = softmax((X @ Bf.T).T)
        test = fold == f_
        logp[test], acc[test] = held_out_scores(pf[:, test], action[test])
    return Candidate("behavioural cloning", True, {"coefficients": float(B.size - 4)}, loglik,
                     float(logp.mean()), _episode_se(logp, episode), float(acc.mean()), True)  # fmt: skip


def compare(s: IrlSetup, config: FitConfig = FitConfig()) -> list[Candidate]:
    """Every family and reference, ranked by held-out log-likelihood per decision (best
    first)."""
    config = FitConfig(starts=1, seed=config.seed, bootstrap=0, folds=config.folds or 5,
                       profile=False, level=config.level)  # fmt: skip
    comb = weights_model(s)
    C = len(s.inst.classes)
    out = [_linear("combination", comb, np.ones(C), s, config)]
    for name, scores in (("selection", selection_scores), ("voting", voting_scores)):
        try:
            S = scores(s.modules, s.inst)
        except ValueError as exc:  # e.g. learned W missing for an arbitrator that needs it
            out.append(Candidate(name, False, {"error": str(exc)}, math.nan, -math.inf,
                                 math.nan, math.nan, False))  # fmt: skip
            continue
        m = LinearModel(S[None], ("beta",), upper=BETA_MAX)
        out.append(_linear(name, m, np.ones(1), s, config))
    out.append(_bc(s, comb.F, config))
    n = len(s.inst.action)
    lu = math.log(0.25)
    out.append(Candidate("uniform", True, {}, lu * n, lu, 0.0, 0.25, True))
    return sorted(out, key=lambda c: -c.heldout)


def ranked_table(cands: list[Candidate]) -> list[str]:
    """Markdown rows of the ranking."""
    rows = [
        "| rank | model | fitted parameters | held-out log-lik / decision | accuracy | in-sample log-lik |",
        "|---|---|---|---|---|---|",
    ]
    for r, c in enumerate(cands, 1):
        if "error" in c.params:
            params = c.params["error"]
        elif c.name == "behavioural cloning":
            params = f"{int(c.params['coefficients'])} coefficients"
        else:
            params = ", ".join(f"{k} = {v:.3g}" for k, v in c.params.items()) or "none"
        name = f"{c.name} (reference)" if c.reference else c.name
        rows.append(
            f"| {r} | {name} | {params} | {c.heldout:.4f} ± {c.heldout_se:.4f} | "
            f"{c.accuracy:.3f} | {c.loglik:.1f} |"
        )
    return rows
