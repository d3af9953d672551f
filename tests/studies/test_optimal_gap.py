"""The optimality-gap study: options, determinism, stored results and the CLI end to end."""

from __future__ import annotations

import numpy as np
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from modarb.analysis import optimal_gap as aog
from modarb.cli import app
from modarb.domain.config import WorldConfig
from modarb.domain.layout import draw_map
from modarb.engine import run_trials
from modarb.exact import mdp
from modarb.studies import optimal_gap as og

TINY = dict(
    maps=3,
    rollouts=8,
    world={"max_steps": 30},
    flat_maps=1,
    flat_steps=3_000,
    arbitrators=("combination",),
)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("size", 2),
        ("maps", 0),
        ("rollouts", 0),
        ("p_chase", 1.5),
        ("gamma", -0.1),
        ("max_steps", 0),
        ("min_prizes", 0),
        ("flat_maps", 300),
        ("arbitrators", ("nope",)),
        ("max_prizes", 30),
    ],
)
def test_bad_options_name_their_field(field, value):
    where = "world" if field in og.GAP_WORLD_FIELDS else field
    with pytest.raises(ValueError, match=f"^{field}"):
        og.OptimalGapConfig(**{where: {field: value} if where == "world" else value})


def test_an_old_flat_config_loads_to_the_same_config_as_the_world_table():
    flat = {**og.OptimalGapConfig().to_dict(), "world": None}
    del flat["world"]
    flat.update(size=4, p_obstacle=0.1, p_chase=0.75, p_prize=0.3, max_steps=50)  # as stored
    new = og.OptimalGapConfig(
        world=WorldConfig(size=4, p_obstacle=0.1, p_chase=0.75, p_prize=0.3, max_steps=50)
    )
    assert og.OptimalGapConfig.from_dict(flat) == new
    assert og.OptimalGapConfig.from_dict(new.to_dict()) == new  # round trip
    assert new.to_dict()["world"]["size"] == 4 and "size" not in new.to_dict()
    assert aog.settings({"config": new.to_dict()})["p_chase"] == 0.75
    assert aog.settings({"config": flat}) == flat
    assert og.OptimalGapConfig().world == og.GAP_WORLD


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"world": {"size": 2}}, r"^size must be an integer >= 3"),
        ({"size": 2}, r"^size must be an integer >= 3"),
        ({"world": {"rules": "original"}}, r"^unknown field\(s\) world\.rules"),
        ({"size": 5, "world": {"size": 5}}, r"^size is given twice"),
        ({"mapz": 5}, r"^unknown field\(s\) mapz; allowed: world, maps"),
    ],
)
def test_bad_world_fields_give_one_line_naming_the_field(data, message):
    with pytest.raises(ValueError, match=message) as info:
        og.OptimalGapConfig.from_dict(data)
    assert "\n" not in str(info.value)


def test_the_study_plays_the_standard_rules_only():
    with pytest.raises(ValueError, match=r"^rules must be 'standard'"):
        og.OptimalGapConfig(world=WorldConfig(rules="original"))


def test_maps_are_drawn_as_the_engine_draws_them_and_filtered_by_prizes():
    cfg = og.OptimalGapConfig(maps=20, min_prizes=4, max_prizes=5)
    kept, skipped = og.select_maps(cfg)
    assert len(kept) == 20 and skipped > 0
    assert kept[-1][0] == 20 + skipped - 1  # candidates are tried in order
    for j, s, layout in kept:
        assert s == og.map_seed(0, j)
        assert 4 <= layout.n_prizes <= 5
        assert np.array_equal(layout.prize, draw_map(5, 0.2, 0.2, s).prize)


def test_rollouts_on_a_fixed_map_never_beat_the_optimum(modules5):
    """The engine's mean cum_reward on one map stays below the exact optimum (gamma 1)."""
    layout = draw_map(5, 0.2, 0.2, og.map_seed(0, 0))
    cfg = og.OptimalGapConfig(world={"max_steps": 40})
    model = mdp.build_model(layout, 1.0, cfg.world)
    opt = mdp.solve(model, 40).cum_reward[model.start]
    r = run_trials(
        modules5, "combination", np.arange(400), p_chase=1.0, world=cfg.world, layout=layout
    )
    se = r.cum_reward.std(ddof=1) / np.sqrt(len(r))
    assert r.cum_reward.mean() <= opt + 3 * se


def test_study_is_deterministic_and_reports_from_stored_tables(tmp_path, modules5):
    cfg = og.OptimalGapConfig(**TINY)
    a = og.run_optimal_gap(cfg, modules5, tmp_path / "a")
    b = og.run_optimal_gap(cfg, modules5, tmp_path / "b")
    for t in (*aog.TABLES, "gap"):
        assert pq.read_table(a / f"{t}.parquet").equals(pq.read_table(b / f"{t}.parquet")), t
    rows = aog.gap_rows(aog.load(a))
    assert [r.policy for r in rows] == ["optimum (exact)", "combination", "uniform random (exact)"]
    assert rows[0].gap[0] == 0.0 and rows[0].closed == 1.0 and rows[-1].closed == 0.0
    assert all(r.cum_reward[0] <= rows[0].cum_reward[0] + 1e-9 for r in rows[-1:])
    section = aog.render_section(a)
    assert "| optimum (exact) |" in section and "tabular Q-learning" in section
    with pytest.raises(ValueError, match="not a finished optimal-gap study"):
        aog.load(tmp_path / "nothing")


def test_cli_end_to_end_on_a_tiny_budget(tmp_path, modules5):
    path = modules5.save(tmp_path / "m.npz")
    out = tmp_path / "gap"
    res = CliRunner().invoke(
        app,
        [
            "optimal-gap",
            "--modules",
            str(path),
            "--out",
            str(out),
            "--maps",
            "3",
            "--rollouts",
            "8",
            "--max-steps",
            "30",
            "--flat-maps",
            "1",
            "--flat-steps",
            "3000",
            "--arbitrators",
            "combination,voting",
        ],
    )
    assert res.exit_code == 0, res.output
    for name in (
        "maps.parquet",
        "arbitrators.csv",
        "flat.parquet",
        "gap.csv",
        "manifest.json",
        "optimal_gap.png",
        "report.md",
        "report.html",
    ):
        assert (out / name).is_file(), name
    report = (out / "report.md").read_text()
    assert "gap to optimum" in report and "optimal_gap.png" in report
    assert "combination" in res.output and "optimum" in res.output
    bad = CliRunner().invoke(app, ["optimal-gap", "--modules", str(path), "--gamma", "2"])
    assert bad.exit_code == 2 and "--gamma" in bad.output


def test_naming_w_learning_without_learned_w_is_an_error(tmp_path, modules5):
    cfg = og.OptimalGapConfig(**{**TINY, "arbitrators": ("w-learning",)})
    with pytest.raises(ValueError, match="needs learned W"):
        og.run_optimal_gap(cfg, modules5, tmp_path / "gap")
