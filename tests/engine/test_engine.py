"""The rollout engine: the same trials as the env with ModularAgent, whatever the threads."""

import os
import subprocess
import sys
import textwrap

import gymnasium as gym
import numpy as np
import pytest

from modarb.arbitration import ARBITRATORS
from modarb.arbitration.agent import ModularAgent
from modarb.domain.config import WorldConfig
from modarb.domain.layout import parse_layout
from modarb.engine import record_trial, run_trials


def play_env(modules, arbitrator, seed, world, layout=None, rules="standard", agent=None, tau=None):
    """One env episode with ModularAgent under ``rules`` (``agent``: the agent's rules, by
    default the same set): the trajectory, cum_reward, last info, terminated, truncated."""
    env = gym.make(
        "modarb/PredatorPrize-v0",
        size=world.size,
        p_obstacle=world.p_obstacle,
        p_chase=world.p_chase,
        max_steps=world.max_steps,
        rules=rules,
    ).unwrapped
    obs, info = env.reset(seed=seed, options=None if layout is None else {"layout": layout})
    agent = ModularAgent(modules, arbitrator=arbitrator, seed=seed, tau=tau, rules=agent or rules)
    traj, cum = [], 0.0
    while True:
        a = agent.act(obs)
        obs, r, term, trunc, info = env.step(a)
        cum += r
        st = env.trial_arrays[0]
        traj.append((a, st[0], st[1], st[2], st[3]))
        if term or trunc:
            return np.array(traj), cum, info, term, trunc


def by_speed(names, fast=("top-q",)):
    """``names`` as parameters, those outside ``fast`` marked slow: the fast loop plays env
    against engine with one arbitrator (the cheapest by default), the full run with all."""
    return [n if n in fast else pytest.param(n, marks=pytest.mark.slow) for n in names]


@pytest.mark.parametrize("arbitrator", by_speed(ARBITRATORS))
def test_engine_trials_equal_env_episodes(modules9, modules9_w, arbitrator):
    modules9 = modules9_w if arbitrator == "w-learning" else modules9
    world = WorldConfig(p_obstacle=0.3, p_chase=0.8, max_steps=150)
    seeds = np.arange(300)
    res = run_trials(modules9, arbitrator, seeds, world=world)
    for s in seeds:
        traj, cum, info, _term, trunc = play_env(modules9, arbitrator, int(s), world)
        np.testing.assert_array_equal(traj, record_trial(modules9, arbitrator, int(s), world=world))
        assert res.cum_reward[s] == cum
        assert res.steps[s] == info["steps"]
        assert res.collected[s] == info["collected"]
        assert res.n_prizes[s] == info["n_prizes"]
        assert res.obstacle_hits[s] == info["obstacle_hits"]
        assert res.success[s] == info["success"]
        assert res.captured[s] == info["captured"]
        assert res.truncated[s] == trunc
        assert res.perc_collected[s] == pytest.approx(100 * info["collected"] / info["n_prizes"])


@pytest.fixture(scope="module")
def modules9_ties(modules9):
    """modules9 with every Q value rounded to a coarse step: many Q rows with tied greedy
    actions, instances of equal weight and equal losses (every tie-breaking path draws)."""
    from modarb.modules.artifact import ModuleSet

    tables = {name: np.round(q * 2.0) / 2.0 for name, q in modules9.tables.items()}
    return ModuleSet(modules9.classes, tables, modules9.config)


@pytest.mark.parametrize("arbitrator", by_speed(["selection", "top-q", "voting", "negotiated-w"]))
def test_engine_equals_env_episodes_when_values_tie(modules9_ties, arbitrator):
    world = WorldConfig(p_obstacle=0.4, p_chase=0.8, max_steps=120)
    seeds = np.arange(150)
    res = run_trials(modules9_ties, arbitrator, seeds, world=world)
    for s in seeds:
        traj, cum, info, _term, _trunc = play_env(modules9_ties, arbitrator, int(s), world)
        np.testing.assert_array_equal(
            traj, record_trial(modules9_ties, arbitrator, int(s), world=world)
        )
        assert res.cum_reward[s] == cum
        assert res.steps[s] == info["steps"]


LAYOUT6 = """
X....*
.#..*.
..*#..
*..A.#
.#...*
*...#.
"""


@pytest.mark.parametrize("arbitrator", [a for a in ARBITRATORS if a != "w-learning"])
def test_engine_on_a_fixed_layout_equals_env_episodes(modules5, arbitrator):
    world = WorldConfig(size=6, p_chase=0.7, max_steps=80)
    layout = parse_layout(LAYOUT6)
    seeds = np.arange(60)
    res = run_trials(modules5, arbitrator, seeds, world=world, layout=layout)
    assert np.all(res.n_prizes == 6) and np.all(res.n_obstacles == 5)
    assert np.isnan(res.p_obstacle).all()
    for s in seeds:
        traj, cum, info, _term, _trunc = play_env(modules5, arbitrator, int(s), world, LAYOUT6)
        rec = record_trial(modules5, arbitrator, int(s), world=world, layout=layout)
        np.testing.assert_array_equal(traj, rec)
        assert res.cum_reward[s] == cum and res.steps[s] == info["steps"]
    # Different seeds play the same map differently.
    assert len(set(res.steps.tolist())) > 1


def test_layout_errors_name_the_problem(modules5):
    layout = parse_layout(LAYOUT6)
    with pytest.raises(ValueError, match=r"world\.size"):
        run_trials(modules5, "voting", [0], layout=layout)
    with pytest.raises(ValueError, match="p_obstacle must be left out"):
        run_trials(modules5, "voting", [0], 0.1, world=WorldConfig(size=6), layout=layout)
    with pytest.raises(ValueError, match="layout must be a modarb"):
        run_trials(modules5, "voting", [0], world=WorldConfig(size=6), layout=LAYOUT6)


def test_greedy_combination_and_softmax_voting_also_match(modules9):
    world = WorldConfig(p_obstacle=0.2, p_chase=0.6, max_steps=100)
    for arb, tau in (("combination", 0.0), ("voting", 1.0)):
        for s in range(40):
            rec = record_trial(modules9, arb, s, world=world, tau=tau)
            env = gym.make(
                "modarb/PredatorPrize-v0", p_obstacle=0.2, p_chase=0.6, max_steps=100
            ).unwrapped
            obs, _ = env.reset(seed=s)
            agent = ModularAgent(modules9, arbitrator=arb, seed=s, tau=tau)
            for row in rec:
                a = agent.act(obs)
                assert a == row[0]
                obs, *_ = env.step(a)


def test_chunking_and_per_trial_settings_do_not_change_results(modules9):
    seeds = np.arange(500, 900)
    po = np.linspace(0, 0.5, len(seeds))
    pc = np.linspace(0.5, 1.0, len(seeds))
    whole = run_trials(modules9, "voting", seeds, po, pc)
    parts = [
        run_trials(modules9, "voting", seeds[i : i + 37], po[i : i + 37], pc[i : i + 37])
        for i in range(0, len(seeds), 37)
    ]
    for name, col in whole.columns().items():
        np.testing.assert_array_equal(col, np.concatenate([p.columns()[name] for p in parts]))
    # A trial alone gives the same as inside a batch.
    one = run_trials(modules9, "voting", seeds[123:124], po[123:124], pc[123:124])
    assert one.cum_reward[0] == whole.cum_reward[123]


def test_a_batch_plays_in_calls_of_bounded_size_and_an_interrupt_stops_it(
    modules9, monkeypatch
):
    """Each engine thread plays its trials in calls of at most ENGINE_CHUNK_TRIALS (the
    same results as one call each); Ctrl-C during one call ends the batch: no thread starts
    another call."""
    from modarb.engine import rollout

    seeds = np.arange(200)
    po = np.linspace(0, 0.5, len(seeds))
    whole = run_trials(modules9, "voting", seeds, po, 0.75)
    monkeypatch.setattr(rollout, "ENGINE_CHUNK_TRIALS", 7)
    calls = []
    play = rollout._play_range
    monkeypatch.setattr(
        rollout, "_play_range", lambda k, lo, hi, *a: calls.append(hi - lo) or play(k, lo, hi, *a)
    )
    chunked = run_trials(modules9, "voting", seeds, po, 0.75)
    assert max(calls) == 7 and sum(calls) == 200
    for name, col in whole.columns().items():
        np.testing.assert_array_equal(col, chunked.columns()[name])

    calls.clear()

    def interrupted(k, lo, hi, *a):
        calls.append(hi - lo)
        if len(calls) == 3:
            raise KeyboardInterrupt
        play(k, lo, hi, *a)

    monkeypatch.setattr(rollout, "_play_range", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_trials(modules9, "voting", seeds, po, 0.75)
    threads = rollout._threads(len(seeds))
    assert len(calls) <= 3 + threads - 1  # each other thread ends the call it is in, at most


@pytest.mark.parametrize("arbitrator", ["selection", "voting"])
def test_growing_the_slot_room_mid_run_does_not_change_results(modules9, monkeypatch, arbitrator):
    from modarb.engine import rollout

    seeds = np.arange(300)
    po = np.linspace(0, 0.5, len(seeds))
    whole = run_trials(modules9, arbitrator, seeds, po, 0.75)
    # Room for one obstacle per map: every map with more stops the kernel, which is called
    # again from that trial with more room.
    monkeypatch.setattr(rollout, "SLOT_WIDTH", 1)
    calls = []
    grow = rollout._padded
    monkeypatch.setattr(rollout, "_padded", lambda *a: calls.append(a) or grow(*a))
    regrown = run_trials(modules9, arbitrator, seeds, po, 0.75)
    assert any(a[0] > 81 for a in calls if a[1] is np.int64)  # the store did grow
    for name, col in whole.columns().items():
        np.testing.assert_array_equal(col, regrown.columns()[name])


def test_thread_count_does_not_change_results(tmp_path):
    # One process started with a pool of 3 threads plays the same trials on 1, 2 and 3 of them
    # (numba.set_num_threads); 3 does not divide the 400 trials.
    code = textwrap.dedent("""
        import sys, numpy as np, numba
        from modarb.modules import train_modules
        from modarb.engine import run_trials
        ms = train_modules(size=9, episodes=3)
        out = {}
        for threads in (1, 2, 3):
            numba.set_num_threads(threads)
            for arb in ("combination", "selection", "voting"):
                r = run_trials(ms, arb, np.arange(400), np.linspace(0, .5, 400), 0.75)
                out[f"{threads}_{arb}_cum"] = r.cum_reward
                out[f"{threads}_{arb}_steps"] = r.steps
        np.savez(sys.argv[1], **out)
    """)
    env = dict(os.environ, NUMBA_NUM_THREADS="3")
    path = tmp_path / "threads.npz"
    subprocess.run([sys.executable, "-c", code, str(path)], check=True, env=env)
    with np.load(path) as z:
        results = {k: z[k] for k in z.files}
    assert len(results) == 3 * 3 * 2
    for k, one in results.items():
        if k.startswith("1_"):
            for threads in (2, 3):
                np.testing.assert_array_equal(results[f"{threads}{k[1:]}"], one)


def test_results_have_sensible_metrics(modules9):
    res = run_trials(modules9, "combination", np.arange(300), 0.0, 0.5)
    assert len(res) == 300
    assert res.success.mean() > 0.5
    assert np.all(res.success | res.captured | res.truncated)
    assert not np.any(res.success & res.captured)
    assert np.all(res.collected[res.success] == res.n_prizes[res.success])
    assert np.all(res.obstacle_hits == 0)  # p_obstacle = 0
    assert res.seed.dtype == np.int64 and res.success.dtype == bool


def test_bad_settings_are_refused_before_compiled_code(modules9, modules5):
    with pytest.raises(ValueError, match="arbitrator must be one of"):
        run_trials(modules9, "dictator", [0])
    with pytest.raises(ValueError, match="p_obstacle"):
        run_trials(modules9, "voting", [0, 1], p_obstacle=[0.1, 1.5])
    with pytest.raises(ValueError, match="p_chase"):
        run_trials(modules9, "voting", [0], p_chase=-0.1)
    with pytest.raises(ValueError, match="p_prize \\+ p_obstacle"):
        run_trials(modules9, "voting", [0], p_obstacle=0.9)
    with pytest.raises(ValueError, match="one value per seed"):
        run_trials(modules9, "voting", [0, 1, 2], p_obstacle=[0.1, 0.2])
    with pytest.raises(ValueError, match="seeds"):
        run_trials(modules9, "voting", [-1])
    with pytest.raises(ValueError, match="seeds"):
        run_trials(modules9, "voting", [0.5])
    with pytest.raises(ValueError, match="strict"):
        run_trials(modules5, "voting", [0], size_policy="strict")
    with pytest.raises(ValueError, match="tau"):
        run_trials(modules9, "voting", [0], tau=-2)
    with pytest.raises(ValueError, match="modules must be a ModuleSet"):
        run_trials(None, "voting", [0])
    with pytest.raises(ValueError, match="p_prize must be > 0"):
        run_trials(modules9, "voting", [0], world=WorldConfig(p_prize=0.0))


def test_modules_trained_small_run_on_a_larger_world(modules5):
    res = run_trials(modules5, "combination", np.arange(20), world=WorldConfig(size=15))
    assert len(res) == 20 and res.n_prizes.min() >= 1
