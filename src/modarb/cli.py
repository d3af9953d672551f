"""modarb's command line: thin wrappers that parse options, call the library and print."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from modarb._version import __version__

app = typer.Typer(
    name="modarb",
    help="Modular reinforcement learning on the predator-prize grid world.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _fail(message: str) -> None:
    """Print a one-line error and exit with code 2."""
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(code=2)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"modarb {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True,
                                          help="Print the version and exit.")] = False,
) -> None:
    """Modular reinforcement learning on the predator-prize grid world."""


def _read_layout(path: Path | None) -> str | None:
    if path is None:
        return None
    try:
        return path.read_text()
    except OSError as exc:
        _fail(f"--layout: cannot read {path}: {exc.strerror}")
    return None


def _make_env(size: int, p_obstacle: float, p_chase: float, max_steps: int,
              layout: str | None):
    from modarb.domain.layout import parse_layout
    from modarb.env import PredatorPrizeEnv

    if layout is not None:
        size = parse_layout(layout).size
    return PredatorPrizeEnv(size=size, p_obstacle=p_obstacle, p_chase=p_chase,
                            max_steps=max_steps, render_mode="ansi")


SeedOpt = Annotated[int, typer.Option("--seed", help="Seed of the map and the predator.")]
SizeOpt = Annotated[int, typer.Option("--size", help="Side m of the m x m grid (>= 3).")]
PObsOpt = Annotated[float, typer.Option("--p-obstacle", help="Obstacle probability per cell.")]
PChaseOpt = Annotated[float, typer.Option("--p-chase", help="Probability the predator chases.")]
LayoutOpt = Annotated[Path | None, typer.Option(
    "--layout", help="Text file with a fixed map: . empty, A agent, X predator, * prize, # obstacle.")]


@app.command()
def show(seed: SeedOpt = 0, size: SizeOpt = 9, p_obstacle: PObsOpt = 0.2,
         p_chase: PChaseOpt = 1.0, layout: LayoutOpt = None) -> None:
    """Print a map: a random one from --seed, or the one in --layout."""
    text = _read_layout(layout)
    try:
        env = _make_env(size, p_obstacle, p_chase, 1000, text)
        _, info = env.reset(seed=seed, options={"layout": text} if text else None)
    except ValueError as exc:
        _fail(str(exc))
    typer.echo(env.render(), nl=False)
    typer.echo(f"{info['n_prizes']} prizes, {int(env.trial_arrays[2].sum())} obstacles; "
               f"A agent, X predator, * prize, # obstacle")


@app.command()
def play(
    seed: SeedOpt = 0,
    size: SizeOpt = 9,
    p_obstacle: PObsOpt = 0.2,
    p_chase: PChaseOpt = 1.0,
    layout: LayoutOpt = None,
    max_steps: Annotated[int, typer.Option("--max-steps", help="Step limit of the trial.")] = 1000,
    modules: Annotated[Path | None, typer.Option(
        "--modules", help="Modules file from 'modarb train'; without it a random agent plays.")] = None,
    arbitrator: Annotated[str, typer.Option("--arbitrator",
                                            help="Arbitrator of the modular agent.")] = "combination",
    frames: Annotated[bool, typer.Option("--frames/--summary",
                                         help="Print every frame, or only the summary.")] = True,
    explain: Annotated[bool, typer.Option("--explain",
                                          help="Print what each module instance argued.")] = False,
) -> None:
    """Play one episode and print its frames and summary."""
    import numpy as np

    text = _read_layout(layout)
    try:
        env = _make_env(size, p_obstacle, p_chase, max_steps, text)
        obs, info = env.reset(seed=seed, options={"layout": text} if text else None)
        agent = None
        if modules is not None:
            from modarb.arbitration.agent import ModularAgent
            from modarb.modules.artifact import load_modules

            agent = ModularAgent(load_modules(modules), arbitrator=arbitrator, seed=seed)
    except ValueError as exc:
        _fail(str(exc))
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
    typer.echo(f"{outcome} after {info['steps']} steps: cum_reward {total:+g}, collected "
               f"{info['collected']}/{info['n_prizes']}, obstacle hits {info['obstacle_hits']}")


def main() -> None:
    """Entry point of the ``modarb`` console script."""
    app()
