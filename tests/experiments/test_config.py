"""Sweep configs: grids, field checks, TOML in and out."""

import dataclasses
import tomllib

import pytest

from modarb.arbitration import THESIS_ARBITRATORS
from modarb.experiments import IDENTITY_FIELDS, SweepConfig, parse_grid, to_toml
from modarb.experiments.config import field_docs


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
    assert (c.maps, c.p_prize, c.max_steps, c.size) == (300, 0.2, 1000, 9)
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
        ({"p_prize": 0.6}, "p_prize + p_obstacle must be at most 1"),
        ({"p_prize": 0.0}, "p_prize must be > 0"),
        ({"max_steps": 0}, "max_steps must be an integer >= 1"),
        ({"size": 2}, "size must be an integer >= 3"),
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
    assert set(docs) == {f.name for f in dataclasses.fields(SweepConfig)}
    assert all(len(d) > 20 for d in docs.values())
