"""The optimality gap: arbitrators against the exact optimum on many small random maps.

For each map (drawn by :func:`modarb.domain.layout.draw_map` from a seed, as the engine draws
one), :mod:`modarb.exact.mdp` builds the full MDP and solves it exactly, and every
arbitrator plays ``rollouts`` trials of that very map in the compiled engine
(:func:`modarb.engine.run_trials` with ``layout=``). A few maps are also learned from
scratch by flat tabular Q-learning (:mod:`modarb.exact.flat`), whose greedy policy is
evaluated exactly along the way. docs/optimal.md states every choice and its reason.

:func:`run_optimal_gap` computes and stores (``maps``, ``arbitrators``, ``flat`` tables as
Parquet and CSV, ``gap.csv``, ``manifest.json``); :func:`draw_figure`,
:func:`section_blocks` / :func:`render_section` and :func:`write_report` read the stored
tables only, never rerun anything, so the main report can include the section later.

Seeds (``numpy.random.SeedSequence(entropy=seed, spawn_key=...)``, top 63 bits of the state):
candidate map ``j`` has ``(0, j)``; its rollouts ``(1, j)`` (``rollouts`` states); its flat
learner ``(2, j)``. A map keeps its seeds whatever ``--maps`` or the prize range.
"""

from __future__ import annotations

import html
import json
import math
import os
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq

from modarb._atomic import atomic_write
from modarb._fielddocs import field_docs as _field_docs
from modarb._version import __version__
from modarb.analysis.stats import mean_interval
from modarb.domain.config import WorldConfig, check_int, check_probability
from modarb.domain.layout import Map, draw_map
from modarb.domain.rng import check_seed
from modarb.exact import mdp
from modarb.exact.flat import QLearningConfig, fraction_closed, q_learning, steps_to_reach
from modarb.experiments.config import MAX_TRIALS
from modarb.modules.artifact import ModuleSet

Progress = Callable[[str], None]

FLAT_TARGETS = (0.5, 0.9, 0.99)
"""Shares of the random-to-optimum gap whose first crossing the flat baseline reports (a
target of 1.0 would mean the optimum's value within 1e-6 relative)."""
MAX_CANDIDATES_PER_MAP = 100
"""Candidate maps drawn per kept map before giving up (the prize range is too narrow)."""

TABLES = ("maps", "arbitrators", "flat")
FIGURE = "optimal_gap.png"
TITLE = "Optimality gap on small worlds"


@dataclass(frozen=True)
class OptimalGapConfig:
    """Settings of the optimality-gap study (``modarb optimal-gap``)."""

    size: int = 5
    """Side m of the small worlds (the exact model has (m^2)^2 x 2^n_prizes states)."""
    maps: int = 200
    """Random maps kept (those with min_prizes..max_prizes prizes)."""
    rollouts: int = 100
    """Engine trials per arbitrator and map (paired: every arbitrator gets the same seeds)."""
    p_obstacle: float = 0.2
    """Obstacle probability per cell of the random maps."""
    p_chase: float = 1.0
    """Probability that the predator chases (the modules' training value)."""
    p_prize: float = 0.2
    """Prize probability per cell of the random maps (thesis: 0.2)."""
    max_steps: int = 100
    """Steps of a trial, and the horizon T of the exact problem."""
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
        for name, low in (("size", 3), ("maps", 1), ("rollouts", 1), ("max_steps", 1)):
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
        for name in ("p_obstacle", "p_chase", "p_prize", "gamma"):
            object.__setattr__(self, name, check_probability(getattr(self, name), name))
        check_seed(self.seed)
        self.world.require_random_maps()
        if self.min_prizes > self.max_prizes:
            raise ValueError(
                f"min_prizes must be at most max_prizes, got {self.min_prizes} > {self.max_prizes}"
            )
        if mdp.n_model_states(self.size, self.max_prizes) > mdp.MAX_STATES:
            raise ValueError(
                f"max_prizes {self.max_prizes} at size {self.size} gives "
                f"{mdp.n_model_states(self.size, self.max_prizes):,} states, more than the "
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

    @property
    def world(self) -> WorldConfig:
        """The world of every trial (rewards: the thesis's)."""
        return WorldConfig(
            size=self.size,
            p_prize=self.p_prize,
            p_obstacle=self.p_obstacle,
            p_chase=self.p_chase,
            max_steps=self.max_steps,
        )

    def names(self) -> tuple[str, ...]:
        """The arbitrators compared: the given ones, or every registered one."""
        from modarb.arbitration import ARBITRATORS

        return self.arbitrators or tuple(ARBITRATORS)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["arbitrators"] = list(self.arbitrators)
        return d


def _seed_state(seed: int, key: tuple[int, ...], n: int) -> np.ndarray:
    ss = np.random.SeedSequence(entropy=seed, spawn_key=key)
    return (ss.generate_state(n, np.uint64) >> np.uint64(1)).astype(np.int64)


def map_seed(seed: int, candidate: int) -> int:
    """Seed of candidate map ``candidate`` (see the module docstring)."""
    return int(_seed_state(seed, (0, candidate), 1)[0])


def rollout_seeds(seed: int, candidate: int, n: int) -> np.ndarray:
    """``int64[n]``: trial seeds of the rollouts on candidate map ``candidate``."""
    return _seed_state(seed, (1, candidate), n)


def flat_seed(seed: int, candidate: int) -> int:
    """Seed of the flat learner on candidate map ``candidate``."""
    return int(_seed_state(seed, (2, candidate), 1)[0])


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
        layout = draw_map(config.size, config.p_prize, config.p_obstacle, s)
        if config.min_prizes <= layout.n_prizes <= config.max_prizes:
            kept.append((j, s, layout))
        j += 1
    return kept, j - len(kept)


def module_training_steps(modules: ModuleSet) -> dict[str, Any]:
    """Environment steps spent training ``modules``, counted by replaying their training.

    Each step is one move of the agent (and of a chasing object) in the class's two-object
    training world. The replay must give the stored tables bit for bit; ``verified`` says
    whether it did (it does not for tables changed after training, e.g. refined ones).
    """
    from modarb.modules.training import train_class_counted

    cfg = modules.config
    per_class: dict[str, int] = {}
    episodes: dict[str, int] = {}
    verified = True
    for k, cls in enumerate(modules.classes):
        table, episodes[cls.name], per_class[cls.name] = train_class_counted(cls, cfg, k)
        verified = verified and bool(np.array_equal(table, modules.tables[cls.name]))
    return {
        "steps": int(sum(per_class.values())),
        "per_class": per_class,
        "episodes": episodes,
        "verified": verified,
        "size": cfg.size,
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
        f"optimal-gap: {len(kept)} maps of size {config.size} with {config.min_prizes}.."
        f"{config.max_prizes} prizes ({skipped} candidates skipped), {len(names)} "
        f"arbitrators x {config.rollouts} rollouts, horizon {config.max_steps}, "
        f"gamma {config.gamma:g}"
    )
    map_rows: list[dict[str, Any]] = []
    arb_rows: list[dict[str, Any]] = []
    flat_rows: list[dict[str, Any]] = []
    t_exact = t_roll = t_flat = 0.0
    for i, (j, s, layout) in enumerate(kept):
        t0 = time.perf_counter()
        model = mdp.build_model(layout, config.p_chase, world)
        opt = mdp.solve(model, config.max_steps, config.gamma)
        best = mdp.solve(model, config.max_steps, objective="success")
        rand = mdp.evaluate(model, mdp.uniform_policy(model), config.max_steps, config.gamma)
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
            r = run_trials(modules, name, seeds, p_chase=config.p_chase, world=world, layout=layout)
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


# --- reading stored results -------------------------------------------------------------------


@dataclass(frozen=True)
class Stored:
    """A stored study: its manifest and three tables."""

    path: Path
    manifest: dict[str, Any]
    maps: pa.Table
    arbitrators: pa.Table
    flat: pa.Table


def load(out: str | os.PathLike[str]) -> Stored:
    """Read a study written by :func:`run_optimal_gap` (``ValueError`` if incomplete)."""
    p = Path(out)
    missing = [
        f for f in ("manifest.json", *(f"{t}.parquet" for t in TABLES)) if not (p / f).is_file()
    ]
    if missing:
        raise ValueError(f"{p} is not a finished optimal-gap study (missing {', '.join(missing)})")
    manifest = json.loads((p / "manifest.json").read_text())
    if manifest.get("study") != "optimal-gap":
        raise ValueError(f"{p}/manifest.json is not an optimal-gap manifest")
    return Stored(p, manifest, *(pq.read_table(p / f"{t}.parquet") for t in TABLES))


def _col(t: pa.Table, name: str) -> np.ndarray:
    return t.column(name).to_numpy(zero_copy_only=False)


@dataclass(frozen=True)
class GapRow:
    """One row of the gap table; every interval is a 95 % t interval over maps."""

    policy: str
    maps: int
    cum_reward: tuple[float, float, float]
    success: tuple[float, float, float]
    """Mean success rate over maps with its t interval clipped to [0, 1]."""
    gap: tuple[float, float, float]
    relative_gap: float
    """Mean gap / mean optimum cum_reward."""
    closed: float
    """(mean - mean random) / (mean optimum - mean random): share of the random agent's gap
    to the optimum that the policy closes (ratio of means over maps)."""


def gap_rows(study: Stored) -> list[GapRow]:
    """The gap table: the optimum, every arbitrator and the uniform random agent."""
    opt = _col(study.maps, "opt_cum_reward").astype(np.float64)
    opt_s = _col(study.maps, "opt_success").astype(np.float64)
    rnd = _col(study.maps, "random_cum_reward").astype(np.float64)
    rnd_s = _col(study.maps, "random_success").astype(np.float64)
    span = float(opt.mean() - rnd.mean())

    def row(label: str, cum: np.ndarray, succ: np.ndarray) -> GapRow:
        gap = opt - cum
        g = mean_interval(gap)
        closed = float((cum.mean() - rnd.mean()) / span) if span > 0 else math.nan
        rel = g[0] / float(opt.mean()) if opt.mean() != 0 else math.nan
        sm, slo, shi = mean_interval(succ)
        # A rate's t interval is clipped to [0, 1] (nan ends stay nan).
        succ_ci = (sm, max(0.0, slo) if slo == slo else slo, min(1.0, shi) if shi == shi else shi)
        return GapRow(label, len(cum), mean_interval(cum), succ_ci, g, rel, closed)

    rows = [row("optimum (exact)", opt, opt_s)]
    arb = study.arbitrators
    arb_names = _col(arb, "arbitrator")
    for name in study.manifest["arbitrators"]:
        sel = arb_names == name
        order = np.argsort(_col(arb, "map")[sel])
        cum = _col(arb, "cum_reward")[sel][order].astype(np.float64)
        succ = _col(arb, "success")[sel][order].astype(np.float64)
        rows.append(row(name, cum, succ))
    rows.append(row("uniform random (exact)", rnd, rnd_s))
    return rows


def gap_table(out: str | os.PathLike[str]) -> pa.Table:
    """The gap table as a pyarrow table (one row per policy)."""
    rows = gap_rows(load(out))
    cols: dict[str, list[Any]] = {"policy": [], "maps": []}
    for r in rows:
        cols["policy"].append(r.policy)
        cols["maps"].append(r.maps)
        for f in ("cum_reward", "success", "gap"):
            for suffix, v in zip(("", "_lo", "_hi"), getattr(r, f), strict=True):
                cols.setdefault(f + suffix, []).append(v)
        cols.setdefault("relative_gap", []).append(r.relative_gap)
        cols.setdefault("closed", []).append(r.closed)
    return pa.table(cols)


@dataclass(frozen=True)
class FlatRow:
    map: int
    n_prizes: int
    n_states: int
    optimum: float
    random: float
    final: float
    final_fraction: float
    reach: tuple[float, ...]
    """Environment steps to first reach each of :data:`FLAT_TARGETS` (nan: not reached)."""


def flat_rows(study: Stored) -> list[FlatRow]:
    """Per flat-learned map: its size, values and the steps to reach each target share."""
    f = study.flat
    if f.num_rows == 0:
        return []
    maps = study.maps
    fm = _col(f, "map")
    rows = []
    for i in np.unique(fm):
        sel = fm == i
        steps = _col(f, "env_steps")[sel]
        frac = _col(f, "fraction")[sel]
        value = _col(f, "value")[sel]
        opt = float(_col(maps, "opt_value")[i])
        reach = []
        for target in FLAT_TARGETS:
            if target >= 1.0:
                ok = value >= opt - 1e-6 * max(1.0, abs(opt))
                hit = np.flatnonzero(ok)
                reach.append(float(steps[hit[0]]) if hit.size else math.nan)
            else:
                reach.append(steps_to_reach(steps, frac, target))
        rows.append(
            FlatRow(
                int(i),
                int(_col(maps, "n_prizes")[i]),
                int(_col(maps, "n_states")[i]),
                opt,
                float(_col(maps, "random_value")[i]),
                float(value[-1]),
                float(frac[-1]),
                tuple(reach),
            )
        )
    return rows


# --- figure -----------------------------------------------------------------------------------


def draw_figure(out: str | os.PathLike[str]) -> Path:
    """Draw ``optimal_gap.png`` from the stored tables: (a) mean cum_reward and (b) success
    rate per policy with 95 % intervals over maps, (c) flat Q-learning's share of the
    random-to-optimum gap closed against environment steps."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from modarb.analysis.figures import DPI, colour, display_name

    study = load(out)
    rows = gap_rows(study)
    order = list(study.manifest["arbitrators"])
    fig = Figure(figsize=(16, 4.8), layout="constrained")
    axes = fig.subplots(1, 3, width_ratios=(1.2, 1.2, 1.3))

    def bar_colour(label: str) -> str:
        if label.startswith("optimum"):
            return "#222222"
        if label.startswith("uniform"):
            return "#bbbbbb"
        return colour(label, order)

    labels = [display_name(r.policy) for r in rows]
    x = np.arange(len(rows))
    for ax, attr, title, scale in (
        (axes[0], "cum_reward", "(a) mean cum_reward per map", 1.0),
        (axes[1], "success", "(b) success rate", 100.0),
    ):
        means = np.array([getattr(r, attr)[0] for r in rows]) * scale
        lo = np.array([getattr(r, attr)[1] for r in rows]) * scale
        hi = np.array([getattr(r, attr)[2] for r in rows]) * scale
        err = np.vstack([means - lo, hi - means])
        ax.bar(x, means, color=[bar_colour(r.policy) for r in rows], yerr=np.nan_to_num(err))
        ax.set_xticks(x, labels, rotation=35, ha="right", fontsize=8)
        ax.set_title(title, fontsize=10)
        ax.axhline(0, color="black", lw=0.6)
        ax.grid(axis="y", alpha=0.3)
    axes[0].set_ylabel("cum_reward")
    axes[1].set_ylabel("success rate [%]")
    ms = float(_col(study.maps, "max_success").mean()) * 100
    axes[1].axhline(ms, color="#222222", ls=":", lw=1)
    axes[1].annotate(
        f"max success {ms:.1f}%", (len(rows) - 0.5, ms), fontsize=7, ha="right", va="bottom"
    )
    ax = axes[2]
    f = study.flat
    training = study.manifest["modules"]["training"]
    if f.num_rows:
        fm = _col(f, "map")
        steps_all = []
        fracs = []
        for i in np.unique(fm):
            sel = fm == i
            st = _col(f, "env_steps")[sel]
            fr = _col(f, "fraction")[sel]
            ax.plot(st, fr, color="#7f7f7f", lw=0.7, alpha=0.6)
            steps_all.append(st)
            fracs.append(fr)
        if all(np.array_equal(steps_all[0], s) for s in steps_all):
            ax.plot(
                steps_all[0],
                np.nanmedian(np.vstack(fracs), axis=0),
                color="#111111",
                lw=2,
                label="flat Q-learning (median over maps)",
            )
        for r in rows[1:-1]:
            ax.axhline(
                r.closed,
                color=bar_colour(r.policy),
                ls="--",
                lw=1,
                label=f"{display_name(r.policy)} (all maps)",
            )
        ax.axvline(
            training["steps"],
            color="#d62728",
            lw=1,
            ls=":",
            label=f"module training: {training['steps']:,} steps (once)",
        )
        ax.set_xscale("log")
        ax.legend(fontsize=6.5, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    lowest = min([0.0, *(r.closed for r in rows[1:-1] if not math.isnan(r.closed))])
    ax.set_ylim(lowest - 0.05, 1.05)
    ax.set_xlabel("environment steps of learning (one map)")
    ax.set_ylabel("share of random-to-optimum gap closed")
    ax.set_title("(c) flat tabular Q-learning on the full state", fontsize=10)
    ax.grid(alpha=0.3)
    c = study.manifest["config"]
    fig.suptitle(
        f"Arbitrators against the exact optimum: {study.maps.num_rows} random {c['size']}x"
        f"{c['size']} maps, p_obstacle {c['p_obstacle']:g}, p_chase {c['p_chase']:g}, "
        f"T = {c['max_steps']}, gamma {c['gamma']:g}",
        fontsize=11,
    )
    FigureCanvasAgg(fig)
    path = Path(out) / FIGURE
    return atomic_write(path, lambda fh: fig.savefig(fh, format="png", dpi=DPI))


# --- the report section -----------------------------------------------------------------------


def _ci(t: tuple[float, float, float], scale: float = 1.0, digits: int = 1) -> str:
    m, lo, hi = (v * scale for v in t)
    if math.isnan(lo):
        return f"{m:.{digits}f}"
    return f"{m:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def _steps(v: float) -> str:
    return "not reached" if math.isnan(v) else f"{v:,.0f}"


def section_blocks(out: str | os.PathLike[str], level: int = 2) -> list:
    """The study's report section as blocks of :mod:`modarb.analysis.report`'s document
    model (headings from ``level``), read from the stored tables, so that the main report
    can include it."""
    from modarb.analysis.figures import display_name
    from modarb.analysis.report import _Heading, _Image, _Para, _Table

    study = load(out)
    m = study.manifest
    c = m["config"]
    rows = gap_rows(study)
    maps = study.maps
    n = maps.num_rows
    np_ = _col(maps, "n_prizes")
    training = m["modules"]["training"]
    blocks: list = [_Heading(level, "The optimality gap")]
    blocks.append(
        _Para(
            f"{n} random {c['size']} x {c['size']} maps (p_prize {c['p_prize']:g}, "
            f"p_obstacle {c['p_obstacle']:g}, drawn from seed {c['seed']} as the engine draws "
            f"maps; kept when they hold {c['min_prizes']} to {c['max_prizes']} prizes, "
            f"{m['candidates_skipped']} candidates skipped), predator p_chase "
            f"{c['p_chase']:g}. Prizes per map: mean {np_.mean():.2f}, "
            f"{np_.min()} to {np_.max()}. For each map the full MDP over (agent cell, predator "
            f"cell, prizes left) is built from the rules and solved exactly by backward "
            f"induction over the horizon T = {c['max_steps']} steps (the trial's max_steps) "
            f"with discount gamma = {c['gamma']:g}"
            + (
                " (undiscounted: the objective is the expected cum_reward itself)"
                if c["gamma"] == 1
                else ""
            )
            + f". Each arbitrator plays {c['rollouts']} engine trials of every map (the same "
            f"trial seeds for all). Intervals are 95 % Student t intervals over maps (the map "
            f"is the unit; an arbitrator's per-map value is its mean over its rollouts; "
            f"intervals of rates are clipped to [0, 100] %)."
        )
    )
    if m.get("skipped_arbitrators"):
        blocks.append(
            _Para(
                "Not compared: "
                + "; ".join(f"{k} ({v})" for k, v in m["skipped_arbitrators"].items())
                + "."
            )
        )
    header = [
        "policy",
        "cum_reward [95% CI]",
        "success rate % [95% CI]",
        "gap to optimum [95% CI]",
        "relative gap",
        "share of random-to-optimum gap closed",
    ]
    table_rows = []
    for r in rows:
        table_rows.append(
            [
                display_name(r.policy),
                _ci(r.cum_reward),
                _ci(r.success, 100.0),
                _ci(r.gap),
                f"{100 * r.relative_gap:.1f}%",
                f"{100 * r.closed:.1f}%",
            ]
        )
    blocks.append(_Table(header, table_rows))
    opt = rows[0]
    blocks.append(
        _Para(
            f"Optimum: value from the start state {_col(maps, 'opt_value').mean():.2f} (mean "
            f"over maps, the objective with gamma {c['gamma']:g}), exact expected cum_reward "
            f"{opt.cum_reward[0]:.2f}, exact success probability {100 * opt.success[0]:.1f}% "
            f"(policy evaluation of the reward-optimal policy, ties broken towards success). "
            f"The largest success probability any policy reaches is "
            f"{100 * float(_col(maps, 'max_success').mean()):.1f}% on average. Relative gap = "
            f"mean gap / mean optimum cum_reward; the share closed = (mean - random mean) / "
            f"(optimum mean - random mean). The optimum is time-dependent (it knows the step "
            f"count) while every arbitrator is stationary; with gamma = 1 it is an upper bound "
            f"on every policy's expected cum_reward."
        )
    )
    fr = flat_rows(study)
    blocks.append(_Heading(level + 1, "A flat baseline: tabular Q-learning on the full state"))
    fl = m["flat"]
    blocks.append(
        _Para(
            f"On the first {len(fr)} maps, one-step Q-learning on the full state (agent cell, "
            f"predator cell, prizes left; no step count) with the real rules.step: "
            f"epsilon-greedy with epsilon {fl['epsilon']:g}, alpha {fl['alpha']:g}, learning "
            f"discount {fl['gamma']:g}, Q = 0 at the start, {fl['steps']:,} environment steps "
            f"per map. At log-spaced checkpoints its greedy policy is evaluated exactly on the "
            f"task's objective; 'share closed' is (value - random value) / (optimum - random "
            f"value) on that map."
        )
    )
    if fr:
        header = ["map", "prizes", "states", "optimum", "random", "final value", "share closed"]
        header += [f"steps to {100 * t:g}%" for t in FLAT_TARGETS]
        blocks.append(
            _Table(
                header,
                [
                    [
                        str(r.map),
                        str(r.n_prizes),
                        f"{r.n_states:,}",
                        f"{r.optimum:.2f}",
                        f"{r.random:.2f}",
                        f"{r.final:.2f}",
                        f"{100 * r.final_fraction:.1f}%",
                        *(_steps(v) for v in r.reach),
                    ]
                    for r in fr
                ],
            )
        )
        med = [
            float(np.nanmedian([r.reach[k] for r in fr]))
            if any(not math.isnan(r.reach[k]) for r in fr)
            else math.nan
            for k in range(len(FLAT_TARGETS))
        ]
        reached = [sum(not math.isnan(r.reach[k]) for r in fr) for k in range(len(FLAT_TARGETS))]
        blocks.append(
            _Para(
                "Steps to reach the targets (median over the maps that reached them): "
                + ", ".join(
                    f"{100 * t:g}%: {_steps(v)} ({k} of {len(fr)} maps)"
                    for t, v, k in zip(FLAT_TARGETS, med, reached, strict=True)
                )
                + f". Module training, by contrast: {training['steps']:,} environment steps in "
                f"the classes' two-object {training['size']} x {training['size']} training "
                f"worlds ("
                + ", ".join(f"{k} {v:,}" for k, v in training["per_class"].items())
                + "), spent once and reused on every map of every size; flat Q-learning pays "
                "its cost again on each map, and its table grows as 2**prizes."
                + (
                    ""
                    if training["verified"]
                    else " (The replayed training did not give the "
                    "stored tables: these modules were changed after training; the count is "
                    "that of their initial training.)"
                )
            )
        )
    fig = Path(study.path) / FIGURE
    if fig.is_file():
        blocks.append(
            _Image(
                fig,
                "Optimality gap: (a) mean cum_reward and (b) success rate per policy with 95 % "
                "intervals over maps; (c) flat Q-learning's share of the random-to-optimum gap "
                "closed, per map (grey) and median (black), with the arbitrators' shares "
                "(dashed) and the modules' one-time training cost (dotted).",
            )
        )
    return blocks


def render_section(out: str | os.PathLike[str], level: int = 2) -> str:
    """The report section as Markdown (figure paths relative to ``out``)."""
    from modarb.analysis.report import _to_markdown

    return _to_markdown(section_blocks(out, level), Path(out))


def write_report(out: str | os.PathLike[str]) -> tuple[Path, Path]:
    """Draw the figure (if missing) and write ``report.md`` and ``report.html`` into ``out``."""
    from modarb.analysis.report import TITLE as REPORT_TITLE
    from modarb.analysis.report import _Heading, _Para, _to_html, _to_markdown

    out = Path(out)
    study = load(out)
    if not (out / FIGURE).is_file():
        draw_figure(out)
    s = study.manifest["seconds"]
    c = study.manifest["config"]
    blocks = [
        _Heading(1, TITLE),
        _Para(
            f"modarb {study.manifest['modarb_version']}; modules checksum "
            f"{study.manifest['modules']['checksum'][:12]} (training options "
            f"{json.dumps(study.manifest['modules']['train'], sort_keys=True)}); seconds: "
            f"{s['total']:.1f} in all ({s['exact']:.1f} exact solving, {s['rollouts']:.1f} "
            f"rollouts, {s['flat']:.1f} flat learning). Rerun: modarb optimal-gap --size "
            f"{c['size']} --maps {c['maps']} --rollouts {c['rollouts']} --p-obstacle "
            f"{c['p_obstacle']:g} --p-chase {c['p_chase']:g} --max-steps {c['max_steps']} "
            f"--gamma {c['gamma']:g} --seed {c['seed']} --p-prize {c['p_prize']:g} "
            f"--min-prizes {c['min_prizes']} --max-prizes {c['max_prizes']} --flat-maps "
            f"{c['flat_maps']} --flat-steps {c['flat_steps']}"
            + (f" --arbitrators {','.join(c['arbitrators'])}" if c.get("arbitrators") else "")
            + (
                f" --modules {study.manifest['modules']['path']}"
                if study.manifest["modules"].get("path")
                else " (modules trained and W learned with the defaults)"
            )
            + "."
        ),
        *section_blocks(out, level=2),
    ]
    md = _to_markdown(blocks, out)
    page = _to_html(blocks).replace(
        f"<title>{html.escape(REPORT_TITLE)}</title>", f"<title>{html.escape(TITLE)}</title>", 1
    )
    atomic_write(out / "report.html", lambda fh: fh.write(page.encode("utf-8")))
    return atomic_write(
        out / "report.md", lambda fh: fh.write(md.encode("utf-8"))
    ), out / "report.html"


def field_docs() -> dict[str, str]:
    """Each :class:`OptimalGapConfig` field's docstring, as one line (the CLI's help)."""
    docs = _field_docs(OptimalGapConfig)
    return {f.name: docs.get(f.name, "") for f in fields(OptimalGapConfig)}


__all__ = [
    "OptimalGapConfig",
    "draw_figure",
    "gap_rows",
    "gap_table",
    "load",
    "render_section",
    "run_optimal_gap",
    "section_blocks",
    "write_report",
]
