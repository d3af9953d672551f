"""The engine under the original rules: the same trials as the env with ModularAgent, and the
agent's original rules (vision, coin-flip ties, selection's later instance, its softmax)."""

import gymnasium as gym
import numpy as np
import pytest

from modarb.arbitration import ARBITRATORS, selection, voting
from modarb.arbitration.agent import ModularAgent
from modarb.arbitration.rules import AGENT_RULES, AgentRules, agent_rules
from modarb.domain.config import WorldConfig
from modarb.domain.rng import argmax_coin, new_rng
from modarb.engine import record_trial, run_trials
from modarb.env import PLANE_PREDATOR

from .test_engine import by_speed
from .test_engine import play_env as play_engine_env

ORIGINAL = AGENT_RULES["original"].params()


def play_env(modules, arbitrator, seed, world, rules="original", agent=None, tau=None):
    traj, cum, info, _, _ = play_engine_env(
        modules, arbitrator, seed, world, None, rules, agent, tau
    )
    return traj, cum, info


@pytest.mark.parametrize("arbitrator", by_speed(ARBITRATORS, fast=("combination",)))
def test_engine_trials_equal_env_episodes_under_the_original_rules(
    modules9, modules9_w, arbitrator
):
    modules = modules9_w if arbitrator == "w-learning" else modules9
    world = WorldConfig(p_obstacle=0.3, p_chase=0.3, max_steps=150)
    seeds = np.arange(120)
    res = run_trials(modules, arbitrator, seeds, world=world, rules="original")
    for s in seeds:
        traj, cum, info = play_env(modules, arbitrator, int(s), world)
        rec = record_trial(modules, arbitrator, int(s), world=world, rules="original")
        np.testing.assert_array_equal(traj, rec)
        assert res.cum_reward[s] == cum
        assert res.steps[s] == info["steps"]
        assert res.collected[s] == info["collected"]
        assert res.success[s] == info["success"] and res.captured[s] == info["captured"]
    # The published metric counts a capture +100 instead of -100.
    np.testing.assert_array_equal(res.cum_reward_published, res.cum_reward + 200.0 * res.captured)


@pytest.mark.parametrize("field", ["tie", "selection_tie", "vision", "softmax voting"])
def test_each_agent_rule_alone_matches_the_env(modules9, field):
    """Each of the agent's original rules switched alone, on the standard world."""
    if field == "softmax voting":
        agent, arb, tau = AgentRules(tie="coin"), "voting", 1.0
    elif field == "vision":
        agent, arb, tau = AgentRules(vision=(None, 3, None)), "combination", None
    elif field == "tie":
        agent, arb, tau = AgentRules(tie="coin"), "voting", None
    else:
        agent, arb, tau = AgentRules(selection_tie="last"), "selection", None
    world = WorldConfig(p_obstacle=0.2, p_chase=0.8, max_steps=120)
    res = run_trials(modules9, arb, np.arange(60), world=world, tau=tau, agent_rules=agent)
    for s in range(60):
        traj, cum, info = play_env(modules9, arb, s, world, "standard", agent, tau)
        assert res.cum_reward[s] == cum and res.steps[s] == info["steps"]
        rec = record_trial(modules9, arb, s, world=world, tau=tau, agent_rules=agent)
        np.testing.assert_array_equal(traj, rec)


def test_the_original_rule_set_changes_results(modules9):
    world = WorldConfig(p_obstacle=0.1, p_chase=0.5)
    a = run_trials(modules9, "combination", np.arange(300), world=world)
    b = run_trials(modules9, "combination", np.arange(300), world=world, rules="original")
    assert not np.array_equal(a.steps, b.steps)


def test_coin_flip_tie_rule_probabilities():
    """Four tied entries: the last 1/2, the third 1/4, the first two 1/8 each; two tied
    entries among others: 1/2 each; the maximum alone is always taken."""
    rng = new_rng(5, 1)
    n = 40_000
    counts = np.zeros(4)
    for _ in range(n):
        counts[argmax_coin(np.zeros(4), rng)] += 1
    expected = n * np.array([1 / 8, 1 / 8, 1 / 4, 1 / 2])
    sd = np.sqrt(expected * (1 - expected / n))
    assert np.all(np.abs(counts - expected) < 5 * sd), counts
    two = np.zeros(4)
    for _ in range(n // 4):
        two[argmax_coin(np.array([0.0, 2.0, 1.0, 2.0]), rng)] += 1
    assert two[0] == two[2] == 0 and abs(two[1] - two[3]) < 5 * np.sqrt(n / 16)
    assert argmax_coin(np.array([0.0, 3.0, 1.0, 2.0]), rng) == 1


def test_selection_gives_tied_instances_to_the_later_one():
    """Order prizes, obstacles, predator: the later tied instance wins."""
    q = np.array([[0.0, 4.0, 0.0, 0.0], [4.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 4.0]])
    w = q.std(axis=1)  # all three tie
    trace = np.empty(7)
    # Canonical order obstacle (0), predator (1), prize (2); original ranks 1, 2, 0.
    order = np.array([1, 2, 0])
    for seed in range(20):
        a = selection.choose(q, w, 3, 0.0, new_rng(seed, 1), trace, ORIGINAL, order)
        assert a == 0 and trace[1] == 0  # the predator (Up)
    order = np.array([2, 0, 1])  # as if the obstacle came last
    assert selection.choose(q, w, 3, 0.0, new_rng(0, 1), trace, ORIGINAL, order) == 1
    # Uniform ties (the standard rules) take each of them sometimes.
    std = AGENT_RULES["standard"].params()
    seen = {selection.choose(q, w, 3, 0.0, new_rng(s, 1), trace, std, order) for s in range(60)}
    assert seen == {0, 1, 3}


def test_selection_softmax_over_the_winners_score():
    """At tau 1 the winner's action is taken with probability e^10 / (e^10 + 3)."""
    q = np.array([[0.0, 4.0, 0.0, 0.0]])
    w = q.std(axis=1)
    trace = np.empty(5)
    rng = new_rng(3, 1)
    n = 20_000
    other = sum(
        selection.choose(q, w, 1, 1.0, rng, trace, ORIGINAL, np.zeros(1, np.int64)) != 1
        for _ in range(n)
    )
    p = 3 / (np.exp(10) + 3)
    assert abs(other - n * p) < 5 * np.sqrt(n * p) + 1
    rules = AgentRules(selection_score=0.0)
    assert rules.params().selection_score == 0.0  # at score 0 the draw is uniform


def test_voting_adds_weights_and_breaks_total_ties_by_coin_flips():
    # Two instances vote Up and Right with equal weight: the totals tie.
    q = np.array([[4.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 4.0]])
    w = q.std(axis=1)
    trace = np.empty(6)
    rng = new_rng(9, 1)
    picks = [voting.choose(q, w, 2, 0.0, rng, trace, ORIGINAL, np.arange(2)) for _ in range(4000)]
    assert set(picks) == {0, 3}
    assert abs(np.mean(np.array(picks) == 3) - 0.5) < 0.04


def test_vision_cuts_the_predator_beyond_three_cells(modules9):
    env = gym.make("modarb/PredatorPrize-v0", rules="original").unwrapped
    agent = ModularAgent(modules9, "combination", seed=0, rules="original")
    layout = "X........\n" + ".........\n" * 3 + "....A....\n" + ".........\n" * 3 + "......*.."
    obs, _ = env.reset(seed=0, options={"layout": layout})
    classes = [i.cls for i in agent.explain(obs).instances]
    assert "predator" not in classes  # 4 rows and 4 columns away
    near = layout.replace("X........\n", ".........\n").replace(
        ".........\n" * 3 + "....A", ".........\n" * 2 + ".X.......\n" + "....A"
    )
    obs, _ = env.reset(seed=0, options={"layout": near})
    assert obs[PLANE_PREDATOR, 3, 1] == 1
    assert "predator" in [i.cls for i in agent.explain(obs).instances]  # 1 row, 3 columns


def test_agent_rules_errors_name_the_field():
    with pytest.raises(ValueError, match="rules must be one of standard, original"):
        agent_rules("thesis", "rules")
    with pytest.raises(ValueError, match="tie must be one of uniform, coin"):
        AgentRules(tie="first")
    with pytest.raises(ValueError, match="vision must be None or three entries"):
        AgentRules(vision=(1, 2))
    assert agent_rules({"base": "original", "tie": "uniform"}).selection_tie == "last"
