"""Stable-Baselines3's env checker on ``modarb/PredatorPrize-v0``, warnings as errors."""

import warnings

import gymnasium as gym
import numpy as np
import pytest

from modarb.baselines.encoding import EgocentricObservation, egocentric, make_env
from modarb.env import ENV_ID, register_envs

# Stable-Baselines3 is the baselines extra: without it this file is skipped (a failure where
# MODARB_REQUIRE_EXTRAS=1, as CI sets it; tests/conftest.py).
check_env = pytest.importorskip("stable_baselines3.common.env_checker").check_env


def _check(env, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, **kwargs)


def test_sb3_checks_the_env_the_baselines_train_on():
    """The registered env, egocentric, with the training task distribution: no warning."""
    _check(make_env(max_steps=50, p_obstacle=(0.0, 0.25, 0.5), p_chase=(0.5, 1.0), seed=1))
    _check(make_env(size=5))


def test_sb3_checks_the_raw_env_without_a_warning():
    """The raw planes (a MultiBinary space) pass SB3's checker with warnings as errors."""
    register_envs()
    _check(gym.make(ENV_ID).unwrapped)
    _check(gym.make(ENV_ID, size=5).unwrapped)


def test_egocentric_window_is_centred_on_the_agent():
    env = EgocentricObservation(gym.make(ENV_ID, size=5, disable_env_checker=True))
    obs, _ = env.reset(seed=4)
    raw = env.unwrapped._observation()
    x = obs.reshape(4, 9, 9)
    (ar, ac), (pr, pc) = (np.argwhere(raw[k])[0] for k in (0, 1))
    assert x[0, 4 + pr - ar, 4 + pc - ac] == 1 and x[0].sum() == 1
    assert x[1].sum() == raw[2].sum() and x[2].sum() == raw[3].sum()
    assert x[3].sum() == 25 and x[3, 4, 4] == 1
    np.testing.assert_array_equal(egocentric(raw), obs)
    with pytest.raises(ValueError, match="planes"):
        egocentric(np.zeros((3, 5, 5), dtype=np.uint8))


def test_doctests():
    import doctest

    import modarb.baselines.encoding

    result = doctest.testmod(modarb.baselines.encoding)
    assert result.attempted > 0 and result.failed == 0
