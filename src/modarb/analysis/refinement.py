"""What on-policy refinement changes, arbitrator by arbitrator: the paired comparison of
the trials before and after (:func:`refine_row`), its table and report section.

:func:`modarb.studies.refinement.study` refines and plays the trials (``modarb
refine-study``). Each trial is a pair, so the change is measured pair by pair: success by
McNemar's exact test, cumulative reward by a paired t interval and test on the mean change.
"""

from __future__ import annotations

import json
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


def refine_row(
    arbitrator: str,
    before_success: np.ndarray,
    after_success: np.ndarray,
    before_reward: np.ndarray,
    after_reward: np.ndarray,
    refine_seconds: float,
    refine_env_steps: int,
) -> RefineRow:
    """The paired comparison of one arbitrator's trials before and after refinement (the same
    trials, element by element): McNemar's exact test on success, a paired t interval and
    test on cum_reward."""
    s_test = mcnemar_exact(after_success, before_success)
    r_test = paired_t_test(after_reward, before_reward)
    diff, lo, hi = mean_interval(after_reward - before_reward)
    n = len(before_success)
    return RefineRow(
        arbitrator=arbitrator,
        trials=n,
        success_before=float(before_success.mean()),
        success_after=float(after_success.mean()),
        success_ci_before=wilson_interval(int(before_success.sum()), n),
        success_ci_after=wilson_interval(int(after_success.sum()), n),
        success_p=s_test.p_value,
        reward_before=float(before_reward.mean()),
        reward_after=float(after_reward.mean()),
        reward_diff=diff,
        reward_diff_ci=(lo, hi),
        reward_p=r_test.p_value,
        refine_seconds=refine_seconds,
        refine_env_steps=refine_env_steps,
    )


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
    # The step cap is the recorded world's (a study written before the world was recorded
    # has the cap at the top level).
    cap = meta["world"]["max_steps"] if meta.get("world") else meta["max_steps"]
    lines = [
        "## On-policy refinement",
        "",
        f"Each arbitrator's modules were refined inside the task by local SARSA on the "
        f"arbitrator's own actions ({meta['episodes']} episodes, alpha {meta['alpha']:g}, "
        f"step cap {cap}, random maps over the thesis's grid; `modarb refine`), "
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


__all__ = ["RefineRow", "markdown", "refine_row", "to_table", "write"]
