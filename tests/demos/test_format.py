"""The demonstrations layout: written by the wrapper, read back, replayed exactly, refused
when broken."""

import gymnasium as gym
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

import modarb  # noqa: F401  (registers the env ids)
from modarb.demos import DemosError, DemoWriter, RecordDemos, load_demos, verify
from modarb.demos.format import SCHEMA, write_table
from modarb.demos.replay import replay_actions
from modarb.demos.wrapper import record_policy


def scripted(obs):
    """Move towards the nearest prize, row first (a deterministic policy)."""
    agent = np.argwhere(obs[0])[0]
    prizes = np.argwhere(obs[2])
    if len(prizes) == 0:
        return 0
    target = prizes[np.abs(prizes - agent).sum(axis=1).argmin()]
    if target[0] != agent[0]:
        return 0 if target[0] < agent[0] else 1
    return 2 if target[1] < agent[1] else 3


@pytest.fixture
def recorded(tmp_path):
    path = tmp_path / "d.parquet"
    env = RecordDemos(gym.make("modarb/PredatorPrize-v0", p_chase=0.5), path, policy="nearest")
    record_policy(env, scripted, range(6))
    env.close()
    return path


def test_wrapper_records_every_step_of_a_scripted_policy(recorded):
    demos = load_demos(recorded)
    assert demos.n_episodes == 6
    env = gym.make("modarb/PredatorPrize-v0", p_chase=0.5)
    for e, seed in enumerate(range(6)):
        ep = demos.episode(e)
        assert ep.settings.seed == seed and ep.settings.policy == "nearest"
        obs, _ = env.reset(seed=seed)
        total = 0.0
        for t in range(ep.n_steps):
            agent = np.argwhere(obs[0])[0]
            assert tuple(agent) == tuple(ep.agent[t])
            assert ep.action[t] == scripted(obs)
            obs, r, term, trunc, info = env.step(int(ep.action[t]))
            assert r == ep.reward[t]
            total += r
        assert term or trunc
        assert ep.outcome == ("success" if info["success"] else "captured" if info["captured"] else "truncated")


@pytest.mark.slow
def test_recorded_episodes_replay_exactly(recorded):
    demos = load_demos(recorded)
    assert verify(demos) == len(demos)
    ep = demos.episode(2)
    again = replay_actions(ep.settings, ep.action)
    for name in ("agent", "predator", "prize_cells", "reward", "terminated"):
        assert np.array_equal(getattr(ep, name), getattr(again, name))


def test_a_changed_action_is_caught_by_verify(recorded, tmp_path):
    table = pq.read_table(recorded)
    actions = table.column("action").to_numpy().copy()
    actions[3] = (actions[3] + 1) % 4
    broken = table.set_column(table.schema.get_field_index("action"), "action", pa.array(actions, pa.int8()))
    path = tmp_path / "b.parquet"
    write_table(path, broken)
    with pytest.raises(DemosError, match="episode 0"):
        verify(load_demos(path))


def test_appending_continues_the_numbering_and_a_second_writer_is_refused(recorded):
    with DemoWriter(recorded) as w:
        assert w.existing == 6
        with pytest.raises(DemosError, match="another recording session"):
            DemoWriter(recorded)
        ep = load_demos(recorded).episode(0)
        assert w.add(ep) == 6
    demos = load_demos(recorded)
    assert demos.n_episodes == 7 and verify(demos) == len(demos)


def _rewrite(src, dst, fn):
    write_table(dst, fn(pq.read_table(src)))


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda t: t.drop_columns(["action"]), "lacks the column"),
        (lambda t: t.slice(0, 0), "holds no decisions"),
        (lambda t: t.set_column(t.schema.get_field_index("action"), "action",
                                pa.array(np.full(t.num_rows, 7), pa.int8())), "out of range"),
        (lambda t: t.set_column(t.schema.get_field_index("agent_row"), "agent_row",
                                pa.array(np.full(t.num_rows, 40), pa.int16())), "cannot occur"),
        (lambda t: t.set_column(t.schema.get_field_index("size"), "size",
                                pa.array(np.arange(t.num_rows) % 3 + 9, pa.int16())), "changes within"),
        (lambda t: t.slice(0, 3), "unfinished"),
    ],
    ids=["missing-column", "empty", "action-range", "off-grid", "settings-change", "unfinished"],
)
def test_bad_files_are_refused_naming_the_file(recorded, tmp_path, change, message):
    path = tmp_path / "bad.parquet"
    if message == "lacks the column":
        pq.write_table(change(pq.read_table(recorded)).replace_schema_metadata(
            pq.read_table(recorded).schema.metadata), path)
    else:
        _rewrite(recorded, path, change)
    with pytest.raises(DemosError, match=message) as err:
        load_demos(path)
    assert str(path) in str(err.value)


def test_files_that_are_not_demonstrations_are_refused(tmp_path):
    empty = tmp_path / "empty.parquet"
    empty.write_bytes(b"")
    with pytest.raises(DemosError, match="empty"):
        load_demos(empty)
    text = tmp_path / "t.parquet"
    text.write_text("hello")
    with pytest.raises(DemosError, match="not a Parquet file"):
        load_demos(text)
    other = tmp_path / "o.parquet"
    pq.write_table(SCHEMA.empty_table(), other)
    with pytest.raises(DemosError, match="metadata"):
        load_demos(other)
