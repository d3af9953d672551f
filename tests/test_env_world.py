"""The env built from a world value: ``PredatorPrizeEnv(world=..., **overrides)``."""

import gymnasium as gym
import numpy as np
import pytest

from modarb.domain.config import WorldConfig
from modarb.env import DEFAULT_WORLD, PredatorPrizeEnv, PredatorPrizeMOEnv

FLAT = {
    "size": 7,
    "p_prize": 0.3,
    "p_obstacle": 0.25,
    "p_chase": 0.8,
    "max_steps": 40,
    "r_prize": 5.0,
    "r_obstacle": -3.0,
    "r_predator": -50.0,
    "rules": "original",
}
WORLD = WorldConfig(**FLAT)


def episode(env, seed, n=60):
    """Observations, rewards, ends and reward components of one seeded episode of random
    actions (at most ``n`` steps)."""
    obs, info = env.reset(seed=seed)
    out = [(obs, 0.0, False, False, info["reward_components"])]
    actions = np.random.default_rng(seed).integers(0, 4, n)
    for a in actions:
        obs, r, te, tr, info = env.step(int(a))
        out.append((obs, r, te, tr, info["reward_components"]))
        if te or tr:
            break
    return out


def assert_same(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x[0], y[0])
        assert x[1:4] == y[1:4]
        np.testing.assert_array_equal(x[4], y[4])


def test_an_env_from_a_world_plays_as_the_env_from_its_fields():
    by_world = PredatorPrizeEnv(world=WORLD)
    by_fields = PredatorPrizeEnv(**FLAT)
    assert by_world.config == by_fields.config == WORLD
    assert by_world.config is WORLD
    for seed in (0, 3, 11):
        assert_same(episode(by_world, seed), episode(by_fields, seed))
    made = gym.make("modarb/PredatorPrize-v0", world=WORLD, max_episode_steps=1000)
    assert made.unwrapped.config == WORLD
    assert_same(episode(made, 3), episode(by_fields, 3))


def test_keyword_fields_replace_single_fields_of_the_world():
    env = PredatorPrizeEnv(world=WORLD, p_chase=0.3, size=5)
    assert env.config == WorldConfig(**{**FLAT, "p_chase": 0.3, "size": 5})
    assert env.observation_space.shape == (4, 5, 5)
    assert_same(episode(env, 2), episode(PredatorPrizeEnv(**{**FLAT, "p_chase": 0.3, "size": 5}), 2))
    # Without a world the fields replace those of the env's default world.
    assert PredatorPrizeEnv().config == DEFAULT_WORLD
    assert PredatorPrizeEnv(size=5).config == WorldConfig(size=5, p_obstacle=0.1, p_chase=0.5)


def test_the_mo_twin_and_for_layout_take_a_world():
    mo = PredatorPrizeMOEnv(world=WORLD)
    assert mo.config == WORLD
    np.testing.assert_array_equal(mo.reward_space.low, [0.0, -3.0, -50.0])
    assert PredatorPrizeEnv.for_layout(None, world=WORLD).config == WORLD
    env = PredatorPrizeEnv.for_layout("X..\n.A.\n..*", world=WORLD)
    assert env.config == WORLD.with_fields(size=3)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"world": WORLD, "sise": 5}, "unknown world field\\(s\\) sise; a world has size"),
        ({"p_obstacles": 0.1}, "unknown world field\\(s\\) p_obstacles"),
        ({"world": {"size": 5}}, "world must be a WorldConfig"),
        ({"world": WORLD, "size": "9"}, "size must be an integer"),
        ({"world": WORLD, "rules": "thesis"}, "rules must be one of standard, original"),
        ({"world": WORLD, "p_chase": True}, "p_chase must be a number"),
        ({"world": WorldConfig(p_prize=0.3), "p_obstacle": 0.9}, "p_prize \\+ p_obstacle"),
    ],
)
def test_bad_worlds_and_fields_raise_naming_the_field(kwargs, message):
    with pytest.raises(ValueError, match=message):
        PredatorPrizeEnv(**kwargs)
