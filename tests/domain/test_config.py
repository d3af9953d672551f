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


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"size": 101}, "size must be an integer >= 3 and <= 100, got 101"),
        ({"size": 10_000}, "size must be an integer >= 3 and <= 100"),
        ({"max_steps": 2**70}, "max_steps must be an integer >= 1 and <= 1,000,000"),
        ({"max_steps": 1_000_001}, "max_steps must be an integer >= 1 and <= 1,000,000"),
    ],
)
def test_sizes_and_step_limits_beyond_the_stated_maximum_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        WorldConfig(**kwargs)


def test_the_stated_maxima_themselves_are_allowed():
    from modarb.domain.config import MAX_SIZE, MAX_STEPS

    c = WorldConfig(size=MAX_SIZE, max_steps=MAX_STEPS)
    assert (c.size, c.max_steps) == (100, 1_000_000)


@pytest.mark.parametrize(("size", "p_prize"), [(3, 1e-12), (3, 1e-300), (3, 5e-324), (9, 1e-9)])
def test_a_p_prize_that_would_redraw_maps_for_ever_is_refused_naming_it_and_the_size(size, p_prize):
    world = WorldConfig(size=size, p_prize=p_prize, p_obstacle=0.0)
    with pytest.raises(ValueError, match=f"p_prize .* too small for size {size}") as err:
        world.require_random_maps()
    assert "\n" not in str(err.value) and "draws on average" in str(err.value)


def test_the_smallest_p_prize_the_message_suggests_is_accepted():
    import re

    with pytest.raises(ValueError) as err:
        WorldConfig(size=3, p_prize=1e-12).require_random_maps()
    lowest = float(re.search(r"use p_prize >= ([0-9.e+-]+)", str(err.value)).group(1))
    WorldConfig(size=3, p_prize=lowest).require_random_maps()
    with pytest.raises(ValueError, match="too small"):
        WorldConfig(size=3, p_prize=lowest / 2).require_random_maps()
    WorldConfig(size=3, p_prize=1.0, p_obstacle=0.0).require_random_maps()  # never redraws


def test_the_env_refuses_a_hanging_p_prize_at_reset_instead_of_redrawing_for_ever():
    # In a child with a deadline: before the bound, this reset never returned.
    import subprocess
    import sys

    code = (
        "import gymnasium as gym, modarb\n"
        "env = gym.make('modarb/PredatorPrize-v0', size=3, p_prize=1e-12, p_obstacle=0)\n"
        "try:\n"
        "    env.reset(seed=0)\n"
        "except ValueError as exc:\n"
        "    print(exc)\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "p_prize 1e-12 is too small for size 3" in done.stdout
