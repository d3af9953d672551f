"""Commands that run trials: ``sweep`` (paired sweeps, local or Ray) and ``bench``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from modarb.arbitration import ARBITRATORS
from modarb.cli._common import (
    ProgressLines,
    app,
    config_option,
    fail,
    interrupted_code,
    rules_name,
)
from modarb.domain.config import ORIGINAL_P_CHASE, WorldConfig
from modarb.experiments.config import SweepConfig, grid_text, load_sweep_plugins

PANEL = "Experiments"


@app.command(rich_help_panel=PANEL)
def bench(
    json_out: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    modules: Annotated[
        Path | None,
        typer.Option("--modules", help="Modules file (default: train the defaults first)."),
    ] = None,
    repeats: Annotated[int, typer.Option("--repeats", help="Timed runs per figure.")] = 3,
    maps: Annotated[int, typer.Option("--maps", help="Maps per setting.")] = 300,
) -> None:
    """Measure the engine: agent-steps/s per arbitrator, the thesis experiment's wall time
    and the cost per step against the number of objects.

    **Examples**

    * `modarb bench`: the engine's speed, as text
    * `modarb bench --json --repeats 5`
    """
    import json

    from modarb.engine.bench import run_benchmark
    from modarb.modules import load_modules, train_modules

    try:
        ms = load_modules(modules) if modules is not None else train_modules()
        if repeats < 1 or maps < 1:
            raise ValueError("--repeats and --maps must be >= 1")
        from modarb.experiments.config import MAX_TRIALS

        if 121 * maps > MAX_TRIALS:
            raise ValueError(f"--maps must be at most {MAX_TRIALS // 121:,} (121 settings each)")
    except ValueError as exc:
        fail(str(exc))

    def say(msg: str) -> None:
        if not json_out:
            typer.echo(msg)
        else:
            typer.echo(msg, err=True)

    result = run_benchmark(ms, repeats=repeats, maps=maps, log=say)
    if json_out:
        typer.echo(json.dumps(result, indent=2))


class _SweepDisplay:
    """Progress of a sweep on stderr: one updating line on a terminal, else a line at each
    tenth of the chunks (:class:`~modarb.cli._common.ProgressLines`)."""

    def __init__(self) -> None:
        self.lines = ProgressLines()
        self.last = None

    def __call__(self, p) -> None:
        self.last = p
        line = (
            f"sweep: {p.chunks_done}/{p.chunks_total} chunks, {p.trials_done}/"
            f"{p.trials_total} trials, {p.trials_per_second:,.0f} trials/s, "
            f"{p.elapsed:.1f} s"
        )
        if p.trials_per_second > 0 and p.trials_done < p.trials_total:
            line += f", about {(p.trials_total - p.trials_done) / p.trials_per_second:.0f} s left"
        if p.resumed_chunks:
            line += f" ({p.resumed_chunks} chunks from an earlier attempt)"
        self.lines(line)

    def close(self) -> None:
        self.lines.close()


@app.command(rich_help_panel=PANEL)
def sweep(
    modules: Annotated[Path, typer.Option("--modules", help="Modules file from 'modarb train'.")],
    out: Annotated[
        Path,
        typer.Option(
            "--out", help="Run folder: new, or an earlier attempt at the same sweep (resumed)."
        ),
    ],
    config: Annotated[
        Path | None,
        typer.Option(
            "--config",
            help="TOML file of sweep fields (e.g. a run's config.toml); the options "
            "given here override it.",
        ),
    ] = None,
    arbitrators: Annotated[
        str | None,
        config_option(
            SweepConfig,
            "arbitrators",
            show_default=True,
            note=f"Comma-separated; registered: {', '.join(ARBITRATORS)}.",
        ),
    ] = None,
    plugin: Annotated[str | None, config_option(SweepConfig, "plugins", "--plugin")] = None,
    import_config_plugins: Annotated[
        bool,
        typer.Option(
            "--import-config-plugins",
            help="Import the plugins the --config file lists: their code runs, each file "
            "named first. Without it a config's plugins are imported only when named with "
            "--plugin; a config file is data, and may come from someone else.",
        ),
    ] = False,
    maps: Annotated[int | None, config_option(SweepConfig, "maps", show_default=True)] = None,
    p_obstacle: Annotated[
        str | None, config_option(SweepConfig, "p_obstacle", show_default=True)
    ] = None,
    p_chase: Annotated[str | None, config_option(SweepConfig, "p_chase", show_default=True)] = None,
    p_prize: Annotated[
        float | None, config_option(WorldConfig, "p_prize", show_default=True)
    ] = None,
    max_steps: Annotated[
        int | None, config_option(WorldConfig, "max_steps", show_default=True)
    ] = None,
    size: Annotated[int | None, config_option(WorldConfig, "size", show_default=True)] = None,
    seed: Annotated[int | None, config_option(SweepConfig, "seed", show_default=True)] = None,
    workers: Annotated[int | None, config_option(SweepConfig, "workers", show_default=True)] = None,
    backend: Annotated[str | None, config_option(SweepConfig, "backend", show_default=True)] = None,
    address: Annotated[str | None, config_option(SweepConfig, "address", show_default=True)] = None,
    chunk_trials: Annotated[
        int | None, config_option(SweepConfig, "chunk_trials", show_default=True)
    ] = None,
    rules: Annotated[
        str | None,
        config_option(
            WorldConfig,
            "rules",
            show_default=True,
            note="A sweep takes a named set, which also picks the agent's rules. With "
            "'original' and no --p-chase, the p_chase grid is the original "
            f"experiment's {grid_text(ORIGINAL_P_CHASE)}.",
        ),
    ] = None,
) -> None:
    """Run every arbitrator on a grid of (p_obstacle, p_chase) settings (thesis Ch. 4 §5).

    Writes trials.parquet and manifest.json to --out. Rerun the same command to resume.

    **Examples**

    * `modarb sweep --modules modules.npz --out runs/thesis`: the thesis's sweep (108,900 trials)
    * `modarb sweep --modules modules.npz --out runs/mine --p-obstacle 0:0.5:0.1 --maps 100`
    * `modarb sweep --modules original.npz --rules original --out runs/original`
    * `modarb sweep --config runs/thesis/config.toml --modules modules.npz --out runs/again`:
      the same settings into a new folder (a config's plugins are imported only when named
      with --plugin, or with --import-config-plugins)
    * `modarb sweep --modules modules.npz --out runs/p --plugin mine.py --arbitrators mine`
    """
    import os

    from modarb.experiments import parse_grid, run_sweep
    from modarb.modules import load_modules

    def say(line: str) -> None:
        typer.echo(line, err=True)

    try:
        if import_config_plugins and config is None:
            raise ValueError("--import-config-plugins imports the plugins of --config; give one")
        named = None
        if plugin is not None:
            named = load_sweep_plugins(plugin, say)  # named by the user: imported, each named
        base = (
            SweepConfig.from_toml(config, import_config_plugins, say, plugins=named)
            if config is not None
            else SweepConfig()
        )
        given: dict[str, Any] = {
            "plugins": plugin,
            "arbitrators": arbitrators,
            "maps": maps,
            "p_prize": p_prize,
            "max_steps": max_steps,
            "size": size,
            "seed": seed,
            "workers": workers,
            "backend": backend,
            "address": address,
            "chunk_trials": chunk_trials,
            "rules": None if rules is None else rules_name(rules),
        }
        given = {k: v for k, v in given.items() if v is not None}
        if p_obstacle is not None:
            given["p_obstacle"] = parse_grid(p_obstacle, "--p-obstacle")
        if p_chase is not None:
            given["p_chase"] = parse_grid(p_chase, "--p-chase")
        elif rules == "original" and config is None:
            given["p_chase"] = ORIGINAL_P_CHASE
        cfg = base.updated(**given)
        ms = load_modules(modules)
    except ValueError as exc:
        fail(str(exc))
    display = _SweepDisplay()
    try:
        run_dir = run_sweep(
            cfg,
            ms,
            out,
            modules_path=modules,
            progress=display,
            log=say,
        )
    except ValueError as exc:
        display.close()
        fail(str(exc))
    except KeyboardInterrupt as exc:
        display.close()
        p = display.last
        done = f"{p.chunks_done} of {p.chunks_total} chunks are" if p else "finished chunks are"
        typer.echo(
            f"interrupted: {done} stored in {out}; run the same command again to resume", err=True
        )
        raise typer.Exit(code=interrupted_code(exc)) from None
    display.close()
    typer.echo(
        f"{run_dir}: {cfg.n_trials} trials ({len(cfg.arbitrators)} arbitrators x "
        f"{cfg.n_settings} settings x {cfg.maps} maps) in trials.parquet, "
        f"manifest.json"
    )
    try:
        from modarb.analysis.summary import write_summary
    except ImportError as exc:
        if exc.name not in ("modarb.analysis", "modarb.analysis.summary"):
            raise
    else:
        written = write_summary(run_dir)
        if isinstance(written, str | os.PathLike):
            typer.echo(f"wrote {written}")
