"""What every command shares: the app, one-line failures, shared options and checks."""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Any

import typer
import typer.core

from modarb._fielddocs import field_docs
from modarb._version import __version__
from modarb.engine.intask import INTASK_MAX_STEPS, InTaskConfig

_type_label = typer.core.TyperOption.display_type_rich


def _no_flag_label(self: typer.core.TyperOption, ctx: Any) -> str | None:
    """A flag takes no value, so its help shows no type (typer labels it ``<bool>``)."""
    return None if self.is_flag else _type_label(self, ctx)


typer.core.TyperOption.display_type_rich = _no_flag_label  # type: ignore[method-assign]

app = typer.Typer(
    name="modarb",
    help="Modular reinforcement learning on the predator-prize grid world.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    # Help texts are Markdown: a docstring's paragraphs are rewrapped to the terminal.
    rich_markup_mode="markdown",
)


def _thesis_grids() -> tuple[str, str]:
    from modarb.domain.config import THESIS_P_CHASE, THESIS_P_OBSTACLE
    from modarb.experiments.config import grid_text

    return grid_text(THESIS_P_OBSTACLE), grid_text(THESIS_P_CHASE)


THESIS_OBSTACLE_GRID, THESIS_CHASE_GRID = _thesis_grids()
"""The thesis's grids as option text (0:0.5:0.05 and 0.5:1:0.05)."""


def fail(message: str) -> None:
    """Print a one-line error and exit with code 2."""
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(code=2)


def interrupted_code(exc: KeyboardInterrupt) -> int:
    """Exit code of an interrupted sweep: 130 for Ctrl-C, 143 for SIGTERM (128 + signal)."""
    from modarb.experiments import SweepTerminated

    return 143 if isinstance(exc, SweepTerminated) else 130


def _version(value: bool) -> None:
    if value:
        typer.echo(f"modarb {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool,
        typer.Option(
            "--version", callback=_version, is_eager=True, help="Print the version and exit."
        ),
    ] = False,
) -> None:
    """Modular reinforcement learning on the predator-prize grid world."""


def read_layout(path: Path | None) -> str | None:
    """The text of a ``--layout`` file (bounded, :func:`~modarb.domain.layout.read_layout_file`),
    or a one-line failure."""
    from modarb.domain.layout import read_layout_file

    if path is None:
        return None
    try:
        return read_layout_file(path)
    except ValueError as exc:
        fail(f"--{exc}")
    return None


def make_env(
    size: int,
    p_obstacle: float,
    p_chase: float,
    max_steps: int,
    layout: str | None,
    rules: str = "standard",
):
    from modarb.env import PredatorPrizeEnv

    return PredatorPrizeEnv.for_layout(
        layout,
        size=size,
        p_obstacle=p_obstacle,
        p_chase=p_chase,
        max_steps=max_steps,
        render_mode="ansi",
        rules=rules_name(rules),
    )


def rules_name(rules: str) -> str:
    """``rules`` if it names a rule set, else a ValueError listing the choices."""
    from modarb.domain.rules import RULE_SETS

    if rules not in RULE_SETS:
        raise ValueError(f"--rules must be one of {', '.join(RULE_SETS)}; got {rules!r}")
    return rules


SeedOpt = Annotated[int, typer.Option("--seed", help="Seed of the map and the predator.")]


SizeOpt = Annotated[int, typer.Option("--size", help="Side m of the m x m grid (>= 3).")]


PObsOpt = Annotated[float, typer.Option("--p-obstacle", help="Obstacle probability per cell.")]


PChaseOpt = Annotated[float, typer.Option("--p-chase", help="Probability the predator chases.")]


RulesOpt = Annotated[
    str,
    typer.Option(
        "--rules",
        help="Rule set: 'standard' (the thesis's text) or 'original' (the rules its "
        "experiment ran: same-cell capture, scored capture step, two-draw maps, one more "
        "step, predator seen within 3, coin-flip ties; docs/domain.md).",
    ),
]


LayoutOpt = Annotated[
    Path | None,
    typer.Option(
        "--layout",
        help="Text file with a fixed map: . empty, A agent, X predator, * prize, # obstacle.",
    ),
]


def flag_of(field: str) -> str:
    """The command-line flag of a config field: ``max_steps`` -> ``--max-steps``."""
    return "--" + field.replace("_", "-")


def _default_text(value: Any) -> str:
    from modarb.domain.rules import WorldRules
    from modarb.experiments.config import grid_text

    if isinstance(value, WorldRules):
        return value.name
    if isinstance(value, tuple) and value and all(isinstance(v, float) for v in value):
        return grid_text(value)
    if isinstance(value, tuple):
        return ",".join(str(v) for v in value)
    return str(value)


def config_option(
    cls: type, field: str, flag: str | None = None, *, show_default: bool = False, note: str = ""
) -> Any:
    """A typer option for field ``field`` of the config dataclass ``cls``: its flag
    (:func:`flag_of` unless given) and its help, the field's docstring, so that each help text
    exists once. ``show_default`` appends the field's default (for options whose command-line
    default is None, meaning "the config's"); ``note`` is appended to the help."""
    text = field_docs(cls).get(field, "")
    if note:
        text = f"{text} {note}".strip()
    default = {f.name: f for f in dataclasses.fields(cls)}[field].default
    if show_default and default is not None:
        text = f"{text} [default: {_default_text(default)}]"
    return typer.Option(flag or flag_of(field), help=text)


def with_flag(
    message: str, fields: type | Mapping[str, str], renamed: Mapping[str, str] | None = None
) -> str:
    """Prefix a library message that starts with a field name with the option that set it.

    ``fields`` is a config dataclass (each field's flag by :func:`flag_of`, except those in
    ``renamed``) or a mapping of field names to flags."""
    if isinstance(fields, Mapping):
        flags = dict(fields)
    else:
        flags = {f.name: flag_of(f.name) for f in dataclasses.fields(fields)}
    flags.update(renamed or {})
    for field, flag in flags.items():
        if message.startswith(f"{field} ") or message.startswith(f"{field}:"):
            return f"{flag}: {message}"
    return message


def plain_table(header: list[str], rows: list[list[str]]) -> str:
    """Columns padded to their widest cell, for the terminal."""
    cells = [header, *rows]
    widths = [max(len(str(r[i])) for r in cells) for i in range(len(header))]
    lines = ["  ".join(str(c).ljust(w) for c, w in zip(r, widths, strict=True)) for r in cells]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(line.rstrip() for line in lines)


def check_writable(path: Path) -> None:
    """Fail (exit 2) unless ``path`` can be created or replaced."""
    import os

    parent = path.parent if str(path.parent) else Path(".")
    if path.is_dir():
        fail(f"{path} is a folder, expected a file name")
    if parent.exists() and not os.access(parent, os.W_OK):
        fail(f"cannot write to {parent}: permission denied")
    if not parent.exists():
        try:
            parent.mkdir(parents=True)
        except OSError as exc:
            fail(f"cannot create {parent}: {exc.strerror}")
    probe_folder(parent)


def probe_folder(folder: Path) -> None:
    """Fail (exit 2) unless a file can really be created in ``folder`` (permission bits do
    not tell, e.g. for root or on special file systems)."""
    import tempfile

    try:
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".modarb-probe-"):
            pass
    except OSError as exc:
        fail(f"cannot write to {folder}: {exc.strerror or exc}")


def check_out_folder(folder: Path) -> None:
    """Fail (exit 2) unless ``folder`` is, or can be made, a writable folder."""
    if folder.exists() and not folder.is_dir():
        fail(f"--out: {folder} exists and is not a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        fail(f"--out: cannot create {folder}: {exc.strerror or exc}")
    probe_folder(folder)


def intask_config(episodes, alpha, max_steps, p_obstacle, p_chase, seed):
    """The in-task learners' config of these options, without its world (which
    :func:`intask_world` adds once the modules are loaded); ``--max-steps`` is checked
    here, so that every bad option fails before a file is read."""
    from modarb.domain.config import MAX_STEPS, check_int
    from modarb.experiments.config import parse_grid

    try:
        check_int(max_steps, "--max-steps", 1, MAX_STEPS)
        return InTaskConfig(
            episodes=episodes,
            alpha=alpha,
            p_obstacle=parse_grid(p_obstacle, "p_obstacle"),
            p_chase=parse_grid(p_chase, "p_chase"),
            seed=seed,
        )
    except ValueError as exc:
        fail(with_flag(str(exc), InTaskConfig))


def intask_world(config, modules, max_steps):
    """``config`` with the world its episodes play: the in-task default world at the
    modules' size, capped at ``max_steps`` steps."""
    import dataclasses

    from modarb.engine.intask import default_world

    world = default_world(modules.size).with_fields(max_steps=max_steps)
    return dataclasses.replace(config, world=world)


def load_modules_or_fail(path: Path):
    from modarb.modules import load_modules

    try:
        return load_modules(path)
    except ValueError as exc:
        fail(str(exc))


LOG_STEPS = 10
"""A progress count written to a log (not a terminal) gets a line at each tenth of its total,
at most 11 lines however many chunks or episodes it counts."""


class ProgressLines:
    """Progress on stderr: a counted line (``LABEL: DONE/TOTAL ...``, one kind of line per
    label) updates in place on a terminal; in a log it is written at its start, at each
    :data:`LOG_STEPS`-th of its total and at its end only. Other lines pass unchanged."""

    _COUNT = re.compile(r"^(?P<label>[^:]*): (?P<done>\d+)/(?P<total>\d+) ")

    def __init__(self, tty: bool | None = None) -> None:
        import sys

        self.tty = sys.stderr.isatty() if tty is None else tty
        self.width = 0
        self.steps: dict[str, int] = {}

    def __call__(self, line: str) -> None:
        m = self._COUNT.match(line)
        if m is None:
            self.close()
            typer.echo(line, err=True)
            return
        done, total = int(m["done"]), max(int(m["total"]), 1)
        if self.tty:
            typer.echo("\r" + line.ljust(self.width), err=True, nl=False)
            self.width = len(line)
            if done >= total:
                self.close()
            return
        step = min(done * LOG_STEPS // total, LOG_STEPS)
        if self.steps.get(m["label"]) != step or done >= total:
            self.steps[m["label"]] = step
            typer.echo(line, err=True)

    def close(self) -> None:
        """End an in-place line (call before printing anything else)."""
        if self.tty and self.width:
            typer.echo("", err=True)
            self.width = 0


def episode_progress(label: str):
    lines = ProgressLines()

    def say(done: int, total: int) -> None:
        lines(f"  {label}: {done}/{total} episodes")

    return say


def registered_arbitrators() -> str:
    """The registered arbitrators' names, for help texts."""
    from modarb.arbitration import ARBITRATORS

    return ", ".join(ARBITRATORS)


ArbitratorOpt = Annotated[
    str,
    typer.Option(
        "--arbitrator",
        help=f"Arbitrator of the modular agent: one of {registered_arbitrators()}.",
    ),
]


INTASK = InTaskConfig()
"""The in-task learners' defaults (``wlearn``, ``refine``, ``refine-study``)."""

_GRID_NOTE = "As START:STOP:STEP or a comma list."
EpisodesOpt = Annotated[int, config_option(InTaskConfig, "episodes")]
AlphaOpt = Annotated[float, config_option(InTaskConfig, "alpha")]
EpisodeCapOpt = Annotated[
    int,
    typer.Option(
        "--max-steps",
        help="Step cap of a learning episode (the in-task world's max_steps; shorter than "
        "the thesis's 1000 to spend the budget on more maps).",
    ),
]
EpisodePObsOpt = Annotated[str, config_option(InTaskConfig, "p_obstacle", note=_GRID_NOTE)]
EpisodePChaseOpt = Annotated[str, config_option(InTaskConfig, "p_chase", note=_GRID_NOTE)]
EpisodeSeedOpt = Annotated[int, config_option(InTaskConfig, "seed")]


EXIT_IO_ERROR = 74
"""Exit code when the file system fails a read or write (disk full, read-only, I/O error);
74 is EX_IOERR of sysexits.h. Files are written atomically, so none is left half-written."""
