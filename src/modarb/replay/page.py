"""An episode as one self-contained HTML page: a step slider, play/pause, the map at that
step and, beside it, what every module instance argued and how the arbitrator combined it.

The page needs no server and no network: the frames are inline PNG data URIs (each distinct
frame once) and the record is inline JSON read by a short script. Open the file in any
browser (``file://`` works offline). Element ids the page keeps stable (its test reads
them): ``#step`` the slider, ``#play`` the button, ``#counter`` "step t / n", ``#reason``
the arbitrator's sentence, ``#instances`` the table (the decider's row has class
``decider``), ``#overlay`` the SVG over the map (the decider's outline is
``rect.decider`` with ``data-row``/``data-col``).

The board, the advice table and the script that draws one decision on them
(:data:`BOARD_HTML`, :data:`ADVICE_HTML`, :data:`DRAW_SCRIPT`, :func:`explanation_data`,
:func:`frame_uri`) are shared with the page ``modarb play --human`` serves, so that a
person playing sees the map and the advice drawn exactly as a replay draws them.
"""

from __future__ import annotations

import base64
import hashlib
import html
import io
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from modarb._atomic import atomic_write
from modarb.domain.rules import ACTION_NAMES
from modarb.arbitration.agent import Explanation
from modarb.replay.record import Episode
from modarb.replay.video import DECIDER_RGB, FPS

DIGITS = 6
"""Decimals kept of the Q-values, weights and totals in the page's data (it shows two, as
:meth:`~modarb.arbitration.agent.Explanation.format` does)."""


def frame_uri(frame: np.ndarray) -> str:
    """An ``rgb_array`` render as a PNG data URI (the page's ``<img>`` source)."""
    from PIL import Image

    buf = io.BytesIO()
    # A render holds six colours: a palette PNG of exactly those is exact, a fraction of the
    # RGB size, and four times quicker to make than Pillow's quantizer (a key press of
    # modarb play --human waits for it).
    key = (frame[..., 0].astype(np.uint32) << 16) | (frame[..., 1].astype(np.uint32) << 8)
    key |= frame[..., 2]
    colours, index = np.unique(key, return_inverse=True)
    if len(colours) <= 256:
        image = Image.fromarray(index.reshape(key.shape).astype(np.uint8), mode="P")
        palette = np.stack([colours >> 16, (colours >> 8) & 255, colours & 255], axis=1)
        image.putpalette(palette.astype(np.uint8).ravel().tolist())
    else:  # not a render of the grid world: keep it exact as RGB
        image = Image.fromarray(frame)
    image.save(buf, format="PNG")
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def _num(v: float) -> float:
    return round(float(v), DIGITS) + 0.0  # + 0.0: no '-0.0' in the data


def explanation_data(exp: Explanation, classes: list[str]) -> dict[str, Any]:
    """One decision's :class:`~modarb.arbitration.agent.Explanation` as the page's JSON:
    ``a`` the action, ``agent``, ``label``, ``totals``, ``reason``, ``d`` (``decider``) and
    ``inst``, one row per instance ``[class index, row, col, dr, dc, [Q Up, Down, Left,
    Right], weight, vote (-1: none), greedy actions as a bit mask]``; a class not yet in
    ``classes`` is appended to it."""
    rows = []
    for inst in exp.instances:
        if inst.cls not in classes:
            classes.append(inst.cls)
        rows.append(
            [
                classes.index(inst.cls),
                *inst.position,
                *inst.offset,
                [_num(v) for v in inst.q],
                _num(inst.weight),
                -1 if inst.vote is None else inst.vote,
                sum(1 << a for a in inst.greedy),
            ]
        )
    return {
        "a": exp.action,
        "agent": list(exp.agent),
        "label": exp.totals_label,
        "totals": [_num(v) for v in exp.totals],
        "reason": exp.reason,
        "d": exp.decider,
        "inst": rows,
    }


def page_data(ep: Episode) -> dict[str, Any]:
    """The JSON the page embeds: settings, the distinct frames and one record per step.

    Per step: ``f`` frame index, ``t`` step, ``r`` reward so far, ``c`` prizes collected,
    ``a`` action taken (``None`` at the last frame), and the fields of
    :func:`explanation_data` from the step's explanation.
    """
    frames: list[str] = []
    index: dict[bytes, int] = {}
    classes = list(ep.classes)
    steps = []
    for st in ep.steps:
        frame = st.frame  # drawn once here; only its digest is kept to find repeats
        key = hashlib.sha256(frame.tobytes()).digest()
        if key not in index:
            index[key] = len(frames)
            frames.append(frame_uri(frame))
        rec: dict[str, Any] = {"f": index[key], "t": st.step, "r": _num(st.reward)}
        rec["c"] = st.collected
        exp = st.explanation
        rec["a"] = None if exp is None else exp.action
        if exp is not None:
            rec.update(explanation_data(exp, classes))
        steps.append(rec)
    meta = {
        "title": ep.title(),
        "arbitrator": ep.arbitrator,
        "outcome": ep.outcome,
        "n_prizes": ep.n_prizes,
        "size": ep.size,
        "cell": ep.cell,
        "side": int(ep.steps[0].frame.shape[0]),
        "fps": FPS,
        "actions": list(ACTION_NAMES),
        "classes": classes,
    }
    return {"meta": meta, "frames": frames, "steps": steps}


def script_json(data: Any) -> str:
    """``data`` as JSON safe inside an HTML ``<script>`` element: ``<``, ``>`` and ``&``
    written as ``\\u003c``, ``\\u003e``, ``\\u0026`` (which only strings can hold, and
    ``JSON.parse`` reads back as they were), so no text in it (``</script>``, or ``<!--``
    with ``<script``, which keeps the element open past its end tag) changes the page."""
    text = json.dumps(data, separators=(",", ":"), allow_nan=False)
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def render_html(ep: Episode) -> str:
    """The page's text (see the module docstring)."""
    data = script_json(page_data(ep))
    page = fill_board(_TEMPLATE, int(ep.steps[0].frame.shape[0]))
    return page.replace("%TITLE%", html.escape(ep.title())).replace("%DATA%", data)


def write_html(ep: Episode, path: str | os.PathLike[str]) -> Path:
    """Write the page of ``ep`` to ``path`` (atomically)."""
    text = render_html(ep).encode("utf-8")
    return atomic_write(path, lambda fh: fh.write(text))


BOARD_STYLE = """  #board { position: relative; width: %BOARD%px; height: %BOARD%px; }
  #board img, #board svg { position: absolute; left: 0; top: 0; width: 100%; height: 100%; }
  #board img { image-rendering: pixelated; }
  #status { margin: 8px 0 4px; font-variant-numeric: tabular-nums; }
  .legend { color: #666; font-size: 12px; max-width: %BOARD%px; margin: 0; }
  .legend b { color: %GREEN%; }
  #reason { margin: 0 0 8px; padding: 6px 8px; background: #f3f4f6; border-radius: 4px; }
  table { border-collapse: collapse; font-variant-numeric: tabular-nums; }
  th, td { padding: 1px 7px; text-align: right; border-bottom: 1px solid #eee; }
  th { background: #fafafa; position: sticky; top: 0; }
  td.l, th.l { text-align: left; }
  td.g { font-weight: 700; }
  td.vfor { color: %GREEN%; font-weight: 700; }
  .chosen { background: #fff3c4; }
  tr.decider td { background: #dcfce7; box-shadow: inset 0 0 0 0 %GREEN%; }
  tr.decider td:first-child { border-left: 4px solid %GREEN%; }
  tr.hover td { background: #e0e7ff; }
  tfoot td { font-weight: 700; border-top: 2px solid #999; }
  .scroll { max-height: 560px; overflow-y: auto; }
  .note { color: #666; font-size: 12px; margin: 6px 0 0; }
"""
"""The CSS of the board and the advice table (``%GREEN%``: the decider's colour, ``%BOARD%``:
the board's side in pixels), shared by this page and ``modarb play --human``'s."""

BOARD_HTML = """    <div id="board">
      <img id="frame" alt="the grid world at this step">
      <svg id="overlay" xmlns="http://www.w3.org/2000/svg"></svg>
    </div>
"""
"""The board: the frame (``#frame``) under the SVG overlay (``#overlay``)."""

ADVICE_HTML = """    <p id="reason"></p>
    <div class="scroll">
    <table id="instances">
      <thead><tr><th class="l">class</th><th class="l">cell</th>
        <th class="l">relative state</th><th>Up</th><th>Down</th><th>Left</th><th>Right</th>
        <th>weight</th><th class="l">vote</th></tr></thead>
      <tbody></tbody>
      <tfoot><tr id="totals"></tr></tfoot>
    </table>
    </div>
    <label class="note" id="flatnote"><input id="showall" type="checkbox"> also show the
      <span id="nflat">0</span> instances without a preference (all four Q equal)</label>
"""
"""The advice panel: the arbitrator's sentence (``#reason``) and the instances' table."""

DRAW_SCRIPT = """const NS = "http://www.w3.org/2000/svg";
overlay.setAttribute("viewBox", `0 0 ${M.side} ${M.side}`);
const fmt = (v) => v.toFixed(2);
const signed = (v) => (v >= 0 ? "+" : "") + String(v);  // as Python's :+g
const pair = (a, b) => `(${a}, ${b})`;
let hover = -1;

function svg(tag, attrs) {
  const e = document.createElementNS(NS, tag);
  for (const k in attrs) e.setAttribute(k, attrs[k]);
  return e;
}
function cellRect(r, c, cls, width) {
  const inset = width / 2 + 1;
  return svg("rect", {x: c * CELL + inset, y: r * CELL + inset, width: CELL - 2 * inset + 1,
    height: CELL - 2 * inset + 1, class: cls, "data-row": r, "data-col": c, fill: "none",
    stroke: cls === "hover" ? "#4f46e5" : "%GREEN%", "stroke-width": width});
}
function drawOverlay(s) {
  overlay.replaceChildren();
  if (s.a === null || s.a === undefined) return;
  if (s.d === null) {
    s.inst.forEach((row) => { if (row[7] === s.a)
      overlay.append(cellRect(row[1], row[2], "support", 1.2)); });
  } else {
    const row = s.inst[s.d];
    overlay.append(cellRect(row[1], row[2], "decider", 3));
  }
  if (hover >= 0 && hover < s.inst.length)
    overlay.append(cellRect(s.inst[hover][1], s.inst[hover][2], "hover", 2));
  const [ar, ac] = s.agent, d = [[-1, 0], [1, 0], [0, -1], [0, 1]][s.a];
  const cx = ac * CELL + CELL / 2 + 0.5, cy = ar * CELL + CELL / 2 + 0.5;
  const tr = ar + d[0], tc = ac + d[1];
  const reach = tr >= 0 && tr < M.size && tc >= 0 && tc < M.size ? 0.95 : 0.5;
  const from = Math.min(0.4, reach - 0.3);
  const x1 = cx + d[1] * CELL * from, y1 = cy + d[0] * CELL * from;
  const x2 = cx + d[1] * CELL * reach, y2 = cy + d[0] * CELL * reach, h = CELL * 0.22;
  overlay.append(svg("line", {x1, y1, x2: x2 - d[1] * h, y2: y2 - d[0] * h,
    stroke: "#dc1e1e", "stroke-width": 2.5, class: "action"}));
  const px = -d[0], py = d[1];
  const pts = [[x2, y2], [x2 - d[1] * h + px * h * 0.7, y2 - d[0] * h + py * h * 0.7],
    [x2 - d[1] * h - px * h * 0.7, y2 - d[0] * h - py * h * 0.7]];
  overlay.append(svg("polygon", {points: pts.map((p) => p.join(",")).join(" "),
    fill: "#dc1e1e"}));
}
function td(text, cls) {
  const e = document.createElement("td");
  e.textContent = text;
  if (cls) e.className = cls;
  return e;
}
function drawTable(s) {
  const body = document.querySelector("#instances tbody");
  body.replaceChildren();
  const foot = $("totals");
  foot.replaceChildren();
  const all = $("showall").checked;
  let flat = 0;
  const over = s.inst === undefined;
  $("instances").hidden = over;
  $("flatnote").hidden = over;
  if (over) {
    $("reason").textContent = endedText(s);
    return;
  }
  $("reason").textContent = `${A[s.a]}: ${s.reason}`;
  s.inst.forEach((row, i) => {
    const [k, r, c, dr, dc, q, w, vote, greedy] = row;
    const isFlat = q.every((v) => v === q[0]);
    if (isFlat) flat += 1;
    if (isFlat && !all && i !== s.d) return;
    const tr = document.createElement("tr");
    tr.dataset.index = i;
    if (i === s.d) tr.className = "decider";
    tr.append(td(M.classes[k], "l"), td(pair(r, c), "l"), td(pair(dr, dc), "l"));
    q.forEach((v, a) => {
      let cls = (greedy >> a) & 1 && !isFlat ? "g" : "";
      if (a === s.a) cls += " chosen";
      tr.append(td(fmt(v), cls));
    });
    tr.append(td(fmt(w)), td(vote >= 0 ? A[vote] : "-", vote === s.a ? "l vfor" : "l"));
    tr.addEventListener("mouseenter", () => {
      hover = i; drawOverlay(s); tr.classList.add("hover");
    });
    tr.addEventListener("mouseleave", () => {
      hover = -1; drawOverlay(s); tr.classList.remove("hover");
    });
    body.append(tr);
  });
  $("nflat").textContent = String(flat);
  const label = td(s.label, "l");
  label.colSpan = 3;
  foot.append(label);
  s.totals.forEach((v, a) => foot.append(td(fmt(v), a === s.a ? "chosen" : "")));
  foot.append(td(""), td(A[s.a], "l"));
}
"""
"""The script that draws one decision's :func:`explanation_data` on the board's overlay
(``drawOverlay``) and in the advice table (``drawTable``). The page defines before it
``$`` (``document.getElementById``), ``M`` (``size``, ``side``, ``cell``, ``classes``),
``A`` (the action names), ``CELL`` and ``overlay`` (the SVG element), and after it
``endedText(s)`` (the sentence where a record has no decision); it declares ``hover`` (the
table row under the pointer, -1: none)."""


def fill_board(text: str, side: int) -> str:
    """``text`` with the shared pieces and their colour and size placeholders filled in
    (``side``: the frame's side in pixels; the board shows it 1 to 3 times larger)."""
    green = "#{:02x}{:02x}{:02x}".format(*DECIDER_RGB)
    scale = max(1, min(3, 480 // side))
    return (
        text.replace("%BOARD_STYLE%", BOARD_STYLE)
        .replace("%BOARD_HTML%", BOARD_HTML)
        .replace("%ADVICE_HTML%", ADVICE_HTML)
        .replace("%DRAW_SCRIPT%", DRAW_SCRIPT)
        .replace("%GREEN%", green)
        .replace("%BOARD%", str(side * scale))
    )


_TEMPLATE = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>modarb replay: %TITLE%</title>
<style>
  body { font: 14px/1.4 system-ui, sans-serif; margin: 16px; color: #222; }
  h1 { font-size: 18px; margin: 0 0 2px; }
  #title { margin: 0 0 10px; color: #555; }
  .controls { display: flex; align-items: center; gap: 10px; margin-bottom: 12px; }
  #step { flex: 0 1 480px; }
  #counter { font-variant-numeric: tabular-nums; min-width: 9em; font-weight: 600; }
  button { font: inherit; padding: 3px 12px; min-width: 6em; }
  main { display: flex; gap: 24px; align-items: flex-start; flex-wrap: wrap; }
%BOARD_STYLE%</style>
</head>
<body>
<h1>modarb replay</h1>
<p id="title">%TITLE%</p>
<div class="controls">
  <button id="play" type="button" aria-label="play or pause">Play</button>
  <input id="step" type="range" min="0" max="0" value="0" aria-label="step">
  <span id="counter">step 0</span>
</div>
<main>
  <section>
%BOARD_HTML%    <p id="status"></p>
    <p class="legend">Red dot: the agent (the arrow: its action); black: the predator;
      yellow: prizes; blue: obstacles. <b>Green outline</b>: the instance that decided;
      thin green: instances that voted for the action; blue: the row under the pointer.
      Keys: left/right arrows step, space plays.</p>
  </section>
  <section>
%ADVICE_HTML%  </section>
</main>
<script type="application/json" id="replay-data">%DATA%</script>
<script>
"use strict";
const D = JSON.parse(document.getElementById("replay-data").textContent);
const M = D.meta, S = D.steps, A = M.actions, CELL = M.cell;
const $ = (id) => document.getElementById(id);
const slider = $("step"), counter = $("counter"), overlay = $("overlay");
%DRAW_SCRIPT%
slider.max = S.length - 1;
let current = 0, timer = null;
function endedText(s) {
  return `The episode has ended: ${M.outcome} after ${s.t} steps, reward `
    + `${signed(s.r)}, prizes ${s.c}/${M.n_prizes}.`;
}
function show(t) {
  current = Math.max(0, Math.min(S.length - 1, t));
  const s = S[current];
  slider.value = current;
  counter.textContent = `step ${s.t} / ${S.length - 1}`;
  $("frame").src = D.frames[s.f];
  const act = s.a === null ? `episode over: ${M.outcome}` : `action ${A[s.a]}`;
  $("status").textContent =
    `reward so far ${signed(s.r)} · prizes ${s.c}/${M.n_prizes} · ${act}`;
  hover = -1;
  drawOverlay(s);
  drawTable(s);
}
function pause() { clearInterval(timer); timer = null; $("play").textContent = "Play"; }
function play() {
  if (current >= S.length - 1) show(0);
  $("play").textContent = "Pause";
  timer = setInterval(() => { if (current >= S.length - 1) pause(); else show(current + 1); },
    1000 / M.fps);
}
$("play").addEventListener("click", () => (timer === null ? play() : pause()));
slider.addEventListener("input", () => { pause(); show(Number(slider.value)); });
$("showall").addEventListener("change", () => drawTable(S[current]));
document.addEventListener("keydown", (e) => {
  if (e.target === slider) return;
  if (e.key === "ArrowRight") { pause(); show(current + 1); }
  else if (e.key === "ArrowLeft") { pause(); show(current - 1); }
  else if (e.key === " ") { e.preventDefault(); timer === null ? play() : pause(); }
});
show(0);
</script>
</body>
</html>
"""
