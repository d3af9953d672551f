"""Figures of a run beside the thesis's published result tables (the plots of
:mod:`modarb.analysis.published`'s comparisons).

:func:`draw_published` writes ``published_differences.png`` (ours - published success rate
per setting, with the settings that differ marked), ``published_fig5_combination.png`` and
``published_fig7_cum_reward.png`` .. ``published_fig10_perc_collected_failed.png``: (a) ours
beside the published values on one colour scale, (b) against task difficulty on the thesis's
axis. Drawn in :mod:`modarb.analysis.plotstyle`'s look; nothing here runs the engine.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Rectangle

from modarb.analysis.metrics import PERC_COLLECTED_FAILED, STEPS_SUCCESS, SUCCESS, column_floats
from modarb.analysis.plotstyle import (
    cell_edges,
    colour,
    display_name,
    grid_ticks,
    heat_cells,
    plain_axes,
    save_png,
)
from modarb.analysis.published import (
    PUBLISHED_AXIS_LABEL,
    PUBLISHED_REWARD_COLS,
    THESIS_AXIS_SHIFT,
    PublishedComparison,
)


@dataclass(frozen=True)
class _Shown:
    """A criterion as the published figures show it."""

    name: str
    ours: str
    """Column prefix (or column) of ours in a comparison table."""
    published: str
    """Column of the published value in a comparison table."""
    label: str
    scale: float
    thesis: str
    stem: str
    cmap: str


SHOWN = {
    "cum_reward": _Shown(
        "cum_reward",
        "cum_reward_published_mean",
        "published_cum_reward",
        "cumulative reward (capture +100, as published)",
        1.0,
        "Figure 7",
        "published_fig7_cum_reward",
        "viridis",
    ),
    "success": _Shown(
        "success",
        "success_rate",
        "published_success_rate",
        "success rate (%)",
        100.0,
        "Figure 8",
        "published_fig8_success",
        "viridis",
    ),
    "steps_success": _Shown(
        "steps_success",
        "steps_mean",
        "published_steps",
        "steps to succeed (successful trials)",
        1.0,
        "Figure 9",
        "published_fig9_steps_success",
        "viridis_r",
    ),
    "perc_collected_failed": _Shown(
        "perc_collected_failed",
        "collected_mean",
        "published_collected",
        "prizes collected in failed trials (%)",
        100.0,
        "Figure 10",
        "published_fig10_perc_collected_failed",
        "viridis",
    ),
}
"""Figures 7-10 in thesis order; Figure 5 shows success, steps and collected."""
DIFFERENCES_STEM = "published_differences"
_GREY_NOTE = "grey cell: no value (no success for steps, no failure for prizes collected)"
FIG5_STEM = "published_fig5_combination"


def _axes_grid(table: pa.Table) -> tuple[np.ndarray, np.ndarray]:
    po, pc = column_floats(table, "p_obstacle"), column_floats(table, "p_chase_thesis")
    return np.unique(po), np.unique(pc)


def _on_grid(table: pa.Table, column: str, po: np.ndarray, pc: np.ndarray) -> np.ndarray:
    """``z[i, j]`` at ``(po[i], pc[j])`` (NaN where the table has no such row)."""
    z = np.full((po.size, pc.size), np.nan)
    i = np.searchsorted(po, column_floats(table, "p_obstacle"))
    j = np.searchsorted(pc, column_floats(table, "p_chase_thesis"))
    z[i, j] = column_floats(table, column)
    return z


def _heat(ax, po, pc, z, vmin, vmax, cmap, title):
    mesh = heat_cells(ax, po, pc, z, cmap, Normalize(vmin, vmax))
    ax.set_title(title, fontsize=9)
    ax.set_xlabel(PUBLISHED_AXIS_LABEL, fontsize=8)
    ax.set_ylabel("p_obstacle", fontsize=8)
    grid_ticks(ax, po, pc, 7)
    return mesh


def _limits(*arrays: np.ndarray) -> tuple[float, float]:
    values = np.concatenate([a[np.isfinite(a)] for a in arrays])
    if values.size == 0:
        return 0.0, 1.0
    lo, hi = float(values.min()), float(values.max())
    return (lo, hi) if hi > lo else (lo - 0.5, hi + 0.5)


def _values(comp: PublishedComparison, shown: _Shown) -> tuple[np.ndarray, np.ndarray]:
    """Ours and the published values of ``shown`` on the comparison's grid."""
    po, pc = _axes_grid(comp.table)
    return (
        _on_grid(comp.table, shown.ours, po, pc) * shown.scale,
        _on_grid(comp.table, shown.published, po, pc) * shown.scale,
    )


def _pair(
    fig,
    grid_cell,
    comp: PublishedComparison,
    shown: _Shown,
    title: str,
    xlabel: bool,
    limits: tuple[float, float],
):
    """Ours and the published values of one criterion side by side on the colour scale
    ``limits``; panel titles ``'{title}: ours'`` and ``'{title}: published'``."""

    po, pc = _axes_grid(comp.table)
    ours, pub = _values(comp, shown)
    vmin, vmax = limits
    sub = grid_cell.subgridspec(1, 3, width_ratios=(1, 1, 0.05), wspace=0.3)
    mesh = None
    for k, (z, who) in enumerate(((ours, "ours"), (pub, "published"))):
        ax = plain_axes(fig, sub[0, k])
        mesh = _heat(ax, po, pc, z, vmin, vmax, shown.cmap, f"{title}: {who}")
        if not xlabel:
            ax.set_xlabel("")
        if k:
            ax.set_ylabel("")
    cax = fig.add_subplot(sub[0, 2])
    cb = fig.colorbar(mesh, cax=cax)
    cb.ax.tick_params(labelsize=7)
    cb.set_label(shown.label, fontsize=7)


def figure_differences(comparisons: Sequence[PublishedComparison], path: Path) -> Path:
    """Heatmap of ours - published success rate (percentage points) per setting, one panel
    per arbitrator; a dot marks a setting that differs at 5 %, a black frame one that still
    differs after Holm's correction."""

    if not comparisons:
        raise ValueError("nothing to draw: no arbitrator with a published table")
    span = max(
        [5.0]
        + [
            float(np.nanmax(np.abs(column_floats(c.table, "difference")))) * 100.0
            for c in comparisons
        ]
    )
    m = len(comparisons)
    fig = Figure(figsize=(6.0 * m + 1.2, 6.0))
    gs = fig.add_gridspec(1, m + 1, width_ratios=(*([1.0] * m), 0.05), wspace=0.25)
    panels = [plain_axes(fig, gs[0, k]) for k in range(m)]
    mesh = None
    for ax, comp in zip(panels, comparisons, strict=True):
        po, pc = _axes_grid(comp.table)
        z = _on_grid(comp.table, "difference", po, pc) * 100.0
        mesh = _heat(
            ax,
            po,
            pc,
            z,
            -span,
            span,
            "RdBu_r",
            f"{display_name(comp.arbitrator)}: {comp.n_differ} of {comp.n_settings} differ "
            f"at 5%, {comp.n_differ_holm} after Holm",
        )
        differs = _on_grid(comp.table, "differs", po, pc) == 1.0
        holm_ = _on_grid(comp.table, "differs_holm", po, pc) == 1.0
        ex, ey = cell_edges(pc), cell_edges(po)
        for i, j in zip(*np.nonzero(holm_), strict=True):
            # add_artist: a frame lies inside the mesh, so the data limits need no update
            ax.add_artist(
                Rectangle(
                    (ex[j], ey[i]), ex[j + 1] - ex[j], ey[i + 1] - ey[i], fill=False, lw=1.6,
                    ec="black",
                )
            )  # fmt: skip
        i, j = np.nonzero(differs)
        if i.size:  # one line of dots (drawn above the frames, as lines are)
            ax.plot(pc[j], po[i], "o", color="black", ms=3.5, ls="")
    assert mesh is not None
    cb = fig.colorbar(mesh, cax=fig.add_subplot(gs[0, m]))
    cb.set_label("ours - published success rate (percentage points)", fontsize=8)
    cb.ax.tick_params(labelsize=7)
    fig.legend(
        handles=[
            Line2D([], [], marker="o", ls="", color="black", ms=4, label="differs at 5% (Fisher)"),
            Patch(fill=False, ec="black", lw=1.6, label="differs after Holm's correction"),
            Patch(color="#d9d9d9", label="no value"),
        ],
        loc="lower center",
        ncol=3,
        frameon=False,
        fontsize=8,
    )
    fig.suptitle("Success rate: ours minus the published tables, setting by setting", fontsize=11)
    fig.subplots_adjust(left=0.07, right=0.93, top=0.88, bottom=0.2)
    return save_png(fig, path)


def figure5_published(comparison: PublishedComparison, path: Path) -> Path:
    """Figure 5 (Module Combination's success rate, steps to succeed and prizes collected in
    failed trials) for ours beside the published table, one colour scale per criterion."""

    fig = Figure(figsize=(9.0, 11.5))
    gs = fig.add_gridspec(3, 1, hspace=0.4)
    for k, name in enumerate(("success", "steps_success", "perc_collected_failed")):
        shown = SHOWN[name]
        limits = _limits(*_values(comparison, shown))
        _pair(fig, gs[k], comparison, shown, shown.label, True, limits)
    fig.suptitle("Figure 5 beside the published table: Module Combination", fontsize=12)
    fig.text(0.5, 0.012, _GREY_NOTE, ha="center", fontsize=8)
    fig.subplots_adjust(left=0.08, right=0.9, top=0.93, bottom=0.06)
    return save_png(fig, path)


def _pooled_published(comp: PublishedComparison, shown: _Shown) -> tuple[np.ndarray, np.ndarray]:
    """Published values pooled by thesis task difficulty ``p_obstacle + p_chase_thesis``,
    weighted by the trials each mean is over (all, successful or failed ones)."""
    t = comp.table
    diff = np.round(column_floats(t, "p_obstacle") + column_floats(t, "p_chase_thesis"), 9)
    n = column_floats(t, "published_n")
    k = column_floats(t, "published_successes")
    weight = {"success": n, "cum_reward": n, "steps_success": k}.get(shown.name, n - k)
    value = column_floats(t, shown.published) * shown.scale
    xs = np.unique(diff)
    ys = []
    for x in xs:
        sel = (diff == x) & (weight > 0) & np.isfinite(value)
        ys.append(np.sum(value[sel] * weight[sel]) / np.sum(weight[sel]) if sel.any() else np.nan)
    return xs, np.asarray(ys)


def _ours_pooled(by_difficulty: pa.Table, arbitrator: str, shown: _Shown):
    arb = np.asarray(by_difficulty.column("arbitrator").to_pylist(), dtype=object)
    t = by_difficulty.filter(pa.array(arb == arbitrator))
    x = column_floats(t, "task_difficulty") + THESIS_AXIS_SHIFT
    metric = {
        "success": SUCCESS,
        "steps_success": STEPS_SUCCESS,
        "perc_collected_failed": PERC_COLLECTED_FAILED,
    }.get(shown.name)
    if metric is not None:
        cols = (metric.mean_col, metric.lo_col, metric.hi_col)
        y, lo, hi = (column_floats(t, c) * metric.scale for c in cols)
        low, high = metric.bounds
        return x, y, np.clip(lo, low, high), np.clip(hi, low, high)
    y, lo, hi = (column_floats(t, c) for c in PUBLISHED_REWARD_COLS)
    return x, y, lo, hi


def figure_metric_published(
    comparisons: Sequence[PublishedComparison],
    by_difficulty: pa.Table,
    name: str,
    path: Path,
) -> Path:
    """Figures 7-10 for criterion ``name`` (a key of ``SHOWN``): (a) ours beside the
    published values over p_obstacle x p_chase (thesis axis), per arbitrator with a table;
    (b) against task difficulty p_obstacle + p_chase (thesis axis): ours as lines with 95 %
    bands (every arbitrator of ``by_difficulty``), published as dashed lines."""

    shown = SHOWN[name]
    rows = max(1, len(comparisons))
    fig = Figure(figsize=(16.0, 4.3 * rows + 1.6))
    gs = fig.add_gridspec(rows, 2, width_ratios=(1.55, 1.0), wspace=0.16, hspace=0.5)
    for k, comp in enumerate(comparisons):
        # One colour scale per arbitrator (ours and published share it): arbitrators can
        # differ by far more than ours from the published, which a common scale would hide.
        limits = _limits(*_values(comp, shown))
        _pair(fig, gs[k, 0], comp, shown, display_name(comp.arbitrator), k == rows - 1, limits)
    bx = plain_axes(fig, gs[:, 1])
    order = list(dict.fromkeys(by_difficulty.column("arbitrator").to_pylist()))
    for arb in order:
        x, y, lo, hi = _ours_pooled(by_difficulty, arb, shown)
        c = colour(arb, order)
        bx.plot(x, y, color=c, marker="o", ms=3, lw=1.5)
        if np.isfinite(lo).any():
            bx.fill_between(x, lo, hi, color=c, alpha=0.2, lw=0)
    for comp in comparisons:
        x, y = _pooled_published(comp, shown)
        bx.plot(x, y, color=colour(comp.arbitrator, order), ls="--", marker="x", ms=5, lw=1.2)
    bx.set_xlabel("task difficulty = p_obstacle + p_chase (thesis axis)", fontsize=9)
    bx.set_ylabel(shown.label, fontsize=9)
    bx.grid(alpha=0.3)
    bx.tick_params(labelsize=8)
    bx.set_title("(b) against task difficulty; bands: our 95% intervals", fontsize=10)
    handles = [
        Line2D([], [], color=colour(a, order), lw=2, label=f"{display_name(a)} (ours)")
        for a in order
    ] + [
        Line2D(
            [],
            [],
            color=colour(c.arbitrator, order),
            ls="--",
            marker="x",
            label=f"{display_name(c.arbitrator)} (published)",
        )
        for c in comparisons
    ]
    bx.legend(handles=handles, fontsize=8, loc="best")
    fig.text(0.3, 0.91, "(a) ours beside the published table", fontsize=10, ha="center")
    if name in ("steps_success", "perc_collected_failed"):
        fig.text(0.3, 0.015, _GREY_NOTE, ha="center", fontsize=8)
    fig.suptitle(f"{shown.thesis} beside the published tables: {shown.label}", fontsize=12)
    fig.subplots_adjust(left=0.05, right=0.98, top=0.88, bottom=0.1)
    return save_png(fig, path)


def draw_published(
    comparisons: Sequence[PublishedComparison],
    by_difficulty: pa.Table,
    out_dir: str | os.PathLike[str],
) -> list[Path]:
    """Write the difference heatmap, Figure 5 (when combination is compared) and Figures
    7-10 beside the published values into ``out_dir`` (PNG files named ``published_*.png``);
    returns their paths. ``by_difficulty`` is
    :func:`~modarb.analysis.summary.summarize_by_difficulty` of the same run."""
    paths = published_figure_paths(comparisons, out_dir)
    figure_differences(comparisons, paths[0])
    rest = iter(paths[1:])
    for comp in comparisons:
        if comp.arbitrator == "combination":
            figure5_published(comp, next(rest))
    for name, path in zip(SHOWN, rest, strict=True):
        figure_metric_published(comparisons, by_difficulty, name, path)
    return paths


def published_figure_paths(
    comparisons: Sequence[PublishedComparison], out_dir: str | os.PathLike[str]
) -> list[Path]:
    """The files :func:`draw_published` writes for ``comparisons``, in its order."""
    out = Path(out_dir)
    paths = [out / f"{DIFFERENCES_STEM}.png"]
    paths += [out / f"{FIG5_STEM}.png" for c in comparisons if c.arbitrator == "combination"]
    return paths + [out / f"{shown.stem}.png" for shown in SHOWN.values()]


__all__ = [
    "DIFFERENCES_STEM",
    "FIG5_STEM",
    "SHOWN",
    "draw_published",
    "figure5_published",
    "figure_differences",
    "figure_metric_published",
    "published_figure_paths",
]
