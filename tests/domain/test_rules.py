"""The rules of one step, called directly on arrays (thesis Chapter 3, sections 1 and 3)."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from modarb.domain.layout import parse_layout
from modarb.domain.rng import STREAM_WORLD, new_rng, uniform
from modarb.domain.rules import (
    AC,
    AR,
    DOWN,
    F_CAPTURED,
    F_COLLECTED,
    F_ON_OBSTACLE,
    F_SUCCESS,
    F_TRUNCATED,
    LEFT_ACTION,
    N_ACTIONS,
    N_PREDATOR_ACTIONS,
    N_STATE,
    PC,
    PR,
    PREDATOR_DC,
    PREDATOR_DR,
    PRIZES_LEFT,
    RIGHT,
    STEPS,
    UP,
    Params,
    is_capture,
    move,
    predator_action,
    predator_move,
    random_map,
    step,
)

REWARDS = np.array([10.0, -10.0, -100.0])


def params(p_chase=1.0, max_steps=1000, rewards=REWARDS, capture=0, score_capture=False):
    """The rules' parameters of one trial (standard rules unless told)."""
    r = [float(x) for x in rewards]
    return Params(float(p_chase), int(max_steps), r[0], r[1], r[2], capture, score_capture)


def play(layout, actions, p_chase=1.0, max_steps=1000, rewards=REWARDS, seed=0):
    """Run ``actions`` on ``layout`` with the rules; return the arrays and each step's
    ``(flags, components)``."""
    state, prize, obstacle = parse_layout(layout).arrays()
    rng = new_rng(seed, STREAM_WORLD)
    out = []
    for a in actions:
        comp = np.zeros(3)
        flags = step(
            state, prize, obstacle, a, params(p_chase, max_steps, rewards), rng, comp, np.zeros(N_PREDATOR_ACTIONS)
        )
        out.append((flags, comp))
    return state, prize, obstacle, out


@pytest.mark.parametrize("m", [3, 4, 5])
def test_move_every_cell_and_action(m):
    """Each action shifts by one cell; one that would leave the grid stays put."""
    deltas = {UP: (-1, 0), DOWN: (1, 0), LEFT_ACTION: (0, -1), RIGHT: (0, 1)}
    for r in range(m):
        for c in range(m):
            for a, (dr, dc) in deltas.items():
                nr, nc = r + dr, c + dc
                if not (0 <= nr < m and 0 <= nc < m):
                    nr, nc = r, c
                assert move(r, c, a, m) == (nr, nc)


@pytest.mark.parametrize("fn", [move, predator_move])
@pytest.mark.parametrize("compiled", [True, False])
def test_a_move_refuses_an_action_outside_its_set(fn, compiled):
    """An unknown action is an error, compiled or not, never a move to the right."""
    f = fn if compiled else fn.py_func
    n = N_ACTIONS if fn is move else N_PREDATOR_ACTIONS
    for a in (-1, n, n + 5):
        with pytest.raises(ValueError, match="action"):
            f(1, 1, a, 3)
    assert f(1, 1, n - 1, 3) != (1, 1)


def test_the_predators_action_set_is_its_own_and_the_thesiss_four_moves():
    """The thesis's predator moves as the agent does, through its own set (the one a
    diagonal predator would change)."""
    assert N_PREDATOR_ACTIONS == len(PREDATOR_DR) == len(PREDATOR_DC) == 4
    for m in (3, 5):
        for r in range(m):
            for c in range(m):
                for a in range(N_PREDATOR_ACTIONS):
                    assert predator_move(r, c, a, m) == move(r, c, a, m)


def test_capture_on_the_same_cell_or_by_swapping_cells():
    # args: agent before, agent after, predator before, predator after
    assert is_capture(2, 2, 3, 2, 4, 2, 3, 2, 0)  # both enter (3,2)
    assert is_capture(2, 2, 3, 2, 3, 2, 2, 2, 0)  # swap along a column
    assert is_capture(0, 0, 0, 0, 0, 1, 0, 0, 0)  # agent blocked by the edge, predator enters
    assert not is_capture(2, 2, 2, 3, 3, 2, 2, 2, 0)  # predator enters the cell the agent left
    assert not is_capture(2, 2, 2, 3, 3, 3, 3, 2, 0)  # adjacent, no crossing


def test_collecting_a_prize_clears_it_and_decrements_left():
    layout = """
        ..*..
        ..A..
        .....
        .....
        ..X.*
    """
    state, prize, _, out = play(layout, [UP])
    flags, comp = out[0]
    assert flags == F_COLLECTED
    assert comp.tolist() == [10.0, 0.0, 0.0]
    assert prize[0, 2] == 0 and state[PRIZES_LEFT] == 1 and state[STEPS] == 1


def test_last_prize_is_a_success_even_on_the_last_allowed_step():
    layout = """
        ..*..
        ..A..
        .....
        .....
        ..X..
    """
    state, _, _, out = play(layout, [UP], max_steps=1)
    assert out[0][0] == F_COLLECTED | F_SUCCESS
    assert state[PRIZES_LEFT] == 0


def test_capture_pays_only_the_predator_reward_and_beats_truncation():
    # The capture cell (3,2) holds a prize: on capture it is neither paid nor collected.
    layout = """
        .....
        .....
        ..A..
        ..*..
        ..X.*
    """
    state, prize, _, out = play(layout, [DOWN], max_steps=1)
    flags, comp = out[0]
    assert flags == F_CAPTURED
    assert comp.tolist() == [0.0, 0.0, -100.0]
    assert prize[3, 2] == 1 and state[PRIZES_LEFT] == 2


def test_capture_on_an_obstacle_pays_no_obstacle_penalty():
    layout = """
        .....
        .....
        ..A..
        ..#..
        ..X.*
    """
    _, _, obstacle, out = play(layout, [DOWN])
    assert out[0][0] == F_CAPTURED
    assert out[0][1].tolist() == [0.0, 0.0, -100.0]
    assert obstacle[3, 2] == 1


def test_obstacle_penalty_on_the_last_step_then_truncation():
    layout = """
        ..#..
        ..A..
        .....
        .....
        ..X.*
    """
    _, _, obstacle, out = play(layout, [UP, UP], max_steps=2)
    assert out[0][0] == F_ON_OBSTACLE
    assert out[1][0] == F_ON_OBSTACLE | F_TRUNCATED
    assert [c.tolist() for _, c in out] == [[0.0, -10.0, 0.0]] * 2
    assert obstacle[0, 2] == 1


def test_rewards_are_taken_from_the_rewards_argument():
    layout = """
        ..*..
        ..A..
        .....
        .....
        ..X.*
    """
    _, _, _, out = play(layout, [UP], rewards=np.array([1.5, -2.0, -3.0]))
    assert out[0][1].tolist() == [1.5, 0.0, 0.0]


def test_a_step_draws_only_the_predators_randomness():
    layout = """
        X....
        .....
        ..A..
        .....
        ....*
    """
    state, prize, obstacle = parse_layout(layout).arrays()
    rng_step = new_rng(21, STREAM_WORLD)
    rng_pred = rng_step.copy()
    step(state, prize, obstacle, UP, params(0.7), rng_step, np.zeros(3), np.zeros(4))
    pa = predator_action(0, 0, 2, 2, 5, 0.7, rng_pred, np.zeros(4))
    assert rng_step[0] == rng_pred[0]
    assert (state[PR], state[PC]) == move(0, 0, pa, 5)
    assert (state[AR], state[AC]) == (1, 2)


def reference_map(m, p_prize, p_obstacle, seed):
    """Thesis Chapter 3, section 3, as a plain loop: returns the masks and the attempts."""
    rng = new_rng(seed, STREAM_WORLD)
    attempts = 0
    while True:
        attempts += 1
        prize = np.zeros((m, m), dtype=np.uint8)
        obstacle = np.zeros((m, m), dtype=np.uint8)
        for r in range(m):
            for c in range(m):
                if (r, c) in ((m // 2, m // 2), (0, 0)):
                    continue
                u = uniform(rng)
                if u < p_prize:
                    prize[r, c] = 1
                elif u < p_prize + p_obstacle:
                    obstacle[r, c] = 1
        if prize.any():
            return prize, obstacle, attempts


@pytest.mark.parametrize(
    ("m", "p_prize", "p_obstacle"), [(9, 0.2, 0.2), (9, 0.2, 0.5), (4, 0.3, 0.7), (3, 0.05, 0.0)]
)
def test_random_map_matches_the_plain_loop(m, p_prize, p_obstacle):
    redrawn = False
    for seed in range(30):
        state = np.zeros(N_STATE, dtype=np.int64)
        prize = np.zeros((m, m), dtype=np.uint8)
        obstacle = np.zeros((m, m), dtype=np.uint8)
        random_map(m, p_prize, p_obstacle, 0, new_rng(seed, STREAM_WORLD), state, prize, obstacle)
        ref_prize, ref_obstacle, attempts = reference_map(m, p_prize, p_obstacle, seed)
        redrawn |= attempts > 1
        np.testing.assert_array_equal(prize, ref_prize)
        np.testing.assert_array_equal(obstacle, ref_obstacle)
        assert state.tolist() == [m // 2, m // 2, 0, 0, int(prize.sum()), 0]
        assert not np.any(prize & obstacle)
    if (m, p_prize) == (3, 0.05):
        assert redrawn  # the redraw branch was exercised


TRAJECTORY = """
import numpy as np
from modarb.domain.rng import STREAM_WORLD, new_rng
from modarb.domain.rules import N_STATE, Params, random_map, step

def trajectory():
    out = []
    for seed, m in ((0, 9), (1, 6), (2, 5)):
        rng = new_rng(seed, STREAM_WORLD)
        actions = np.random.default_rng(seed).integers(0, 4, 200)
        state = np.zeros(N_STATE, dtype=np.int64)
        prize = np.zeros((m, m), dtype=np.uint8)
        obstacle = np.zeros((m, m), dtype=np.uint8)
        random_map(m, 0.2, 0.3, 0, rng, state, prize, obstacle)
        rows = [prize.tolist(), obstacle.tolist()]
        comp = np.zeros(3)
        scratch = np.zeros(4)
        par = Params(0.6, 200, 10.0, -10.0, -100.0, 0, False)
        for a in actions:
            flags = step(state, prize, obstacle, int(a), par, rng, comp, scratch)
            rows.append([int(flags), state.tolist(), comp.tolist()])
            if flags & (1 | 8 | 16):
                break
        out.append(rows)
    return out
"""


def test_compiled_rules_equal_the_same_code_run_as_plain_python():
    namespace: dict = {}
    exec(TRAJECTORY, namespace)
    compiled = namespace["trajectory"]()
    env = dict(os.environ, NUMBA_DISABLE_JIT="1", PYTHONWARNINGS="ignore")
    script = TRAJECTORY + "\nimport json\nprint(json.dumps(trajectory()))\n"
    result = subprocess.run(
        [sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True
    )
    assert json.loads(result.stdout) == compiled


def test_the_predator_aims_at_the_agents_cell_before_the_move():
    # Predator (0,2), agent (2,2) stepping Right to (2,3). Aiming at (2,2), Down is the unique
    # best move; aiming at (2,3), Down and Right would tie and Right would show up.
    layout = """
        ..X..
        .....
        ..A..
        .....
        *....
    """
    for seed in range(200):
        state, _, _, out = play(layout, [RIGHT], seed=seed)
        assert (state[PR], state[PC]) == (1, 2)
        assert out[0][0] == 0
