"""The world as one value: replacing fields, its JSON form, and drawing its maps."""

import numpy as np
import pytest

from modarb.domain.config import WORLD_CONFIG_FIELDS, WorldConfig
from modarb.domain.layout import draw_map, world_map
from modarb.domain.rules import WorldRules


def test_with_fields_replaces_and_checks_single_fields():
    w = WorldConfig(size=5, rules="original")
    assert w.with_fields() is w
    assert w.with_fields(p_chase=0.3) == WorldConfig(size=5, p_chase=0.3, rules="original")
    with pytest.raises(ValueError, match="unknown world field\\(s\\) chase; a world has size"):
        w.with_fields(chase=0.3)
    with pytest.raises(ValueError, match="max_steps must be an integer"):
        w.with_fields(max_steps=1.5)


@pytest.mark.parametrize(
    "world",
    [
        WorldConfig(),
        WorldConfig(size=5, p_prize=0.4, r_predator=-50.0, rules="original"),
        WorldConfig(rules=WorldRules(capture="cell")),
    ],
)
def test_to_dict_reads_back_as_the_same_world(world):
    d = world.to_dict()
    assert tuple(d) == WORLD_CONFIG_FIELDS
    assert WorldConfig.from_dict(d) == world
    assert WorldConfig.from_dict({"size": 5}) == WorldConfig(size=5)


def test_from_dict_names_the_field_of_a_bad_world():
    with pytest.raises(ValueError, match="train.world: unknown world field\\(s\\) sizes"):
        WorldConfig.from_dict({"sizes": 5}, "train.world")
    with pytest.raises(ValueError, match="world must be a WorldConfig or a table of its fields"):
        WorldConfig.from_dict([5])


@pytest.mark.parametrize("rules", ["standard", "original"])
def test_world_map_is_draw_map_of_the_world_fields(rules):
    w = WorldConfig(size=6, p_prize=0.3, p_obstacle=0.25, rules=rules)
    for seed in (0, 9):
        a = world_map(w, seed)
        b = draw_map(6, 0.3, 0.25, seed, rules)
        for x, y in zip(a.arrays(), b.arrays(), strict=True):
            np.testing.assert_array_equal(x, y)
    other = world_map(w, 9, p_obstacle=0.5)
    np.testing.assert_array_equal(other.obstacle, draw_map(6, 0.3, 0.5, 9, rules).obstacle)
    if rules == "standard":
        with pytest.raises(ValueError, match="p_prize \\+ p_obstacle"):
            world_map(w, 9, p_obstacle=0.8)
