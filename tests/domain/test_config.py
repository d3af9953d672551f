"""WorldConfig: every field checked once, with a message naming it."""

import math

import numpy as np
import pytest

from modarb.domain.config import WorldConfig


def test_defaults_are_the_thesis_settings():
    c = WorldConfig()
    assert (c.size, c.p_prize, c.p_obstacle, c.p_chase, c.max_steps) == (9, 0.2, 0.2, 1.0, 1000)
    assert c.rewards.tolist() == [10.0, -10.0, -100.0]
    assert c.rewards.dtype == np.float64


def test_values_are_normalised_to_their_types():
    c = WorldConfig(size=np.int64(5), p_prize=1, p_obstacle=np.float32(0.0), p_chase=0)
    assert type(c.size) is int and type(c.p_prize) is float and type(c.p_chase) is float


def test_config_is_frozen():
    with pytest.raises(AttributeError):
        WorldConfig().size = 5  # type: ignore[misc]


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"size": 2}, "size"),
        ({"size": 5.0}, "size"),
        ({"size": True}, "size"),
        ({"p_prize": -0.01}, "p_prize"),
        ({"p_prize": 1.01}, "p_prize"),
        ({"p_prize": math.nan}, "p_prize"),
        ({"p_obstacle": 2}, "p_obstacle"),
        ({"p_obstacle": "0.1"}, "p_obstacle"),
        ({"p_chase": -1e-9}, "p_chase"),
        ({"p_chase": math.inf}, "p_chase"),
        ({"p_prize": 0.6, "p_obstacle": 0.5}, "p_prize \\+ p_obstacle"),
        ({"max_steps": 0}, "max_steps"),
        ({"max_steps": 10.0}, "max_steps"),
        ({"r_prize": math.inf}, "r_prize"),
        ({"r_obstacle": math.nan}, "r_obstacle"),
        ({"r_predator": None}, "r_predator"),
    ],
)
def test_bad_fields_raise_naming_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        WorldConfig(**kwargs)


def test_bounds_are_inclusive():
    WorldConfig(size=3, p_prize=1.0, p_obstacle=0.0, p_chase=0.0, max_steps=1)
    WorldConfig(p_prize=0.5, p_obstacle=0.5)


def test_random_maps_need_a_prize_probability():
    WorldConfig(p_prize=0.0)  # fine for fixed layouts
    with pytest.raises(ValueError, match="p_prize must be > 0"):
        WorldConfig(p_prize=0.0).require_random_maps()
