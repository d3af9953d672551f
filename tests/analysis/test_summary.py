"""summarize() on a hand-made table, checked number by number."""

import math

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq
import pytest

from modarb.analysis.summary import headline, summarize, summarize_by_difficulty, write_summary

from .helpers import concat, hand_rows, synthetic_trials, write_run

# (success, captured, steps, cum_reward, perc_collected)
VOTING = [
    (True, False, 10, 20.0, 100.0),
    (True, False, 20, 40.0, 100.0),
    (False, True, 100, -100.0, 50.0),
    (False, False, 1000, -80.0, 25.0),
]
COMBINATION = [(True, False, 30, 40.0, 100.0)] * 3
LONE = [(False, True, 7, -100.0, 0.0)]


def hand_table() -> pa.Table:
    return concat(
        hand_rows("voting", 0.0, 0.5, VOTING),
        hand_rows("combination", 0.0, 0.5, COMBINATION),
        hand_rows("voting", 0.1, 0.5, LONE),
    )


def rows_by_key(t: pa.Table) -> dict:
    return {(r["arbitrator"], r["p_obstacle"], r["p_chase"]): r for r in t.to_pylist()}


def test_rows_are_sorted_thesis_arbitrators_first():
    t = summarize(hand_table())
    keys = list(
        zip(t.column("arbitrator").to_pylist(), t.column("p_obstacle").to_pylist(), strict=True)
    )
    assert keys == [("combination", 0.0), ("voting", 0.0), ("voting", 0.1)]


def test_summary_numbers_by_hand():
    r = rows_by_key(summarize(hand_table()))[("voting", 0.0, 0.5)]
    assert (r["n"], r["n_success"], r["n_failed"]) == (4, 2, 2)
    assert r["task_difficulty"] == 0.5
    # Wilson 2/4.
    assert (r["success_rate"], r["success_lo"], r["success_hi"]) == pytest.approx(
        (0.5, 0.1500, 0.8500), abs=5e-5
    )
    # cum_reward -30, s^2 = (50^2 + 70^2 + 70^2 + 50^2) / 3, half = 3.18245 * s / 2.
    s = math.sqrt(14800 / 3)
    assert r["cum_reward_mean"] == -30.0
    assert (r["cum_reward_lo"], r["cum_reward_hi"]) == pytest.approx(
        (-30 - 3.182446 * s / 2, -30 + 3.182446 * s / 2), abs=1e-3
    )
    # Steps of the two successes 10, 20: mean 15, se 5, t(1) = 12.7062.
    assert (r["steps_success_mean"], r["steps_success_lo"], r["steps_success_hi"]) == pytest.approx(
        (15.0, 15 - 63.531, 15 + 63.531), abs=1e-3
    )
    # Collected in the two failures 50 % and 25 %: a mean fraction 0.375, se 0.125.
    assert (
        r["collected_failed_mean"],
        r["collected_failed_lo"],
        r["collected_failed_hi"],
    ) == pytest.approx((0.375, 0.375 - 1.588276, 0.375 + 1.588276), abs=1e-5)
    assert (r["captured_rate"], r["truncated_rate"]) == (0.25, 0.25)


def test_metrics_that_do_not_apply_are_nan():
    rows = rows_by_key(summarize(hand_table()))
    comb = rows[("combination", 0.0, 0.5)]
    assert comb["success_rate"] == 1.0 and comb["success_hi"] == 1.0
    assert comb["steps_success_mean"] == 30.0
    assert comb["steps_success_lo"] == comb["steps_success_hi"] == 30.0  # constant values
    assert math.isnan(comb["collected_failed_mean"])  # never failed
    lone = rows[("voting", 0.1, 0.5)]
    assert math.isnan(lone["steps_success_mean"])  # never succeeded
    assert lone["collected_failed_mean"] == 0.0
    assert math.isnan(lone["collected_failed_lo"])  # one value: no interval
    assert lone["success_lo"] == 0.0 and lone["success_hi"] == pytest.approx(0.7935, abs=1e-4)


def test_difficulty_pools_settings_of_equal_sum():
    t = concat(
        hand_rows("voting", 0.05, 0.9, VOTING[:2]),
        hand_rows("voting", 0.1, 0.85, VOTING[2:], first_map=2),
    )
    d = summarize_by_difficulty(t).to_pylist()
    assert len(d) == 1  # 0.05 + 0.9 and 0.1 + 0.85 are the same difficulty
    assert d[0]["task_difficulty"] == 0.95 and d[0]["n"] == 4
    assert d[0]["cum_reward_mean"] == -30.0


def test_headline_pools_every_setting():
    h = {r["arbitrator"]: r for r in headline(hand_table()).to_pylist()}
    assert h["voting"]["n"] == 5 and h["voting"]["n_success"] == 2
    assert h["voting"]["cum_reward_mean"] == pytest.approx((20 + 40 - 100 - 80 - 100) / 5)
    assert h["combination"]["n"] == 3


def test_missing_column_is_named():
    with pytest.raises(ValueError, match="collected_fraction"):
        summarize(hand_table().drop_columns(["collected_fraction"]))
    with pytest.raises(ValueError, match="'steps' must be int"):
        summarize(hand_table().set_column(10, "steps", pa.array(["x"] * 8)))


def test_empty_table_keeps_the_schema():
    t = summarize(hand_table().slice(0, 0))
    assert t.num_rows == 0 and "success_lo" in t.column_names


def test_write_summary_writes_parquet_and_csv(tmp_path):
    trials = synthetic_trials(maps=4)
    run = write_run(tmp_path / "run", trials)
    path = write_summary(run)
    assert path == run / "summary.parquet"
    expected = summarize(trials)
    got = pq.read_table(path)
    assert got.schema.remove_metadata() == expected.schema
    for name in expected.column_names:  # nan == nan here, unlike Table.equals
        np.testing.assert_array_equal(
            got.column(name).to_numpy(zero_copy_only=False),
            expected.column(name).to_numpy(zero_copy_only=False),
        )
    csv = pacsv.read_csv(run / "summary.csv")
    assert csv.num_rows == expected.num_rows
    assert csv.column("success_rate").to_pylist() == pytest.approx(
        expected.column("success_rate").to_pylist()
    )
    assert not list(run.glob(".*.tmp"))  # no temporary file left behind


def test_write_summary_needs_a_finished_run(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        write_summary(tmp_path / "nothing")
    run = write_run(tmp_path / "half", synthetic_trials(maps=2), status="incomplete")
    with pytest.raises(ValueError, match="incomplete"):
        write_summary(run)


def test_every_rate_of_the_summary_is_a_fraction(small_trials):
    """One unit: success and prizes collected in failures are both fractions, as
    trials.parquet's collected_fraction is, and so are the paired differences."""

    from modarb.analysis.compare import paired_samples
    from modarb.analysis.metrics import PERC_COLLECTED_FAILED

    t = summarize(small_trials)
    for col in ("success_rate", "collected_failed_mean", "captured_rate", "truncated_rate"):
        v = np.asarray(t.column(col).to_pylist(), dtype=float)
        assert np.nanmax(v) <= 1.0 and np.nanmin(v) >= 0.0, col
    assert not any(name.startswith("perc_") for name in t.column_names)
    trials = small_trials
    arb = np.asarray(trials.column("arbitrator").to_pylist())
    failed = ~trials.column("success").to_numpy(zero_copy_only=False)
    sel = (arb == "voting") & failed & (trials.column("p_obstacle").to_numpy() == 0.5)
    sel &= trials.column("p_chase").to_numpy() == 1.0
    want = trials.column("collected_fraction").to_numpy()[sel].mean()
    row = rows_by_key(t)[("voting", 0.5, 1.0)]
    assert row["collected_failed_mean"] == pytest.approx(want)
    pairs = paired_samples(trials, PERC_COLLECTED_FAILED, "combination", "voting")
    assert pairs.a.max() <= 1.0 and pairs.b.max() <= 1.0


def test_arbitrator_codes_in_order_of_first_appearance_for_plain_and_dictionary_columns():
    from modarb.analysis.metrics import arbitrator_codes, arbitrator_order

    names = ["selection", "top-q", "selection", "combination", "top-q", "voting"]
    plain = pa.table({"arbitrator": pa.chunked_array([names[:2], names[2:]])})
    for table in (plain, pa.table({"arbitrator": pa.array(names).dictionary_encode()})):
        found, codes = arbitrator_codes(table)
        assert found == ("selection", "top-q", "combination", "voting")
        assert [found[c] for c in codes] == names
        assert not codes.flags.writeable
        assert arbitrator_order(found) == arbitrator_order(names)
    assert arbitrator_codes(plain)[1] is arbitrator_codes(plain)[1]  # once per table
