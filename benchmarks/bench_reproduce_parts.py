"""CPU time of the parts of a ``modarb reproduce`` run, each alone, from a finished folder:
``python benchmarks/bench_reproduce_parts.py DIR [--repeats 3] [--parts sweeps,analyses,rest]``.

``DIR`` is a folder ``modarb reproduce`` wrote (default ``runs/reproduce``); nothing in it is
changed. With numba's cache warm (run reproduce once first), prints the median process CPU
time and wall time of:

- ``sweeps``: each of its sweeps played again into a temporary folder (``run_sweep`` with the
  folder's config and modules: the engine on every core, the chunks stored);
- ``analyses``: the original run's and the standard run's summary, figures and report (the
  standard one with its seed runs), in one process, as the analyses' worker makes them, on
  copies of the run folders;
- ``rest``: the main process's own tests and tables once the sweeps are done: the claims of
  both runs, the published counts of the original and trained runs, the voting table.

The parts are what docs/performance-log.md adds up (round 5); on two cores a cold run's wall
time is about half their sum plus the compile. One untimed warm-up call per part first.
"""

import argparse
import shutil
import statistics
import tempfile
import time
from pathlib import Path


def _measure(fn, repeats: int) -> tuple[float, float, list[float]]:
    fn()  # warm-up
    cpu, wall = [], []
    for _ in range(repeats):
        c, w = time.process_time(), time.perf_counter()
        fn()
        cpu.append(time.process_time() - c)
        wall.append(time.perf_counter() - w)
    return statistics.median(cpu), statistics.median(wall), cpu


def _show(label: str, cpu: float, wall: float, runs: list[float]) -> None:
    print(
        f"{label:<44} {cpu:6.2f} s CPU {wall:6.2f} s wall "
        f"(CPU of the runs {', '.join(f'{x:.2f}' for x in runs)})",
        flush=True,
    )


def _fresh() -> None:
    """Forget the runs read and what was derived from them, as another process starts."""
    from modarb.analysis import _memo, run

    run._LOADED.clear()
    _memo._DERIVED.clear()


def _runs(out: Path) -> list[tuple[str, Path, Path]]:
    """(label, run folder, modules file) of every sweep reproduce stored in ``out``."""
    found = []
    for modules in sorted(out.rglob("modules.npz")):
        run = modules.parent / "run"
        if (run / "config.toml").is_file():
            found.append((str(run.relative_to(out)), run, modules))
    return found


def sweeps(out: Path, repeats: int) -> None:
    from modarb.experiments import SweepConfig, run_sweep
    from modarb.modules import load_modules

    for label, run, path in _runs(out):
        config, modules = SweepConfig.from_toml(run / "config.toml"), load_modules(path)
        with tempfile.TemporaryDirectory() as tmp:
            target = Path(tmp) / "run"

            def play(config=config, modules=modules, target=target) -> None:
                shutil.rmtree(target, ignore_errors=True)
                run_sweep(config, modules, target)

            _show(f"sweep {label} ({config.n_trials} trials)", *_measure(play, repeats))


def analyses(out: Path, repeats: int) -> None:
    from modarb.studies.reproduce import ANALYSIS_STAMP, _analyse

    std = out / "standard"
    seeds = sorted(p.parent.parent.name for p in std.glob("seed-*/run/trials.parquet"))
    with tempfile.TemporaryDirectory() as tmp:
        copy = Path(tmp)

        def analyse() -> None:
            _fresh()
            shutil.rmtree(copy / "o", ignore_errors=True)
            shutil.rmtree(copy / "s", ignore_errors=True)
            shutil.copytree(out / "original" / "run", copy / "o")
            shutil.copytree(std, copy / "s")
            for stamp in copy.rglob(ANALYSIS_STAMP):
                stamp.unlink()  # analyse afresh
            quiet = lambda _m: None  # noqa: E731
            _analyse(copy / "o", {"modules": "the original Q tables (imported)"}, quiet, "o")
            seed_runs = [copy / "s" / k / "run" for k in seeds]
            _analyse(copy / "s" / "run", {"modules": "x"}, quiet, "s", (), seed_runs)

        _show("analyses: original + standard", *_measure(analyse, repeats))


def rest(out: Path, repeats: int) -> None:
    from modarb.modules import load_modules
    from modarb.studies.reproduce import _claims, _published_counts, _voting

    trained = sorted(out.glob("trained/seed-*/run"))
    original = load_modules(out / "original" / "modules.npz")

    def claims() -> None:
        _fresh()
        _claims(out / "original" / "run")
        _claims(out / "standard" / "run")

    def published() -> None:
        _fresh()
        for r in [out / "original" / "run", *trained]:
            _published_counts(r, r.parent.name)

    def voting() -> None:
        _fresh()
        _voting(out / "original" / "run", original, lambda _m: None)

    _show("claims of both runs", *_measure(claims, repeats))
    _show(f"published counts ({1 + len(trained)} runs)", *_measure(published, repeats))
    _show("voting table (replays softmax voting)", *_measure(voting, repeats))


PARTS = {"sweeps": sweeps, "analyses": analyses, "rest": rest}

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="?", default="runs/reproduce", type=Path)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--parts", default=",".join(PARTS))
    args = ap.parse_args()
    if not (args.out / "original" / "run" / "trials.parquet").is_file():
        raise SystemExit(f"{args.out} holds no finished reproduce run (run modarb reproduce)")
    chosen = [p.strip() for p in args.parts.split(",") if p.strip()]
    bad = [p for p in chosen if p not in PARTS]
    if bad or args.repeats < 1:
        raise SystemExit(f"--parts takes {', '.join(PARTS)}; --repeats at least 1")
    for part in chosen:
        PARTS[part](args.out, args.repeats)
