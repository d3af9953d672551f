"""The ablation of ``modarb reproduce``: its "unedited Q3" row plays the original run with the
predator's table before its hand edit, on the base's maps."""

import numpy as np
import pytest

from modarb.domain.config import WorldConfig
from modarb.engine import run_trials
from modarb.experiments.ablation import VARIANTS, run_ablation
from modarb.modules.original import import_original

SETTING = ((0.0, 0.5),)  # the thesis's (0, 1.0): where the edit matters most
MAPS = 40


@pytest.fixture(scope="module")
def original():
    return import_original()


def test_the_unedited_row_changes_only_the_modules():
    (v,) = [v for v in VARIANTS if v.key == "unedited Q3"]
    assert v.unedited_predator and v.kwargs == {} and v.only == ()
    assert not v.shift_axis and not v.text_modules
    assert "Q3 (copy).txt" in v.text
    assert [w.key for w in VARIANTS if w.unedited_predator] == ["unedited Q3"]


def test_the_unedited_row_is_the_copy_played_on_the_base_maps(original):
    rows = run_ablation(original, original, ("combination",), SETTING, maps=MAPS, seed=3)
    by_key = {r["variant"]: r for r in rows}
    base, row = by_key["original"], by_key["unedited Q3"]
    # Played here directly, on the seeds run_ablation plays (seed 3's block).
    seeds = np.arange(3 * 1_000_003, 3 * 1_000_003 + MAPS, dtype=np.int64)
    kw = {"world": WorldConfig(), "rules": "original", "agent_rules": "original"}
    edited = run_trials(original, "combination", seeds, 0.0, 0.5, **kw)
    copy = import_original(predator_table="copy")
    unedited = run_trials(copy, "combination", seeds, 0.0, 0.5, **kw)
    assert base["success"] == edited.success.mean()
    assert row["success"] == unedited.success.mean()
    assert row["cum_reward"] == unedited.cum_reward.mean()
    d = unedited.success.astype(float) - edited.success
    assert row["d_success"] == d.mean()
    assert row["d_success_half"] == pytest.approx(1.96 / np.sqrt(MAPS) * d.std(ddof=1))
    assert row["d_cum_reward"] == pytest.approx((unedited.cum_reward - edited.cum_reward).mean())
    assert (row["maps"], row["p_chase_thesis"], row["arbitrator"]) == (MAPS, 1.0, "combination")
    assert set(row) == set(base)  # the same columns as every row
    assert row["d_success"] < 0  # the unedited table loses maps the edited one wins here
    # Deterministic: the same call, the same rows.
    assert run_ablation(original, original, ("combination",), SETTING, maps=MAPS, seed=3) == rows


def test_a_given_unedited_set_is_the_one_played(original):
    """With the edited table passed as the 'unedited' set the row is the base, map by map."""
    rows = run_ablation(original, original, ("selection",), SETTING, maps=MAPS, unedited=original)
    (row,) = [r for r in rows if r["variant"] == "unedited Q3"]
    assert row["d_success"] == row["d_cum_reward"] == 0.0
    assert row["d_success_half"] == row["d_cum_reward_half"] == 0.0


def test_the_overview_reports_the_row_as_the_others(original, tmp_path):
    from modarb.analysis.overview import ABLATION_HEADER, ablation_rows, write_overview

    rows = run_ablation(original, original, ("combination",), SETTING, maps=MAPS)
    table = ablation_rows(rows)
    (line,) = [r for r in table if r[0].startswith("unedited Q3: ")]
    (row,) = [r for r in rows if r["variant"] == "unedited Q3"]
    assert len(line) == len(ABLATION_HEADER) and line[1] == "combination"
    assert line[3].startswith(f"{100 * row['d_success']:+.1f} pts [")
    md = write_overview(tmp_path, {}, [], rows, {}, [], {}).read_text()
    assert "unedited Q3: the predator's table before its hand edit" in md
    assert "what the edit changes" in md
