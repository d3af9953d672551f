"""Fixtures of the sweep tests: a modules file on disk and tiny sweep configs."""

import pytest

from modarb.domain import WorldConfig
from modarb.experiments import SweepConfig


@pytest.fixture(scope="session")
def modules_file(modules9, tmp_path_factory):
    """The default-trained thesis modules saved to a file."""
    return modules9.save(tmp_path_factory.mktemp("modules") / "modules.npz")


@pytest.fixture
def tiny():
    """3 arbitrators x 3 x 2 settings x 4 maps, 2 settings per chunk: 9 chunks, 72 trials."""
    return SweepConfig(
        maps=4,
        p_obstacle="0:0.4:0.2",
        p_chase="0.5,1.0",
        world=WorldConfig(max_steps=60),
        chunk_trials=8,
        seed=7,
    )
