"""A recorded episode shared by the replay tests, and an independent replay of it."""

import gymnasium as gym
import pytest

from modarb.arbitration.agent import ModularAgent
from modarb.replay import record_episode

SEED = 0
MAX_STEPS = 50
WORLD = {"p_obstacle": 0.2, "p_chase": 1.0}
"""The thesis's world defaults (harder than the env's): selection truncated at 50 steps."""


@pytest.fixture(scope="session")
def episode(modules9):
    """Module Selection on the thesis's 9 x 9 world (a decider at every step), 50 steps."""
    return record_episode(
        modules9, arbitrator="selection", seed=SEED, max_steps=MAX_STEPS, **WORLD
    )


def play_again(modules, arbitrator, seed, max_steps, n):
    """``(frame, explanation, reward so far)`` of the first ``n`` steps, played afresh with
    the env from Gymnasium's registry and a new agent (nothing of modarb.replay)."""
    env = gym.make(
        "modarb/PredatorPrize-v0", max_steps=max_steps, render_mode="rgb_array", **WORLD
    ).unwrapped
    agent = ModularAgent(modules, arbitrator=arbitrator, seed=seed)
    obs, _ = env.reset(seed=seed)
    out, total = [], 0.0
    for _ in range(n):
        exp = agent.explain(obs)
        out.append((env.render(), exp, total))
        obs, reward, term, trunc, _ = env.step(agent.act(obs))
        total += reward
        if term or trunc:
            break
    return out


@pytest.fixture(scope="session")
def fresh(modules9):
    """The first 12 steps of the fixture's episode, played again independently."""
    return play_again(modules9, "selection", SEED, MAX_STEPS, 12)
