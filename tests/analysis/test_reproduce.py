"""``modarb reproduce`` and ``modarb plot`` end to end, on a tiny budget (2 x 2 grid, 3 maps)."""

import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from modarb.analysis.reproduce import reproduce
from modarb.cli import app
from modarb.modules import load_modules, train_modules

runner = CliRunner()
TINY = ["--maps", "3", "--p-obstacle", "0,0.5", "--p-chase", "0.5,1.0"]


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory):
    out = tmp_path_factory.mktemp("repro") / "out"
    result = runner.invoke(app, ["reproduce", "--out", str(out), *TINY])
    assert result.exit_code == 0, result.output
    return out, result


def test_reproduce_writes_everything(reproduced):
    out, result = reproduced
    run = out / "run"
    for name in (
        "trials.parquet",
        "manifest.json",
        "summary.parquet",
        "summary.csv",
        "report.md",
        "report.html",
    ):
        assert (run / name).is_file(), name
    assert (out / "modules.npz").is_file()
    assert len(list((run / "figures").glob("*.png"))) == 6
    trials = pq.read_table(run / "trials.parquet")
    assert trials.num_rows == 3 * 4 * 3  # arbitrators x settings x maps
    assert f"report:  {run / 'report.md'}" in result.stdout
    assert "Module Combination" in result.stdout and "success rate [95% CI]" in result.stdout
    md = (run / "report.md").read_text()
    assert "| (0, 0.5) | 92.5% |" in md and "at least 59.5%" in md
    assert "| modules | trained in " in md and "| training options |" in md


def test_reproduce_again_reuses_modules_and_run(reproduced):
    out, _ = reproduced
    before = (out / "run" / "trials.parquet").stat().st_mtime_ns
    result = runner.invoke(app, ["reproduce", "--out", str(out), *TINY])
    assert result.exit_code == 0, result.output
    assert f"modules: {out / 'modules.npz'} (reused)" in result.stdout
    assert (out / "run" / "trials.parquet").stat().st_mtime_ns == before


def test_plot_redraws_from_the_stored_run(reproduced):
    out, _ = reproduced
    fig = out / "run" / "figures" / "fig7_cum_reward.png"
    fig.unlink()
    result = runner.invoke(app, ["plot", str(out / "run")])
    assert result.exit_code == 0, result.output
    assert fig.is_file() and f"figure:  {fig}" in result.stdout


def test_plot_and_reproduce_errors_are_one_line(tmp_path):
    result = runner.invoke(app, ["plot", str(tmp_path / "missing")])
    assert result.exit_code == 2
    assert result.output.strip().splitlines() == [
        f"error: run folder {str(tmp_path / 'missing')!r} does not exist"
    ]
    result = runner.invoke(app, ["reproduce", "--out", str(tmp_path / "x"), "--maps", "0"])
    assert result.exit_code == 2 and "maps must be an integer >= 1" in result.output
    assert not (tmp_path / "x").exists()


def test_other_modules_are_retrained_unless_a_run_uses_them(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    train_modules(size=9, episodes=1).save(out / "modules.npz")
    (out / "run").mkdir()
    with pytest.raises(ValueError, match="other training options"):
        reproduce(out, maps=1, p_obstacle="0.5", p_chase="1.0")
    (out / "run").rmdir()
    lines = []
    result = reproduce(out, maps=1, p_obstacle="0.5", p_chase="1.0", progress=lines.append)
    assert not result.modules_reused and any("retraining" in line for line in lines)
    assert result.headline.num_rows == 3


def test_train_seed_is_used_and_changes_the_modules(tmp_path):
    a = reproduce(tmp_path / "a", maps=1, p_obstacle="0.5", p_chase="1.0", train_seed=1)
    b = reproduce(tmp_path / "b", maps=1, p_obstacle="0.5", p_chase="1.0")
    ma, mb = load_modules(a.modules_path), load_modules(b.modules_path)
    assert ma.config.seed == 1 and mb.config.seed == 0
    assert ma.checksum != mb.checksum
    # Asking the first folder for another training seed retrains only while no run uses it.
    with pytest.raises(ValueError, match="other training options"):
        reproduce(tmp_path / "a", maps=1, p_obstacle="0.5", p_chase="1.0", train_seed=2)
