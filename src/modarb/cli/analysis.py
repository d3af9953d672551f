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
    "from the reference with significant settings marked) or 3d (the thesis's surfaces)."
)

ReferenceOpt = Annotated[
    str | None,
    typer.Option(
        "--reference",
        help="Arbitrator of the run that every other is compared with (paired differences, "
        "tests, Holm; default: combination when the run has it, else its first).",
    ),
]

PluginOpt = Annotated[
    str | None,
    typer.Option(
        "--plugin",
        help="Comma list of modules or .py files that register arbitrators (for their labels "
        "and colours). Without it, a plugin's arbitrators are shown as the run recorded "
        "them; no plugin is imported unless named here.",
    ),
]


def _load_plugins(plugin: str | None) -> None:
    if plugin is None:
        return
    from modarb.arbitration import load_plugins

    try:
        load_plugins([p for p in plugin.split(",") if p.strip()])
    except ValueError as exc:
        fail(f"--{exc}")


@app.command(rich_help_panel=PANEL)
def plot(
    run: Annotated[Path, typer.Argument(help="Run folder of a finished sweep (runs/NAME).")],
    style: Annotated[str, typer.Option("--style", help=_STYLE_HELP)] = "heatmap",
    reference: ReferenceOpt = None,
    plugin: PluginOpt = None,
) -> None:
    """Redraw a stored run's figures, summary and report (no trial is rerun).

    **Examples**

    * `modarb plot runs/reproduce/original/run`: redraw a stored run's figures and report
    * `modarb plot runs/mine --reference voting`: differences against Module Voting
    """
    from modarb.analysis.figures import check_reference, check_style, draw_all
    from modarb.analysis.report import write_report
    from modarb.analysis.summary import write_summary

    try:
        check_style(style)
    except ValueError as exc:
        fail(str(exc))
    _load_plugins(plugin)
    if (run / "manifest.json").is_file():
        probe_folder(run)  # a read-only run folder: one line, before anything is drawn
    try:
        from modarb.analysis.run import load_run

        check_reference(load_run(run), reference)  # before anything is written
    except ValueError as exc:
        fail(f"--{exc}" if str(exc).startswith("reference") else str(exc))
    try:
        summary = write_summary(run)
        figures = draw_all(run, style=style, reference=reference)
        report = write_report(run, style=style, reference=reference)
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
    reference: ReferenceOpt = None,
    plugin: PluginOpt = None,
) -> None:
    """Write the summary, figures and report of a sweep run: every arbitrator in the sweep's
    order, compared with a reference; the thesis's numbers and claims for a run of the
    thesis's experiment; deep baselines beside the arbitrators and a cost table when
    --baseline is given (no trial is rerun).

    **Examples**

    * `modarb report runs/mine`
    * `modarb report runs/mine --reference voting --plugin least_worst.py`
    * `modarb report runs/reproduce/standard/run --baseline runs/ppo`
    """
    from modarb.analysis.figures import check_reference, check_style, draw_run
    from modarb.analysis.report import check_seed_runs, write_report
    from modarb.analysis.summary import write_summary

    baselines = list(with_baseline or [])
    _load_plugins(plugin)
    try:
        from modarb.analysis.joint import join_baselines
        from modarb.analysis.run import load_run
        from modarb.studies.cost import module_cost

        check_style(style)
        try:
            check_reference(load_run(run), reference)
        except ValueError as exc:
            raise ValueError(f"--{exc}" if str(exc).startswith("reference") else exc) from None
        check_seed_runs(load_run(run), list(seed_run or []))  # before anything is written
        joint = join_baselines(load_run(run), baselines)
        summary = write_summary(run, baselines, out)
        figures = draw_run(joint.combined, out, style=style, reference=reference)
        written = write_report(
            run,
            baselines=baselines,
            out_dir=out,
            redraw=False,
            style=style,
            seed_runs=list(seed_run or []),
            reference=reference,
            cost=module_cost(joint.sweep) if baselines else None,
        )
    except ValueError as exc:
        fail(str(exc))
    typer.echo(f"summary: {summary}")
    for path in figures:
        typer.echo(f"figure:  {path}")
    typer.echo(f"report:  {written} and {written.with_suffix('.html')}")
