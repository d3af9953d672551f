"""Reproduce the thesis end to end: train, sweep, summarize, draw, report.

:func:`reproduce` is what ``modarb reproduce`` runs. Its output folder holds::

    DIR/
      modules.npz            the trained module classes (reused when they match)
      run/                   the sweep's run folder (trials.parquet, manifest.json, ...)
        summary.parquet, summary.csv
        figures/*.png        thesis Figures 4, 5, 7-10
        report.md, report.html

Modules are trained with :func:`modarb.modules.train_modules`'s defaults unless
``DIR/modules.npz`` exists, passes its checksum and was trained with the same
:class:`~modarb.modules.TrainConfig` and module classes. The sweep is
:class:`~modarb.experiments.SweepConfig`'s default (the thesis's three arbitrators on the
11 x 11 grid) with the given number of maps, workers and root seed; running again resumes an
interrupted sweep and redoes only the analysis of a finished one.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pyarrow as pa

Progress = Callable[[str], None]


@dataclass(frozen=True)
class ReproduceResult:
    """Where :func:`reproduce` put everything, and the headline numbers."""

    out_dir: Path
    modules_path: Path
    modules_reused: bool
    """True when an existing modules.npz was used instead of training."""
    train_seconds: float
    """Training wall time in seconds (0 when reused)."""
    run_dir: Path
    sweep_seconds: float
    """Wall time of the sweep call in seconds (near 0 when the run was already complete)."""
    summary: Path
    figures: list[Path]
    report: Path
    report_html: Path
    headline: pa.Table
    """Per arbitrator over all settings (see :func:`modarb.analysis.summary.headline`)."""


def _modules(path: Path, run_dir: Path, say: Progress, train_seed: int = 0):
    """Reuse ``path`` when it matches the default training (with ``train_seed``), else train
    (and save)."""
    from modarb.modules import THESIS_CLASSES, TrainConfig, load_modules, train_modules

    wanted = TrainConfig(seed=train_seed)
    if path.exists():
        found = load_modules(path)  # ValueError (ModulesFileError) if it fails its checksum
        same_classes = tuple(found.classes) == tuple(THESIS_CLASSES)
        if found.config == wanted and same_classes:
            say(f"modules: reusing {path} (checksum {found.checksum[:12]}, training options match)")
            return found, True, 0.0
        why = "training options" if found.config != wanted else "module classes"
        if run_dir.exists():
            raise ValueError(
                f"{path} was trained with other {why} than the defaults, and {run_dir} holds "
                f"a run made with it; choose a new --out folder or delete {path.parent}"
            )
        say(f"modules: {path} has other {why} than the defaults; retraining")
    say(
        f"modules: training {len(THESIS_CLASSES)} classes with the default options "
        f"({', '.join(f'{k}={v}' for k, v in wanted.to_dict().items())})"
    )
    t0 = time.perf_counter()
    modules = train_modules(
        config=wanted, on_class=lambda name, s: say(f"modules: {name} trained in {s:.2f} s")
    )
    seconds = time.perf_counter() - t0
    modules.save(path)
    say(f"modules: wrote {path} (checksum {modules.checksum[:12]})")
    return modules, False, seconds


def reproduce(
    out_dir: str | os.PathLike[str] = "runs/reproduce",
    maps: int = 300,
    workers: int | None = None,
    seed: int = 0,
    progress: Progress | None = None,
    p_obstacle: Any = None,
    p_chase: Any = None,
    train_seed: int = 0,
    baselines: Sequence[str | os.PathLike[str]] = (),
) -> ReproduceResult:
    """Train (or reuse) the modules, run the thesis sweep, then summarize, draw and report.

    ``maps`` is the number of random maps per setting (thesis: 300), ``workers`` the local
    worker processes (default: 1, the engine itself uses every core), ``seed`` the sweep's
    root seed. ``p_obstacle`` / ``p_chase`` override the thesis grids (grid text such as
    ``"0:0.5:0.25"`` or a sequence of numbers), for quick checks. ``progress`` receives one
    line of text per step. ``baselines`` are baseline run folders (``modarb baseline``)
    evaluated on this sweep's maps: they join the summary, the headline and Figures 7-10,
    and the report gains a cost table. Raises ``ValueError`` for bad options, a modules file
    that fails its checksum, an output folder holding a different run, or a baseline
    evaluated on other maps (checked after the sweep, before the analysis writes anything).
    """
    from modarb.analysis.figures import draw_all, draw_run
    from modarb.analysis.report import write_report
    from modarb.analysis.run import load_run
    from modarb.analysis.summary import headline, write_summary
    from modarb.experiments import SweepConfig, run_sweep

    say = progress or (lambda _msg: None)
    grids = {k: v for k, v in (("p_obstacle", p_obstacle), ("p_chase", p_chase)) if v is not None}
    config = SweepConfig(maps=maps, workers=workers, seed=seed, **grids)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ValueError(f"out: {out} exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    modules_path = out / "modules.npz"
    run_dir = out / "run"
    modules, reused, train_seconds = _modules(modules_path, run_dir, say, train_seed)

    say(
        f"sweep: {len(config.arbitrators)} arbitrators x {config.n_settings} settings x "
        f"{config.maps} maps = {config.n_trials} trials into {run_dir}"
    )

    from modarb.engine import warm_up

    for arb in config.arbitrators:
        say(f"engine: compiling for {arb} (first run only; numba caches it on disk) ...")
        seconds = warm_up(modules, arb, config.world)
        say(f"engine: {arb} ready in {seconds:.1f} s")

    def sweep_progress(p) -> None:
        say(
            f"sweep: {p.chunks_done}/{p.chunks_total} chunks, {p.trials_done}/"
            f"{p.trials_total} trials, {p.elapsed:.1f} s, {p.trials_per_second:,.0f} trials/s"
        )

    t0 = time.perf_counter()
    run_sweep(config, modules, run_dir, modules_path=modules_path, progress=sweep_progress)
    sweep_seconds = time.perf_counter() - t0

    if baselines:
        from modarb.analysis.joint import join_baselines

        joint = join_baselines(load_run(run_dir), list(baselines))
        say(f"baselines: {', '.join(b.name for b in joint.baselines)} played this sweep's maps")
    say("analysis: summary")
    summary = write_summary(run_dir, baselines)
    say("analysis: figures")
    figures = draw_run(joint.combined) if baselines else draw_all(run_dir)
    say("analysis: report")
    extra = {
        "modules": (
            "reused (checksum and training options match)"
            if reused
            else f"trained in {train_seconds:.2f} s"
        ),
        "sweep call seconds": round(sweep_seconds, 3),
    }
    report = write_report(run_dir, extra=extra, baselines=baselines, redraw=False)
    table = headline(joint.combined.trials if baselines else load_run(run_dir).trials)
    return ReproduceResult(
        out_dir=out,
        modules_path=modules_path,
        modules_reused=reused,
        train_seconds=train_seconds,
        run_dir=run_dir,
        sweep_seconds=sweep_seconds,
        summary=summary,
        figures=figures,
        report=report,
        report_html=report.with_suffix(".html"),
        headline=table,
    )
