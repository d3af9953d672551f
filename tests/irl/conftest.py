"""Demonstrations for the fit's tests: Module Combination with planted class weights,
recorded by the Gymnasium wrapper."""

import gymnasium as gym
import pytest

import modarb
from modarb.demos import RecordDemos
from modarb.demos.wrapper import record_policy
from modarb.modules import ModuleSet


def weighted(modules: ModuleSet, class_weights: dict[str, float]) -> ModuleSet:
    """Each class's table times its weight: Module Combination then sums w_c Q_c."""
    tables = {n: class_weights.get(n, 1.0) * t for n, t in modules.tables.items()}
    return ModuleSet(classes=modules.classes, tables=tables, config=modules.config)


def record(path, modules, episodes, arbitrator="combination", class_weights=None, tau=None,
           rules="standard", p_chase=0.5, first_seed=0, max_steps=100):
    """Record ``episodes`` episodes of ModularAgent on a world of the modules' size."""
    cw = dict(class_weights or {})
    agent = modarb.ModularAgent(weighted(modules, cw), arbitrator, tau=tau, rules=rules)
    env = RecordDemos(
        gym.make("modarb/PredatorPrize-v0", size=modules.size, p_chase=p_chase, rules=rules, max_steps=max_steps),
        path, source="arbitrator", policy=arbitrator, tau=agent.tau,
        class_weights=cw or None, agent_seed=lambda s: s,
    )
    record_policy(env, agent.act, range(first_seed, first_seed + episodes), before_episode=agent.reset)
    env.close()
    return path


PLANTED = {"prize": 1.0, "obstacle": 2.0, "predator": 0.5}


@pytest.fixture(scope="session")
def planted_demos(tmp_path_factory, modules5):
    """80 episodes of combination at tau 1 with the planted weights, size 5."""
    return record(tmp_path_factory.mktemp("irl") / "d.parquet", modules5, 80, class_weights=PLANTED, tau=1.0)


@pytest.fixture(scope="session")
def modules5_file(tmp_path_factory, modules5):
    return modules5.save(tmp_path_factory.mktemp("irlm") / "m.npz")
