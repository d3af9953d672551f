"""The Gymnasium env: one scripted scenario per rule, determinism, invariants, API checks."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from hypothesis import given, settings
from hypothesis import strategies as st

from modarb.domain.config import WorldConfig
from modarb.domain.layout import draw_map
from modarb.domain.render import render_rgb
from modarb.domain.rng import MAX_SEED, STREAM_WORLD, new_rng
from modarb.domain.rules import AC, AR, DOWN, LEFT_ACTION, N_STATE, PC, PR, RIGHT, UP
from modarb.domain.rules import random_map as rules_random_map
from modarb.domain.rules import step as rules_step
from modarb.env import (
    ENV_ID,
    MO_ENV_ID,
    PLANE_AGENT,
    PLANE_OBSTACLE,
    PLANE_PREDATOR,
    PLANE_PRIZE,
    PredatorPrizeEnv,
    PredatorPrizeMOEnv,
)


def start(layout: str, **kwargs):
    """An env reset to ``layout``; the predator always chases unless told otherwise."""
    m = len([line for line in layout.strip().splitlines() if line.strip()])
    kwargs.setdefault("p_chase", 1.0)
    env = PredatorPrizeEnv(size=m, **kwargs)
    obs, info = env.reset(seed=0, options={"layout": layout})
    return env, obs, info


def cell(obs, plane):
    """The one cell set in ``plane`` of ``obs``."""
    ((r, c),) = np.argwhere(obs[plane])
    return int(r), int(c)


# -- one scenario per rule ---------------------------------------------------------------


@pytest.mark.parametrize(
    ("layout", "actions", "agent", "predator_path"),
    [
        ("A....\n.....\n.....\n.....\nX...*", [UP, LEFT_ACTION], (0, 0), [(3, 0), (2, 0)]),
        ("....X\n.....\n.....\n.....\n*...A", [DOWN, RIGHT], (4, 4), [(1, 4), (2, 4)]),
    ],
)
def test_a_move_off_the_grid_stays_put(layout, actions, agent, predator_path):
    env, obs, _ = start(layout)
    for a, pred in zip(actions, predator_path, strict=True):
        obs, reward, terminated, truncated, _ = env.step(a)
        assert cell(obs, PLANE_AGENT) == agent
        assert cell(obs, PLANE_PREDATOR) == pred
        assert (reward, terminated, truncated) == (0.0, False, False)


PRIZE_LAYOUT = """
    ..*....
    ..A....
    .......
    .......
    .......
    .......
    ..X...*
"""


def test_a_prize_is_collected_once_and_disappears():
    env, obs, info = start(PRIZE_LAYOUT)
    assert info["n_prizes"] == 2 and obs[PLANE_PRIZE, 0, 2] == 1
    obs, reward, terminated, _, info = env.step(UP)
    assert reward == 10.0
    assert info["reward_components"].tolist() == [10.0, 0.0, 0.0]
    assert info["collected"] == 1 and not terminated
    assert obs[PLANE_PRIZE, 0, 2] == 0 and obs[PLANE_PRIZE].sum() == 1
    env.step(DOWN)
    obs, reward, _, _, info = env.step(UP)  # back on the cleared cell
    assert cell(obs, PLANE_AGENT) == (0, 2)
    assert reward == 0.0 and info["collected"] == 1 and obs[PLANE_PRIZE].sum() == 1


OBSTACLE_LAYOUT = PRIZE_LAYOUT.replace("..*....", "..#....", 1)


def test_an_obstacle_costs_every_step_the_agent_ends_on_it():
    env, obs0, _ = start(OBSTACLE_LAYOUT)
    rewards, hits = [], []
    for a in (UP, UP, DOWN, UP):  # onto it, stay on it (edge), off it, onto it again
        obs, reward, terminated, truncated, info = env.step(a)
        rewards.append(reward)
        hits.append(info["obstacle_hits"])
        assert not (terminated or truncated)
        np.testing.assert_array_equal(obs[PLANE_OBSTACLE], obs0[PLANE_OBSTACLE])
    assert rewards == [-10.0, -10.0, 0.0, -10.0]
    assert hits == [1, 2, 2, 3]
    assert cell(obs, PLANE_PREDATOR) == (2, 2)


@pytest.mark.parametrize("under", ["*", "#", "."])
def test_capture_on_the_same_cell_pays_only_the_predator_reward(under):
    layout = f".....\n.....\n..A..\n..{under}..\n..X.*"
    env, obs0, _ = start(layout)
    obs, reward, terminated, truncated, info = env.step(DOWN)
    assert cell(obs, PLANE_AGENT) == cell(obs, PLANE_PREDATOR) == (3, 2)
    assert reward == -100.0
    assert info["reward_components"].tolist() == [0.0, 0.0, -100.0]
    assert (terminated, truncated, info["captured"], info["success"]) == (True, False, True, False)
    assert info["collected"] == 0 and info["obstacle_hits"] == 0
    np.testing.assert_array_equal(obs[PLANE_PRIZE], obs0[PLANE_PRIZE])  # not collected
    with pytest.raises(RuntimeError, match="reset"):
        env.step(UP)


def test_capture_by_swapping_cells():
    env, _, _ = start(".....\n.....\n..A..\n..X..\n....*")
    obs, reward, terminated, _, info = env.step(DOWN)
    assert cell(obs, PLANE_AGENT) == (3, 2) and cell(obs, PLANE_PREDATOR) == (2, 2)
    assert reward == -100.0 and terminated and info["captured"]


def test_no_capture_when_the_predator_enters_the_cell_the_agent_left():
    env, _, _ = start(".....\n.....\n..A..\n..X..\n....*")
    obs, reward, terminated, _, info = env.step(RIGHT)
    assert cell(obs, PLANE_AGENT) == (2, 3) and cell(obs, PLANE_PREDATOR) == (2, 2)
    assert reward == 0.0 and not terminated and not info["captured"]


def test_the_predator_ignores_prizes_and_obstacles():
    env, obs0, _ = start("..A..\n.....\n..#..\n..*..\n..X.*")
    for pred in ((3, 2), (2, 2)):  # the agent stays put against the top edge
        obs, reward, terminated, _, info = env.step(UP)
        assert cell(obs, PLANE_PREDATOR) == pred
        assert reward == 0.0 and not terminated
    assert info["collected"] == 0 and info["obstacle_hits"] == 0
    np.testing.assert_array_equal(obs[PLANE_PRIZE], obs0[PLANE_PRIZE])
    np.testing.assert_array_equal(obs[PLANE_OBSTACLE], obs0[PLANE_OBSTACLE])


@pytest.mark.parametrize("max_steps", [1, 1000])
def test_the_last_prize_is_a_success_even_on_the_last_step(max_steps):
    env, _, _ = start(".....\n..*..\n..A..\n.....\n..X..", max_steps=max_steps)
    obs, reward, terminated, truncated, info = env.step(UP)
    assert reward == 10.0
    assert (terminated, truncated, info["success"], info["captured"]) == (True, False, True, False)
    assert info["collected"] == info["n_prizes"] == 1 and obs[PLANE_PRIZE].sum() == 0


TRUNCATION_LAYOUT = "A...X\n.....\n.....\n.....\n....*"


def test_truncation_at_max_steps():
    env, _, _ = start(TRUNCATION_LAYOUT, max_steps=3)
    ends = []
    for _ in range(3):
        _, _, terminated, truncated, info = env.step(UP)
        ends.append((terminated, truncated))
    assert ends == [(False, False), (False, False), (False, True)]
    assert info["steps"] == 3 and not info["success"] and not info["captured"]
    with pytest.raises(RuntimeError):
        env.step(UP)


def test_a_capture_on_the_last_step_is_a_termination_not_a_truncation():
    env, _, _ = start(TRUNCATION_LAYOUT, max_steps=4)
    for _ in range(4):
        _, reward, terminated, truncated, info = env.step(UP)
    assert (reward, terminated, truncated, info["captured"]) == (-100.0, True, False, True)


def test_custom_rewards_are_paid():
    env, _, _ = start(PRIZE_LAYOUT, r_prize=3.0, r_obstacle=-1.0, r_predator=-7.0)
    assert env.step(UP)[1] == 3.0


# -- seeds and determinism ---------------------------------------------------------------


def rollout(env, seed, n=150, options=None):
    obs, info = env.reset(seed=seed, options=options)
    actions = np.random.default_rng(1234).integers(0, 4, n)
    steps = [(obs, 0.0, False, False, info)]
    for a in actions:
        out = env.step(int(a))
        steps.append(out)
        if out[2] or out[3]:
            break
    return steps


def assert_same(a, b):
    assert len(a) == len(b)
    for (o1, r1, te1, tr1, i1), (o2, r2, te2, tr2, i2) in zip(a, b, strict=True):
        np.testing.assert_array_equal(o1, o2)
        assert (r1, te1, tr1) == (r2, te2, tr2)
        assert i1.keys() == i2.keys()
        for k in i1:
            np.testing.assert_array_equal(i1[k], i2[k])


def test_same_seed_same_trajectory_different_seeds_differ():
    env = PredatorPrizeEnv(size=9, p_obstacle=0.3, p_chase=0.7)
    runs = [rollout(env, s) for s in (5, 5, 6, 7)]
    assert_same(runs[0], runs[1])
    assert_same(rollout(PredatorPrizeEnv(size=9, p_obstacle=0.3, p_chase=0.7), 5), runs[0])
    for other in runs[2:]:
        assert not np.array_equal(other[0][0], runs[0][0])


def test_same_seed_same_predator_moves_on_a_fixed_layout():
    env = PredatorPrizeEnv(size=7, p_chase=0.3)
    layout = PRIZE_LAYOUT
    assert_same(
        rollout(env, 9, options={"layout": layout}), rollout(env, 9, options={"layout": layout})
    )
    a = [cell(s[0], PLANE_PREDATOR) for s in rollout(env, 9, 20, {"layout": layout})]
    b = [cell(s[0], PLANE_PREDATOR) for s in rollout(env, 10, 20, {"layout": layout})]
    assert a != b


@pytest.mark.parametrize(("size", "p_obstacle"), [(9, 0.2), (5, 0.5), (6, 0.0)])
def test_reset_seed_draws_the_map_of_draw_map(size, p_obstacle):
    env = PredatorPrizeEnv(size=size, p_obstacle=p_obstacle)
    for seed in (0, 1, 17, MAX_SEED):
        obs, info = env.reset(seed=seed)
        expected = draw_map(size, 0.2, p_obstacle, seed)
        np.testing.assert_array_equal(env.trial_arrays[0], expected.state)
        np.testing.assert_array_equal(obs[PLANE_PRIZE], expected.prize)
        np.testing.assert_array_equal(obs[PLANE_OBSTACLE], expected.obstacle)
        assert info["n_prizes"] == expected.n_prizes


def test_reset_option_p_obstacle_draws_that_map():
    env = PredatorPrizeEnv(size=9, p_obstacle=0.0)
    obs, _ = env.reset(seed=4, options={"p_obstacle": 0.45})
    np.testing.assert_array_equal(obs[PLANE_OBSTACLE], draw_map(9, 0.2, 0.45, 4).obstacle)
    obs, _ = env.reset(seed=4)  # options last one episode only
    assert obs[PLANE_OBSTACLE].sum() == 0


def test_reset_seed_replays_the_rules_on_stream_world():
    """The env adds no draw of its own: the map and every predator move come from stream
    STREAM_WORLD of the seed, as the engine's trial seed would."""
    m, seed, p_chase = 9, 31, 0.6
    env = PredatorPrizeEnv(size=m, p_obstacle=0.3, p_chase=p_chase)
    steps = rollout(env, seed)
    rng = new_rng(seed, STREAM_WORLD)
    state = np.zeros(N_STATE, dtype=np.int64)
    prize = np.zeros((m, m), dtype=np.uint8)
    obstacle = np.zeros((m, m), dtype=np.uint8)
    rules_random_map(m, 0.2, 0.3, 0, rng, state, prize, obstacle)
    params = WorldConfig(p_chase=p_chase).params()
    comp = np.zeros(3)
    scratch = np.zeros(4)
    actions = np.random.default_rng(1234).integers(0, 4, len(steps) - 1)
    for a, (obs, reward, *_rest) in zip(actions, steps[1:], strict=True):
        rules_step(state, prize, obstacle, int(a), params, rng, comp, scratch)
        assert cell(obs, PLANE_AGENT) == (state[AR], state[AC])
        assert cell(obs, PLANE_PREDATOR) == (state[PR], state[PC])
        assert reward == comp.sum()


def test_reset_without_a_seed_continues_the_stream():
    a, b = PredatorPrizeEnv(), PredatorPrizeEnv()
    a.reset(seed=2)
    b.reset(seed=2)
    oa, _ = a.reset()
    ob, _ = b.reset()
    np.testing.assert_array_equal(oa, ob)
    assert not np.array_equal(oa[PLANE_PRIZE], draw_map(9, 0.2, 0.2, 2).prize)


def test_gym_make_gives_the_same_env():
    env = gym.make("modarb/PredatorPrize-v0", size=7, p_chase=0.5)
    assert_same(rollout(env, 3), rollout(PredatorPrizeEnv(size=7, p_chase=0.5), 3))


# -- invariants --------------------------------------------------------------------------


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, MAX_SEED),
    size=st.integers(3, 9),
    p_obstacle=st.floats(0.0, 0.8),
    p_chase=st.floats(0.0, 1.0),
    max_steps=st.integers(1, 120),
    actions=st.lists(st.integers(0, 3), min_size=1, max_size=120),
)
def test_invariants_hold_on_every_step(seed, size, p_obstacle, p_chase, max_steps, actions):
    env = PredatorPrizeEnv(size=size, p_obstacle=p_obstacle, p_chase=p_chase, max_steps=max_steps)
    obs, info = env.reset(seed=seed)
    assert obs in env.observation_space
    n_prizes = info["n_prizes"]
    assert n_prizes == obs[PLANE_PRIZE].sum() >= 1
    obstacles = obs[PLANE_OBSTACLE].copy()
    prev = obs
    for t, a in enumerate(actions, start=1):
        obs, reward, terminated, truncated, info = env.step(a)
        assert obs in env.observation_space
        assert obs[PLANE_AGENT].sum() == 1 and obs[PLANE_PREDATOR].sum() == 1
        state = env.trial_arrays[0]
        assert 0 <= state[AR] < size and 0 <= state[AC] < size
        assert 0 <= state[PR] < size and 0 <= state[PC] < size
        for plane in (PLANE_AGENT, PLANE_PREDATOR):  # at most one cell per step
            (r0, c0), (r1, c1) = cell(prev, plane), cell(obs, plane)
            assert abs(r1 - r0) + abs(c1 - c0) <= 1
        comps = info["reward_components"]
        assert reward == sum(comps)
        assert np.count_nonzero(comps) <= 1
        assert np.all(obs[PLANE_PRIZE] <= prev[PLANE_PRIZE])  # prizes never reappear
        assert info["collected"] + obs[PLANE_PRIZE].sum() == n_prizes
        np.testing.assert_array_equal(obs[PLANE_OBSTACLE], obstacles)
        assert not np.any(obs[PLANE_PRIZE] & obs[PLANE_OBSTACLE])
        assert info["steps"] == t
        assert terminated == (info["captured"] or info["success"])
        assert not (terminated and truncated)
        assert truncated == (t == max_steps and not terminated)
        assert info["success"] == (info["collected"] == n_prizes)
        prev = obs
        if terminated or truncated:
            break


# -- Gymnasium API -----------------------------------------------------------------------


@pytest.mark.parametrize("render_mode", [None, "ansi", "rgb_array", "human"])
def test_check_env_passes_with_warnings_as_errors(render_mode, human_frames_without_the_wait):
    env = gym.make("modarb/PredatorPrize-v0", size=5, render_mode=render_mode)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)


def test_render_modes():
    layout = "X..\n.A*\n#.."
    env, _, _ = start(layout, render_mode="ansi")
    text = env.render()
    assert isinstance(text, str) and text == layout + "\n"
    env, _, _ = start(layout, render_mode="rgb_array")
    img = env.render()
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3
    assert img.shape[0] == img.shape[1] > 3
    env, _, _ = start(layout)
    assert env.render() is None


def test_human_mode_draws_every_reset_and_step_in_one_window_and_close_closes_it(
    human_frames_without_the_wait,
):
    import matplotlib.pyplot as plt

    env = gym.make(ENV_ID, size=5, render_mode="human")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a native mode: no HumanRendering wrapper, no pygame
        env.reset(seed=4)
        raw = env.unwrapped
        fig, image = raw._window
        frames = [np.asarray(image.get_array()).copy()]
        for _ in range(2):
            env.step(RIGHT)
            frames.append(np.asarray(image.get_array()).copy())
        assert env.render() is None
    assert raw._window[0] is fig  # the same window throughout
    np.testing.assert_array_equal(frames[-1], render_rgb(*raw.trial_arrays))
    assert not np.array_equal(frames[0], frames[-1])  # the agent moved
    env.close()
    assert raw._window is None and not plt.fignum_exists(fig.number)


@pytest.mark.parametrize("env_id", [ENV_ID, MO_ENV_ID])
def test_the_registered_spec_carries_the_default_step_limit(env_id):
    assert gym.spec(env_id).max_episode_steps == PredatorPrizeEnv().step_limit == 1000
    env = gym.make(env_id)
    assert env.spec.max_episode_steps == env.unwrapped.step_limit == 1000
    assert PredatorPrizeEnv(rules="original").step_limit == 1001


CHASE_FAR_LAYOUT = "A.....X\n.......\n.......\n.......\n.......\n.......\n......*"


@pytest.mark.parametrize(("rules", "max_steps", "limit"), [("standard", 3, 3), ("original", 3, 4)])
def test_time_limit_and_the_env_truncate_on_the_same_step(rules, max_steps, limit):
    env = gym.make(
        ENV_ID, size=7, p_chase=1.0, max_steps=max_steps, rules=rules, max_episode_steps=limit
    )
    assert env.unwrapped.step_limit == limit
    env.reset(seed=0, options={"layout": CHASE_FAR_LAYOUT})
    for t in range(1, limit + 1):
        _, _, terminated, truncated, info = env.step(UP)
        assert not terminated and truncated == (t == limit)
    assert info["steps"] == limit and env.unwrapped._done  # the env ended there too


def test_trial_arrays_are_read_only():
    env, _, _ = start(PRIZE_LAYOUT)
    state, prize, obstacle = env.trial_arrays
    with pytest.raises(ValueError):
        prize[0, 2] = 0
    assert state.shape == (N_STATE,) and prize.shape == obstacle.shape == (7, 7)


# -- multi-objective twin ----------------------------------------------------------------


def test_mo_twin_returns_the_reward_components_as_a_vector():
    kwargs = {"size": 7, "p_obstacle": 0.4, "p_chase": 0.8}
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # gym.make of the MO id must not warn
        mo = gym.make("modarb/PredatorPrize-MO-v0", **kwargs)
    scalar = PredatorPrizeEnv(**kwargs)
    space = mo.unwrapped.reward_space
    assert space.shape == (3,) and space.dtype == np.float32 and mo.unwrapped.reward_dim == 3
    seen = np.zeros(3, dtype=bool)
    for seed in range(6):
        mo_steps, scalar_steps = rollout(mo, seed, 300), rollout(scalar, seed, 300)
        assert len(mo_steps) == len(scalar_steps)
        for (o1, vec, te1, tr1, info), (o2, r, te2, tr2, _) in zip(
            mo_steps[1:], scalar_steps[1:], strict=True
        ):
            np.testing.assert_array_equal(o1, o2)
            assert isinstance(vec, np.ndarray) and vec.dtype == np.float32 and vec.shape == (3,)
            assert vec in space
            np.testing.assert_array_equal(vec, info["reward_components"].astype(np.float32))
            assert float(vec.sum()) == r and (te1, tr1) == (te2, tr2)
            seen |= vec != 0
    assert seen.all()  # every component was paid at least once


def test_mo_twin_reward_space_bounds_follow_the_rewards():
    env = PredatorPrizeMOEnv(r_prize=5.0, r_obstacle=-2.0, r_predator=-50.0)
    np.testing.assert_array_equal(env.reward_space.low, [0.0, -2.0, -50.0])
    np.testing.assert_array_equal(env.reward_space.high, [5.0, 0.0, 0.0])


# -- bad input ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"size": 2}, "size"),
        ({"p_prize": -0.1}, "p_prize"),
        ({"p_prize": 1.5}, "p_prize"),
        ({"p_obstacle": -0.5}, "p_obstacle"),
        ({"p_obstacle": 1.2}, "p_obstacle"),
        ({"p_chase": -0.1}, "p_chase"),
        ({"p_chase": 1.1}, "p_chase"),
        ({"p_prize": 0.5, "p_obstacle": 0.6}, "p_prize \\+ p_obstacle"),
        ({"max_steps": 0}, "max_steps"),
        ({"r_predator": float("nan")}, "r_predator"),
        ({"render_mode": "window"}, "render_mode"),
    ],
)
def test_bad_settings_raise_naming_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        PredatorPrizeEnv(**kwargs)
    if "render_mode" not in kwargs:  # gym.make only warns of an unknown render mode
        with pytest.raises(ValueError, match=field):
            gym.make("modarb/PredatorPrize-v0", **kwargs)


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"layout": "A.X\n.?.\n..*"}, "layout has unknown character"),
        ({"layout": "A.X\n.*\n..."}, "layout must be a square"),
        ({"layout": "...\n.*.\n..X"}, "layout must have exactly one agent"),
        ({"layout": "AA.\n.*.\n..X"}, "layout must have exactly one agent"),
        ({"layout": "A..\n.*.\n..."}, "layout must have exactly one predator"),
        ({"layout": "AX.\n.*.\n..X"}, "layout must have exactly one predator"),
        ({"layout": "A..\n...\n..X"}, "layout must have at least one prize"),
        ({"layout": "A...\n.*..\n....\n...X"}, "layout is 4 x 4 but the env's size is 3"),
        ({"p_obstacle": 1.5}, "p_obstacle"),
        ({"p_obstacle": 0.9}, "p_prize \\+ p_obstacle"),
        ({"p_chase": -1}, "p_chase"),
        ({"seed_": 1}, "options"),
    ],
)
def test_bad_reset_options_raise(options, message):
    env = PredatorPrizeEnv(size=3)
    with pytest.raises(ValueError, match=message):
        env.reset(seed=0, options=options)


def test_numpy_integer_seeds_are_accepted():
    a, _ = PredatorPrizeEnv().reset(seed=np.int64(12))
    b, _ = PredatorPrizeEnv().reset(seed=12)
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("seed", [-1, MAX_SEED + 1, 1.5])
def test_bad_seed_raises(seed):
    with pytest.raises(ValueError, match="seed"):
        PredatorPrizeEnv().reset(seed=seed)


def test_random_maps_need_p_prize_but_layouts_do_not():
    env = PredatorPrizeEnv(size=3, p_prize=0.0)
    with pytest.raises(ValueError, match="p_prize"):
        env.reset(seed=0)
    env.reset(seed=0, options={"layout": "A..\n.*.\n..X"})


@pytest.mark.parametrize("action", [4, -1, 1.0, "up"])
def test_bad_actions_raise(action):
    env = PredatorPrizeEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(action)


def test_step_before_reset_raises():
    with pytest.raises(RuntimeError, match="reset"):
        PredatorPrizeEnv().step(0)
