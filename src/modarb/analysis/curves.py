"""Learning curves: reward and success against env steps, for every learner of modarb.

One table layout, :data:`CURVE_SCHEMA`, for module training (one series per class), the
in-task learners (W-learning, on-policy refinement) and the deep baselines; each row is one
point: the mean over a window of consecutive episodes, placed at the episodes and env steps
done by the end of that window. The commands that train write the table and its figure
beside their output (:func:`curve_paths`)::

    modarb train --out modules.npz     -> modules.curves.csv, modules.curves.png
    modarb wlearn ... --out m-w.npz    -> m-w.curves.csv, m-w.curves.png
    modarb refine ... --out m-r.npz    -> m-r.curves.csv, m-r.curves.png
    modarb baseline --out runs/ppo     -> runs/ppo/curves.png (its table is progress.csv)

The curves come from what the learners record anyway (the trainer's per-block counts, the
in-task learners' per-episode statistics, the baseline's progress reports); drawing one
reruns nothing.
"""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from modarb._atomic import atomic_write
from modarb.analysis.plotstyle import save_png
from modarb.modules.training import CURVE_POINTS

CURVE_SCHEMA = pa.schema(
    [
        pa.field("series", pa.string()),
        pa.field("episodes", pa.int64()),
        pa.field("env_steps", pa.int64()),
        pa.field("window_episodes", pa.int64()),
        pa.field("cum_reward", pa.float64()),
        pa.field("success_rate", pa.float64()),
    ]
)
"""Columns of a curve table. ``series``: the module class, learner or baseline the row is
of; ``episodes`` and ``env_steps``: how many the series had finished at this point;
``window_episodes``: the episodes the point averages (those just before it);
``cum_reward``: their mean undiscounted reward; ``success_rate``: their share of successes,
0 to 1."""


def curve_table(
    series: str,
    window_episodes: np.ndarray,
    window_steps: np.ndarray,
    cum_reward: np.ndarray,
    success_rate: np.ndarray,
) -> pa.Table:
    """One series' curve from consecutive windows: each window's episodes, env steps, mean
    reward and success rate (windows without an episode are left out)."""
    n_ep = np.asarray(window_episodes, dtype=np.int64)
    keep = n_ep > 0
    return pa.table(
        {
            "series": pa.array([series] * int(keep.sum()), type=pa.string()),
            "episodes": np.cumsum(n_ep)[keep],
            "env_steps": np.cumsum(np.asarray(window_steps, dtype=np.int64))[keep],
            "window_episodes": n_ep[keep],
            "cum_reward": np.asarray(cum_reward, dtype=np.float64)[keep],
            "success_rate": np.asarray(success_rate, dtype=np.float64)[keep],
        },
        schema=CURVE_SCHEMA,
    )


MIN_WINDOW = 100
"""Fewest episodes a point of :func:`episode_curve` averages by default (when there are that
many): task episodes vary with their drawn map and setting, so a point needs many."""


def episode_curve(
    series: str,
    steps: np.ndarray,
    cum_reward: np.ndarray,
    success: np.ndarray,
    points: int | None = None,
) -> pa.Table:
    """A curve from per-episode ``steps``, ``cum_reward`` and ``success`` (in order): the
    ``n`` episodes in ``min(points, n)`` consecutive windows of (nearly) equal size;
    ``points`` defaults to ``n // MIN_WINDOW`` within ``1 .. CURVE_POINTS``."""
    steps = np.asarray(steps, dtype=np.int64)
    n = len(steps)
    if points is None:
        points = min(CURVE_POINTS, max(1, n // MIN_WINDOW))
    if isinstance(points, bool) or not isinstance(points, int) or points < 1:
        raise ValueError(f"points must be an integer >= 1, got {points!r}")
    if not n:
        return CURVE_SCHEMA.empty_table()
    window = np.arange(n) * min(points, n) // n
    count = np.bincount(window)
    return curve_table(
        series,
        count,
        np.bincount(window, weights=steps).astype(np.int64),
        np.bincount(window, weights=np.asarray(cum_reward, dtype=np.float64)) / count,
        np.bincount(window, weights=np.asarray(success, dtype=np.float64)) / count,
    )


def training_curves(curves: Mapping[str, Any]) -> pa.Table:
    """The curves of module training, one series per class: ``curves`` maps class names to
    :class:`~modarb.modules.training.TrainingCurve` (from
    :func:`~modarb.modules.training.train_modules_curves`)."""
    tables = [
        curve_table(name, c.episodes, c.env_steps, c.cum_reward, c.success_rate)
        for name, c in curves.items()
    ]
    return pa.concat_tables(tables) if tables else CURVE_SCHEMA.empty_table()


def intask_curve(result: Any, series: str, points: int | None = None) -> pa.Table:
    """The curve of an in-task learner's run (an
    :class:`~modarb.engine.intask.InTaskResult`): task reward and success of its episodes
    while it learned."""
    return episode_curve(series, result.steps, result.cum_reward, result.success, points)


def baseline_curve(run_dir: str | os.PathLike[str]) -> pa.Table:
    """The curve of a deep baseline's training, read from its folder's ``progress.csv``:
    each progress report is a point, averaging the (up to) 200 training episodes that
    finished last."""
    from modarb.baselines.deep import PROGRESS, load_baseline_manifest

    folder = Path(run_dir)
    manifest = load_baseline_manifest(folder)
    path = folder / PROGRESS
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ValueError(f"{str(path)!r} cannot be read ({exc.strerror})") from None
    rows = list(csv.DictReader(io.StringIO(text)))
    need = {"timesteps", "episodes", "recent_success", "recent_cum_reward"}
    if rows and not need <= set(rows[0]):
        raise ValueError(f"{str(path)!r} lacks the columns {sorted(need - set(rows[0]))}")
    try:
        episodes = np.array([int(r["episodes"]) for r in rows], dtype=np.int64)
        data = {
            "env_steps": np.array([int(r["timesteps"]) for r in rows], dtype=np.int64),
            "cum_reward": np.array([float(r["recent_cum_reward"]) for r in rows]),
            "success_rate": np.array([float(r["recent_success"]) for r in rows]),
        }
    except ValueError:
        raise ValueError(f"{str(path)!r} holds a value that is not a number") from None
    keep = episodes > 0
    config = manifest.get("config")
    if not isinstance(config, dict):
        config = {}
    name = str(config.get("name") or config.get("algo") or "baseline")
    return pa.table(
        {
            "series": pa.array([name] * int(keep.sum()), type=pa.string()),
            "episodes": episodes[keep],
            "env_steps": data["env_steps"][keep],
            "window_episodes": np.minimum(episodes[keep], 200),
            "cum_reward": data["cum_reward"][keep],
            "success_rate": data["success_rate"][keep],
        },
        schema=CURVE_SCHEMA,
    )


def plot_curves(table: pa.Table, title: str) -> Figure:
    """Two panels against env steps: mean reward per episode and success rate, one line per
    series (a series' x axis is its own env steps)."""
    if table.schema.remove_metadata() != CURVE_SCHEMA:
        raise ValueError("table must have the curve columns (CURVE_SCHEMA)")
    fig = Figure(figsize=(10.5, 4.0), layout="constrained")
    FigureCanvasAgg(fig)
    ax_r, ax_s = fig.subplots(1, 2)
    series = table.column("series").to_pylist()
    x = np.asarray(table.column("env_steps"))
    reward = np.asarray(table.column("cum_reward"))
    success = np.asarray(table.column("success_rate"))
    names = list(dict.fromkeys(series))
    for name in names:
        rows = np.array([s == name for s in series], dtype=bool)
        marker = "o" if rows.sum() < 30 else None
        ax_r.plot(x[rows], reward[rows], label=name, marker=marker, ms=3, lw=1.4)
        ax_s.plot(x[rows], success[rows], label=name, marker=marker, ms=3, lw=1.4)
    ax_r.set_ylabel("mean reward per episode")
    ax_s.set_ylabel("success rate")
    ax_s.set_ylim(-0.02, 1.02)
    for ax in (ax_r, ax_s):
        ax.set_xlabel("env steps")
        ax.grid(True, alpha=0.3)
        ax.ticklabel_format(axis="x", style="sci", scilimits=(-3, 4))
    if names:
        ax_s.legend(loc="best", fontsize=8)
    fig.suptitle(title)
    return fig


def curve_paths(out: str | os.PathLike[str]) -> tuple[Path, Path]:
    """Where the curve table and figure of an output go: ``NAME.curves.csv`` and
    ``NAME.curves.png`` beside a file ``NAME.EXT``, ``curves.csv`` and ``curves.png`` inside
    a folder."""
    out = Path(out)
    if out.is_dir():
        return out / "curves.csv", out / "curves.png"
    stem = out.with_suffix("") if out.suffix else out
    return (
        stem.with_name(stem.name + ".curves.csv"),
        stem.with_name(stem.name + ".curves.png"),
    )


def write_curve_table(table: pa.Table, path: str | os.PathLike[str]) -> Path:
    """Write a curve table as CSV (atomically)."""
    buf = io.BytesIO()
    pacsv.write_csv(table, buf)
    data = buf.getvalue()
    return atomic_write(path, lambda fh: fh.write(data))


def write_curve_figure(table: pa.Table, path: str | os.PathLike[str], title: str) -> Path:
    """Draw :func:`plot_curves` into a PNG file (atomically)."""
    fig = plot_curves(table, title)
    return save_png(fig, Path(path))


def write_curves(table: pa.Table, out: str | os.PathLike[str], title: str) -> tuple[Path, Path]:
    """Write the table and figure of ``table`` beside ``out`` (:func:`curve_paths`);
    returns their paths."""
    csv_path, png_path = curve_paths(out)
    return write_curve_table(table, csv_path), write_curve_figure(table, png_path, title)


def read_curves(path: str | os.PathLike[str]) -> pa.Table:
    """A curve table written by :func:`write_curve_table`."""
    try:
        table = pacsv.read_csv(
            path, convert_options=pacsv.ConvertOptions(column_types=CURVE_SCHEMA)
        )
    except (OSError, pa.ArrowInvalid) as exc:
        raise ValueError(f"{str(path)!r} is not a curve table: {exc}") from None
    if table.schema.names != CURVE_SCHEMA.names:
        raise ValueError(f"{str(path)!r} does not have the curve columns {CURVE_SCHEMA.names}")
    return table.cast(CURVE_SCHEMA)


__all__ = [
    "CURVE_POINTS",
    "CURVE_SCHEMA",
    "MIN_WINDOW",
    "baseline_curve",
    "curve_paths",
    "curve_table",
    "episode_curve",
    "intask_curve",
    "plot_curves",
    "read_curves",
    "training_curves",
    "write_curve_figure",
    "write_curve_table",
    "write_curves",
]
