"""The replay page in a real headless Chromium: slider, play/pause, highlight, screenshot.

Needs the ``playwright`` package and a Chromium binary (the ``chromium_browser`` fixture of
tests/conftest.py: Debian's ``chromium``; Playwright's own browser download is not used).
Without them the test skips with the reason, unless ``MODARB_REQUIRE_BROWSER=1`` (set by
CI), where it fails. The fast loop moves the slider (the first test); the others are slow runs.
"""

import io

import numpy as np
import pytest
from PIL import Image

from modarb.domain.rules import ACTION_NAMES
from modarb.replay import write_html
from modarb.replay.video import DECIDER_RGB


@pytest.fixture(scope="module")
def page(episode, tmp_path_factory, chromium_browser):
    path = write_html(episode, tmp_path_factory.mktemp("page") / "replay.html")
    pg = chromium_browser.new_page(viewport={"width": 1300, "height": 900})
    errors: list[str] = []
    pg.on("pageerror", lambda e: errors.append(str(e)))
    pg.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    pg.goto(path.as_uri())
    pg.errors = errors
    yield pg
    pg.close()


def _decider_cell(pg) -> tuple[int, int]:
    rects = pg.locator("#overlay rect.decider")
    assert rects.count() == 1
    return int(rects.get_attribute("data-row")), int(rects.get_attribute("data-col"))


def _green_share(shot: np.ndarray, pg, episode, cell: tuple[int, int]) -> float:
    """Share of the pixels on the top border of ``cell`` in the screenshot that are the
    decider's green."""
    box = pg.locator("#board").bounding_box()
    scale = box["width"] / episode.steps[0].frame.shape[1]
    r, c = cell
    y = round(box["y"] + (r * episode.cell + 2.5) * scale)
    x0 = round(box["x"] + (c * episode.cell + 4) * scale)
    x1 = round(box["x"] + ((c + 1) * episode.cell - 3) * scale)
    line = shot[y, x0:x1].astype(int)
    return float((np.abs(line - DECIDER_RGB).max(axis=1) < 40).mean())


def test_slider_moves_the_step_and_the_highlight_follows_explain(page, episode, fresh):
    pg = page
    assert pg.inner_text("#counter") == f"step 0 / {episode.n_steps}"
    exp0 = fresh[0][1]
    first = exp0.instances[exp0.decider].position
    assert _decider_cell(pg) == first
    # A step whose decider sits elsewhere, so the highlight must move.
    cells = [exp.instances[exp.decider].position for _, exp, _ in fresh]
    k = next(t for t in range(1, len(fresh)) if cells[t] != first)
    pg.focus("#step")
    for _ in range(k):
        pg.keyboard.press("ArrowRight")
    assert pg.inner_text("#counter") == f"step {k} / {episode.n_steps}"
    exp = fresh[k][1]
    named = exp.instances[exp.decider]
    assert _decider_cell(pg) == named.position
    assert pg.inner_text("#reason") == f"{ACTION_NAMES[exp.action]}: {exp.reason}"
    assert f"{named.cls} at {named.position}" in exp.reason
    row = pg.locator("#instances tbody tr.decider")
    assert row.count() == 1
    cells = row.locator("td").all_inner_texts()
    assert cells[:3] == [named.cls, str(named.position), str(named.offset)]
    assert cells[3:7] == [f"{v:.2f}" for v in named.q]
    assert cells[7] == f"{named.weight:.2f}" and cells[8] == ACTION_NAMES[named.vote]
    assert pg.inner_text("#status").startswith(f"reward so far {fresh[k][2]:+g} · prizes")
    # What a person sees: the screenshot has the green outline on the decider's cell only.
    shot = np.asarray(Image.open(io.BytesIO(pg.screenshot(full_page=True))).convert("RGB"))
    assert _green_share(shot, pg, episode, named.position) > 0.8
    assert _green_share(shot, pg, episode, first) < 0.2
    assert not pg.errors


@pytest.mark.slow
def test_play_advances_and_pause_stops(page, episode):
    pg = page
    pg.locator("#step").fill("2")
    assert pg.inner_text("#counter") == f"step 2 / {episode.n_steps}"
    pg.click("#play")
    assert pg.inner_text("#play") == "Pause"
    pg.wait_for_function(
        f"document.getElementById('counter').textContent !== 'step 2 / {episode.n_steps}'"
    )
    pg.click("#play")
    assert pg.inner_text("#play") == "Play"
    stopped = pg.inner_text("#counter")
    pg.wait_for_timeout(600)  # two frames' time: a stopped page does not move
    assert pg.inner_text("#counter") == stopped
    pg.locator("#step").fill(str(episode.n_steps))
    assert "episode has ended: truncated" in pg.inner_text("#reason")
    assert pg.locator("#overlay rect.decider").count() == 0
    assert not pg.errors


@pytest.mark.slow
def test_hidden_rows_are_the_instances_without_a_preference(page, episode):
    pg = page
    pg.locator("#step").fill("0")
    exp = episode.steps[0].explanation
    flat = [k for k, i in enumerate(exp.instances) if np.all(i.q == i.q[0])]
    assert flat  # far obstacles: all four Q-values 0
    shown = pg.locator("#instances tbody tr").count()
    assert shown == len(exp.instances) - len(flat) + (exp.decider in flat)
    assert pg.inner_text("#nflat") == str(len(flat))
    pg.check("#showall")
    assert pg.locator("#instances tbody tr").count() == len(exp.instances)
    pg.uncheck("#showall")


@pytest.mark.slow
def test_a_label_that_opens_a_comment_and_a_script_leaves_the_page_working(
    episode, tmp_path, chromium_browser
):
    """Text in the page's data (a plugin's label or reason) such as ``<!--<script>`` keeps
    the data's script element open past its end tag unless it is escaped for that context:
    the page's own script then never runs."""
    import dataclasses

    odd = "<!--<script>"
    first = episode.steps[0]
    said = dataclasses.replace(first.explanation, reason=f"{odd} chose it </script>")
    ep = dataclasses.replace(
        episode,
        arbitrator=odd,
        steps=(dataclasses.replace(first, explanation=said), *episode.steps[1:]),
    )
    path = write_html(ep, tmp_path / "odd.html")
    assert "<!--" not in path.read_text().split('id="replay-data">')[1].split("</script>")[0]
    pg = chromium_browser.new_page()
    errors: list[str] = []
    pg.on("pageerror", lambda e: errors.append(str(e)))
    pg.goto(path.as_uri())
    assert pg.inner_text("#counter") == f"step 0 / {ep.n_steps}"
    assert f"{odd} chose it </script>" in pg.inner_text("#reason")
    pg.locator("#step").fill("1")
    assert pg.inner_text("#counter") == f"step 1 / {ep.n_steps}"
    assert errors == []
    pg.close()
