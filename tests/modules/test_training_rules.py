"""Training under a world's rule set (``TrainConfig.rules``), and files that record it."""

import json

import numpy as np
import pytest

from modarb.domain.config import WorldConfig
from modarb.domain.rules import LEFT_ACTION, RIGHT, WorldRules
from modarb.modules import ModulesFileError, TrainConfig, load_modules, train_modules
from modarb.modules.classes import THESIS_CLASSES
from modarb.modules.relstate import state_index
from modarb.modules.spec import read_spec, spec_toml
from modarb.modules.training import train_class

PREDATOR = next(c for c in THESIS_CLASSES if c.name == "predator")
OBSTACLE = next(c for c in THESIS_CLASSES if c.name == "obstacle")


def test_the_predator_class_learns_the_world_capture_rule():
    """The predator one cell to the right chases Left: the agent's Right swaps the two. A
    capture under 'swap' (Q = the class's reward, -100, the episode ends there), the two
    passing each other under 'cell' (the original rules)."""
    s = state_index(0, 1, 5)
    swap = train_class(PREDATOR, TrainConfig(size=5, episodes=10))
    cell = train_class(PREDATOR, TrainConfig(size=5, episodes=10, rules="original"))
    assert swap[s, RIGHT] == pytest.approx(-100.0, abs=1e-6)
    assert cell[s, RIGHT] > -10.0
    assert cell[s, RIGHT] > cell[s, LEFT_ACTION]  # passing it beats fleeing into its path
    custom = train_class(PREDATOR, TrainConfig(size=5, episodes=10, rules={"capture": "cell"}))
    np.testing.assert_array_equal(custom, cell)


def test_a_world_trains_with_its_size_and_rules():
    world = WorldConfig(size=5, rules="original")
    config = TrainConfig.for_world(world, episodes=10)
    assert (config.size, config.rules) == (5, world.rules)
    np.testing.assert_array_equal(
        train_class(PREDATOR, config),
        train_class(PREDATOR, TrainConfig(size=5, episodes=10, rules="original")),
    )
    # A class whose contact is entering the cell trains alike under both capture rules.
    np.testing.assert_array_equal(
        train_class(OBSTACLE, config), train_class(OBSTACLE, TrainConfig(size=5, episodes=10))
    )
    with pytest.raises(ValueError, match="world must be a WorldConfig"):
        TrainConfig.for_world({"size": 5})
    with pytest.raises(ValueError, match="rules must be one of standard, original"):
        TrainConfig(rules="thesis")


def _meta(path):
    with np.load(path) as z:
        return json.loads(z["meta"].tobytes())


def test_a_file_records_other_rules_and_old_files_load_with_the_standard_ones(tmp_path):
    standard = train_modules(size=3, episodes=1)
    meta = _meta(standard.save(tmp_path / "s.npz"))
    assert "rules" not in meta["train"]  # as written before the field existed
    back = load_modules(tmp_path / "s.npz")
    assert back.config.rules == WorldRules() and back.checksum == standard.checksum
    for rules, recorded in (("original", "original"), ({"capture": "cell"}, None)):
        ms = train_modules(size=3, episodes=1, rules=rules)
        meta = _meta(ms.save(tmp_path / "o.npz"))
        back = load_modules(tmp_path / "o.npz")
        assert back.config == ms.config and back.checksum == ms.checksum
        assert meta["train"]["rules"] == (recorded or ms.config.rules.to_dict())
        assert back.checksum != standard.checksum


@pytest.mark.parametrize(
    ("value", "message"),
    [(5, r"train\.rules of the wrong type"), ("thesis", "rules must be one of")],
)
def test_a_bad_recorded_rule_set_is_refused_in_one_line(tmp_path, value, message):
    """Refused by type, or (its checksum recomputed, so that the value itself is read) by
    the rule sets' own check."""
    from modarb.modules.artifact import _checksum

    ms = train_modules(size=3, episodes=1)
    path = ms.save(tmp_path / "m.npz")
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(arrays["meta"].tobytes())
    meta["train"]["rules"] = value
    meta["checksum"] = _checksum(meta, ms.tables, ms.names, {})
    arrays["meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    np.savez(path, **arrays)
    with pytest.raises(ModulesFileError, match=message) as err:
        load_modules(path)
    assert "\n" not in str(err.value)


@pytest.mark.parametrize("rules", ["original", {"capture": "cell"}])
def test_a_spec_file_names_the_rules(tmp_path, rules):
    config = TrainConfig(size=5, rules=rules)
    path = tmp_path / "c.toml"
    path.write_text(spec_toml(THESIS_CLASSES, config))
    assert "rules = " in path.read_text()
    assert read_spec(path).config == config
