"""User arbitrators (modarb.arbitration.register): ModularAgent, the engine, sweeps, report."""

from pathlib import Path

import gymnasium as gym
import numba
import numpy as np
import pytest
from numba import njit

from modarb.arbitration import (
    ARBITRATORS,
    PLUGIN,
    ArbitratorFile,
    EngineCode,
    combination,
    display_name,
    get_arbitrator,
    load_plugins,
    negotiated_w,
    plugin_modules,
    register,
    selection,
    unregister,
    voting,
)
from modarb.arbitration.agent import ModularAgent
from modarb.domain.config import WorldConfig
from modarb.engine import record_trial, run_trials

PLUGIN_FILE = Path(__file__).with_name("least_worst.py")


@pytest.fixture(scope="module", autouse=True)
def least_worst():
    """The test plugin, imported (registering its arbitrators) for this module's tests only."""
    import importlib

    module = importlib.import_module(".least_worst", __package__)
    yield module
    module.forget()


WORLD = WorldConfig(p_obstacle=0.3, p_chase=0.8, max_steps=150)


def env_episode(modules, arbitrator, seed, world, tau=None):
    """Actions, cum_reward and steps of one env episode played by ModularAgent."""
    env = gym.make(
        "modarb/PredatorPrize-v0",
        p_obstacle=world.p_obstacle,
        p_chase=world.p_chase,
        max_steps=world.max_steps,
    ).unwrapped
    obs, _ = env.reset(seed=seed)
    agent = ModularAgent(modules, arbitrator=arbitrator, seed=seed, tau=tau)
    actions, cum = [], 0.0
    while True:
        a = agent.act(obs)
        actions.append(a)
        obs, r, term, trunc, info = env.step(a)
        cum += r
        if term or trunc:
            return np.array(actions), cum, info["steps"]


def test_builtin_files_satisfy_the_protocols():
    for name, arb in ARBITRATORS.items():
        if arb.builtin:
            assert arb.kind >= 0, name
    from modarb.arbitration import ALL

    assert all(isinstance(m, ArbitratorFile) for m in ALL)
    assert all(isinstance(m, EngineCode) for m in (combination, selection, voting, negotiated_w))


def test_registered_arbitrators_are_listed_after_the_builtins(least_worst):
    names = list(ARBITRATORS)
    assert names.index("least-worst") > names.index("w-learning")
    arb = get_arbitrator("least-worst")
    assert arb.kind == PLUGIN and not arb.builtin and arb.compiled
    assert arb.module == least_worst.__name__
    assert display_name("least-worst") == "Least Worst"
    assert display_name("square-vote") == "square-vote"
    assert not get_arbitrator("python-vote").compiled


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"name": "Bad Name"}, "name must be lower-case"),
        ({"name": "voting"}, "already built in"),
        ({"name": "least-worst"}, "already registered by module"),
        ({"decide": 3}, "decide must be a function"),
        ({"summary": " "}, "summary must be"),
        ({"weights": "w"}, "weights must be one of std, max_q, learned_w"),
        ({"colour": "teal"}, "colour must be"),
        ({"default_tau": -1.0}, "tau must be"),
    ],
)
def test_register_refuses_bad_input(least_worst, kwargs, match):
    args = {"name": "fresh", "decide": least_worst.python_vote, "summary": "x", **kwargs}
    name, decide = args.pop("name"), args.pop("decide")
    with pytest.raises(ValueError, match=match):
        register(name, decide, **args)
    assert "fresh" not in ARBITRATORS


def test_unregister_removes_a_user_arbitrator_only(least_worst):
    register("scratch", least_worst.python_vote, summary="a scratch entry")
    assert "scratch" in ARBITRATORS
    unregister("scratch")
    with pytest.raises(ValueError, match="arbitrator must be one of"):
        get_arbitrator("scratch")
    with pytest.raises(ValueError, match="built in"):
        unregister("voting")


def test_modular_agent_runs_a_plain_python_decision_and_the_engine_says_what_it_needs(
    modules9,
):
    env = gym.make("modarb/PredatorPrize-v0")
    obs, _ = env.reset(seed=2)
    agent = ModularAgent(modules9, arbitrator="python-vote", seed=2)
    trace = agent.explain(obs)
    assert trace.action == agent.act(obs)
    assert trace.totals_label == "scores" and trace.totals.sum() > 0
    with pytest.raises(ValueError, match=r"needs its decide to be a numba @njit function"):
        run_trials(modules9, "python-vote", [0])


def test_explanation_is_the_arbitrators_own(modules9):
    env = gym.make("modarb/PredatorPrize-v0")
    obs, _ = env.reset(seed=5)
    trace = ModularAgent(modules9, arbitrator="least-worst", seed=5).explain(obs)
    assert trace.totals_label == "-worst loss"
    # The scores are -max_i (max_b Q_i(b) - Q_i(a)), from the listed Q rows.
    q = np.array([i.q for i in trace.instances])
    expected = -(q.max(axis=1, keepdims=True) - q).max(axis=0)
    np.testing.assert_allclose(trace.totals, expected)
    assert trace.action in np.flatnonzero(expected == expected.max())
    assert f"loses more than {-expected[trace.action]:.3f}" in trace.reason
    assert all(i.vote is None for i in trace.instances)


@pytest.mark.parametrize(("arbitrator", "tau"), [("least-worst", None), ("square-vote", 0.5)])
def test_engine_plays_the_same_episodes_as_modular_agent(modules9, arbitrator, tau):
    seeds = np.arange(60)
    res = run_trials(modules9, arbitrator, seeds, world=WORLD, tau=tau)
    for s in seeds:
        actions, cum, steps = env_episode(modules9, arbitrator, int(s), WORLD, tau)
        rec = record_trial(modules9, arbitrator, int(s), world=WORLD, tau=tau)
        np.testing.assert_array_equal(rec[:, 0], actions)
        assert res.cum_reward[s] == cum and res.steps[s] == steps
    # Different seeds, different episodes; and not the built-in voting's.
    assert len(set(res.steps.tolist())) > 5
    vote = run_trials(modules9, "voting", seeds, world=WORLD)
    assert not np.array_equal(vote.steps, res.steps)


def test_engine_results_do_not_depend_on_threads_or_chunks(modules9):
    seeds = np.arange(300, 700)
    po = np.linspace(0, 0.5, len(seeds))
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = run_trials(modules9, "square-vote", seeds, po, 0.75, tau=1.0)
        numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
        two = run_trials(modules9, "square-vote", seeds, po, 0.75, tau=1.0)
    finally:
        numba.set_num_threads(before)
    part = run_trials(modules9, "square-vote", seeds[100:137], po[100:137], 0.75, tau=1.0)
    for name, col in one.columns().items():
        np.testing.assert_array_equal(col, two.columns()[name])
        np.testing.assert_array_equal(col[100:137], part.columns()[name])


def test_engine_refuses_a_decision_it_cannot_compile_before_running(modules9):
    @njit
    def returns_float(q, w, n, tau, rng, scores):
        return 0.5

    @njit
    def untypable(q, w, n, tau, rng, scores):
        return q.no_such_attribute

    register("float-action", returns_float, summary="returns a float")
    register("untypable", untypable, summary="does not compile")
    try:
        with pytest.raises(ValueError, match=r"must return an integer action \(int64\)"):
            run_trials(modules9, "float-action", [0])
        with pytest.raises(ValueError, match="does not compile for"):
            run_trials(modules9, "untypable", [0])
    finally:
        unregister("float-action")
        unregister("untypable")


def test_in_task_learning_refuses_user_arbitrators(modules9):
    from modarb.engine.intask import InTaskConfig, refine

    with pytest.raises(ValueError, match="in-task learning"):
        refine(modules9, "least-worst", InTaskConfig(episodes=1))


def test_plugins_load_by_module_name_or_file_and_name_their_failures(least_worst):
    assert load_plugins([least_worst.__name__]) == []  # imported already
    assert load_plugins([str(PLUGIN_FILE)]) == []  # the same file, by path
    with pytest.raises(ValueError, match="cannot import 'no_such_plugin_mod'"):
        load_plugins(["no_such_plugin_mod"])
    with pytest.raises(ValueError, match="no file"):
        load_plugins(["missing/plugin.py"])
    assert plugin_modules(["voting", "least-worst", "square-vote"]) == (least_worst.__name__,)


def test_an_arbitrator_registered_in_main_cannot_reach_worker_processes(
    least_worst, modules9, tmp_path
):
    from modarb.experiments import SweepConfig, run_sweep

    register(
        "in-main", least_worst.square_vote, summary="registered in a script", module="__main__"
    )
    try:
        for extra in ({"backend": "ray"}, {"workers": 2}):
            cfg = SweepConfig(arbitrators="in-main", maps=1, p_obstacle="0", p_chase="1", **extra)
            with pytest.raises(ValueError, match="registered in __main__"):
                run_sweep(cfg, modules9, tmp_path / "run")
            assert not (tmp_path / "run").exists()
    finally:
        unregister("in-main")


def test_report_names_and_colours_a_registered_arbitrator():
    from modarb.analysis.figures import colour

    order = ["combination", "square-vote", "least-worst", "voting"]
    assert colour("least-worst", order) == "#00a0a0"
    assert colour("combination", order) == "#1f4fd6"
    # Arbitrators without a colour of their own take the palette's in order.
    assert colour("square-vote", order) == "#2ca02c"


@pytest.mark.slow  # compiles the docs' plugin again each run (its file is new each time)
def test_the_docs_example_arbitrator_runs_as_written(modules9, tmp_path, monkeypatch, capsys):
    """docs/arbitrators.md's plugin file and its use, run as written (under another name, so
    as not to clash with the test plugin), give least_worst.py's trials."""
    import re
    import sys

    text = (Path(__file__).parents[2] / "docs" / "arbitrators.md").read_text()
    section = text[text.index("## Write your own arbitrator") :]
    plugin, use = re.findall(r"```python\n(.*?)```", section, re.S)[:2]
    (tmp_path / "doc_least_worst.py").write_text(plugin.replace('"least-worst"', '"doc-lw"'))
    monkeypatch.syspath_prepend(str(tmp_path))
    use = use.replace("import least_worst", "import doc_least_worst")
    use = use.replace('"least-worst"', '"doc-lw"').replace("np.arange(1000)", "np.arange(200)")
    use = use.replace("modarb.train_modules()", "MODULES")
    try:
        exec(compile(use, "arbitrators.md", "exec"), {"MODULES": modules9})
        assert re.fullmatch(r"success \d+\.\d%\n", capsys.readouterr().out)
        doc = run_trials(modules9, "doc-lw", np.arange(200), p_obstacle=0.2, p_chase=0.75)
        ours = run_trials(modules9, "least-worst", np.arange(200), p_obstacle=0.2, p_chase=0.75)
        for name, col in doc.columns().items():
            np.testing.assert_array_equal(col, ours.columns()[name])
        assert display_name("doc-lw") == "Least Worst"
    finally:
        if "doc-lw" in ARBITRATORS:
            unregister("doc-lw")
        sys.modules.pop("doc_least_worst", None)
