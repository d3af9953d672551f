"""modarb irl end to end: recovery of planted weights, the comparison, and every bad input
as one line with exit code 2."""

import json

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from modarb.cli import app
from modarb.demos.format import write_table

from .conftest import PLANTED

runner = CliRunner()


@pytest.mark.slow
def test_irl_recovers_planted_weights_within_their_intervals(
    planted_demos, modules5_file, tmp_path
):
    out = tmp_path / "r"
    res = runner.invoke(
        app,
        [
            "irl",
            str(planted_demos),
            "--modules",
            str(modules5_file),
            "--out",
            str(out),
            "--bootstrap",
            "40",
        ],
    )
    assert res.exit_code == 0, res.output
    data = json.loads((out / "irl.json").read_text())
    assert data["converged"] and data["model"] == "q"
    for p in data["parameters"]:
        cls = p["name"][2:-1]
        assert p["truth"] == PLANTED[cls]
        for kind in ("wald", "profile", "bootstrap"):
            lo, hi = p[kind]
            assert lo <= PLANTED[cls] <= hi, (p["name"], kind, p[kind], p["estimate"])
        # The three intervals agree on their width within a factor of two.
        widths = [p[k][1] - p[k][0] for k in ("wald", "profile", "bootstrap")]
        assert max(widths) < 2 * min(widths), (p["name"], widths)
    cv = data["cross_validation"]
    assert cv["folds"] == 5 and cv["loglik_per_decision"] > np.log(0.25)
    assert "temperature is fixed at 1" in data["notes"][0]
    md = (out / "irl.md").read_text()
    assert "| w[obstacle] | 2 |" in md and "![" in md
    assert (out / "irl.png").stat().st_size > 10_000
    assert "w[predator]" in res.output


def test_irl_refuses_bad_options(planted_demos, modules5_file, tmp_path):
    base = [
        "irl",
        str(planted_demos),
        "--modules",
        str(modules5_file),
        "--out",
        str(tmp_path / "r"),
    ]
    for extra, message in (
        (["--model", "linear"], "--model must be one of q, distance"),
        (["--folds", "1"], "--folds: folds must be 0"),
        (["--starts", "0"], "--starts"),
    ):
        res = runner.invoke(app, [*base, *extra])
        assert res.exit_code == 2, res.output
        assert message in res.output
    assert not (tmp_path / "r").exists()


def _rewrite(src, dst, change):
    table = pq.read_table(src)
    write_table(dst, change(table))
    return dst


def _set(table, name, values):
    i = table.schema.get_field_index(name)
    return table.set_column(
        i, table.schema.field(name), pa.array(values, table.schema.field(name).type)
    )


def _drop_column(src, dst):
    table = pq.read_table(src).drop_columns(["predator_row"])
    pq.write_table(table.replace_schema_metadata(pq.read_schema(src).metadata), dst)
    return dst


def test_every_bad_file_is_one_line_naming_it_and_exit_2(
    planted_demos, modules5, modules5_file, modules9, tmp_path
):
    n = pq.read_metadata(planted_demos).num_rows
    empty = tmp_path / "empty.parquet"
    empty.write_bytes(b"")
    action = pq.read_table(planted_demos).column("action").to_numpy().copy()
    action[5] = 9
    pr = pq.read_table(planted_demos)
    agent = np.stack([pr.column("agent_row").to_numpy(), pr.column("agent_col").to_numpy()], 1)
    rules = np.array(pr.column("rules").to_pylist(), dtype=object)
    rules[pr.column("episode").to_numpy() == 1] = "original"
    cases = {
        "missing": (
            _drop_column(planted_demos, tmp_path / "missing.parquet"),
            "lacks the column(s) predator_row",
        ),
        "empty": (empty, "is empty"),
        "action": (
            _rewrite(
                planted_demos, tmp_path / "action.parquet", lambda t: _set(t, "action", action)
            ),
            "action 9 is out of range",
        ),
        "on predator": (
            _rewrite(
                planted_demos,
                tmp_path / "caught.parquet",
                lambda t: _set(_set(t, "predator_row", agent[:, 0]), "predator_col", agent[:, 1]),
            ),
            "the agent is on the predator's cell (a state that cannot occur)",
        ),
        "rule sets": (
            _rewrite(
                planted_demos,
                tmp_path / "rules.parquet",
                lambda t: _set(t, "rules", rules.tolist()),
            ),
            "the episodes play 2 rule sets",
        ),
        "not parquet": (tmp_path / "text.parquet", "is not a Parquet file"),
    }
    (tmp_path / "text.parquet").write_text("episode,step\n0,0\n")
    big = modules9.save(tmp_path / "m9.npz")
    for name, (path, message) in cases.items():
        res = runner.invoke(
            app, ["irl", str(path), "--modules", str(modules5_file), "--out", str(tmp_path / "r")]
        )
        assert res.exit_code == 2, (name, res.output)
        line = res.output.strip()
        assert "\n" not in line and line.startswith(f"error: {path}"), (name, line)
        assert message in line, (name, line)
    res = runner.invoke(
        app, ["irl", str(planted_demos), "--modules", str(big), "--out", str(tmp_path / "r")]
    )
    assert res.exit_code == 2
    assert "world of size 5, and the modules were trained at size 9" in res.output
    assert n > 0 and not (tmp_path / "r").exists()


# --fit-gamma alone is a slow run; the fast loop fits the discounts with the distance model.
@pytest.mark.parametrize("extra", [["--model", "distance"],
                                   pytest.param(["--fit-gamma"], marks=pytest.mark.slow),
                                   ["--fit-gamma", "--model", "distance"]])  # fmt: skip
def test_irl_other_models_run_and_compare_nothing_with_the_recorded_weights(
    extra, planted_demos, modules5_file, tmp_path
):
    out = tmp_path / "r"
    res = runner.invoke(app, ["irl", str(planted_demos), "--modules", str(modules5_file),
                              "--out", str(out), "--bootstrap", "0", "--folds", "2",
                              "--no-profile", *extra])  # fmt: skip
    assert res.exit_code == 0, res.output
    data = json.loads((out / "irl.json").read_text())
    names = [p["name"] for p in data["parameters"]]
    assert names[:3] == ["w[prize]", "w[obstacle]", "w[predator]"]
    assert ("gamma[prize]" in names) == ("--fit-gamma" in extra)
    assert all(p["truth"] is None for p in data["parameters"])
    assert data["cross_validation"]["loglik_per_decision"] > np.log(0.25)
    for p in data["parameters"]:
        if p["name"].startswith("gamma") and p["identified"]:
            assert 0.0 <= p["estimate"] <= 0.99
