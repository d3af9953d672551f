"""docs/play.md stays true: its API table is the server's routes, its keys the page's, its
options the command's."""

import re
from pathlib import Path

from typer.testing import CliRunner

from modarb.cli import app
from modarb.play.page import key_map
from modarb.play.server import ROUTES

DOC = (Path(__file__).parents[2] / "docs" / "play.md").read_text()


def test_the_api_table_is_the_servers_routes():
    rows = re.findall(r"^\| `(GET|POST) /api/(\w+)` \| (.*?) \|", DOC, flags=re.M)
    assert {(m, r) for m, r, _ in rows} == set(ROUTES)
    for method, route, body in rows:
        field = ROUTES[(method, route)][1]
        assert (field is None) == (body in ("(none)", "`{}`")), route
        if field is not None:
            assert f'"{field}"' in body


def test_the_keys_and_options_are_the_pages_and_the_commands():
    keys = key_map()
    for action, (arrow, letter) in enumerate(
        [("ArrowUp", "w"), ("ArrowDown", "s"), ("ArrowLeft", "a"), ("ArrowRight", "d")]
    ):
        assert keys[arrow] == keys[letter] == keys[letter.upper()] == action
    assert "| arrow keys, or W A S D | move Up, Down, Left, Right |" in DOC
    help_text = CliRunner().invoke(app, ["play", "--help"], env={"COLUMNS": "200"}).output
    for option in re.findall(r"^\| `(--[a-z-]+)", DOC, flags=re.M):
        assert option in help_text, option
