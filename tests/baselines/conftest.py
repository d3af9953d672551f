"""Fixtures of the baseline tests: a private signing key, a tiny sweep and a tiny baseline."""

import pytest
from typer.testing import CliRunner

from modarb.cli import app

runner = CliRunner()
TINY_SWEEP = ["--maps", "3", "--p-obstacle", "0,0.5", "--p-chase", "0.5,1", "--max-steps", "60"]


@pytest.fixture(scope="session", autouse=True)
def model_key(tmp_path_factory):
    """The tests sign and check model sidecars with their own key, never the user's."""
    path = tmp_path_factory.mktemp("key") / "model-key"
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("MODARB_KEY_FILE", str(path))
        yield path


@pytest.fixture(scope="session")
def tiny_sweep(modules9, tmp_path_factory):
    """A finished 3-arbitrator sweep on 4 settings x 3 maps, 60 steps per trial."""
    folder = tmp_path_factory.mktemp("sweep")
    modules = modules9.save(folder / "modules.npz")
    out = folder / "run"
    result = runner.invoke(
        app, ["sweep", "--modules", str(modules), "--out", str(out), *TINY_SWEEP]
    )
    assert result.exit_code == 0, result.output
    return out
