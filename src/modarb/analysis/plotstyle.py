"""The look every figure of modarb shares: colours and names of the arbitrators, the canvas,
the PNG files, axes and heatmap cells.

Every figure module (:mod:`~modarb.analysis.figures`, the published figures, the
aggregates, the learning curves, the optimal-gap study, the Q-value maps) draws on a
:class:`matplotlib.figure.Figure` and writes it with :func:`save_png`, so that resolution,
compression and colours are chosen here once. The bottom of analysis's plotting layer: it
imports no other figure module.
"""

from __future__ import annotations

import contextlib
import contextvars
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib import rc_context
from matplotlib.backends.backend_agg import FigureCanvasAgg, RendererAgg
from matplotlib.colors import Normalize
from matplotlib.figure import Figure

from modarb._atomic import atomic_write
from modarb.arbitration import ARBITRATORS
from modarb.arbitration import NAMES as ARBITRATOR_NAMES
from modarb.arbitration import display_name as arbitrator_display_name

if TYPE_CHECKING:
    from modarb.analysis.run import Run

STYLES = ("heatmap", "3d")
"""How the grid panels of :mod:`~modarb.analysis.figures` are drawn; the first is the
default."""
COLOURS = {"combination": "#1f4fd6", "voting": "#f2a200", "selection": "#d62728"}
"""Thesis colours (Chapter 4, 5): combination blue, voting yellow, selection red."""
PALETTE = ("#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#17becf", "#bcbd22")
"""Colours of further arbitrators, in order of appearance."""
NAMES = {
    **ARBITRATOR_NAMES,
    "ppo": "PPO (deep RL baseline)",
    "dqn": "DQN (deep RL baseline)",
}

DPI = 110
"""Resolution of every PNG figure."""
NO_VALUE = "#d9d9d9"
"""The grey of a heatmap cell without a value."""


def check_style(style: str) -> str:
    """``style`` if it is one of :data:`STYLES`, else ``ValueError`` naming the choices."""
    if style not in STYLES:
        raise ValueError(f"style must be one of {', '.join(STYLES)}, got {style!r}")
    return style


_RECORDED: contextvars.ContextVar[dict[str, tuple[str | None, str | None]]] = (
    contextvars.ContextVar("recorded_labels", default={})
)
"""Labels and colours a run recorded for user arbitrators that this process has not
registered (:func:`shown_as`)."""


@contextlib.contextmanager
def shown_as(run: Run) -> Iterator[None]:
    """Within the block, user arbitrators that are not registered here are named and
    coloured as ``run`` recorded them (:meth:`~modarb.analysis.run.Run.recorded_labels`):
    a report shows a plugin's label and colour without importing the plugin. A registered
    arbitrator (``--plugin``) keeps its own."""
    token = _RECORDED.set({**_RECORDED.get(), **run.recorded_labels()})
    try:
        yield
    finally:
        _RECORDED.reset(token)


def _own_colour(arbitrator: str) -> str | None:
    """The thesis's colour of one of its three, a registered user arbitrator's, or the one
    the run being drawn recorded for it."""
    arb = ARBITRATORS.get(arbitrator)
    if arb is not None:
        return COLOURS.get(arbitrator) or arb.colour
    return _RECORDED.get().get(arbitrator, (None, None))[1]


def colour(arbitrator: str, order: list[str]) -> str:
    """The colour of ``arbitrator``: the thesis's for its three, the one a user arbitrator
    was registered with, else the palette's next."""
    own = _own_colour(arbitrator)
    if own is not None:
        return own
    others = [a for a in order if _own_colour(a) is None]
    i = others.index(arbitrator) if arbitrator in others else len(others)
    return PALETTE[i % len(PALETTE)]


def display_name(arbitrator: str) -> str:
    """The name figures and reports show (a user arbitrator's registered label, or the one
    the run being drawn recorded, :func:`shown_as`)."""
    if arbitrator not in ARBITRATORS and arbitrator not in NAMES:
        recorded = _RECORDED.get().get(arbitrator, (None, None))[0]
        if recorded is not None:
            return recorded
    return NAMES.get(arbitrator) or arbitrator_display_name(arbitrator)


PNG_COMPRESS_LEVEL = 3
"""zlib level of the PNG files: twice as fast to write as Pillow's default (6), the same
pixels, files a few per cent larger."""


class _Canvas(FigureCanvasAgg):
    """The Agg canvas, its renderer shared with the figure drawn before it in this thread
    when both have one size and dpi (Figures 7-10 of a run do). matplotlib keeps its cache
    of text sizes per renderer, and those figures print the same tick labels and titles;
    a renderer's pixels are cleared before each draw and read out by ``savefig`` before
    the next figure is drawn."""

    _last = threading.local()

    def get_renderer(self):
        w, h = self.get_width_height(physical=True)
        key = (w, h, self.figure.dpi)
        last = getattr(self._last, "renderer", None)
        if last is None or last[0] != key:
            last = (key, RendererAgg(w, h, self.figure.dpi))
            self._last.renderer = last
        self.renderer = last[1]
        return self.renderer


def save_png(fig: Figure, path: Path) -> Path:
    """Write ``fig`` to ``path`` as a PNG at :data:`DPI` (atomically), on the shared canvas."""
    _Canvas(fig)
    return atomic_write(
        path,
        lambda fh: fig.savefig(
            fh, format="png", dpi=DPI, pil_kwargs={"compress_level": PNG_COMPRESS_LEVEL}
        ),
    )


TITLE_AT_TOP = {"axes.titley": 1.0}


def plain_axes(fig: Figure, *spec):
    """``fig.add_subplot(*spec)``, a 2-D axes with its ticks at the bottom, whose title is
    fixed at the top edge (``axes.titley`` 1.0). That is where matplotlib's automatic title
    position puts it for such axes; finding it measures every y tick label at each draw
    (about a tenth of drawing a heatmap figure)."""
    with rc_context(TITLE_AT_TOP):
        return fig.add_subplot(*spec)


def cell_edges(values: np.ndarray) -> np.ndarray:
    """Cell edges around sorted grid values (midpoints; half a step beyond the ends)."""
    values = np.asarray(values, dtype=np.float64)
    if values.size == 1:
        return np.array([values[0] - 0.025, values[0] + 0.025])
    mid = (values[1:] + values[:-1]) / 2.0
    return np.concatenate(([2 * values[0] - mid[0]], mid, [2 * values[-1] - mid[-1]]))


def heat_cells(ax, po: np.ndarray, pc: np.ndarray, z: np.ndarray, cmap: str, norm: Normalize):
    """``z[i, j]`` at ``(po[i], pc[j])`` as coloured cells on ``ax`` (p_chase across,
    p_obstacle up), grey (:data:`NO_VALUE`) where ``z`` is NaN; returns the mesh."""
    ax.set_facecolor(NO_VALUE)
    return ax.pcolormesh(
        cell_edges(pc), cell_edges(po), np.ma.masked_invalid(z), cmap=cmap, norm=norm
    )


def grid_ticks(ax, po: np.ndarray, pc: np.ndarray, labelsize: float) -> None:
    """Ticks of a heatmap over ``po`` x ``pc``: every value, every other one past six."""
    ticks_x = pc if pc.size <= 6 else pc[::2]
    ticks_y = po if po.size <= 6 else po[::2]
    ax.tick_params(labelsize=labelsize)  # before the ticks exist: each is made with it
    ax.set_xticks(ticks_x, [f"{v:g}" for v in ticks_x])
    ax.set_yticks(ticks_y, [f"{v:g}" for v in ticks_y])


__all__ = [
    "COLOURS",
    "DPI",
    "NAMES",
    "NO_VALUE",
    "PALETTE",
    "PNG_COMPRESS_LEVEL",
    "STYLES",
    "cell_edges",
    "check_style",
    "colour",
    "display_name",
    "grid_ticks",
    "heat_cells",
    "plain_axes",
    "save_png",
    "shown_as",
]
