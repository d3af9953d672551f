"""The play page in a real headless Chromium: keys move the agent through the server (the
page, the server's state and the recorded file agree with the env stepped by the same
actions), the advice shows explain's numbers, a closed page loses only its episode.

Needs Playwright and Debian's Chromium (the ``chromium_browser`` fixture of
tests/conftest.py): a skip without them, a failure under ``MODARB_REQUIRE_BROWSER=1`` (CI).
The fast loop drives the page with the keys (the first test); the others are slow runs.
"""

import gymnasium as gym
import numpy as np
import pytest

from modarb.arbitration.agent import ModularAgent
from modarb.demos import load_demos, verify
from modarb.domain.rules import ACTION_NAMES
from modarb.env import ENV_ID
from modarb.play import PlaySession, PlaySettings, arbitrator_result
from modarb.play.page import key_map
from modarb.replay.page import frame_uri

from .conftest import running

SEED = 0
SETTINGS = PlaySettings(episodes=2, seed=SEED)


@pytest.fixture
def served(modules9, tmp_path, chromium_browser):
    """``(page, running server, recording path)``: the page opened on a fresh session."""
    path = tmp_path / "me.parquet"
    with running(PlaySession(SETTINGS, modules9, record=path)) as run:
        pg = chromium_browser.new_page(viewport={"width": 1400, "height": 1000})
        errors: list[str] = []
        pg.on("pageerror", lambda e: errors.append(str(e)))
        pg.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        pg.goto(run.url)
        pg.errors = errors
        settle(pg)
        yield pg, run, path
        if not pg.is_closed():
            pg.close()


def settle(pg):
    """Wait until the page has its answer to every request it sent."""
    # Generous: the end of a map may wait for the scoreboard's games (their first compile).
    pg.wait_for_function(
        "() => window.playState !== null && document.body.dataset.busy === '0'", timeout=180_000
    )
    return pg.evaluate("window.playState")


def fresh_env(seed=SEED):
    env = gym.make(ENV_ID, render_mode="rgb_array").unwrapped
    obs, info = env.reset(seed=seed)
    return env, obs, info


def signed(v):
    return f"{v:+g}"


def press(pg, keys):
    """Press ``keys`` one by one (each answered before the next) until the episode ends;
    returns the actions the keys stand for."""
    actions = []
    for k in keys:
        if pg.evaluate("window.playState.done"):
            break
        pg.keyboard.press(k)
        settle(pg)
        actions.append(key_map()[k])
    return actions


def test_keys_move_the_agent_and_page_server_and_env_agree(served):
    pg, run, _ = served
    session = run.server.session
    keys = ["ArrowRight", "s", "ArrowLeft", "w", "d", "ArrowDown", "a", "ArrowUp"]
    actions = press(pg, keys)
    assert len(actions) >= 3
    env, obs, info = fresh_env()
    total = 0.0
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        total += r
    state = pg.evaluate("window.playState")
    assert state["step"] == session.step == info["steps"] == len(actions)
    assert np.array_equal(session.obs, obs)
    assert state["reward"] == total and state["collected"] == info["collected"]
    left = info["n_prizes"] - info["collected"]
    if not (term or trunc):
        assert pg.inner_text("#status") == (
            f"step {len(actions)} / 1000 · reward {signed(total)} · prizes left {left} of "
            f"{info['n_prizes']}"
        )
    assert pg.get_attribute("#frame", "src") == frame_uri(env.render())
    assert not pg.errors


@pytest.mark.slow
def test_the_advice_shows_explains_numbers_and_g_hands_one_step(served):
    pg, run, path = served
    press(pg, ["ArrowDown"])
    pg.keyboard.press("h")
    settle(pg)
    assert pg.is_visible("#advice") and pg.is_checked("#advice-toggle")
    env, obs, _ = fresh_env()
    obs, *_ = env.step(1)
    names = run.server.session.arbitrators
    verdicts = pg.locator("#verdicts tbody tr").all_inner_texts()
    assert len(verdicts) == len(names)
    for text, name in zip(verdicts, names, strict=True):
        exp = ModularAgent(run.server.session.modules, arbitrator=name, seed=SEED).explain(obs)
        assert text.split("\t") == [name, ACTION_NAMES[exp.action]]
    pg.select_option("#arbitrator", "selection")
    exp = ModularAgent(run.server.session.modules, arbitrator="selection", seed=SEED).explain(obs)
    named = exp.instances[exp.decider]
    assert pg.inner_text("#reason") == f"{ACTION_NAMES[exp.action]}: {exp.reason}"
    row = pg.locator("#instances tbody tr.decider")
    assert row.count() == 1
    cells = row.locator("td").all_inner_texts()
    assert cells[:3] == [named.cls, str(named.position), str(named.offset)]
    assert cells[3:7] == [f"{v:.2f}" for v in named.q]
    assert cells[7] == f"{named.weight:.2f}" and cells[8] == ACTION_NAMES[named.vote]
    totals = pg.locator("#totals td").all_inner_texts()
    assert totals[1:5] == [f"{v:.2f}" for v in exp.totals]
    rect = pg.locator("#overlay rect.decider")
    cell = (int(rect.get_attribute("data-row")), int(rect.get_attribute("data-col")))
    assert cell == named.position
    # "let the agent move": the step is selection's own choice, recorded as selection's.
    pg.keyboard.press("g")
    state = settle(pg)
    obs2, *_ = env.step(exp.action)
    assert state["step"] == 2 and np.array_equal(run.server.session.obs, obs2)
    pg.keyboard.press("h")
    settle(pg)
    assert not pg.is_visible("#advice")
    assert pg.locator("#overlay *").count() == 0
    # The scoreboard says how many steps of the map were handed to an arbitrator.
    press(pg, ["ArrowUp", "ArrowLeft"] * 60)
    state = pg.evaluate("window.playState")
    you = pg.locator("#scoreboard tbody tr").first.locator("td").nth(1).inner_text()
    assert you == f"{state['outcome']} · {state['step']} · {signed(state['reward'])} (1 handed)"
    assert not pg.errors


@pytest.mark.slow
def test_a_finished_episode_is_scored_recorded_and_survives_a_page_closed_mid_episode(served):
    pg, run, path = served
    session = run.server.session
    actions = press(pg, ["ArrowUp", "ArrowLeft"] * 60)
    state = pg.evaluate("window.playState")
    assert state["done"] and "Episode over" in pg.inner_text("#message")
    # The scoreboard: the person's result and each arbitrator's on the same map seed.
    rows = pg.locator("#scoreboard tbody tr")
    assert rows.count() == 1
    cells = rows.first.locator("td").all_inner_texts()
    assert cells[0] == str(SEED)
    assert cells[1] == f"{state['outcome']} · {state['step']} · {signed(state['reward'])}"
    for text, name in zip(cells[2:], session.arbitrators, strict=True):
        r = arbitrator_result(SETTINGS, session.modules, name, SEED)
        assert text == f"{r.outcome} · {r.steps} · {signed(r.reward)}"
    # The file holds the episode already, before the session ends.
    demos = load_demos(path)
    assert demos.n_episodes == 1 and verify(demos) == len(demos) == len(actions)
    ep = demos.episode(0)
    assert list(ep.action) == actions
    assert set(ep.actor) == {"person"} and not ep.advice_shown.any()
    env, obs, _ = fresh_env()  # every recorded row is the env's own, stepped afresh
    for t, a in enumerate(actions):
        assert tuple(np.argwhere(obs[0])[0]) == tuple(ep.agent[t])
        assert tuple(np.argwhere(obs[1])[0]) == tuple(ep.predator[t])
        obs, r, term, trunc, info = env.step(a)
        assert r == ep.reward[t] and (term or trunc) == (t == len(actions) - 1)
    assert ep.outcome == state["outcome"]
    # The next map, a few moves, and the page closed mid-episode.
    pg.keyboard.press("n")
    state = settle(pg)
    assert (state["episode"], state["seed"], state["step"]) == (1, SEED + 1, 0)
    assert pg.inner_text("#title").startswith("map 2 of 2 · seed 1")
    assert pg.inner_text("#unsaved") == ""  # nothing unsaved at the start of a map
    press(pg, ["ArrowRight", "ArrowDown"])
    assert "Closing this page now loses this episode's 2 steps only" in pg.inner_text("#unsaved")
    pg.close()
    run.server.shutdown()  # as Ctrl-C: serve() returns and closes the session
    for _ in range(100):
        if run.notes:
            break
        import time

        time.sleep(0.05)
    assert "episode 2 of 2 (seed 1) was left after 2 steps: not recorded" in run.notes[0]
    demos = load_demos(path)
    assert demos.n_episodes == 1 and verify(demos) == len(demos)
    assert list(demos.episode(0).action) == actions


@pytest.mark.slow
def test_the_command_serves_three_maps_played_with_the_arrow_keys_and_the_file_verifies(
    modules9, tmp_path, chromium_browser
):
    """``modarb play --human --episodes 3 --record me.parquet``, as a person runs it: the
    page played with the arrow keys to the end of every map, then Ctrl-C."""
    import signal

    from .test_server import _address, _cli

    mods = modules9.save(tmp_path / "m.npz")
    out = tmp_path / "me.parquet"
    proc = _cli("--modules", mods, "--episodes", "3", "--record", out)
    try:
        url = _address(proc)
        pg = chromium_browser.new_page()
        pg.goto(url)
        settle(pg)
        played = []
        for episode in range(3):
            played.append(press(pg, ["ArrowUp", "ArrowLeft", "ArrowDown", "ArrowRight"] * 40))
            state = pg.evaluate("window.playState")
            assert state["done"] and state["recorded"] == episode + 1
            if episode < 2:
                pg.keyboard.press("Enter")
                settle(pg)
        assert state["over"] and "the session is over" in pg.inner_text("#message")
        assert pg.locator("#scoreboard tbody tr").count() == 3
        pg.close()
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0 and "Traceback" not in stderr
    assert "3 episodes recorded in" in stdout and "not recorded" not in stdout
    demos = load_demos(out)
    assert demos.n_episodes == 3 and verify(demos) == len(demos) == sum(map(len, played))
    for e, actions in enumerate(played):
        ep = demos.episode(e)
        assert ep.settings.seed == e and list(ep.action) == actions


@pytest.mark.slow
def test_the_games_keys_work_while_the_drop_down_has_the_focus(served):
    pg, run, _ = served
    pg.focus("#arbitrator")
    pg.keyboard.press("g")  # a drop-down would jump to greatest-mass; here it hands a step
    state = settle(pg)
    assert pg.input_value("#arbitrator") == SETTINGS.arbitrator
    assert state["step"] == 1
    pg.focus("#arbitrator")
    pg.keyboard.press("ArrowDown")  # a move, not the next option
    state = settle(pg)
    assert pg.input_value("#arbitrator") == SETTINGS.arbitrator and state["step"] == 2
    session = run.server.session
    env, obs, _ = fresh_env()
    agent = ModularAgent(session.modules, arbitrator=SETTINGS.arbitrator, seed=SEED)
    obs, *_ = env.step(agent.act(obs))
    obs, *_ = env.step(1)
    assert np.array_equal(session.obs, obs)
    assert not pg.errors


@pytest.mark.slow
def test_the_address_opened_again_continues_the_episode(served, chromium_browser):
    pg, run, _ = served
    actions = press(pg, ["ArrowRight", "ArrowDown"])
    pg.close()
    again = chromium_browser.new_page()
    again.goto(run.url)
    state = settle(again)
    assert state["step"] == len(actions) == run.server.session.step
    assert again.inner_text("#status").startswith(f"step {len(actions)} / 1000")
    again.keyboard.press("a")
    assert settle(again)["step"] == len(actions) + 1
    again.close()
