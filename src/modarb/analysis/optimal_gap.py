"""The optimality-gap study's tables, figure and report section, read from a stored study.

:func:`modarb.studies.optimal_gap.run_optimal_gap` computes and stores the study (``maps``,
``arbitrators``, ``flat`` tables as Parquet and CSV, ``manifest.json``); everything here reads
those files only and never reruns anything: :func:`load`, :func:`gap_rows` /
:func:`gap_table` (``gap.csv``), :func:`flat_rows`, :func:`draw_figure`,
:func:`section_blocks` / :func:`render_section` (the main report can include the section)
and :func:`write_report`. docs/optimal.md states every choice and its reason.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from modarb.analysis import document as doc
from modarb.analysis.stats import mean_interval
from modarb.exact.flat import steps_to_reach

FLAT_TARGETS = (0.5, 0.9, 0.99)
"""Shares of the random-to-optimum gap whose first crossing the flat baseline reports (a
target of 1.0 would mean the optimum's value within 1e-6 relative)."""
TABLES = ("maps", "arbitrators", "flat")
FIGURE = "optimal_gap.png"
TITLE = "Optimality gap on small worlds"


@dataclass(frozen=True)
class Stored:
    """A stored study: its manifest and three tables."""

    path: Path
    manifest: dict[str, Any]
    maps: pa.Table
    arbitrators: pa.Table
    flat: pa.Table


def load(out: str | os.PathLike[str]) -> Stored:
    """Read a study written by :func:`~modarb.studies.optimal_gap.run_optimal_gap`
    (``ValueError`` if incomplete)."""
    p = Path(out)
    missing = [
        f for f in ("manifest.json", *(f"{t}.parquet" for t in TABLES)) if not (p / f).is_file()
    ]
    if missing:
        raise ValueError(f"{p} is not a finished optimal-gap study (missing {', '.join(missing)})")
    try:
        manifest = json.loads((p / "manifest.json").read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError):
        raise ValueError(f"{p}/manifest.json is not a readable optimal-gap manifest") from None
    if not isinstance(manifest, dict) or manifest.get("study") != "optimal-gap":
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


def settings(manifest: dict[str, Any]) -> dict[str, Any]:
    """The study's config from its manifest with the world's fields beside the others:
    ``config.world`` merged in (the present form), or ``config`` as it is (the earlier,
    flat form)."""
    c = dict(manifest["config"])
    world = c.pop("world", None)
    return {**world, **c} if isinstance(world, dict) else c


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
            if target >= 1.0:  # the optimum's value, within 1e-6 relative
                ok = value >= opt - 1e-6 * max(1.0, abs(opt))
                reach.append(steps_to_reach(steps, ok.astype(float), 1.0))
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
    from matplotlib.figure import Figure

    from modarb.analysis.plotstyle import colour, display_name, save_png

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
    c = settings(study.manifest)
    fig.suptitle(
        f"Arbitrators against the exact optimum: {study.maps.num_rows} random {c['size']}x"
        f"{c['size']} maps, p_obstacle {c['p_obstacle']:g}, p_chase {c['p_chase']:g}, "
        f"T = {c['max_steps']}, gamma {c['gamma']:g}",
        fontsize=11,
    )
    return save_png(fig, Path(out) / FIGURE)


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
    from modarb.analysis.plotstyle import display_name

    study = load(out)
    m = study.manifest
    c = settings(m)
    rows = gap_rows(study)
    maps = study.maps
    n = maps.num_rows
    np_ = _col(maps, "n_prizes")
    training = m["modules"]["training"]
    blocks: list = [doc.Heading(level, "The optimality gap")]
    blocks.append(
        doc.Para(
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
            doc.Para(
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
    blocks.append(doc.Table(header, table_rows))
    opt = rows[0]
    blocks.append(
        doc.Para(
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
    blocks.append(doc.Heading(level + 1, "A flat baseline: tabular Q-learning on the full state"))
    fl = m["flat"]
    blocks.append(
        doc.Para(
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
            doc.Table(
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
            doc.Para(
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
            doc.Image(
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

    return doc.to_markdown(section_blocks(out, level), Path(out))


def write_report(out: str | os.PathLike[str]) -> tuple[Path, Path]:
    """Draw the figure (if missing) and write ``report.md`` and ``report.html`` into ``out``."""

    out = Path(out)
    study = load(out)
    if not (out / FIGURE).is_file():
        draw_figure(out)
    s = study.manifest["seconds"]
    c = settings(study.manifest)
    blocks = [
        doc.Heading(1, TITLE),
        doc.Para(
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
    return doc.write(out, blocks, TITLE)


__all__ = [
    "FIGURE",
    "FLAT_TARGETS",
    "TABLES",
    "TITLE",
    "draw_figure",
    "flat_rows",
    "gap_rows",
    "gap_table",
    "load",
    "render_section",
    "section_blocks",
    "write_report",
]
