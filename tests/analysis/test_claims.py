"""The thesis's numbers and claims checked on scripted runs whose answers are known."""

import math

import pytest

from modarb.analysis.claims import (
    AGREE,
    DIFFER,
    INCONCLUSIVE,
    check_claims,
    check_values,
    corner_region,
    difficulty_bands,
)
from modarb.analysis.summary import summarize

from .helpers import concat, hand_rows, scripted_trials

THESIS_ARBS = ("combination", "selection", "voting")
P_OBSTACLE = (0.0, 0.25, 0.5)
P_CHASE = (0.5, 0.75, 1.0)
MAPS = 20


def band(po, pc):
    d = po + pc
    return "easy" if d < 0.83 else "medium" if d < 1.16 else "difficult"


# Successes per setting (maps k < count succeed), as the thesis describes the arbitrators.
THESIS_LIKE = {
    "combination": {"easy": 16, "medium": 6, "difficult": 2},
    "voting": {"easy": 12, "medium": 12, "difficult": 8},
    "selection": {"easy": 1, "medium": 1, "difficult": 1},
}


def thesis_like(arb, po, pc, k, flip=False):
    if arb == "selection" and (po, pc) == (0.0, 1.0):
        wins = 18
    else:
        wins = THESIS_LIKE[arb][band(po, pc)]
    good = (arb == "combination") != flip
    success = k < wins
    if flip:  # selection best, voting worse than combination in hard tasks
        success = k < {"combination": 12, "voting": 6, "selection": 19}[arb] - (
            0 if band(po, pc) != "difficult" else 4
        )
        if arb == "selection" and (po, pc) == (0.0, 1.0):
            success = k < 1
    steps = (50 if good else 100) + k
    reward = (40.0 if success else -50.0) + (100.0 if good else 0.0)
    perc = 80.0 if good else 40.0
    return (success, not success, steps, reward, perc if not success else 100.0)


def verdicts(trials):
    return {c.key: c.verdict for c in check_claims(trials)}


def test_thesis_like_run_agrees_with_every_claim():
    trials = scripted_trials(thesis_like, THESIS_ARBS, P_OBSTACLE, P_CHASE, MAPS)
    claims = {c.key: c for c in check_claims(trials)}
    assert {k: c.verdict for k, c in claims.items()} == dict.fromkeys("abcde", AGREE)
    a = claims["a"].parts[0]
    assert "best in 9 of 9 settings" in a.evidence
    assert a.rows[0][0] == "against" and [r[0] for r in a.rows[1:]] == ["voting", "selection"]
    b = claims["b"].parts
    assert [p.verdict for p in b] == [AGREE, AGREE, AGREE] and not b[2].primary
    assert "voting 60.0% vs combination 30.0%" in b[0].evidence  # 12 vs 6 of 20, medium
    c_worst, c_corner = claims["c"].parts
    assert c_worst.verdict == AGREE
    assert "p_obstacle <= 0.05 and p_chase >= 0.9" in c_corner.statement
    assert "selection 90.0% vs combination 30.0%" in c_corner.evidence
    # (d)'s context part (voting faster on difficult tasks) is false here but does not vote.
    assert claims["d"].parts[1].verdict == DIFFER and claims["d"].verdict == AGREE


def test_opposite_run_differs_from_every_claim():
    trials = scripted_trials(
        lambda *a: thesis_like(*a, flip=True), THESIS_ARBS, P_OBSTACLE, P_CHASE, MAPS
    )
    assert verdicts(trials) == dict.fromkeys("abcde", DIFFER)


def test_identical_arbitrators_are_inconclusive():
    trials = scripted_trials(
        lambda arb, po, pc, k: thesis_like("voting", po, pc, k),
        THESIS_ARBS,
        P_OBSTACLE,
        P_CHASE,
        MAPS,
    )
    assert verdicts(trials) == dict.fromkeys("abcde", INCONCLUSIVE)


def test_missing_arbitrators_are_said_plainly():
    trials = scripted_trials(thesis_like, ("combination", "voting"), P_OBSTACLE, P_CHASE, 8)
    claims = {c.key: c for c in check_claims(trials)}
    assert claims["c"].verdict == INCONCLUSIVE
    assert "no trials of selection" in claims["c"].parts[0].evidence
    only = scripted_trials(thesis_like, ("combination",), P_OBSTACLE, P_CHASE, 4)
    assert verdicts(only) == dict.fromkeys("abcde", INCONCLUSIVE)


def test_difficulty_bands_on_the_thesis_grid():
    po = [round(0.05 * i, 2) for i in range(11)]
    pc = [round(0.5 + 0.05 * i, 2) for i in range(11)]
    bands, cuts = difficulty_bands([(a, b) for a in po for b in pc])
    assert {k: len(v) for k, v in bands.items()} == {"easy": 28, "medium": 65, "difficult": 28}
    assert cuts == pytest.approx((0.8333333, 1.1666667))
    assert (0.3, 0.5) in bands["easy"] and (0.35, 0.5) in bands["medium"]
    assert (0.5, 0.65) in bands["medium"] and (0.5, 0.7) in bands["difficult"]
    region, how = corner_region([(a, b) for a in po for b in pc])
    assert region == [(0.0, 0.9), (0.0, 0.95), (0.0, 1.0), (0.05, 0.9), (0.05, 0.95), (0.05, 1.0)]
    single, _ = difficulty_bands([(0.2, 0.5)])
    assert single["medium"] == [(0.2, 0.5)]
    fallback, how = corner_region([(0.2, 0.5), (0.4, 0.5)])
    assert fallback == [(0.2, 0.5)] and "no setting" in how


def _values_table(perc_failed=80.0, steps=200):
    # (0, 0.5): 37 of 40 succeed; (0, 1): every trial succeeds in `steps` steps;
    # (0.5, 1): none succeeds, each collects `perc_failed` percent.
    return concat(
        hand_rows(
            "combination",
            0.0,
            0.5,
            [(True, False, 60, 40.0, 100.0)] * 37 + [(False, True, 9, -100.0, 50.0)] * 3,
        ),
        hand_rows(
            "combination", 0.0, 1.0, [(True, False, steps + k % 3, 40.0, 100.0) for k in range(40)]
        ),
        hand_rows("combination", 0.5, 1.0, [(False, True, 9, -100.0, perc_failed)] * 40),
    )


def test_stated_numbers_beside_ours():
    checks = check_values(summarize(_values_table()))
    got = [(c.spec.value, c.verdict, c.note) for c in checks]
    assert got == [
        (92.5, AGREE, "inside our interval"),
        (69.14, DIFFER, "below our interval"),
        (2.5, AGREE, "inside our interval"),  # 0/40: Wilson [0, 8.8]
        (59.5, AGREE, "our interval is at or above it"),
    ]
    assert checks[0].ours == pytest.approx(92.5) and checks[0].n == 40
    assert checks[1].n == 40 and checks[3].n == 40
    low = check_values(summarize(_values_table(perc_failed=30.0)))[3]
    assert (low.verdict, low.note) == (DIFFER, "our interval is below it")


def test_stated_number_outside_the_grid():
    trials = concat(hand_rows("combination", 0.0, 0.5, [(True, False, 60, 40.0, 100.0)] * 5))
    checks = check_values(summarize(trials))
    assert [c.in_grid for c in checks] == [True, False, False, False]
    assert checks[1].verdict == INCONCLUSIVE
    assert checks[1].note == "setting (p_obstacle 0, p_chase 1) of combination is not in this run"
    assert math.isnan(checks[1].ours)


def test_a_stated_number_on_too_few_trials_gets_no_verdict():
    """At (0, 0.5) 2 trials and at (0, 1) 9 successes: 'too few', however the interval
    lies; 10 trials are judged."""
    from modarb.analysis.claims import TOO_FEW
    from modarb.analysis.metrics import MIN_N

    assert MIN_N == 10
    rows = [
        hand_rows("combination", 0.0, 0.5, [(True, False, 60, 40.0, 100.0)] * 2),
        hand_rows("combination", 0.0, 1.0, [(True, False, 69, 40.0, 100.0)] * 9),
        hand_rows("combination", 0.5, 1.0, [(False, True, 30, -90.0, 60.0)] * 10),
    ]
    checks = check_values(summarize(concat(*rows)))
    assert [(c.n, c.verdict) for c in checks] == [
        (2, TOO_FEW), (9, TOO_FEW), (10, AGREE), (10, AGREE),
    ]  # fmt: skip
    assert checks[0].note == "2 trials, fewer than the 10 a check needs"
