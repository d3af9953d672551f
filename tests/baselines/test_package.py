"""The core install needs neither PyTorch nor Stable-Baselines3."""

import subprocess
import sys

import pytest

from modarb.baselines import deep


def test_core_imports_do_not_load_torch():
    code = (
        "import sys, modarb, modarb.cli, modarb.analysis.report, modarb.analysis.joint, "
        "modarb.baselines.deep, modarb.modules.cost, modarb.studies.reproduce\n"
        "assert 'torch' not in sys.modules and 'stable_baselines3' not in sys.modules"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_missing_extra_says_how_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)
    with pytest.raises(deep.BaselinesUnavailable, match=r'pip install "modarb\[baselines\]"'):
        deep.require_sb3()
