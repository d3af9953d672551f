"""A play session without a browser: the env stepped by the rules core, the recording,
the advice (explain's numbers), the handed steps and the scoreboard."""

import gymnasium as gym
import numpy as np
import pytest

from modarb.arbitration.agent import ModularAgent
from modarb.demos import DemosError, load_demos, verify
from modarb.env import ENV_ID
from modarb.play import PlaySession, PlaySettings, arbitrator_result
from modarb.replay.page import explanation_data, frame_uri

SETTINGS = PlaySettings(episodes=2, seed=4, size=5, max_steps=30)


def env_of(settings, seed):
    env = gym.make(ENV_ID, size=settings.size, max_steps=settings.max_steps,
                   render_mode="rgb_array").unwrapped  # fmt: skip
    obs, info = env.reset(seed=seed)
    return env, obs


def play_out(session, actions):
    """Press ``actions`` until the episode ends; returns the actions taken."""
    taken = []
    for a in actions:
        if session.done:
            break
        session.move(a)
        taken.append(a)
    return taken


def test_moves_step_the_env_as_gymnasium_does(modules5, tmp_path):
    session = PlaySession(SETTINGS, modules5)
    env, obs = env_of(SETTINGS, 4)
    total = 0.0
    for a in [3, 3, 1, 2, 0, 1, 1, 3]:
        if session.done:
            break
        s = session.move(a)
        obs, r, term, trunc, info = env.step(a)
        total += r
        assert np.array_equal(session.obs, obs)
        assert (s["step"], s["reward"], s["collected"], s["done"]) == (
            info["steps"], total, info["collected"], term or trunc)
        assert s["prizes_left"] == info["n_prizes"] - info["collected"]
        assert s["frame"] == frame_uri(env.render())
    session.close()


def test_recorded_episodes_replay_exactly_with_who_chose_and_what_was_shown(modules5, tmp_path):
    path = tmp_path / "me.parquet"
    session = PlaySession(SETTINGS, modules5, record=path)
    session.show_advice(True)
    session.move(3)
    session.hand("voting")
    session.show_advice(False)
    first = [3, "voting", *play_out(session, [1, 2, 0] * 20)]
    assert session.done
    session.next_episode()
    session.move(2)  # left unfinished
    note = session.close()
    assert note is not None and "episode 2 of 2 (seed 5)" in note and "not recorded" in note
    demos = load_demos(path)
    assert demos.n_episodes == 1 and verify(demos) == len(demos)
    ep = demos.episode(0)
    assert ep.settings.source == "person" and ep.settings.seed == 4
    assert ep.settings.modules == modules5.checksum and ep.settings.agent_seed == 4
    assert ep.actor == ("person", "voting", *["person"] * (len(first) - 2))
    assert list(ep.advice_shown) == [True, True, *[False] * (len(first) - 2)]
    assert [int(a) for a in ep.action[:1]] == [3] and list(ep.action[2:]) == first[2:]
    # The handed step is the voting agent's own choice from that state.
    env, obs = env_of(SETTINGS, 4)
    obs, *_ = env.step(3)
    assert ep.action[1] == ModularAgent(modules5, arbitrator="voting", seed=4).act(obs)


def test_advice_is_each_arbitrators_explain_now(modules5):
    session = PlaySession(SETTINGS, modules5)
    assert "advice" not in session.state()
    session.move(1)
    s = session.show_advice(True)
    env, obs = env_of(SETTINGS, 4)
    obs, *_ = env.step(1)
    assert [r["name"] for r in s["advice"]] == list(session.arbitrators)
    assert "w-learning" not in session.arbitrators  # these modules have no learned W
    for rec in s["advice"]:
        exp = ModularAgent(modules5, arbitrator=rec["name"], seed=4).explain(obs)
        want = explanation_data(exp, list(modules5.names))
        assert {k: v for k, v in rec.items() if k != "name"} == want
    session.close()


def test_the_scoreboard_pairs_each_arbitrator_on_the_same_map(modules5):
    session = PlaySession(SETTINGS, modules5)
    play_out(session, [0, 2] * 20)
    s = session.state()
    [row] = s["results"]
    assert row["seed"] == 4 and row["person"]["steps"] == s["step"]
    for name in session.arbitrators:
        env, obs = env_of(SETTINGS, 4)
        agent = ModularAgent(modules5, arbitrator=name, seed=4)
        total, done = 0.0, False
        while not done:
            obs, r, term, trunc, info = env.step(agent.act(obs))
            total += r
            done = term or trunc
        assert row["arbitrators"][name]["steps"] == info["steps"]
        assert row["arbitrators"][name]["reward"] == total
        assert arbitrator_result(SETTINGS, modules5, name, 4).reward == total
    session.close()


def test_requests_out_of_turn_and_bad_values_are_refused(modules5, tmp_path):
    session = PlaySession(SETTINGS, modules5, record=tmp_path / "a.parquet")
    for call, arg, match in [
        (session.move, 4, "action must be an integer 0..3"),
        (session.move, True, "action must be"),
        (session.move, "up", "action must be"),
        (session.hand, "nobody", "arbitrator must be one of"),
        (session.show_advice, "yes", "show must be true or false"),
    ]:
        with pytest.raises(ValueError, match=match):
            call(arg)
    with pytest.raises(ValueError, match="still being played"):
        session.next_episode()
    play_out(session, [0] * 40)
    with pytest.raises(ValueError, match="has ended"):
        session.move(0)
    with pytest.raises(DemosError, match="another recording session"):
        PlaySession(SETTINGS, modules5, record=tmp_path / "a.parquet")
    session.close()
    with pytest.raises(ValueError, match="session has ended"):
        session.move(0)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"episodes": 0}, "episodes must be an integer from 1"),
        ({"seed": -1}, "seed"),
        ({"size": 2}, "size"),
        ({"rules": "odd"}, "rules must be one of"),
        ({"arbitrator": "nope"}, "arbitrator must be one of"),
        ({"p_chase": 2.0}, "p_chase"),
    ],
)
def test_bad_settings_name_the_field(kwargs, match):
    with pytest.raises(ValueError, match=match):
        PlaySettings(**kwargs)


def test_w_learning_advises_only_with_learned_w(modules5):
    with pytest.raises(ValueError, match="learned W"):
        PlaySession(PlaySettings(size=5, arbitrator="w-learning"), modules5)


def test_class_weights_weigh_the_advice_and_the_scoreboard_and_are_recorded(modules5, tmp_path):
    weights = {"obstacle": 2.0, "predator": 0.5}
    session = PlaySession(SETTINGS, modules5, record=tmp_path / "w.parquet", class_weights=weights)
    s = session.show_advice(True)
    env, obs = env_of(SETTINGS, 4)
    for rec in s["advice"]:
        agent = ModularAgent(modules5, arbitrator=rec["name"], seed=4, class_weights=weights)
        assert rec["inst"] == explanation_data(agent.explain(obs), list(modules5.names))["inst"]
    play_out(session, [0, 2] * 20)
    row = session.state()["results"][0]
    for name in session.arbitrators:
        r = arbitrator_result(SETTINGS, modules5, name, 4, weights)
        assert row["arbitrators"][name] == r.row()
    session.close()
    ep = load_demos(tmp_path / "w.parquet").episode(0)
    assert ep.settings.class_weights == weights
    with pytest.raises(ValueError, match="not a module class"):
        PlaySession(SETTINGS, modules5, class_weights={"food": 1.0})


def test_a_plugin_arbitrator_advises_takes_handed_steps_and_is_scored(modules5, tmp_path):
    from modarb.arbitration import register, unregister

    def rightmost(q, w, n, tau, rng, scores):
        """Always Right (a plain-Python decision)."""
        for a in range(4):
            scores[a] = 1.0 if a == 3 else 0.0
        return 3

    register("always-right", rightmost, summary="always moves right")
    try:
        session = PlaySession(SETTINGS, modules5, record=tmp_path / "p.parquet")
        assert session.arbitrators[-1] == "always-right"
        s = session.show_advice(True)
        assert [r["a"] for r in s["advice"] if r["name"] == "always-right"] == [3]
        session.hand("always-right")
        play_out(session, [0, 2] * 20)
        row = session.state()["results"][0]
        assert row["arbitrators"]["always-right"] == arbitrator_result(
            SETTINGS, modules5, "always-right", 4).row()  # fmt: skip
        session.close()
        ep = load_demos(tmp_path / "p.parquet").episode(0)
        assert ep.actor[0] == "always-right" and ep.action[0] == 3
    finally:
        unregister("always-right")


def test_a_failed_write_keeps_the_episode_says_so_and_the_next_write_has_it(
    modules5, tmp_path, monkeypatch
):
    import errno

    import modarb.demos.format as fmt

    real = fmt.write_table
    calls = {"n": 0}

    def full_once(path, table):
        calls["n"] += 1
        if calls["n"] == 1:
            raise OSError(errno.ENOSPC, "No space left on device")
        real(path, table)

    monkeypatch.setattr(fmt, "write_table", full_once)
    path = tmp_path / "full.parquet"
    session = PlaySession(SETTINGS, modules5, record=path)
    first = play_out(session, [0, 2] * 20)
    s = session.state()
    assert s["done"] and s["recorded"] == 0 and not path.exists()
    assert "No space left on device" in s["write_error"] and "kept" in s["write_error"]
    session.next_episode()
    second = play_out(session, [1, 3] * 20)
    s = session.state()
    assert s["write_error"] is None and s["recorded"] == 2
    session.close()
    demos = load_demos(path)
    assert demos.n_episodes == 2 and verify(demos) == len(first) + len(second)


def test_a_recorded_session_is_shown_by_modarb_replay_demos(modules5, tmp_path):
    from typer.testing import CliRunner

    from modarb.cli import app

    path = tmp_path / "me.parquet"
    session = PlaySession(SETTINGS, modules5, record=path)
    session.hand("selection")
    play_out(session, [3, 1] * 20)
    steps = session.step
    session.close()
    result = CliRunner().invoke(
        app, ["replay", "--demos", str(path), "--out", str(tmp_path / "ep.html")]
    )
    assert result.exit_code == 0, result.output
    assert f"after {steps} steps" in result.output and (tmp_path / "ep.html").exists()


def test_the_arbitrators_games_run_ahead_one_map_at_most_and_stop_with_the_session(modules5):
    session = PlaySession(PlaySettings(episodes=4, seed=0, size=5, max_steps=30), modules5)
    with session._ahead:
        assert session._ahead.wait_for(lambda: 1 in session._scores, timeout=60)
    session._scorer.join(0.5)
    assert session._scorer.is_alive() and sorted(session._scores) == [0, 1]
    session.close()
    session._scorer.join(30)
    assert not session._scorer.is_alive() and sorted(session._scores) == [0, 1]


def test_a_closed_session_lets_go_of_its_file(modules5, tmp_path):
    path = tmp_path / "again.parquet"
    session = PlaySession(SETTINGS, modules5, record=path)
    play_out(session, [0, 2] * 20)
    session.close()
    again = PlaySession(SETTINGS, modules5, record=path)  # appends to the file
    play_out(again, [1, 3] * 20)
    again.close()
    assert load_demos(path).n_episodes == 2


@pytest.mark.slow
def test_a_recorded_session_feeds_the_fit_of_module_weights(modules5, tmp_path):
    import json

    from typer.testing import CliRunner

    from modarb.cli import app

    path = tmp_path / "me.parquet"
    session = PlaySession(PlaySettings(episodes=2, seed=4, size=5, max_steps=30), modules5,
                          record=path)  # fmt: skip
    play_out(session, [3, 1, 2] * 20)
    session.next_episode()
    play_out(session, [0, 2, 1] * 20)
    session.close()
    mods = modules5.save(tmp_path / "m.npz")
    result = CliRunner().invoke(app, ["irl", str(path), "--modules", str(mods), "--bootstrap",
                                      "0", "--folds", "0", "--out", str(tmp_path / "irl")])  # fmt: skip
    assert result.exit_code == 0, result.output
    assert f"{len(load_demos(path))} decisions (2 episodes)" in result.output
    assert json.loads((tmp_path / "irl" / "irl.json").read_text())


def test_a_fixed_layout_is_played_and_recorded_for_every_map(modules5, tmp_path):
    layout = "X....\n.#*..\n..A..\n..*#.\n....*"
    settings = PlaySettings(episodes=2, seed=7, layout=layout, max_steps=20, p_chase=0.5)
    path = tmp_path / "layout.parquet"
    session = PlaySession(settings, modules5, record=path)
    assert session.base.size == 5 and session.state()["n_prizes"] == 3
    play_out(session, [3, 1, 2, 0] * 10)
    session.next_episode()
    assert session.state()["n_prizes"] == 3  # the same map again, seed 8's predator
    play_out(session, [2, 0, 3, 1] * 10)
    session.close()
    demos = load_demos(path)
    assert demos.n_episodes == 2 and verify(demos) == len(demos)
    assert [demos.episode(e).settings.seed for e in range(2)] == [7, 8]
    assert all(demos.episode(e).settings.layout == layout for e in range(2))
