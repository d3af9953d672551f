"""Commands on module classes and their tables: ``train``, ``import-original``, ``plot-qvalues``,
and the in-task learners ``wlearn`` and ``refine``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from modarb.cli._common import (
    INTASK,
    INTASK_MAX_STEPS,
    THESIS_CHASE_GRID,
    THESIS_OBSTACLE_GRID,
    AlphaOpt,
    EpisodeCapOpt,
    EpisodePChaseOpt,
    EpisodePObsOpt,
    EpisodeSeedOpt,
    EpisodesOpt,
    app,
    check_writable,
    episode_progress,
    fail,
    intask_config,
    intask_world,
    load_modules_or_fail,
    registered_arbitrators,
    with_flag,
)

PANEL = "Modules"


def _write_curves(table, out: Path, title: str) -> None:
    """Write a learner's curve table and figure beside ``out`` and say where."""
    from modarb.analysis.curves import write_curves

    csv_path, png_path = write_curves(table, out, title)
    typer.echo(f"wrote {csv_path} and {png_path} (learning curves)")


@app.command(rich_help_panel=PANEL)
def train(
    out: Annotated[Path, typer.Option("--out", help="Modules file to write (.npz).")] = Path(
        "modules.npz"
    ),
    size: Annotated[
        int | None,
        typer.Option("--size", help="Side m of the training world (default 9; original: 10)."),
    ] = None,
    seed: Annotated[
        int | None, typer.Option("--seed", help="Root seed of training (default 0).")
    ] = None,
    episodes: Annotated[
        int | None,
        typer.Option(
            "--episodes",
            help="Episodes per (agent, object) placement (default 10; original: 100 / 10 / 20 "
            "per class, which a given number replaces for all three).",
        ),
    ] = None,
    lam: Annotated[
        float | None, typer.Option("--lambda", help="Trace decay lambda (default 0.8).")
    ] = None,
    max_episode_steps: Annotated[
        int | None,
        typer.Option("--max-episode-steps", help="Step cap of a training episode (default 40)."),
    ] = None,
    schedule: Annotated[
        str | None,
        typer.Option(
            "--schedule", help="Annealing counter: 'global' (default) or 'per-placement'."
        ),
    ] = None,
    rules: Annotated[
        str | None,
        typer.Option(
            "--rules",
            help="'standard' (default): modarb's trainer with the options above; 'original': "
            "the thesis experiment's own training procedure and module classes (vision 9 / 9 / "
            "3, gamma 0.7 / 0 / 0), which fix lambda, the step cap and the schedule.",
        ),
    ] = None,
    classes_file: Annotated[
        str | None,
        typer.Option(
            "--classes",
            help="Spec file (TOML) of the module classes to train and a [train] table "
            "(docs/modules.md), or a shipped one: 'thesis' or 'original'. The options "
            "above, when given, override its [train] table.",
        ),
    ] = None,
) -> None:
    """Train module classes with SARSA(lambda): the thesis's prize, obstacle and predator,
    or the classes of a spec file.

    **Examples**

    * `modarb train --out modules.npz`: the three classes, seed 0
    * `modarb train --rules original --out orig.npz`: the original experiment's training
    * `modarb train --classes classes.toml --out mine.npz`: your own classes
    """
    import dataclasses

    from modarb.analysis.curves import training_curves
    from modarb.modules import THESIS_CLASSES, TrainConfig, train_modules_curves
    from modarb.modules.classes import ORIGINAL_CLASSES
    from modarb.modules.config import PROCEDURES
    from modarb.modules.spec import read_spec
    from modarb.modules.training import check_class

    if rules is not None and rules not in PROCEDURES:
        fail(f"--rules must be one of {', '.join(PROCEDURES)}, got {rules!r}")
    if rules is not None and classes_file is not None:
        fail("--rules does not apply with --classes, whose [train] table names the procedure")
    try:
        if classes_file is not None:
            spec = read_spec(classes_file)
            classes, base = spec.classes, spec.config
        elif rules == "original":
            classes, base = ORIGINAL_CLASSES, TrainConfig.original()
        else:
            classes, base = THESIS_CLASSES, TrainConfig()
        fields: dict[str, Any] = dataclasses.asdict(base)
        original = base.procedure == "original"
        given = {"lam": lam, "max_episode_steps": max_episode_steps, "schedule": schedule}
        flags = {"lam": "--lambda", "max_episode_steps": "--max-episode-steps"}
        for field, value in given.items():
            if value is not None and original:
                procedure = "--rules original" if classes_file is None else "procedure 'original'"
                fail(
                    f"{flags.get(field, '--schedule')} does not apply to {procedure}, "
                    "which fixes it per class"
                )
        fields.update({k: v for k, v in given.items() if v is not None})
        fields.update({k: v for k, v in (("size", size), ("seed", seed)) if v is not None})
        if episodes is not None:
            if original and episodes < 1:
                fail(f"--episodes must be an integer >= 1, got {episodes}")
            fields["original_episodes" if original else "episodes"] = (
                (episodes,) * 3 if original else episodes
            )
        config = TrainConfig(**fields)
        if original:
            budget = "/".join(str(n) for n in config.original_episodes)
            what = f"by the original procedure, {budget} episodes per placement"
        else:
            what = (
                f"on a {config.size} x {config.size} world, {config.episodes} episodes per "
                f"placement ({config.size**4} placements), lambda {config.lam:g}"
            )
        for cls in classes:  # classes and config together, before anything is trained
            check_class(cls, config)
    except ValueError as exc:
        fail(
            with_flag(str(exc), TrainConfig, {"original_episodes": "--episodes", "lam": "--lambda"})
        )
    check_writable(out)
    names = ", ".join(c.name for c in classes)
    typer.echo(f"training {len(classes)} module classes ({names}) {what}", err=True)
    width = max(9, *(len(c.name) for c in classes))

    def report(name: str, seconds: float) -> None:
        typer.echo(f"  {name:<{width}} trained in {seconds:6.2f} s", err=True)

    try:
        modules, curves = train_modules_curves(classes, config=config, on_class=report)
    except KeyboardInterrupt:
        typer.echo(f"interrupted: training stopped, nothing written to {out}", err=True)
        raise typer.Exit(code=130) from None
    path = modules.save(out)
    typer.echo(f"wrote {path} (checksum {modules.checksum[:12]})")
    _write_curves(training_curves(curves), out, f"Module training ({config.procedure} procedure)")


@app.command("import-original", rich_help_panel=PANEL)
def import_original(
    folder: Annotated[
        Path | None,
        typer.Argument(
            help="Folder holding Q1.txt, Q2.txt and Q3.txt in the original text format "
            "(default: the copies packaged with modarb)."
        ),
    ] = None,
    out: Annotated[Path, typer.Option("--out", help="Modules file to write (.npz).")] = Path(
        "modules-original.npz"
    ),
    predator_table: Annotated[
        str,
        typer.Option(
            "--predator-table",
            help="The predator's table: 'Q3' (Q3.txt, as the experiment ran) or 'copy' "
            "(Q3 (copy).txt, the same table before its hand edit).",
        ),
    ] = "Q3",
) -> None:
    """Import the thesis's original trained Q tables (prize, obstacle, predator) into a
    modules file.

    **Examples**

    * `modarb import-original --out original.npz`: the packaged tables of the thesis's experiment
    * `modarb import-original path/to/folder --out m.npz`: Q1.txt .. Q3.txt of a folder
    * `modarb import-original --predator-table copy --out unedited.npz`: the predator's table
      before its hand edit
    """
    from modarb.modules.original import PREDATOR_TABLES
    from modarb.modules.original import import_original as run_import
    from modarb.reference import Q_FILES

    if predator_table not in PREDATOR_TABLES:
        allowed = ", ".join(f"'{k}' ({v})" for k, v in PREDATOR_TABLES.items())
        fail(f"--predator-table: {predator_table!r} is not one of {allowed}")
    if folder is not None:
        for name in (*Q_FILES, PREDATOR_TABLES[predator_table]):
            if (folder / name).resolve() == out.resolve():
                fail(f"--out {out} is the input table {name}; write the modules to another file")
    try:
        modules = run_import(folder, predator_table=predator_table)
    except ValueError as exc:
        fail(str(exc))
    check_writable(out)
    path = modules.save(out)
    source = "the packaged copies" if folder is None else str(folder)
    if predator_table != "Q3":
        source += f" (predator: {PREDATOR_TABLES[predator_table]})"
    typer.echo(
        f"imported {', '.join(modules.names)} from {source} (table size {modules.size}, "
        f"vision {', '.join(str(c.vision) for c in modules.classes)})",
        err=True,
    )
    typer.echo(f"wrote {path} (checksum {modules.checksum[:12]})")


@app.command("plot-qvalues", rich_help_panel=PANEL)
def plot_qvalues(
    modules: Annotated[Path, typer.Argument(help="Modules file from 'modarb train'.")],
    out: Annotated[Path, typer.Option("--out", help="PNG file to write.")] = Path("qvalues.png"),
) -> None:
    """Draw each class's greedy action, weight and Q-values by relative position.

    **Examples**

    * `modarb plot-qvalues modules.npz --out qvalues.png`
    """
    from modarb.analysis.qvalues import plot_qvalues as draw
    from modarb.modules import load_modules

    try:
        ms = load_modules(modules)
    except ValueError as exc:
        fail(str(exc))
    check_writable(out)
    typer.echo(f"wrote {draw(ms, out)}")


@app.command(rich_help_panel=PANEL)
def wlearn(
    modules: Annotated[Path, typer.Argument(help="Modules file from 'modarb train'.")],
    out: Annotated[Path, typer.Option("--out", help="Modules file to write, with W.")] = Path(
        "modules-w.npz"
    ),
    episodes: EpisodesOpt = INTASK.episodes,
    alpha: AlphaOpt = INTASK.alpha,
    max_steps: EpisodeCapOpt = INTASK_MAX_STEPS,
    p_obstacle: EpisodePObsOpt = THESIS_OBSTACLE_GRID,
    p_chase: EpisodePChaseOpt = THESIS_CHASE_GRID,
    seed: EpisodeSeedOpt = INTASK.seed,
) -> None:
    """Learn W-learning's W values in the task, for the 'w-learning' arbitrator.

    **Examples**

    * `modarb wlearn modules.npz --out modules-w.npz`: W values for 'w-learning'
    """
    from modarb.engine.intask import learn_w

    config = intask_config(episodes, alpha, max_steps, p_obstacle, p_chase, seed)
    ms = load_modules_or_fail(modules)
    config = intask_world(config, ms, max_steps)
    check_writable(out)
    typer.echo(
        f"W-learning: {episodes} episodes on random {ms.size} x {ms.size} maps "
        f"(compiled once, about 20 s, then cached on disk)",
        err=True,
    )
    try:
        res = learn_w(ms, config, progress=episode_progress("wlearn"))
    except ValueError as exc:
        fail(str(exc))
    path = res.modules.save(out)
    typer.echo(
        f"learned W in {res.seconds:.1f} s over {res.env_steps:,} steps "
        f"(success while learning {100 * res.success.mean():.1f}%)"
    )
    typer.echo(f"wrote {path} (checksum {res.modules.checksum[:12]})")
    from modarb.analysis.curves import intask_curve

    _write_curves(intask_curve(res, "w-learning"), out, "W-learning: the task while W is learned")


REFINABLE = ", ".join(a for a in registered_arbitrators().split(", ") if a != "w-learning")
"""The arbitrators ``modarb refine`` can refine under (every registered one but w-learning)."""


@app.command(rich_help_panel=PANEL)
def refine(
    modules: Annotated[Path, typer.Argument(help="Modules file from 'modarb train'.")],
    arbitrator: Annotated[
        str,
        typer.Option(
            "--arbitrator",
            help=f"Arbitrator whose actions the updates follow: one of "
            f"{REFINABLE} (w-learning's W was learned on the unrefined tables).",
        ),
    ] = "combination",
    out: Annotated[Path, typer.Option("--out", help="Refined modules file to write.")] = Path(
        "modules-refined.npz"
    ),
    episodes: EpisodesOpt = INTASK.episodes,
    alpha: AlphaOpt = INTASK.alpha,
    max_steps: EpisodeCapOpt = INTASK_MAX_STEPS,
    p_obstacle: EpisodePObsOpt = THESIS_OBSTACLE_GRID,
    p_chase: EpisodePChaseOpt = THESIS_CHASE_GRID,
    seed: EpisodeSeedOpt = INTASK.seed,
) -> None:
    """Refine the modules by SARSA inside the task, on the arbitrator's actual actions.

    **Examples**

    * `modarb refine modules.npz --arbitrator combination --out refined.npz`
    """
    from modarb.arbitration import get_arbitrator
    from modarb.engine.intask import check_refinable
    from modarb.engine.intask import refine as run_refine

    config = intask_config(episodes, alpha, max_steps, p_obstacle, p_chase, seed)
    try:
        get_arbitrator(arbitrator)
    except ValueError:
        fail(f"--arbitrator: must be one of {REFINABLE}; got {arbitrator!r}")
    ms = load_modules_or_fail(modules)
    config = intask_world(config, ms, max_steps)
    check_writable(out)
    try:
        check_refinable(ms, arbitrator)
    except ValueError as exc:
        fail(f"--arbitrator: {exc}")
    typer.echo(f"refining under {arbitrator}: {episodes} episodes", err=True)
    try:
        res = run_refine(ms, arbitrator, config, progress=episode_progress("refine"))
    except ValueError as exc:
        fail(str(exc))
    path = res.modules.save(out)
    typer.echo(f"refined in {res.seconds:.1f} s over {res.env_steps:,} steps")
    typer.echo(f"wrote {path} (checksum {res.modules.checksum[:12]})")
    from modarb.analysis.curves import intask_curve

    _write_curves(intask_curve(res, arbitrator), out, f"Refinement under {arbitrator}")
