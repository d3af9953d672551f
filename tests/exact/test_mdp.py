"""The exact model and solver: hand-worked values, and the model against rules.step."""

from __future__ import annotations

import numpy as np
import pytest

from modarb.domain.config import WorldConfig
from modarb.domain.layout import draw_map, parse_layout
from modarb.domain.rng import new_rng
from modarb.domain.rules import (
    DOWN,
    F_CAPTURED,
    F_SUCCESS,
    RIGHT,
    predator_action,
    predator_distribution,
    step,
)
from modarb.exact import mdp

CORNER = "A*X\n...\n..."
"""Agent (0,0), prize (0,1), predator (0,2): Right collects the prize unless the predator
steps Left onto it (probability p_chase + (1 - p_chase)/4)."""


def _always(model: mdp.Model, action: int) -> np.ndarray:
    return np.full(model.n_states, action, dtype=np.int64)


@pytest.mark.parametrize("p_chase", [0.0, 0.4, 1.0])
def test_one_step_next_to_the_predator(p_chase):
    model = mdp.build_model(parse_layout(CORNER), p_chase)
    p_left = p_chase + (1 - p_chase) / 4  # the predator's only way to (0, 1)
    right = mdp.evaluate(model, _always(model, RIGHT), horizon=1).at(model.start)
    assert right == pytest.approx((-100 * p_left + 10 * (1 - p_left), 1 - p_left, right[0]))
    # With one step the optimum stays off the prize (worth 0; Right is negative) ...
    best = mdp.solve(model, horizon=1)
    assert best.at(model.start) == (0.0, 0.0, 0.0)
    assert best.policy[0, model.start] != RIGHT
    # ... while the most successful one-step policy goes Right.
    assert mdp.solve(model, 1, objective="success").value[model.start] == pytest.approx(1 - p_left)


@pytest.mark.parametrize(("gamma", "value"), [(1.0, 10.0), (0.9, 9.0), (0.0, 0.0)])
def test_a_prize_two_steps_away_from_a_far_predator(gamma, value):
    layout = parse_layout("X....\n.....\n..A..\n.....\n..*..")
    model = mdp.build_model(layout, 0.7)
    assert mdp.solve(model, 1, gamma).at(model.start) == (0.0, 0.0, 0.0)
    for horizon in (2, 3, 50):
        sol = mdp.solve(model, horizon, gamma)
        assert sol.at(model.start) == pytest.approx((value, 1.0, 10.0))
        if horizon == 2:
            assert sol.policy[0, model.start] == DOWN  # the only way (ties: success first)


def test_two_prizes_in_a_row_are_discounted_once():
    layout = parse_layout("X....\n.....\n..A**\n.....\n.....")
    model = mdp.build_model(layout, 0.5)
    assert mdp.solve(model, 1).at(model.start) == pytest.approx((10.0, 0.0, 10.0))
    assert mdp.solve(model, 2, 0.5).at(model.start) == pytest.approx((15.0, 1.0, 20.0))


@pytest.mark.parametrize(("r_obstacle", "value"), [(-10.0, 0.0), (-5.0, 5.0), (-20.0, -10.0)])
def test_every_path_to_the_prize_crosses_an_obstacle(r_obstacle, value):
    # Agent (1,1), prize (2,2), obstacles (1,2) and (2,1), predator (0,0) always chasing.
    # Both two-step routes end step 1 on an obstacle, then collect the last prize: worth
    # 10 + r_obstacle, a sure success (the predator, one step behind, reaches (0,1) or (1,0)
    # and then (0,2)/(1,1)/(2,0)..., never (2,2) or a swap). The other first moves, Up to
    # (0,1) or Left to (1,0), meet the predator there with probability 1/2 (its tie):
    # worth at most -50. So the optimum is the route, even at r_obstacle = -20.
    layout = parse_layout("X..\n.A#\n.#*")
    world = WorldConfig(size=3, r_obstacle=r_obstacle)
    model = mdp.build_model(layout, 1.0, world)
    assert mdp.solve(model, 2).at(model.start) == pytest.approx((value, 1.0, value))
    up = mdp.evaluate(model, np.full(model.n_states, 0), 1).at(model.start)
    assert up == pytest.approx((-50.0, 0.0, -50.0))


def test_bad_options_are_value_errors_naming_the_field():
    layout = parse_layout(CORNER)
    with pytest.raises(ValueError, match="p_chase"):
        mdp.build_model(layout, 1.5)
    model = mdp.build_model(layout, 1.0)
    with pytest.raises(ValueError, match="horizon"):
        mdp.solve(model, 0)
    with pytest.raises(ValueError, match="gamma"):
        mdp.solve(model, 5, gamma=1.2)
    with pytest.raises(ValueError, match="objective"):
        mdp.solve(model, 5, objective="fun")
    with pytest.raises(ValueError, match="policy"):
        mdp.evaluate(model, np.zeros((model.n_states, 4)), 5)
    with pytest.raises(ValueError, match=r"world\.size"):
        mdp.build_model(layout, 1.0, WorldConfig(size=5))
    big = parse_layout("A" + "*" * 8 + "\n" + "\n".join(["X" + "*" * 8] + ["*" * 9] * 7))
    with pytest.raises(ValueError, match=r"layout: .* states"):
        mdp.build_model(big, 1.0)


@pytest.mark.parametrize("p_chase", [0.0, 0.5, 1.0])
def test_predator_distribution_is_the_law_of_predator_action(p_chase):
    rng = new_rng(11, 0)
    scratch, probs = np.zeros(4), np.zeros(4)
    n = 20_000
    for pr, pc, ar, ac in [(0, 0, 2, 2), (2, 2, 0, 4), (4, 4, 4, 0), (1, 3, 1, 3), (0, 4, 3, 1)]:
        predator_distribution(pr, pc, ar, ac, 5, p_chase, probs)
        assert probs.sum() == pytest.approx(1.0)
        counts = np.zeros(4)
        for _ in range(n):
            counts[predator_action(pr, pc, ar, ac, 5, p_chase, rng, scratch)] += 1
        # 5 binomial standard deviations (plus one count): deterministic seed, never flaky.
        sd = np.sqrt(n * probs * (1 - probs))
        assert np.all(np.abs(counts - n * probs) <= 5 * sd + 1), (counts, n * probs)
        assert np.all((counts == 0) == (probs == 0))


def _outcome(model: mdp.Model, state, prize, flags) -> int:
    if flags & F_CAPTURED:
        return mdp.CAPTURED
    if flags & F_SUCCESS:
        return mdp.SUCCESS
    return model.index(state, prize)


@pytest.mark.parametrize(("seed", "p_chase"), [(3, 1.0), (5, 0.6), (8, 0.0)])
def test_the_model_matches_sampled_rules_step(seed, p_chase):
    """For states along sampled trajectories, the model's distribution over (next state,
    reward) equals the empirical distribution of rules.step within 5 standard deviations."""
    layout = draw_map(5, 0.2, 0.2, seed)
    world = WorldConfig(size=5)
    model = mdp.build_model(layout, p_chase, world)
    params = world.params(p_chase, limit=10**9)
    comp, scratch = np.zeros(3), np.zeros(4)
    walk = np.random.default_rng(seed)
    wrng = new_rng(seed, 0)
    state, prize, obstacle = layout.arrays()
    checked = 0
    n = 1_500
    while checked < 12:
        a = int(walk.integers(4))
        s = model.index(state, prize)
        expected: dict[tuple[int, float], float] = {}
        pos = s % model.predator.shape[0]
        for b in range(4):
            key = (int(model.next_state[s, a, b]), float(model.reward[s, a, b]))
            expected[key] = expected.get(key, 0.0) + model.predator[pos, b]
        seen: dict[tuple[int, float], int] = {}
        for _ in range(n):
            st, pz = state.copy(), prize.copy()
            flags = step(st, pz, obstacle, a, params, wrng, comp, scratch)
            key = (_outcome(model, st, pz, flags), float(comp.sum()))
            seen[key] = seen.get(key, 0) + 1
        expected = {k: p for k, p in expected.items() if p > 0}
        assert set(seen) == set(expected)
        for key, p in expected.items():
            assert abs(seen[key] - n * p) <= 5 * np.sqrt(n * p * (1 - p)) + 1
        checked += 1
        flags = step(state, prize, obstacle, a, params, wrng, comp, scratch)
        if flags & (F_CAPTURED | F_SUCCESS):
            state, prize, obstacle = layout.arrays()
