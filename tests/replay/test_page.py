"""The HTML page's data and that it stands alone (its behaviour: test_browser.py)."""

import json
import re

import pytest

from modarb.replay import plan_outputs, write_html
from modarb.replay.page import page_data, render_html


def test_page_data_holds_the_numbers_explain_gives(episode, fresh):
    data = page_data(episode)
    assert len(data["steps"]) == 51
    assert data["meta"]["classes"] == ["prize", "obstacle", "predator"]
    for t, (_frame, exp, total) in enumerate(fresh):
        rec = data["steps"][t]
        assert (rec["t"], rec["a"], rec["d"], rec["reason"]) == (
            t,
            exp.action,
            exp.decider,
            exp.reason,
        )
        assert rec["r"] == total and rec["agent"] == list(exp.agent)
        assert rec["totals"] == pytest.approx(list(exp.totals), abs=1e-6)
        assert len(rec["inst"]) == len(exp.instances)
        for row, inst in zip(rec["inst"], exp.instances, strict=True):
            k, r, c, dr, dc, q, w, vote, greedy = row
            assert data["meta"]["classes"][k] == inst.cls
            assert (r, c, dr, dc) == (*inst.position, *inst.offset)
            assert q == pytest.approx(list(inst.q), abs=1e-6)
            assert w == pytest.approx(inst.weight, abs=1e-6)
            assert vote == (-1 if inst.vote is None else inst.vote)
            assert [a for a in range(4) if greedy >> a & 1] == list(inst.greedy)
    last = data["steps"][-1]
    assert last["a"] is None and "inst" not in last
    # Each distinct frame is stored once.
    distinct = {s.frame.tobytes() for s in episode.steps}
    assert len(data["frames"]) == len(distinct)


def test_the_page_is_self_contained_and_light(episode, tmp_path):
    path = write_html(episode, tmp_path / "ep.html")
    text = path.read_text(encoding="utf-8")
    assert len(text.encode()) < 400_000  # a 50-step episode: a few hundred KB at most
    # No server, no network: nothing is fetched; images are data URIs.
    assert not re.search(r"(src|href)=\"(?!data:)", text)
    assert "http://" not in text.replace('xmlns="http://www.w3.org/2000/svg"', "").replace(
        'const NS = "http://www.w3.org/2000/svg"', ""
    )
    assert "https://" not in text and "fetch(" not in text and "<link" not in text
    blob = re.search(r'<script type="application/json" id="replay-data">(.*?)</script>', text, re.S)
    data = json.loads(blob.group(1))
    assert data == json.loads(json.dumps(page_data(episode)))
    assert all(f.startswith("data:image/png;base64,") for f in data["frames"])
    assert render_html(episode) == text  # deterministic


def test_plan_outputs(tmp_path):
    plan = plan_outputs([tmp_path / "out"], None, "replay-x")
    assert plan == {"gif": tmp_path / "out/replay-x.gif", "html": tmp_path / "out/replay-x.html"}
    plan = plan_outputs([tmp_path / "a.HTML", tmp_path / "b.mp4"], None, "s")
    assert plan == {"html": tmp_path / "a.HTML", "mp4": tmp_path / "b.mp4"}
    for out, formats, match in [
        ([], None, "out must name"),
        ([tmp_path / "a.gif", tmp_path / "b.gif"], None, "two .gif files"),
        ([tmp_path / "a.gif", tmp_path / "b"], None, "must all be files"),
        ([tmp_path / "a.gif"], ["gif"], "formats applies only when out is a folder"),
        ([tmp_path / "d"], ["webm"], "formats must be among"),
        ([tmp_path / "x.png"], None, r"x.png: .png is not a replay format; .* \(e.g. x.gif\)"),
        ([tmp_path / "a.gif", tmp_path / "b.htm"], None, r"\.htm is not .*e.g. b.html"),
    ]:
        with pytest.raises(ValueError, match=match):
            plan_outputs(out, formats, "s")
    (tmp_path / "plain").write_text("x")
    with pytest.raises(ValueError, match="is a file without"):
        plan_outputs([tmp_path / "plain"], None, "s")
    assert not (tmp_path / "x.png").exists()  # refused before anything is made
    # A folder whose name merely has a dot in it is still a folder.
    assert plan_outputs([tmp_path / "runs.v2"], None, "s")["gif"] == tmp_path / "runs.v2/s.gif"


def test_frame_uri_decodes_to_the_exact_frame():
    import base64
    import io

    import numpy as np
    from PIL import Image

    from modarb.env import PredatorPrizeEnv
    from modarb.replay.page import frame_uri

    def decoded(uri):
        assert uri.startswith("data:image/png;base64,")
        png = base64.b64decode(uri.split(",", 1)[1])
        return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))

    for seed, size in [(0, 9), (1, 5), (2, 12)]:
        env = PredatorPrizeEnv(size=size, render_mode="rgb_array")
        env.reset(seed=seed)
        frame = env.render()
        assert np.array_equal(decoded(frame_uri(frame)), frame)
    many = np.random.default_rng(0).integers(0, 256, (40, 40, 3), dtype=np.uint8)  # > 256 colours
    assert np.array_equal(decoded(frame_uri(many)), many)
