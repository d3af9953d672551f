"""The likelihood, its gradient and information against finite differences; the fit on
hand-built decisions with a known optimum."""

import math

import numpy as np
import pytest

from modarb.irl.fit import FitConfig, fit_model, maximise
from modarb.irl.likelihood import LinearModel, evaluate, information
from modarb.irl.models import GammaModel


def _fd_grad(model, theta, action, counts, h=1e-6):
    g = np.zeros(len(theta))
    for k in range(len(theta)):
        tp, tm = theta.copy(), theta.copy()
        tp[k] += h
        tm[k] -= h
        g[k] = (
            evaluate(*model.logits(tp), action, counts).loglik
            - evaluate(*model.logits(tm), action, counts).loglik
        ) / (2 * h)
    return g


def _random_linear(seed, n=400, K=3):
    rng = np.random.default_rng(seed)
    F = rng.normal(size=(K, 4, n)) * rng.uniform(0.5, 3, size=(K, 1, 1))
    action = rng.integers(0, 4, n)
    return LinearModel(F, tuple(f"w{k}" for k in range(K))), action, rng.uniform(0, 3, n)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_gradient_and_information_match_finite_differences(seed):
    model, action, counts = _random_linear(seed)
    theta = np.array([0.7, 1.3, 0.2])
    ev = evaluate(*model.logits(theta), action, counts)
    assert np.allclose(ev.grad, _fd_grad(model, theta, action, counts), rtol=1e-5, atol=1e-5)
    # Minus the Hessian, by differences of the analytic gradient.
    H = np.zeros((3, 3))
    for k in range(3):
        tp, tm = theta.copy(), theta.copy()
        tp[k] += 1e-6
        tm[k] -= 1e-6
        H[:, k] = (
            -(
                evaluate(*model.logits(tp), action, counts).grad
                - evaluate(*model.logits(tm), action, counts).grad
            )
            / 2e-6
        )
    assert np.allclose(information(model.F, ev.p, counts), H, rtol=1e-4, atol=1e-4)


def test_the_probabilities_are_the_softmax_of_the_weighted_features():
    model, action, _ = _random_linear(3, n=5)
    theta = np.array([0.5, 1.0, 2.0])
    z, _ = model.logits(theta)
    ev = evaluate(z, model.F, action)
    for i in range(5):
        logits = [sum(theta[k] * model.F[k, a, i] for k in range(3)) for a in range(4)]
        p = np.exp(logits) / np.exp(logits).sum()
        assert np.allclose(ev.p[:, i], p)
    assert math.isclose(ev.loglik, float(np.log(ev.p[action, np.arange(5)]).sum()))


@pytest.mark.parametrize("model_kind", ["q", "distance"])
def test_gamma_model_gradient_matches_finite_differences(model_kind, modules5, planted_demos):
    from modarb.demos import load_demos
    from modarb.irl.features import build_instances

    inst = build_instances(load_demos(planted_demos), modules5)
    model = GammaModel(inst, modules5, model_kind)
    theta = np.array([1.0, 1.5, 0.4, 0.6, 0.3, 0.2])
    ev = evaluate(*model.logits(theta), inst.action)
    fd = _fd_grad(model, theta, inst.action, None, h=1e-6)
    assert np.allclose(ev.grad, fd, rtol=1e-4, atol=1e-3 * max(1.0, np.abs(fd).max()))


def test_known_optimum_of_hand_built_decisions():
    """Class 0 favours action 0 at every decision, class 1 action 1 at the odd ones: with the
    action counts chosen below the likelihood's maximum is known in closed form."""
    # Even decisions: only class 0 speaks, F0 = [1, 0, 0, 0]; odd: only class 1, F1 = [0, 2, 0, 0].
    # p(a0 | even) = e^w0 / (e^w0 + 3); p(a1 | odd) = e^(2 w1) / (e^(2 w1) + 3).
    n_even, k_even = 400, 300  # 300 of 400 even decisions take action 0
    n_odd, k_odd = 400, 100  # 100 of 400 odd decisions take action 1
    F = np.zeros((2, 4, n_even + n_odd))
    F[0, 0, :n_even] = 1.0
    F[1, 1, n_even:] = 2.0
    action = np.concatenate(
        [
            np.zeros(k_even),
            np.array([1, 2, 3])[np.arange(n_even - k_even) % 3],
            np.ones(k_odd),
            np.array([0, 2, 3])[np.arange(n_odd - k_odd) % 3],
        ]
    ).astype(np.int64)
    w0 = math.log(3 * k_even / (n_even - k_even))
    w1 = 0.5 * math.log(3 * k_odd / (n_odd - k_odd))
    model = LinearModel(F, ("w0", "w1"))
    episode = np.arange(len(action)) // 8
    r = fit_model(model, action, episode, np.ones(2), FitConfig(bootstrap=0, folds=0, profile=True))
    assert r.optimum.converged
    assert np.allclose(r.theta, [w0, w1], atol=1e-5)
    # The exact standard error of a one-parameter logit: 1 / sqrt(n p (1 - p) * scale^2).
    p0 = k_even / n_even
    assert math.isclose(r.param("w0").se, 1 / math.sqrt(n_even * p0 * (1 - p0)), rel_tol=1e-4)
    lo, hi = r.param("w0").profile
    assert lo < w0 < hi


def test_a_weight_at_its_bound_and_an_unidentified_one():
    """A class pushing away from the actions taken is fitted at 0; a class whose values never
    differ between actions is reported as not identified."""
    n = 200
    F = np.zeros((2, 4, n))
    F[0, 0] = 1.0  # argues for action 0, which is never taken
    F[1] = 5.0  # the same value for every action
    action = np.arange(n) % 3 + 1
    model = LinearModel(F, ("a", "b"))
    r = fit_model(model, action, np.arange(n) // 10, np.ones(2), FitConfig(bootstrap=5, folds=2))
    a, b = r.param("a"), r.param("b")
    assert a.estimate == 0.0 and a.at_bound and a.profile[0] == 0.0
    assert not b.identified and b.estimate is None
    assert any("not identified" in note for note in r.notes)


def test_a_fit_that_stops_early_says_so():
    model, action, _ = _random_linear(4)
    import scipy.optimize

    real = scipy.optimize.minimize

    def one_step(*args, **kwargs):
        kwargs["options"] = {**kwargs.get("options", {}), "maxiter": 1}
        return real(*args, **kwargs)

    scipy.optimize.minimize = one_step
    try:
        opt = maximise(model, action, np.ones(len(action)), [np.full(3, 5.0)])
    finally:
        scipy.optimize.minimize = real
    assert not opt.converged
    assert opt.message.startswith("did not converge")
    assert np.isfinite(opt.loglik)
