"""The RGB picture: the look of thesis Figure 1."""

import numpy as np

from modarb.domain.layout import parse_layout
from modarb.domain.render import (
    AGENT_RGB,
    BACKGROUND,
    CELL,
    OBSTACLE_RGB,
    PREDATOR_RGB,
    PRIZE_RGB,
    render_rgb,
)


def centre(img, r, c, cell=CELL):
    return tuple(int(v) for v in img[r * cell + cell // 2, c * cell + cell // 2])


def test_each_object_has_its_colour_in_its_cell():
    state, prize, obstacle = parse_layout("X..\n.A*\n#..").arrays()
    img = render_rgb(state, prize, obstacle)
    assert img.dtype == np.uint8 and img.shape == (3 * CELL + 1, 3 * CELL + 1, 3)
    assert centre(img, 0, 0) == PREDATOR_RGB
    assert centre(img, 1, 1) == AGENT_RGB
    assert centre(img, 1, 2) == PRIZE_RGB
    assert centre(img, 2, 0) == OBSTACLE_RGB
    assert centre(img, 2, 2) == BACKGROUND


def test_predator_is_drawn_over_the_agent_on_a_capture():
    state, prize, obstacle = parse_layout("X..\n.A*\n...").arrays()
    state[:4] = [1, 1, 1, 1]
    img = render_rgb(state, prize, obstacle, cell=10)
    assert img.shape == (31, 31, 3)
    assert centre(img, 1, 1, cell=10) == PREDATOR_RGB
