"""Fixtures of the analysis tests (tables from :mod:`.helpers`)."""

import pyarrow as pa
import pytest

from .helpers import synthetic_trials, write_run


@pytest.fixture(scope="session")
def small_trials() -> pa.Table:
    """2 arbitrators on a 2 x 2 grid, 20 maps per setting."""
    return synthetic_trials()


@pytest.fixture(scope="session")
def thesis_corners() -> pa.Table:
    """The three thesis arbitrators on the grid's corners (the settings the thesis quotes)."""
    return synthetic_trials(
        arbitrators=("combination", "selection", "voting"),
        maps=30,
        skill={"combination": 0.05, "selection": -0.1},
    )


@pytest.fixture(scope="session")
def report(tmp_path_factory, thesis_corners):
    """``(run folder, report.md text, report.html text)``: a run of :func:`thesis_corners` and
    the report written for it (with a training time and modules options), read by the
    report's and the overview's tests, which leave the folder as it is."""
    from modarb.analysis.report import write_report

    run = write_run(tmp_path_factory.mktemp("r") / "run", thesis_corners)
    path = write_report(
        run, extra={"training time (s)": 1.25, "modules options": {"lam": 0.8, "episodes": 10}}
    )
    return run, path.read_text(), (run / "report.html").read_text()
