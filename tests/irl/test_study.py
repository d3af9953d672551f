"""modarb irl-study on a tiny budget; the --fit-gamma recovery of planted discounts."""

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from modarb.cli import app

runner = CliRunner()


@pytest.mark.slow
def test_irl_study_writes_its_tables(tmp_path):
    out = tmp_path / "s"
    res = runner.invoke(app, ["irl-study", "--episodes", "10,30", "--repeats", "2", "--size", "5",
                              "--max-steps", "60", "--misspecified-episodes", "20",
                              "--out", str(out)])  # fmt: skip
    assert res.exit_code == 0, res.output
    data = json.loads((out / "irl-study.json").read_text())
    summary = data["summary"]
    assert {(r["episodes"], r["parameter"]) for r in summary} == {
        (n, f"w[{c}]") for n in (10, 30) for c in ("prize", "obstacle", "predator")
    }
    assert all(r["repeats"] == 2 and 0 <= r["coverage_profile"] <= 1 for r in summary)
    # More episodes, smaller intervals.
    width = {(r["episodes"], r["parameter"]): r["profile_width"] for r in summary}
    assert all(width[(30, p)] < width[(10, p)] for _, p in width)
    assert {r["generator"] for r in data["misspecified"]} == {"selection", "voting"}
    assert len(data["identifiability"]) == 6
    md = (out / "irl-study.md").read_text()
    assert "| 30 |" in md and "Identifiability" in md and (out / "irl-study.png").is_file()


def test_irl_study_refuses_bad_options(tmp_path):
    for extra, message in ((["--episodes", "10,x"], "--episodes must be a comma list"),
                           (["--repeats", "0"], "--repeats"),
                           (["--tau", "0"], "--tau: tau must be a finite number > 0")):  # fmt: skip
        res = runner.invoke(app, ["irl-study", *extra, "--out", str(tmp_path / "s")])
        assert res.exit_code == 2, res.output
        assert message in res.output, res.output
    assert not (tmp_path / "s").exists()


@pytest.mark.slow
def test_fit_gamma_recovers_planted_discounts(modules5):
    """Demonstrations from the exact tables at planted discounts: the prize's and the
    predator's weights and discounts come back within their 99 % Wald intervals (fixed
    seeds). The obstacle's weight and discount trade off against each other (its Q values
    barely change with the discount: docs/irl.md), so they are not checked here."""
    from modarb.irl.fit import FitConfig
    from modarb.irl.module_mdp import GammaTables
    from modarb.irl.run import fit_demos, setup
    from modarb.studies.irl_study import (
        PLANTED,
        PLANTED_GAMMA,
        IrlStudyConfig,
        _demos,
        demonstrator,
    )

    config = IrlStudyConfig(size=5, max_steps=100, fit_gamma=True)
    source = demonstrator(modules5, config)
    d = _demos(source, "combination", np.arange(300), config, class_weights=dict(PLANTED), tau=1.0)
    truth = {**{f"w[{c}]": v for c, v in PLANTED}, **{f"gamma[{c}]": g for c, g in PLANTED_GAMMA}}
    res, _ = fit_demos(setup(d, modules5), "q", True,
                       FitConfig(bootstrap=0, folds=0, profile=False, level=0.99),
                       tables=GammaTables(modules5), truth=truth)  # fmt: skip
    assert res.optimum.converged, res.optimum.message
    for p in res.parameters:
        if p.name in ("w[prize]", "w[predator]", "gamma[prize]", "gamma[predator]"):
            assert p.covered("wald"), (p.name, p.estimate, p.wald)
