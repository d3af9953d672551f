"""Cold compile of the engine, alternating between source trees:
``python benchmarks/bench_compile.py [SRC ...] [--repeats 3]``.

Each ``SRC`` is the ``src`` folder of a checkout (default: this checkout's); comparing two
commits means ``git worktree add`` (or a clone) of the other one and passing both. Every run
is a fresh interpreter with ``PYTHONPATH=SRC`` and an empty ``NUMBA_CACHE_DIR``. It times
:func:`modarb.engine.rollout.compile_leaves` (what ``modarb reproduce``'s main process compiles
beside the engine), then the engine's own compile (:func:`modarb.engine.warm_up` of the
original Q tables under the original rules, as reproduce's worker does), in process CPU
seconds, and the wall time of both. The trees take turns, ``repeats`` times each, so a
machine that speeds up or slows down during the run weighs on all of them alike; the medians
and each run are printed. A benchmark, not a test: on a shared machine compare only trees
measured in the same run.
"""

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

_PROGRAM = """
import time
c0, w0 = time.process_time(), time.perf_counter()
from modarb.engine.rollout import compile_leaves
compile_leaves()
c1 = time.process_time()
from modarb.domain.config import WorldConfig
from modarb.engine import warm_up
from modarb.modules.original import import_original
warm_up(import_original(), "combination", WorldConfig(rules="original"))
c2 = time.process_time()
print(c1 - c0, c2 - c1, time.perf_counter() - w0)
"""


def _run(src: Path) -> tuple[float, float, float]:
    """(leaves CPU, engine CPU, wall) of one cold compile with ``src`` on the path."""
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "PYTHONPATH": str(src), "NUMBA_CACHE_DIR": cache}
        out = subprocess.run(
            [sys.executable, "-c", _PROGRAM], env=env, capture_output=True, text=True, check=True
        )
    leaves, engine, wall = (float(x) for x in out.stdout.split())
    return leaves, engine, wall


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("src", nargs="*", type=Path, help="src folders (default: this checkout's)")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    trees = args.src or [Path(__file__).resolve().parent.parent / "src"]
    bad = [t for t in trees if not (t / "modarb" / "__init__.py").is_file()]
    if bad or args.repeats < 1:
        raise SystemExit(
            f"not a src folder holding modarb: {', '.join(map(str, bad))}"
            if bad
            else "--repeats must be at least 1"
        )
    runs: dict[Path, list[tuple[float, float, float]]] = {t: [] for t in trees}
    for k in range(args.repeats):
        for t in trees:
            leaves, engine, wall = _run(t)
            runs[t].append((leaves, engine, wall))
            print(
                f"run {k + 1} {t}: compile_leaves {leaves:.2f} s CPU, engine {engine:.2f} s CPU, "
                f"both {leaves + engine:.2f} s CPU, {wall:.2f} s wall",
                flush=True,
            )
    for t, r in runs.items():
        med = [statistics.median(x[i] for x in r) for i in range(3)]
        total = statistics.median(x[0] + x[1] for x in r)
        print(
            f"median {t}: compile_leaves {med[0]:.2f} s CPU, engine {med[1]:.2f} s CPU, "
            f"both {total:.2f} s CPU, {med[2]:.2f} s wall"
        )
