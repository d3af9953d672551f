"""In-task learning: on-policy refinement and W-learning."""

import numpy as np
import pytest

from modarb.arbitration.agent import ModularAgent
from modarb.engine import run_trials
from modarb.engine.intask import InTaskConfig, learn_w, refine
from modarb.modules import load_modules


@pytest.fixture(scope="module")
def learned(modules5):
    return learn_w(modules5, InTaskConfig(episodes=300, max_steps=60, seed=3))


def test_learn_w_fills_w_keeps_q_and_is_deterministic(modules5, learned):
    ms = learned.modules
    assert set(ms.learned_w) == set(ms.names)
    for n in ms.names:
        np.testing.assert_array_equal(ms.tables[n], modules5.tables[n])
    # Some W moved away from 0, all finite.
    assert any(np.abs(w).max() > 0 for w in ms.learned_w.values())
    again = learn_w(modules5, InTaskConfig(episodes=300, max_steps=60, seed=3))
    for n in ms.names:
        np.testing.assert_array_equal(again.modules.learned_w[n], ms.learned_w[n])
    assert ms.history[-1]["step"] == "wlearn" and ms.history[-1]["episodes"] == 300
    assert learned.env_steps == learned.steps.sum() > 0


def test_learned_w_survives_save_and_load_and_drives_w_learning(tmp_path, learned):
    path = learned.modules.save(tmp_path / "w.npz")
    back = load_modules(path)
    for n in back.names:
        np.testing.assert_array_equal(back.learned_w[n], learned.modules.learned_w[n])
    assert back.history == learned.modules.history
    assert back.checksum == learned.modules.checksum
    res = run_trials(back, "w-learning", np.arange(50), 0.1, 0.7, world=_world5())
    assert len(res) == 50
    agent = ModularAgent(back, arbitrator="w-learning", seed=1)
    assert agent.arbitrator.name == "w-learning"


def test_tampered_learned_w_fails_the_checksum(tmp_path, learned):
    path = learned.modules.save(tmp_path / "w.npz")
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    key = next(k for k in arrays if k.startswith("w/"))
    arrays[key] = arrays[key] + 1.0
    np.savez(tmp_path / "bad.npz", **arrays)
    with pytest.raises(ValueError, match="checksum"):
        load_modules(tmp_path / "bad.npz")


def test_refine_changes_the_tables_deterministically(modules5):
    cfg = InTaskConfig(episodes=200, max_steps=60, seed=1)
    a = refine(modules5, "combination", cfg)
    b = refine(modules5, "combination", cfg)
    changed = 0
    for n in modules5.names:
        np.testing.assert_array_equal(a.modules.tables[n], b.modules.tables[n])
        changed += int((a.modules.tables[n] != modules5.tables[n]).sum())
    assert changed > 0
    rec = a.modules.history[-1]
    assert rec["step"] == "refine" and rec["arbitrator"] == "combination"
    assert a.modules.learned_w == {}


def test_refined_obstacle_values_stay_between_their_rewards(modules5):
    # The obstacle class has gamma 0: its SARSA target is the immediate reward alone, so
    # refinement can only move its values towards 0 or -10, never outside [-10, 0].
    out = refine(modules5, "selection", InTaskConfig(episodes=200, max_steps=60, seed=2)).modules
    t = out.tables["obstacle"]
    lo = min(modules5.tables["obstacle"].min(), -10.0)
    hi = max(modules5.tables["obstacle"].max(), 0.0)
    assert t.min() >= lo - 1e-9 and t.max() <= hi + 1e-9


def test_in_task_options_are_checked():
    with pytest.raises(ValueError, match="episodes"):
        InTaskConfig(episodes=0)
    with pytest.raises(ValueError, match="alpha"):
        InTaskConfig(alpha=0.0)
    with pytest.raises(ValueError, match="p_chase"):
        InTaskConfig(p_chase=(0.5, 1.5))
    # Sizes beyond the bounds are refused before anything is allocated.
    with pytest.raises(ValueError, match=r"episodes must be an integer >= 1 and <= 10,000,000,"):
        InTaskConfig(episodes=10**12)
    with pytest.raises(ValueError, match=r"max_steps must be an integer >= 1 and <= 1,000,000,"):
        InTaskConfig(max_steps=10**12)


def _world5():
    from modarb.domain.config import WorldConfig

    return WorldConfig(size=5)


def test_obstacle_probabilities_are_checked_against_the_worlds_own_map_draw(modules5):
    """One check (WorldConfig.check_p_obstacle): the exclusive draw refuses p_prize +
    p_obstacle > 1, the original rules' draw, which draws prizes and obstacles apart, takes it."""
    from modarb.domain import WorldConfig

    config = InTaskConfig(episodes=3, max_steps=10, seed=0, p_obstacle=(0.0, 0.9))
    with pytest.raises(ValueError, match=r"p_prize \+ p_obstacle must be at most 1"):
        learn_w(modules5, config, world=WorldConfig(size=5))
    learned = learn_w(modules5, config, world=WorldConfig(size=5, rules="original"))
    assert learned.env_steps > 0
