"""The original experiment's rules, each on a hand-made trajectory (docs/domain.md)."""

import numpy as np
import pytest

from modarb.domain.config import WorldConfig
from modarb.domain.layout import draw_map, parse_layout
from modarb.domain.rng import STREAM_WORLD, new_rng, uniform
from modarb.domain.rules import (
    DOWN,
    F_CAPTURED,
    F_COLLECTED,
    F_SUCCESS,
    F_TRUNCATED,
    N_STATE,
    PRIZES_LEFT,
    RIGHT,
    RULE_SETS,
    STEPS,
    UP,
    WorldRules,
    random_map,
    step,
    step_given,
    world_rules,
)
from modarb.env import PredatorPrizeEnv

ORIGINAL = RULE_SETS["original"]


def play_given(layout, moves, rules, max_steps=1000):
    """Play ``(agent action, predator action)`` pairs on ``layout``; return the flags and
    reward components of each step."""
    state, prize, obstacle = parse_layout(layout).arrays()
    params = WorldConfig(size=prize.shape[0], max_steps=max_steps, rules=rules).params()
    out = []
    for a, b in moves:
        comp = np.zeros(3)
        flags = step_given(state, prize, obstacle, a, b, params, comp)
        out.append((flags, comp.tolist()))
    return state, prize, out


SWAP = """
    .....
    .....
    ..A..
    ..X..
    ....*
"""


def test_a_swap_captures_under_the_standard_rules_and_passes_under_the_original():
    # Agent moves down into the predator's cell while the predator moves up into the agent's.
    _, _, out = play_given(SWAP, [(DOWN, UP)], "standard")
    assert out[0] == (F_CAPTURED, [0.0, 0.0, -100.0])
    state, _, out = play_given(SWAP, [(DOWN, UP)], "original")
    assert out[0] == (0, [0.0, 0.0, 0.0])
    assert (state[0], state[1], state[2], state[3]) == (3, 2, 2, 2)
    # The capture rule alone makes the difference.
    _, _, out = play_given(SWAP, [(DOWN, UP)], WorldRules(capture="cell"))
    assert out[0][0] == 0


def test_the_same_cell_captures_under_both():
    layout = """
        .....
        .....
        ..A..
        .....
        ..X.*
    """
    for rules in ("standard", "original"):
        _, _, out = play_given(layout, [(DOWN, UP)], rules)
        assert out[0][0] & F_CAPTURED


LAST_PRIZE_UNDER_CAPTURE = """
    .....
    .....
    ..A..
    ..*..
    ..X..
"""


def test_the_capture_step_pays_its_prize_and_can_be_a_success():
    _, prize, out = play_given(LAST_PRIZE_UNDER_CAPTURE, [(DOWN, UP)], "original")
    assert out[0] == (F_CAPTURED | F_COLLECTED | F_SUCCESS, [10.0, 0.0, -100.0])
    assert prize.sum() == 0
    _, prize, out = play_given(LAST_PRIZE_UNDER_CAPTURE, [(DOWN, UP)], "standard")
    assert out[0] == (F_CAPTURED, [0.0, 0.0, -100.0])
    assert prize.sum() == 1


def test_the_capture_step_pays_its_obstacle():
    layout = """
        .....
        .....
        ..A..
        ..#..
        ..X.*
    """
    _, _, out = play_given(layout, [(DOWN, UP)], WorldRules(score_capture_step=True))
    assert out[0][1] == [0.0, -10.0, -100.0]


def test_the_original_plays_one_step_more():
    layout = """
        .....
        .....
        ..A..
        .....
        X...*
    """
    moves = [(UP, UP), (DOWN, UP)] * 3  # the agent paces, the predator stays in the corner
    for rules, truncated_at in (("standard", 4), ("original", 5)):
        _, _, out = play_given(layout, moves, rules, max_steps=4)
        flags = [f for f, _ in out]
        assert flags.index(F_TRUNCATED) == truncated_at - 1
        assert all(f == 0 for f in flags[: truncated_at - 1])


@pytest.mark.parametrize(("rules", "steps"), [("standard", 3), ("original", 4)])
def test_an_env_under_the_original_rules_plays_max_steps_plus_one(rules, steps):
    # The agent stays in its corner (Up does not move it); the predator, 8 moves away,
    # cannot reach it in 4 steps.
    env = PredatorPrizeEnv(size=5, p_chase=1.0, rules=rules, max_steps=3)
    env.reset(seed=0, options={"layout": "A....\n.....\n.....\n.....\n...*X"})
    played, done = 0, False
    while not done:
        _, _, term, trunc, info = env.step(UP)
        played += 1
        done = term or trunc
    assert trunc and not term
    assert played == info["steps"] == steps


def reference_original_map(m, p_prize, p_obstacle, seed):
    """The original map draw (world.py) as a plain loop over modarb's generator."""
    rng = new_rng(seed, STREAM_WORLD)
    prize = np.zeros((m, m), dtype=np.uint8)
    obstacle = np.zeros((m, m), dtype=np.uint8)
    for r in range(m):
        for c in range(m):
            if uniform(rng) < p_prize:
                prize[r, c] = 1
            elif uniform(rng) < p_obstacle:
                obstacle[r, c] = 1
    return prize, obstacle


@pytest.mark.parametrize(("m", "p_obstacle"), [(9, 0.0), (9, 0.5), (5, 1.0)])
def test_the_original_map_draws_every_cell_twice(m, p_obstacle):
    on_start = 0
    for seed in range(40):
        state = np.zeros(N_STATE, dtype=np.int64)
        prize = np.zeros((m, m), dtype=np.uint8)
        obstacle = np.zeros((m, m), dtype=np.uint8)
        assert random_map(
            m, 0.2, p_obstacle, 1, new_rng(seed, STREAM_WORLD), state, prize, obstacle
        )
        ref_prize, ref_obstacle = reference_original_map(m, 0.2, p_obstacle, seed)
        np.testing.assert_array_equal(prize, ref_prize)
        np.testing.assert_array_equal(obstacle, ref_obstacle)
        assert state[PRIZES_LEFT] == prize.sum() and state[STEPS] == 0
        on_start += int(prize[m // 2, m // 2] or obstacle[m // 2, m // 2] or prize[0, 0])
        np.testing.assert_array_equal(draw_map(m, 0.2, p_obstacle, seed, "original").prize, prize)
    assert on_start > 0  # start cells are drawn too
    if p_obstacle == 1.0:
        # Every cell that is not a prize is an obstacle: frequency (1 - p_prize) * p_obstacle.
        assert (prize | obstacle).all()


def test_original_obstacle_frequency_is_one_minus_p_prize_times_p_obstacle():
    n, m = 400, 9
    counts = [draw_map(m, 0.2, 0.5, s, "original").n_obstacles for s in range(n)]
    mean = np.mean(counts) / (m * m)
    assert abs(mean - 0.8 * 0.5) < 0.01  # sd of the mean ~0.0028


def test_a_map_without_prizes_is_kept_and_succeeds_after_one_step():
    env = PredatorPrizeEnv(size=3, p_prize=0.0, p_obstacle=0.0, rules="original")
    _, info = env.reset(seed=0)
    assert info["n_prizes"] == 0
    _, _, term, _, info = env.step(UP)
    assert term and info["success"] and info["steps"] == 1


def test_rule_set_names_and_fields():
    assert world_rules("original") == ORIGINAL
    assert ORIGINAL.name == "original" and WorldRules().name == "standard"
    assert WorldRules(capture="cell").name == "custom"
    assert set(ORIGINAL.differences(WorldRules())) == {
        "capture",
        "score_capture_step",
        "map_draw",
        "extra_step",
    }
    assert world_rules({"base": "original", "extra_step": False}).extra_step is False
    with pytest.raises(ValueError, match="rules must be one of standard, original; got 'thesis'"):
        world_rules("thesis")
    with pytest.raises(ValueError, match=r"rules.capture must be one of swap, cell"):
        WorldRules(capture="near")
    with pytest.raises(ValueError, match="unknown fields"):
        world_rules({"vision": 3})
    with pytest.raises(ValueError, match="rules must be one of"):
        PredatorPrizeEnv(rules="thesis")


def test_the_standard_step_is_unchanged_by_the_rule_codes():
    """Both rule sets play the same step where no original rule applies."""
    layout = """
        ..*..
        ..A..
        .....
        .....
        X...*
    """
    for rules in ("standard", "original"):
        state, prize, obstacle = parse_layout(layout).arrays()
        params = WorldConfig(size=5, rules=rules).params(0.0)
        comp = np.zeros(3)
        flags = step(state, prize, obstacle, UP, params, new_rng(1, 0), comp, np.zeros(4))
        assert flags == F_COLLECTED and comp.tolist() == [10.0, 0.0, 0.0]
    assert RIGHT == 3
