"""Cold compile and warm speed of module training, alternating between source trees:
``python benchmarks/bench_train.py [SRC ...] [--repeats 3]``.

Each ``SRC`` is the ``src`` folder of a checkout (default: this checkout's); comparing two
commits means ``git worktree add`` (or ``git archive``) of the other one and passing both.
Every run is a fresh interpreter with ``PYTHONPATH=SRC`` and an empty ``NUMBA_CACHE_DIR``: it
times the import and first training of a tiny set (``size=3, episodes=1``, so nearly all of
it is the trainer's compile) in process CPU seconds, then trains the thesis's classes at the
defaults three times and keeps the median wall time, and counts their env steps. The trees
take turns, ``repeats`` times each; the medians and each run are printed. A benchmark, not a
test: on a shared machine compare only trees measured in the same run.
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
c0 = time.process_time()
from modarb.modules import train_modules
train_modules(size=3, episodes=1)
cold = time.process_time() - c0
times = []
for _ in range(3):
    t0 = time.perf_counter()
    from modarb.modules.training import train_modules_curves
    _, curves = train_modules_curves()
    times.append(time.perf_counter() - t0)
steps = sum(int(c.env_steps.sum()) for c in curves.values())
print(cold, sorted(times)[1], steps)
"""


def _run(src: Path) -> tuple[float, float, int]:
    """(cold CPU seconds, warm training seconds, env steps) of one run with ``src``."""
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, PYTHONPATH=str(src), NUMBA_CACHE_DIR=cache)
        out = subprocess.run(
            [sys.executable, "-c", _PROGRAM], env=env, capture_output=True, text=True, check=True
        ).stdout.split()
    return float(out[0]), float(out[1]), int(out[2])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("src", nargs="*", type=Path, default=[Path(__file__).parents[1] / "src"])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    runs: dict[Path, list[tuple[float, float, int]]] = {s: [] for s in args.src}
    for _ in range(args.repeats):
        for src in args.src:
            runs[src].append(_run(src))
            cold, warm, steps = runs[src][-1]
            print(f"{src}: cold {cold:.2f} s CPU, warm {warm:.3f} s, {steps / warm / 1e6:.2f} M steps/s")
    for src, rs in runs.items():
        cold = statistics.median(r[0] for r in rs)
        warm = statistics.median(r[1] for r in rs)
        print(f"median {src}: cold compile {cold:.2f} s CPU, training {warm:.3f} s "
              f"({rs[0][2]:,} env steps, {rs[0][2] / warm / 1e6:.2f} M steps/s)")  # fmt: skip


if __name__ == "__main__":
    main()
