"""Engine speed on the thesis workload: run ``python benchmarks/bench_engine.py [--json]``.

Prints agent-steps per second for each arbitrator, the wall time of the full thesis
experiment (108,900 trials) and the cost per step against the number of objects. The same
figures come from ``modarb bench``.
"""

import json
import sys

from modarb.engine.bench import run_benchmark
from modarb.modules import train_modules

if __name__ == "__main__":
    as_json = "--json" in sys.argv
    result = run_benchmark(
        train_modules(), repeats=5, log=(lambda m: print(m, file=sys.stderr)) if as_json else print
    )
    if as_json:
        print(json.dumps(result, indent=2))
