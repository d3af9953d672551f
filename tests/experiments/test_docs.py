"""docs/sweeps.md and the docstrings of modarb.experiments stay true."""

import doctest
import re
from pathlib import Path

import pytest

import modarb.experiments.config
import modarb.experiments.seeds
from modarb.experiments import TRIAL_SCHEMA, SweepConfig

DOC = Path(__file__).parents[2] / "docs" / "sweeps.md"


def test_column_table_matches_the_schema():
    rows = re.findall(r"^\| (`[^|]+`) \| (\w+) \|", DOC.read_text(), flags=re.M)
    documented = {}
    for names, kind in rows:
        for name in re.findall(r"`(\w+)`", names):
            documented[name] = kind
    assert list(documented) == TRIAL_SCHEMA.names
    actual = {
        f.name: "string" if str(f.type) == "string" else str(f.type).replace("double", "float64")
        for f in TRIAL_SCHEMA
    }
    assert documented == actual


def test_documented_defaults_are_the_config_defaults():
    text = DOC.read_text()
    c = SweepConfig().flat()
    rows = re.findall(r"^\| `(--[\w-]+)` \| `?([^|`]+?)`?(?: \(\d+ values\))? \|", text, flags=re.M)
    assert len(rows) == 8
    for flag, value in rows:
        field = flag[2:].replace("-", "_")
        expected = c[field]
        if isinstance(expected, list) and field.startswith("p_"):
            assert tuple(expected) == modarb.experiments.parse_grid(value, field), flag
        elif isinstance(expected, list):
            assert ",".join(expected) == value, flag
        else:
            assert type(expected)(value) == expected, flag


@pytest.mark.parametrize("module", [modarb.experiments.config, modarb.experiments.seeds])
def test_doctests(module):
    result = doctest.testmod(module)
    assert result.attempted > 0 and result.failed == 0
