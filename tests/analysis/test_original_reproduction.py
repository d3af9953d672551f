"""The thesis as it was run: the original tables, played by the engine under the original
rules, give the published Module Combination success at the thesis's headline settings."""

import numpy as np
import pytest

from modarb.analysis.published import published_table
from modarb.analysis.stats import wilson_interval
from modarb.engine import run_trials
from modarb.modules.original import import_original

# (p_obstacle, chase probability): the thesis's (0, 0.5), (0, 1.0), (0.5, 1.0), and (0.5, 0.5).
HEADLINE = [(0.0, 0.0), (0.0, 0.5), (0.5, 0.5), (0.5, 0.0)]


@pytest.fixture(scope="module")
def published():
    t = published_table("combination").to_pylist()
    return {(r["p_obstacle"], r["p_chase"]): r for r in t}


@pytest.mark.parametrize(("p_obstacle", "chase"), HEADLINE)
def test_combination_success_lies_in_the_published_interval(published, p_obstacle, chase):
    modules = import_original()
    res = run_trials(modules, "combination", np.arange(1000), p_obstacle, chase, rules="original")
    row = published[(p_obstacle, chase)]
    lo, hi = wilson_interval(row["successes"], row["n_maps"])
    assert lo <= res.success.mean() <= hi, (res.success.mean(), row["success_rate"], lo, hi)


def test_the_standard_rules_do_not(published):
    """Under the text's rules, on the text's axis, the same tables miss the headline."""
    modules = import_original()
    res = run_trials(modules, "combination", np.arange(1000), 0.0, 0.5, rules="standard")
    row = published[(0.0, 0.0)]  # the thesis's (0, 0.5)
    lo, _ = wilson_interval(row["successes"], row["n_maps"])
    assert res.success.mean() < lo
