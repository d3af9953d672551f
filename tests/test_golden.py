"""Golden outputs: the generator, the map drawer, the trainer and every arbitrator's engine run
pinned to the values they gave when this file was written (tests/golden.json).

The env and the engine share the rules and the generator, so an accidental change to either
would still pass every equivalence test; these pins catch it. A deliberate change of
behaviour updates golden.json in the same commit and says why.
"""

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from modarb.arbitration import ARBITRATORS
from modarb.domain.config import WorldConfig
from modarb.domain.layout import draw_map, render_text
from modarb.domain.rng import new_rng, next_u64
from modarb.engine import run_trials

GOLDEN = json.loads((Path(__file__).parent / "golden.json").read_text())
COLUMNS = (
    "seed", "p_obstacle", "p_chase", "n_prizes", "n_obstacles", "success", "captured",
    "truncated", "steps", "cum_reward", "collected", "perc_collected", "obstacle_hits",
)  # fmt: skip


def digest(res) -> str:
    h = hashlib.sha256()
    cols = res.columns()
    for k in COLUMNS:
        h.update(k.encode())
        h.update(np.ascontiguousarray(cols[k]).tobytes())
    return h.hexdigest()


@pytest.mark.parametrize("key", sorted(GOLDEN["splitmix"]))
def test_splitmix64_first_outputs(key):
    seed, stream = (int(v) for v in key.split("/"))
    rng = new_rng(seed, stream)
    assert [int(next_u64(rng)) for _ in range(3)] == GOLDEN["splitmix"][key]


@pytest.mark.parametrize("key", sorted(GOLDEN["maps"]))
def test_draw_map_text(key):
    seed, p_obstacle = key.split("/")
    m = draw_map(9, 0.2, float(p_obstacle), int(seed))
    assert render_text(*m.arrays()) == GOLDEN["maps"][key]


def test_trained_modules_checksum(modules9, modules9_w):
    assert modules9.checksum == GOLDEN["modules_checksum"]
    assert modules9_w.checksum == GOLDEN["modules_w_checksum"]


@pytest.mark.parametrize("arbitrator", list(ARBITRATORS))
def test_engine_runs(modules9, modules9_w, arbitrator):
    modules = modules9_w if arbitrator == "w-learning" else modules9
    res = run_trials(
        modules, arbitrator, np.arange(20), world=WorldConfig(p_obstacle=0.3, p_chase=0.8)
    )
    assert digest(res) == GOLDEN["engine"][arbitrator]
