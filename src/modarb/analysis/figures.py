"""The thesis's figures, redrawn from a stored run (never by rerunning a trial).

============ ======================================================================== ==========
file         shows                                                                    thesis
============ ======================================================================== ==========
fig4_tasks   an easy (p_obstacle 0.2) and a difficult (0.5) map of the run            Figure 4
fig5_...     Module Combination: success rate, steps to succeed, prizes collected in  Figure 5
             failed trials, over p_obstacle x p_chase
fig7 .. 10   every arbitrator: cumulative reward, success rate, steps to succeed,     Figs 7-10
             prizes collected in failures; (a) over the grid, (b) against task
             difficulty p_obstacle + p_chase with 95 % interval bands
============ ======================================================================== ==========

**Styles.** ``style="heatmap"`` (the default) draws each grid panel as a heatmap over
p_obstacle (rows) x p_chase (columns) with the value printed in every cell: in Figures 7-10
one heatmap per arbitrator, all on one colour scale, and below them one heatmap per
arbitrator of its paired difference from the reference arbitrator, Module Combination
unless another is chosen (:func:`difference_grid`: the mean over the maps both played of
``arbitrator - reference``), on a diverging scale centred at 0 and oriented so that blue is
better than the reference; a dot marks a setting whose
paired test (McNemar's exact test for success, Wilcoxon's signed-rank test otherwise;
:mod:`modarb.analysis.compare`) is significant at :data:`~modarb.analysis.compare.ALPHA`
uncorrected, a black frame one that stays significant after Holm's correction over the
settings. ``style="3d"`` draws the thesis's look: translucent surfaces, one per arbitrator,
stacked in one 3-D axes. Grey cells have no value (no success for steps, no failure for
prizes collected; no pair for a difference); hatched cells rest on fewer than
:data:`~modarb.analysis.metrics.MIN_N` trials (:func:`mark_low_n`), whose value is printed but
is not to be read like the others'.

Colours follow the thesis: Module Combination blue, Module Voting yellow-orange, Module
Selection red; a user arbitrator takes the colour it was registered with
(:func:`modarb.arbitration.register`), others the next colours of a fixed palette. When the
grid has a single value on an axis no heatmap or surface is drawn, and panel (a) draws lines
over the other axis (or points, for a single setting) instead, in either style.

Figures are built on :class:`matplotlib.figure.Figure` with the Agg canvas, so drawing never
touches pyplot's global state or needs a display.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
from matplotlib.artist import Artist
from matplotlib.collections import PathCollection
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.font_manager import FontProperties
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Rectangle
from matplotlib.path import Path as MplPath
from matplotlib.textpath import TextPath, TextToPath
from matplotlib.transforms import Affine2D

from modarb.analysis.compare import ALPHA, compare_settings
from modarb.analysis.metrics import (
    CUM_REWARD,
    METRICS,
    MIN_N,
    N_COLUMNS,
    PERC_COLLECTED_FAILED,
    STEPS_SUCCESS,
    SUCCESS,
    Metric,
    column_floats,
)
from modarb.analysis.plotstyle import (
    COLOURS,
    STYLES,
    cell_edges,
    check_style,
    colour,
    display_name,
    grid_ticks,
    heat_cells,
    plain_axes,
    save_png,
    shown_as,
)
from modarb.analysis.run import Run, load_run, on_thesis_axis
from modarb.analysis.stats import holm
from modarb.analysis.summary import summarize, summarize_by_difficulty

REFERENCE = "combination"
"""The arbitrator every other is compared with in the difference heatmaps."""

EASY_P_OBSTACLE = 0.2
DIFFICULT_P_OBSTACLE = 0.5
"""The two maps of thesis Figure 4 (Chapter 3, 3)."""

_MARKS = (
    "a dot marks a setting whose paired test is significant at 5% (uncorrected), a black "
    "frame one still significant after Holm's correction over the settings"
)


@dataclass(frozen=True)
class FigureSpec:
    """A figure file of :func:`draw_all` and its captions."""

    stem: str
    thesis: str
    caption: str
    """Caption of the ``3d`` style (and of figures that have one style)."""
    metric: Metric | None = None
    heatmap_caption: str | None = None
    """Caption of the ``heatmap`` style; None: as :attr:`caption`."""

    def caption_for(self, style: str, reference: str = REFERENCE) -> str:
        """The caption of the figure as drawn in ``style``, its differences against
        ``reference``."""
        check_style(style)
        if style == "heatmap" and self.heatmap_caption is not None:
            if self.metric is not None:  # Figures 7-10: differences from the reference
                return self.heatmap_caption.replace(_REF_NAME, display_name(reference))
            return self.heatmap_caption
        return self.caption


def _test_name(metric: Metric) -> str:
    return "McNemar's exact test" if metric.kind == "binary" else "Wilcoxon's signed-rank test"


_REF_NAME = "Module Combination"
"""How the captions of Figures 7-10 name the reference (:meth:`FigureSpec.caption_for`)."""


def _metric_spec(stem: str, thesis: str, noun: str, interval: str, metric: Metric) -> FigureSpec:
    return FigureSpec(
        stem,
        thesis,
        f"{noun} of every arbitrator: (a) over p_obstacle x p_chase, (b) against task "
        f"difficulty with 95 % {interval} intervals.",
        metric,
        f"{noun} of every arbitrator: (a) one heatmap per arbitrator over p_obstacle x "
        "p_chase on one colour scale, values in the cells; below, each arbitrator minus "
        f"{_REF_NAME}, paired map by map ({_test_name(metric)}; blue: better than "
        f"{_REF_NAME}; {_MARKS}); (b) against task difficulty with 95 % {interval} "
        "intervals.",
    )


FIG4 = FigureSpec(
    "fig4_tasks",
    "Figure 4",
    "An easy task (left, p_obstacle = 0.2) and a difficult task (right, "
    "p_obstacle = 0.5), redrawn from the seeds of stored trials.",
)
FIG5 = FigureSpec(
    "fig5_combination",
    "Figure 5",
    "Module Combination: success rate (top), number of steps to succeed "
    "(middle), percentage of prizes collected before failing (bottom), over "
    "p_obstacle x p_chase.",
    heatmap_caption="Module Combination: success rate (left), number of steps to succeed "
    "(middle), percentage of prizes collected before failing (right), as heatmaps over "
    "p_obstacle x p_chase with the values in the cells.",
)
METRIC_FIGURES = (
    _metric_spec("fig7_cum_reward", "Figure 7", "Cumulative reward", "t", CUM_REWARD),
    _metric_spec("fig8_success", "Figure 8", "Success rate", "Wilson", SUCCESS),
    _metric_spec(
        "fig9_steps_success",
        "Figure 9",
        "Steps to complete a successful trial",
        "t",
        STEPS_SUCCESS,
    ),
    _metric_spec(
        "fig10_perc_collected_failed",
        "Figure 10",
        "Percentage of prizes collected in failed trials",
        "t",
        PERC_COLLECTED_FAILED,
    ),
)
FIGURES = (FIG4, FIG5, *METRIC_FIGURES)
"""Every figure :func:`draw_all` can write, in thesis order."""


def default_reference(arbitrators: list[str]) -> str:
    """The arbitrator the others are compared with when none is chosen: Module Combination
    when the run has it (the thesis's reference), else the run's first arbitrator."""
    return REFERENCE if REFERENCE in arbitrators or not arbitrators else arbitrators[0]


def check_reference(run: Run, reference: str | None) -> str:
    """``reference`` if it is one of ``run``'s arbitrators (None: :func:`default_reference`),
    else ``ValueError`` naming the run's arbitrators."""
    order = run.arbitrators
    if reference is None:
        return default_reference(order)
    if reference not in order:
        raise ValueError(
            f"reference must be one of this run's arbitrators ({', '.join(order)}), "
            f"got {reference!r}"
        )
    return reference


def _rows(table: pa.Table, arbitrator: str) -> pa.Table:
    arb = np.asarray(table.column("arbitrator").to_pylist(), dtype=object)
    return table.filter(pa.array(arb == arbitrator))


def _grid(
    summary: pa.Table, arbitrator: str, column: str, po: np.ndarray, pc: np.ndarray
) -> np.ndarray:
    """``values[i, j]`` at ``(po[i], pc[j])``; nan where the run has no such setting/value."""
    t = _rows(summary, arbitrator)
    out = np.full((po.size, pc.size), np.nan)
    i = np.searchsorted(po, column_floats(t, "p_obstacle"))
    j = np.searchsorted(pc, column_floats(t, "p_chase"))
    out[i, j] = column_floats(t, column)
    return out


# --- Figure 4 ---------------------------------------------------------------------------------


def _task_seed(run: Run, p_obstacle: float) -> tuple[int, str, dict | None]:
    """The seed of a stored trial at ``p_obstacle`` (lowest p_chase, then map index), or the
    manifest's seed when the run has none there."""
    t = run.trials
    po = column_floats(t, "p_obstacle")
    rows = np.nonzero(np.isclose(po, p_obstacle, rtol=0.0, atol=1e-9))[0]
    if rows.size:
        pc = column_floats(t, "p_chase")[rows]
        mi = t.column("map_index").to_numpy(zero_copy_only=False)[rows]
        r = int(rows[np.lexsort((mi, pc))[0]])
        row = {
            c: t.column(c)[r].as_py()
            for c in ("seed", "p_chase", "map_index", "n_prizes", "n_obstacles")
        }
        return (
            int(row["seed"]),
            (f"seed {row['seed']} (trial of p_chase {row['p_chase']:g}, map {row['map_index']})"),
            row,
        )
    seed = int(run.setting("seed", 0))
    return seed, f"seed {seed} (the run's seed; no trial at this p_obstacle)", None


def figure_tasks(run: Run, path: Path) -> Path:
    """Figure 4: an easy and a difficult map, drawn with the env's renderer from stored seeds.

    Raises ``ValueError`` if a redrawn map does not match its stored trial's prize and obstacle
    counts (the run was then not made with this map generator or world size).
    """
    from modarb.domain import draw_map
    from modarb.domain.render import (
        AGENT_RGB,
        OBSTACLE_RGB,
        PREDATOR_RGB,
        PRIZE_RGB,
        render_rgb,
    )

    size = int(run.setting("size", 9))
    p_prize = float(run.setting("p_prize", 0.2))
    rules = str(run.setting("rules", "standard"))
    fig = Figure(figsize=(8.4, 4.6))
    for k, (p_obstacle, label) in enumerate(
        ((EASY_P_OBSTACLE, "Easy task"), (DIFFICULT_P_OBSTACLE, "Difficult task"))
    ):
        seed, where, row = _task_seed(run, p_obstacle)
        m = draw_map(size, p_prize, p_obstacle, seed, rules)
        if row is not None and (m.n_prizes, m.n_obstacles) != (row["n_prizes"], row["n_obstacles"]):
            raise ValueError(
                f"{run.path}: the map redrawn from {where} has {m.n_prizes} prizes and "
                f"{m.n_obstacles} obstacles, but the stored trial has {row['n_prizes']} and "
                f"{row['n_obstacles']}: size {size} or p_prize {p_prize} differ from the run's"
            )
        ax = plain_axes(fig, 1, 2, k + 1)
        ax.imshow(render_rgb(m.state, m.prize, m.obstacle), interpolation="nearest")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(f"{label}: p_obstacle = {p_obstacle:g}", fontsize=11)
        ax.set_xlabel(f"{where}\n{m.n_prizes} prizes, {m.n_obstacles} obstacles", fontsize=8)

    def rgb(c: tuple[int, int, int]) -> tuple[float, float, float]:
        return (c[0] / 255.0, c[1] / 255.0, c[2] / 255.0)

    handles: list[Artist] = [
        Line2D([], [], marker="o", ls="", color=rgb(c), markersize=8, label=n)
        for c, n in ((AGENT_RGB, "agent"), (PREDATOR_RGB, "predator"), (PRIZE_RGB, "prize"))
    ]
    handles.append(Patch(color=rgb(OBSTACLE_RGB), label="obstacle"))
    fig.legend(handles=handles, loc="lower center", ncol=4, frameon=False, fontsize=9)
    fig.subplots_adjust(left=0.03, right=0.97, top=0.92, bottom=0.2, wspace=0.1)
    return save_png(fig, path)


# --- surfaces ---------------------------------------------------------------------------------


def _surface_axes(fig: Figure, pos, po: np.ndarray, pc: np.ndarray):
    """A 3D axes when the grid spans both axes, else a 2D one."""
    if po.size > 1 and pc.size > 1:
        ax = fig.add_subplot(*pos, projection="3d")
        # Seen from the easy corner's side: p_obstacle grows to the right, p_chase to the back.
        ax.view_init(elev=25, azim=-50)
        ax.set_xlabel("p_obstacle", fontsize=8, labelpad=2)
        ax.set_ylabel("p_chase", fontsize=8, labelpad=2)
        ax.tick_params(labelsize=7, pad=0)
        return ax, True
    ax = plain_axes(fig, *pos)
    ax.grid(alpha=0.3)
    ax.tick_params(labelsize=8)
    if po.size > 1:
        ax.set_xlabel(f"p_obstacle (p_chase = {pc[0]:g})", fontsize=9)
    elif pc.size > 1:
        ax.set_xlabel(f"p_chase (p_obstacle = {po[0]:g})", fontsize=9)
    else:
        ax.set_xlabel(f"p_obstacle = {po[0]:g}, p_chase = {pc[0]:g}", fontsize=9)
    return ax, False


def _clip(
    metric: Metric, lo: np.ndarray, hi: np.ndarray, max_steps: float
) -> tuple[np.ndarray, np.ndarray]:
    """Interval ends clipped to the metric's possible range (steps also to ``max_steps``)."""
    low, high = metric.bounds
    if metric is STEPS_SUCCESS:
        high = min(high, max_steps)
    return np.clip(lo, low, high), np.clip(hi, low, high)


def _draw_over_grid(
    ax,
    is_3d: bool,
    summary: pa.Table,
    metric: Metric,
    arbitrator: str,
    po: np.ndarray,
    pc: np.ndarray,
    colour_: str,
    alpha: float,
    max_steps: float,
    offset: float = 0.0,
) -> None:
    """One arbitrator's metric over the grid: a surface, or a line/point with its interval."""
    z = _grid(summary, arbitrator, metric.mean_col, po, pc) * metric.scale
    if is_3d:
        x, y = np.meshgrid(po, pc, indexing="ij")
        ok = np.isfinite(z)
        if ok.sum() >= 3:
            # A nan cell (e.g. no success there) leaves a hole in the surface.
            ax.plot_surface(
                x,
                y,
                np.ma.masked_invalid(z),
                color=colour_,
                alpha=alpha,
                edgecolor=colour_,
                linewidth=0.3,
                shade=False,
            )
        ax.scatter(x[ok], y[ok], z[ok], color=colour_, s=3, depthshade=False)
        return
    lo, hi = _clip(
        metric,
        _grid(summary, arbitrator, metric.lo_col, po, pc).ravel() * metric.scale,
        _grid(summary, arbitrator, metric.hi_col, po, pc).ravel() * metric.scale,
        max_steps,
    )
    z = z.ravel()
    x = po if po.size > 1 else pc if pc.size > 1 else np.zeros(1)
    if x.size > 1:
        ax.plot(x, z, color=colour_, marker="o", markersize=3, lw=1.5)
        ax.fill_between(x, lo, hi, color=colour_, alpha=0.2, lw=0)
    else:
        _points(ax, np.array([offset]), z, lo, hi, colour_)
        ax.set_xlim(-0.5, 0.5)
        ax.set_xticks([])


def _points(ax, x, y, lo, hi, colour_: str) -> None:
    """Points with interval bars; a missing end (nan) draws no bar."""
    err = np.array([y - lo, hi - y])
    ax.errorbar(
        x,
        y,
        yerr=np.where(np.isfinite(err), err, 0.0),
        color=colour_,
        marker="o",
        capsize=4,
        lw=1.5,
        ls="none",
    )


def _max_steps(run: Run) -> float:
    value = run.setting("max_steps")
    return float(value) if value is not None else float("inf")


# --- heatmaps ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class DifferenceGrid:
    """``arbitrator - reference`` on one metric, setting by setting, paired map by map.

    Arrays have shape ``(len(p_obstacle), len(p_chase))``; ``diff`` is the mean paired
    difference in the summary's unit (rates as fractions), NaN where the two share no pair
    (e.g. steps where they never both succeeded); ``p_value`` the paired test's (NaN there
    too); ``significant`` is ``p_value < alpha``, ``significant_holm`` the same after Holm's
    step-down correction over the settings tested.
    """

    arbitrator: str
    reference: str
    metric: Metric
    alpha: float
    p_obstacle: np.ndarray
    p_chase: np.ndarray
    diff: np.ndarray
    p_value: np.ndarray
    significant: np.ndarray
    significant_holm: np.ndarray


def difference_grid(
    trials: pa.Table,
    metric: Metric,
    arbitrator: str,
    p_obstacle: np.ndarray,
    p_chase: np.ndarray,
    reference: str = REFERENCE,
    alpha: float = ALPHA,
) -> DifferenceGrid:
    """The paired test of ``arbitrator`` against ``reference`` in every setting of the grid
    ``p_obstacle x p_chase`` (:func:`~modarb.analysis.compare.compare_settings`: McNemar's
    exact test for a rate, Wilcoxon's signed-rank test otherwise). Raises ``ValueError`` as
    :func:`~modarb.analysis.compare.paired_samples` does (e.g. trials that are not paired)."""
    po = np.asarray(p_obstacle, dtype=np.float64)
    pc = np.asarray(p_chase, dtype=np.float64)
    comp = compare_settings(trials, metric, arbitrator, reference, alpha=alpha)
    diff = np.full((po.size, pc.size), np.nan)
    p = np.full((po.size, pc.size), np.nan)
    for (a, b), t in comp.tests.items():
        i, j = int(np.searchsorted(po, a)), int(np.searchsorted(pc, b))
        if i < po.size and j < pc.size and po[i] == a and pc[j] == b:
            diff[i, j] = t.diff
            p[i, j] = t.p_value
    tested = np.isfinite(p)
    adjusted = np.full_like(p, np.nan)
    adjusted[tested] = holm(p[tested])
    return DifferenceGrid(
        arbitrator=arbitrator,
        reference=reference,
        metric=metric,
        alpha=float(alpha),
        p_obstacle=po,
        p_chase=pc,
        diff=diff,
        p_value=p,
        significant=tested & (np.nan_to_num(p, nan=1.0) < alpha),
        significant_holm=tested & (np.nan_to_num(adjusted, nan=1.0) < alpha),
    )


def _decimals(*arrays: np.ndarray) -> int:
    """Decimals of the printed values: none once the largest magnitude reaches 10."""
    finite = [a[np.isfinite(a)] for a in arrays]
    finite = [a for a in finite if a.size]
    top = max((float(np.abs(a).max()) for a in finite), default=0.0)
    return 0 if top >= 10.0 else 1


def _text_colour(rgba) -> str:
    r, g, b = rgba[:3]
    return "white" if 0.299 * r + 0.587 * g + 0.114 * b < 0.5 else "black"


def _cell_font(ax, n_columns: int) -> float:
    """A font size that fits about five characters in a cell of ``ax``."""
    fig = ax.get_figure()
    width_pt = ax.get_position().width * fig.get_figwidth() * 72.0
    return round(float(np.clip(width_pt / max(1, n_columns) / 3.4, 5.5, 9.0)), 1)


_GLYPHS: dict[tuple[str, float], tuple[np.ndarray, np.ndarray, float]] = {}
"""Outline (vertices, codes) and advance width in points of each printed character, by
(character, font size)."""
_CELL_TEXTS: dict[tuple[str, float], MplPath] = {}
"""Outlines of printed cell values, centred on their origin, by (text, font size)."""


def _glyph(char: str, size: float) -> tuple[np.ndarray, np.ndarray, float]:
    key = (char, size)
    if key not in _GLYPHS:
        prop = FontProperties(size=size)
        path = TextPath((0.0, 0.0), char, prop=prop)
        width = TextToPath().get_text_width_height_descent(char, prop, ismath=False)[0]
        _GLYPHS[key] = (path.vertices.copy(), path.codes.copy(), float(width))
    return _GLYPHS[key]


def _glyphs(text: str, size: float) -> MplPath:
    """``text``'s outline at ``size`` points, centred horizontally on the origin and
    vertically on the digits' height, set from cached character outlines (digits and signs
    need no kerning)."""
    key = (text, size)
    if key not in _CELL_TEXTS:
        verts, codes, x = [], [], 0.0
        for ch in text:
            v, c, w = _glyph(ch, size)
            verts.append(v + np.array([x, 0.0]))
            codes.append(c)
            x += w
        height = _glyph("0", size)[0][:, 1].max()
        v = np.concatenate(verts) if verts else np.zeros((0, 2))
        _CELL_TEXTS[key] = MplPath(
            v - [x / 2.0, height / 2.0], np.concatenate(codes) if codes else None
        )
    return _CELL_TEXTS[key]


def _print_cells(ax, x, y, texts: list[str], colours: list[str], size: float) -> PathCollection:
    """``texts`` centred at data points ``(x, y)`` of ``ax``, as one collection of glyph
    outlines (a value in each of 121 cells of several panels costs seconds as separate
    ``Text`` artists, a fraction of a second this way)."""
    fig = ax.get_figure()
    points = Affine2D().scale(1.0 / 72.0) + fig.dpi_scale_trans
    col = PathCollection(
        [_glyphs(t, size) for t in texts],
        offsets=np.column_stack([x, y]) if len(texts) else np.zeros((0, 2)),
        offset_transform=ax.transData,
        transform=points,
        facecolors=colours,
        edgecolors="none",
        zorder=3,
    )
    ax.add_collection(col, autolim=False)
    return col


def _heatmap(
    ax,
    po: np.ndarray,
    pc: np.ndarray,
    z: np.ndarray,
    norm: Normalize,
    cmap: str,
    decimals: int,
    signed: bool = False,
):
    """``z[i, j]`` at ``(p_obstacle[i], p_chase[j])`` as coloured cells, each value printed in
    its cell; grey where ``z`` is NaN. Returns the mesh (for a colour bar)."""
    mesh = heat_cells(ax, po, pc, z, cmap, norm)
    fmt = f"{{:{'+' if signed else ''}.{decimals}f}}"
    i, j = np.nonzero(np.isfinite(z))
    texts = []
    for v in z[i, j]:
        text = fmt.format(v)
        if text.lstrip("+-") in ("0", "0.0"):  # a rounded zero has no sign
            text = text.lstrip("+-")
        texts.append(text)
    colours = [_text_colour(rgba) for rgba in mesh.cmap(norm(z[i, j]))]  # one colour lookup
    _print_cells(ax, pc[j], po[i], texts, colours, _cell_font(ax, pc.size))
    grid_ticks(ax, po, pc, 8)
    ax.set_xlabel("p_chase", fontsize=9)
    ax.set_ylabel("p_obstacle", fontsize=9)
    return mesh


LOW_N_HATCH = "////"
"""How a heatmap cell built on fewer than :data:`~modarb.analysis.metrics.MIN_N` trials is
marked: hatched over its colour (its value is still printed)."""


def trial_counts(
    summary: pa.Table, arbitrator: str, metric: Metric, po: np.ndarray, pc: np.ndarray
) -> np.ndarray:
    """``n[i, j]``: the trials behind ``metric``'s value at ``(po[i], pc[j])`` (all trials,
    the successful or the failed ones); 0 where the run has no such setting."""
    n = _grid(summary, arbitrator, N_COLUMNS[metric.applies_to], po, pc)
    return np.nan_to_num(n, nan=0.0)


def mark_low_n(ax, po: np.ndarray, pc: np.ndarray, n: np.ndarray) -> list[Rectangle]:
    """Hatch every cell of a heatmap whose value rests on 1 to ``MIN_N - 1`` trials (cells on
    none are grey already). Returns the hatched rectangles."""
    ex, ey = cell_edges(pc), cell_edges(po)
    out = []
    for i, j in zip(*np.nonzero((n > 0) & (n < MIN_N)), strict=True):
        rect = Rectangle(
            (ex[j], ey[i]), ex[j + 1] - ex[j], ey[i + 1] - ey[i], fill=False,
            hatch=LOW_N_HATCH, edgecolor="#555555", lw=0.0, zorder=3,
        )  # fmt: skip
        ax.add_patch(rect)
        out.append(rect)
    return out


def _low_n_handle() -> Patch:
    return Patch(
        facecolor="white", edgecolor="#555555", hatch=LOW_N_HATCH,
        label=f"fewer than {MIN_N} trials behind the value",
    )  # fmt: skip


def mark_significant(ax, grid: DifferenceGrid) -> tuple[Line2D, list[Rectangle]]:
    """Mark ``grid``'s significant settings on its heatmap ``ax``: a dot in the upper right
    corner of each cell significant at ``alpha`` (uncorrected), a black frame around each
    one significant after Holm. Returns the dots (one :class:`~matplotlib.lines.Line2D`
    whose data are the marked cells' corners) and the frames."""
    po, pc = grid.p_obstacle, grid.p_chase
    ex, ey = cell_edges(pc), cell_edges(po)
    i, j = np.nonzero(grid.significant)
    x = pc[j] + 0.3 * (ex[j + 1] - ex[j])
    y = po[i] + 0.3 * (ey[i + 1] - ey[i])
    (dots,) = ax.plot(x, y, "o", color="black", mec="white", mew=0.6, ms=4.0, ls="")
    frames = []
    for a, b in zip(*np.nonzero(grid.significant_holm), strict=True):
        rect = Rectangle(
            (ex[b], ey[a]), ex[b + 1] - ex[b], ey[a + 1] - ey[a], fill=False, lw=1.8, ec="black"
        )
        ax.add_artist(rect)  # inside the mesh: the data limits stand (add_patch's cost)
        frames.append(rect)
    return dots, frames


def _limits(arrays, bounds: tuple[float, float]) -> tuple[float, float, bool]:
    """``(lo, hi, clipped)``: a colour scale over the finite values of ``arrays`` within
    ``bounds``. An end whose most extreme 2 % of values lie further out than a fifth of the
    rest's range (e.g. cum_reward at p_chase 1, ten times the rest) is moved to that 2 %
    point, so one corner does not wash out the others; ``clipped`` says so (the colour bar
    then shows arrows, the cells still print their values)."""
    values = np.concatenate([a[np.isfinite(a)] for a in arrays] + [np.zeros(0)])
    if values.size == 0:
        return 0.0, 1.0, False
    lo, hi = float(values.min()), float(values.max())
    p_lo, p_hi = (float(v) for v in np.percentile(values, [2, 98]))
    clipped = False
    if p_hi > p_lo:
        if p_lo - lo > 0.2 * (p_hi - p_lo):
            lo, clipped = p_lo, True
        if hi - p_hi > 0.2 * (p_hi - p_lo):
            hi, clipped = p_hi, True
    if hi <= lo:
        lo, hi = lo - 0.5, hi + 0.5
    return max(lo, bounds[0]), min(hi, bounds[1]), clipped


def _span(diffs: list[np.ndarray]) -> tuple[float, float]:
    """``(span, top)``: the diverging scale runs over ``-span .. span``, the 95th percentile of
    the differences' magnitudes, so that one outlying setting does not wash out the rest
    (cells beyond it take the end colours; their values are printed); ``top`` is the largest
    magnitude."""
    mags = np.concatenate([np.abs(d[np.isfinite(d)]) for d in diffs] + [np.zeros(0)])
    if mags.size == 0 or not mags.max() > 0.0:
        return 1e-9, 0.0
    return float(np.percentile(mags, 95)) or float(mags.max()), float(mags.max())


def _cmap(metric: Metric) -> str:
    return "viridis" if metric.higher_is_better else "viridis_r"


def _has_surface(po: np.ndarray, pc: np.ndarray) -> bool:
    return po.size > 1 and pc.size > 1


def _combination_heatmaps(run: Run, summary: pa.Table, path: Path, arbitrator: str) -> Path:
    po, pc = run.grid()
    fig = Figure(figsize=(17.0, 6.8))
    gs = fig.add_gridspec(1, 3, wspace=0.22)
    for k, metric in enumerate((SUCCESS, STEPS_SUCCESS, PERC_COLLECTED_FAILED)):
        ax = plain_axes(fig, gs[0, k])
        z = _grid(summary, arbitrator, metric.mean_col, po, pc) * metric.scale
        lo, hi, clipped = _limits([z], metric.bounds)
        norm = Normalize(lo, hi)
        mesh = _heatmap(ax, po, pc, z, norm, _cmap(metric), _decimals(z))
        mark_low_n(ax, po, pc, trial_counts(summary, arbitrator, metric, po, pc))
        ax.set_title(metric.label, fontsize=10)
        cb = fig.colorbar(
            mesh,
            ax=ax,
            orientation="horizontal",
            fraction=0.05,
            pad=0.13,
            extend="both" if clipped else "neither",
        )
        cb.ax.tick_params(labelsize=8)
        cb.set_label(metric.short, fontsize=8)
    fig.suptitle(f"{FIG5.thesis}: {display_name(arbitrator)}", fontsize=12)
    fig.text(
        0.5,
        0.015,
        "grey cell: no value (no success for steps, no failure for prizes collected); "
        f"hatched cell: fewer than {MIN_N} trials behind the value",
        ha="center",
        fontsize=8,
    )
    fig.subplots_adjust(left=0.05, right=0.98, top=0.9, bottom=0.1)
    return save_png(fig, path)


def _metric_heatmaps(
    run: Run,
    summary: pa.Table,
    by_difficulty: pa.Table,
    spec: FigureSpec,
    path: Path,
    reference: str = REFERENCE,
) -> Path:
    metric = spec.metric
    assert metric is not None
    po, pc = run.grid()
    order = run.arbitrators
    others = [a for a in order if a != reference] if reference in order else []
    ref_name = display_name(reference)
    ncols = max(2, min(len(order), 3))
    rows_a = -(-len(order) // ncols)
    rows_b = -(-(len(others) + 1) // ncols)
    fig = Figure(figsize=(5.3 * ncols + 1.0, 4.9 * (rows_a + rows_b) + 1.6))
    gs = fig.add_gridspec(
        rows_a + rows_b, ncols + 1, width_ratios=(*([1.0] * ncols), 0.045), wspace=0.28,
        hspace=0.3,
    )  # fmt: skip

    values = {a: _grid(summary, a, metric.mean_col, po, pc) * metric.scale for a in order}
    lo, hi, clipped = _limits(list(values.values()), metric.bounds)
    norm = Normalize(lo, hi)
    decimals = _decimals(*values.values())
    mesh = None
    low_n = 0
    for k, arb in enumerate(order):
        ax = plain_axes(fig, gs[k // ncols, k % ncols])
        mesh = _heatmap(ax, po, pc, values[arb], norm, _cmap(metric), decimals)
        low_n += len(mark_low_n(ax, po, pc, trial_counts(summary, arb, metric, po, pc)))
        ax.set_title(f"(a) {display_name(arb)}", fontsize=10, color=colour(arb, order))
    assert mesh is not None
    cb = fig.colorbar(
        mesh, cax=fig.add_subplot(gs[:rows_a, ncols]), extend="both" if clipped else "neither"
    )
    cb.ax.tick_params(labelsize=8)
    cb.set_label(f"{metric.label}, every arbitrator on this scale", fontsize=9)

    grids: dict[str, DifferenceGrid | None] = {}
    for arb in others:
        try:
            grids[arb] = difference_grid(run.trials, metric, arb, po, pc, reference)
        except ValueError:  # not paired with the reference (other maps): no test
            grids[arb] = None
    diffs = [g.diff * metric.scale for g in grids.values() if g is not None]
    span, top = _span(diffs)
    dnorm = Normalize(-span, span)
    dcmap = "RdBu" if metric.higher_is_better else "RdBu_r"
    ddec = _decimals(*diffs)
    dmesh = None
    for k, arb in enumerate(others):
        ax = plain_axes(fig, gs[rows_a + k // ncols, k % ncols])
        g = grids[arb]
        if g is None:
            ax.text(0.5, 0.5, f"not paired with {ref_name}:\nno difference drawn",
                    ha="center", va="center", transform=ax.transAxes, fontsize=9)  # fmt: skip
            ax.set_axis_off()
            continue
        dmesh = _heatmap(ax, po, pc, g.diff * metric.scale, dnorm, dcmap, ddec, signed=True)
        mark_significant(ax, g)
        ax.set_title(
            f"{display_name(arb)} - {ref_name}: {int(g.significant.sum())} of "
            f"{int(np.isfinite(g.p_value).sum())} at 5%, {int(g.significant_holm.sum())} "
            "after Holm",
            fontsize=9,
        )
    if dmesh is not None:
        cb = fig.colorbar(
            dmesh,
            cax=fig.add_subplot(gs[rows_a:, ncols]),
            extend="both" if top > span else "neither",
        )
        cb.ax.tick_params(labelsize=8)
        unit = " (points)" if metric.scale == 100.0 else ""
        cb.set_label(
            f"arbitrator - {ref_name}{unit}; blue: better than {ref_name}",
            fontsize=9,
        )
    slot = len(others)
    bx = plain_axes(fig, gs[rows_a + slot // ncols, slot % ncols])
    _difficulty_panel(bx, by_difficulty, metric, order, _max_steps(run))
    handles: list[Artist] = [Patch(color=colour(a, order), label=display_name(a)) for a in order]
    if others:
        handles += [
            Line2D([], [], marker="o", ls="", color="black", mec="white", ms=5,
                   label=f"paired test p < {ALPHA:g} ({_test_name(metric)})"),
            Patch(fill=False, ec="black", lw=1.8, label="significant after Holm's correction"),
        ]  # fmt: skip
    if low_n:
        handles.append(_low_n_handle())
    handles.append(Patch(color="#d9d9d9", label="no value"))
    fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), 6), frameon=False,
               fontsize=9)  # fmt: skip
    height = fig.get_figheight()  # margins in inches, whatever the number of rows
    fig.suptitle(f"{spec.thesis}: {metric.label}", fontsize=13, y=1.0 - 0.2 / height)
    fig.subplots_adjust(left=0.05, right=0.95, top=1.0 - 0.85 / height, bottom=1.2 / height)
    return save_png(fig, path)


def _difficulty_panel(bx, by_difficulty: pa.Table, metric: Metric, order, max_steps) -> None:
    """Panel (b): every arbitrator against task difficulty with 95 % interval bands."""
    width = 0.6 / max(1, len(order))
    for k, arb in enumerate(order):
        t = _rows(by_difficulty, arb)
        x = column_floats(t, "task_difficulty")
        y = column_floats(t, metric.mean_col) * metric.scale
        lo, hi = _clip(
            metric,
            column_floats(t, metric.lo_col) * metric.scale,
            column_floats(t, metric.hi_col) * metric.scale,
            max_steps,
        )
        c = colour(arb, order)
        if x.size > 1:
            bx.plot(x, y, color=c, marker="o", markersize=3, lw=1.5)
            bx.fill_between(x, lo, hi, color=c, alpha=0.2, lw=0)
        else:  # one difficulty: arbitrators side by side around it
            _points(bx, np.array([(k - (len(order) - 1) / 2) * width]), y, lo, hi, c)
            bx.set_xlim(-0.5, 0.5)
            bx.set_xticks([0.0], [f"{x[0]:g}"] if x.size else [])
    bx.set_xlabel("task difficulty = p_obstacle + p_chase", fontsize=9)
    bx.set_ylabel(metric.label, fontsize=9)
    bx.grid(alpha=0.3)
    bx.tick_params(labelsize=8)
    bx.set_title("(b) against task difficulty; bands: 95 % intervals", fontsize=10)


def figure_combination(
    run: Run,
    summary: pa.Table,
    path: Path,
    arbitrator: str = "combination",
    style: str = "heatmap",
) -> Path:
    """Figure 5: ``arbitrator``'s success rate, steps to succeed and prizes collected in
    failed trials over the grid: heatmaps side by side, each on its own colour scale
    (``style="heatmap"``), or 3-D surfaces from top to bottom (``"3d"``)."""
    check_style(style)
    po, pc = run.grid()
    if style == "heatmap" and _has_surface(po, pc):
        return _combination_heatmaps(run, summary, path, arbitrator)
    surface = po.size > 1 and pc.size > 1
    fig = Figure(figsize=(6.0, 12.5) if surface else (6.0, 10.0))
    for k, metric in enumerate((SUCCESS, STEPS_SUCCESS, PERC_COLLECTED_FAILED)):
        ax, is_3d = _surface_axes(fig, (3, 1, k + 1), po, pc)
        _draw_over_grid(
            ax,
            is_3d,
            summary,
            metric,
            arbitrator,
            po,
            pc,
            colour(arbitrator, [arbitrator]),
            0.75,
            _max_steps(run),
        )
        if is_3d:
            ax.set_zlabel(metric.short, fontsize=8, labelpad=2)
        else:
            ax.set_ylabel(metric.short, fontsize=9)
        ax.set_title(metric.label, fontsize=10)
    fig.suptitle(f"{FIG5.thesis}: {display_name(arbitrator)}", fontsize=12)
    fig.subplots_adjust(
        left=0.0 if surface else 0.15,
        right=0.95,
        top=0.94 if surface else 0.92,
        bottom=0.03 if surface else 0.06,
        hspace=0.12 if surface else 0.45,
    )
    return save_png(fig, path)


def figure_metric(
    run: Run,
    summary: pa.Table,
    by_difficulty: pa.Table,
    spec: FigureSpec,
    path: Path,
    style: str = "heatmap",
    reference: str = REFERENCE,
) -> Path:
    """Figures 7-10 for ``spec.metric``: (a) every arbitrator over the grid (heatmaps with the
    paired differences from ``reference``, or stacked 3-D surfaces: ``style``), (b)
    against task difficulty with 95 % interval bands."""
    check_style(style)
    metric = spec.metric
    assert metric is not None
    po, pc = run.grid()
    if style == "heatmap" and _has_surface(po, pc):
        return _metric_heatmaps(run, summary, by_difficulty, spec, path, reference)
    order = run.arbitrators
    max_steps = _max_steps(run)
    fig = Figure(figsize=(13.0, 5.6))
    ax, is_3d = _surface_axes(fig, (1, 2, 1), po, pc)
    width = 0.6 / max(1, len(order))
    for k, arb in enumerate(order):
        _draw_over_grid(
            ax,
            is_3d,
            summary,
            metric,
            arb,
            po,
            pc,
            colour(arb, order),
            0.45,
            max_steps,
            offset=(k - (len(order) - 1) / 2) * width,
        )
    if is_3d:
        ax.set_zlabel(metric.short, fontsize=8, labelpad=2)
        ax.set_title("(a) over p_obstacle x p_chase", fontsize=10)
    else:
        ax.set_ylabel(metric.label, fontsize=9)
        ax.set_title("(a) over the grid (one value on an axis: no surface)", fontsize=10)

    bx = plain_axes(fig, 1, 2, 2)
    _difficulty_panel(bx, by_difficulty, metric, order, max_steps)
    handles = [Patch(color=colour(a, order), label=display_name(a)) for a in order]
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), frameon=False, fontsize=9)
    fig.suptitle(f"{spec.thesis}: {metric.label}", fontsize=12)
    fig.subplots_adjust(
        left=0.04 if is_3d else 0.06, right=0.98, top=0.88, bottom=0.16, wspace=0.18
    )
    return save_png(fig, path)


def draw_all(
    run_dir: str | os.PathLike[str], style: str = "heatmap", reference: str | None = None
) -> list[Path]:
    """Draw every figure of :data:`FIGURES` from the stored run into ``run_dir/figures/``,
    the grid panels in ``style`` (one of :data:`STYLES`), the paired differences against
    ``reference`` (default: :func:`default_reference`).

    Figure 5 is skipped when the run has no ``combination`` trials. Returns the PNG paths,
    in thesis order. Raises ``ValueError`` for a missing or malformed run (see
    :func:`~modarb.analysis.run.load_run`), an unknown style or reference.
    """
    check_style(style)
    return draw_run(load_run(run_dir), style=style, reference=reference)


def draw_run(
    run: Run,
    out_dir: str | os.PathLike[str] | None = None,
    style: str = "heatmap",
    reference: str | None = None,
) -> list[Path]:
    """Draw every figure of :data:`FIGURES` from ``run``'s trials into ``out_dir/figures/``
    (default: the run folder's), as :func:`draw_all` does; ``run`` may hold more rows than
    its folder's trials (e.g. deep baselines beside the arbitrators,
    :func:`modarb.analysis.joint.join_baselines`). A run under the original rules is drawn
    on the thesis's p_chase axis (its chase probability + 0.5), as the thesis's figures are.
    User arbitrators that are not registered here are named and coloured as the run
    recorded them (:func:`shown_as`)."""
    check_style(style)
    ref = check_reference(run, reference)
    out = (run.path if out_dir is None else Path(out_dir)) / "figures"
    run = on_thesis_axis(run)
    summary = summarize(run.trials)
    by_difficulty = summarize_by_difficulty(run.trials)
    with shown_as(run):
        paths = [figure_tasks(run, out / f"{FIG4.stem}.png")]
        if "combination" in run.arbitrators:
            paths.append(figure_combination(run, summary, out / f"{FIG5.stem}.png", style=style))
        for spec in METRIC_FIGURES:
            paths.append(
                figure_metric(
                    run, summary, by_difficulty, spec, out / f"{spec.stem}.png", style, ref
                )
            )
    return paths


__all__ = [
    "COLOURS",
    "FIGURES",
    "METRICS",
    "REFERENCE",
    "STYLES",
    "DifferenceGrid",
    "FigureSpec",
    "cell_edges",
    "check_reference",
    "check_style",
    "colour",
    "default_reference",
    "difference_grid",
    "draw_all",
    "draw_run",
    "figure_combination",
    "figure_metric",
    "figure_tasks",
    "mark_low_n",
    "mark_significant",
    "shown_as",
    "trial_counts",
]
