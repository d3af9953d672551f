"""Demonstrations recorded by the compiled engine, by the env with a modular agent and by
``modarb demos``; class weights in the agent and the engine."""

import gymnasium as gym
import numpy as np
import pytest
from typer.testing import CliRunner

import modarb
from modarb.cli import app
from modarb.demos import load_demos, verify
from modarb.demos.format import from_table
from modarb.engine.demos import record_demos, record_demos_table

runner = CliRunner()
CW = {"prize": 1.0, "obstacle": 2.0, "predator": 0.5}


def agent_actions(modules, arbitrator, seed, rules="standard", **kw):
    env = gym.make("modarb/PredatorPrize-v0", p_obstacle=0.2, p_chase=0.5, rules=rules,
                   max_episode_steps=2000)  # fmt: skip
    agent = modarb.ModularAgent(modules, arbitrator, seed=seed, rules=rules, **kw)
    obs, _ = env.reset(seed=seed)
    actions = []
    while True:
        a = agent.act(obs)
        actions.append(a)
        obs, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            return np.array(actions)


@pytest.mark.parametrize("rules", ["standard", "original"])
@pytest.mark.parametrize("arbitrator", ["combination", "selection", "voting"])
def test_engine_demos_are_the_agents_episodes(modules9, arbitrator, rules):
    eps = list(record_demos(modules9, arbitrator, np.arange(4), p_obstacle=0.2, p_chase=0.5,
                            rules=rules, class_weights=CW))  # fmt: skip
    for seed, ep in enumerate(eps):
        assert ep.settings.seed == seed and ep.settings.agent_seed == seed
        assert ep.settings.class_weights == CW and ep.settings.world.rules.name == rules
        assert np.array_equal(ep.action, agent_actions(modules9, arbitrator, seed, rules,
                                                       class_weights=CW))  # fmt: skip


def test_engine_demos_replay_exactly_and_pass_the_checks(modules9):
    table = record_demos_table(modules9, "combination", np.arange(200), p_obstacle=0.3,
                               p_chase=0.8)  # fmt: skip
    demos = from_table(table)
    assert demos.n_episodes == 200 and verify(demos) == len(demos) == table.num_rows
    results = modarb.engine.run_trials(modules9, "combination", np.arange(200), 0.3, 0.8)
    lengths = np.diff(demos.starts)
    assert np.array_equal(lengths, results.steps)
    ends = demos.starts[1:] - 1
    assert np.array_equal(demos.success[ends], results.success)
    sums = np.add.reduceat(demos.reward, demos.starts[:-1])
    assert np.allclose(sums, results.cum_reward)


def test_class_weights_scale_each_class_in_the_combined_sum(modules9):
    env = gym.make("modarb/PredatorPrize-v0", p_obstacle=0.3, p_chase=0.5)
    obs, _ = env.reset(seed=5)
    plain = modarb.ModularAgent(modules9, "combination", seed=1).explain(obs)
    weighted = modarb.ModularAgent(modules9, "combination", seed=1, class_weights=CW).explain(obs)
    expected = sum(CW[i.cls] * i.q for i in plain.instances)
    assert np.allclose(weighted.totals, expected)
    assert modules9.weighted({"prize": 1}) is modules9 and modules9.weighted(None) is modules9
    assert np.array_equal(modules9.weighted(CW).tables["obstacle"], 2 * modules9.tables["obstacle"])


@pytest.mark.parametrize(
    "cw, message",
    [({"prizes": 1}, "not a module class"), ({"prize": -1}, r"class_weights\[prize\]"),
     ({"prize": float("nan")}, "finite"), ({"prize": "a"}, "number")],
)  # fmt: skip
def test_bad_class_weights_are_refused_naming_the_class(modules9, cw, message):
    with pytest.raises(ValueError, match=message):
        modarb.ModularAgent(modules9, "combination", class_weights=cw)
    with pytest.raises(ValueError, match=message):
        modarb.engine.run_trials(modules9, "combination", [0], 0.1, 0.5, class_weights=cw)


def test_cli_records_appends_and_refuses(modules9, tmp_path):
    mods = str(modules9.save(tmp_path / "m.npz"))
    out = tmp_path / "d.parquet"
    base = ["demos", "--modules", mods, "--out", str(out)]
    res = runner.invoke(app, [*base, "--episodes", "30", "--class-weights", "prize=1,obstacle=2,predator=0.5"])
    assert res.exit_code == 0, res.output
    demos = load_demos(out)
    assert demos.n_episodes == 30 and demos.settings[0].class_weights == CW
    assert [s.seed for s in demos.settings] == list(range(30))
    again = runner.invoke(app, [*base, "--episodes", "5"])
    assert again.exit_code == 2 and "pass --append" in again.output
    res = runner.invoke(app, [*base, "--episodes", "5", "--append", "--arbitrator", "voting"])
    assert res.exit_code == 0, res.output
    demos = load_demos(out)
    assert demos.n_episodes == 35 and verify(demos) == len(demos)
    assert demos.settings[34].policy == "voting"
    assert [s.seed for s in demos.settings] == list(range(35))  # episode k plays seed 0 + k
    for args, message in [
        (["--class-weights", "prize=x"], "--class-weights"),
        (["--class-weights", "food=1"], "not a module class"),
        (["--episodes", "0"], "--episodes"),
        (["--p-obstacle", "2"], "--p-obstacle"),
        (["--tau", "-1"], "tau"),
    ]:
        res = runner.invoke(app, ["demos", "--modules", mods, "--out", str(tmp_path / "x.parquet"), *args])
        assert res.exit_code == 2 and message in res.output, (args, res.output)
        assert not (tmp_path / "x.parquet").exists()


def test_cli_append_continues_the_seeds_as_one_recording(modules9, tmp_path):
    mods = str(modules9.save(tmp_path / "m.npz"))
    base = ["demos", "--modules", mods, "--episodes", "5"]
    whole, parts = tmp_path / "whole.parquet", tmp_path / "parts.parquet"
    assert runner.invoke(app, ["demos", "--modules", mods, "--episodes", "10", "--out",
                               str(whole)]).exit_code == 0  # fmt: skip
    assert runner.invoke(app, [*base, "--out", str(parts)]).exit_code == 0
    res = runner.invoke(app, [*base, "--out", str(parts), "--append"])
    assert res.exit_code == 0, res.output
    assert "(10 episodes," in res.output
    a, b = load_demos(whole), load_demos(parts)
    assert [s.seed for s in b.settings] == list(range(10))
    assert a.table.equals(b.table)
    # A --seed that would play the file's episodes again is refused in one line.
    late = tmp_path / "late.parquet"
    assert runner.invoke(app, [*base, "--seed", "5", "--out", str(late)]).exit_code == 0
    res = runner.invoke(app, [*base, "--out", str(late), "--append"])
    assert res.exit_code == 2, res.output
    assert "episode 0 already plays seed 5" in res.output and len(res.output.splitlines()) == 1
    assert load_demos(late).n_episodes == 5
    # Another policy on those seeds is a new episode, not a repeat.
    res = runner.invoke(app, [*base, "--out", str(late), "--append", "--arbitrator", "voting"])
    assert res.exit_code == 0, res.output
    assert [s.seed for s in load_demos(late).settings] == [5, 6, 7, 8, 9] * 2


def test_cli_names_the_baseline_option_in_its_errors(tmp_path):
    (tmp_path / "ppo").mkdir()
    args = ["demos", "--baseline", str(tmp_path / "ppo"), "--episodes", "5", "--out",
            str(tmp_path / "ppo.parquet")]  # fmt: skip
    res = runner.invoke(app, args)
    assert res.exit_code == 2
    assert res.output.startswith("error: --baseline: '")
    assert "not a baseline run folder" in res.output
    res = runner.invoke(app, [*args, "--baseline-policy", "best"])
    assert res.exit_code == 2 and res.output.startswith("error: --baseline-policy must be one of")


def test_cli_records_a_python_plugin_through_the_env(modules9, tmp_path):
    from tests.arbitration import least_worst

    try:
        mods = str(modules9.save(tmp_path / "m.npz"))
        out = tmp_path / "p.parquet"
        res = runner.invoke(app, ["demos", "--modules", mods, "--out", str(out), "--episodes", "4",
                                  "--plugin", least_worst.__file__, "--arbitrator", "python-vote"])  # fmt: skip
        assert res.exit_code == 0, res.output
        demos = load_demos(out)
        assert {s.source for s in demos.settings} == {"plugin"} and verify(demos) == len(demos)
        assert np.array_equal(demos.episode(2).action, agent_actions(modules9, "python-vote", 2))
    finally:
        least_worst.forget()


def test_replay_shows_a_recorded_episode_checked_against_its_replay(modules9, tmp_path):
    mods = str(modules9.save(tmp_path / "m.npz"))
    out = tmp_path / "d.parquet"
    assert runner.invoke(app, ["demos", "--modules", mods, "--out", str(out), "--episodes", "3",
                               "--class-weights", "obstacle=2"]).exit_code == 0  # fmt: skip
    from modarb.replay import episode_from_demos

    recorded = load_demos(out).episode(1)
    episode = episode_from_demos(recorded, modules9)
    assert episode.n_steps == recorded.n_steps and episode.outcome == recorded.outcome
    # The recorded arbitrator's own advice, with the recording's class weights, is its action.
    assert [s.explanation.action for s in episode.steps[:-1]] == list(recorded.action)
    assert all(s.explanation.reason.startswith("recorded") for s in episode.steps[:-1])
    res = runner.invoke(app, ["replay", "--demos", str(out), "--episode", "1", "--modules", mods,
                              "--out", str(tmp_path / "r.html")])  # fmt: skip
    assert res.exit_code == 0, res.output
    assert (tmp_path / "r.html").stat().st_size > 1000
    res = runner.invoke(app, ["replay", "--demos", str(out), "--episode", "9"])
    assert res.exit_code == 2 and "--episode must be in 0..2" in res.output
