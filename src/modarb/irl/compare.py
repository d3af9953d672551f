"""Which arbitrator explains a behaviour: each family fitted as a behaviour model, ranked by
held-out log-likelihood per decision (``modarb irl --compare``).

The families, each a softmax over per-action scores of one decision's instances:

- ``combination``: ``sum_c w_c F_c(a)`` (:mod:`modarb.irl.features`), the class weights fitted;
- ``selection``: Module Selection exactly, its temperature fitted: the winner (the instance of
  highest weight, ties by the rules' instance tie rule) takes its greedy action ``g`` (ties by
  the rules' tie rule) with probability ``S(g)``, and the action is drawn from the softmax of
  ``[beta on g, 0 elsewhere]``, so ``p(a) = (1 + S(a) (e^beta - 1)) / (e^beta + 3)``
  (``beta = score / tau``; ``beta -> infinity`` is the greedy rule, ``p = S``);
- ``voting``: Module Voting exactly, its temperature fitted: every instance of non-zero weight
  votes one of its greedy actions (ties drawn by the rules' tie rule) with its weight, and the
  action is drawn from the softmax of ``beta`` times the vote totals; ``p(a)`` is the
  expectation over the instances' tie draws, enumerated (``beta -> infinity``: greedy on the
  totals, tied totals split evenly);

and two references on the same decisions: the uniform policy (``log 1/4`` per decision) and
behavioural cloning, a multinomial logistic regression from the per-class features of all
four actions (``4 C`` numbers and a constant) to the action, with a small ridge penalty.
Every model is scored on the same folds of episodes (:func:`modarb.irl.fit.folds_of`).
Selection's and voting's one parameter is fitted by a bounded scalar search over ``log beta``
(``0.001 <= beta <= BETA_MAX``).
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
from modarb.irl.fit import (
    FitConfig,
    _episode_se,
    cross_validate,
    folds_of,
    held_out_scores,
    maximise,
)
from modarb.irl.likelihood import LinearModel, softmax
from modarb.irl.run import IrlSetup, weights_model
from modarb.modules.artifact import ModuleSet

BETA_MAX = 1e4
"""Upper bound of a fitted inverse temperature (selection, voting)."""
MAX_TIED_VOTERS = 8
"""Most voters with tied greedy actions in one decision (their draws are enumerated)."""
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


class SelectionModel:
    """Module Selection at inverse temperature ``beta``: ``p(a) = (1 + S(a) (e^beta - 1)) /
    (e^beta + 3)``, written with ``e^-beta`` (no overflow)."""

    def __init__(self, S: np.ndarray) -> None:
        self.S = S

    def probs(self, beta: float) -> np.ndarray:
        q = math.exp(-beta)
        return (q + self.S * (1.0 - q)) / (1.0 + 3.0 * q)


class VotingModel:
    """Module Voting at inverse temperature ``beta``: the softmax of ``beta`` times the vote
    totals, averaged over the instances' tie draws (enumerated: ``combos`` outcomes, each with
    its probability and its totals)."""

    def __init__(self, modules: ModuleSet, inst: Instances) -> None:
        w = _weights(modules, inst, "voting")
        g = _greedy(modules, inst)
        voting = w > 0
        tied = voting & ((g > 0).sum(axis=1) > 1)
        n = inst.n
        fixed = g * (voting & ~tied)[:, None] * w[:, None]
        base = np.zeros((4, n))
        for a in range(4):
            base[a] = np.bincount(inst.decision, weights=fixed[:, a], minlength=n)
        t = np.bincount(inst.decision[tied], minlength=n)
        if t.max(initial=0) > MAX_TIED_VOTERS:
            raise ValueError(
                f"a decision has {int(t.max())} voters with tied greedy actions; at most "
                f"{MAX_TIED_VOTERS} are enumerated"
            )
        # Groups of decisions with k tied voters: their outcomes, probabilities and totals.
        self.groups = []
        self.base = base
        self.n = n
        tied_idx = np.flatnonzero(tied)
        for k in range(1, int(t.max(initial=0)) + 1):
            decs = np.flatnonzero(t == k)
            if not len(decs):
                continue
            rows = tied_idx[np.isin(inst.decision[tied_idx], decs)]
            rows = rows.reshape(len(decs), k)  # instances are grouped by decision, in order
            probs = np.ones((len(decs), 4**k))
            totals = np.repeat(base[:, decs][:, :, None], 4**k, axis=2)
            for combo in range(4**k):
                for j in range(k):
                    a = (combo // 4**j) % 4
                    probs[:, combo] *= g[rows[:, j], a]
                    totals[a, :, combo] += w[rows[:, j]] * (g[rows[:, j], a] > 0)
            keep = probs.sum(axis=0) > 0
            self.groups.append((decs, probs[:, keep], totals[:, :, keep]))

    def probs(self, beta: float) -> np.ndarray:
        p, _ = softmax(beta * self.base)
        for decs, probs, totals in self.groups:
            z = beta * totals
            z = z - z.max(axis=0, keepdims=True)
            e = np.exp(z)
            p[:, decs] = (e / e.sum(axis=0, keepdims=True) * probs[None]).sum(axis=2)
        return p


def _fit_beta(model, action: np.ndarray, counts: np.ndarray) -> tuple[float, float]:
    """``(beta, log-likelihood)`` maximising ``sum_i c_i log p(a_i)`` over ``log beta``."""
    rows = np.arange(len(action))

    def nll(log_beta):
        p = model.probs(math.exp(log_beta))
        return -float(counts @ np.log(np.maximum(p[action, rows], 1e-300)))

    res = optimize.minimize_scalar(nll, bounds=(math.log(1e-3), math.log(BETA_MAX)),
                                   method="bounded", options={"xatol": 1e-6})  # fmt: skip
    return math.exp(res.x), -float(res.fun)


def _tempered(name: str, model, s: IrlSetup, config: FitConfig) -> Candidate:
    action, episode = s.inst.action, s.inst.episode
    beta, loglik = _fit_beta(model, action, np.ones(len(action)))
    n_ep = int(episode.max()) + 1
    k = min(config.folds or 5, n_ep)
    fold = folds_of(n_ep, k, config.seed)[episode]
    logp = np.zeros(len(action))
    acc = np.zeros(len(action))
    for f_ in range(k):
        b, _ = _fit_beta(model, action, (fold != f_).astype(float))
        p = model.probs(b)
        test = fold == f_
        logp[test], acc[test] = held_out_scores(p[:, test], action[test])
    return Candidate(name, False, {"beta": beta}, loglik, float(logp.mean()),
                     _episode_se(logp, episode), float(acc.mean()), True)  # fmt: skip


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
    _p, lp = softmax((X @ B.T).T)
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
    se = _episode_se(logp, episode)
    params = {"coefficients": float(B.size - 4)}
    return Candidate("behavioural cloning", True, params, loglik, float(logp.mean()), se,
                     float(acc.mean()), True)  # fmt: skip


def compare(s: IrlSetup, config: FitConfig | None = None) -> list[Candidate]:
    """Every family and reference, ranked by held-out log-likelihood per decision (best
    first)."""
    config = config or FitConfig()
    config = FitConfig(starts=1, seed=config.seed, bootstrap=0, folds=config.folds or 5,
                       profile=False, level=config.level)  # fmt: skip
    comb = weights_model(s)
    C = len(s.inst.classes)
    out = [_linear("combination", comb, np.ones(C), s, config)]
    makers = (("selection", lambda: SelectionModel(selection_scores(s.modules, s.inst))),
              ("voting", lambda: VotingModel(s.modules, s.inst)))  # fmt: skip
    for name, make in makers:
        try:
            model = make()
        except ValueError as exc:  # too many tied voters to enumerate
            out.append(Candidate(name, False, {"error": str(exc)}, math.nan, -math.inf,
                                 math.nan, math.nan, False))  # fmt: skip
            continue
        out.append(_tempered(name, model, s, config))
    out.append(_bc(s, comb.F, config))
    n = len(s.inst.action)
    lu = math.log(0.25)
    out.append(Candidate("uniform", True, {}, lu * n, lu, 0.0, 0.25, True))
    return sorted(out, key=lambda c: -c.heldout)


def ranked_table(cands: list[Candidate]) -> list[str]:
    """Markdown rows of the ranking."""
    rows = [
        "| rank | model | fitted parameters | held-out log-lik / decision | accuracy "
        "| in-sample log-lik |",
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
