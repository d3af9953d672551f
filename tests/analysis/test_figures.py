"""Figures drawn from stored runs: every file exists, is a PNG of plausible size, and the
degenerate grids (one value on an axis, one setting) still draw."""

import numpy as np
import pytest

from modarb.analysis.figures import (
    COLOURS,
    FIGURES,
    _task_seed,
    colour,
    draw_all,
)
from modarb.analysis.run import load_run

from .helpers import png_size, synthetic_trials, write_run

STEMS = [f.stem for f in FIGURES]


def check_pngs(paths, expected_stems):
    assert [p.stem for p in paths] == expected_stems
    for p in paths:
        assert p.parent.name == "figures" and p.suffix == ".png"
        width, height = png_size(p)
        assert 400 <= width <= 3000 and 300 <= height <= 3000, (p, width, height)
        assert p.stat().st_size > 15_000, p  # a blank canvas of that size is ~5 kB
    assert not list(paths[0].parent.glob(".*.tmp"))


def test_two_arbitrators_on_a_2x2_grid(tmp_path, small_trials):
    run = write_run(tmp_path / "run", small_trials)
    check_pngs(draw_all(run), STEMS)


def test_one_value_on_an_axis_draws_lines(tmp_path):
    trials = synthetic_trials(p_obstacle=(0.2,), p_chase=(0.5, 0.75, 1.0), maps=8)
    check_pngs(draw_all(write_run(tmp_path / "po", trials)), STEMS)
    trials = synthetic_trials(p_obstacle=(0.0, 0.25, 0.5), p_chase=(1.0,), maps=8)
    check_pngs(draw_all(write_run(tmp_path / "pc", trials)), STEMS)


def test_single_setting_draws_points(tmp_path):
    trials = synthetic_trials(p_obstacle=(0.5,), p_chase=(1.0,), maps=6)
    check_pngs(draw_all(write_run(tmp_path / "one", trials)), STEMS)


def test_figure5_needs_combination(tmp_path):
    trials = synthetic_trials(arbitrators=("voting", "selection"), maps=5)
    paths = draw_all(write_run(tmp_path / "run", trials))
    assert "fig5_combination" not in [p.stem for p in paths] and len(paths) == 5


def test_figure4_uses_stored_seeds_or_the_run_seed(tmp_path):
    trials = synthetic_trials(p_obstacle=(0.2, 0.3), p_chase=(0.5, 0.6), maps=3)
    run = load_run(write_run(tmp_path / "run", trials, config={"seed": 77}))
    seed, where, row = _task_seed(run, 0.2)
    first = trials.filter(np.asarray(trials.column("p_obstacle").to_pylist()) == 0.2)
    assert seed == first.column("seed")[0].as_py()  # p_chase 0.5, map 0
    assert row["map_index"] == 0 and row["p_chase"] == 0.5
    seed, where, row = _task_seed(run, 0.5)  # no trial at p_obstacle 0.5
    assert (seed, row) == (77, None) and "run's seed" in where


def test_figure4_refuses_a_map_that_does_not_match(tmp_path):
    trials = synthetic_trials(p_obstacle=(0.2, 0.5), p_chase=(0.5,), maps=2)
    wrong = trials.set_column(
        trials.column_names.index("n_prizes"),
        "n_prizes",
        [[x + 1 for x in trials.column("n_prizes").to_pylist()]],
    )
    run = write_run(tmp_path / "run", wrong)
    with pytest.raises(ValueError, match=r"redrawn from seed .* prizes"):
        draw_all(run)


def test_colours_follow_the_thesis():
    order = ["combination", "voting", "selection", "mine", "yours"]
    assert colour("combination", order) == COLOURS["combination"]
    assert len({colour(a, order) for a in order}) == 5
    assert colour("mine", order) != colour("yours", order)


def test_missing_run_is_a_clear_error(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        draw_all(tmp_path / "nope")
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="not a sweep run folder"):
        draw_all(tmp_path / "empty")


def test_docs_describe_every_figure():
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[2] / "docs" / "reproduce.md").read_text()
    for spec in FIGURES:
        assert f"`{spec.stem}.png`" in doc, spec.stem
