"""SARSA(lambda) training: trained modules behave as their MDPs say."""

import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from modarb.domain.rules import ACTION_DC, ACTION_DR, move
from modarb.modules import (
    PRIZE,
    ModuleClass,
    TrainConfig,
    train_class,
    train_modules,
    train_modules_curves,
)
from modarb.modules.relstate import index_lut, n_states, offset_of, state_index
from modarb.modules.training import CURVE_POINTS, train_class_counted


def test_relative_state_indexing_round_trips():
    for m in (3, 9):
        seen = set()
        for dr in range(-(m - 1), m):
            for dc in range(-(m - 1), m):
                i = state_index(dr, dc, m)
                assert offset_of(i, m) == (dr, dc)
                seen.add(i)
        assert seen == set(range(n_states(m)))


def test_index_lut_clips_larger_worlds_and_strict_refuses():
    lut = index_lut(15, 9, "clip")
    assert lut.shape == (29, 29)
    # Offset (-14, 14) of the 15-world is clipped to (-8, 8) of the 9-table.
    assert lut[0, 28] == state_index(-8, 8, 9)
    assert lut[14, 14] == state_index(0, 0, 9)
    assert index_lut(5, 9)[4, 4] == state_index(0, 0, 9)
    with pytest.raises(ValueError, match="size_policy='strict'"):
        index_lut(15, 9, "strict")
    with pytest.raises(ValueError, match="size_policy must be one of"):
        index_lut(9, 9, "wrap")


def test_prize_module_greedily_closes_the_distance(modules9):
    q = modules9.tables["prize"]
    m = modules9.size
    bad = []
    for dr in range(-(m - 1), m):
        for dc in range(-(m - 1), m):
            if dr == 0 and dc == 0:
                continue
            row = q[state_index(dr, dc, m)]
            best = np.flatnonzero(row == row.max())
            for a in best:
                # The offset after action a: the agent moves by (DR, DC), the prize stays.
                ndr, ndc = dr - ACTION_DR[a], dc - ACTION_DC[a]
                if abs(ndr) + abs(ndc) >= abs(dr) + abs(dc):
                    bad.append((dr, dc, int(a)))
    assert bad == []


def test_obstacle_module_matches_its_one_step_expectation(modules9):
    """gamma = 0: Q(s, a) = -10 * P(a lands on the obstacle | s), which is 1 for the move onto
    an adjacent obstacle, 0 for moves that cannot land on it."""
    q = modules9.tables["obstacle"]
    m = modules9.size
    for dr in range(-(m - 1), m):
        for dc in range(-(m - 1), m):
            if (dr, dc) == (0, 0):
                continue  # standing on it: landing depends on walls, checked below
            row = q[state_index(dr, dc, m)]
            for a in range(4):
                lands = (dr, dc) == (ACTION_DR[a], ACTION_DC[a])
                expected = -10.0 if lands else 0.0
                assert row[a] == pytest.approx(expected, abs=1e-9), (dr, dc, a, row)
    # On the obstacle, an action keeps the agent there only at a wall, which the relative
    # state cannot see: Q is -10 times the chance of being at that wall among the visits
    # to (0, 0), a probability strictly between 0 and 1.
    row = q[state_index(0, 0, m)]
    assert np.all(row < 0) and np.all(row > -10)


def test_predator_module_never_steps_toward_an_adjacent_predator(modules9):
    q = modules9.tables["predator"]
    m = modules9.size
    for a_toward in range(4):
        dr, dc = int(ACTION_DR[a_toward]), int(ACTION_DC[a_toward])
        row = q[state_index(dr, dc, m)]
        best = set(np.flatnonzero(row == row.max()).tolist())
        assert a_toward not in best, (dr, dc, row)
        assert row[a_toward] == pytest.approx(-100.0)


def test_same_seed_same_tables_and_seed_matters():
    a = train_modules(size=4, episodes=3, seed=7)
    b = train_modules(size=4, episodes=3, seed=7)
    c = train_modules(size=4, episodes=3, seed=8)
    for name in a.names:
        np.testing.assert_array_equal(a.tables[name], b.tables[name])
    assert any(not np.array_equal(a.tables[n], c.tables[n]) for n in a.names)
    assert a.checksum == b.checksum != c.checksum


def test_weights_are_population_std(modules5):
    for name in modules5.names:
        np.testing.assert_allclose(
            modules5.weights[name], np.std(modules5.tables[name], axis=1, ddof=0)
        )


def test_schedules_and_options_change_training():
    base = TrainConfig(size=4, episodes=3)
    per = TrainConfig(size=4, episodes=3, schedule="per-placement")
    assert not np.array_equal(train_class(PRIZE, base), train_class(PRIZE, per))


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(episodes=0), "episodes"),
        (dict(lam=1.5), "lam"),
        (dict(size=1), "size"),
        (dict(schedule="sometimes"), "schedule"),
        (dict(max_episode_steps=0), "max_episode_steps"),
        (dict(seed=-1), "seed"),
        (dict(size=101), "size must be an integer >= 2 and <= 100, got 101"),
        (dict(size=10**12), "size must be an integer >= 2 and <= 100"),
        (dict(size=57), "size must be at most 56 to train: a 57 x 57 world has 10,556,001"),
        (dict(episodes=10**12), "episodes must be an integer >= 1 and <= 10,000,000,000"),
        (dict(episodes=10**7), "episodes must be at most 1,524,157 at size 9: 10,000,000 per"),
        (dict(max_episode_steps=10**7), "max_episode_steps must be an integer >= 1 and <= 1,0"),
        (
            dict(procedure="original", original_episodes=(10**6, 1, 1)),
            "original_episodes must be at most 250,000 each",
        ),
    ],
)
def test_bad_training_options_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        TrainConfig(**kwargs)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(gamma=1.0), "gamma"),
        (dict(plane="wall"), "plane"),
        (dict(contact="touch"), "contact"),
        (dict(motion="fly"), "motion"),
        (dict(name="a b"), "name"),
    ],
)
def test_bad_module_class_names_the_field(kwargs, field):
    spec = dict(name="x", reward=1.0, gamma=0.5) | kwargs
    with pytest.raises(ValueError, match=field):
        ModuleClass(**spec)


def test_compiled_trainer_equals_pure_python():
    """The same trainer code run with NUMBA_DISABLE_JIT=1 gives the same tables (both
    procedures)."""
    code = textwrap.dedent("""
        import sys, numpy as np
        from modarb.modules import ModuleClass, TrainConfig, train_modules, train_modules_curves
        from modarb.modules.classes import ORIGINAL_PREDATOR
        ms, curves = train_modules_curves(size=3, episodes=2, max_episode_steps=8, seed=3)
        # The original procedure on small worlds (a prize class that sees 3 cells).
        near = ModuleClass("near", reward=10.0, gamma=0.7, vision=3)
        orig = train_modules(
            [near, ORIGINAL_PREDATOR], TrainConfig.original(size=4, original_episodes=(3, 1, 3))
        )
        tables = {n: ms.tables[n] for n in ms.names}
        tables.update({"original-" + n: orig.tables[n] for n in orig.names})
        for n, c in curves.items():
            tables["curve-" + n] = np.stack([c.episodes, c.env_steps, c.cum_reward, c.success_rate])
        np.savez(sys.argv[1], **tables)
    """)
    out = {}
    for jit in ("0", "1"):
        path = os.path.join(os.environ.get("TMPDIR", "/tmp"), f"modarb-jit{jit}-{os.getpid()}.npz")
        env = dict(os.environ, NUMBA_DISABLE_JIT=jit)
        subprocess.run(
            [sys.executable, "-W", "ignore::RuntimeWarning", "-c", code, path], check=True, env=env
        )
        with np.load(path) as z:
            out[jit] = {k: z[k] for k in z.files}
        os.unlink(path)
    assert out["0"].keys() == out["1"].keys()
    for k in out["0"]:
        np.testing.assert_array_equal(out["0"][k], out["1"][k])


def test_training_curves_count_every_episode_and_follow_the_class_rewards():
    config = TrainConfig(size=5, episodes=4, seed=1)
    modules, curves = train_modules_curves(config=config)
    assert modules.checksum == train_modules(config=config).checksum  # recording draws nothing
    for k, cls in enumerate(modules.classes):
        c = curves[cls.name]
        _, n_episodes, n_steps = train_class_counted(cls, config, k)
        assert len(c.episodes) == CURVE_POINTS  # 2,400 or 2,500 episodes in 200 blocks
        assert c.episodes.sum() == n_episodes and c.episodes.max() - c.episodes.min() <= 1
        assert c.env_steps.sum() == n_steps
        assert ((0 <= c.success_rate) & (c.success_rate <= 1)).all()
    prize, obstacle, predator = curves["prize"], curves["obstacle"], curves["predator"]
    assert prize.episodes.sum() == predator.episodes.sum() == 4 * 25 * 24
    # Contact pays once and ends the episode: reward = r * P(contact).
    np.testing.assert_allclose(prize.cum_reward, 10.0 * prize.success_rate)
    np.testing.assert_allclose(predator.cum_reward, -100.0 * (1.0 - predator.success_rate))
    # The obstacle never ends an episode: every one lasts the cap; success is no contact.
    assert obstacle.episodes.sum() == 4 * 25 * 25
    np.testing.assert_array_equal(obstacle.env_steps, obstacle.episodes * 40)
    assert (obstacle.cum_reward <= 0).all()
    assert (obstacle.cum_reward[obstacle.success_rate == 1.0] == 0).all()
    # Epsilon anneals from 1 to 0: the last blocks succeed far more often than the first.
    for c in (prize, obstacle, predator):
        assert c.success_rate[-20:].mean() > c.success_rate[:20].mean() + 0.15


def test_moves_used_by_trainer_are_the_domain_moves():
    # The trainer imports the rules; a sanity check that the relative-state arithmetic
    # agrees with them: moving Right from (0, 0) changes the offset of an object at (0, 2).
    nr, nc = move(0, 0, 3, 5)
    assert (0 - nr, 2 - nc) == (0, 1)


def test_training_in_chunks_gives_the_tables_and_curves_of_one_pass(monkeypatch):
    """Training returns to Python between chunks of episodes (so that Ctrl-C reaches it);
    a chunk of 3 episodes gives what one pass over all of them gives."""
    import modarb.modules.training as training

    config = TrainConfig(size=4, episodes=3, max_episode_steps=10, seed=2)
    calls = []
    real = training.train_table

    def counted(*args):
        calls.append(args[-2:])
        return real(*args)

    whole, whole_curve = training.train_class_curve(PRIZE, config)
    monkeypatch.setattr(training, "TRAIN_CHUNK_STEPS", 30)
    monkeypatch.setattr(training, "train_table", counted)
    chunked, chunked_curve = training.train_class_curve(PRIZE, config)
    total = 3 * 4**4 - 3 * 16  # placements with agent and prize on one cell are left out
    assert calls[0] == (0, 3) and calls[-1][1] == total and len(calls) == -(-total // 3)
    np.testing.assert_array_equal(chunked, whole)
    np.testing.assert_array_equal(chunked_curve.cum_reward, whole_curve.cum_reward)


@pytest.mark.slow
@pytest.mark.skipif(not hasattr(signal, "SIGINT"), reason="needs SIGINT")
def test_ctrl_c_reaches_a_long_training_and_nothing_is_written(tmp_path):
    """``modarb train`` with weeks of episodes, interrupted inside its compiled loop: it
    stops with exit code 130 and one line, and writes no modules file."""
    out = tmp_path / "m.npz"
    child = (
        "import signal, sys\n"
        "signal.signal(signal.SIGINT, signal.default_int_handler)\n"
        "from modarb.cli import main\n"
        "sys.argv = ['modarb', 'train', '--episodes', '1000000', '--out', sys.argv[1]]\n"
        "main()\n"
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", child, str(out)], stderr=subprocess.PIPE, text=True
    )
    first = proc.stderr.readline()
    assert first.startswith("training 3 module classes"), first
    time.sleep(3.0)  # well inside the prize class's compiled training (hours of it)
    proc.send_signal(signal.SIGINT)
    try:
        _, rest = proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert proc.returncode == 130, rest
    assert rest.strip().splitlines() == [f"interrupted: training stopped, nothing written to {out}"]
    assert not out.exists()
