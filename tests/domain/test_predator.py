"""The predator's policy (thesis Chapter 3, section 1) against its exact probabilities.

Every test uses a fixed seed, so it is deterministic; the tolerance (six standard errors of
a frequency over ``N`` draws) says how far a correct implementation could be from the exact
probability, and is far tighter than the gap a wrong rule would open.
"""

import numpy as np
import pytest

from modarb.domain.rng import STREAM_WORLD, new_rng
from modarb.domain.rules import DOWN, LEFT_ACTION, N_ACTIONS, RIGHT, UP, predator_action

N = 40_000
SCRATCH = np.zeros(4)  # predator_action's work array


def frequencies(pr, pc, ar, ac, m, p_chase, seed):
    rng = new_rng(seed, STREAM_WORLD)
    counts = np.zeros(N_ACTIONS, dtype=np.int64)
    for _ in range(N):
        counts[predator_action(pr, pc, ar, ac, m, p_chase, rng, SCRATCH)] += 1
    return counts / N


def assert_close(freq, expected):
    expected = np.asarray(expected, dtype=float)
    tol = 6.0 * np.sqrt(expected * (1.0 - expected) / N)
    assert np.all(np.abs(freq - expected) <= tol), (freq, expected)


def test_tied_best_actions_are_equally_likely():
    # Predator (0,0), agent (2,2): Down and Right both bring the distance from 4 to 3.
    assert_close(frequencies(0, 0, 2, 2, 5, 1.0, seed=11), [0.0, 0.5, 0.0, 0.5])


def test_tie_in_the_middle_of_the_grid():
    # Predator (3,3), agent (1,5): Up and Right both reduce the distance.
    assert_close(frequencies(3, 3, 1, 5, 7, 1.0, seed=12), [0.5, 0.0, 0.0, 0.5])


@pytest.mark.parametrize(
    ("pr", "pc", "ar", "ac", "best"),
    [(4, 2, 0, 2, UP), (0, 2, 4, 2, DOWN), (2, 4, 2, 0, LEFT_ACTION), (2, 0, 2, 4, RIGHT)],
)
def test_a_unique_best_action_is_always_taken_when_chasing(pr, pc, ar, ac, best):
    rng = new_rng(13, STREAM_WORLD)
    picks = {predator_action(pr, pc, ar, ac, 5, 1.0, rng, SCRATCH) for _ in range(500)}
    assert picks == {best}


def test_p_chase_zero_moves_uniformly_at_random():
    assert_close(frequencies(0, 0, 0, 3, 5, 0.0, seed=14), [0.25] * 4)


def test_p_chase_one_half_mixes_chase_and_random():
    # Predator (0,0), agent (0,3): Right is the unique best move.
    p_best = 0.5 + 0.5 / 4
    p_other = 0.5 / 4
    assert_close(frequencies(0, 0, 0, 3, 5, 0.5, seed=15), [p_other, p_other, p_other, p_best])


def test_p_chase_one_half_with_a_tie():
    # Ties split the chasing half: Down and Right each 0.25 + 0.125.
    assert_close(frequencies(0, 0, 2, 2, 5, 0.5, seed=16), [0.125, 0.375, 0.125, 0.375])


def test_a_move_off_the_grid_stays_put_and_is_no_shortcut():
    # Predator on the top edge (0,2), agent at the bottom (4,2). Up leaves the predator where
    # it is (distance 4); were the grid to wrap, Up would land on the agent.
    rng = new_rng(17, STREAM_WORLD)
    assert {predator_action(0, 2, 4, 2, 5, 1.0, rng, SCRATCH) for _ in range(200)} == {DOWN}
