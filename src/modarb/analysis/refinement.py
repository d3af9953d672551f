"""What on-policy refinement changes, arbitrator by arbitrator (``modarb refine-study``).

For every arbitrator, the modules are refined inside the task under that arbitrator
(:func:`modarb.engine.intask.refine`, one budget for all), and the original and the refined
modules play the same maps with the same seeds (a sweep's paired trial seeds). Each trial
is a pair, so the change is measured pair by pair: success by McNemar's exact test, cumulative
reward by a paired t interval and test on the mean change.

``w-learning`` is left out: refinement changes the Q tables its W was learned on.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from modarb._atomic import atomic_write
from modarb.analysis.stats import (
    mcnemar_exact,
    mean_interval,
    paired_t_test,
    wilson_interval,
)
from modarb.arbitration import ARBITRATORS
from modarb.domain.config import WorldConfig, check_int, check_probability
from modarb.engine import run_trials
from modarb.engine.intask import InTaskConfig, check_refinable, refine
from modarb.experiments.config import MAX_TRIALS
from modarb.experiments.seeds import trial_seeds
from modarb.modules.artifact import ModuleSet

DEFAULT_P_OBSTACLE = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5)
DEFAULT_P_CHASE = (0.5, 0.6, 0.7, 0.8, 0.9, 1.0)


@dataclass(frozen=True)
class RefineRow:
    """One arbitrator before and after refinement, on the same trials."""

    arbitrator: str
    trials: int
    success_before: float
    success_after: float
    success_ci_before: tuple[float, float]
    success_ci_after: tuple[float, float]
    success_p: float
    reward_before: float
    reward_after: float
    reward_diff: float
    reward_diff_ci: tuple[float, float]
    reward_p: float
    refine_seconds: float
    refine_env_steps: int


def _check_grid(values, name: str) -> tuple[float, ...]:
    vals = tuple(check_probability(v, name) for v in values)
    if not vals:
        raise ValueError(f"{name} must hold at least one value")
    return vals


def study(
    modules: ModuleSet,
    arbitrators: tuple[str, ...] | None = None,
    config: InTaskConfig | None = None,
    p_obstacle=DEFAULT_P_OBSTACLE,
    p_chase=DEFAULT_P_CHASE,
    maps: int = 100,
    seed: int = 0,
    progress: Callable[[str], None] | None = None,
) -> list[RefineRow]:
    """Refine under each arbitrator and compare on ``maps`` maps per setting of the grids.

    All options are checked before anything is compiled or run.
    """
    if not isinstance(modules, ModuleSet):
        raise ValueError(f"modules must be a ModuleSet, got {type(modules).__name__}")
    if arbitrators is None:
        arbitrators = tuple(n for n, a in ARBITRATORS.items() if a.builtin and n != "w-learning")
    if not arbitrators:
        raise ValueError("arbitrators must name at least one arbitrator")
    for a in arbitrators:
        try:
            check_refinable(modules, a)
        except ValueError as exc:
            raise ValueError(f"arbitrators: {exc}") from None
    config = config or InTaskConfig()
    po_grid = _check_grid(p_obstacle, "p_obstacle")
    pc_grid = _check_grid(p_chase, "p_chase")
    maps = check_int(maps, "maps", 1, MAX_TRIALS // (len(po_grid) * len(pc_grid)))
    world = WorldConfig(size=modules.size, p_obstacle=max(po_grid))
    seeds3 = trial_seeds(seed, len(po_grid), len(pc_grid), maps)
    seeds = seeds3.ravel()
    po = np.repeat(np.asarray(po_grid), len(pc_grid) * maps)
    pc = np.tile(np.repeat(np.asarray(pc_grid), maps), len(po_grid))
    rows = []
    for a in arbitrators:
        if progress:
            progress(f"{a}: refining ({config.episodes} episodes; compiles once per arbitrator)")
        res = refine(modules, a, config, WorldConfig(size=modules.size))
        before = run_trials(modules, a, seeds, po, pc, world=world)
        after = run_trials(res.modules, a, seeds, po, pc, world=world)
        s_test = mcnemar_exact(after.success, before.success)
        r_test = paired_t_test(after.cum_reward, before.cum_reward)
        diff, lo, hi = mean_interval(after.cum_reward - before.cum_reward)
        n = len(seeds)
        rows.append(
            RefineRow(
                arbitrator=a,
                trials=n,
                success_before=float(before.success.mean()),
                success_after=float(after.success.mean()),
                success_ci_before=wilson_interval(int(before.success.sum()), n),
                success_ci_after=wilson_interval(int(after.success.sum()), n),
                success_p=s_test.p_value,
                reward_before=float(before.cum_reward.mean()),
                reward_after=float(after.cum_reward.mean()),
                reward_diff=diff,
                reward_diff_ci=(lo, hi),
                reward_p=r_test.p_value,
                refine_seconds=res.seconds,
                refine_env_steps=res.env_steps,
            )
        )
        if progress:
            r = rows[-1]
            progress(
                f"{a}: success {100 * r.success_before:.1f}% -> {100 * r.success_after:.1f}% "
                f"(p {r.success_p:.2g}), cum_reward {r.reward_before:.1f} -> "
                f"{r.reward_after:.1f} (p {r.reward_p:.2g})"
            )
    return rows


def to_table(rows: list[RefineRow]) -> pa.Table:
    cols: dict[str, list] = {}
    for r in rows:
        for k, v in r.__dict__.items():
            if isinstance(v, tuple):
                cols.setdefault(f"{k}_lo", []).append(v[0])
                cols.setdefault(f"{k}_hi", []).append(v[1])
            else:
                cols.setdefault(k, []).append(v)
    return pa.table(cols)


def markdown(rows: list[RefineRow], meta: dict) -> str:
    """The report section: one row per arbitrator, before and after, with paired tests."""
    lines = [
        "## On-policy refinement",
        "",
        f"Each arbitrator's modules were refined inside the task by local SARSA on the "
        f"arbitrator's own actions ({meta['episodes']} episodes, alpha {meta['alpha']:g}, "
        f"step cap {meta['max_steps']}, random maps over the thesis's grid; `modarb refine`), "
        f"then the original and the refined modules played the same "
        f"{rows[0].trials if rows else 0} trials ({meta['maps']} maps in each of "
        f"{meta['settings']} settings, paired seeds). p-values: McNemar exact (success), "
        f"paired t (cum_reward, the same mean difference as the interval); intervals 95 %.",
        "",
        "| arbitrator | success before | success after | p | cum_reward before | "
        "cum_reward after | change [95% CI] | p | refine time | env steps |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r.arbitrator} | {100 * r.success_before:.1f}% "
            f"[{100 * r.success_ci_before[0]:.1f}, {100 * r.success_ci_before[1]:.1f}] | "
            f"{100 * r.success_after:.1f}% "
            f"[{100 * r.success_ci_after[0]:.1f}, {100 * r.success_ci_after[1]:.1f}] | "
            f"{r.success_p:.2g} | {r.reward_before:.1f} | {r.reward_after:.1f} | "
            f"{r.reward_diff:+.1f} [{r.reward_diff_ci[0]:+.1f}, {r.reward_diff_ci[1]:+.1f}] | "
            f"{r.reward_p:.2g} | {r.refine_seconds:.1f} s | {r.refine_env_steps:,} |"
        )
    lines.append("")
    return "\n".join(lines)


def write(rows: list[RefineRow], meta: dict, out: str | Path) -> Path:
    """Write ``refine.parquet``, ``refine.json`` (options) and ``report.md`` into ``out``."""
    out = Path(out)
    table = to_table(rows)
    atomic_write(out / "refine.parquet", lambda fh: pq.write_table(table, fh))
    atomic_write(out / "refine.json", lambda fh: fh.write(json.dumps(meta, indent=2).encode()))
    text = "# modarb: on-policy refinement\n\n" + markdown(rows, meta)
    return atomic_write(out / "report.md", lambda fh: fh.write(text.encode()))


def run_study(
    modules: ModuleSet,
    out: str | Path,
    arbitrators: tuple[str, ...] | None = None,
    config: InTaskConfig | None = None,
    p_obstacle=DEFAULT_P_OBSTACLE,
    p_chase=DEFAULT_P_CHASE,
    maps: int = 100,
    seed: int = 0,
    progress: Callable[[str], None] | None = None,
) -> tuple[list[RefineRow], Path]:
    """:func:`study`, then :func:`write` its results into ``out``."""
    config = config or InTaskConfig()
    t0 = time.perf_counter()
    rows = study(modules, arbitrators, config, p_obstacle, p_chase, maps, seed, progress)
    meta = {
        **config.to_dict(),
        "maps": maps,
        "settings": len(tuple(p_obstacle)) * len(tuple(p_chase)),
        "eval_p_obstacle": list(p_obstacle),
        "eval_p_chase": list(p_chase),
        "eval_seed": seed,
        "modules_checksum": modules.checksum,
        "seconds": time.perf_counter() - t0,
    }
    return rows, write(rows, meta, out)
