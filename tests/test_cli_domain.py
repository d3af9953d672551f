"""The CLI's domain commands end to end: ``modarb show`` and ``modarb play``."""

import os
import re
import subprocess
import sys

import pytest
from typer.testing import CliRunner

from modarb.cli import app
from modarb.domain.layout import draw_map
from modarb.env import DEFAULT_P_OBSTACLE

runner = CliRunner()

LAYOUT = "X....\n.....\n..A..\n.#...\n....*\n"
SUMMARY = re.compile(
    r"^(success|captured|truncated) after (\d+) steps: cum_reward [+-]?\d+(\.\d+)?, "
    r"collected (\d+)/(\d+), obstacle hits (\d+)$"
)


def test_show_prints_the_map_of_the_seed():
    result = runner.invoke(app, ["show", "--seed", "1"])
    assert result.exit_code == 0, result.output
    lines = result.stdout.splitlines()
    expected = draw_map(9, 0.2, DEFAULT_P_OBSTACLE, 1)  # the env's default difficulty
    assert "\n".join(lines[:9]) == expected.to_text()
    assert lines[9].startswith(f"{expected.n_prizes} prizes, {expected.n_obstacles} obstacles")


def test_show_prints_a_layout_file(tmp_path):
    path = tmp_path / "map.txt"
    path.write_text(LAYOUT)
    result = runner.invoke(app, ["show", "--layout", str(path)])
    assert result.exit_code == 0, result.output
    assert result.stdout.startswith(LAYOUT)
    assert "1 prizes, 1 obstacles" in result.stdout


def test_play_summary_prints_one_consistent_line():
    result = runner.invoke(
        app, ["play", "--summary", "--seed", "3", "--size", "5", "--max-steps", "40"]
    )
    assert result.exit_code == 0, result.output
    (line,) = result.stdout.splitlines()
    match = SUMMARY.match(line)
    assert match, line
    outcome, steps, collected, n_prizes = match[1], int(match[2]), int(match[4]), int(match[5])
    assert 1 <= steps <= 40
    assert (collected == n_prizes) == (outcome == "success")
    if outcome == "truncated":
        assert steps == 40


def test_play_prints_every_frame_of_a_layout(tmp_path):
    path = tmp_path / "map.txt"
    path.write_text("XA.\n...\n..*\n")
    result = runner.invoke(app, ["play", "--layout", str(path), "--seed", "0", "--max-steps", "3"])
    assert result.exit_code == 0, result.output
    assert result.stdout.startswith("step 0\nXA.\n...\n..*\n")
    match = SUMMARY.match(result.stdout.splitlines()[-1])
    assert match
    frames = re.findall(r"^step (\d+): (Up|Down|Left|Right), reward ", result.stdout, re.M)
    assert [int(k) for k, _ in frames] == list(range(1, int(match[2]) + 1))


@pytest.mark.parametrize(
    ("args", "field"),
    [
        (["show", "--size", "2"], "size"),
        (["show", "--p-obstacle", "1.5"], "p_obstacle"),
        (["show", "--p-chase", "-0.5"], "p_chase"),
        (["show", "--seed", "-1"], "seed"),
        (["play", "--summary", "--max-steps", "0"], "max_steps"),
        (["play", "--summary", "--p-obstacle", "0.9"], "p_prize \\+ p_obstacle"),
    ],
)
def test_bad_options_exit_2_with_one_line(args, field):
    result = runner.invoke(app, args)
    assert result.exit_code == 2
    (line,) = result.stderr.splitlines()
    assert line.startswith("error: ") and re.search(field, line)
    assert result.stdout == ""


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("A.X\n.?.\n..*\n", "unknown character"),
        ("A..\n...\n..X\n", "at least one prize"),
        ("", "empty"),
    ],
)
def test_a_malformed_layout_file_exits_2(tmp_path, text, message):
    path = tmp_path / "bad.txt"
    path.write_text(text)
    for command in ("show", "play"):
        result = runner.invoke(app, [command, "--layout", str(path)])
        assert result.exit_code == 2
        (line,) = result.stderr.splitlines()
        assert line.startswith("error: layout") and message in line


def test_a_missing_layout_file_exits_2(tmp_path):
    result = runner.invoke(app, ["show", "--layout", str(tmp_path / "nope.txt")])
    assert result.exit_code == 2
    (line,) = result.stderr.splitlines()
    assert line.startswith("error: --layout: cannot read")


@pytest.mark.slow
def test_console_entry_point_in_a_subprocess():
    code = "import sys; from modarb.cli import main; sys.argv[0] = 'modarb'; main()"
    ok = subprocess.run(
        [sys.executable, "-c", code, "show", "--seed", "1", "--size", "5"],
        capture_output=True,
        text=True,
    )
    assert ok.returncode == 0 and ok.stdout.startswith(draw_map(5, 0.2, DEFAULT_P_OBSTACLE, 1).to_text())
    bad = subprocess.run(
        [sys.executable, "-c", code, "show", "--p-chase", "2"], capture_output=True, text=True
    )
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "p_chase" in bad.stderr


def test_train_errors_name_the_option(tmp_path):
    from typer.testing import CliRunner

    from modarb.cli import app

    for args, flag in ((["--episodes", "0"], "--episodes"), (["--lambda", "2"], "--lambda")):
        res = CliRunner().invoke(app, ["train", "--out", str(tmp_path / "m.npz"), *args])
        assert res.exit_code == 2
        assert f"error: {flag}:" in res.output
        assert not (tmp_path / "m.npz").exists()


def test_train_writes_learning_curves_beside_the_modules_file(tmp_path):
    from modarb.analysis.curves import read_curves
    from modarb.modules import load_modules

    out = tmp_path / "m.npz"
    res = runner.invoke(app, ["train", "--out", str(out), "--size", "4", "--episodes", "2"])
    assert res.exit_code == 0, res.output
    assert f"wrote {tmp_path / 'm.curves.csv'} and {tmp_path / 'm.curves.png'}" in res.stdout
    curve = read_curves(tmp_path / "m.curves.csv")
    series = curve.column("series").to_pylist()
    assert list(dict.fromkeys(series)) == list(load_modules(out).names)
    # 4 x 4 world, 2 episodes per placement: 2 * 16 * 15 episodes for the terminal classes
    # (agent and object never start on one cell), 2 * 16 * 16 for the obstacle.
    last = {s: e for s, e in zip(series, curve.column("episodes").to_pylist(), strict=True)}
    assert last == {"prize": 480, "obstacle": 512, "predator": 480}
    assert (tmp_path / "m.curves.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda p: p.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(200)), "is not a text file (byte 0"),
        (lambda p: p.write_text("." * 1_000_001), "is larger than 1,000,000 bytes (1,000,001)"),
    ],
    ids=["binary", "huge"],
)
def test_a_layout_file_that_is_no_layout_is_one_line_before_it_is_read_whole(
    tmp_path, make, message
):
    path = tmp_path / "layout.txt"
    make(path)
    result = runner.invoke(app, ["show", "--layout", str(path)])
    assert result.exit_code == 2
    (line,) = result.stderr.splitlines()
    assert line.startswith(f"error: --layout: {path}") and message in line


@pytest.mark.skipif(not os.path.exists("/dev/zero"), reason="needs /dev/zero")
def test_a_layout_read_from_a_device_stops_at_the_bound():
    result = runner.invoke(app, ["show", "--layout", "/dev/zero"])
    assert result.exit_code == 2
    (line,) = result.stderr.splitlines()
    assert line == (
        "error: --layout: /dev/zero is larger than 1,000,000 bytes, more than any layout "
        "(100 x 100 is about 10 KB)"
    )
