"""In-task learning: on-policy refinement and W-learning."""

import dataclasses

import numpy as np
import pytest

from modarb.arbitration.agent import ModularAgent
from modarb.domain.config import WorldConfig
from modarb.engine import run_trials
from modarb.engine.intask import (
    INTASK_MAX_STEPS,
    InTaskConfig,
    learn_w,
    recorded_world,
    refine,
)
from modarb.modules import load_modules

CAPPED5 = WorldConfig(size=5, max_steps=60)
"""The thesis's world at the small modules' size, episodes capped at 60 steps."""


@pytest.fixture(scope="module")
def learned(modules5):
    return learn_w(modules5, InTaskConfig(episodes=300, world=CAPPED5, seed=3))


def test_learn_w_fills_w_keeps_q_and_is_deterministic(modules5, learned):
    ms = learned.modules
    assert set(ms.learned_w) == set(ms.names)
    for n in ms.names:
        np.testing.assert_array_equal(ms.tables[n], modules5.tables[n])
    # Some W moved away from 0, all finite.
    assert any(np.abs(w).max() > 0 for w in ms.learned_w.values())
    again = learn_w(modules5, InTaskConfig(episodes=300, world=CAPPED5, seed=3))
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
    cfg = InTaskConfig(episodes=200, world=CAPPED5, seed=1)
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
    out = refine(modules5, "selection", InTaskConfig(episodes=200, world=CAPPED5, seed=2)).modules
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
        InTaskConfig(world=WorldConfig(max_steps=10**12))
    with pytest.raises(ValueError, match="world: unknown world field\\(s\\) sizes"):
        InTaskConfig(world={"sizes": 5})


def test_the_step_cap_is_the_worlds_alone(modules5):
    """The config's own step cap is gone: giving one says where it went, and so does the
    learners' earlier world argument beside the config."""
    with pytest.raises(ValueError, match="max_steps is the world's step cap: pass InTaskConfig"):
        InTaskConfig(max_steps=60)
    with pytest.raises(ValueError, match="world belongs to the config"):
        learn_w(modules5, InTaskConfig(episodes=3), world=CAPPED5)
    with pytest.raises(ValueError, match="world belongs to the config"):
        refine(modules5, "combination", InTaskConfig(episodes=3), CAPPED5)
    assert InTaskConfig().world_for(modules5) == WorldConfig(size=5, max_steps=INTASK_MAX_STEPS)
    assert InTaskConfig(world={"size": 5, "max_steps": 60}).world == CAPPED5
    # The cap holds: no episode is longer than the world's max_steps.
    res = learn_w(modules5, InTaskConfig(episodes=40, world=CAPPED5.with_fields(max_steps=7)))
    assert res.steps.max() <= 7 and (res.steps == 7).any()


def test_the_history_records_the_world_played(modules5, learned, tmp_path):
    """A thesis world is recorded by its size and step cap (as records always held them, so
    that a default run's file keeps its checksum); any other world whole."""
    rec = learned.modules.history[-1]
    assert (rec["world_size"], rec["max_steps"]) == (5, 60) and "world" not in rec
    assert recorded_world(rec) == CAPPED5
    world = WorldConfig(size=5, max_steps=40, r_predator=-50.0, rules="original")
    refined = refine(modules5, "combination", InTaskConfig(episodes=20, world=world)).modules
    rec = refined.history[-1]
    assert recorded_world(rec) == world
    assert rec["world"]["rules"] == "original" and rec["world"]["r_predator"] == -50.0
    back = load_modules(refined.save(tmp_path / "r.npz"))
    assert back.history == refined.history and back.checksum == refined.checksum
    # Without a world in the config the record holds the default one it played.
    default = learn_w(modules5, InTaskConfig(episodes=5)).modules.history[-1]
    assert recorded_world(default) == WorldConfig(size=5, max_steps=INTASK_MAX_STEPS)


def _world5():
    from modarb.domain.config import WorldConfig

    return WorldConfig(size=5)


def test_obstacle_probabilities_are_checked_against_the_worlds_own_map_draw(modules5):
    """One check (WorldConfig.check_p_obstacle): the exclusive draw refuses p_prize +
    p_obstacle > 1, the original rules' draw, which draws prizes and obstacles apart, takes it."""
    from modarb.domain import WorldConfig

    config = InTaskConfig(episodes=3, seed=0, p_obstacle=(0.0, 0.9), world=WorldConfig(size=5, max_steps=10))
    with pytest.raises(ValueError, match=r"p_prize \+ p_obstacle must be at most 1"):
        learn_w(modules5, config)
    original = WorldConfig(size=5, max_steps=10, rules="original")
    learned = learn_w(modules5, dataclasses.replace(config, world=original))
    assert learned.env_steps > 0
