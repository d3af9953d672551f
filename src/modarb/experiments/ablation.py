"""Which of the original experiment's rules explain the gap between the thesis's text and its
published results: each difference switched back to the text's reading alone.

The base is the thesis as it was run: the original rules (:data:`~modarb.domain.rules.RULE_SETS`
and :data:`~modarb.arbitration.rules.AGENT_RULES` ``"original"``) with the original Q tables,
on the chase probability the original loop ran. Each variant changes one thing back to the
text's reading (docs/reproduce.md lists them with their sources); "all of the text" changes
all of them. One more row, "unedited Q3", keeps every original rule and plays the predator's
table as it was before its hand edit (``Q3 (copy).txt``, :mod:`modarb.modules.original`), so
it measures what the edit changes. Every variant plays the same trial seeds as the base at each
setting (paired), so the change in success and cum_reward is measured map by map.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from modarb.arbitration.rules import AGENT_RULES
from modarb.domain.config import THESIS_AXIS_OFFSET, WorldConfig, check_int
from modarb.domain.rules import RULE_SETS
from modarb.engine import run_trials
from modarb.modules.artifact import ModuleSet

HEADLINE_SETTINGS = ((0.0, 0.0), (0.0, 0.5), (0.5, 0.5), (0.25, 0.25))
"""(p_obstacle, chase probability) of the thesis's headline numbers, (0, 0.5), (0, 1.0) and
(0.5, 1.0) on its axis, and the centre of its grid, (0.25, 0.75)."""


@dataclass(frozen=True)
class Variant:
    """One difference switched to the text's reading."""

    key: str
    text: str
    """What the variant plays instead of the original."""
    kwargs: dict[str, Any]
    """Arguments of :func:`~modarb.engine.run_trials` that differ from the base's."""
    shift_axis: bool = False
    """Whether the chase probability is the thesis's axis label (chase + 0.5)."""
    text_modules: bool = False
    """Whether the modules are modarb's, trained under the text's procedure."""
    only: tuple[str, ...] = ()
    """Arbitrators the variant applies to (empty: all)."""
    unedited_predator: bool = False
    """Whether the modules are the original tables with the predator's before its hand edit
    (``import_original(predator_table="copy")``)."""


_ORIG_WORLD = RULE_SETS["original"]
_ORIG_AGENT = AGENT_RULES["original"]

VARIANTS: tuple[Variant, ...] = (
    Variant("original", "the thesis as it was run (base)", {}),
    Variant("p_chase axis", "chase probability = the thesis's axis label", {}, shift_axis=True),
    Variant(
        "swap capture",
        "agent and predator swapping cells is a capture",
        {"rules": replace(_ORIG_WORLD, capture="swap")},
    ),
    Variant(
        "capture step unscored",
        "a capture pays R_predator alone (no prize, no success)",
        {"rules": replace(_ORIG_WORLD, score_capture_step=False)},
    ),
    Variant(
        "exclusive maps",
        "one draw per cell, start cells empty, maps without prizes redrawn",
        {"rules": replace(_ORIG_WORLD, map_draw="exclusive")},
    ),
    Variant(
        "1000 steps",
        "at most max_steps = 1000 steps",
        {"rules": replace(_ORIG_WORLD, extra_step=False)},
    ),
    Variant(
        "whole-map vision",
        "every object is an instance (the predator seen at any distance)",
        {"agent_rules": replace(_ORIG_AGENT, vision=(None, None, None))},
    ),
    Variant(
        "uniform ties",
        "ties drawn uniformly (greedy actions, selection's instances)",
        {"agent_rules": replace(_ORIG_AGENT, tie="uniform", selection_tie="uniform")},
    ),
    Variant(
        "greedy selection",
        "selection takes its winner's greedy action (no softmax over [10, 0, 0, 0])",
        {"tau": 0.0},
        only=("selection",),
    ),
    Variant(
        "modarb's modules",
        "tables trained by modarb under the text's procedure",
        {},
        text_modules=True,
    ),
    Variant(
        "all of the text",
        "every difference above at once: modarb's standard rules, agent and modules",
        {"rules": "standard", "agent_rules": "standard"},
        shift_axis=True,
        text_modules=True,
    ),
    Variant(
        "unedited Q3",
        "the predator's table before its hand edit (Q3 (copy).txt: its 12 values at the "
        "adjacent offsets -100, not 0), all else original",
        {},
        unedited_predator=True,
    ),
)


MAX_ABLATION_MAPS = 1_000_000
"""Most maps per ablation cell (each cell plays them once per variant: the default 1000
takes seconds); more are refused before any trial is played."""


def run_ablation(
    original: ModuleSet,
    text_modules: ModuleSet,
    arbitrators: tuple[str, ...] = ("combination", "selection"),
    settings: tuple[tuple[float, float], ...] = HEADLINE_SETTINGS,
    maps: int = 1000,
    seed: int = 0,
    progress: Callable[[str], None] | None = None,
    unedited: ModuleSet | None = None,
) -> list[dict[str, Any]]:
    """One row per (variant, arbitrator, setting): success rate and mean cum_reward, and
    their paired change from the base with a 95% interval (normal approximation of the mean
    of the per-map differences). ``maps`` is 1 .. :data:`MAX_ABLATION_MAPS`.

    ``unedited`` is the set the "unedited Q3" row plays; ``None`` imports the packaged tables
    with the predator's before its hand edit (``import_original(predator_table="copy")``)."""
    check_int(maps, "maps", 1, MAX_ABLATION_MAPS)
    if unedited is None:
        from modarb.modules.original import import_original

        unedited = import_original(predator_table="copy")
    seeds = np.arange(seed * 1_000_003, seed * 1_000_003 + maps, dtype=np.int64)
    rows: list[dict[str, Any]] = []
    for arb in arbitrators:
        for po, chase in settings:
            base = None
            for v in VARIANTS:
                if v.only and arb not in v.only:
                    continue
                kwargs = {"rules": "original", "agent_rules": "original", **v.kwargs}
                pc = chase + THESIS_AXIS_OFFSET if v.shift_axis else chase
                modules = (
                    text_modules
                    if v.text_modules
                    else unedited if v.unedited_predator else original
                )
                res = run_trials(modules, arb, seeds, po, pc, world=WorldConfig(), **kwargs)
                success = res.success.astype(np.float64)
                reward = res.cum_reward
                if base is None:
                    base = (success, reward)
                d_s = success - base[0]
                d_r = reward - base[1]
                half = 1.96 / np.sqrt(maps)
                rows.append(
                    {
                        "variant": v.key,
                        "change": v.text,
                        "arbitrator": arb,
                        "p_obstacle": po,
                        "chase": chase,
                        "p_chase_thesis": chase + THESIS_AXIS_OFFSET,
                        "maps": maps,
                        "success": float(success.mean()),
                        "cum_reward": float(reward.mean()),
                        "d_success": float(d_s.mean()),
                        "d_success_half": float(half * d_s.std(ddof=1)) if maps > 1 else 0.0,
                        "d_cum_reward": float(d_r.mean()),
                        "d_cum_reward_half": float(half * d_r.std(ddof=1)) if maps > 1 else 0.0,
                    }
                )
            if progress is not None:
                progress(f"ablation: {arb} at ({po:g}, {chase + THESIS_AXIS_OFFSET:g}) done")
    return rows
