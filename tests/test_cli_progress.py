"""Progress lines: in place on a terminal, a tenth at a time in a log."""

from modarb.cli._common import LOG_STEPS, ProgressLines


def _feed(lines: ProgressLines, total: int = 260) -> None:
    lines("standard: 3 arbitrators x 121 settings x 300 maps")
    for k in range(total + 1):
        lines(f"standard: {k}/{total} chunks, {k * 10}/{total * 10} trials, 1.0 s")
    lines("standard: done")


def test_a_log_gets_a_line_at_each_tenth(capsys):
    _feed(ProgressLines(tty=False))
    err = capsys.readouterr().err.splitlines()
    counted = [line for line in err if " chunks, " in line]
    assert len(counted) == LOG_STEPS + 1  # 0/260, each tenth, 260/260
    assert counted[0].startswith("standard: 0/260 chunks") and counted[-1].startswith(
        "standard: 260/260 chunks"
    )
    assert err[0] == "standard: 3 arbitrators x 121 settings x 300 maps"
    assert err[-1] == "standard: done"


def test_a_short_count_keeps_every_line(capsys):
    _feed(ProgressLines(tty=False), total=3)
    counted = [line for line in capsys.readouterr().err.splitlines() if " chunks, " in line]
    assert [c.split(" chunks")[0] for c in counted] == [f"standard: {k}/3" for k in range(4)]


def test_a_terminal_updates_one_line_in_place(capsys):
    _feed(ProgressLines(tty=True), total=5)
    err = capsys.readouterr().err
    assert err.count("\r") == 6  # every count rewrites the line
    lines = err.split("\n")
    assert lines[0] == "standard: 3 arbitrators x 121 settings x 300 maps"
    assert lines[1].startswith("\rstandard: 0/5 chunks") and lines[1].rstrip().endswith("1.0 s")
    assert lines[2] == "standard: done"  # the counted line ended before the next line
