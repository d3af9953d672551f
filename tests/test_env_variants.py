"""The named env variants (MiniGrid-style ids by size and difficulty) and the env's default
difficulty, as docs/domain.md lists them."""

import re
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import modarb  # noqa: F401  (registers the ids)
from modarb.env import DEFAULT_P_CHASE, DEFAULT_P_OBSTACLE, DIFFICULTIES, VARIANTS

DOC = Path(__file__).parents[1] / "docs" / "domain.md"


@pytest.mark.parametrize("env_id", sorted(VARIANTS))
def test_every_variant_passes_check_env(env_id, human_frames_without_the_wait):
    env = gym.make(env_id)
    kwargs = VARIANTS[env_id]
    cfg = env.unwrapped.config
    assert (cfg.size, cfg.p_obstacle, cfg.p_chase) == (
        kwargs["size"], kwargs["p_obstacle"], kwargs["p_chase"],
    )  # fmt: skip
    assert env.spec.max_episode_steps == 1000
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)


def test_the_docs_table_is_the_registry():
    rows = re.findall(
        r"^\| `(modarb/PredatorPrize-\d+x\d+-\w+-v0)` \| (\d+) \| ([\d.]+) \| ([\d.]+) \|",
        DOC.read_text(),
        re.M,
    )
    documented = {i: {"size": int(m), "p_obstacle": float(o), "p_chase": float(c)}
                  for i, m, o, c in rows}  # fmt: skip
    assert documented == VARIANTS


def test_difficulties_fall_in_the_thesis_bands():
    sums = [round(po + pc, 9) for po, pc in DIFFICULTIES.values()]
    assert sums[0] < 0.833 <= sums[1] < 1.167 <= sums[2]


def test_the_default_env_is_the_9x9_easy_variant():
    a = gym.make("modarb/PredatorPrize-v0").unwrapped.config
    b = gym.make("modarb/PredatorPrize-9x9-Easy-v0").unwrapped.config
    assert a == b and (a.p_obstacle, a.p_chase) == (DEFAULT_P_OBSTACLE, DEFAULT_P_CHASE)
    obs_a, _ = gym.make("modarb/PredatorPrize-v0").reset(seed=4)
    obs_b, _ = gym.make("modarb/PredatorPrize-9x9-Easy-v0").reset(seed=4)
    np.testing.assert_array_equal(obs_a, obs_b)


def test_the_default_difficulty_is_one_the_default_modules_often_solve(modules9):
    """docs/domain.md's rates, over trial seeds 0-1999 (the engine is deterministic): about
    two successes in three at the default difficulty, under 1 % at the thesis's world's."""
    from modarb.engine import run_trials

    seeds = np.arange(2000)
    for arb, easy, thesis in (("combination", 65.0, 0.6), ("selection", 64.8, 0.1),
                              ("voting", 65.5, 0.0)):  # fmt: skip
        r = run_trials(modules9, arb, seeds, DEFAULT_P_OBSTACLE, DEFAULT_P_CHASE)
        assert f"{r.success.mean():.1%}" == f"{easy:.1f}%", arb
        r = run_trials(modules9, arb, seeds, 0.2, 1.0)
        assert f"{r.success.mean():.1%}" == f"{thesis:.1f}%", arb
