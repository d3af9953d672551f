"""Fixtures of the analysis tests (tables from :mod:`.helpers`)."""

import pyarrow as pa
import pytest

from .helpers import synthetic_trials


@pytest.fixture(scope="session")
def small_trials() -> pa.Table:
    """2 arbitrators on a 2 x 2 grid, 20 maps per setting."""
    return synthetic_trials()


@pytest.fixture(scope="session")
def thesis_corners() -> pa.Table:
    """The three thesis arbitrators on the grid's corners (the settings the thesis quotes)."""
    return synthetic_trials(
        arbitrators=("combination", "selection", "voting"),
        maps=30,
        skill={"combination": 0.05, "selection": -0.1},
    )
