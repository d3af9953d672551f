"""Commands that read stored runs: ``plot`` and ``report``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from modarb.cli._common import (
    app,
    fail,
    probe_folder,
)

PANEL = "Analysis"


_STYLE_HELP = (
    "How Figures 5 and 7-10 draw the grid: heatmap (values in the cells, paired differences "
    "from Module Combination with significant settings marked) or 3d (the thesis's surfaces)."
)


@app.command(rich_help_panel=PANEL)
def plot(
    run: Annotated[Path, typer.Argument(help="Run folder of a finished sweep (runs/NAME).")],
    style: Annotated[str, typer.Option("--style", help=_STYLE_HELP)] = "heatmap",
) -> None:
    """Redraw a stored run's figures, summary and report (no trial is rerun).

    **Examples**

    * `modarb plot runs/reproduce/original/run`: redraw a stored run's figures and report
    """
    from modarb.analysis.figures import check_style, draw_all
    from modarb.analysis.report import write_report
    from modarb.analysis.summary import write_summary

    try:
        check_style(style)
    except ValueError as exc:
        fail(str(exc))
    if (run / "manifest.json").is_file():
        probe_folder(run)  # a read-only run folder: one line, before anything is drawn
    try:
        summary = write_summary(run)
        figures = draw_all(run, style=style)
        report = write_report(run, style=style)
    except ValueError as exc:
        fail(str(exc))
    typer.echo(f"summary: {summary}")
    for path in figures:
        typer.echo(f"figure:  {path}")
    typer.echo(f"report:  {report} and {report.with_suffix('.html')}")


@app.command(rich_help_panel=PANEL)
def report(
    run: Annotated[Path, typer.Argument(help="Run folder of a finished sweep (runs/NAME).")],
    with_baseline: Annotated[
        list[Path] | None,
        typer.Option(
            "--baseline",
            "--with-baseline",
            help="Baseline run folder from 'modarb baseline', evaluated on RUN's maps "
            "(repeatable).",
        ),
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option("--out", help="Folder for summary, figures and report (default: RUN)."),
    ] = None,
    style: Annotated[str, typer.Option("--style", help=_STYLE_HELP)] = "heatmap",
    seed_run: Annotated[
        list[Path] | None,
        typer.Option(
            "--seed-run",
            help="Run folder of the same sweep played with modules of another training seed "
            "(e.g. runs/reproduce/standard/seed-1/run), folded into the aggregate statistics "
            "(repeatable).",
        ),
    ] = None,
) -> None:
    """Write the summary, figures and report of a sweep run, with deep baselines beside the
    arbitrators and a cost table when --baseline is given (no trial is rerun).

    **Examples**

    * `modarb report runs/mine`
    * `modarb report runs/reproduce/standard/run --baseline runs/ppo`
    """
    from modarb.analysis.figures import check_style, draw_run
    from modarb.analysis.report import check_seed_runs, write_report
    from modarb.analysis.summary import write_summary

    baselines = list(with_baseline or [])
    try:
        from modarb.analysis.joint import join_baselines
        from modarb.analysis.run import load_run

        check_style(style)
        check_seed_runs(load_run(run), list(seed_run or []))  # before anything is written
        joint = join_baselines(load_run(run), baselines)
        summary = write_summary(run, baselines, out)
        figures = draw_run(joint.combined, out, style=style)
        written = write_report(
            run,
            baselines=baselines,
            out_dir=out,
            redraw=False,
            style=style,
            seed_runs=list(seed_run or []),
        )
    except ValueError as exc:
        fail(str(exc))
    typer.echo(f"summary: {summary}")
    for path in figures:
        typer.echo(f"figure:  {path}")
    typer.echo(f"report:  {written} and {written.with_suffix('.html')}")
