"""Sweep configs: grids, field checks, TOML in and out."""

import dataclasses
import tomllib

import pytest

from modarb.arbitration import THESIS_ARBITRATORS
from modarb.domain import WorldConfig
from modarb.experiments import IDENTITY_FIELDS, SweepConfig, parse_grid, to_toml
from modarb.experiments.config import WORLD_FIELDS, field_docs


def test_thesis_grids_have_eleven_exact_values():
    assert parse_grid("0:0.5:0.05", "p_obstacle") == (
        0.0,
        0.05,
        0.1,
        0.15,
        0.2,
        0.25,
        0.3,
        0.35,
        0.4,
        0.45,
        0.5,
    )
    assert parse_grid("0.5:1.0:0.05", "p_chase") == (
        0.5,
        0.55,
        0.6,
        0.65,
        0.7,
        0.75,
        0.8,
        0.85,
        0.9,
        0.95,
        1.0,
    )


def test_range_includes_stop_despite_float_error():
    # 0.1 * 3 == 0.30000000000000004 in binary floating point.
    assert parse_grid("0:0.3:0.1", "f") == (0.0, 0.1, 0.2, 0.3)
    assert parse_grid("0.7:0.7:0.1", "f") == (0.7,)
    assert len(parse_grid("0:1:0.001", "f")) == 1001


def test_lists_and_single_values():
    assert parse_grid("0.2", "f") == (0.2,)
    assert parse_grid(" 0.1, 0.25 ,1 ", "f") == (0.1, 0.25, 1.0)


@pytest.mark.parametrize(
    ("text", "reason"),
    [
        ("", "empty"),
        ("0:1.5:0.5", "outside [0, 1]"),
        ("-0.1,0.2", "outside [0, 1]"),
        ("0:0.5:0", "STEP must be > 0"),
        ("0:0.5:-0.1", "STEP must be > 0"),
        ("0.6:0.5:0.05", "START 0.6 > STOP 0.5"),
        ("0:0.5:0.2", "not START plus a whole number"),
        ("0:0.5", "exactly three parts"),
        ("0:a:0.1", "STOP 'a' is not a number"),
        ("0.2,x", "value 'x' is not a number"),
        ("0.3,0.2", "strictly increasing"),
        ("0.2,0.2", "strictly increasing"),
        ("0:1:1e-6", "more than 10000"),
        ("0:nan:0.1", "not finite"),
    ],
)
def test_malformed_grids_name_the_field_and_the_problem(text, reason):
    with pytest.raises(ValueError, match=r"^--p-obstacle: ") as info:
        parse_grid(text, "--p-obstacle")
    assert reason in str(info.value)
    assert "\n" not in str(info.value)


def test_defaults_are_the_thesis_protocol():
    c = SweepConfig()
    assert c.arbitrators == tuple(THESIS_ARBITRATORS)
    assert (c.maps, c.world.p_prize, c.world.max_steps, c.world.size) == (300, 0.2, 1000, 9)
    assert c.rule_set == "standard" and c.world.rewards.tolist() == [10.0, -10.0, -100.0]
    assert c.n_settings == 121 and c.n_trials == 3 * 121 * 300
    assert c.settings_per_chunk == 11  # 33 chunks


def test_text_and_sequences_are_normalised():
    c = SweepConfig(arbitrators="voting, combination", p_obstacle=[0, 0.25], p_chase=1.0)
    assert c.arbitrators == ("voting", "combination")
    assert c.p_obstacle == (0.0, 0.25) and c.p_chase == (1.0,)
    assert dataclasses.replace(c, p_chase="0.5:1:0.25").p_chase == (0.5, 0.75, 1.0)


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"arbitrators": "combination,bogus"}, "arbitrator must be one of combination, selection"),
        ({"arbitrators": "voting,voting"}, "repeat"),
        ({"arbitrators": ()}, "at least one"),
        ({"maps": 0}, "maps must be an integer >= 1"),
        ({"maps": 2.5}, "maps must be an integer"),
        ({"p_obstacle": (0.2, 1.2)}, "p_obstacle: value 1.2 is outside"),
        ({"world": {"p_prize": 0.6}}, "p_prize + p_obstacle must be at most 1"),
        ({"world": {"p_prize": 0.0}}, "p_prize must be > 0"),
        ({"world": {"max_steps": 0}}, "max_steps must be an integer >= 1"),
        ({"world": {"size": 2}}, "size must be an integer >= 3"),
        ({"world": {"rules": "bogus"}}, "rules must be one of standard, original"),
        ({"world": {"rules": {"capture": "cell"}}}, "rules must be one of standard, original"),
        ({"world": {"p_chase": 0.5}}, "unknown field(s) world.p_chase; allowed in world: size"),
        ({"world": 9}, "world must be a WorldConfig or a table of its fields"),
        ({"seed": -1}, "seed must be an integer >= 0"),
        ({"seed": 2**63}, "seed must be an integer in [0, 2**63)"),
        ({"workers": 0}, "workers must be an integer >= 1"),
        ({"backend": "slurm"}, "backend must be one of local, ray"),
        ({"address": "auto"}, "address is only used with backend 'ray'"),
        ({"chunk_trials": 0}, "chunk_trials must be an integer >= 1"),
    ],
)
def test_bad_fields_are_refused_by_name(fields, message):
    with pytest.raises(ValueError) as info:
        SweepConfig(**fields)
    assert message in str(info.value)


def test_toml_round_trip(tmp_path):
    c = SweepConfig(
        arbitrators="selection",
        maps=7,
        p_obstacle="0:0.1:0.05",
        p_chase="0.9",
        seed=123,
        workers=2,
        backend="ray",
        address="ray://head:10001",
    )
    path = tmp_path / "c.toml"
    path.write_text(to_toml(c))
    assert tomllib.loads(path.read_text())["p_obstacle"] == [0.0, 0.05, 0.1]
    assert SweepConfig.from_toml(path) == c
    assert SweepConfig.from_toml(path).to_dict() == c.to_dict()


def test_toml_may_write_grids_as_text_and_omit_fields(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text('maps = 10\np_obstacle = "0:0.5:0.25"\narbitrators = ["voting"]\n')
    c = SweepConfig.from_toml(path)
    assert (c.maps, c.p_obstacle, c.arbitrators) == (10, (0.0, 0.25, 0.5), ("voting",))
    assert c.p_chase == SweepConfig().p_chase


def test_toml_errors_name_the_file_and_field(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text("mapz = 10\n")
    with pytest.raises(ValueError, match=r"unknown field.*mapz.*allowed: arbitrators"):
        SweepConfig.from_toml(path)
    path.write_text("maps = 0\n")
    with pytest.raises(ValueError, match=r"c\.toml.*maps must be an integer >= 1"):
        SweepConfig.from_toml(path)
    path.write_text("maps = [\n")
    with pytest.raises(ValueError, match="not valid TOML"):
        SweepConfig.from_toml(path)
    with pytest.raises(ValueError, match="cannot read"):
        SweepConfig.from_toml(tmp_path / "missing.toml")


def test_identity_leaves_out_where_it_runs():
    a = SweepConfig(maps=3)
    b = SweepConfig(maps=3, workers=4, backend="ray", address="auto")
    assert a.identity() == b.identity()
    assert set(a.identity()) == set(IDENTITY_FIELDS)
    assert SweepConfig(maps=4).identity() != a.identity()


def test_every_field_has_a_docstring_for_the_cli():
    docs = field_docs()
    assert set(docs) == {f.name for f in dataclasses.fields(SweepConfig)} | set(WORLD_FIELDS)
    assert all(len(d) > 20 for d in docs.values())


def test_field_docs_show_cross_references_as_plain_names():
    docs = field_docs()
    assert "1 .. MAX_STEPS (1,000,000)" in docs["max_steps"]
    assert "3 .. MAX_SIZE (100)" in docs["size"]
    assert not any(":data:" in d or "`" in d for d in docs.values())


# --- the world as one value, and the earlier flat form ---------------------------------------

FLAT = """\
arbitrators = ["selection", "voting"]
maps = 5
p_obstacle = "0:0.2:0.1"
p_chase = [0.5, 1.0]
p_prize = 0.25
max_steps = 300
size = 7
seed = 3
chunk_trials = 20
rules = "original"
"""
NESTED = """\
arbitrators = ["selection", "voting"]
maps = 5
p_obstacle = "0:0.2:0.1"
p_chase = [0.5, 1.0]
seed = 3
chunk_trials = 20

[world]
size = 7
p_prize = 0.25
max_steps = 300
rules = "original"
"""


def test_an_old_flat_toml_loads_to_the_same_config_as_the_world_table(tmp_path):
    (tmp_path / "flat.toml").write_text(FLAT)
    (tmp_path / "nested.toml").write_text(NESTED)
    flat = SweepConfig.from_toml(tmp_path / "flat.toml")
    nested = SweepConfig.from_toml(tmp_path / "nested.toml")
    assert flat == nested
    assert flat.world == WorldConfig(
        size=7, p_prize=0.25, max_steps=300, rules="original", p_obstacle=0.2, p_chase=1.0
    )
    assert flat.rule_set == "original"
    # What a run of the earlier code stored as its identity (the flat fields).
    assert flat.identity() == {
        "rules": "original",
        "arbitrators": ["selection", "voting"],
        "maps": 5,
        "p_obstacle": [0.0, 0.1, 0.2],
        "p_chase": [0.5, 1.0],
        "p_prize": 0.25,
        "max_steps": 300,
        "size": 7,
        "seed": 3,
        "chunk_trials": 20,
    }


def test_a_config_with_a_world_round_trips_through_toml_and_dict(tmp_path):
    c = SweepConfig(
        maps=3,
        p_obstacle="0,0.1",
        world=WorldConfig(size=5, p_prize=0.3, max_steps=40, r_predator=-50.0),
    )
    path = tmp_path / "c.toml"
    path.write_text(to_toml(c))
    assert tomllib.loads(path.read_text())["world"]["size"] == 5
    assert SweepConfig.from_toml(path) == c
    assert SweepConfig.from_dict(c.to_dict()) == c
    assert SweepConfig.from_dict(c.flat()) == c
    # A reward that is not the thesis's is part of what a resumed run must share.
    assert c.identity()["r_predator"] == -50.0 and "r_prize" not in c.identity()


def test_the_world_takes_the_grids_largest_values_whatever_it_was_given():
    c = SweepConfig(p_obstacle="0,0.3", p_chase="0.5,0.8", world=WorldConfig(p_obstacle=0.0))
    assert (c.world.p_obstacle, c.world.p_chase) == (0.3, 0.8)
    assert c == SweepConfig(p_obstacle="0,0.3", p_chase="0.5,0.8")
    wider = dataclasses.replace(c, p_obstacle="0:0.5:0.25")
    assert wider.world.p_obstacle == 0.5


def test_updated_takes_world_fields_by_their_flat_names():
    c = SweepConfig(maps=3).updated(size=7, max_steps=50, maps=4, rules="original")
    assert (c.world.size, c.world.max_steps, c.maps, c.rule_set) == (7, 50, 4, "original")
    with pytest.raises(ValueError, match=r"^size must be an integer >= 3"):
        c.updated(size=1)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("size = 2\n", r"c\.toml'?: size must be an integer >= 3 and <= 100, got 2$"),
        ("[world]\np_prize = 1.5\n", r"c\.toml'?: p_prize must be a number in \[0, 1\], got 1\.5$"),
        ("[world]\nmax_steps = 'x'\n", r"max_steps must be an integer >= 1 and <= 1,000,000"),
        ("[world]\nr_prize = inf\n", r"r_prize must be a finite number, got inf$"),
        ("[world]\nsise = 7\n", r"unknown field\(s\) world\.sise; allowed in world: size, p_prize"),
        ("size = 7\n[world]\nsize = 7\n", r"size is given twice, at the top level and in world"),
    ],
)
def test_bad_world_fields_give_one_line_naming_the_field(tmp_path, text, message):
    path = tmp_path / "c.toml"
    path.write_text(text)
    with pytest.raises(ValueError, match=message) as info:
        SweepConfig.from_toml(path)
    assert "\n" not in str(info.value)
