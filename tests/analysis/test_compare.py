"""Paired comparisons on trials tables."""

import pytest

from modarb.analysis.compare import compare_settings, paired_samples, pooled_test
from modarb.analysis.metrics import CUM_REWARD, PERC_COLLECTED_FAILED, STEPS_SUCCESS, SUCCESS

from .helpers import concat, hand_rows, scripted_trials

GRID = dict(p_obstacle=(0.0, 0.5), p_chase=(0.5,), maps=10)


def test_reward_comparison_per_setting_and_across():
    def outcome(arb, po, pc, k):
        ahead = (arb == "combination") == (po == 0.0)  # combination ahead at po 0 only
        return (True, False, 50, 40.0 + k + (5.0 if ahead else 0.0), 100.0)

    trials = scripted_trials(outcome, ("combination", "voting"), **GRID)
    c = compare_settings(trials, CUM_REWARD, "combination", "voting")
    assert c.n_settings == 2 and (c.a_better, c.b_better) == (1, 1)
    low, high = c.tests[(0.0, 0.5)], c.tests[(0.5, 0.5)]
    assert (low.n, low.diff, low.n_a_higher) == (10, 5.0, 10)
    assert high.diff == -5.0 and high.n_b_higher == 10
    assert low.p_value < 0.01 and c.a_significant == 1 and c.b_significant == 1
    assert c.sign_p == 1.0
    table = c.table()
    assert table.column("significantly_better").to_pylist() == ["combination", "voting"]
    assert table.column("n_pairs").to_pylist() == [10, 10]


def test_lower_is_better_for_steps():
    def outcome(arb, po, pc, k):
        return (True, False, 30 + k if arb == "combination" else 60 + 2 * k, 0.0, 100.0)

    c = compare_settings(
        scripted_trials(outcome, ("combination", "voting"), **GRID),
        STEPS_SUCCESS,
        "combination",
        "voting",
    )
    assert (c.a_better, c.b_better, c.a_significant) == (2, 0, 2)


def test_conditional_metrics_pair_only_where_both_apply():
    # combination succeeds on maps 0-5, voting on maps 3-9: both succeeded on 3, 4, 5.
    def outcome(arb, po, pc, k):
        ok = k <= 5 if arb == "combination" else k >= 3
        return (ok, not ok, 10 * (k + 1), 0.0, 10.0 * k)

    trials = scripted_trials(outcome, ("combination", "voting"), (0.0,), (0.5,), 10)
    steps = paired_samples(trials, STEPS_SUCCESS, "combination", "voting")
    assert steps.a.tolist() == [40.0, 50.0, 60.0] == steps.b.tolist()
    failed = paired_samples(trials, PERC_COLLECTED_FAILED, "combination", "voting")
    assert failed.a.size == 0  # never both failed
    assert compare_settings(trials, PERC_COLLECTED_FAILED, "combination", "voting").tests == {}
    pooled = pooled_test(trials, SUCCESS, "combination", "voting")
    assert (pooled.n, pooled.n_a_higher, pooled.n_b_higher) == (10, 3, 4)


def test_pooled_test_restricted_to_settings():
    def outcome(arb, po, pc, k):
        return ((arb == "voting") == (po == 0.5), False, 10, 0.0, 100.0)

    trials = scripted_trials(outcome, ("combination", "voting"), **GRID)
    hard = pooled_test(trials, SUCCESS, "voting", "combination", [(0.5, 0.5)])
    assert (hard.n, hard.diff) == (10, 1.0)
    assert hard.p_value == pytest.approx(2 / 2**10)
    both = pooled_test(trials, SUCCESS, "voting", "combination")
    assert both.n == 20 and both.diff == 0.0 and both.p_value == 1.0


def test_unpaired_or_missing_trials_are_errors():
    a = hand_rows("combination", 0.0, 0.5, [(True, False, 10, 1.0, 100.0)] * 2)
    b = hand_rows("voting", 0.0, 0.5, [(True, False, 10, 1.0, 100.0)] * 2)
    b["seed"] = [5, 6]
    with pytest.raises(ValueError, match="different seeds"):
        paired_samples(concat(a, b), CUM_REWARD, "combination", "voting")
    with pytest.raises(ValueError, match="no trials of arbitrator 'selection'"):
        paired_samples(concat(a), CUM_REWARD, "combination", "selection")
    with pytest.raises(ValueError, match="two trials"):
        paired_samples(concat(a, a, b), CUM_REWARD, "combination", "voting")
    with pytest.raises(ValueError, match="two different"):
        paired_samples(concat(a), CUM_REWARD, "combination", "combination")


def test_derived_values_are_kept_per_table_while_it_lives():
    import gc

    import pyarrow as pa

    from modarb.analysis import _memo

    calls = []
    t = pa.table({"x": [1, 2, 3]})
    assert _memo.derived(t, "k", lambda: calls.append(1) or 42) == 42
    assert _memo.derived(t, "k", lambda: calls.append(1) or 43) == 42  # computed once
    assert _memo.derived(t, "other", lambda: 7) == 7
    same_content = pa.table({"x": [1, 2, 3]})
    assert _memo.derived(same_content, "k", lambda: 44) == 44  # by identity, not content
    assert calls == [1]
    n = len(_memo._DERIVED)
    del t, same_content
    gc.collect()
    assert len(_memo._DERIVED) == n - 2
