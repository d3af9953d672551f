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
    check_writable,
    fail,
    load_modules_or_fail,
    make_env,
    plain_table,
    read_layout,
    with_flag,
)
from modarb.env import DEFAULT_P_CHASE, DEFAULT_P_OBSTACLE

PANEL = "World"


@app.command(rich_help_panel=PANEL)
def show(
    seed: SeedOpt = 0,
    size: SizeOpt = 9,
    p_obstacle: PObsOpt = DEFAULT_P_OBSTACLE,
    p_chase: PChaseOpt = DEFAULT_P_CHASE,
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
    p_obstacle: PObsOpt = DEFAULT_P_OBSTACLE,
    p_chase: PChaseOpt = DEFAULT_P_CHASE,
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
    human: Annotated[
        bool,
        typer.Option(
            "--human",
            help="You play: serve a page on this machine where the arrow keys (or W A S D) "
            "move the agent, with advice on demand and a scoreboard (docs/play.md).",
        ),
    ] = False,
    episodes: Annotated[
        int,
        typer.Option(
            "--episodes", help="With --human: maps to play, map k from seed --seed + k."
        ),
    ] = 1,
    record: Annotated[
        Path | None,
        typer.Option(
            "--record",
            help="With --human: record every finished episode to this demonstrations file "
            "(.parquet; an existing one is appended to).",
        ),
    ] = None,
    port: Annotated[
        int, typer.Option("--port", help="With --human: port on 127.0.0.1 (0: any free port).")
    ] = 0,
    browser: Annotated[
        bool,
        typer.Option("--browser/--no-browser", help="With --human: open the page in a browser."),
    ] = True,
    plugin: Annotated[
        str | None,
        typer.Option(
            "--plugin",
            help="With --human: comma list of modules or .py files registering arbitrators "
            "of your own, shown in the advice and the scoreboard.",
        ),
    ] = None,
    class_weights: Annotated[
        str | None,
        typer.Option(
            "--class-weights",
            help="With --human: per-class weights on the advisers' Q values, e.g. "
            "prize=1,obstacle=2,predator=0.5 (classes left out keep 1); recorded.",
        ),
    ] = None,
) -> None:
    """Play one episode and print its frames and summary, or (--human) play it yourself in
    a browser.

    **Examples**

    * `modarb play --seed 1`: one episode with freshly trained modules
    * `modarb play --modules modules.npz --arbitrator voting --explain`: why each step
    * `modarb play --human --episodes 3 --record me.parquet`: you play three maps, recorded
    """
    import numpy as np

    text = read_layout(layout)
    if human and explain:
        fail("--explain: not with --human (on the page, H shows every arbitrator's advice)")
    if human:
        _play_human(
            seed, size, p_obstacle, p_chase, text, max_steps, modules, arbitrator, rules,
            episodes, record, port, browser, plugin, class_weights,
        )  # fmt: skip
        return
    given = [f for f, v in (("--episodes", episodes != 1), ("--record", record is not None),
                            ("--port", port != 0), ("--no-browser", not browser),
                            ("--plugin", plugin is not None),
                            ("--class-weights", class_weights is not None)) if v]  # fmt: skip
    if given:
        fail(f"{', '.join(given)}: only with --human (you play in a browser)")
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


def _play_human(
    seed, size, p_obstacle, p_chase, layout, max_steps, modules, arbitrator, rules, episodes,
    record, port, browser, plugin, class_weights,
) -> None:  # fmt: skip
    """``modarb play --human``: check everything, then serve until Ctrl-C."""
    from modarb.cli.demos import parse_class_weights
    from modarb.demos import DemosError
    from modarb.play import PlayServer, PlaySession, PlaySettings, serve

    try:
        try:
            weights = parse_class_weights(class_weights)
        except ValueError as exc:
            raise ValueError(f"--{exc}") from None
        if plugin is not None:
            from modarb.arbitration import load_plugins

            try:
                load_plugins([p for p in plugin.split(",") if p.strip()])
            except ValueError as exc:
                raise ValueError(f"--{exc}") from None
        settings = PlaySettings(
            episodes=episodes, seed=seed, size=size, p_obstacle=p_obstacle, p_chase=p_chase,
            max_steps=max_steps, rules=rules, layout=layout, arbitrator=arbitrator,
        )  # fmt: skip
        if not 0 <= port <= 65535:
            raise ValueError(f"--port must be from 0 (any free port) to 65535, got {port}")
        if record is not None and record.suffix.lower() != ".parquet":
            raise ValueError(f"--record: {record} must end in .parquet (a demonstrations file)")
    except ValueError as exc:
        fail(with_flag(str(exc), PlaySettings))
    if record is not None:
        check_writable(record)
    if modules is not None:
        ms = load_modules_or_fail(modules)
    else:
        from modarb.modules import train_modules

        typer.echo(
            "training modules with the defaults (for the advice and the scoreboard)", err=True
        )
        ms = train_modules()
    try:
        session = PlaySession(settings, ms, record=record, class_weights=weights)
    except (DemosError, ValueError) as exc:
        message = str(exc)
        fail(f"--class-weights: {message}" if message.startswith("class_weights") else message)
    try:
        server = PlayServer(session, port=port)
    except (OSError, ValueError) as exc:
        session.close()
        fail(f"--port: cannot listen on 127.0.0.1:{port}: {getattr(exc, 'strerror', None) or exc}")
    note = serve(server, open_browser=browser, echo=typer.echo)
    typer.echo("stopped")
    if note is not None:
        typer.echo(note)
    rows = session.scoreboard()
    if rows:
        typer.echo(plain_table(["seed", "player", "outcome", "steps", "reward", "prizes"], rows))
    if session.recorder is not None:
        n = len(session.recorder.recorded)
        typer.echo(f"{n} episode{'s' if n != 1 else ''} recorded in {record} "
                   f"({session.recorder.writer.n_episodes} in the file)")  # fmt: skip


@app.command(rich_help_panel=PANEL)
def replay(
    seed: SeedOpt = 0,
    size: SizeOpt = 9,
    p_obstacle: PObsOpt = DEFAULT_P_OBSTACLE,
    p_chase: PChaseOpt = DEFAULT_P_CHASE,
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
    demos: Annotated[
        Path | None,
        typer.Option(
            "--demos",
            help="Show a recorded episode of this demonstrations file instead of playing one "
            "(its own world and seed; the grid options are not used).",
        ),
    ] = None,
    episode_index: Annotated[
        int, typer.Option("--episode", help="With --demos: which recorded episode (0 = first).")
    ] = 0,
    advice: Annotated[
        str | None,
        typer.Option(
            "--advice",
            help="With --demos and --modules: the arbitrator whose advice each frame shows "
            "(default: the recorded one, else combination).",
        ),
    ] = None,
) -> None:
    """Play one episode and write it as a GIF, an MP4 and one self-contained HTML page
    with a step slider showing what every module instance argued (open it in any browser,
    offline). With --demos, a recorded episode instead, replayed from its seed and checked
    step by step against the recording.

    **Examples**

    * `modarb replay --arbitrator selection --max-steps 50`: GIF and HTML in runs/replay
    * `modarb replay --modules modules.npz --formats gif,mp4,html --out runs/replay`
    * `modarb replay --seed 3 --out episode.html`: one file, named by its suffix
    * `modarb replay --plugin mine.py --arbitrator mine`: an arbitrator of your own
    * `modarb replay --demos me.parquet --episode 2 --modules modules.npz`: a recorded episode
    """
    if demos is not None:
        _replay_demos(demos, episode_index, modules, advice, out, formats, plugin)
        return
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


def _replay_demos(demos, index, modules, advice, out, formats, plugin) -> None:
    from modarb.demos import load_demos
    from modarb.replay import MissingExtraError, episode_from_demos, plan_outputs, write_replay

    try:
        if plugin is not None:
            from modarb.arbitration import load_plugins

            load_plugins([p for p in plugin.split(",") if p.strip()])
        recorded = load_demos(demos)
        if not 0 <= index < recorded.n_episodes:
            raise ValueError(
                f"--episode must be in 0..{recorded.n_episodes - 1} ({demos} holds "
                f"{recorded.n_episodes} episodes), got {index}"
            )
        if advice is not None:
            from modarb.arbitration import get_arbitrator

            get_arbitrator(advice)
        ep = recorded.episode(index)
        names = None if formats is None else [f.strip() for f in formats.split(",")]
        stem = f"demos-{ep.settings.policy}-episode{index}"
        plan = plan_outputs(out or [Path("runs/replay")], names, stem)
        ms = None
        if modules is not None:
            from modarb.modules import load_modules

            ms = load_modules(modules)
        episode = episode_from_demos(ep, ms, advice)
    except (ValueError, MissingExtraError) as exc:
        message = str(exc)
        fail(f"--{message}" if message.startswith(("out ", "formats ")) else message)
    for path in write_replay(episode, plan):
        typer.echo(f"wrote {path}")
    typer.echo(f"episode {index} of {demos}: {episode.title()}")
