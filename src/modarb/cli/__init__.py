"""modarb's command line: thin typer commands that parse options, call the library and print.

One module per area (:mod:`~modarb.cli.world`, :mod:`~modarb.cli.modules`,
:mod:`~modarb.cli.experiments`, :mod:`~modarb.cli.analysis`, :mod:`~modarb.cli.studies`,
:mod:`~modarb.cli.baselines`), each registering its commands on :data:`app`; what they share
is in :mod:`modarb.cli._common`.
"""

from __future__ import annotations

import typer

from modarb.cli._common import EXIT_IO_ERROR, app

# Each area registers its commands on import, in the order `modarb --help` lists them.
# isort: off
from modarb.cli import world, modules, experiments, studies, analysis, baselines, demos, irl  # noqa: F401
# isort: on


def main() -> None:
    """Entry point of the ``modarb`` console script: bad input exits 2, an interrupted sweep
    130 (Ctrl-C) or 143 (SIGTERM), a file-system failure :data:`EXIT_IO_ERROR`, each with a
    one-line message."""
    try:
        app()
    except OSError as exc:
        where = f" {exc.filename!s}" if exc.filename else ""
        typer.echo(
            f"error: cannot read or write{where}: {exc.strerror or exc} (no file was left "
            f"half-written; fix that and run the same command again)",
            err=True,
        )
        raise SystemExit(EXIT_IO_ERROR) from None
    except MemoryError:
        typer.echo("error: not enough memory for these sizes; choose smaller ones", err=True)
        raise SystemExit(2) from None


__all__ = ["EXIT_IO_ERROR", "app", "main"]
