"""modarb replay end to end on a small world, and its one-line errors."""

import sys

from PIL import Image
from typer.testing import CliRunner

from modarb.cli import app

runner = CliRunner()


def test_replay_writes_the_files_it_names(modules5, tmp_path):
    mods = modules5.save(tmp_path / "m.npz")
    out = tmp_path / "out"
    args = ["replay", "--modules", str(mods), "--size", "5", "--max-steps", "12"]
    res = runner.invoke(app, [*args, "--arbitrator", "selection", "--seed", "3", "--out", str(out)])
    assert res.exit_code == 0, res.output
    gif, html = out / "replay-selection-seed3.gif", out / "replay-selection-seed3.html"
    assert sorted(out.iterdir()) == [gif, html]
    assert f"wrote {gif}" in res.output and "selection, seed 3, 5 x 5" in res.output
    with Image.open(gif) as im:
        n = im.n_frames
    assert 2 <= n <= 13
    assert f"step 0 / {n - 1}" not in html.read_text()  # the counter is filled in by the page
    assert '"t":0' in html.read_text()
    files = [tmp_path / "a.mp4", tmp_path / "b.html"]
    res = runner.invoke(app, [*args, "--out", str(files[0]), "--out", str(files[1])])
    assert res.exit_code == 0, res.output
    assert all(f.stat().st_size > 1000 for f in files)


def test_bad_input_is_one_line_exit_2_and_writes_nothing(modules5, tmp_path, monkeypatch):
    mods = str(modules5.save(tmp_path / "m.npz"))
    out = tmp_path / "out"
    base = ["replay", "--modules", mods, "--size", "5", "--out", str(out)]
    cases = [
        (["--formats", "gif,png"], "--formats must be among gif, mp4, html; got 'png'"),
        (["--arbitrator", "dictator"], "arbitrator must be one of"),
        (["--p-chase", "1.5"], "p_chase"),
        (["--out", str(tmp_path / "x.gif")], "must all be files ending in"),
        (["--size", "100"], "max_steps: a 100 x 100 replay's frames have 5,764,801 pixels"),
    ]
    for extra, message in cases:
        res = runner.invoke(app, [*base, *extra])
        assert res.exit_code == 2, (extra, res.output)
        lines = res.output.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: ") and message in lines[0]
    res = runner.invoke(app, ["replay", "--modules", str(tmp_path / "none.npz"), "--out", str(out)])
    assert res.exit_code == 2 and "does not exist" in res.output
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)
    res = runner.invoke(app, [*base, "--formats", "html,mp4"])
    assert res.exit_code == 2 and "the 'video' extra" in res.output
    assert "modarb[video]" in res.output
    assert not out.exists()


def test_replay_plays_an_arbitrator_of_a_plugin_file(modules5, tmp_path):
    plugin = tmp_path / "replay_sum_plugin.py"
    plugin.write_text(
        "import numpy as np\n"
        "from modarb.arbitration import register\n"
        "def first_max(q, w, n, tau, rng, scores):\n"
        "    scores[:] = q[:n].sum(axis=0) if n else 0.0\n"
        "    return int(np.argmax(scores))\n"
        "register('replay-first-max', first_max, summary='argmax of the summed Q rows')\n"
    )
    mods = str(modules5.save(tmp_path / "m.npz"))
    out = tmp_path / "first.html"
    args = ["replay", "--modules", mods, "--size", "5", "--max-steps", "8", "--out", str(out)]
    res = runner.invoke(app, [*args, "--arbitrator", "replay-first-max"])
    assert res.exit_code == 2 and "arbitrator must be one of" in res.output  # not loaded yet
    try:
        res = runner.invoke(
            app, [*args, "--plugin", str(plugin), "--arbitrator", "replay-first-max"]
        )
        assert res.exit_code == 0, res.output
        assert "replay-first-max, seed 0, 5 x 5" in res.output and out.stat().st_size > 1000
    finally:
        from modarb.arbitration import ARBITRATORS, unregister

        if "replay-first-max" in ARBITRATORS:
            unregister("replay-first-max")
        sys.modules.pop("replay_sum_plugin", None)
    res = runner.invoke(app, [*args, "--plugin", str(tmp_path / "missing.py")])
    assert res.exit_code == 2 and "--plugin: no file" in res.output
