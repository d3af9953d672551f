"""ModularAgent in the Gymnasium env."""

import gymnasium as gym
import numpy as np
import pytest

from modarb.arbitration import ARBITRATORS
from modarb.arbitration.agent import ModularAgent


@pytest.mark.parametrize("arbitrator", [a for a in ARBITRATORS if a != "w-learning"])
def test_explain_predicts_the_next_action_and_lists_every_object(modules5, arbitrator):
    env = gym.make("modarb/PredatorPrize-v0", size=5, max_steps=30)
    obs, _info = env.reset(seed=4)
    agent = ModularAgent(modules5, arbitrator=arbitrator, seed=4)
    for _ in range(10):
        trace = agent.explain(obs)
        n_obj = int(obs[1].sum() + obs[2].sum() + obs[3].sum())
        assert len(trace.instances) == n_obj
        assert [i.cls for i in trace.instances] == sorted(
            (i.cls for i in trace.instances), key=["obstacle", "predator", "prize"].index
        )
        text = trace.format()
        assert arbitrator in text and "->" in text
        action = agent.act(obs)
        assert action == trace.action
        obs, _, term, trunc, _ = env.step(action)
        if term or trunc:
            break


@pytest.mark.parametrize("arbitrator", [a for a in ARBITRATORS if a != "w-learning"])
def test_decider_is_the_instance_the_reason_names(modules5, arbitrator):
    env = gym.make("modarb/PredatorPrize-v0", size=5, max_steps=30)
    obs, _info = env.reset(seed=2)
    agent = ModularAgent(modules5, arbitrator=arbitrator, seed=2)
    single = ARBITRATORS[arbitrator].single_decider
    assert single == (arbitrator in ("selection", "top-q", "negotiated-w"))
    for _ in range(10):
        trace = agent.explain(obs)
        if not single or not trace.instances:
            assert trace.decider is None
        else:
            named = trace.instances[trace.decider]
            assert f"{named.cls} at {named.position}" in trace.reason
            assert named.vote is not None
            assert all(i.vote is None for k, i in enumerate(trace.instances) if k != trace.decider)
        obs, _, term, trunc, _ = env.step(agent.act(obs))
        if term or trunc:
            break


def test_printing_an_explanation_shows_its_table(modules5, capsys):
    env = gym.make("modarb/PredatorPrize-v0", size=5)
    obs, _ = env.reset(seed=0, options={"layout": "X....\n.....\n..A*.\n.#...\n....."})
    trace = ModularAgent(modules5, arbitrator="voting", seed=0).explain(obs)
    print(trace)
    shown = capsys.readouterr().out
    assert shown == trace.format() + "\n"
    assert shown.startswith("decision at agent (2, 2) by voting")
    assert "Explanation(" not in shown and "  prize " in shown and "  -> " in shown


def test_instances_carry_their_relative_state(modules5):
    env = gym.make("modarb/PredatorPrize-v0", size=5)
    layout = "X....\n.....\n..A*.\n.#...\n....."
    obs, _ = env.reset(seed=0, options={"layout": layout})
    trace = ModularAgent(modules5, seed=0).explain(obs)
    by_cls = {i.cls: i for i in trace.instances}
    assert by_cls["prize"].offset == (0, 1)
    assert by_cls["obstacle"].offset == (1, -1)
    assert by_cls["predator"].offset == (-2, -2)
    np.testing.assert_array_equal(
        by_cls["prize"].q, modules5.tables["prize"][(0 + 4) * 9 + (1 + 4)]
    )


def test_agent_rejects_bad_input(modules5):
    with pytest.raises(ValueError, match="arbitrator must be one of"):
        ModularAgent(modules5, arbitrator="dictator")
    with pytest.raises(ValueError, match="modules must be a ModuleSet"):
        ModularAgent({"prize": None})
    with pytest.raises(ValueError, match="tau"):
        ModularAgent(modules5, tau=-1)
    with pytest.raises(ValueError, match="size_policy"):
        ModularAgent(modules5, size_policy="wrap")
    with pytest.raises(ValueError, match="shape"):
        ModularAgent(modules5).act(np.zeros((3, 5, 5)))


def test_larger_world_uses_clipped_tables_and_strict_refuses(modules5):
    env = gym.make("modarb/PredatorPrize-v0", size=9)
    obs, _ = env.reset(seed=1)
    assert ModularAgent(modules5, seed=1).act(obs) in range(4)
    with pytest.raises(ValueError, match="strict"):
        ModularAgent(modules5, seed=1, size_policy="strict").act(obs)
