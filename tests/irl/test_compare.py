"""modarb irl --compare ranks the arbitrator that generated a file first."""

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from modarb.cli import app
from modarb.irl.compare import SelectionModel, tie_probs

from .conftest import PLANTED, record

runner = CliRunner()


def test_tie_probabilities_follow_the_tie_rules():
    q = np.array([[1.0, 3.0, 3.0, 3.0], [0.0, 0.0, 0.0, 0.0], [2.0, 1.0, 0.0, 0.0]])
    assert np.allclose(
        tie_probs(q, "uniform"), [[0, 1 / 3, 1 / 3, 1 / 3], [0.25] * 4, [1, 0, 0, 0]]
    )
    # argmax_coin: the last tied 1/2, the one before 1/4, the first two 2**-(k-1) each.
    assert np.allclose(
        tie_probs(q, "coin"), [[0, 0.25, 0.25, 0.5], [0.125, 0.125, 0.25, 0.5], [1, 0, 0, 0]]
    )


def test_selection_model_limits():
    S = np.array([[0.5], [0.5], [0.0], [0.0]])
    assert np.allclose(SelectionModel(S).probs(0.0)[:, 0], 0.25)
    assert np.allclose(SelectionModel(S).probs(60.0)[:, 0], S[:, 0])


@pytest.mark.parametrize(
    ("arbitrator", "weights", "tau"),
    [
        ("combination", PLANTED, 1.0),
        pytest.param("selection", None, 0.0, marks=pytest.mark.slow),
        pytest.param("voting", None, 0.0, marks=pytest.mark.slow),
    ],
)
def test_compare_ranks_the_generating_arbitrator_first(
    arbitrator, weights, tau, modules5, modules5_file, tmp_path
):
    path = record(
        tmp_path / "d.parquet",
        modules5,
        60,
        arbitrator=arbitrator,
        class_weights=weights,
        tau=tau,
        first_seed=1000,
    )
    out = tmp_path / "r"
    res = runner.invoke(
        app, ["irl", str(path), "--modules", str(modules5_file), "--compare", "--out", str(out)]
    )
    assert res.exit_code == 0, res.output
    ranking = json.loads((out / "compare.json").read_text())["ranking"]
    families = [r["name"] for r in ranking if not r["reference"]]
    assert families[0] == arbitrator, ranking
    names = [r["name"] for r in ranking]
    assert names[-1] == "uniform" and "behavioural cloning" in names
    best = ranking[0]
    assert best["heldout"] > np.log(0.25) + 0.5
    assert "| 1 | " + arbitrator in (out / "compare.md").read_text()
