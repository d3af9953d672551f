"""A report for any run: the sweep's arbitrator order, paired differences against a chosen
reference, the thesis's title and claims only for a thesis run, plugin labels from
``--plugin`` or as the run recorded them (never importing a plugin not named)."""

import re
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from modarb.analysis.report import TITLE, is_thesis_run, write_report
from modarb.analysis.run import load_run
from modarb.cli import app

from .helpers import synthetic_trials, write_run

PLUGIN = Path(__file__).resolve().parents[1] / "arbitration" / "least_worst.py"
runner = CliRunner()


def _plugin_loaded() -> bool:
    return any(
        getattr(m, "__file__", None) and Path(m.__file__).resolve() == PLUGIN
        for m in list(sys.modules.values())
    )


@pytest.fixture
def forget_plugin():
    yield
    for mod in list(sys.modules.values()):
        f = getattr(mod, "__file__", None)
        if f and Path(f).resolve() == PLUGIN:
            mod.forget()
            break


def _headline_names(md: str) -> list[str]:
    part = md.split("## Headline", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"^\| ([^|]+?) \| \d+ \| \d", part, re.M)


@pytest.mark.slow
def test_a_run_without_combination_is_compared_with_its_first_arbitrator(tmp_path):
    trials = synthetic_trials(arbitrators=("voting", "selection"), maps=10)
    run = write_run(tmp_path / "run", trials)
    md = write_report(run).read_text()
    assert md.startswith("# Arbitrators compared: run\n")
    assert "## Paired differences against Module Voting" in md
    rows = re.findall(r"^\| Module Selection \| (success|cum_reward|steps|collected)", md, re.M)
    assert len(rows) == 4
    assert (run / "figures" / "fig8_success.png").is_file()
    assert not (run / "figures" / "fig5_combination.png").exists()


@pytest.mark.slow
def test_headline_keeps_the_sweep_order_and_the_reference_is_chosen(tmp_path):
    trials = synthetic_trials(arbitrators=("selection", "combination", "voting"), maps=10)
    run = write_run(tmp_path / "run", trials)
    md = write_report(run, reference="voting").read_text()
    assert md.startswith(f"# {TITLE}\n")  # the thesis's three at the settings it quotes
    assert _headline_names(md) == ["Module Selection", "Module Combination", "Module Voting"]
    diffs = md.split("## Paired differences against Module Voting", 1)[1].split("\n## ")[0]
    assert re.findall(r"^\| (Module \w+) \| success", diffs, re.M) == [
        "Module Selection",
        "Module Combination",
    ]
    assert "### (a) combination has the highest cumulative reward" in md
    # The figures' captions name the reference.
    assert "each arbitrator minus Module Voting" in md


@pytest.mark.slow
def test_a_run_of_other_module_classes_is_not_a_thesis_run(tmp_path):
    trials = synthetic_trials(arbitrators=("combination", "selection", "voting"), maps=4)
    run = load_run(write_run(tmp_path / "a", trials))
    assert is_thesis_run(run)
    mods = {**run.manifest["modules"], "classes": ["bold-prize", "obstacle", "predator"]}
    other = load_run(write_run(tmp_path / "b", trials, modules=mods))
    assert not is_thesis_run(other)
    assert "thesis's claims" not in write_report(other.path).read_text()


@pytest.mark.slow
def test_report_cli_reference_and_a_bad_one(tmp_path):
    run = write_run(tmp_path / "run", synthetic_trials(maps=6))
    res = runner.invoke(app, ["report", str(run), "--reference", "selection"])
    assert res.exit_code == 2
    assert res.stderr.strip() == (
        "error: --reference must be one of this run's arbitrators (combination, voting), "
        "got 'selection'"
    )
    assert not (run / "report.md").exists() and not (run / "summary.csv").exists()
    res = runner.invoke(app, ["report", str(run), "--reference", "voting"])
    assert res.exit_code == 0, res.output
    assert "## Paired differences against Module Voting" in (run / "report.md").read_text()
    res = runner.invoke(app, ["plot", str(run), "--reference", "voting"])
    assert res.exit_code == 0, res.output
    assert "## Paired differences against Module Voting" in (run / "report.md").read_text()


@pytest.mark.slow
def test_a_plugin_label_through_report_plugin(tmp_path, forget_plugin):
    trials = synthetic_trials(arbitrators=("least-worst", "voting"), maps=6)
    run = write_run(tmp_path / "run", trials)  # a run that recorded no label
    assert not _plugin_loaded()
    res = runner.invoke(app, ["report", str(run)])
    assert res.exit_code == 0, res.output
    md = (run / "report.md").read_text()
    assert "Least Worst" not in md and _headline_names(md) == ["least-worst", "Module Voting"]
    assert not _plugin_loaded()
    res = runner.invoke(app, ["report", str(run), "--plugin", str(PLUGIN)])
    assert res.exit_code == 0, res.output
    md = (run / "report.md").read_text()
    assert _headline_names(md) == ["Least Worst", "Module Voting"]
    assert "## Paired differences against Least Worst" in md


@pytest.mark.slow
def test_a_recorded_label_is_shown_without_importing_the_plugin(tmp_path):
    trials = synthetic_trials(arbitrators=("least-worst", "voting"), maps=6)
    entries = {
        "least-worst": {
            "tau": 0.0,
            "plugin_files": [str(PLUGIN)],
            "label": "Least Worst",
            "colour": "#00a0a0",
        },
        "voting": {"tau": 0.0},
    }
    run = write_run(tmp_path / "run", trials, arbitrators=entries)
    res = runner.invoke(app, ["plot", str(run)])
    assert res.exit_code == 0, res.output
    assert _headline_names((run / "report.md").read_text()) == ["Least Worst", "Module Voting"]
    assert not _plugin_loaded()
    from modarb.analysis.figures import colour, display_name, shown_as

    with shown_as(load_run(run)):
        assert display_name("least-worst") == "Least Worst"
        assert colour("least-worst", ["least-worst", "voting"]) == "#00a0a0"
    assert display_name("least-worst") == "least-worst"  # only within the block


@pytest.mark.slow
def test_a_sweep_records_its_plugin_s_label_and_colour(tmp_path, modules5, forget_plugin):
    from modarb.arbitration import load_plugins
    from modarb.experiments import SweepConfig, run_sweep

    load_plugins([str(PLUGIN)])
    cfg = SweepConfig(
        arbitrators=("least-worst", "voting"), maps=2, p_obstacle=(0.1,), p_chase=(0.5,),
        plugins=(str(PLUGIN),),
    ).updated(size=5)  # fmt: skip
    out = run_sweep(cfg, modules5, tmp_path / "run")
    entry = load_run(out).manifest["arbitrators"]["least-worst"]
    assert entry["label"] == "Least Worst" and entry["colour"] == "#00a0a0"
    assert load_run(out).recorded_labels() == {"least-worst": ("Least Worst", "#00a0a0")}
