"""A user-defined module class, trained and used without changing modarb."""

import gymnasium as gym
import numpy as np

from modarb.arbitration.agent import ModularAgent
from modarb.engine import run_trials
from modarb.modules import ModuleClass, train_modules
from modarb.modules.relstate import state_index


def test_cautious_predator_class_trains_and_plays():
    # A second kind of predator module: a heavier penalty, a longer horizon, and trained
    # against a predator that chases only half of the time.
    wary = ModuleClass(
        "wary-predator",
        reward=-200.0,
        gamma=0.3,
        plane="predator",
        contact="capture",
        terminal=True,
        motion="chase",
        p_chase=0.5,
    )
    base = train_modules(size=5, episodes=4)
    extra = train_modules([wary], size=5, episodes=4)
    q = extra.tables["wary-predator"]
    # Stepping onto an adjacent predator is the worst move of its row.
    for a, (dr, dc) in enumerate([(-1, 0), (1, 0), (0, -1), (0, 1)]):
        row = q[state_index(dr, dc, 5)]
        assert row.argmin() == a and row[a] < -50.0, (dr, dc, row)
    mixed = base.replace(extra, "wary-predator", replaces="predator")
    assert mixed.names == ("prize", "obstacle", "wary-predator")

    env = gym.make("modarb/PredatorPrize-v0", size=5, max_steps=50)
    agent = ModularAgent(mixed, arbitrator="combination", seed=3)
    obs, _ = env.reset(seed=3)
    done = False
    while not done:
        obs, _, term, trunc, _ = env.step(agent.act(obs))
        done = term or trunc
    res = run_trials(mixed, "combination", np.arange(20), world=env.unwrapped.config)
    assert len(res) == 20


def test_two_classes_on_one_plane_work_in_the_agent():
    goal = ModuleClass("prize-far", reward=5.0, gamma=0.9, plane="prize")
    base = train_modules(size=5, episodes=3)
    extra = train_modules([goal], size=5, episodes=3)
    from modarb.modules import ModuleSet

    both = ModuleSet(
        classes=base.classes + extra.classes,
        tables={**base.tables, **extra.tables},
        config=base.config,
    )
    env = gym.make("modarb/PredatorPrize-v0", size=5)
    obs, info = env.reset(seed=0)
    agent = ModularAgent(both, seed=0)
    trace = agent.explain(obs)
    n_prize = info["n_prizes"]
    assert sum(i.cls == "prize-far" for i in trace.instances) == n_prize
    assert sum(i.cls == "prize" for i in trace.instances) == n_prize
