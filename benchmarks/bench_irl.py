"""Speed of ``modarb irl``'s fit: ``python benchmarks/bench_irl.py [DECISIONS]``.

Records about ``DECISIONS`` (default 100,000) decisions of Module Combination with class
weights prize=1, obstacle=2, predator=0.5 at tau 1 (size 9, p_obstacle 0.2, p_chase 0.5, the
modules trained with the defaults) at engine speed, then times, each the median of 3 runs:
building the instances and features from the file, the maximum-likelihood fit of the weights
(4 starts, no intervals), and the fit of weights and discounts (``--fit-gamma``: 4 starts,
exact Q of each class's MDP per candidate discount, cache cleared before each run). Then, once
each, the intervals and cross-validation of a default ``modarb irl`` run (profile, 100
bootstrap resamples, 5 folds) and ``--compare``.
"""

import statistics
import sys
import time

import numpy as np


def timed(f, runs=3):
    out = []
    for _ in range(runs):
        t = time.perf_counter()
        value = f()
        out.append(time.perf_counter() - t)
    return statistics.median(out), value


def main() -> None:
    import modarb
    from modarb.demos.format import from_table
    from modarb.engine.demos import record_demos_table
    from modarb.irl.compare import compare
    from modarb.irl.fit import FitConfig
    from modarb.irl.module_mdp import GammaTables
    from modarb.irl.run import fit_demos, setup

    target = int(sys.argv[1]) if len(sys.argv) > 1 else 100_000
    ms = modarb.train_modules()
    cw = {"prize": 1.0, "obstacle": 2.0, "predator": 0.5}
    episodes = max(1, target // 400)
    while True:
        table = record_demos_table(ms, "combination", np.arange(episodes), p_obstacle=0.2,
                                   p_chase=0.5, tau=1.0, class_weights=cw)  # fmt: skip
        if table.num_rows >= target:
            break
        episodes = int(episodes * 1.2 * target / table.num_rows) + 1
    demos = from_table(table)
    print(f"{len(demos):,} decisions in {demos.n_episodes:,} episodes")
    t_setup, s = timed(lambda: setup(demos, ms))
    print(f"instances and checks: {t_setup:.2f} s ({len(s.inst.row):,} instances)")
    bare = FitConfig(starts=4, bootstrap=0, folds=0, profile=False)
    t_w, (r, _) = timed(lambda: fit_demos(s, "q", False, bare))
    est = ", ".join(f"{p.name}={p.estimate:.3f}" for p in r.parameters)
    print(f"fit weights (4 starts): {t_w:.2f} s, converged {r.optimum.converged}: {est}")

    def gamma_fit():
        return fit_demos(s, "q", True, bare, tables=GammaTables(ms))

    t_g, (r, _) = timed(gamma_fit)
    est = ", ".join(f"{p.name}={p.estimate:.3f}" for p in r.parameters)
    print(
        f"fit weights and discounts (4 starts): {t_g:.2f} s, converged {r.optimum.converged}: {est}"
    )
    t_full, _ = timed(lambda: fit_demos(s, "q", False, FitConfig()), runs=1)
    print(f"default modarb irl fit (profile, 100 bootstrap, 5 folds): {t_full:.2f} s")
    t_cmp, _ = timed(lambda: compare(s), runs=1)
    print(f"--compare (3 families, 2 references, 5 folds): {t_cmp:.2f} s")


if __name__ == "__main__":
    main()
