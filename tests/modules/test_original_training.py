"""The original experiment's training procedure (TrainConfig(procedure='original'))."""

import hashlib

import numpy as np
import pytest
from typer.testing import CliRunner

from modarb.cli import app
from modarb.domain.rng import argmax_coin, new_rng
from modarb.domain.rules import ACTION_DC, ACTION_DR
from modarb.modules import PRIZE, ModuleClass, TrainConfig, load_modules, train_modules
from modarb.modules.classes import (
    ORIGINAL_CLASSES,
    ORIGINAL_OBSTACLE,
    ORIGINAL_PREDATOR,
    ORIGINAL_PRIZE,
)
from modarb.modules.relstate import state_index
from modarb.modules.training import (
    _epsilon_greedy,
    original_rates,
    train_class_counted,
    training_placements,
)

TINY = (4, 2, 4)
"""A small budget of episodes per placement (prize, obstacle, predator)."""


@pytest.fixture(scope="module")
def tiny():
    return train_modules(ORIGINAL_CLASSES, TrainConfig.original(seed=3, original_episodes=TINY))


def test_original_placements_are_the_four_corners_times_every_cell():
    m = 10
    p = training_placements(m, True, True)
    # 4 corners x 100 object cells, less the 4 with the object on the agent's corner.
    assert p.shape == (4 * m * m - 4, 4)
    cells = [(r, c) for r in range(m) for c in range(m)]
    expected = [
        (*corner, *cell)
        for corner in ((9, 9), (0, 9), (9, 0), (0, 0))
        for cell in cells
        if cell != corner
    ]
    assert [tuple(int(x) for x in row) for row in p] == expected
    # Contact that does not end the episode keeps the object on the agent's cell.
    assert training_placements(4, False, True).shape == (4 * 16, 4)
    # The standard procedure: every agent cell times every other cell.
    assert training_placements(4, True, False).shape == (16 * 15, 4)


@pytest.mark.parametrize(
    "cls, episodes, side",
    [(ORIGINAL_PRIZE, 100, 10), (ORIGINAL_OBSTACLE, 10, 10), (ORIGINAL_PREDATOR, 20, 4)],
)
def test_original_episode_counts(cls, episodes, side):
    config = TrainConfig.original(seed=0)
    k = ORIGINAL_CLASSES.index(cls)
    assert config.original_episodes[k] == episodes
    q, n_episodes, n_steps = train_class_counted(cls, config, k)
    placements = 4 * side * side - 4
    assert n_episodes == placements * episodes  # 39600 / 3960 / 1200
    assert episodes * placements <= n_steps <= 100 * episodes * placements
    assert q.shape == ((2 * 10 - 1) ** 2, 4)


def test_original_rates_per_class():
    # Prize (reinforceM1.py): greedy with probability min(0.5 + e/100, 0.95), alpha 1 - e/100.
    eps, alpha = original_rates(0, 100, 0.5, 0.95)
    assert (eps, alpha) == (0.5, 1.0)
    assert original_rates(45, 100, 0.5, 0.95)[0] == pytest.approx(0.05)
    assert original_rates(99, 100, 0.5, 0.95) == pytest.approx((0.05, 0.01))
    # Obstacle: min(e/10, 0.95): the first episode of a placement is all random.
    assert original_rates(0, 10, 0.0, 0.95) == (1.0, 1.0)
    assert original_rates(9, 10, 0.0, 0.95) == pytest.approx((0.1, 0.1))
    # Predator: min(e/20, 0.99): the cap is never reached in 20 episodes.
    assert original_rates(19, 20, 0.0, 0.99) == pytest.approx((0.05, 0.05))


def _frequencies(values, draws, seed=0):
    rng = new_rng(seed, 0)
    values = np.asarray(values, dtype=np.float64)
    counts = np.zeros(len(values))
    for _ in range(draws):
        counts[argmax_coin(values, rng)] += 1
    return counts / draws


def test_coin_flip_tie_rule_probabilities():
    """optimalActionSelect's sequential coin flips: with four ties the last action wins
    1/2, the third 1/4, the first two 1/8 each. 100 000 draws: the standard error of a
    share is at most 0.0016, the tolerance 0.006 is about 4 of them."""
    freq = _frequencies([0.0, 0.0, 0.0, 0.0], 100_000)
    np.testing.assert_allclose(freq, [1 / 8, 1 / 8, 1 / 4, 1 / 2], atol=0.006)
    # Ties at 0, 2, 3 only: the later a tie, the likelier.
    freq = _frequencies([1.0, 0.0, 1.0, 1.0], 100_000, seed=1)
    np.testing.assert_allclose(freq, [1 / 4, 0, 1 / 4, 1 / 2], atol=0.006)
    # A unique maximum is always taken.
    assert _frequencies([0.0, 2.0, 1.0, 2.0 - 1e-9], 100)[1] == 1.0


def test_epsilon_greedy_uses_the_coin_flip_rule_only_for_the_original():
    q = np.zeros((1, 4))
    rng = new_rng(5, 0)
    n = 40_000
    orig = np.bincount([_epsilon_greedy(q, 0, 0.0, True, rng) for _ in range(n)], minlength=4)
    std = np.bincount([_epsilon_greedy(q, 0, 0.0, False, rng) for _ in range(n)], minlength=4)
    # Standard error of a share at most 0.0025; tolerance 0.012.
    np.testing.assert_allclose(orig / n, [1 / 8, 1 / 8, 1 / 4, 1 / 2], atol=0.012)
    np.testing.assert_allclose(std / n, [1 / 4] * 4, atol=0.012)


def test_tiny_original_training_learns_the_prize_and_obstacle(tiny):
    q = tiny.tables["prize"]
    for a in range(4):
        dr, dc = int(ACTION_DR[a]), int(ACTION_DC[a])
        row = q[state_index(dr, dc, 10)]
        # The prize one step away in direction a: a is the unique greedy action.
        assert np.flatnonzero(row == row.max()).tolist() == [a], (dr, dc, row)
        assert row[a] == pytest.approx(10.0, abs=0.5)
    # Obstacle, gamma 0 and contact ending the episode: -10 exactly for the move onto an
    # adjacent obstacle, 0 for every other pair, including the never-updated own cell.
    o = tiny.tables["obstacle"]
    expected = np.zeros_like(o)
    for a in range(4):
        expected[state_index(int(ACTION_DR[a]), int(ACTION_DC[a]), 10), a] = -10.0
    np.testing.assert_array_equal(o, expected)


def test_predator_table_lives_in_the_vision_window(tiny):
    p = tiny.tables["predator"]
    assert p.shape == (19 * 19, 4)
    inside = np.zeros(19 * 19, dtype=bool)
    for dr in range(-3, 4):
        for dc in range(-3, 4):
            inside[state_index(dr, dc, 10)] = True
    assert np.all(p[~inside] == 0.0)
    # The predator two cells away in line moves first, one cell toward the agent: the move
    # toward it is a capture, every other move is safe (gamma 0: exactly 0).
    for dr, dc, a in ((-2, 0, 0), (2, 0, 1), (0, -2, 2), (0, 2, 3)):
        row = p[state_index(dr, dc, 10)]
        assert row[a] < 0 and np.all(np.delete(row, a) == 0.0), (dr, dc, row)
    assert tiny.by_name("predator").vision == 3 and tiny.by_name("predator").gamma == 0.0


def test_original_training_is_deterministic_per_seed(tiny):
    again = train_modules(ORIGINAL_CLASSES, TrainConfig.original(seed=3, original_episodes=TINY))
    other = train_modules(ORIGINAL_CLASSES, TrainConfig.original(seed=4, original_episodes=TINY))
    for name in tiny.names:
        np.testing.assert_array_equal(tiny.tables[name], again.tables[name])
    assert not np.array_equal(tiny.tables["prize"], other.tables["prize"])
    assert tiny.checksum == again.checksum != other.checksum


def test_original_set_round_trips_through_a_file(tiny, tmp_path):
    back = load_modules(tiny.save(tmp_path / "o.npz"))
    assert back.config == tiny.config and back.checksum == tiny.checksum
    assert back.config.to_dict() == {
        "size": 10,
        "seed": 3,
        "procedure": "original",
        "original_episodes": list(TINY),
    }


def test_standard_training_is_unchanged():
    """The standard trainer's tables, pinned (SHA-256 of the float64 tables in class order),
    as computed before the original procedure was added."""
    for kwargs, digest in (
        (
            dict(size=4, episodes=3, seed=7),
            "01e488e90c9b53728e74c0c41571a940d843c599407981ddfe6c87e63aacaa2d",
        ),
        (
            dict(size=4, episodes=2, seed=1, schedule="per-placement", lam=0.5),
            "08cacba6f6076b9598713a6e99595280060b86e120103ab3b765c3576ff26ddc",
        ),
    ):
        ms = train_modules(**kwargs)
        h = hashlib.sha256()
        for n in ms.names:
            h.update(ms.tables[n].astype("<f8").tobytes())
        assert h.hexdigest() == digest, kwargs
        assert "procedure" not in ms.config.to_dict()


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(procedure="sometimes"), "procedure"),
        (dict(procedure="original", size=10, lam=0.5), "lam"),
        (dict(procedure="original", size=10, episodes=3), "episodes"),
        (dict(procedure="original", size=10, max_episode_steps=100), "max_episode_steps"),
        (dict(procedure="original", size=10, schedule="per-placement"), "schedule"),
        (dict(procedure="original", original_episodes=(1, 0, 1)), "original_episodes"),
        (dict(procedure="original", original_episodes=(1, 1)), "original_episodes"),
    ],
)
def test_bad_original_options_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        TrainConfig(**kwargs)


def test_original_needs_a_vision_that_fits_the_size():
    with pytest.raises(ValueError, match="vision of module class 'prize'"):
        train_modules([PRIZE], TrainConfig.original())
    with pytest.raises(ValueError, match="size must be at least 10"):
        train_modules(ORIGINAL_CLASSES, TrainConfig.original(size=9))
    near = ModuleClass("near", reward=1.0, gamma=0.5, vision=2)
    ms = train_modules([near], TrainConfig.original(size=5, original_episodes=(2, 1, 1)))
    assert ms.tables["near"].shape == (81, 4)


def test_cli_train_rules_original_tiny(tmp_path):
    runner = CliRunner()
    out = tmp_path / "orig.npz"
    r = runner.invoke(app, ["train", "--rules", "original", "--episodes", "1", "--out", str(out)])
    assert r.exit_code == 0, r.output
    ms = load_modules(out)
    assert ms.config.procedure == "original" and ms.config.original_episodes == (1, 1, 1)
    assert [c.vision for c in ms.classes] == [9, 9, 3]
    assert [c.gamma for c in ms.classes] == [0.7, 0.0, 0.0]
    bad = runner.invoke(app, ["train", "--rules", "thesis", "--out", str(tmp_path / "x.npz")])
    assert bad.exit_code == 2 and "standard, original" in bad.output
    bad = runner.invoke(app, ["train", "--rules", "original", "--lambda", "0.5"])
    assert bad.exit_code == 2 and "--lambda" in bad.output
    assert not (tmp_path / "x.npz").exists()
