"""CPU time per agent-step and per trial of the engine, one thread:
``NUMBA_NUM_THREADS=1 python benchmarks/bench_per_step.py [--arbitrators a,b]
[--maps 100] [--p-obstacle 0,0.25,0.5] [--max-steps N] [--repeats 5]``.

Without ``--p-obstacle``: the thesis workload (m = 9, the 11 x 11 grid of settings, ``maps``
maps per setting). With it: 20,000 trials at each p_obstacle, p_chase 0.75, which separates
the obstacles' share of a step. ``--max-steps 1`` leaves a trial's fixed cost (drawing and
listing its map, its seeds, its results) with one step. Modules are trained at the defaults.
Prints the median process CPU time of ``repeats`` runs after a warm-up, per agent-step and
per trial, with the steps per trial and the prizes in sight per step. Process CPU time is
steadier than wall time on a shared machine; compare commits in alternating processes.
"""

import argparse
import statistics
import time

import numpy as np

from modarb.domain.config import WorldConfig
from modarb.engine import run_trials
from modarb.engine.bench import thesis_workload
from modarb.modules import train_modules


def _measure(modules, arb, seeds, po, pc, world, repeats) -> str:
    run_trials(
        modules,
        arb,
        seeds[:50],
        po if np.ndim(po) == 0 else po[:50],
        pc if np.ndim(pc) == 0 else pc[:50],
        world=world,
    )
    times = []
    for _ in range(repeats):
        t0 = time.process_time()
        res = run_trials(modules, arb, seeds, po, pc, world=world)
        times.append(time.process_time() - t0)
    t = statistics.median(times)
    steps = res.total_steps
    return (
        f"{arb:<14} {1e9 * t / steps:7.1f} ns/step {1e6 * t / len(seeds):7.2f} us/trial "
        f"{steps / len(seeds):7.1f} steps/trial {res.prize_steps.sum() / steps:5.2f} prizes/step"
    )


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arbitrators", default="combination,selection,voting,top-q,negotiated-w")
    ap.add_argument("--maps", type=int, default=100)
    ap.add_argument("--p-obstacle", default="")
    ap.add_argument("--max-steps", type=int, default=None)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    modules = train_modules()
    world = WorldConfig() if args.max_steps is None else WorldConfig(max_steps=args.max_steps)
    arbs = args.arbitrators.split(",")
    if args.p_obstacle:
        seeds = np.arange(20_000)
        for po in (float(x) for x in args.p_obstacle.split(",")):
            for arb in arbs:
                print(
                    f"p_obstacle {po:<5}",
                    _measure(modules, arb, seeds, po, 0.75, world, args.repeats),
                )
    else:
        seeds, po, pc = thesis_workload(args.maps)
        for arb in arbs:
            print(_measure(modules, arb, seeds, po, pc, world, args.repeats))
