"""A stored run as pandas DataFrames, for your own analysis (``modarb.load_run``).

Needs the ``pandas`` extra (``pip install 'modarb[pandas]'``); the rest of modarb does not.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import pandas as pd

PANDAS_HINT = "modarb.load_run needs pandas: pip install 'modarb[pandas]'"


@dataclass(frozen=True)
class RunFrames:
    """One run folder's results as DataFrames."""

    path: Path
    """The run folder."""
    trials: pd.DataFrame = field(repr=False)
    """One row per trial, the columns of ``trials.parquet`` (docs/sweeps.md)."""
    summary: pd.DataFrame = field(repr=False)
    """One row per arbitrator and setting, the columns of ``summary.parquet``
    (docs/reproduce.md, "The summary"), computed from the trials as ``modarb plot`` writes
    it (so it is current even where the folder's own summary file is older)."""
    manifest: dict[str, Any] = field(repr=False)
    """The run's ``manifest.json`` (config, modules, seeds, timings)."""


def run_frames(run_dir: str | os.PathLike[str]) -> RunFrames:
    """Read a finished run folder (``modarb sweep --out DIR``) as :class:`RunFrames`:
    ``trials`` and ``summary`` as pandas DataFrames, and the manifest.

    The folder is read and checked as every analysis reads it
    (:func:`modarb.analysis.run.load_run`): ``ValueError`` naming the folder for a missing
    or incomplete run or a damaged trials table; ``ImportError`` saying what to install
    when pandas is missing."""
    try:
        import pandas  # noqa: F401
    except ImportError as exc:
        raise ImportError(PANDAS_HINT) from exc
    from modarb.analysis.run import load_run
    from modarb.analysis.summary import summarize

    run = load_run(run_dir)
    return RunFrames(
        path=run.path,
        trials=run.trials.to_pandas(),
        summary=summarize(run.trials).to_pandas(),
        manifest=run.manifest,
    )


__all__ = ["RunFrames", "run_frames"]
