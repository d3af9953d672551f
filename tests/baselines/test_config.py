"""A baseline's config embeds its training world; the earlier flat form still loads."""

import pytest

from modarb.baselines.deep import TRAIN_WORLD, BaselineConfig
from modarb.domain.config import WorldConfig


def test_the_default_training_world_is_the_thesis_world_capped_at_200_steps():
    cfg = BaselineConfig()
    assert (cfg.world.size, cfg.world.p_prize, cfg.world.max_steps) == (9, 0.2, 200)
    assert cfg.world.max_steps == TRAIN_WORLD.max_steps
    assert cfg.world.p_obstacle == max(cfg.train_p_obstacle)


def test_to_dict_round_trips_and_the_flat_form_loads_to_the_same_config():
    cfg = BaselineConfig(algo="dqn", timesteps=500, world={"size": 7, "max_steps": 60})
    d = cfg.to_dict()
    assert d["world"] == {"size": 7, "p_prize": 0.2, "max_steps": 60}
    assert BaselineConfig.from_dict(d) == cfg
    flat = {k: v for k, v in d.items() if k != "world"}
    flat.update(size=7, p_prize=0.2, train_max_steps=60)
    assert BaselineConfig.from_dict(flat) == cfg


@pytest.mark.parametrize(
    ("world", "match"),
    [
        ({"size": 2}, "size"),
        ({"rules": "original"}, "world.rules"),
        (WorldConfig(rules="original"), "standard rules"),
        ("big", "world must be"),
    ],
)
def test_bad_training_worlds_name_the_field(world, match):
    with pytest.raises(ValueError, match=match):
        BaselineConfig(world=world)


def test_a_field_given_flat_and_in_world_is_refused():
    with pytest.raises(ValueError, match="max_steps"):
        BaselineConfig.from_dict({"train_max_steps": 50, "world": {"max_steps": 60}})
