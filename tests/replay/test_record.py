"""record_episode: one step per frame, the same numbers ModularAgent.explain gives."""

import numpy as np
import pytest

from modarb.domain.rules import ACTION_NAMES
from modarb.replay import check_settings, record_episode

from .conftest import WORLD


def test_one_record_per_step_and_a_last_frame_without_a_decision(episode):
    assert episode.n_steps == len(episode.steps) - 1 == 50
    assert [s.step for s in episode.steps] == list(range(51))
    assert all(s.explanation is not None for s in episode.steps[:-1])
    assert episode.steps[-1].explanation is None and episode.steps[-1].action is None
    assert episode.outcome == "truncated"
    side = 9 * episode.cell + 1
    assert all(s.frame.shape == (side, side, 3) for s in episode.steps)
    assert all(s.frame.dtype == np.uint8 for s in episode.steps)
    assert episode.steps[0].reward == 0.0
    assert episode.classes == ("prize", "obstacle", "predator")


def test_the_record_matches_a_fresh_play_with_explain(episode, fresh):
    assert len(fresh) == 12
    for t, (frame, exp, total) in enumerate(fresh):
        st = episode.steps[t]
        np.testing.assert_array_equal(st.frame, frame)
        assert st.reward == total
        rec = st.explanation
        assert rec.format() == exp.format()
        assert (rec.action, rec.reason, rec.decider) == (exp.action, exp.reason, exp.decider)
        np.testing.assert_array_equal(rec.totals, exp.totals)
        for a, b in zip(rec.instances, exp.instances, strict=True):
            assert (a.cls, a.position, a.offset, a.weight, a.vote) == (
                b.cls,
                b.position,
                b.offset,
                b.weight,
                b.vote,
            )
            np.testing.assert_array_equal(a.q, b.q)
        assert st.action_name == ACTION_NAMES[exp.action]
    # The actions taken move the agent as recorded: the next explanation's agent cell.
    for a, b in zip(episode.steps[:-2], episode.steps[1:-1], strict=True):
        dr, dc = ((-1, 0), (1, 0), (0, -1), (0, 1))[a.action]
        r, c = a.explanation.agent
        want = (min(max(r + dr, 0), 8), min(max(c + dc, 0), 8))
        assert b.explanation.agent == want


def test_same_seed_same_record_other_seed_other_record(modules9, episode):
    again = record_episode(modules9, arbitrator="selection", seed=0, max_steps=50, **WORLD)
    assert [s.action for s in again.steps] == [s.action for s in episode.steps]
    assert all(
        np.array_equal(a.frame, b.frame) for a, b in zip(again.steps, episode.steps, strict=True)
    )
    other = record_episode(modules9, arbitrator="selection", seed=1, max_steps=50, **WORLD)
    assert not np.array_equal(other.steps[0].frame, episode.steps[0].frame)


def test_layout_and_original_rules(modules9):
    layout = "X....\n.....\n..A*.\n.....\n....."
    ep = record_episode(modules9, arbitrator="voting", layout=layout, rules="original")
    assert ep.size == 5 and ep.layout == layout and ep.n_prizes == 1
    assert ep.outcome == "success" and ep.steps[-1].collected == 1
    assert ep.steps[0].explanation.decider is None  # voting: no single decider
    assert "fixed layout" in ep.title() and "original rules" in ep.title()


@pytest.mark.parametrize(
    ("settings", "match"),
    [
        ({"rules": "house"}, "rules must be one of standard, original"),
        ({"arbitrator": "dictator"}, "arbitrator must be one of"),
        ({"arbitrator": "selection", "tau": -1.0}, "tau"),
        ({"p_obstacle": 1.5}, "p_obstacle"),
        ({"seed": -1}, "seed must be"),
        ({"max_steps": 0}, "max_steps"),
        ({"layout": "A.\n.X"}, "layout"),
    ],
)
def test_bad_settings_are_one_line_value_errors(modules5, settings, match):
    with pytest.raises(ValueError, match=match):
        check_settings(**settings)
    with pytest.raises(ValueError, match=match):
        record_episode(modules5, **settings)


def test_doctest():
    import doctest

    import modarb.replay.record

    result = doctest.testmod(modarb.replay.record)
    assert result.attempted > 0 and result.failed == 0


def test_a_replay_holds_no_frames_only_the_world_each_is_drawn_from(episode):
    for st in episode.steps:
        held = [v for v in vars(st).values() if isinstance(v, np.ndarray)]
        held += [a for a in st.world]
        assert all(a.ndim <= 2 and a.nbytes <= 1000 for a in held)
    # Each frame is drawn afresh from its step's world, equal every time.
    np.testing.assert_array_equal(episode.steps[7].frame, episode.steps[7].frame)


def test_a_replay_larger_than_its_bounds_is_refused_before_the_first_step(
    modules5, monkeypatch
):
    import modarb.replay.record as record

    with pytest.raises(ValueError) as big:
        check_settings(size=100)  # 1000 steps of 5,764,801 pixels
    assert str(big.value) == (
        "max_steps: a 100 x 100 replay's frames have 5,764,801 pixels each, so at most 33 "
        "steps fit in 200,000,000 pixels (got 1,000); choose a smaller size or max_steps"
    )
    monkeypatch.setattr(record, "MAX_RECORDS", 100)
    played = []
    monkeypatch.setattr(record.PredatorPrizeEnv, "step", lambda *a: played.append(a))
    with pytest.raises(ValueError, match=r"^max_steps: a replay records every module instance"):
        record_episode(modules5, size=5, max_steps=50)
    assert played == []
