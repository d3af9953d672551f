"""Recording demonstrations at engine speed: ``python benchmarks/bench_demos.py [EPISODES]``.

Prints, for Module Combination with class weights at p_obstacle 0.2, p_chase 0.5 (the
defaults of ``modarb demos``): the cold compile of the recording path in a fresh
``NUMBA_CACHE_DIR`` (a subprocess), then the median of 5 runs of recording ``EPISODES``
(default 2000) episodes in decisions per second, and the time to write, read back and check,
and replay-verify the file.
"""

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

COLD = """
import time, numpy as np, modarb
from modarb.engine.demos import record_demos_table
ms = modarb.train_modules(episodes=10)
t = time.perf_counter()
record_demos_table(ms, "combination", np.arange(2), p_obstacle=0.2, p_chase=0.5)
print(time.perf_counter() - t)
"""


def cold_compile() -> float:
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        out = subprocess.run([sys.executable, "-c", COLD], env=env, capture_output=True,
                             text=True, check=True)  # fmt: skip
        return float(out.stdout.strip().splitlines()[-1])


def main() -> None:
    import modarb
    from modarb.demos import load_demos, verify
    from modarb.demos.format import write_table
    from modarb.engine.demos import record_demos_table

    episodes = int(sys.argv[1]) if len(sys.argv) > 1 else 2000
    print(f"cold compile of the recording path (fresh cache): {cold_compile():.2f} s")
    ms = modarb.train_modules()
    cw = {"prize": 1.0, "obstacle": 2.0, "predator": 0.5}
    seeds = np.arange(episodes)
    record_demos_table(ms, "combination", seeds[:10], p_obstacle=0.2, p_chase=0.5)
    rates, table = [], None
    for _ in range(5):
        t = time.perf_counter()
        table = record_demos_table(ms, "combination", seeds, p_obstacle=0.2, p_chase=0.5,
                                   class_weights=cw)  # fmt: skip
        rates.append(table.num_rows / (time.perf_counter() - t))
    print(f"recorded {episodes} episodes, {table.num_rows:,} decisions: median "
          f"{np.median(rates) / 1e6:.2f} M decisions/s (runs: "
          f"{', '.join(f'{r / 1e6:.2f}' for r in rates)})")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "d.parquet"
        t = time.perf_counter()
        write_table(path, table)
        t_write = time.perf_counter() - t
        t = time.perf_counter()
        demos = load_demos(path)
        t_load = time.perf_counter() - t
        t = time.perf_counter()
        verify(demos)
        t_verify = time.perf_counter() - t
        size = path.stat().st_size
    print(f"write {t_write:.2f} s ({size / 1e6:.1f} MB), "
          f"read and check {t_load:.2f} s, replay-verify {t_verify:.2f} s")


if __name__ == "__main__":
    main()
