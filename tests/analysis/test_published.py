"""The published result tables and our per-setting comparison with them."""

import doctest
import json
import math

import numpy as np
import pyarrow as pa
import pytest
from scipy.stats import hypergeom

import modarb.analysis.published
import modarb.analysis.stats
from modarb.analysis.metrics import TRIAL_COLUMNS
from modarb.analysis.published import (
    PUBLISHED_COLUMNS,
    compare_all,
    compare_published,
    published_table,
)
from modarb.analysis.published_figures import draw_published
from modarb.analysis.published_report import published_markdown
from modarb.analysis.report import write_report
from modarb.analysis.stats import fisher_two_sided, holm
from modarb.analysis.summary import summarize, summarize_by_difficulty

from .helpers import png_size, synthetic_trials, table, write_run


def row(table: pa.Table, p_obstacle: float, p_chase: float) -> dict:
    rows = [
        r
        for r in table.to_pylist()
        if math.isclose(r["p_obstacle"], p_obstacle) and math.isclose(r["p_chase"], p_chase)
    ]
    assert len(rows) == 1
    return rows[0]


# --- the published tables ---------------------------------------------------------------------


def test_the_rows_the_thesis_quotes():
    """Chapter 4, 3: 92.5 % success at the thesis's (0, 0.5), 69.14 steps at (0, 1.0), 2.5 %
    success and 59.5 % collected at (0.5, 1.0); the chase probability is p_chase - 0.5."""
    t = published_table("combination")
    easy = row(t, 0.0, 0.0)
    assert easy["p_chase_thesis"] == 0.5
    assert (easy["successes"], easy["n_maps"], easy["success_rate"]) == (185, 200, 0.925)
    assert easy["cum_reward_published"] == 163.1
    assert row(t, 0.0, 0.5)["steps_to_succeed"] == pytest.approx(69.14, abs=0.005)
    hard = row(t, 0.5, 0.5)
    assert hard["p_chase_thesis"] == 1.0
    assert (hard["successes"], hard["success_rate"]) == (5, 0.025)
    assert hard["collected_in_failures"] == pytest.approx(0.595, abs=0.0005)  # a fraction


@pytest.mark.parametrize(("arbitrator", "maps"), [("combination", 200), ("selection", 300)])
def test_each_table_is_the_whole_grid(arbitrator, maps):
    t = published_table(arbitrator)
    assert t.schema.names == list(PUBLISHED_COLUMNS)
    assert t.num_rows == 121
    grid = [round(0.05 * i, 6) for i in range(11)]
    assert sorted(set(t.column("p_obstacle").to_pylist())) == grid
    assert sorted(set(t.column("p_chase").to_pylist())) == grid  # chase probability 0 .. 0.5
    assert sorted(set(t.column("p_chase_thesis").to_pylist())) == [round(g + 0.5, 6) for g in grid]
    assert set(t.column("n_maps").to_pylist()) == {maps}
    k = np.asarray(t.column("successes").to_pylist())
    rate = np.asarray(t.column("success_rate").to_pylist())
    assert np.array_equal(k / maps, rate) and (k > 0).all() and (k < maps).all()


def test_selection_file_column_is_chase_plus_a_quarter():
    first = published_table("selection").slice(0, 1).to_pylist()[0]
    # ModuleSelection's first line: "0.0 0.25 164.033333333 0.883333333333 99.19... 0.7276..."
    assert (first["p_obstacle"], first["p_chase"], first["p_chase_thesis"]) == (0.0, 0.0, 0.5)
    assert first["successes"] == 265
    assert first["collected_in_failures"] == pytest.approx(0.727610400425)


def test_voting_and_unknown_arbitrators():
    with pytest.raises(ValueError, match="5-trial test run"):
        published_table("voting")
    with pytest.raises(ValueError, match=r"one of \('combination', 'selection'\)"):
        published_table("top-q")


def _write(folder, lines):
    (folder / "ModuleCombination").write_text("\n".join(lines) + "\n")


def test_sentinels_become_nan(tmp_path):
    _write(
        tmp_path,
        [
            "0.0 0.0 -50.0 0.0 1000 0.25",  # no success: steps sentinel
            "0.0 0.05 100.0 1.0 80.5 1.0",  # no failure: collected sentinel
            "0.05 0.0 10.0 0.5 90.0 0.4",
        ],
    )
    t = published_table("combination", tmp_path)
    none, every, half = (row(t, *k) for k in ((0.0, 0.0), (0.0, 0.05), (0.05, 0.0)))
    assert math.isnan(none["steps_to_succeed"]) and none["collected_in_failures"] == 0.25
    assert math.isnan(every["collected_in_failures"]) and every["steps_to_succeed"] == 80.5
    assert (half["successes"], half["steps_to_succeed"], half["collected_in_failures"]) == (
        100,
        90.0,
        0.4,
    )


@pytest.mark.parametrize(
    ("line", "message"),
    [
        ("0.0 0.0 1.0 0.5 90.0", r"line 1 holds 5 fields, expected 6"),
        ("0.0 0.0 1.0 0.5 90.0 x", r"line 1 holds a field that is not a number"),
        ("0.0 0.0 1.0 0.5 90.0 nan", r"line 1 holds a field that is not a finite number"),
        ("0.0 0.0 1.0 0.1234 90.0 0.2", r"line 1: success rate 0.1234 is not a multiple of 1/200"),
        ("0.0 0.0 1.0 0.0 50.0 0.2", r"line 1: no success but steps_to_succeed 50.0"),
        ("0.0 0.0 1.0 1.0 50.0 0.5", r"line 1: no failure but collected_in_failures 0.5"),
        ("0.0 0.0 1.0 1.5 50.0 0.5", r"line 1: p_obstacle, success_rate and collected"),
    ],
)
def test_bad_tables_name_the_file_and_line(tmp_path, line, message):
    _write(tmp_path, [line])
    with pytest.raises(ValueError, match=r"ModuleCombination.*" + message):
        published_table("combination", tmp_path)


def test_repeated_setting_and_missing_file(tmp_path):
    _write(tmp_path, ["0.0 0.0 1.0 0.5 90.0 0.2", "0.0 0.0 1.0 0.5 90.0 0.2"])
    with pytest.raises(ValueError, match="line 2 repeats the setting"):
        published_table("combination", tmp_path)
    with pytest.raises(ValueError, match=r"ModuleSelection.* does not exist"):
        published_table("selection", tmp_path)


def test_doctests():
    for module in (modarb.analysis.published, modarb.analysis.stats):  # holm's example
        result = doctest.testmod(module)
        assert result.failed == 0, module
    assert doctest.testmod(modarb.analysis.stats).attempted > 0


# --- the tests --------------------------------------------------------------------------------


def test_holm_by_hand():
    # sorted: 0.005 x 4 = 0.02; 0.01 x 3 = 0.03; 0.03 x 2 = 0.06; 0.04 x 1 = 0.04 -> 0.06
    assert holm([0.01, 0.04, 0.03, 0.005]).tolist() == pytest.approx([0.03, 0.06, 0.06, 0.02])
    assert holm([0.5, 0.6]).tolist() == [1.0, 1.0]  # capped at 1, then monotone
    assert holm([0.2]).tolist() == [0.2]
    # at 5 %: only the smallest two of four survive (0.005 x 4 = 0.02, 0.01 x 3 = 0.03)
    assert (holm([0.01, 0.04, 0.03, 0.005]) < 0.05).tolist() == [True, False, False, True]
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        holm([0.1, 1.5])


def test_fisher_by_hand():
    # [[3, 2], [0, 5]]: 3 successes among 10, 5 in group 1. P(X=3) = P(X=0) = 10/120,
    # P(X=1) = P(X=2) = 50/120: two-sided p = 20/120.
    assert fisher_two_sided(3, 5, 0, 5) == pytest.approx(1 / 6)
    assert fisher_two_sided(0, 300, 0, 200) == 1.0
    # against the hypergeometric distribution summed directly
    k1, n1, k2, n2 = 185, 200, 231, 300
    dist = hypergeom(n1 + n2, k1 + k2, n1)
    pmf = dist.pmf(np.arange(0, n1 + 1))
    expected = pmf[pmf <= dist.pmf(k1) * (1 + 1e-7)].sum()
    assert fisher_two_sided(k1, n1, k2, n2) == pytest.approx(expected, rel=1e-6)
    with pytest.raises(ValueError, match="successes <= n"):
        fisher_two_sided(5, 4, 1, 2)


# --- the comparison ---------------------------------------------------------------------------


def trials_with_counts(arbitrator, counts, maps, steps=None, collected=None):
    """Trials where setting ``(p_obstacle, p_chase)`` has ``counts[setting]`` successes of
    ``maps``; successes take ``steps[setting] -/+ 10`` alternately, failures collect
    ``collected[setting] -/+ 5`` percent (means exactly those values)."""
    cols = {k: [] for k in TRIAL_COLUMNS}
    for (po, pc), k in counts.items():
        st = (steps or {}).get((po, pc), 100.0)
        co = (collected or {}).get((po, pc), 50.0)
        for i in range(maps):
            s = i < k
            j = i if s else i - k
            cols["arbitrator"].append(arbitrator)
            cols["p_obstacle"].append(po)
            cols["p_chase"].append(pc)
            cols["map_index"].append(i)
            cols["seed"].append(i)
            cols["n_prizes"].append(10)
            cols["n_obstacles"].append(0)
            cols["success"].append(s)
            cols["captured"].append(not s)
            cols["truncated"].append(False)
            cols["steps"].append(int(st + (10 if j % 2 else -10)) if s else 50)
            cols["cum_reward"].append(100.0 if s else -50.0)
            cols["collected"].append(10 if s else 5)
            cols["collected_fraction"].append(1.0 if s else (co + (5.0 if j % 2 else -5.0)) / 100)
            cols["obstacle_hits"].append(0)
    return table(cols)


def _published_counts(arbitrator, maps):
    """Each published setting's success count scaled to ``maps`` (exact for the two tables'
    own numbers of maps), with its published steps and collected."""
    pub = published_table(arbitrator).to_pylist()
    key = [(r["p_obstacle"], r["p_chase"]) for r in pub]
    counts = {k: round(r["success_rate"] * maps) for k, r in zip(key, pub, strict=True)}
    steps = {k: r["steps_to_succeed"] for k, r in zip(key, pub, strict=True)}
    # In percent, as trials.parquet holds it (the published table holds fractions).
    collected = {k: 100.0 * r["collected_in_failures"] for k, r in zip(key, pub, strict=True)}
    return counts, steps, collected


def test_published_against_itself_differs_nowhere():
    tables = []
    for arb, maps in (("combination", 200), ("selection", 300)):
        counts, steps, collected = _published_counts(arb, maps)
        tables.append(trials_with_counts(arb, counts, maps, steps, collected))
    comps = compare_all(summarize(pa.concat_tables(tables)))
    assert [c.arbitrator for c in comps] == ["combination", "selection"]
    for c in comps:
        assert (c.n_settings, c.n_differ, c.n_differ_holm, c.missing) == (121, 0, 0, ())
        assert np.allclose(c.table.column("p_value").to_pylist(), 1.0)
        assert np.allclose(c.table.column("difference").to_pylist(), 0.0)
        # steps and collected of every setting lie inside our interval (means are equal)
        assert all(c.table.column("steps_inside").to_pylist())
        assert all(c.table.column("collected_inside").to_pylist())


def test_the_settings_that_differ_are_found():
    counts, steps, collected = _published_counts("combination", 200)
    changed = {(0.0, 0.0): 100, (0.25, 0.25): 0, (0.5, 0.5): 60}  # 185, ~70 and 5 published
    slight = {(0.1, 0.1): counts[(0.1, 0.1)] + 1}  # one more success: no evidence
    counts.update(changed)
    counts.update(slight)
    steps[(0.0, 0.0)] += 40.0  # our steps far above the published there
    comp = compare_published(
        summarize(trials_with_counts("combination", counts, 200, steps, collected)),
        "combination",
    )
    t = comp.table
    flagged = {(r["p_obstacle"], r["p_chase"]) for r in t.to_pylist() if r["differs_holm"]}
    assert flagged == set(changed)
    assert comp.n_differ == comp.n_differ_holm == 3
    assert comp.expected_by_chance == pytest.approx(6.05)
    easy = row(t, 0.0, 0.0)
    assert easy["difference"] == pytest.approx(100 / 200 - 0.925)
    assert easy["p_holm"] == pytest.approx(min(1.0, 121 * easy["p_value"]))  # the smallest p
    assert easy["steps_inside"] is False
    assert row(t, 0.1, 0.1)["p_value"] > 0.5
    empty = row(t, 0.25, 0.25)
    assert math.isnan(empty["steps_mean"]) and empty["steps_inside"] is None


def test_a_partial_grid_and_a_grid_off_the_table():
    counts = {(0.0, 0.0): 185, (0.5, 0.5): 5}
    comp = compare_published(
        summarize(trials_with_counts("combination", counts, 200)), "combination"
    )
    assert comp.n_settings == 2 and len(comp.missing) == 119 and comp.n_published == 121
    assert comp.n_differ == 0
    off = summarize(trials_with_counts("combination", {(0.0, 0.75): 100}, 200))
    with pytest.raises(ValueError, match="chase probability"):
        compare_published(off, "combination")
    with pytest.raises(ValueError, match="no rows of arbitrator 'selection'"):
        compare_published(off, "selection")
    with pytest.raises(ValueError, match="lacks column"):
        compare_published(off.drop(["n_success"]), "combination")
    with pytest.raises(ValueError, match="published table of 'combination'"):
        compare_published(off, "combination", published_table("selection"))


def test_cum_reward_as_published_is_read_from_the_summary():
    counts = {(0.0, 0.0): 150}
    summary = summarize(trials_with_counts("combination", counts, 200))
    comp = compare_published(summary, "combination")
    r = comp.table.to_pylist()[0]
    # ours: 150 x 100 + 50 x (-50) over 200 = 62.5; 50 captures add 200 each: +50
    assert r["cum_reward_published_mean"] == pytest.approx(112.5)
    assert r["cum_reward_published_lo"] < 112.5 < r["cum_reward_published_hi"]
    # A summary without the column is refused: analysis never derives it again.
    names = [n for n in summary.column_names if not n.startswith("cum_reward_published")]
    with pytest.raises(ValueError, match="cum_reward_published_mean"):
        compare_published(summary.select(names), "combination")


# --- figures and the report -------------------------------------------------------------------


def _original_trials(maps=20, rules="original"):
    return synthetic_trials(
        arbitrators=("combination", "voting", "selection"),
        p_obstacle=(0.0, 0.5),
        p_chase=(0.0, 0.5),
        maps=maps,
        rules=rules,
    )


@pytest.mark.slow
def test_figures_are_drawn(tmp_path):
    trials = _original_trials()
    comps = compare_all(summarize(trials))
    paths = draw_published(comps, summarize_by_difficulty(trials), tmp_path)
    assert [p.name for p in paths] == [
        "published_differences.png",
        "published_fig5_combination.png",
        "published_fig7_cum_reward.png",
        "published_fig8_success.png",
        "published_fig9_steps_success.png",
        "published_fig10_perc_collected_failed.png",
    ]
    for p in paths:
        w, h = png_size(p)
        assert w > 500 and h > 500, p


def test_one_setting_and_one_arbitrator_draw(tmp_path):
    trials = synthetic_trials(arbitrators=("selection",), p_obstacle=(0.0,), p_chase=(0.0,))
    comps = compare_all(summarize(trials))
    paths = draw_published(comps, summarize_by_difficulty(trials), tmp_path)
    assert len(paths) == 5  # no Figure 5 without combination
    with pytest.raises(ValueError, match="nothing to draw"):
        draw_published([], summarize_by_difficulty(trials), tmp_path)


def test_markdown_section(tmp_path):
    trials = _original_trials()
    md = published_markdown(summarize(trials), summarize_by_difficulty(trials), tmp_path)
    assert md.startswith("## Beside the published tables of the original experiment")
    assert "Fisher's exact test" in md and "Holm" in md
    assert "| Module Combination | 4 of 121 | 20 / 200 |" in md
    assert "| Module Selection | 4 of 121 | 20 / 300 |" in md
    assert "### Module Combination, setting by setting" in md
    assert "| 0 | 0.5 | 0 | " in md  # p_obstacle 0, thesis p_chase 0.5, chase probability 0
    assert "(figures/published_differences.png)" in md
    assert "| Module Voting |" not in md  # voting has no published table


@pytest.fixture(scope="module")
def reports(tmp_path_factory):
    out = {}
    for rules in ("original", "standard", None):
        trials = _original_trials(maps=10, rules=rules or "standard")
        folder = tmp_path_factory.mktemp(f"r-{rules}") / "run"
        write_run(folder, trials)
        if rules is not None:
            manifest = json.loads((folder / "manifest.json").read_text())
            manifest["config"]["rules"] = rules
            (folder / "manifest.json").write_text(json.dumps(manifest))
        out[rules] = (folder, write_report(folder).read_text())
    return out


@pytest.mark.slow
def test_report_of_an_original_run_has_the_section(reports):
    folder, md = reports["original"]
    assert "## Beside the published tables of the original experiment" in md
    assert "### Module Selection, setting by setting" in md
    assert (folder / "figures" / "published_differences.png").is_file()
    assert "data:image/png;base64" in (folder / "report.html").read_text()


@pytest.mark.slow
def test_report_of_other_runs_has_none(reports):
    for rules in ("standard", None):
        folder, md = reports[rules]
        assert "Beside the published tables" not in md
        assert not (folder / "figures" / "published_differences.png").exists()


@pytest.mark.slow
@pytest.mark.parametrize("arbitrators", [("combination", "selection"), ("selection",)])
def test_an_original_run_that_is_no_thesis_run_is_compared_with_the_published(
    tmp_path, arbitrators
):
    """Modules trained under the original procedure, played under the original rules by
    combination and selection only (as ``modarb reproduce``'s trained runs): the published
    section and its figures, under the comparison's title and without the thesis's claims."""
    from modarb.analysis.report import COMPARISON_TITLE, has_published_section, is_thesis_run
    from modarb.analysis.run import load_run

    trials = synthetic_trials(arbitrators=arbitrators, p_obstacle=(0.0, 0.5),
                              p_chase=(0.0, 0.5), maps=10, rules="original")  # fmt: skip
    folder = write_run(tmp_path / "run", trials)
    manifest = json.loads((folder / "manifest.json").read_text())
    manifest["config"]["rules"] = "original"
    (folder / "manifest.json").write_text(json.dumps(manifest))
    run = load_run(folder)
    assert has_published_section(run) and not is_thesis_run(run)
    md = write_report(folder).read_text()
    assert md.startswith(f"# {COMPARISON_TITLE}: run\n")
    assert "no number or claim of the thesis is tested here" in md
    assert "## Beside the published tables of the original experiment" in md
    assert "### Module Selection, setting by setting" in md
    assert ("### Module Combination, setting by setting" in md) == ("combination" in arbitrators)
    assert "The thesis's claims, tested" not in md
    assert "The thesis's numbers beside ours" not in md
    assert (folder / "figures" / "published_differences.png").is_file()
    assert (folder / "figures" / "published_fig8_success.png").is_file()


@pytest.mark.slow
def test_fisher_equals_scipy_to_the_bit():
    """modarb's Fisher test runs scipy's steps on scipy's hypergeometric kernels: the same
    p-values as scipy.stats.fisher_exact, exactly, over small, large, extreme and balanced
    tables."""
    from scipy.stats import fisher_exact

    from modarb.analysis.stats import _fisher_two_sided

    rng = np.random.default_rng(0)
    tables = [(0, 300, 0, 300), (300, 300, 300, 300), (0, 1, 1, 1), (150, 300, 150, 300)]
    for n1, n2 in ((5, 5), (30, 17), (300, 300), (300, 100), (1000, 300)):
        for _ in range(400):
            tables.append((int(rng.integers(0, n1 + 1)), n1, int(rng.integers(0, n2 + 1)), n2))
    for n in (300, 1000):  # near-equal proportions: the search on both sides of the mode
        for k in range(0, n + 1, 7):
            tables.append((k, n, min(n, k + int(rng.integers(-3, 4)) % n), n))
    for k1, n1, k2, n2 in tables:
        expected = float(fisher_exact([[k1, n1 - k1], [k2, n2 - k2]]).pvalue)
        assert _fisher_two_sided(k1, n1, k2, n2) == expected, (k1, n1, k2, n2)
