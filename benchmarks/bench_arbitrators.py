"""Engine speed of every registered arbitrator, the literature's included:
``python benchmarks/bench_arbitrators.py [--maps 100] [--repeats 3]``.

Same workload as ``modarb bench`` (m = 9, the thesis's 11 x 11 grid, ``maps`` maps per
setting), trained modules with W learned for ``w-learning`` (3000 episodes). Prints the
median wall time, agent-steps per second and the success rate of each arbitrator.
Compilation is excluded (a warm-up run first).
"""

import argparse
import statistics
import time

import numba

from modarb.arbitration import ARBITRATORS
from modarb.engine import run_trials
from modarb.engine.bench import thesis_workload
from modarb.engine.intask import learn_w
from modarb.modules import train_modules

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--maps", type=int, default=100)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    modules = learn_w(train_modules()).modules
    seeds, po, pc = thesis_workload(args.maps)
    print(f"{len(seeds)} trials per arbitrator, {numba.get_num_threads()} threads")
    for arb in ARBITRATORS:
        run_trials(modules, arb, seeds[:50], po[:50], pc[:50])
        times = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            res = run_trials(modules, arb, seeds, po, pc)
            times.append(time.perf_counter() - t0)
        t = statistics.median(times)
        print(
            f"  {arb:<14} {t:7.3f} s  {res.total_steps / t / 1e6:6.2f} M steps/s  "
            f"success {100 * res.success.mean():5.1f}%  cum_reward {res.cum_reward.mean():8.1f}"
        )
