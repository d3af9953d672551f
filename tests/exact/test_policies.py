"""Exact policy values against Monte Carlo through the Gymnasium env, and the flat learner."""

from __future__ import annotations

import numpy as np
import pytest

from modarb.domain.config import WorldConfig
from modarb.domain.layout import parse_layout
from modarb.env import PredatorPrizeEnv
from modarb.exact import mdp
from modarb.exact.flat import QLearningConfig, fraction_closed, q_learning, steps_to_reach

SMALL = "X...\n.#*.\n..A.\n*..#"


def _monte_carlo(layout_text, p_chase, horizon, choose, episodes, seed):
    """``(cum_reward, success)`` per episode of ``choose(t, obs, s, rng)`` in the env."""
    layout = parse_layout(layout_text)
    env = PredatorPrizeEnv(size=layout.size, p_chase=p_chase, max_steps=horizon)
    model = mdp.build_model(layout, p_chase, WorldConfig(size=layout.size))
    rng = np.random.default_rng(seed)
    rewards, wins = [], []
    for k in range(episodes):
        env.reset(seed=seed * 100_000 + k, options={"layout": layout_text})
        total, t = 0.0, 0
        while True:
            state, prize, _ = env.trial_arrays
            a = choose(t, model.index(state, prize), rng)
            _, r, terminated, truncated, info = env.step(a)
            total += r
            t += 1
            if terminated or truncated:
                break
        rewards.append(total)
        wins.append(info["success"])
    return model, np.array(rewards), np.array(wins, dtype=float)


def _close(mc: np.ndarray, exact: float) -> bool:
    se = mc.std(ddof=1) / np.sqrt(mc.size)
    return abs(mc.mean() - exact) <= 4 * se + 1e-9


@pytest.mark.parametrize("p_chase", [0.5, 1.0])
def test_evaluate_matches_monte_carlo_of_a_random_policy(p_chase):
    horizon = 12
    model, rew, win = _monte_carlo(
        SMALL, p_chase, horizon, lambda t, s, rng: int(rng.integers(4)), 3_000, 1
    )
    exact = mdp.evaluate(model, mdp.uniform_policy(model), horizon)
    v, p, g = exact.at(model.start)
    assert v == g  # undiscounted
    assert _close(rew, g) and _close(win, p), (rew.mean(), g, win.mean(), p)


def test_solve_matches_monte_carlo_of_its_own_policy():
    horizon = 15
    layout = parse_layout(SMALL)
    sol = mdp.solve(mdp.build_model(layout, 0.7), horizon)
    model, rew, win = _monte_carlo(
        SMALL, 0.7, horizon, lambda t, s, rng: int(sol.policy[t, s]), 2_000, 2
    )
    _, p, g = sol.at(model.start)
    assert _close(rew, g) and _close(win, p), (rew.mean(), g, win.mean(), p)
    # The optimum is at least as good as the random agent and any fixed action.
    assert g >= mdp.evaluate(model, mdp.uniform_policy(model), horizon).cum_reward[model.start]
    for a in range(4):
        fixed = mdp.evaluate(model, np.full(model.n_states, a), horizon)
        assert sol.value[model.start] >= fixed.value[model.start] - 1e-9


@pytest.mark.slow
def test_flat_q_learning_reaches_the_optimum_of_a_tiny_map():
    text = "X..\n.A*\n*.."
    layout = parse_layout(text)
    world = WorldConfig(size=3, max_steps=30)
    model = mdp.build_model(layout, 1.0, world)
    best = mdp.solve(model, 30).value[model.start]
    rand = mdp.evaluate(model, mdp.uniform_policy(model), 30).value[model.start]
    curve = q_learning(model, layout, QLearningConfig(steps=20_000, checkpoints=6), world)
    assert curve.value[-1] == pytest.approx(best)
    frac = fraction_closed(curve.value, rand, best)
    assert frac[-1] == pytest.approx(1.0)
    assert steps_to_reach(curve.steps, frac, 1.0 - 1e-9) <= 20_000
    assert np.all(np.diff(curve.steps) > 0) and curve.episodes[-1] > 0
    again = q_learning(model, layout, QLearningConfig(steps=20_000, checkpoints=6), world)
    assert np.array_equal(again.q, curve.q)  # same seed, same learning
