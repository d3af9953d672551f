"""Pictures of a trial: an RGB image in the look of thesis Figure 1, drawn with numpy."""

from __future__ import annotations

import numpy as np

from modarb.domain.rules import AC, AR, PC, PR

CELL = 24
"""Side of one grid cell in pixels."""

BACKGROUND = (255, 255, 255)
GRID = (200, 200, 200)
AGENT_RGB = (220, 30, 30)  # red dot
PRIZE_RGB = (245, 200, 20)  # yellow circle
PREDATOR_RGB = (0, 0, 0)  # black dot
OBSTACLE_RGB = (40, 80, 200)  # blue square


def _disc(cell: int, radius: float) -> np.ndarray:
    y, x = np.mgrid[0:cell, 0:cell]
    centre = (cell - 1) / 2.0
    return (y - centre) ** 2 + (x - centre) ** 2 <= radius**2


def render_rgb(
    state: np.ndarray, prize: np.ndarray, obstacle: np.ndarray, cell: int = CELL
) -> np.ndarray:
    """An ``(m*cell + 1) x (m*cell + 1) x 3`` ``uint8`` image of the trial.

    Obstacles are blue squares, prizes yellow circles, the agent a red dot and the predator
    a black dot drawn over the agent on a capture.
    """
    m = prize.shape[0]
    side = m * cell + 1
    img = np.empty((side, side, 3), dtype=np.uint8)
    img[:] = BACKGROUND
    img[::cell, :, :] = GRID
    img[:, ::cell, :] = GRID
    square = np.zeros((cell, cell), dtype=bool)
    pad = max(1, cell // 10)
    square[pad : cell - pad + 1, pad : cell - pad + 1] = True
    ring = _disc(cell, cell * 0.36) & ~_disc(cell, cell * 0.22)
    dot = _disc(cell, cell * 0.3)

    def paint(r: int, c: int, mask: np.ndarray, rgb: tuple[int, int, int]) -> None:
        block = img[r * cell + 1 : (r + 1) * cell + 1, c * cell + 1 : (c + 1) * cell + 1]
        block[mask[: block.shape[0], : block.shape[1]]] = rgb

    for r, c in zip(*np.nonzero(obstacle), strict=True):
        paint(int(r), int(c), square, OBSTACLE_RGB)
    for r, c in zip(*np.nonzero(prize), strict=True):
        paint(int(r), int(c), ring | _disc(cell, cell * 0.22), PRIZE_RGB)
    paint(int(state[AR]), int(state[AC]), dot, AGENT_RGB)
    paint(int(state[PR]), int(state[PC]), _disc(cell, cell * 0.22), PREDATOR_RGB)
    return img
