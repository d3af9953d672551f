"""Demonstrations for the fit's tests: an arbitrator with planted class weights, recorded at
engine speed (:func:`modarb.engine.demos.record_demos_table`)."""

import numpy as np
import pytest

from modarb.demos.format import write_table
from modarb.domain.config import WorldConfig
from modarb.engine.demos import record_demos_table


def record(
    path,
    modules,
    episodes,
    arbitrator="combination",
    class_weights=None,
    tau=None,
    rules="standard",
    p_chase=0.5,
    first_seed=0,
    max_steps=100,
):
    """Record ``episodes`` trials (seeds ``first_seed ...``) on a world of the modules' size."""
    world = WorldConfig(size=modules.size, p_chase=p_chase, max_steps=max_steps)
    table = record_demos_table(
        modules,
        arbitrator,
        np.arange(first_seed, first_seed + episodes),
        world=world,
        tau=tau,
        class_weights=class_weights,
        rules=rules,
    )
    write_table(path, table)
    return path


PLANTED = {"prize": 1.0, "obstacle": 2.0, "predator": 0.5}


@pytest.fixture(scope="session")
def planted_demos(tmp_path_factory, modules5):
    """80 episodes of combination at tau 1 with the planted weights, size 5."""
    return record(
        tmp_path_factory.mktemp("irl") / "d.parquet", modules5, 80, class_weights=PLANTED, tau=1.0
    )


@pytest.fixture(scope="session")
def modules5_file(tmp_path_factory, modules5):
    return modules5.save(tmp_path_factory.mktemp("irlm") / "m.npz")
