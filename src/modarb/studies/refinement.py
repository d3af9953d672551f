"""The on-policy refinement study (``modarb refine-study``): for every arbitrator, the modules
are refined inside the task under that arbitrator (:func:`modarb.engine.intask.refine`, one
budget for all), and the original and the refined modules play the same maps with the same
seeds (a sweep's paired trial seeds); :mod:`modarb.analysis.refinement` compares them pair
by pair and writes the table and report.

``w-learning`` is left out: refinement changes the Q tables its W was learned on.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from modarb.analysis.refinement import RefineRow, refine_row, write
from modarb.arbitration import ARBITRATORS
from modarb.domain.config import WorldConfig, check_int, check_probability
from modarb.engine import run_trials
from modarb.engine.intask import InTaskConfig, check_refinable, refine
from modarb.experiments.config import MAX_TRIALS
from modarb.experiments.seeds import trial_seeds
from modarb.modules.artifact import ModuleSet

DEFAULT_P_OBSTACLE = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5)
DEFAULT_P_CHASE = (0.5, 0.6, 0.7, 0.8, 0.9, 1.0)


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
        res = refine(modules, a, config)
        before = run_trials(modules, a, seeds, po, pc, world=world)
        after = run_trials(res.modules, a, seeds, po, pc, world=world)
        rows.append(
            refine_row(
                a,
                before.success,
                after.success,
                before.cum_reward,
                after.cum_reward,
                res.seconds,
                res.env_steps,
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
        "world": config.world_for(modules).to_dict(),  # the world the refinement played
        "maps": maps,
        "settings": len(tuple(p_obstacle)) * len(tuple(p_chase)),
        "eval_p_obstacle": list(p_obstacle),
        "eval_p_chase": list(p_chase),
        "eval_seed": seed,
        "modules_checksum": modules.checksum,
        "seconds": time.perf_counter() - t0,
    }
    return rows, write(rows, meta, out)


__all__ = ["DEFAULT_P_CHASE", "DEFAULT_P_OBSTACLE", "run_study", "study"]
