"""Commands on one world: ``show`` a map, ``play`` an episode, ``replay`` one as a GIF, MP4
and HTML page."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from modarb.cli._common import (
    ArbitratorOpt,
    LayoutOpt,
    PChaseOpt,
    PObsOpt,
    RulesOpt,
    SeedOpt,
    SizeOpt,
    app,
    fail,
    make_env,
    read_layout,
)

PANEL = "World"


@app.command(rich_help_panel=PANEL)
def show(
    seed: SeedOpt = 0,
    size: SizeOpt = 9,
    p_obstacle: PObsOpt = 0.2,
    p_chase: PChaseOpt = 1.0,
    layout: LayoutOpt = None,
    rules: RulesOpt = "standard",
) -> None:
    """Print a map: a random one from --seed, or the one in --layout.

    **Examples**

    * `modarb show --seed 3`: a random 9 x 9 map
    * `modarb show --layout maze.txt`: a map from a text file
    """
    text = read_layout(layout)
    try:
        env = make_env(size, p_obstacle, p_chase, 1000, text, rules)
        _, info = env.reset(seed=seed, options={"layout": text} if text else None)
    except ValueError as exc:
        fail(str(exc))
    typer.echo(env.render(), nl=False)
    typer.echo(
        f"{info['n_prizes']} prizes, {int(env.trial_arrays[2].sum())} obstacles; "
        f"A agent, X predator, * prize, # obstacle"
    )


@app.command(rich_help_panel=PANEL)
def play(
    seed: SeedOpt = 0,
    size: SizeOpt = 9,
    p_obstacle: PObsOpt = 0.2,
    p_chase: PChaseOpt = 1.0,
    layout: LayoutOpt = None,
    max_steps: Annotated[int, typer.Option("--max-steps", help="Step limit of the trial.")] = 1000,
    modules: Annotated[
        Path | None,
        typer.Option(
            "--modules", help="Modules file from 'modarb train'; without it a random agent plays."
        ),
    ] = None,
    arbitrator: ArbitratorOpt = "combination",
    frames: Annotated[
        bool, typer.Option("--frames/--summary", help="Print every frame, or only the summary.")
    ] = True,
    explain: Annotated[
        bool, typer.Option("--explain", help="Print what each module instance argued.")
    ] = False,
    rules: RulesOpt = "standard",
) -> None:
    """Play one episode and print its frames and summary.

    **Examples**

    * `modarb play --seed 1`: one episode with freshly trained modules
    * `modarb play --modules modules.npz --arbitrator voting --explain`: why each step
    """
    import numpy as np

    text = read_layout(layout)
    try:
        env = make_env(size, p_obstacle, p_chase, max_steps, text, rules)
        obs, info = env.reset(seed=seed, options={"layout": text} if text else None)
        agent = None
        if modules is not None:
            from modarb.arbitration.agent import ModularAgent
            from modarb.modules.artifact import load_modules

            agent = ModularAgent(
                load_modules(modules), arbitrator=arbitrator, seed=seed, rules=rules
            )
    except ValueError as exc:
        fail(str(exc))
    rng = np.random.default_rng(seed)
    names = ("Up", "Down", "Left", "Right")
    total = 0.0
    if frames:
        typer.echo(f"step 0\n{env.render()}")
    while True:
        if agent is not None:
            if explain:
                typer.echo(agent.explain(obs).format())
            action = agent.act(obs)
        else:
            action = int(rng.integers(4))
        obs, reward, terminated, truncated, info = env.step(action)
        total += reward
        if frames:
            typer.echo(f"step {info['steps']}: {names[action]}, reward {reward:+g}\n{env.render()}")
        if terminated or truncated:
            break
    outcome = "success" if info["success"] else ("captured" if info["captured"] else "truncated")
    typer.echo(
        f"{outcome} after {info['steps']} steps: cum_reward {total:+g}, collected "
        f"{info['collected']}/{info['n_prizes']}, obstacle hits {info['obstacle_hits']}"
    )


@app.command(rich_help_panel=PANEL)
def replay(
    seed: SeedOpt = 0,
    size: SizeOpt = 9,
    p_obstacle: PObsOpt = 0.2,
    p_chase: PChaseOpt = 1.0,
    layout: LayoutOpt = None,
    max_steps: Annotated[int, typer.Option("--max-steps", help="Step limit of the trial.")] = 1000,
    modules: Annotated[
        Path | None,
        typer.Option(
            "--modules",
            help="Modules file from 'modarb train' (default: train the defaults first, a few "
            "seconds).",
        ),
    ] = None,
    arbitrator: ArbitratorOpt = "combination",
    rules: RulesOpt = "standard",
    out: Annotated[
        list[Path] | None,
        typer.Option(
            "--out",
            help="A folder (files replay-ARBITRATOR-seedN.FORMAT; default runs/replay) or, "
            "repeated, files ending in .gif, .mp4 or .html.",
        ),
    ] = None,
    formats: Annotated[
        str | None,
        typer.Option(
            "--formats",
            help="With a folder --out: comma list of gif, mp4, html (default gif,html; mp4 "
            "needs the video extra).",
        ),
    ] = None,
    plugin: Annotated[
        str | None,
        typer.Option(
            "--plugin",
            help="Comma list of modules or .py files that register arbitrators of your own "
            "(modarb.arbitration.register), loaded before --arbitrator is looked up.",
        ),
    ] = None,
) -> None:
    """Play one episode and write it as a GIF, an MP4 and one self-contained HTML page
    with a step slider showing what every module instance argued (open it in any browser,
    offline).

    **Examples**

    * `modarb replay --arbitrator selection --max-steps 50`: GIF and HTML in runs/replay
    * `modarb replay --modules modules.npz --formats gif,mp4,html --out runs/replay`
    * `modarb replay --seed 3 --out episode.html`: one file, named by its suffix
    * `modarb replay --plugin mine.py --arbitrator mine`: an arbitrator of your own
    """
    from modarb.replay import (
        MissingExtraError,
        check_settings,
        file_stem,
        plan_outputs,
        record_episode,
        write_replay,
    )

    text = read_layout(layout)
    settings = dict(
        arbitrator=arbitrator,
        seed=seed,
        rules=rules,
        size=size,
        p_obstacle=p_obstacle,
        p_chase=p_chase,
        max_steps=max_steps,
        layout=text,
    )
    try:
        if plugin is not None:
            from modarb.arbitration import load_plugins

            try:
                load_plugins([p for p in plugin.split(",") if p.strip()])
            except ValueError as exc:
                raise ValueError(f"--{exc}") from None
        names = None if formats is None else [f.strip() for f in formats.split(",")]
        plan = plan_outputs(out or [Path("runs/replay")], names, file_stem(arbitrator, seed))
        check_settings(**settings)
        if modules is not None:
            from modarb.modules import load_modules

            ms = load_modules(modules)
        else:
            from modarb.modules import train_modules

            typer.echo("training modules with the defaults", err=True)
            ms = train_modules()
        episode = record_episode(ms, **settings)
    except (ValueError, MissingExtraError) as exc:
        message = str(exc)
        fail(f"--{message}" if message.startswith(("out ", "formats ")) else message)
    for path in write_replay(episode, plan):
        typer.echo(f"wrote {path}")
    typer.echo(episode.title())
