"""`modarb wlearn`, `modarb refine` and `modarb refine-study` on tiny budgets."""

import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from modarb.analysis.curves import read_curves
from modarb.cli import app
from modarb.modules import load_modules

runner = CliRunner()


@pytest.mark.slow
def test_wlearn_then_play_and_refine_study(tmp_path, modules5):
    src = modules5.save(tmp_path / "m.npz")
    out = tmp_path / "w.npz"
    r = runner.invoke(
        app, ["wlearn", str(src), "--out", str(out), "--episodes", "40", "--max-steps", "50"]
    )
    assert r.exit_code == 0, r.output
    assert "learned W" in r.output and out.exists()
    ms = load_modules(out)
    assert set(ms.learned_w) == set(ms.names)
    curve = read_curves(tmp_path / "w.curves.csv")  # the learning curve beside the file
    assert set(curve.column("series").to_pylist()) == {"w-learning"}
    assert curve.column("episodes").to_pylist()[-1] == 40
    assert curve.column("env_steps").to_pylist()[-1] == ms.history[-1]["env_steps"]
    assert (tmp_path / "w.curves.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    r = runner.invoke(
        app,
        ["play", "--modules", str(out), "--arbitrator", "w-learning", "--size", "5", "--seed", "1"],
    )
    assert r.exit_code == 0, r.output

    refined = tmp_path / "r.npz"
    r = runner.invoke(
        app,
        [
            *("refine", str(src), "--arbitrator", "greatest-mass", "--out", str(refined)),
            *("--episodes", "30", "--max-steps", "50"),
        ],
    )
    assert r.exit_code == 0, r.output
    record = load_modules(refined).history[-1]
    assert record["arbitrator"] == "greatest-mass"
    curve = read_curves(tmp_path / "r.curves.csv")
    assert curve.column("series").to_pylist() == ["greatest-mass"]  # 30 episodes: one point
    assert curve.column("window_episodes").to_pylist() == [30]
    assert curve.column("env_steps").to_pylist() == [record["env_steps"]]
    assert (tmp_path / "r.curves.png").is_file()

    study = tmp_path / "study"
    r = runner.invoke(
        app,
        [
            *("refine-study", "--modules", str(src), "--out", str(study)),
            *("--arbitrators", "greatest-mass,top-q", "--episodes", "30", "--maps", "3"),
        ],
    )
    assert r.exit_code == 0, r.output
    table = pq.read_table(study / "refine.parquet")
    assert table.column("arbitrator").to_pylist() == ["greatest-mass", "top-q"]
    assert table.column("trials").to_pylist() == [108, 108]
    text = (study / "report.md").read_text()
    assert "On-policy refinement" in text and "| top-q |" in text


def test_in_task_commands_refuse_bad_options(tmp_path, modules5):
    src = modules5.save(tmp_path / "m.npz")
    cases = [
        (["wlearn", str(src), "--episodes", "0"], "--episodes"),
        (["wlearn", str(src), "--alpha", "2"], "--alpha"),
        (["refine", str(src), "--arbitrator", "dictator"], "--arbitrator"),
        (["refine", str(src), "--p-chase", "0.5:1.5:0.5"], "--p-chase"),
        (["wlearn", str(tmp_path / "missing.npz")], "does not exist"),
        (
            ["refine-study", "--modules", str(src), "--arbitrators", "w-learning"],
            "cannot be refined",
        ),
        (["refine-study", "--modules", str(src), "--arbitrators", ""], "--arbitrators"),
        (["refine-study", "--modules", str(src), "--arbitrators", "x,voting"], "--arbitrators"),
        (["refine-study", "--modules", str(src), "--maps", "0"], "--maps"),
        (["refine-study", "--modules", str(src), "--out", str(src)], "not a folder"),
        (["refine", str(src), "--arbitrator", "w-learning"], "cannot be refined"),
    ]
    for args, needle in cases:
        if "--out" not in args:
            args = [*args, "--out", str(tmp_path / "o")]
        r = runner.invoke(app, args)
        assert r.exit_code == 2, (args, r.output)
        assert needle in r.output, (args, r.output)
    assert not (tmp_path / "o").exists()
