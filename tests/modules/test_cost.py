"""The module training cost: steps counted by replaying the recorded training."""

import dataclasses

import numpy as np
import pytest

from modarb.modules import train_modules
from modarb.modules.cost import module_training_cost


def test_replay_counts_the_steps_of_the_stored_training(modules5):
    cost = module_training_cost(modules5)
    assert cost.classes == ("prize", "obstacle", "predator")
    n_place = 25 * 25
    for name in cost.classes:
        # every placement trains `episodes` times; terminal classes skip shared cells
        assert cost.episodes[name] in (5 * n_place, 5 * (n_place - 25))
        assert cost.episodes[name] <= cost.steps[name] <= 40 * cost.episodes[name]
    assert cost.total_steps == sum(cost.steps.values())
    d = cost.to_dict()
    assert d["total_steps"] == cost.total_steps and set(d["stored_seconds"]) == set(cost.classes)


def test_a_set_trained_otherwise_is_refused(modules5):
    other = train_modules(size=5, episodes=5, seed=1)
    forged = dataclasses.replace(other, config=modules5.config)
    with pytest.raises(ValueError, match="does not give its stored Q table"):
        module_training_cost(forged)
    assert not np.array_equal(other.tables["prize"], modules5.tables["prize"])
