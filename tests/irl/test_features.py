"""The features are ModularAgent's instances: the same objects, vision and table rows."""

import numpy as np
import pytest

import modarb
from modarb.demos import load_demos
from modarb.irl.features import build_instances
from modarb.irl.module_mdp import GammaTables, build_mdp, solve

from .conftest import record


def _obs(demos, i, m):
    state, prize, obstacle = demos.grid(i)
    obs = np.zeros((4, m, m), dtype=np.int8)
    obs[0, state[0], state[1]] = 1
    obs[1, state[2], state[3]] = 1
    obs[2] = prize
    obs[3] = obstacle
    return obs


@pytest.mark.parametrize("rules", ["standard", "original"])
def test_features_are_the_agents_summed_q_rows(tmp_path, modules5, rules):
    path = record(tmp_path / "d.parquet", modules5, 12, rules=rules, tau=1.0)
    demos = load_demos(path)
    inst = build_instances(demos, modules5)
    F = inst.features(modules5.tables)
    agent = modarb.ModularAgent(modules5, "combination", rules=rules)
    checked = 0
    for i in range(len(demos)):
        _, meta, q, _, order = agent._instances(_obs(demos, i, modules5.size))
        rows = np.flatnonzero(inst.decision == i)
        assert len(rows) == len(meta)
        for c, name in enumerate(modules5.names):
            mine = [k for k, (cls, _, _) in enumerate(meta) if cls == name]
            assert np.allclose(F[c, :, i], q[mine].sum(axis=0) if mine else 0.0)
        # The original order's ranks (Module Selection's 'last' tie) are the agent's.
        assert sorted(inst.rank[rows].tolist()) == sorted(order.tolist())
        checked += 1
    assert checked == len(demos) > 50


def test_the_original_rules_see_the_predator_within_3_only(tmp_path, modules9):
    path = record(tmp_path / "d.parquet", modules9, 3, rules="original", tau=1.0, max_steps=60)
    demos = load_demos(path)
    inst = build_instances(demos, modules9)
    pred = modules9.names.index("predator")
    seen = np.zeros(len(demos), dtype=bool)
    seen[inst.decision[inst.cls == pred]] = True
    far = (np.abs(demos.predator - demos.agent) > 3).any(axis=1)
    assert far.any() and not (seen & far).any() and seen[~far].all()


def test_the_module_mdp_at_gamma_0_pays_the_contact_reward(modules5):
    """At gamma 0 a static class's Q is its immediate reward: the move onto the object."""
    mdp = build_mdp(modules5, "prize")
    q, _dq = solve(mdp, 0.0)
    from modarb.modules.relstate import state_index

    m = modules5.size
    assert np.array_equal(q[state_index(1, 0, m)], [0, 10, 0, 0])  # object below: Down
    assert np.array_equal(q[state_index(0, -1, m)], [0, 0, 10, 0])  # object left: Left
    assert np.abs(q[state_index(2, 2, m)]).max() == 0


@pytest.mark.slow
def test_the_discount_derivative_and_the_trained_tables(modules9):
    tables = GammaTables(modules9)
    for cls in modules9.classes:
        _q, dq = tables(cls.name, 0.5)
        qp, _ = tables(cls.name, 0.5 + 1e-6)
        qm, _ = tables(cls.name, 0.5 - 1e-6)
        assert np.allclose(dq, (qp - qm) / 2e-6, atol=1e-4)
        # At the class's own discount the exact solution is close to what SARSA learned.
        exact, _ = tables(cls.name, cls.gamma)
        trained = modules9.tables[cls.name]
        used = np.abs(trained).sum(axis=1) > 0
        r = np.corrcoef(exact[used].ravel(), trained[used].ravel())[0, 1]
        assert r > 0.85, (cls.name, r)


def test_the_module_mdp_takes_the_capture_rule_its_set_trained_under():
    """A swap of cells is a capture under the standard rules, not under the original ones
    (captures on the same cell only): the predator's MDP, as its set's training defined it,
    pays the capture for stepping into a chasing predator next to the agent only under the
    first."""
    from modarb.modules import THESIS_CLASSES, TrainConfig, train_modules
    from modarb.modules.relstate import state_index

    q = {}
    for rules in ("standard", "original"):
        modules = train_modules(THESIS_CLASSES, TrainConfig(size=5, episodes=1, rules=rules))
        q[rules], _ = solve(build_mdp(modules, "predator"), 0.0)
    right, beside = 3, state_index(0, 1, 5)  # the predator one cell to the right
    assert q["standard"][beside, right] == -100.0
    assert q["original"][beside, right] > -100.0
