"""Maps of the grid world: a fixed map from text, or a random map from a seed."""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from modarb._atomic import read_limited
from modarb.domain.config import WorldConfig
from modarb.domain.rng import STREAM_WORLD, new_rng
from modarb.domain.rules import AC, AR, N_STATE, PC, PR, PRIZES_LEFT, STEPS

EMPTY, AGENT, PREDATOR, PRIZE, OBSTACLE = ".", "A", "X", "*", "#"
LAYOUT_CHARS = (EMPTY, AGENT, PREDATOR, PRIZE, OBSTACLE)
MAX_LAYOUT_BYTES = 1_000_000
"""Most bytes of a layout file: a 100 x 100 layout takes about 10,100, so this leaves room
for spaces and blank lines and refuses a file that is no layout before it is read whole."""


def read_layout_file(path: str | os.PathLike[str]) -> str:
    """The text of a layout file, or ``ValueError`` (field ``layout``, naming the file) for
    one larger than :data:`MAX_LAYOUT_BYTES`, one that is not UTF-8 text, or one that cannot
    be read."""
    where = f"layout: {os.fspath(path)!s}"
    try:
        data = read_limited(path, MAX_LAYOUT_BYTES, where)
    except OSError as exc:
        raise ValueError(f"layout: cannot read {os.fspath(path)!s}: {exc.strerror or exc}") from None
    except ValueError as exc:
        raise ValueError(f"{exc}, more than any layout (100 x 100 is about 10 KB)") from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ValueError(
            f"{where} is not a text file (byte {exc.start} is not UTF-8); a layout is rows of "
            f"the characters . A X * #"
        ) from None


@dataclass(frozen=True)
class Map:
    """The start of one trial: positions and the two masks.

    ``state``: ``int64[N_STATE]`` (see :mod:`modarb.domain.rules`), ``prize`` and
    ``obstacle``: ``uint8[m, m]``. Copies are handed out by :meth:`arrays`, so a ``Map``
    itself never changes.
    """

    state: np.ndarray
    prize: np.ndarray
    obstacle: np.ndarray

    @property
    def size(self) -> int:
        return int(self.prize.shape[0])

    @property
    def n_prizes(self) -> int:
        return int(self.prize.sum())

    @property
    def n_obstacles(self) -> int:
        return int(self.obstacle.sum())

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Fresh, writable copies of ``(state, prize, obstacle)``."""
        return self.state.copy(), self.prize.copy(), self.obstacle.copy()

    def to_text(self) -> str:
        """The map as layout text (the inverse of :func:`parse_layout`)."""
        return render_text(self.state, self.prize, self.obstacle)


def render_text(state: np.ndarray, prize: np.ndarray, obstacle: np.ndarray) -> str:
    """Layout text of a trial's current state: ``.`` ``A`` ``X`` ``*`` ``#``, one row a line.

    Where agent and predator share a cell (a capture) the predator's ``X`` is shown.
    """
    m = prize.shape[0]
    grid = [[EMPTY] * m for _ in range(m)]
    for r in range(m):
        for c in range(m):
            if prize[r, c]:
                grid[r][c] = PRIZE
            elif obstacle[r, c]:
                grid[r][c] = OBSTACLE
    grid[int(state[AR])][int(state[AC])] = AGENT
    grid[int(state[PR])][int(state[PC])] = PREDATOR
    return "\n".join("".join(row) for row in grid)


def parse_layout(text: str, size: int | None = None) -> Map:
    """Parse a map written as text rows.

    ``.`` empty, ``A`` agent, ``X`` predator, ``*`` prize, ``#`` obstacle; exactly one ``A``
    and one ``X``, at least one ``*``; the rows form an m x m square (m >= 3). Blank lines
    and surrounding spaces are ignored. When ``size`` is given the layout must be that size.
    Raises ``ValueError`` naming what is wrong (field ``layout``).
    """
    if not isinstance(text, str):
        raise ValueError(f"layout must be a string of text rows, got {type(text).__name__}")
    rows = [line.strip() for line in text.strip().splitlines() if line.strip()]
    if not rows:
        raise ValueError("layout is empty: give m rows of m characters, each one of . A X * #")
    m = len(rows)
    for i, row in enumerate(rows):
        if len(row) != m:
            raise ValueError(
                f"layout must be a square of {m} rows of {m} characters; "
                f"row {i} has {len(row)} characters"
            )
        for j, ch in enumerate(row):
            if ch not in LAYOUT_CHARS:
                raise ValueError(
                    f"layout has unknown character {ch!r} at row {i}, column {j}; "
                    f"allowed: '.' empty, 'A' agent, 'X' predator, '*' prize, '#' obstacle"
                )
    if m < 3:
        raise ValueError(f"layout must be at least 3 x 3, got {m} x {m}")
    if size is not None and m != size:
        raise ValueError(f"layout is {m} x {m} but the env's size is {size}")
    agents = [(i, j) for i, row in enumerate(rows) for j, ch in enumerate(row) if ch == AGENT]
    preds = [(i, j) for i, row in enumerate(rows) for j, ch in enumerate(row) if ch == PREDATOR]
    if len(agents) != 1:
        raise ValueError(f"layout must have exactly one agent 'A', found {len(agents)}")
    if len(preds) != 1:
        raise ValueError(f"layout must have exactly one predator 'X', found {len(preds)}")
    prize = np.array([[ch == PRIZE for ch in row] for row in rows], dtype=np.uint8)
    obstacle = np.array([[ch == OBSTACLE for ch in row] for row in rows], dtype=np.uint8)
    if prize.sum() == 0:
        raise ValueError("layout must have at least one prize '*'")
    state = np.zeros(N_STATE, dtype=np.int64)
    state[AR], state[AC] = agents[0]
    state[PR], state[PC] = preds[0]
    state[PRIZES_LEFT] = int(prize.sum())
    state[STEPS] = 0
    return Map(state, prize, obstacle)


def draw_map(
    size: int, p_prize: float, p_obstacle: float, seed: int, rules: object = "standard"
) -> Map:
    """The random map of trial seed ``seed`` (stream ``STREAM_WORLD``) under ``rules`` (a rule
    set's name or a :class:`~modarb.domain.rules.WorldRules`), as the env and the engine
    draw it: :func:`world_map` of the world of these fields.

    Raises ``ValueError`` naming the field for a bad size, probability or seed (under the
    standard rules ``p_prize`` must be > 0: a map with no prize is redrawn).
    """
    world = WorldConfig(size=size, p_prize=p_prize, p_obstacle=p_obstacle, rules=rules)
    return world_map(world, seed)


def world_map(world: WorldConfig, seed: int, p_obstacle: float | None = None) -> Map:
    """The random map of trial seed ``seed`` (stream ``STREAM_WORLD``) in ``world`` (its
    size, p_prize, map draw and, unless ``p_obstacle`` is given, its p_obstacle), as the env
    and the engine draw it (:meth:`~modarb.domain.config.WorldConfig.draw_map`)."""
    if p_obstacle is not None:
        p_obstacle = world.check_p_obstacle(p_obstacle)
    rng = new_rng(seed, STREAM_WORLD)
    m = world.size
    state = np.zeros(N_STATE, dtype=np.int64)
    prize = np.zeros((m, m), dtype=np.uint8)
    obstacle = np.zeros((m, m), dtype=np.uint8)
    world.draw_map(rng, state, prize, obstacle, p_obstacle)
    return Map(state, prize, obstacle)
