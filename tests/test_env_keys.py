"""Keyboard play for scripts: the env's key map drives Gymnasium's own ``play`` headless."""

import gymnasium as gym
import numpy as np
import pytest

from modarb.domain.rules import ACTION_NAMES
from modarb.env import ENV_ID, PredatorPrizeEnv


@pytest.fixture
def pygame(monkeypatch):
    import matplotlib

    backend = matplotlib.get_backend()
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    monkeypatch.setenv("SDL_AUDIODRIVER", "dummy")
    import pygame

    yield pygame
    pygame.quit()
    # Importing gymnasium.utils.play switches matplotlib to TkAgg, which a headless run
    # cannot load: the tests after this one get their backend back.
    matplotlib.use(backend)


def test_the_key_map_presses_each_action_by_its_arrow_and_wasd(pygame):
    keys = PredatorPrizeEnv().get_keys_to_action()
    expected = {}
    for action, (name, letter) in enumerate(zip(ACTION_NAMES, "wsad", strict=True)):
        expected[(getattr(pygame, f"K_{name.upper()}"),)] = action
        expected[(getattr(pygame, f"K_{letter}"),)] = action
    assert keys == expected
    assert sorted(set(keys.values())) == list(range(len(ACTION_NAMES)))


def test_gymnasium_play_steps_the_env_with_the_keys_pressed(pygame):
    from gymnasium.utils.play import play

    seed = 3
    presses = [pygame.K_RIGHT, pygame.K_s, pygame.K_LEFT, pygame.K_w, pygame.K_d, pygame.K_DOWN]
    seen: list[tuple[int, np.ndarray, float]] = []

    def press(key, down):
        kind = pygame.KEYDOWN if down else pygame.KEYUP
        pygame.event.post(pygame.event.Event(kind, key=key, mod=0, unicode="", scancode=0))

    def callback(obs_t, obs_tp1, action, rew, terminated, truncated, info):
        seen.append((int(action), obs_tp1.copy(), float(rew)))
        press(presses[len(seen) - 1], False)
        if len(seen) < len(presses):
            press(presses[len(seen)], True)
        else:
            pygame.event.post(pygame.event.Event(pygame.QUIT))

    pygame.display.init()
    pygame.display.set_mode((1, 1))
    press(presses[0], True)
    env = gym.make(ENV_ID, render_mode="rgb_array")
    play(env, seed=seed, fps=200, wait_on_player=True, callback=callback)

    assert [a for a, _, _ in seen] == [3, 1, 2, 0, 3, 1]
    again = gym.make(ENV_ID)
    again.reset(seed=seed)
    for action, obs, rew in seen:
        obs2, rew2, term, trunc, _ = again.step(action)
        assert np.array_equal(obs, obs2) and rew == rew2
        assert not (term or trunc)  # the scripted keys stay within one episode


def test_matplotlib_still_draws_after_the_play_tests():
    """Runs after the tests above (pytest keeps file order): their fixture gave matplotlib
    its backend back, so a figure can be drawn headless."""
    import matplotlib.pyplot as plt

    fig = plt.figure()
    fig.canvas.draw()
    plt.close(fig)
