"""Speed of the rollout engine on the thesis workload (a benchmark, not a test).

The thesis experiment: m = 9, p_prize = 0.2, the 11 x 11 grid of p_obstacle 0..0.5 and
p_chase 0.5..1.0, 300 maps per setting, each of the three arbitrators: 108,900 trials.
Timings exclude compilation (a warm-up run comes first) and use trained modules.
"""

from __future__ import annotations

import platform
import statistics
import time
from collections.abc import Callable
from typing import Any

import numba
import numpy as np

from modarb._version import __version__
from modarb.arbitration import LITERATURE_ARBITRATORS, THESIS_ARBITRATORS, get_arbitrator
from modarb.domain.config import THESIS_P_CHASE, THESIS_P_OBSTACLE, WorldConfig
from modarb.engine.rollout import plan, run_trials
from modarb.modules.artifact import ModuleSet

SCALING_SIZES = (9, 15, 25, 50)

# Programs run in a fresh interpreter by :func:`measure_compile`: each prints the seconds
# (wall, CPU) of the part after ``import modarb``.
_TRAINER = "from modarb.modules import train_modules\ntrain_modules(size=3, episodes=1)\n"
_PROBES = {
    "trainer": _TRAINER,
    "engine": (
        "import numpy as np\n"
        "from modarb import WorldConfig\n"
        "from modarb.engine import run_trials\n"
        "from modarb.modules.artifact import ModuleSet\n"
        "from modarb.modules.classes import THESIS_CLASSES\n"
        "from modarb.modules.config import TrainConfig\n"
        "q = {c.name: np.zeros((25, 4)) for c in THESIS_CLASSES}\n"
        "ms = ModuleSet(THESIS_CLASSES, q, TrainConfig(size=3))\n"
        "run_trials(ms, 'combination', np.zeros(1, np.int64), world=WorldConfig(size=3))\n"
    ),
}
_PROBES["together"] = _TRAINER + _PROBES["engine"]
"""Both in one interpreter, as ``modarb reproduce`` compiles them: the leaves they share (the
tie-breaking draws, the seed streams) compile once."""
_TIMED = (
    "import time, sys\nw0 = time.perf_counter(); c0 = time.process_time()\n"
    "import modarb\nw1 = time.perf_counter(); c1 = time.process_time()\n"
    "{body}"
    "print(time.perf_counter() - w1, time.process_time() - c1, w1 - w0)\n"
)


def _probe(body: str, cache: str) -> tuple[float, float, float]:
    """Run ``body`` after ``import modarb`` in a fresh interpreter with numba's cache in
    ``cache``; returns (wall, CPU, import wall) seconds."""
    import os
    import subprocess
    import sys

    env = dict(os.environ, NUMBA_CACHE_DIR=cache)
    out = subprocess.run(
        [sys.executable, "-c", _TIMED.format(body=body)],
        capture_output=True,
        text=True,
        env=env,
        check=True,
    )
    wall, cpu, imp = (float(x) for x in out.stdout.split()[-3:])
    return wall, cpu, imp


def measure_compile(log: Callable[[str], None] = print) -> dict[str, Any]:
    """Cold compile of each compiled part ``modarb reproduce`` needs, each in a fresh
    interpreter with an empty numba cache, and of all of them in one (``"together"``, as
    ``modarb reproduce`` compiles them; ``"total"`` is this one) (wall and CPU seconds;
    compiling is single-threaded, so CPU seconds are the steadier figure on a shared
    machine), and the warm start: a fresh interpreter with the cache present, from ``import
    modarb`` to the first trial played."""
    import tempfile

    out: dict[str, Any] = {"compile_seconds": {}, "compile_cpu_seconds": {}}
    with tempfile.TemporaryDirectory() as tmp:
        for name, body in _PROBES.items():
            wall, cpu, _ = _probe(body, f"{tmp}/{name}")
            out["compile_seconds"][name] = wall
            out["compile_cpu_seconds"][name] = cpu
            what = "trainer and engine in one interpreter" if name == "together" else name
            log(f"  cold compile of the {what}: {wall:.2f} s ({cpu:.2f} s CPU)")
        # Warm: the engine's cache is on disk; time the import too.
        wall, cpu, imp = _probe(_PROBES["engine"], f"{tmp}/engine")
        out["warm_start_seconds"] = wall + imp
        out["import_seconds"] = imp
        log(f"  warm start (import modarb + first trial, cache present): {wall + imp:.2f} s")
    out["compile_seconds"]["total"] = out["compile_seconds"]["together"]
    out["compile_cpu_seconds"]["total"] = out["compile_cpu_seconds"]["together"]
    return out


def thesis_workload(maps: int = 300, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Seeds, p_obstacle and p_chase of the 11 x 11 x ``maps`` thesis trials."""
    po, pc, _ = np.meshgrid(
        np.asarray(THESIS_P_OBSTACLE), np.asarray(THESIS_P_CHASE), np.arange(maps), indexing="ij"
    )
    n = po.size
    seeds = np.arange(seed * n, seed * n + n, dtype=np.int64)
    return seeds, po.ravel().copy(), pc.ravel().copy()


def run_benchmark(
    modules: ModuleSet,
    repeats: int = 3,
    maps: int = 300,
    log: Callable[[str], None] = print,
    compile_time: bool = True,
) -> dict[str, Any]:
    """Measure and return the figures of ``modarb bench --json`` (medians of ``repeats``)."""
    compiled = measure_compile(log) if compile_time else {}
    seeds, po, pc = thesis_workload(maps)
    threads = numba.get_num_threads()
    log(
        f"modarb {__version__} engine benchmark: {len(seeds)} trials per arbitrator, "
        f"{threads} threads, median of {repeats}"
    )
    steps_per_second: dict[str, float] = {}
    seconds: dict[str, float] = {}
    for arb in THESIS_ARBITRATORS:
        run_trials(modules, arb, seeds[:50], po[:50], pc[:50])  # load and warm up
        times, steps = [], 0
        for _ in range(repeats):
            t0 = time.perf_counter()
            res = run_trials(modules, arb, seeds, po, pc)
            times.append(time.perf_counter() - t0)
            steps = res.total_steps
        seconds[arb] = statistics.median(times)
        steps_per_second[arb] = steps / seconds[arb]
        log(
            f"  {arb:<12} {seconds[arb]:7.3f} s  {steps / 1e6:7.2f} M agent-steps  "
            f"{steps_per_second[arb] / 1e6:7.2f} M steps/s  "
            f"({steps_per_second[arb] / threads / 1e6:.2f} M per thread)  "
            f"{len(seeds) / seconds[arb]:9,.0f} trials/s"
        )
    full = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for arb in THESIS_ARBITRATORS:
            run_trials(modules, arb, seeds, po, pc)
        full.append(time.perf_counter() - t0)
    full_s = statistics.median(full)
    label = "full thesis experiment" if maps == 300 else f"experiment at {maps} maps per setting"
    log(f"  {label} (3 x 121 x {maps} = {3 * len(seeds)} trials): {full_s:.3f} s")

    per_object: dict[str, dict[str, float]] = {}
    log(
        "  cost per step against the number of objects (combination, p_obstacle 0.2, "
        "p_chase 0.75, max_steps 1000):"
    )
    for m in SCALING_SIZES:
        world = WorldConfig(size=m, p_obstacle=0.2, p_chase=0.75)
        plan(modules, "combination", world)  # validates the size policy
        n = max(200, int(200_000 / (m * m)))
        s = np.arange(n, dtype=np.int64)
        run_trials(modules, "combination", s[:5], world=world)
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            res = run_trials(modules, "combination", s, world=world)
            times.append(time.perf_counter() - t0)
        t = statistics.median(times) * threads  # thread-seconds
        steps = res.total_steps
        objects = res.instance_steps / steps
        per_object[str(m)] = {
            "ns_per_step": 1e9 * t / steps,
            "objects_per_step": objects,
            "ns_per_object": 1e9 * t / res.instance_steps,
        }
        log(
            f"    m = {m:>2}: {objects:7.1f} objects/step  {1e9 * t / steps:9.1f} ns/step  "
            f"{1e9 * t / res.instance_steps:6.2f} ns/object"
        )
    literature = {}
    for arb in LITERATURE_ARBITRATORS:
        if not get_arbitrator(arb).ready(modules):
            continue
        run_trials(modules, arb, seeds[:50], po[:50], pc[:50])
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            res = run_trials(modules, arb, seeds, po, pc)
            times.append(time.perf_counter() - t0)
        seconds[arb] = statistics.median(times)
        literature[arb] = res.total_steps / seconds[arb]
        log(
            f"  {arb:<14} {literature[arb] / 1e6:7.2f} M steps/s  "
            f"{len(seeds) / seconds[arb]:9,.0f} trials/s  "
            f"({res.total_steps / len(seeds):.1f} steps per trial)"
        )
    steps_per_second.update(literature)
    return {
        **compiled,
        "steps_per_second": steps_per_second,
        "steps_per_second_per_thread": {k: v / threads for k, v in steps_per_second.items()},
        "seconds": seconds,
        "trials_per_second": {k: len(seeds) / v for k, v in seconds.items()},
        "full_experiment_seconds": full_s,
        "full_experiment_trials": 3 * len(seeds),
        "threads": threads,
        "per_object_ns": per_object,
        "repeats": repeats,
        "modarb_version": __version__,
        "numba_version": numba.__version__,
        "machine": platform.machine(),
        "python": platform.python_version(),
    }
