"""Files nested deeply enough to exhaust the parser's recursion (a config, a run's manifest,
a stamp, a model's sidecar) are refused in one line, never a RecursionError traceback."""

import pytest
from typer.testing import CliRunner

from modarb.cli import app

runner = CliRunner()
DEEP_JSON = "[" * 100_000 + "]" * 100_000
DEEP_TOML = "maps = " + "[" * 100_000 + "]" * 100_000 + "\n"


def test_a_deeply_nested_config_file_is_one_line(tmp_path):
    conf = tmp_path / "deep.toml"
    conf.write_text(DEEP_TOML)
    result = runner.invoke(
        app, ["sweep", "--modules", "m.npz", "--out", str(tmp_path / "r"), "--config", str(conf)]
    )
    assert result.exit_code == 2
    assert result.stderr.strip() == (
        f"error: config file {str(conf)!r}: nested too deeply to be a sweep config"
    )


def test_a_deeply_nested_manifest_is_one_line_for_report_and_resume(tmp_path):
    from modarb.modules import train_modules

    run = tmp_path / "run"
    run.mkdir()
    (run / "manifest.json").write_text(DEEP_JSON)
    message = f"error: {str(run / 'manifest.json')!r} is not a readable manifest (nested too deeply)"
    result = runner.invoke(app, ["report", str(run)])
    assert result.exit_code == 2 and result.stderr.strip() == message
    modules = train_modules(size=5, episodes=1).save(tmp_path / "m.npz")
    args = ["sweep", "--modules", str(modules), "--out", str(run), "--size", "5", "--maps", "1"]
    result = runner.invoke(app, [*args, "--p-obstacle", "0", "--p-chase", "1"])
    assert result.exit_code == 2 and result.stderr.strip().splitlines()[-1] == message


def test_deeply_nested_stamps_are_computed_again(tmp_path):
    from modarb.studies.analyse_run import ANALYSIS_STAMP, last_analysis
    from modarb.studies.overview_records import OVERVIEW_STAMP, reused_overview

    (tmp_path / ANALYSIS_STAMP).write_text(DEEP_JSON)
    assert last_analysis(tmp_path) is None
    (tmp_path / OVERVIEW_STAMP).write_text(DEEP_JSON)
    assert reused_overview(tmp_path, "any", print) is None


def test_a_deeply_nested_model_sidecar_is_refused_in_one_line(tmp_path):
    from modarb.baselines.trust import check_trusted, sidecar_path

    model = tmp_path / "model.zip"
    model.write_bytes(b"PK")
    sidecar_path(model).write_text(DEEP_JSON)
    with pytest.raises(ValueError, match=r"its sidecar .* is unreadable; SB3 model files"):
        check_trusted(model)
