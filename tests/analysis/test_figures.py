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


@pytest.mark.slow
def test_one_value_on_an_axis_draws_lines(tmp_path):
    trials = synthetic_trials(p_obstacle=(0.2,), p_chase=(0.5, 0.75, 1.0), maps=8)
    check_pngs(draw_all(write_run(tmp_path / "po", trials)), STEMS)
    trials = synthetic_trials(p_obstacle=(0.0, 0.25, 0.5), p_chase=(1.0,), maps=8)
    check_pngs(draw_all(write_run(tmp_path / "pc", trials)), STEMS)


def test_single_setting_draws_points(tmp_path):
    trials = synthetic_trials(p_obstacle=(0.5,), p_chase=(1.0,), maps=6)
    check_pngs(draw_all(write_run(tmp_path / "one", trials)), STEMS)


@pytest.mark.slow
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


# --- heatmaps and the paired differences ------------------------------------------------------


def _scripted(arbitrators=("combination", "voting")):
    """Voting wins every map at (0, 0.5) and ties elsewhere; a 2 x 3 grid, 12 maps."""
    from .helpers import scripted_trials

    def outcome(arb, po, pc, k):
        if (po, pc) == (0.0, 0.5):
            win = arb != "combination"
        else:
            win = k % 2 == 0
        return (win, not win, 20 + k, 10.0 if win else -100.0, 100.0 if win else 25.0)

    # No trial at p_obstacle 0.2 or 0.5: Figure 4 draws from the run's seed (hand-made
    # trials do not hold their maps' counts).
    return scripted_trials(outcome, arbitrators, (0.0, 0.4), (0.5, 0.75, 1.0), 12)


def test_difference_grid_marks_the_settings_the_paired_test_finds():
    from modarb.analysis.compare import compare_settings
    from modarb.analysis.figures import difference_grid
    from modarb.analysis.metrics import SUCCESS

    trials = _scripted()
    po, pc = np.array([0.0, 0.4]), np.array([0.5, 0.75, 1.0])
    g = difference_grid(trials, SUCCESS, "voting", po, pc)
    want = np.zeros((2, 3), dtype=bool)
    want[0, 0] = True  # 12 discordant pairs all one way: McNemar p = 2 / 2**12
    np.testing.assert_array_equal(g.significant, want)
    np.testing.assert_array_equal(g.significant_holm, want)  # 6 * p is still below 0.05
    assert g.diff[0, 0] == 1.0 and (g.diff[~want] == 0.0).all()
    assert g.p_value[0, 0] == pytest.approx(2 / 2**12)
    tests = compare_settings(trials, SUCCESS, "voting", "combination").tests
    for (a, b), t in tests.items():
        i, j = int(np.searchsorted(po, a)), int(np.searchsorted(pc, b))
        assert g.p_value[i, j] == t.p_value and g.significant[i, j] == (t.p_value < 0.05)


def test_holm_can_drop_a_mark_that_the_uncorrected_test_sets():
    from modarb.analysis.figures import difference_grid
    from modarb.analysis.metrics import SUCCESS

    from .helpers import scripted_trials

    def outcome(arb, po, pc, k):
        # At (0, 0.5) voting alone wins 6 maps: McNemar p = 2 / 2**6 = 0.031 < 0.05, but
        # Holm over 4 settings gives 0.125.
        win = k < 6 and arb == "voting" and (po, pc) == (0.0, 0.5)
        return (win, not win, 30, 0.0, 50.0)

    trials = scripted_trials(outcome, ("combination", "voting"), (0.0, 0.5), (0.5, 1.0), 10)
    g = difference_grid(trials, SUCCESS, "voting", np.array([0.0, 0.5]), np.array([0.5, 1.0]))
    assert g.significant.tolist() == [[True, False], [False, False]]
    assert not g.significant_holm.any()


def test_marks_are_drawn_on_the_cells_of_the_mask():
    from matplotlib.figure import Figure

    from modarb.analysis.figures import cell_edges, difference_grid, mark_significant
    from modarb.analysis.metrics import SUCCESS

    po, pc = np.array([0.0, 0.4]), np.array([0.5, 0.75, 1.0])
    g = difference_grid(_scripted(), SUCCESS, "voting", po, pc)
    ax = Figure().add_subplot()
    dots, frames = mark_significant(ax, g)
    ex, ey = cell_edges(pc), cell_edges(po)
    cells = {
        (int(np.searchsorted(ey, y) - 1), int(np.searchsorted(ex, x) - 1))
        for x, y in zip(dots.get_xdata(), dots.get_ydata(), strict=True)
    }
    assert cells == {tuple(ij) for ij in np.argwhere(g.significant)} == {(0, 0)}
    assert [(f.get_x(), f.get_y()) for f in frames] == [(ex[0], ey[0])]


@pytest.mark.slow
def test_heatmap_and_3d_styles_write_every_figure(tmp_path):
    trials = _scripted(("combination", "voting", "selection"))
    run = write_run(tmp_path / "run", trials)
    check_pngs(draw_all(run), STEMS)
    heat = {p.name: p.read_bytes() for p in (run / "figures").iterdir()}
    check_pngs(draw_all(run, style="3d"), STEMS)
    surf = {p.name: p.read_bytes() for p in (run / "figures").iterdir()}
    for name in ("fig5_combination.png", "fig8_success.png"):
        assert heat[name] != surf[name]
    assert png_size(run / "figures" / "fig8_success.png")[0] < 1600  # 3-D: one row
    draw_all(run)
    assert png_size(run / "figures" / "fig8_success.png")[1] > 1000  # heatmaps: two rows


def test_unknown_style_is_a_clear_error(tmp_path, small_trials):
    run = write_run(tmp_path / "run", small_trials)
    with pytest.raises(ValueError, match="style must be one of heatmap, 3d"):
        draw_all(run, style="surface")
    assert not (run / "figures").exists()


@pytest.mark.slow
def test_many_arbitrators_and_an_unpaired_one_still_draw(tmp_path):
    """Five arbitrators wrap onto more rows; one that played other maps gets no test."""
    trials = synthetic_trials(
        arbitrators=("combination", "voting", "selection", "top-q", "greatest-mass"), maps=6
    )
    arb = np.asarray(trials.column("arbitrator").to_pylist())
    seed = trials.column("seed").to_numpy() + np.where(arb == "top-q", 1, 0)
    trials = trials.set_column(trials.column_names.index("seed"), "seed", [seed.tolist()])
    from modarb.analysis.compare import paired_samples
    from modarb.analysis.metrics import SUCCESS

    with pytest.raises(ValueError, match="not paired"):
        paired_samples(trials, SUCCESS, "top-q", "combination")
    run = write_run(tmp_path / "run", trials)
    paths = draw_all(run)
    check_pngs(paths, STEMS)
    w, h = png_size(run / "figures" / "fig8_success.png")
    assert w <= 3000 and h <= 3000


def test_cells_on_fewer_than_min_n_trials_are_hatched(tmp_path):
    """Steps to succeed over a 2 x 2 grid with 0, 3, 9 and 10 successes: the 3 and the 9 are
    hatched, the empty cell is grey (no value) and the 10 plain."""
    from matplotlib.figure import Figure

    from modarb.analysis.figures import LOW_N_HATCH, mark_low_n, trial_counts
    from modarb.analysis.metrics import STEPS_SUCCESS
    from modarb.analysis.summary import summarize

    from .helpers import concat, hand_rows

    def cell(po, pc, wins):
        return hand_rows("combination", po, pc,
                         [(True, False, 20, 30.0, 100.0)] * wins
                         + [(False, True, 5, -100.0, 0.0)] * (12 - wins))  # fmt: skip

    trials = concat(cell(0.0, 0.5, 0), cell(0.0, 1.0, 3), cell(0.5, 0.5, 9), cell(0.5, 1.0, 10))
    po, pc = np.array([0.0, 0.5]), np.array([0.5, 1.0])
    n = trial_counts(summarize(trials), "combination", STEPS_SUCCESS, po, pc)
    np.testing.assert_array_equal(n, [[0, 3], [9, 10]])
    ax = Figure().add_subplot()
    rects = mark_low_n(ax, po, pc, n)
    assert len(rects) == 2 and all(r.get_hatch() == LOW_N_HATCH for r in rects)
    assert sorted((r.get_x(), r.get_y()) for r in rects) == [(0.25, 0.25), (0.75, -0.25)]
