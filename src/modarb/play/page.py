"""The page ``modarb play --human`` serves: the board, the status, the advice and the
scoreboard, drawn from the server's JSON.

The board and the advice are the replay page's own pieces (:mod:`modarb.replay.page`: the
frame is the env's ``rgb_array`` render, the overlay and the instances' table are drawn by
its script). The page holds no rule of the game: a key press is sent to the server, which
steps the env and answers with the new state. Element ids (the browser test reads them):
``#frame`` the board's image, ``#status`` the step, reward and prizes, ``#message``,
``#advice-toggle``, ``#arbitrator`` (the adviser shown and handed steps), ``#hand``,
``#next``, ``#verdicts`` (one row per arbitrator: what it would do now), ``#instances`` (the
chosen arbitrator's instances), ``#scoreboard``. ``document.body.dataset.busy`` counts the
requests in flight and ``window.playState`` holds the last state.
"""

from __future__ import annotations

import html
import json
from typing import Any

from modarb.domain.rules import ACTION_NAMES
from modarb.replay.page import fill_board, script_json

WASD = "wsad"
"""The letter keys of Up, Down, Left, Right (as the env's ``get_keys_to_action``)."""


def key_map() -> dict[str, int]:
    """DOM ``KeyboardEvent.key`` names to actions: the arrows and W A S D (either case)."""
    keys: dict[str, int] = {}
    for action, (name, letter) in enumerate(zip(ACTION_NAMES, WASD, strict=True)):
        keys[f"Arrow{name}"] = action
        keys[letter] = action
        keys[letter.upper()] = action
    return keys


def render_page(meta: dict[str, Any]) -> str:
    """The page's text for a session's :meth:`~modarb.play.session.PlaySession.meta`."""
    data = script_json({**meta, "keys": key_map()})
    record = meta.get("record")
    note = (
        f"Recording to {html.escape(str(record))}: each episode is written when it ends."
        if record
        else "Not recording (start with --record FILE to keep your episodes)."
    )
    return fill_board(_TEMPLATE, int(meta["side"])).replace("%DATA%", data).replace("%NOTE%", note)


_TEMPLATE = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<link rel="icon" href="data:,">
<title>modarb play</title>
<style>
  body { font: 14px/1.4 system-ui, sans-serif; margin: 16px; color: #222; }
  h1 { font-size: 18px; margin: 0 0 2px; }
  h2 { font-size: 15px; margin: 18px 0 6px; }
  #title { margin: 0 0 10px; color: #555; }
  .controls { display: flex; align-items: center; gap: 10px; margin: 0 0 10px; flex-wrap: wrap; }
  button, select { font: inherit; padding: 3px 10px; }
  main { display: flex; gap: 24px; align-items: flex-start; flex-wrap: wrap; }
  main > section:first-child { max-width: %BOARD%px; }
  #scoreboard td { white-space: nowrap; }
  #status { font-weight: 600; }
  #message { min-height: 1.4em; color: #92400e; }
  #verdicts tr { cursor: pointer; }
  #verdicts tr.picked td { background: #dcfce7; font-weight: 600; }
  #scoreboard td.success { color: #15803d; }
  #scoreboard td.captured { color: #b91c1c; }
%BOARD_STYLE%</style>
</head>
<body>
<h1>modarb play</h1>
<p id="title"></p>
<main>
  <section>
%BOARD_HTML%    <p id="status"></p>
    <p id="message"></p>
    <p class="legend">Keys: arrows or W A S D move; H shows or hides the advice; G lets the
      chosen arbitrator make one move; N or Enter starts the next map. Red dot: you;
      black: the predator; yellow: prizes; blue: obstacles (each step on one costs).</p>
    <p class="note">%NOTE%</p>
    <p class="note" id="unsaved"></p>
  </section>
  <section>
    <div class="controls">
      <label><input id="advice-toggle" type="checkbox"> show advice (H)</label>
      <select id="arbitrator" aria-label="arbitrator"></select>
      <button id="hand" type="button">let it move (G)</button>
      <button id="next" type="button" disabled>next map (N)</button>
    </div>
    <div id="advice" hidden>
      <table id="verdicts"><thead><tr><th class="l">arbitrator</th><th class="l">would move</th>
        </tr></thead><tbody></tbody></table>
      <p class="note">The chosen arbitrator's reasons and every module instance's Q values
        and weight:</p>
%ADVICE_HTML%    </div>
  </section>
</main>
<h2>Scoreboard: you and every arbitrator on the same maps</h2>
<table id="scoreboard"><thead></thead><tbody></tbody><tfoot></tfoot></table>
<script type="application/json" id="play-data">%DATA%</script>
<script>
"use strict";
const M = JSON.parse(document.getElementById("play-data").textContent);
const A = M.actions, CELL = M.cell, KEYS = M.keys;
const $ = (id) => document.getElementById(id);
const overlay = $("overlay");
const TOKEN = new URLSearchParams(location.search).get("token") || "";
%DRAW_SCRIPT%
function endedText(s) { return ""; }
let last = null, busy = 0, queue = Promise.resolve();
window.playState = null;
document.body.dataset.busy = "0";
M.arbitrators.forEach((n) => {
  const o = document.createElement("option");
  o.value = n; o.textContent = n;
  $("arbitrator").append(o);
});
$("arbitrator").value = M.arbitrator;

function send(path, body) {
  busy += 1;
  document.body.dataset.busy = String(busy);
  const init = {method: body === undefined ? "GET" : "POST",
    headers: {"X-Modarb-Token": TOKEN, "Content-Type": "application/json"}};
  if (body !== undefined) init.body = JSON.stringify(body);
  queue = queue.then(() => fetch(path, init).then(async (r) => {
    const j = await r.json();
    if (r.status === 409) return;  // a key pressed after the episode's end: nothing to do
    if (!r.ok) throw new Error(j.error || `HTTP ${r.status}`);
    draw(j);
  })).catch((err) => {
    const text = String(err && err.message || err);
    $("message").textContent = text.includes("fetch")
      ? "The server is not answering (stopped?): every finished episode is in the file."
      : text;
  }).finally(() => {
    busy -= 1;
    document.body.dataset.busy = String(busy);
  });
  return queue;
}
function outcomeText(s) {
  return `${s.outcome} after ${s.step} steps, reward ${signed(s.reward)}`;
}
function draw(s) {
  last = s;
  window.playState = s;
  $("frame").src = s.frame;
  $("title").textContent = `map ${s.episode + 1} of ${s.episodes} · seed ${s.seed} · `
    + `${M.size} x ${M.size}`;
  $("status").textContent = `step ${s.step} / ${s.max_steps} · reward ${signed(s.reward)} · `
    + `prizes left ${s.prizes_left} of ${s.n_prizes}`;
  let msg = "";
  if (s.over) msg = `Episode over: ${outcomeText(s)}. That was the last map: the session is over.`;
  else if (s.done) msg = `Episode over: ${outcomeText(s)}. Press N or Enter for the next map.`;
  if (s.write_error) msg = `${msg} Warning: ${s.write_error}.`;
  $("message").textContent = msg;
  // Said only while it is true: an episode begun and not finished is not in the file yet.
  $("unsaved").textContent = M.record && s.step > 0 && !s.done
    ? `Closing this page now loses this episode's ${s.step} steps only (reopen the address `
      + "while the server runs to finish it); the finished episodes are in the file."
    : "";
  $("next").disabled = !s.done || s.over;
  $("hand").disabled = s.done;
  $("advice-toggle").checked = s.advice_on;
  drawAdvice(s);
  drawScores(s);
}
function picked(s) {
  return s.advice ? s.advice.find((r) => r.name === $("arbitrator").value) : undefined;
}
function drawAdvice(s) {
  const show = s.advice !== undefined;
  $("advice").hidden = !show;
  hover = -1;
  if (!show) { overlay.replaceChildren(); return; }
  const body = document.querySelector("#verdicts tbody");
  body.replaceChildren();
  s.advice.forEach((r) => {
    const tr = document.createElement("tr");
    tr.dataset.name = r.name;
    if (r.name === $("arbitrator").value) tr.className = "picked";
    tr.append(td(r.name, "l"), td(A[r.a], "l"));
    tr.addEventListener("click", () => { $("arbitrator").value = r.name; drawAdvice(last); });
    body.append(tr);
  });
  const rec = picked(s);
  drawOverlay(rec);
  drawTable(rec);
}
function cell(res) { return `${res.outcome} · ${res.steps} · ${signed(res.reward)}`; }
function drawScores(s) {
  const head = document.querySelector("#scoreboard thead");
  const body = document.querySelector("#scoreboard tbody");
  const foot = document.querySelector("#scoreboard tfoot");
  const who = ["you", ...M.arbitrators];
  head.replaceChildren();
  const hr = document.createElement("tr");
  hr.append(td("map seed (outcome · steps · reward)", "l"));
  who.forEach((w) => {
    const th = document.createElement("th");
    th.textContent = w;
    hr.append(th);
  });
  head.append(hr);
  body.replaceChildren();
  foot.replaceChildren();
  if (!s.results.length) return;
  const sums = who.map(() => ({n: 0, reward: 0}));
  s.results.forEach((r) => {
    const tr = document.createElement("tr");
    tr.append(td(String(r.seed), "l"));
    [r.person, ...M.arbitrators.map((n) => r.arbitrators[n])].forEach((res, i) => {
      const handed = i === 0 && r.handed > 0 ? ` (${r.handed} handed)` : "";
      tr.append(td(cell(res) + handed, res.outcome));
      sums[i].n += res.outcome === "success" ? 1 : 0;
      sums[i].reward += res.reward;
    });
    body.append(tr);
  });
  const fr = document.createElement("tr");
  fr.append(td("successes · mean reward", "l"));
  sums.forEach((t) => fr.append(td(`${t.n}/${s.results.length} · `
    + `${(t.reward / s.results.length).toFixed(1)}`)));
  foot.append(fr);
}
function toggleAdvice() { if (last) send("/api/advice", {show: !last.advice_on}); }
function hand() { if (last && !last.done) send("/api/agent", {arbitrator: $("arbitrator").value}); }
function next() { if (last && last.done && !last.over) send("/api/next", {}); }
$("advice-toggle").addEventListener("click", (e) => {
  e.preventDefault();  // the server's answer sets the box
  if (last) send("/api/advice", {show: !last.advice_on});
});
$("arbitrator").addEventListener("change", () => {
  $("arbitrator").blur();
  if (last) drawAdvice(last);
});
$("hand").addEventListener("click", hand);
$("next").addEventListener("click", next);
$("showall").addEventListener("change", () => {
  if (last && last.advice) drawTable(picked(last));
});
const COMMANDS = {h: toggleAdvice, H: toggleAdvice, g: hand, G: hand, n: next, N: next,
  Enter: next};
document.addEventListener("keydown", (e) => {
  if (e.ctrlKey || e.metaKey || e.altKey) return;
  if (!(e.key in KEYS) && !(e.key in COMMANDS)) return;
  // The game's keys are the game's: not a scroll, nor a jump in the focused drop-down.
  e.preventDefault();
  if (e.target !== document.body && e.target.blur) e.target.blur();
  if (e.key in KEYS) { if (last && !last.done) send("/api/move", {action: KEYS[e.key]}); }
  else COMMANDS[e.key]();
});
window.addEventListener("beforeunload", (e) => {
  if (last && last.step > 0 && !last.done) { e.preventDefault(); e.returnValue = ""; }
});
send("/api/state");
</script>
</body>
</html>
"""
