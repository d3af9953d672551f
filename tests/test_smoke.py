import gymnasium as gym

import modarb


def test_env_registered_and_resets():
    env = gym.make("modarb/PredatorPrize-v0", size=5)
    obs, info = env.reset(seed=0)
    assert obs.shape == (4, 5, 5)
    assert info["n_prizes"] >= 1
    assert modarb.__version__
