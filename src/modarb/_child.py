"""Python programs run beside the caller, in a second process (work that overlaps on two
cores: compiling the trainer while the engine compiles, drawing a run's figures while its
report is built)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path


def start(code: str, *args: str, capture: bool = False) -> subprocess.Popen[str] | None:
    """``python -c code args...`` in a child that imports this same modarb (its folder goes
    first on ``PYTHONPATH``) with the caller's environment (numba's cache folder included);
    ``None`` on a one-core machine, where nothing would overlap. With ``capture`` the
    child's stdout and stderr are kept (text), else discarded."""
    if (os.cpu_count() or 1) < 2:
        return None
    env = dict(os.environ)
    here = str(Path(__file__).resolve().parents[1])
    env["PYTHONPATH"] = os.pathsep.join(p for p in (here, env.get("PYTHONPATH")) if p)
    out = subprocess.PIPE if capture else subprocess.DEVNULL
    return subprocess.Popen(
        [sys.executable, "-c", code, *args],
        stdin=subprocess.DEVNULL,
        stdout=out,
        stderr=out,
        env=env,
        text=True,
    )
