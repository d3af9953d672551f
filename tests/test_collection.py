"""Collecting the tests needs no extra beyond the test extra: with the packages of the others
hidden, pytest collects every test file without an error; the files that need one are
skipped (``pytest.importorskip``), and CI, which has every extra, runs them
(``MODARB_REQUIRE_EXTRAS=1``, tests/conftest.py)."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXTRAS = ("material", "mkdocs", "mkdocstrings", "stable_baselines3", "tensorboard", "torch")
"""Top-level packages of the extras the test extra does not install (pyproject.toml): the
baselines (Stable-Baselines3, PyTorch, TensorBoard) and the docs (mkdocs and its plugins).
The test extra's own (pytest, pytest-xdist, hypothesis, ray, video, pandas, playwright,
pygame) are what running the tests means."""
HIDE = f"""
import importlib.abc
import sys

class _Hidden(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in {set(EXTRAS)!r}:
            raise ModuleNotFoundError(f"No module named {{name!r}} (hidden)", name=name)
        return None

sys.meta_path.insert(0, _Hidden())
"""


@pytest.mark.slow
def test_tests_are_collected_without_the_optional_extras(tmp_path):
    (tmp_path / "sitecustomize.py").write_text(HIDE)
    path = [str(tmp_path), *filter(None, [os.environ.get("PYTHONPATH")])]
    env = {k: v for k, v in os.environ.items() if k != "MODARB_REQUIRE_EXTRAS"}
    env["PYTHONPATH"] = os.pathsep.join(path)
    done = subprocess.run(
        [sys.executable, "-m", "pytest", "--collect-only", "-q", "-p", "no:cacheprovider", "-rs"],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    out = done.stdout + done.stderr
    assert done.returncode == 0, out[-3000:]
    assert "error" not in out.lower().split("short test summary")[-1], out[-3000:]
    # The hiding works: the env checker's file is skipped, not collected.
    assert "test_env_check.py::" not in out and "stable_baselines3" in out, out[-3000:]
