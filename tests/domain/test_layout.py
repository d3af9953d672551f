"""Maps from text and from a seed."""

import numpy as np
import pytest

from modarb.domain.layout import draw_map, parse_layout, render_text

LAYOUT = """
    X..*.
    .#...
    ..A..
    ...#.
    *....
"""


def test_parse_layout_reads_positions_and_masks():
    start = parse_layout(LAYOUT)
    assert start.size == 5
    assert start.state.tolist() == [2, 2, 0, 0, 2, 0]  # AR AC PR PC PRIZES_LEFT STEPS
    assert np.argwhere(start.prize).tolist() == [[0, 3], [4, 0]]
    assert np.argwhere(start.obstacle).tolist() == [[1, 1], [3, 3]]
    assert start.prize.dtype == np.uint8 and start.obstacle.dtype == np.uint8
    assert (start.n_prizes, start.n_obstacles) == (2, 2)


def test_to_text_is_the_inverse_of_parse_layout():
    text = "\n".join(line.strip() for line in LAYOUT.strip().splitlines())
    assert parse_layout(LAYOUT).to_text() == text
    again = draw_map(9, 0.2, 0.3, 5)
    assert parse_layout(again.to_text()).to_text() == again.to_text()


def test_arrays_hands_out_copies():
    start = parse_layout(LAYOUT)
    state, prize, _ = start.arrays()
    state[0] = 4
    prize[:] = 0
    assert start.state[0] == 2 and start.n_prizes == 2


def test_render_text_shows_the_predator_on_a_capture():
    state, prize, obstacle = parse_layout(LAYOUT).arrays()
    state[:4] = [1, 2, 1, 2]
    assert render_text(state, prize, obstacle).splitlines()[1] == ".#X.."


BAD_LAYOUTS = [
    ("A.X\n.?.\n..*", "unknown character '\\?' at row 1, column 1"),
    ("A.X\n.*\n...", "row 1 has 2 characters"),
    ("A.X.\n.*..\n....", "square"),
    ("...\n.*.\n..X", "exactly one agent 'A', found 0"),
    ("A.A\n.*.\n..X", "exactly one agent 'A', found 2"),
    ("A..\n.*.\n...", "exactly one predator 'X', found 0"),
    ("AX.\n.*.\n..X", "exactly one predator 'X', found 2"),
    ("A..\n...\n..X", "at least one prize"),
    ("AX\n*.", "at least 3 x 3"),
    ("", "empty"),
    ("  \n\n", "empty"),
]


@pytest.mark.parametrize(("text", "message"), BAD_LAYOUTS)
def test_malformed_layouts_raise_naming_the_layout(text, message):
    with pytest.raises(ValueError, match="layout") as info:
        parse_layout(text)
    assert info.match(message)


def test_layout_of_the_wrong_size_is_refused():
    with pytest.raises(ValueError, match="layout is 5 x 5 but the env's size is 9"):
        parse_layout(LAYOUT, size=9)


def test_layout_that_is_not_text_is_refused():
    with pytest.raises(ValueError, match="layout must be a string"):
        parse_layout(["A.X", ".*.", "..."])  # type: ignore[arg-type]


def test_draw_map_is_a_function_of_its_seed():
    a, b, c = draw_map(9, 0.2, 0.2, 3), draw_map(9, 0.2, 0.2, 3), draw_map(9, 0.2, 0.2, 4)
    assert a.to_text() == b.to_text() != c.to_text()
    assert a.state.tolist()[:4] == [4, 4, 0, 0]


@pytest.mark.parametrize(
    ("args", "field"),
    [
        ((2, 0.2, 0.2, 0), "size"),
        ((5, 0.0, 0.2, 0), "p_prize"),
        ((5, 1.5, 0.2, 0), "p_prize"),
        ((5, 0.2, -0.1, 0), "p_obstacle"),
        ((5, 0.6, 0.6, 0), "p_prize \\+ p_obstacle"),
        ((5, 0.2, 0.2, -1), "seed"),
    ],
)
def test_draw_map_refuses_bad_arguments_before_drawing(args, field):
    with pytest.raises(ValueError, match=field):
        draw_map(*args)
