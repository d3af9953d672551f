"""Commands of the studies (:mod:`modarb.studies`): ``reproduce``, ``optimal-gap``, ``refine-
study``."""

from __future__ import annotations

from dataclasses import fields, replace
from pathlib import Path
from typing import Annotated

import typer

from modarb.cli._common import (
    INTASK,
    INTASK_MAX_STEPS,
    THESIS_CHASE_GRID,
    THESIS_OBSTACLE_GRID,
    AlphaOpt,
    EpisodesOpt,
    ProgressLines,
    app,
    check_out_folder,
    config_option,
    fail,
    flag_of,
    intask_config,
    interrupted_code,
    load_modules_or_fail,
    plain_table,
    registered_arbitrators,
    with_flag,
)
from modarb.domain.config import WorldConfig
from modarb.studies.optimal_gap import GAP_WORLD_FIELDS, OptimalGapConfig

PANEL = "Studies"


@app.command(rich_help_panel=PANEL)
def reproduce(
    out: Annotated[
        Path,
        typer.Option(
            "--out",
            help="Folder for original/, trained/, standard/ (modules and run folders), "
            "ablation.csv, voting.csv and the overview report (an existing one is reused or "
            "resumed).",
        ),
    ] = Path("runs/reproduce"),
    maps: Annotated[
        int,
        typer.Option("--maps", help="Random maps per (p_obstacle, p_chase) setting (thesis: 300)."),
    ] = 300,
    workers: Annotated[
        int | None,
        typer.Option(
            "--workers",
            help="Local worker processes of the sweep [default: 1; the engine "
            "already uses every core].",
        ),
    ] = None,
    train_seeds: Annotated[
        str,
        typer.Option(
            "--train-seeds",
            help="Training seeds of every module set modarb trains, e.g. 0:5 (0 to 4), 0,3,7 "
            "or 4: one run under the original procedure each (trained/seed-K/) and one "
            "standard run each (standard/, then standard/seed-K/), folded into the standard "
            "report's aggregate statistics.",
        ),
    ] = "0:3",
    sweep_seeds: Annotated[
        str,
        typer.Option(
            "--sweep-seeds",
            help="Sweep seeds (maps and predator moves): the first plays every run; each "
            "further one plays the original and standard sweeps again (LABEL/sweep-seeds/"
            "seed-S/), and each claim's verdict is stated per seed, combined over all seeds, "
            "and marked when seed-sensitive (claims_over_seeds.md). One seed: the claims on "
            "that sweep alone.",
        ),
    ] = "0:4",
    seed: Annotated[
        int | None,
        typer.Option("--seed", hidden=True, help="Replaced by --sweep-seeds S (one sweep seed)."),
    ] = None,
    train_seed: Annotated[
        str | None, typer.Option("--train-seed", hidden=True, help="Replaced by --train-seeds.")
    ] = None,
    trained_seeds: Annotated[
        str | None,
        typer.Option("--trained-seeds", hidden=True, help="Replaced by --train-seeds."),
    ] = None,
    p_obstacle: Annotated[
        str | None,
        typer.Option(
            "--p-obstacle",
            help="Override the p_obstacle grid (grid text, e.g. 0,0.5; for quick checks).",
        ),
    ] = None,
    p_chase: Annotated[
        str | None,
        typer.Option(
            "--p-chase",
            help="Override the p_chase grid on the thesis's axis (e.g. 0.5,1.0); the original "
            "runs play it minus 0.5, the chase probability their loop ran.",
        ),
    ] = None,
    with_baseline: Annotated[
        list[Path] | None,
        typer.Option(
            "--with-baseline",
            help="Baseline run folder from 'modarb baseline', evaluated on the standard run's "
            "maps, shown beside the arbitrators with a cost table (repeatable).",
        ),
    ] = None,
    ablation_maps: Annotated[
        int,
        typer.Option("--ablation-maps", help="Maps per ablation cell (0: no ablation)."),
    ] = 1000,
    skip_trained: Annotated[
        bool,
        typer.Option(
            "--skip-trained",
            help="Leave out the runs of modules trained under the original procedure (trained/).",
        ),
    ] = False,
    show_plan: Annotated[
        bool,
        typer.Option(
            "--plan",
            help="Print the steps (what each reads and writes, where it runs, the file that "
            "records what its outputs were made from) and exit; nothing is run.",
        ),
    ] = False,
) -> None:
    """Reproduce the thesis as it was run, then as its text reads.

    By default: the original Q tables (shipped in the package) under the original rules on
    the chase probabilities 0 .. 0.5 (the thesis's 0.5 .. 1.0), 300 maps, compared setting
    by setting with the published tables; modules trained by modarb under the original
    procedure and today's rules as the text reads (modarb's own training), each with the
    training seeds of --train-seeds (0:3); an ablation of each original rule; and the claims
    under both rule sets, each stated per sweep seed of --sweep-seeds (0:4) and on all of them
    together. Writes OUT/ (original/, trained/, standard/, each with sweep-seeds/ where it has
    more seeds; ablation.csv, voting.csv, claims_over_seeds.*, report.md and report.html); an
    existing folder is reused or resumed.

    **Examples**

    * `modarb reproduce`: everything, into runs/reproduce
    * `modarb reproduce --out runs/r2 --maps 100 --sweep-seeds 7`: one sweep seed, 7
    * `modarb reproduce --train-seeds 0:5`: five training seeds, folded into the aggregates
    * `modarb reproduce --plan`: the steps, what each reads and writes, nothing run
    """
    from modarb.studies.reproduce import ReproduceConfig, plan
    from modarb.studies.reproduce import reproduce as run_reproduction
    from modarb.studies.steps import describe

    # (the analyses' modules, matplotlib and scipy, are imported by the run itself while
    # its worker compiles the engine: importing them here would only delay that worker)
    lines = ProgressLines()  # chunk counts in place on a terminal, a tenth at a time in a log
    try:
        if train_seed is not None:
            raise ValueError("train_seed: --train-seed was replaced by --train-seeds")
        if trained_seeds is not None:
            raise ValueError(
                "trained_seeds: --trained-seeds was replaced by --train-seeds (the same seeds "
                "for every module set) and --skip-trained (no runs under the original "
                "procedure)"
            )
        if seed is not None:
            if sweep_seeds != "0:4":
                raise ValueError("sweep_seeds: give --sweep-seeds or --seed (which it "
                                 "replaces), not both")  # fmt: skip
            sweep_seeds = str(seed)
        config = ReproduceConfig(
            out_dir=out,
            maps=maps,
            workers=workers,
            train_seeds=train_seeds,
            sweep_seeds=sweep_seeds,
            p_obstacle=p_obstacle,
            p_chase=p_chase,
            baselines=tuple(with_baseline or ()),
            ablation_maps=ablation_maps,
            trained=not skip_trained,
        )
        if show_plan:
            _print_plan(describe(plan(config)))
            return
        result = run_reproduction(config, progress=lines)
    except ValueError as exc:
        lines.close()
        fail(str(exc))
    except KeyboardInterrupt as exc:
        lines.close()
        typer.echo(
            f"interrupted: finished chunks are stored in {out}; run the same command again "
            f"to resume",
            err=True,
        )
        raise typer.Exit(code=interrupted_code(exc)) from None
    lines.close()
    _print_reproduction(result)


def _print_plan(rows: list[list[str]]) -> None:
    """``modarb reproduce --plan``: one block per step, in the order they run."""
    typer.echo(
        "Steps, in order ('worker': in the worker process beside the main one; a module "
        "set already in the folder is not trained again, and a step whose stamp "
        "matches keeps its outputs):"
    )
    for k, (name, where, after, reads, writes, stamp) in enumerate(rows, 1):
        typer.echo(f"{k:3d}. {name}" + (" [worker]" if where == "worker" else ""))
        for label, value in (("after", after), ("reads", reads), ("writes", writes),
                             ("stamp", stamp)):  # fmt: skip
            if value != "-":
                typer.echo(f"       {label + ':':8}{value}")


def _print_reproduction(result) -> None:
    """What ``modarb reproduce`` prints when it is done (stdout): where everything is, the
    headlines, the published counts, the ablation and the claims."""
    from modarb.analysis.overview import ablation_rows, published_rows
    from modarb.analysis.report import format_headline

    typer.echo(f"original run: {result.run_dir}")
    if result.standard_run_dir is not None:
        typer.echo(f"standard run: {result.standard_run_dir}")
    typer.echo(f"report:       {result.report} and {result.report_html}")
    typer.echo("")
    typer.echo("The thesis as it was run (original rules, original Q tables):")
    typer.echo(format_headline(result.headline))
    typer.echo("")
    typer.echo("Settings that differ from the published tables (Fisher exact, two-sided):")
    typer.echo(plain_table(
        ["modules", "arbitrator", "settings", "differ at 5%", "after Holm", "by chance"],
        published_rows(result.published),
    ))  # fmt: skip
    if result.ablation:
        typer.echo("")
        typer.echo(
            "Each original rule switched back to the text alone, and the predator's table "
            "before its hand edit (unedited Q3) (paired, headline settings):"
        )
        rows = [
            [r[0].split(":")[0], r[1], r[2], r[3], r[4]] for r in ablation_rows(result.ablation)
        ]
        header = ["difference", "arbitrator", "base success", "change in success", "in cum_reward"]
        typer.echo(plain_table(header, rows))
    typer.echo("")
    typer.echo("The thesis's claims (verdicts of the paired tests):")
    names = list(result.claims)
    keys = sorted({k for rows in result.claims.values() for k, _, _ in rows})
    verdict = {n: {k: v for k, _, v in rows} for n, rows in result.claims.items()}
    typer.echo(plain_table(
        ["claim", *names], [[f"({k})", *(verdict[n].get(k, "-") for n in names)] for k in keys]
    ))  # fmt: skip
    if result.standard_headline is not None:
        typer.echo("")
        typer.echo("Today's rules as the text reads (modarb's training):")
        typer.echo(format_headline(result.standard_headline))
    if result.over_seeds.get("rows"):
        typer.echo("")
        typer.echo("The claims over sweep seeds (combined: all seeds' maps together):")
        header = result.over_seeds["header"]
        rows = [[r[0], r[1].split(")")[0] + ")", *r[2:]] for r in result.over_seeds["rows"]]
        typer.echo(plain_table(header, rows))
        md = result.out_dir / "claims_over_seeds.md"
        typer.echo(f"claims over seeds: {md} and {md.with_suffix('.html')}")


_GAP = OptimalGapConfig()
"""The study's defaults, shown and used by the command."""


@app.command("optimal-gap", rich_help_panel=PANEL)
def optimal_gap(
    modules: Annotated[
        Path | None,
        typer.Option(
            "--modules", help="Modules file (default: train and learn W with the defaults)."
        ),
    ] = None,
    out: Annotated[
        Path, typer.Option("--out", help="Folder for the tables, figure and report.")
    ] = Path("runs/optimal-gap"),
    size: Annotated[
        int,
        config_option(WorldConfig, "size", note="The exact model has (m^2)^2 x 2^prizes states."),
    ] = _GAP.world.size,
    maps: Annotated[int, config_option(OptimalGapConfig, "maps")] = _GAP.maps,
    rollouts: Annotated[int, config_option(OptimalGapConfig, "rollouts")] = _GAP.rollouts,
    p_obstacle: Annotated[float, config_option(WorldConfig, "p_obstacle")] = _GAP.world.p_obstacle,
    p_chase: Annotated[float, config_option(WorldConfig, "p_chase")] = _GAP.world.p_chase,
    p_prize: Annotated[float, config_option(WorldConfig, "p_prize")] = _GAP.world.p_prize,
    max_steps: Annotated[
        int, config_option(WorldConfig, "max_steps", note="Also the exact problem's horizon T.")
    ] = _GAP.world.max_steps,
    gamma: Annotated[float, config_option(OptimalGapConfig, "gamma")] = _GAP.gamma,
    min_prizes: Annotated[int, config_option(OptimalGapConfig, "min_prizes")] = _GAP.min_prizes,
    max_prizes: Annotated[int, config_option(OptimalGapConfig, "max_prizes")] = _GAP.max_prizes,
    seed: Annotated[int, config_option(OptimalGapConfig, "seed")] = _GAP.seed,
    arbitrators: Annotated[
        str | None,
        typer.Option(
            "--arbitrators",
            help=f"Comma-separated arbitrators (default: every registered one: "
            f"{registered_arbitrators()}).",
        ),
    ] = None,
    flat_maps: Annotated[int, config_option(OptimalGapConfig, "flat_maps")] = _GAP.flat_maps,
    flat_steps: Annotated[int, config_option(OptimalGapConfig, "flat_steps")] = _GAP.flat_steps,
) -> None:
    """Compare every arbitrator with the exact optimum on many small random maps.

    Builds each map's full MDP from the rules, solves it exactly, plays every arbitrator on
    the same map in the engine, learns a few maps with flat tabular Q-learning, and writes
    maps/arbitrators/flat tables (.parquet, .csv), gap.csv, optimal_gap.png and report.md/.html.

    **Examples**

    * `modarb optimal-gap`: 200 maps of 5 x 5, every arbitrator against the optimum
    * `modarb optimal-gap --modules modules-w.npz --p-chase 0.75 --out runs/gap-075`
    """
    from modarb.analysis.optimal_gap import draw_figure, gap_rows, load, write_report
    from modarb.modules import load_modules, train_modules
    from modarb.studies.optimal_gap import run_optimal_gap

    try:
        cfg = OptimalGapConfig(
            world=replace(
                _GAP.world,
                size=size,
                p_obstacle=p_obstacle,
                p_chase=p_chase,
                p_prize=p_prize,
                max_steps=max_steps,
            ),
            maps=maps,
            rollouts=rollouts,
            gamma=gamma,
            min_prizes=min_prizes,
            max_prizes=max_prizes,
            seed=seed,
            arbitrators=tuple(a.strip() for a in (arbitrators or "").split(",") if a.strip()),
            flat_maps=flat_maps,
            flat_steps=flat_steps,
        )
    except ValueError as exc:
        names = [f.name for f in fields(OptimalGapConfig)] + list(GAP_WORLD_FIELDS)
        fail(with_flag(str(exc), {n: flag_of(n) for n in names}))
    if out.exists() and not out.is_dir():
        fail(f"--out: {out} is a file, expected a folder")
    say = lambda line: typer.echo(line, err=True)  # noqa: E731
    try:
        if modules is not None:
            ms = load_modules(modules)
        else:
            from modarb.engine.intask import learn_w

            say("optimal-gap: training the modules and learning W with the default options")
            ms = learn_w(train_modules()).modules
        run_optimal_gap(cfg, ms, out, progress=say, modules_path=str(modules) if modules else None)
        figure = draw_figure(out)
        report, page = write_report(out)
    except ValueError as exc:
        fail(str(exc))
    for r in gap_rows(load(out)):
        typer.echo(
            f"{r.policy:<24} cum_reward {r.cum_reward[0]:8.2f}  success {100 * r.success[0]:5.1f}%"
            f"  gap {r.gap[0]:8.2f} [{r.gap[1]:.2f}, {r.gap[2]:.2f}]"
        )
    typer.echo(f"tables:  {out}/maps, arbitrators, flat, gap (.parquet, .csv)")
    typer.echo(f"figure:  {figure}")
    typer.echo(f"report:  {report} and {page}")


@app.command("refine-study", rich_help_panel=PANEL)
def refine_study(
    modules: Annotated[
        Path | None,
        typer.Option("--modules", help="Modules file (default: train with the defaults)."),
    ] = None,
    out: Annotated[Path, typer.Option("--out", help="Folder for the table and report.")] = Path(
        "runs/refine"
    ),
    arbitrators: Annotated[
        str | None,
        typer.Option(
            "--arbitrators",
            help=f"Comma list of {registered_arbitrators()} (default: all but w-learning).",
        ),
    ] = None,
    episodes: EpisodesOpt = INTASK.episodes,
    alpha: AlphaOpt = INTASK.alpha,
    maps: Annotated[int, typer.Option("--maps", help="Evaluation maps per setting.")] = 100,
    seed: Annotated[int, typer.Option("--seed", help="Root seed (episodes and maps).")] = 0,
) -> None:
    """Refine under each arbitrator and measure, on paired maps, what it changes.

    **Examples**

    * `modarb refine-study --modules modules.npz --out runs/refine`
    """
    from modarb.arbitration import get_arbitrator
    from modarb.modules import train_modules
    from modarb.studies.refinement import run_study

    config = intask_config(
        episodes, alpha, INTASK_MAX_STEPS, THESIS_OBSTACLE_GRID, THESIS_CHASE_GRID, seed
    )
    names = None
    if arbitrators is not None:
        names = tuple(a.strip() for a in arbitrators.split(",") if a.strip())
        if not names:
            fail("--arbitrators must name at least one arbitrator")
        for a in names:
            try:
                get_arbitrator(a)
            except ValueError as exc:
                fail(f"--arbitrators: {exc}")
            if get_arbitrator(a).weight_kind == "learned_w":
                fail(f"--arbitrators: {a!r} cannot be refined (refinement would drop its W)")
    from modarb.experiments.config import MAX_TRIALS

    if not 1 <= maps <= MAX_TRIALS // 121:
        fail(f"--maps must be an integer >= 1 and <= {MAX_TRIALS // 121:,}, got {maps}")
    ms = load_modules_or_fail(modules) if modules is not None else None
    check_out_folder(out)
    if ms is None:
        typer.echo("training modules with the defaults", err=True)
        ms = train_modules()
    try:
        _, report = run_study(
            ms,
            out,
            names,
            config,
            maps=maps,
            seed=seed,
            progress=lambda msg: typer.echo(f"  {msg}", err=True),
        )
    except ValueError as exc:
        fail(str(exc))
    typer.echo(f"wrote {report}")
