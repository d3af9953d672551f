"""The optimality-gap study: arbitrators against the exact optimum on many small random maps
(``modarb optimal-gap``).

For each map (drawn by :func:`modarb.domain.layout.world_map` from a seed, as the engine draws
one), :mod:`modarb.exact.mdp` builds the full MDP and solves it exactly, and every
arbitrator plays ``rollouts`` trials of that very map in the compiled engine
(:func:`modarb.engine.run_trials` with ``layout=``). A few maps are also learned from
scratch by flat tabular Q-learning (:mod:`modarb.exact.flat`), whose greedy policy is
evaluated exactly along the way. docs/optimal.md states every choice and its reason.

:func:`run_optimal_gap` computes and stores (``maps``, ``arbitrators``, ``flat`` tables as
Parquet and CSV, ``gap.csv``, ``manifest.json``); :mod:`modarb.analysis.optimal_gap` reads
the stored tables only (figure, report section, report).

Seeds (``numpy.random.SeedSequence(entropy=seed, spawn_key=...)``, top 63 bits of the state,
:func:`modarb.domain.rng.spawn_seeds`): candidate map ``j`` has ``(0, j)``; its
rollouts ``(1, j)`` (``rollouts`` states); its flat learner ``(2, j)``. A map keeps its seeds
whatever ``--maps`` or the prize range.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq

from modarb._atomic import atomic_write
from modarb._version import __version__
from modarb.analysis.optimal_gap import gap_table
from modarb.domain.config import STANDARD_RULES, WorldConfig, check_int, check_probability
from modarb.domain.layout import Map, world_map
from modarb.domain.rng import check_seed, spawn_seeds
from modarb.exact import mdp
from modarb.exact.flat import QLearningConfig, fraction_closed, q_learning
from modarb.experiments.config import MAX_TRIALS, split_world, world_table
from modarb.modules.artifact import ModuleSet
from modarb.modules.cost import module_training_cost

Progress = Callable[[str], None]

MAX_CANDIDATES_PER_MAP = 100
"""Candidate maps drawn per kept map before giving up (the prize range is too narrow)."""


GAP_WORLD = WorldConfig(size=5, max_steps=100)
"""The study's default world: 5 x 5, p_prize 0.2, p_obstacle 0.2, p_chase 1, 100 steps, the
thesis's rewards, the standard rules."""
GAP_WORLD_FIELDS = (
    "size",
    "p_prize",
    "p_obstacle",
    "p_chase",
    "max_steps",
    "r_prize",
    "r_obstacle",
    "r_predator",
)
"""The world fields the study's ``world`` table holds (its rules are the standard ones)."""


@dataclass(frozen=True)
class OptimalGapConfig:
    """Settings of the optimality-gap study (``modarb optimal-gap``)."""

    world: WorldConfig = GAP_WORLD
    """The world of every map and trial: size m (the exact model has (m^2)^2 x 2^n_prizes
    states), p_prize and p_obstacle of the random maps, p_chase (the modules' training
    value), max_steps (the steps of a trial, and the horizon T of the exact problem) and the
    rewards. Default: :data:`GAP_WORLD`."""
    maps: int = 200
    """Random maps kept (those with min_prizes..max_prizes prizes)."""
    rollouts: int = 100
    """Engine trials per arbitrator and map (paired: every arbitrator gets the same seeds)."""
    gamma: float = 1.0
    """Discount of the exact objective; 1.0 = expected cum_reward over T steps."""
    min_prizes: int = 1
    """Fewest prizes of a kept map."""
    max_prizes: int = 8
    """Most prizes of a kept map (maps with more are skipped: 2**n states)."""
    seed: int = 0
    """Root seed of the maps, rollouts and flat learners."""
    arbitrators: tuple[str, ...] = ()
    """Arbitrators to compare; empty = every registered one."""
    flat_maps: int = 10
    """Maps (the first kept ones) also learned by flat tabular Q-learning; 0 = none."""
    flat_steps: int = 200_000
    """Environment steps of flat Q-learning per map."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "world", _gap_world(self.world))
        for name, low in (("maps", 1), ("rollouts", 1)):
            object.__setattr__(self, name, check_int(getattr(self, name), name, low))
        if self.maps * self.rollouts > MAX_TRIALS:
            raise ValueError(
                f"maps x rollouts = {self.maps * self.rollouts:,} trials per arbitrator, more "
                f"than {MAX_TRIALS:,}; use fewer maps or rollouts"
            )
        for name in ("min_prizes", "max_prizes"):
            object.__setattr__(self, name, check_int(getattr(self, name), name, 1))
        for name in ("flat_maps",):
            object.__setattr__(self, name, check_int(getattr(self, name), name, 0))
        object.__setattr__(self, "flat_steps", check_int(self.flat_steps, "flat_steps", 1))
        object.__setattr__(self, "gamma", check_probability(self.gamma, "gamma"))
        check_seed(self.seed)
        self.world.require_random_maps()
        if self.min_prizes > self.max_prizes:
            raise ValueError(
                f"min_prizes must be at most max_prizes, got {self.min_prizes} > {self.max_prizes}"
            )
        size = self.world.size
        if mdp.n_model_states(size, self.max_prizes) > mdp.MAX_STATES:
            raise ValueError(
                f"max_prizes {self.max_prizes} at size {size} gives "
                f"{mdp.n_model_states(size, self.max_prizes):,} states, more than the "
                f"exact solver's {mdp.MAX_STATES:,}; lower max_prizes or size"
            )
        if self.flat_maps > self.maps:
            raise ValueError(f"flat_maps must be at most maps ({self.maps}), got {self.flat_maps}")
        from modarb.arbitration import get_arbitrator

        names = tuple(self.arbitrators)
        if isinstance(self.arbitrators, str):
            names = tuple(a.strip() for a in self.arbitrators.split(",") if a.strip())
        for name in names:
            try:
                get_arbitrator(name)
            except ValueError as exc:
                raise ValueError(f"arbitrators must be registered names: {exc}") from None
        if len(set(names)) != len(names):
            raise ValueError(f"arbitrators must not repeat a name, got {list(names)}")
        object.__setattr__(self, "arbitrators", names)

    def names(self) -> tuple[str, ...]:
        """The arbitrators compared: the given ones, or every registered one."""
        from modarb.arbitration import ARBITRATORS

        return self.arbitrators or tuple(ARBITRATORS)

    def to_dict(self) -> dict[str, Any]:
        """Every field as plain JSON values, the world a table of :data:`GAP_WORLD_FIELDS`."""
        d = asdict(self)
        d["world"] = world_table(self.world, GAP_WORLD_FIELDS)
        d["arbitrators"] = list(self.arbitrators)
        return d

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> OptimalGapConfig:
        """A config from a mapping of field names, the world's in a ``world`` table or (the
        earlier, flat form of stored manifests) at the top level, as :meth:`to_dict` and
        earlier versions wrote them; unknown names are a ``ValueError`` naming them."""
        if not isinstance(data, Mapping):
            raise ValueError("expected a table of optimal-gap fields")
        others, world = split_world(data, GAP_WORLD_FIELDS)
        allowed = [f.name for f in fields(cls)]
        unknown = sorted(set(others) - set(allowed))
        if unknown:
            raise ValueError(
                f"unknown field(s) {', '.join(unknown)}; allowed: {', '.join(allowed)}"
            )
        if "arbitrators" in others:
            others["arbitrators"] = tuple(others["arbitrators"])
        return cls(**others, world=replace(GAP_WORLD, **world))


def _gap_world(world: object) -> WorldConfig:
    """``world`` (a WorldConfig, or a table of :data:`GAP_WORLD_FIELDS` on top of
    :data:`GAP_WORLD`), refused unless it plays the standard rules."""
    if isinstance(world, Mapping):
        _, table = split_world({"world": world}, GAP_WORLD_FIELDS)
        world = replace(GAP_WORLD, **table)
    if not isinstance(world, WorldConfig):
        raise ValueError(f"world must be a WorldConfig or a table of its fields, got {world!r}")
    if world.rules != STANDARD_RULES:
        raise ValueError(
            f"rules must be 'standard' in the optimal-gap study (its maps, exact model and "
            f"rollouts follow the thesis's text), got {world.rules.name!r}"
        )
    return world


def map_seed(seed: int, candidate: int) -> int:
    """Seed of candidate map ``candidate`` (see the module docstring)."""
    return int(spawn_seeds(seed, (0, candidate), 1)[0])


def rollout_seeds(seed: int, candidate: int, n: int) -> np.ndarray:
    """``int64[n]``: trial seeds of the rollouts on candidate map ``candidate``."""
    return spawn_seeds(seed, (1, candidate), n)


def flat_seed(seed: int, candidate: int) -> int:
    """Seed of the flat learner on candidate map ``candidate``."""
    return int(spawn_seeds(seed, (2, candidate), 1)[0])


def select_maps(config: OptimalGapConfig) -> tuple[list[tuple[int, int, Map]], int]:
    """``([(candidate, seed, map), ...], skipped)``: the first ``maps`` candidates whose
    prize count is in ``[min_prizes, max_prizes]``, and how many were skipped."""
    kept: list[tuple[int, int, Map]] = []
    j = 0
    limit = MAX_CANDIDATES_PER_MAP * config.maps
    while len(kept) < config.maps:
        if j >= limit:
            raise ValueError(
                f"max_prizes/min_prizes: only {len(kept)} of {j} random maps have "
                f"{config.min_prizes}..{config.max_prizes} prizes; widen the range"
            )
        s = map_seed(config.seed, j)
        layout = world_map(config.world, s)
        if config.min_prizes <= layout.n_prizes <= config.max_prizes:
            kept.append((j, s, layout))
        j += 1
    return kept, j - len(kept)


def module_training_steps(modules: ModuleSet) -> dict[str, Any]:
    """Environment steps spent training ``modules``, counted by replaying their training
    (:func:`modarb.modules.cost.module_training_cost`, untimed).

    Each step is one move of the agent (and of a chasing object) in the class's two-object
    training world. ``verified`` says whether the replay gave the stored tables bit for bit
    (it does not for tables changed after training, e.g. refined ones).
    """
    cost = module_training_cost(modules, require_match=False, timed=False)
    return {
        "steps": cost.total_steps,
        "per_class": cost.steps,
        "episodes": cost.episodes,
        "verified": cost.verified,
        "size": modules.config.size,
    }


def _write_table(out: Path, name: str, table: pa.Table) -> None:
    atomic_write(out / f"{name}.parquet", lambda fh: pq.write_table(table, fh))
    atomic_write(out / f"{name}.csv", lambda fh: pacsv.write_csv(table, fh))


def _table(rows: list[dict[str, Any]], schema: pa.Schema) -> pa.Table:
    return pa.Table.from_pylist(rows, schema=schema)


MAP_SCHEMA = pa.schema(
    [
        ("map", pa.int64()),
        ("candidate", pa.int64()),
        ("seed", pa.int64()),
        ("n_prizes", pa.int64()),
        ("n_obstacles", pa.int64()),
        ("n_states", pa.int64()),
        ("layout", pa.string()),
        ("opt_value", pa.float64()),
        ("opt_success", pa.float64()),
        ("opt_cum_reward", pa.float64()),
        ("max_success", pa.float64()),
        ("random_value", pa.float64()),
        ("random_success", pa.float64()),
        ("random_cum_reward", pa.float64()),
    ]
)
ARB_SCHEMA = pa.schema(
    [
        ("map", pa.int64()),
        ("arbitrator", pa.string()),
        ("rollouts", pa.int64()),
        ("cum_reward", pa.float64()),
        ("success", pa.float64()),
        ("captured", pa.float64()),
        ("truncated", pa.float64()),
        ("steps", pa.float64()),
    ]
)
FLAT_SCHEMA = pa.schema(
    [
        ("map", pa.int64()),
        ("env_steps", pa.int64()),
        ("episodes", pa.int64()),
        ("value", pa.float64()),
        ("success", pa.float64()),
        ("cum_reward", pa.float64()),
        ("fraction", pa.float64()),
    ]
)


def run_optimal_gap(
    config: OptimalGapConfig,
    modules: ModuleSet,
    out: str | os.PathLike[str],
    progress: Progress | None = None,
    modules_path: str | None = None,
) -> Path:
    """Run the study and store its tables and manifest in ``out``; returns ``out``.

    Deterministic for a config and modules (only the ``seconds`` of the manifest vary).
    Raises ``ValueError`` for a bad config or modules before any compiled code runs.
    """
    from modarb.arbitration import get_arbitrator
    from modarb.engine import run_trials

    if not isinstance(config, OptimalGapConfig):
        raise ValueError(f"config must be an OptimalGapConfig, got {type(config).__name__}")
    if not isinstance(modules, ModuleSet):
        raise ValueError(f"modules must be a ModuleSet, got {type(modules).__name__}")
    say = progress or (lambda _line: None)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    world = config.world
    t_start = time.perf_counter()

    names: list[str] = []
    skipped_arbs: dict[str, str] = {}
    for name in config.names():
        arb = get_arbitrator(name)
        ready = getattr(arb, "ready", None)
        if ready is not None and not ready(modules):
            if config.arbitrators:
                raise ValueError(
                    f"arbitrators: {name!r} needs learned W and these modules have none; "
                    f"run 'modarb wlearn' on the modules file first, or leave it out"
                )
            skipped_arbs[name] = "the modules carry no learned W (run 'modarb wlearn' first)"
            say(f"optimal-gap: skipping {name}: {skipped_arbs[name]}")
            continue
        names.append(name)

    kept, skipped = select_maps(config)
    say(
        f"optimal-gap: {len(kept)} maps of size {world.size} with {config.min_prizes}.."
        f"{config.max_prizes} prizes ({skipped} candidates skipped), {len(names)} "
        f"arbitrators x {config.rollouts} rollouts, horizon {world.max_steps}, "
        f"gamma {config.gamma:g}"
    )
    map_rows: list[dict[str, Any]] = []
    arb_rows: list[dict[str, Any]] = []
    flat_rows: list[dict[str, Any]] = []
    t_exact = t_roll = t_flat = 0.0
    for i, (j, s, layout) in enumerate(kept):
        t0 = time.perf_counter()
        model = mdp.build_model(layout, world.p_chase, world)
        opt = mdp.solve(model, world.max_steps, config.gamma)
        best = mdp.solve(model, world.max_steps, objective="success")
        rand = mdp.evaluate(model, mdp.uniform_policy(model), world.max_steps, config.gamma)
        ov, osucc, ocum = opt.at(model.start)
        rv, rsucc, rcum = rand.at(model.start)
        map_rows.append(
            {
                "map": i,
                "candidate": j,
                "seed": s,
                "n_prizes": layout.n_prizes,
                "n_obstacles": layout.n_obstacles,
                "n_states": model.n_states,
                "layout": layout.to_text(),
                "opt_value": ov,
                "opt_success": osucc,
                "opt_cum_reward": ocum,
                "max_success": float(best.value[model.start]),
                "random_value": rv,
                "random_success": rsucc,
                "random_cum_reward": rcum,
            }
        )
        t1 = time.perf_counter()
        t_exact += t1 - t0
        seeds = rollout_seeds(config.seed, j, config.rollouts)
        for name in names:
            if i == 0:
                say(f"optimal-gap: {name}: compiling the engine (once; cached on disk)")
            r = run_trials(modules, name, seeds, p_chase=world.p_chase, world=world, layout=layout)
            arb_rows.append(
                {
                    "map": i,
                    "arbitrator": name,
                    "rollouts": len(r),
                    "cum_reward": float(r.cum_reward.mean()),
                    "success": float(r.success.mean()),
                    "captured": float(r.captured.mean()),
                    "truncated": float(r.truncated.mean()),
                    "steps": float(r.steps.mean()),
                }
            )
        t2 = time.perf_counter()
        t_roll += t2 - t1
        if i < config.flat_maps:
            qc = QLearningConfig(steps=config.flat_steps, seed=flat_seed(config.seed, j))
            curve = q_learning(model, layout, qc, world, config.gamma)
            frac = fraction_closed(curve.value, rv, ov)
            for k in range(len(curve.steps)):
                flat_rows.append(
                    {
                        "map": i,
                        "env_steps": int(curve.steps[k]),
                        "episodes": int(curve.episodes[k]),
                        "value": float(curve.value[k]),
                        "success": float(curve.success[k]),
                        "cum_reward": float(curve.cum_reward[k]),
                        "fraction": float(frac[k]),
                    }
                )
            t_flat += time.perf_counter() - t2
        if (i + 1) % 10 == 0 or i + 1 == len(kept):
            say(
                f"optimal-gap: {i + 1}/{len(kept)} maps, {time.perf_counter() - t_start:.1f} s "
                f"(exact {t_exact:.1f} s, rollouts {t_roll:.1f} s, flat {t_flat:.1f} s)"
            )
    _write_table(out, "maps", _table(map_rows, MAP_SCHEMA))
    _write_table(out, "arbitrators", _table(arb_rows, ARB_SCHEMA))
    _write_table(out, "flat", _table(flat_rows, FLAT_SCHEMA))
    say("optimal-gap: counting the modules' training steps (replaying their training)")
    training = module_training_steps(modules)
    manifest = {
        "study": "optimal-gap",
        "modarb_version": __version__,
        "config": config.to_dict(),
        "arbitrators": names,
        "skipped_arbitrators": skipped_arbs,
        "maps_kept": len(kept),
        "candidates_skipped": skipped,
        # The learner's options; each map's learning seed is flat_seed(seed, candidate).
        "flat": {
            k: v
            for k, v in QLearningConfig(steps=config.flat_steps).to_dict().items()
            if k != "seed"
        },
        "modules": {
            "path": modules_path,
            "checksum": modules.checksum,
            "train": modules.config.to_dict(),
            "training": training,
        },
        "seconds": {
            "total": round(time.perf_counter() - t_start, 3),
            "exact": round(t_exact, 3),
            "rollouts": round(t_roll, 3),
            "flat": round(t_flat, 3),
        },
    }
    body = json.dumps(manifest, indent=2, sort_keys=True).encode()
    atomic_write(out / "manifest.json", lambda fh: fh.write(body))
    _write_table(out, "gap", gap_table(out))
    return out


__all__ = [
    "OptimalGapConfig",
    "flat_seed",
    "map_seed",
    "module_training_steps",
    "rollout_seeds",
    "run_optimal_gap",
    "select_maps",
]
