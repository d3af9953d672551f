"""Maximum likelihood of a behaviour model, its intervals and its cross-validated fit.

:func:`maximise` runs L-BFGS-B (bounded, analytic gradient) from several starts and keeps
the best; a fit whose best start did not converge says so (:attr:`Optimum.converged`,
:attr:`Optimum.message`) and still reports that best point. :func:`fit_model` adds, per
parameter, three 95 % intervals -- the observed information's (Wald), the profile
likelihood's and a bootstrap's over episodes -- and the held-out log-likelihood per decision
and action accuracy by K-fold cross-validation over episodes.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from scipy import optimize

from modarb.domain.config import check_int
from modarb.irl.likelihood import LogitModel, chosen, evaluate, information, softmax, varies

GRAD_TOL = 1e-5
"""A start has converged when L-BFGS-B reports success and every free parameter's gradient
of the mean log-likelihood per decision is within this (at a bound: points outwards)."""


@dataclass(frozen=True)
class FitConfig:
    """How a fit is run and checked."""

    starts: int = 4
    """Starts of the optimiser (the first at weights 1 and the classes' own discounts, the
    others drawn from ``seed``)."""
    seed: int = 0
    """Seed of the extra starts, the bootstrap's resamples and the folds."""
    bootstrap: int = 100
    """Bootstrap resamples of the episodes (0: none)."""
    folds: int = 5
    """Folds of the cross-validation over episodes (0: none; at most the episodes)."""
    profile: bool = True
    """Whether to compute profile-likelihood intervals."""
    level: float = 0.95
    """Coverage of the intervals."""

    def __post_init__(self) -> None:
        check_int(self.starts, "starts", 1, 1000)
        check_int(self.bootstrap, "bootstrap", 0, 100_000)
        check_int(self.folds, "folds", 0, 1000)
        if self.folds == 1:
            raise ValueError("folds must be 0 (no cross-validation) or at least 2")
        if not 0.5 <= float(self.level) < 1.0:
            raise ValueError(f"level must be in [0.5, 1), got {self.level}")


@dataclass(frozen=True)
class Optimum:
    theta: np.ndarray
    loglik: float
    converged: bool
    message: str
    starts: tuple[dict[str, Any], ...] = ()
    """Per start: its point, log-likelihood and whether it converged."""


def _projected(grad: np.ndarray, theta: np.ndarray, bounds, scale: float) -> float:
    g = grad / scale
    out = 0.0
    for k, (lo, hi) in enumerate(bounds):
        if (theta[k] <= lo and g[k] < 0) or (theta[k] >= hi and g[k] > 0):
            continue  # at a bound, the gradient pointing outwards
        out = max(out, abs(g[k]))
    return out


def maximise(
    model: LogitModel,
    action: np.ndarray,
    counts: np.ndarray,
    starts: list[np.ndarray],
    bounds=None,
) -> Optimum:
    """The best of L-BFGS-B runs from ``starts`` (``bounds`` default: the model's)."""
    bounds = tuple(model.bounds if bounds is None else bounds)
    scale = max(float(counts.sum()), 1.0)

    def f(theta):
        z, D = model.logits(theta)
        ev = evaluate(z, D, action, counts)
        return -ev.loglik / scale, -ev.grad / scale

    best = None
    runs = []
    for x0 in starts:
        x0 = np.clip(np.asarray(x0, dtype=float), [b[0] for b in bounds], [b[1] for b in bounds])
        res = optimize.minimize(
            f, x0, jac=True, method="L-BFGS-B", bounds=bounds,
            options={"maxiter": 1000, "ftol": 1e-14, "gtol": 1e-10},
        )  # fmt: skip
        pg = _projected(-res.jac * scale, res.x, bounds, scale)
        ok = bool(res.success) or pg < GRAD_TOL
        ok = ok and pg < GRAD_TOL * 10
        ll = -float(res.fun) * scale
        runs.append({"start": x0.tolist(), "theta": res.x.tolist(), "loglik": ll, "converged": ok,
                     "message": str(res.message), "iterations": int(res.nit)})  # fmt: skip
        if best is None or ll > best[1] + 1e-9 * abs(ll):
            best = (res.x.copy(), ll, ok, str(res.message), pg)
    assert best is not None
    theta, ll, ok, message, pg = best
    if not ok:
        message = f"did not converge ({message}; largest gradient {pg:.2e} per decision)"
    return Optimum(theta, ll, ok, message, tuple(runs))


def default_starts(model: LogitModel, first: np.ndarray, n: int, seed: int) -> list[np.ndarray]:
    """``first``, then ``n - 1`` points drawn in the box ``[0, 5]`` (weights) and
    ``[0, 0.9]`` (discounts)."""
    rng = np.random.default_rng([seed, 7027])
    out = [np.asarray(first, dtype=float)]
    for _ in range(n - 1):
        out.append(
            np.array(
                [
                    rng.uniform(0.0, 0.9) if name.startswith("gamma") else rng.uniform(0.0, 5.0)
                    for name in model.names
                ]
            )
        )
    return out


def observed_information(model: LogitModel, theta: np.ndarray, action, counts) -> np.ndarray:
    """Minus the Hessian of the log-likelihood at ``theta``: exact for a linear model, else
    central differences of the analytic gradient."""
    z, D = model.logits(theta)
    if model.linear:
        p, _ = softmax(z)
        return information(D, p, counts)
    K = len(theta)
    H = np.zeros((K, K))
    for k in range(K):
        h = 1e-5 * max(1.0, abs(theta[k]))
        lo, hi = model.bounds[k]
        up, dn = min(theta[k] + h, hi), max(theta[k] - h, lo)
        tp, tm = theta.copy(), theta.copy()
        tp[k], tm[k] = up, dn
        gp = evaluate(*model.logits(tp), action, counts).grad
        gm = evaluate(*model.logits(tm), action, counts).grad
        H[:, k] = -(gp - gm) / (up - dn)
    return 0.5 * (H + H.T)


@dataclass
class Parameter:
    """One fitted parameter with its intervals (``None``: not computed or not identified)."""

    name: str
    estimate: float | None
    identified: bool
    se: float | None = None
    wald: tuple[float, float] | None = None
    profile: tuple[float, float] | None = None
    bootstrap: tuple[float, float] | None = None
    bootstrap_sd: float | None = None
    at_bound: bool = False
    truth: float | None = None
    """The recorded (planted) value, when the file says it."""

    def covered(self, kind: str = "profile") -> bool | None:
        """Whether the ``kind`` interval holds :attr:`truth`."""
        iv = getattr(self, kind)
        if self.truth is None or iv is None:
            return None
        return bool(iv[0] - 1e-9 <= self.truth <= iv[1] + 1e-9)


@dataclass
class FitResult:
    """A fitted model: the optimum, per-parameter intervals and the cross-validated fit."""

    model: str
    names: tuple[str, ...]
    optimum: Optimum
    parameters: list[Parameter]
    n_decisions: int
    n_episodes: int
    cv: dict[str, Any] | None = None
    notes: list[str] = field(default_factory=list)

    @property
    def theta(self) -> np.ndarray:
        return self.optimum.theta

    def param(self, name: str) -> Parameter:
        for p in self.parameters:
            if p.name == name:
                return p
        raise KeyError(name)

    def to_dict(self) -> dict[str, Any]:
        return {
            "model": self.model,
            "decisions": self.n_decisions,
            "episodes": self.n_episodes,
            "loglik": self.optimum.loglik,
            "loglik_per_decision": self.optimum.loglik / max(self.n_decisions, 1),
            "converged": self.optimum.converged,
            "message": self.optimum.message,
            "starts": list(self.optimum.starts),
            "parameters": [
                {
                    **asdict(p),
                    "covered_wald": p.covered("wald"),
                    "covered_profile": p.covered("profile"),
                    "covered_bootstrap": p.covered("bootstrap"),
                }
                for p in self.parameters
            ],
            "cross_validation": None
            if self.cv is None
            else {k: v for k, v in self.cv.items() if not isinstance(v, np.ndarray)},
            "notes": list(self.notes),
        }


def _row_counts(episode: np.ndarray, per_episode: np.ndarray) -> np.ndarray:
    return per_episode[episode].astype(float)


def profile_interval(
    model: LogitModel, action, counts, opt: Optimum, k: int, se: float | None, level: float
) -> tuple[float, float]:
    """Where the profile log-likelihood of parameter ``k`` falls ``chi2(level, 1) / 2`` below
    the maximum, on each side (a side reaching its bound stops there)."""
    from scipy import stats  # here: `modarb --help` does not load scipy.stats

    drop = stats.chi2.ppf(level, 1) / 2.0
    lo_b, hi_b = model.bounds[k]
    theta0 = opt.theta

    def deficit(t: float) -> float:
        b = list(model.bounds)
        b[k] = (t, t)
        x0 = theta0.copy()
        x0[k] = t
        inner = maximise(model, action, counts, [x0], bounds=b)
        return opt.loglik - inner.loglik - drop

    step0 = (
        se if se is not None and math.isfinite(se) and se > 0 else 0.1 * max(1.0, abs(theta0[k]))
    )
    out = []
    for sign, bound in ((-1.0, lo_b), (1.0, hi_b)):
        if abs(theta0[k] - bound) < 1e-12:
            out.append(bound)
            continue
        step, inner_t, found = step0, theta0[k], None
        for _ in range(40):
            t = theta0[k] + sign * step
            t = max(lo_b, min(hi_b, t))
            if deficit(t) > 0:
                found = t
                break
            inner_t = t
            if t == bound:
                break
            step *= 2.0
        if found is None:
            out.append(bound)
            continue
        out.append(
            optimize.brentq(
                deficit, min(inner_t, found), max(inner_t, found), xtol=1e-6 * max(1.0, abs(found))
            )
        )
    return (float(out[0]), float(out[1]))


def fit_model(
    model: LogitModel,
    action: np.ndarray,
    episode: np.ndarray,
    first: np.ndarray,
    config: FitConfig | None = None,
    label: str = "model",
    truth: dict[str, float] | None = None,
) -> FitResult:
    """Fit ``model`` to the actions (``episode[i]``: decision ``i``'s episode), with the
    intervals and cross-validation of ``config``."""
    config = config or FitConfig()
    n_ep = int(episode.max()) + 1 if len(episode) else 0
    ones = np.ones(len(action))
    starts = default_starts(model, first, config.starts, config.seed)
    opt = maximise(model, action, ones, starts)
    _z, D = model.logits(opt.theta)
    identified = varies(D)
    info = observed_information(model, opt.theta, action, ones)
    free = np.flatnonzero(identified)
    cov = np.full(info.shape, np.nan)
    if len(free):
        sub = info[np.ix_(free, free)]
        try:
            cov[np.ix_(free, free)] = np.linalg.inv(sub)
        except np.linalg.LinAlgError:
            cov[np.ix_(free, free)] = np.linalg.pinv(sub)
    from scipy import stats

    zq = stats.norm.ppf(0.5 + config.level / 2.0)
    params = []
    notes = []
    for k, name in enumerate(model.names):
        lo, hi = model.bounds[k]
        est = float(opt.theta[k])
        if not identified[k]:
            params.append(Parameter(name, None, False))
            notes.append(
                f"{name} is not identified: it changes no decision's probabilities (the "
                "class is never in sight, or its values never differ between actions)"
            )
            continue
        var = cov[k, k]
        se = float(math.sqrt(var)) if math.isfinite(var) and var > 0 else None
        wald = None if se is None else (max(lo, est - zq * se), min(hi, est + zq * se))
        at_bound = est <= lo + 1e-9 or est >= hi - 1e-9
        p = Parameter(name, est, True, se, wald, at_bound=at_bound)
        if truth and name in truth:
            p.truth = float(truth[name])
        params.append(p)
    if config.profile:
        for k, p in enumerate(params):
            if p.identified:
                p.profile = profile_interval(model, action, ones, opt, k, p.se, config.level)
    if config.bootstrap and n_ep > 1:
        rng = np.random.default_rng([config.seed, 1])
        draws = []
        for _ in range(config.bootstrap):
            per_ep = np.bincount(rng.integers(0, n_ep, n_ep), minlength=n_ep)
            c = _row_counts(episode, per_ep)
            draws.append(maximise(model, action, c, [opt.theta]).theta)
        draws = np.array(draws)
        a = (1.0 - config.level) / 2.0
        for k, p in enumerate(params):
            if p.identified:
                lo_q, hi_q = np.quantile(draws[:, k], [a, 1.0 - a])
                p.bootstrap = (float(lo_q), float(hi_q))
                p.bootstrap_sd = float(draws[:, k].std(ddof=1))
    cv = cross_validate(model, action, episode, first, config) if config.folds else None
    return FitResult(label, model.names, opt, params, len(action), n_ep, cv, notes)


def folds_of(n_episodes: int, folds: int, seed: int) -> np.ndarray:
    """``int64[E]``: each episode's fold (a seeded permutation dealt round-robin)."""
    perm = np.random.default_rng([seed, 2]).permutation(n_episodes)
    out = np.empty(n_episodes, dtype=np.int64)
    out[perm] = np.arange(n_episodes) % folds
    return out


def held_out_scores(p: np.ndarray, action: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per decision: the log-probability of the action taken, and the accuracy of the
    model's most probable action (``1/k`` when the action is one of ``k`` tied ones)."""
    logp = np.log(np.maximum(chosen(p, action), 1e-300))
    top = p >= p.max(axis=0, keepdims=True) * (1 - 1e-12)
    acc = chosen(top, action) / top.sum(axis=0)
    return logp, acc


def cross_validate(model, action, episode, first, config: FitConfig) -> dict[str, Any]:
    """K-fold cross-validation over episodes: per fold, fit on the other folds (the same
    starts) and score the held-out decisions."""
    n_ep = int(episode.max()) + 1
    k = min(config.folds, n_ep)
    if k < 2:
        return {"folds": 0, "note": "fewer than 2 episodes: no cross-validation"}
    fold = folds_of(n_ep, k, config.seed)[episode]
    logp = np.zeros(len(action))
    acc = np.zeros(len(action))
    converged = True
    for f in range(k):
        train = (fold != f).astype(float)
        starts = default_starts(model, first, max(1, min(config.starts, 2)), config.seed + f)
        opt = maximise(model, action, train, starts)
        converged = converged and opt.converged
        z, _ = model.logits(opt.theta)
        p, _ = softmax(z)
        test = fold == f
        lp, ac = held_out_scores(p[:, test], action[test])
        logp[test], acc[test] = lp, ac
    return {
        "folds": k,
        "loglik_per_decision": float(logp.mean()),
        "loglik_per_decision_se": float(_episode_se(logp, episode)),
        "accuracy": float(acc.mean()),
        "converged": converged,
        "per_decision_logp": logp,
    }


def _episode_se(values: np.ndarray, episode: np.ndarray) -> float:
    """Standard error of the mean per decision, episodes as the independent units."""
    n_ep = int(episode.max()) + 1
    sums = np.bincount(episode, weights=values, minlength=n_ep)
    lens = np.bincount(episode, minlength=n_ep).astype(float)
    mean = values.mean()
    resid = sums - mean * lens
    return float(math.sqrt((resid**2).sum() * n_ep / max(n_ep - 1, 1)) / lens.sum())
