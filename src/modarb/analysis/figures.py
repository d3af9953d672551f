"""The thesis's figures, redrawn from a stored run (never by rerunning a trial).

============ ======================================================================== ==========
file         shows                                                                    thesis
============ ======================================================================== ==========
fig4_tasks   an easy (p_obstacle 0.2) and a difficult (0.5) map of the run            Figure 4
fig5_...     Module Combination: success rate, steps to succeed, prizes collected in  Figure 5
             failed trials, as surfaces over p_obstacle x p_chase
fig7 .. 10   every arbitrator: cumulative reward, success rate, steps to succeed,     Figs 7-10
             prizes collected in failures; (a) surfaces over the grid, (b) against
             task difficulty p_obstacle + p_chase with 95 % interval bands
============ ======================================================================== ==========

Colours follow the thesis: Module Combination blue, Module Voting yellow-orange, Module
Selection red; a user arbitrator takes the colour it was registered with
(:func:`modarb.arbitration.register`), others the next colours of a fixed palette. When the
grid has a single value on an axis no surface exists, and panel (a) draws lines over the
other axis (or points, for a single setting) instead.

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
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from modarb._atomic import atomic_write
from modarb.analysis.metrics import (
    CUM_REWARD,
    METRICS,
    PERC_COLLECTED_FAILED,
    STEPS_SUCCESS,
    SUCCESS,
    Metric,
)
from modarb.analysis.run import Run, load_run, on_thesis_axis
from modarb.analysis.summary import summarize, summarize_by_difficulty
from modarb.arbitration import ARBITRATORS
from modarb.arbitration import NAMES as ARBITRATOR_NAMES
from modarb.arbitration import display_name as arbitrator_display_name

COLOURS = {"combination": "#1f4fd6", "voting": "#f2a200", "selection": "#d62728"}
"""Thesis colours (Chapter 4, 5): combination blue, voting yellow, selection red."""
PALETTE = ("#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#17becf", "#bcbd22")
"""Colours of further arbitrators, in order of appearance."""
NAMES = {
    **ARBITRATOR_NAMES,
    "ppo": "PPO (deep RL baseline)",
    "dqn": "DQN (deep RL baseline)",
}

EASY_P_OBSTACLE = 0.2
DIFFICULT_P_OBSTACLE = 0.5
"""The two maps of thesis Figure 4 (Chapter 3, 3)."""

DPI = 110


@dataclass(frozen=True)
class FigureSpec:
    """A figure file of :func:`draw_all` and its caption."""

    stem: str
    thesis: str
    caption: str
    metric: Metric | None = None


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
)
METRIC_FIGURES = (
    FigureSpec(
        "fig7_cum_reward",
        "Figure 7",
        "Cumulative reward of every arbitrator: (a) over "
        "p_obstacle x p_chase, (b) against task difficulty with 95 % t intervals.",
        CUM_REWARD,
    ),
    FigureSpec(
        "fig8_success",
        "Figure 8",
        "Success rate of every arbitrator: (a) over "
        "p_obstacle x p_chase, (b) against task difficulty with 95 % Wilson intervals.",
        SUCCESS,
    ),
    FigureSpec(
        "fig9_steps_success",
        "Figure 9",
        "Steps to complete a successful trial: (a) "
        "over p_obstacle x p_chase, (b) against task difficulty with 95 % t intervals.",
        STEPS_SUCCESS,
    ),
    FigureSpec(
        "fig10_perc_collected_failed",
        "Figure 10",
        "Percentage of prizes collected in "
        "failed trials: (a) over p_obstacle x p_chase, (b) against task difficulty with "
        "95 % t intervals.",
        PERC_COLLECTED_FAILED,
    ),
)
FIGURES = (FIG4, FIG5, *METRIC_FIGURES)
"""Every figure :func:`draw_all` can write, in thesis order."""


def _own_colour(arbitrator: str) -> str | None:
    """The thesis's colour of one of its three, or a registered user arbitrator's."""
    arb = ARBITRATORS.get(arbitrator)
    return COLOURS.get(arbitrator) or (arb.colour if arb is not None else None)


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
    """The name figures and reports show (a user arbitrator's registered label)."""
    return NAMES.get(arbitrator) or arbitrator_display_name(arbitrator)


def _save(fig: Figure, path: Path) -> Path:
    FigureCanvasAgg(fig)
    return atomic_write(path, lambda fh: fig.savefig(fh, format="png", dpi=DPI))


def _col(table: pa.Table, name: str) -> np.ndarray:
    return table.column(name).to_numpy(zero_copy_only=False).astype(np.float64)


def _rows(table: pa.Table, arbitrator: str) -> pa.Table:
    arb = np.asarray(table.column("arbitrator").to_pylist(), dtype=object)
    return table.filter(pa.array(arb == arbitrator))


def _grid(
    summary: pa.Table, arbitrator: str, column: str, po: np.ndarray, pc: np.ndarray
) -> np.ndarray:
    """``values[i, j]`` at ``(po[i], pc[j])``; nan where the run has no such setting/value."""
    t = _rows(summary, arbitrator)
    out = np.full((po.size, pc.size), np.nan)
    i = np.searchsorted(po, _col(t, "p_obstacle"))
    j = np.searchsorted(pc, _col(t, "p_chase"))
    out[i, j] = _col(t, column)
    return out


# --- Figure 4 ---------------------------------------------------------------------------------


def _task_seed(run: Run, p_obstacle: float) -> tuple[int, str, dict | None]:
    """The seed of a stored trial at ``p_obstacle`` (lowest p_chase, then map index), or the
    manifest's seed when the run has none there."""
    t = run.trials
    po = _col(t, "p_obstacle")
    rows = np.nonzero(np.isclose(po, p_obstacle, rtol=0.0, atol=1e-9))[0]
    if rows.size:
        pc = _col(t, "p_chase")[rows]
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
        ax = fig.add_subplot(1, 2, k + 1)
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
    return _save(fig, path)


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
    ax = fig.add_subplot(*pos)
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


def figure_combination(
    run: Run, summary: pa.Table, path: Path, arbitrator: str = "combination"
) -> Path:
    """Figure 5: ``arbitrator``'s success rate, steps to succeed and prizes collected in
    failed trials over the grid (top to bottom)."""
    po, pc = run.grid()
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
    return _save(fig, path)


def figure_metric(
    run: Run, summary: pa.Table, by_difficulty: pa.Table, spec: FigureSpec, path: Path
) -> Path:
    """Figures 7-10 for ``spec.metric``: (a) every arbitrator over the grid, (b) against task
    difficulty with 95 % interval bands."""
    metric = spec.metric
    assert metric is not None
    po, pc = run.grid()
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

    bx = fig.add_subplot(1, 2, 2)
    for k, arb in enumerate(order):
        t = _rows(by_difficulty, arb)
        x = _col(t, "task_difficulty")
        y = _col(t, metric.mean_col) * metric.scale
        lo, hi = _clip(
            metric,
            _col(t, metric.lo_col) * metric.scale,
            _col(t, metric.hi_col) * metric.scale,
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
    handles = [Patch(color=colour(a, order), label=display_name(a)) for a in order]
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), frameon=False, fontsize=9)
    fig.suptitle(f"{spec.thesis}: {metric.label}", fontsize=12)
    fig.subplots_adjust(
        left=0.04 if is_3d else 0.06, right=0.98, top=0.88, bottom=0.16, wspace=0.18
    )
    return _save(fig, path)


def draw_all(run_dir: str | os.PathLike[str]) -> list[Path]:
    """Draw every figure of :data:`FIGURES` from the stored run into ``run_dir/figures/``.

    Figure 5 is skipped when the run has no ``combination`` trials. Returns the PNG paths,
    in thesis order. Raises ``ValueError`` for a missing or malformed run (see
    :func:`~modarb.analysis.run.load_run`).
    """
    return draw_run(load_run(run_dir))


def draw_run(run: Run, out_dir: str | os.PathLike[str] | None = None) -> list[Path]:
    """Draw every figure of :data:`FIGURES` from ``run``'s trials into ``out_dir/figures/``
    (default: the run folder's), as :func:`draw_all` does; ``run`` may hold more rows than
    its folder's trials (e.g. deep baselines beside the arbitrators,
    :func:`modarb.analysis.joint.join_baselines`). A run under the original rules is drawn
    on the thesis's p_chase axis (its chase probability + 0.5), as the thesis's figures are."""
    out = (run.path if out_dir is None else Path(out_dir)) / "figures"
    run = on_thesis_axis(run)
    summary = summarize(run.trials)
    by_difficulty = summarize_by_difficulty(run.trials)
    paths = [figure_tasks(run, out / f"{FIG4.stem}.png")]
    if "combination" in run.arbitrators:
        paths.append(figure_combination(run, summary, out / f"{FIG5.stem}.png"))
    for spec in METRIC_FIGURES:
        paths.append(figure_metric(run, summary, by_difficulty, spec, out / f"{spec.stem}.png"))
    return paths


__all__ = [
    "COLOURS",
    "FIGURES",
    "METRICS",
    "FigureSpec",
    "colour",
    "draw_all",
    "draw_run",
    "figure_combination",
    "figure_metric",
    "figure_tasks",
]
