"""Relative states of module instances: ``s = object_position - agent_position``.

A module class trained on an M x M world has ``(2M-1)**2`` states, the offsets
``(dr, dc)`` in ``{-(M-1) .. M-1}**2``, stored row-major: index
``(dr + M - 1) * (2M - 1) + (dc + M - 1)``. This module is the one place that maps an offset
to a table row.
"""

from __future__ import annotations

import numpy as np
from numba import njit

SIZE_POLICIES = ("clip", "strict")


def n_states(trained_size: int) -> int:
    """Number of relative states of a table trained on a ``trained_size`` world."""
    return (2 * trained_size - 1) ** 2


@njit(cache=True, inline="always")
def state_index(dr: int, dc: int, trained_size: int) -> int:
    """Row of offset ``(dr, dc)`` in a table trained at ``trained_size`` (no clipping)."""
    return (dr + trained_size - 1) * (2 * trained_size - 1) + (dc + trained_size - 1)


@njit(cache=True)
def offset_row(lut: np.ndarray, dr: int, dc: int) -> int:
    """Table row of offset ``(dr, dc)`` (object minus agent) read from ``lut``, an
    :func:`index_lut` of the world (``lut.shape[0] == 2m - 1``). The one lookup of an
    instance's row: the engine, the in-task learners and ModularAgent all call it.

    A plain compiled leaf rather than ``inline="always"``: numba's own inlining would add a
    reference-count update of ``lut`` per call in reference-counted callers, while LLVM
    inlines this small function without one."""
    off = (lut.shape[0] - 1) // 2
    return lut[dr + off, dc + off]


def offset_of(index: int, trained_size: int) -> tuple[int, int]:
    """The offset ``(dr, dc)`` stored at row ``index``."""
    w = 2 * trained_size - 1
    return index // w - (trained_size - 1), index % w - (trained_size - 1)


def index_lut(world_size: int, trained_size: int, policy: str = "clip") -> np.ndarray:
    """``int64[2m-1, 2m-1]``: table row of every offset of an ``m = world_size`` world.

    Entry ``[dr + m - 1, dc + m - 1]`` is the row for offset ``(dr, dc)``. When the world is
    larger than the trained one, ``policy="clip"`` clips each coordinate of the offset to the
    trained range ``[-(M-1), M-1]`` (a far object is treated as the farthest object the table
    knows); ``policy="strict"`` refuses with ``ValueError``.
    """
    if policy not in SIZE_POLICIES:
        raise ValueError(f"size_policy must be one of {SIZE_POLICIES}, got {policy!r}")
    m, big_m = int(world_size), int(trained_size)
    if m > big_m and policy == "strict":
        raise ValueError(
            f"modules were trained on a {big_m} x {big_m} world and cannot be used on "
            f"{m} x {m} with size_policy='strict'; use size_policy='clip' or train at size {m}"
        )
    d = np.arange(-(m - 1), m, dtype=np.int64)
    dc = np.clip(d, -(big_m - 1), big_m - 1)
    rows = (dc[:, None] + big_m - 1) * (2 * big_m - 1)
    cols = dc[None, :] + big_m - 1
    return np.ascontiguousarray(rows + cols)


def embed_table(table: np.ndarray, vision: int, trained_size: int) -> np.ndarray:
    """A table over the offsets ``{-vision .. vision}**2`` (``float64[(2*vision+1)**2, k]``,
    row-major as above) placed in a table of a ``trained_size`` world, zeros elsewhere.

    A module set stores every class's table at the set's one size; a class that sees only
    ``vision`` cells (:attr:`~modarb.modules.classes.ModuleClass.vision`) never reads the rows
    outside its range, so the zeros there are never used.
    """
    table = np.asarray(table, dtype=np.float64)
    side = 2 * vision + 1
    if table.ndim != 2 or table.shape[0] != side * side:
        raise ValueError(
            f"a table of vision {vision} must have {side * side} rows, got shape {table.shape}"
        )
    if vision > trained_size - 1:
        raise ValueError(f"vision {vision} does not fit a table of size {trained_size}")
    full = np.zeros((n_states(trained_size), table.shape[1]), dtype=np.float64)
    for dr in range(-vision, vision + 1):
        for dc in range(-vision, vision + 1):
            small = (dr + vision) * side + (dc + vision)
            full[state_index(dr, dc, trained_size)] = table[small]
    return full
