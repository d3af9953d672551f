"""CPU time of drawing a stored run's figures:
``python benchmarks/bench_figures.py RUN [RUN ...] [--repeats 3] [--keep DIR]``.

Each ``RUN`` (a finished run folder) is copied to a temporary folder first, since drawing
writes into ``RUN/figures/``. Prints the median process CPU time of
:func:`modarb.analysis.figures.draw_all` per run and, for a run under the original rules, of
:func:`modarb.analysis.published.draw_published` (its comparisons and by-difficulty summary
computed beforehand, not timed). One untimed warm-up call per function first (imports, font
caches). ``--keep DIR`` leaves the drawn PNGs in ``DIR/<run name>/`` to compare pixels.
"""

import argparse
import shutil
import statistics
import tempfile
import time
from pathlib import Path

from modarb.analysis.figures import draw_all
from modarb.analysis.published import compare_all, draw_published
from modarb.analysis.run import load_run
from modarb.analysis.summary import summarize, summarize_by_difficulty


def _show(label: str, median: float, times: list[float]) -> None:
    print(f"{label:<28} {median:6.2f} s CPU (runs {', '.join(f'{x:.2f}' for x in times)})")


def _median_cpu(fn, repeats: int) -> tuple[float, list[float]]:
    fn()  # warm-up
    times = []
    for _ in range(repeats):
        t0 = time.process_time()
        fn()
        times.append(time.process_time() - t0)
    return statistics.median(times), times


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--keep", type=Path, default=None)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        for k, src in enumerate(args.runs):
            name = f"{k}_{src.parent.name or src.name}"
            run_dir = Path(tmp) / name
            shutil.copytree(src, run_dir, ignore=shutil.ignore_patterns("figures", "chunks"))
            t, ts = _median_cpu(lambda d=run_dir: draw_all(d), args.repeats)
            _show(f"{name}: draw_all", t, ts)
            run = load_run(run_dir)
            if str(run.setting("rules", "standard")) == "original":
                comparisons = compare_all(summarize(run.trials))
                by_difficulty = summarize_by_difficulty(run.trials)
                out = run_dir / "figures"
                t, ts = _median_cpu(
                    lambda c=comparisons, b=by_difficulty, o=out: draw_published(c, b, o),
                    args.repeats,
                )
                _show(f"{name}: draw_published", t, ts)
            if args.keep is not None:
                shutil.copytree(run_dir / "figures", args.keep / name, dirs_exist_ok=True)
