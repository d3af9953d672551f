"""The recovery study of modular inverse RL (``modarb irl-study``): planted parameters ->
demonstrations -> fit back.

Three steps, each a function of the config that returns plain rows:

1. :func:`recovery`: for every number of episodes and every repeat (a fresh block of map
   seeds), Module Combination with the planted class weights records demonstrations at
   engine speed and ``modarb irl``'s fit is run on them; per parameter, the error of the
   estimate and whether the Wald and profile 95 % intervals hold the planted value. With
   ``fit_gamma`` the demonstrator's tables are the exact solutions of the classes' MDPs at
   the planted discounts (:mod:`modarb.irl.module_mdp`), and the discounts are fitted too.
2. :func:`identifiability`: the same planted weights where the predator is rarely near (the
   original rules' vision: the predator is seen within 3 cells) against the default world:
   how often the predator is in sight, and how wide each weight's interval is.
3. :func:`misspecified`: demonstrations of Module Selection and Module Voting (greedy) fitted
   as Module Combination: the weights it reports, how well it predicts held-out decisions and
   how much better the generating family does (:mod:`modarb.irl.compare`).

:func:`run_study` runs the three and writes ``irl-study.json``, ``irl-study.md`` and
``irl-study.png``.
"""

from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from modarb.demos.format import from_table
from modarb.domain.config import WorldConfig, check_int
from modarb.engine.demos import record_demos_table
from modarb.irl.compare import compare
from modarb.irl.fit import FitConfig
from modarb.irl.module_mdp import GammaTables
from modarb.irl.report import write_json, write_text
from modarb.irl.run import fit_demos, setup
from modarb.modules.artifact import ModuleSet

PLANTED = (("prize", 1.0), ("obstacle", 2.0), ("predator", 0.5))
"""The issue's planted class weights."""
PLANTED_GAMMA = (("prize", 0.8), ("obstacle", 0.3), ("predator", 0.5))
"""Planted discounts of the ``--fit-gamma`` recovery."""


@dataclass(frozen=True)
class IrlStudyConfig:
    """What the study plants, records and fits."""

    episodes: tuple[int, ...] = (10, 30, 100, 300, 1000)
    """Numbers of episodes per dataset."""
    repeats: int = 10
    """Datasets per number of episodes (each its own block of map seeds)."""
    size: int = 9
    """Side of the world (the modules are trained at it)."""
    max_steps: int = 200
    """Step limit of a recorded episode."""
    p_obstacle: float = 0.2
    p_chase: float = 0.5
    tau: float = 1.0
    """The demonstrator's temperature (the fit recovers weight / tau)."""
    fit_gamma: bool = False
    """Plant and fit discounts too."""
    misspecified_episodes: int = 100
    """Episodes of the selection and voting demonstrations (0: skip step 3)."""
    seed: int = 0
    """Root of the map seeds: dataset ``r`` of size ``n`` plays seeds
    ``seed + 1_000_000 * (k + 1) + r * n ...``, ``k`` the size's index."""
    train_episodes: int = 10
    """Training episodes per placement of the study's modules."""
    weights: tuple[tuple[str, float], ...] = field(default=PLANTED)

    def __post_init__(self) -> None:
        eps = tuple(int(check_int(e, "episodes", 1, 1_000_000)) for e in self.episodes)
        if not eps:
            raise ValueError("episodes must list at least one number of episodes")
        object.__setattr__(self, "episodes", eps)
        check_int(self.repeats, "repeats", 1, 10_000)
        check_int(self.misspecified_episodes, "misspecified_episodes", 0, 1_000_000)
        if not (math.isfinite(self.tau) and self.tau > 0):
            raise ValueError(f"tau must be a finite number > 0, got {self.tau}")

    @property
    def world(self) -> WorldConfig:
        return WorldConfig(size=self.size, p_obstacle=self.p_obstacle, p_chase=self.p_chase,
                           max_steps=self.max_steps)  # fmt: skip


def _truth(config: IrlStudyConfig) -> dict[str, float]:
    out = {f"w[{c}]": v / config.tau for c, v in config.weights}
    if config.fit_gamma:
        out.update({f"gamma[{c}]": g for c, g in PLANTED_GAMMA})
    return out


def demonstrator(modules: ModuleSet, config: IrlStudyConfig) -> ModuleSet:
    """The demonstrator's modules: the trained ones, or with ``fit_gamma`` each class's exact
    solution at its planted discount."""
    if not config.fit_gamma:
        return modules
    tables = GammaTables(modules)
    gam = dict(PLANTED_GAMMA)
    exact = {n: tables(n, gam[n])[0] for n in modules.names}
    return modules.evolve(tables=exact, record={"irl_study": "exact tables, planted discounts"})


def _demos(modules, arbitrator, seeds, config, rules="standard", class_weights=None, tau=None):
    table = record_demos_table(modules, arbitrator, seeds, world=config.world, tau=tau,
                               class_weights=class_weights, rules=rules)  # fmt: skip
    return from_table(table, "study demonstrations")


def recovery(modules: ModuleSet, config: IrlStudyConfig) -> list[dict[str, Any]]:
    """Step 1: one row per (episodes, repeat, parameter)."""
    truth = _truth(config)
    source = demonstrator(modules, config)
    tables = GammaTables(modules) if config.fit_gamma else None
    fit = FitConfig(starts=2, seed=config.seed, bootstrap=0, folds=0, profile=True)
    rows = []
    for k, n in enumerate(config.episodes):
        for r in range(config.repeats):
            seeds = config.seed + 1_000_000 * (k + 1) + r * n + np.arange(n)
            d = _demos(source, "combination", seeds, config, class_weights=dict(config.weights),
                       tau=config.tau)  # fmt: skip
            s = setup(d, modules)
            res, _ = fit_demos(s, "q", config.fit_gamma, fit, tables=tables, truth=truth)
            for p in res.parameters:
                rows.append({
                    "episodes": n, "repeat": r, "decisions": res.n_decisions,
                    "parameter": p.name, "truth": truth[p.name], "estimate": p.estimate,
                    "identified": p.identified, "converged": res.optimum.converged,
                    "wald": p.wald, "profile": p.profile,
                    "covered_wald": p.covered("wald"), "covered_profile": p.covered("profile"),
                })  # fmt: skip
    return rows


def summarise(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per (episodes, parameter): bias, RMSE, median profile width and both coverages over
    the repeats (a parameter not identified in a repeat counts as not covered)."""
    out = []
    keys = sorted({(r["episodes"], r["parameter"]) for r in rows},
                  key=lambda k: (k[0], k[1]))  # fmt: skip
    for n, name in keys:
        rs = [r for r in rows if r["episodes"] == n and r["parameter"] == name]
        est = np.array([r["estimate"] if r["estimate"] is not None else np.nan for r in rs])
        err = est - rs[0]["truth"]
        widths = [r["profile"][1] - r["profile"][0] for r in rs if r["profile"] is not None]
        out.append({
            "episodes": n, "parameter": name, "truth": rs[0]["truth"], "repeats": len(rs),
            "decisions": float(np.mean([r["decisions"] for r in rs])),
            "identified": sum(r["identified"] for r in rs),
            "bias": float(np.nanmean(err)) if np.isfinite(err).any() else None,
            "rmse": float(np.sqrt(np.nanmean(err**2))) if np.isfinite(err).any() else None,
            "profile_width": float(np.median(widths)) if widths else None,
            "coverage_wald": float(np.mean([bool(r["covered_wald"]) for r in rs])),
            "coverage_profile": float(np.mean([bool(r["covered_profile"]) for r in rs])),
            "converged": sum(r["converged"] for r in rs),
        })  # fmt: skip
    return out


def identifiability(modules: ModuleSet, config: IrlStudyConfig) -> list[dict[str, Any]]:
    """Step 2: the predator seen everywhere (standard rules) and within 3 cells (the original
    rules' vision), ``max(config.episodes)`` episodes each, the same seeds."""
    n = max(config.episodes)
    seeds = config.seed + np.arange(n)
    fit = FitConfig(starts=2, seed=config.seed, bootstrap=0, folds=0, profile=True)
    truth = {f"w[{c}]": v / config.tau for c, v in config.weights}
    out = []
    for label, rules in (("predator seen everywhere", "standard"),
                         ("predator seen within 3 (original rules)", "original")):  # fmt: skip
        d = _demos(modules, "combination", seeds, config, rules=rules,
                   class_weights=dict(config.weights), tau=config.tau)  # fmt: skip
        s = setup(d, modules)
        res, _ = fit_demos(s, "q", False, fit, truth=truth)
        pred = modules.names.index("predator") if "predator" in modules.names else -1
        in_sight = np.zeros(s.inst.n, dtype=bool)
        in_sight[s.inst.decision[s.inst.cls == pred]] = True
        for p in res.parameters:
            width = None if p.profile is None else p.profile[1] - p.profile[0]
            out.append({
                "condition": label, "decisions": res.n_decisions,
                "predator_in_sight": float(in_sight.mean()), "parameter": p.name,
                "truth": p.truth, "estimate": p.estimate, "profile": p.profile,
                "relative_width": None if width is None or not p.truth else width / p.truth,
                "covered": p.covered("profile"),
            })  # fmt: skip
    return out


def misspecified(modules: ModuleSet, config: IrlStudyConfig) -> list[dict[str, Any]]:
    """Step 3: greedy Module Selection and Module Voting fitted as Module Combination."""
    n = config.misspecified_episodes
    seeds = config.seed + 5_000_000 + np.arange(n)
    out = []
    for arb in ("selection", "voting"):
        d = _demos(modules, arb, seeds, config, tau=0.0)
        s = setup(d, modules)
        ranking = compare(s, FitConfig(seed=config.seed, folds=5))
        by = {c.name: c for c in ranking}
        comb = by["combination"]
        out.append({
            "generator": arb, "decisions": len(s.inst.action),
            "combination_weights": comb.params,
            "combination_heldout": comb.heldout, "combination_accuracy": comb.accuracy,
            "generator_heldout": by[arb].heldout, "generator_accuracy": by[arb].accuracy,
            "first": ranking[0].name,
            "ranking": [c.name for c in ranking],
        })  # fmt: skip
    return out


def _fmt(x, f=".3g"):
    return "-" if x is None else format(x, f)


def markdown(summary, ident, missp, config: IrlStudyConfig, figure: str | None) -> str:
    lines = [
        "## Recovery of planted module weights",
        "",
        f"Module Combination at tau {config.tau:g} with class weights "
        + ", ".join(f"{c}={v:g}" for c, v in config.weights)
        + (" and discounts " + ", ".join(f"{c}={g:g}" for c, g in PLANTED_GAMMA)
           if config.fit_gamma else "")
        + f", size {config.size}, p_obstacle {config.p_obstacle:g}, p_chase "
        f"{config.p_chase:g}, at most {config.max_steps} steps; {config.repeats} datasets per "
        "number of episodes.",
        "",
        "| episodes | decisions | parameter | planted | bias | RMSE | profile width "
        "| coverage (Wald) | coverage (profile) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]  # fmt: skip
    for r in summary:
        lines.append(
            f"| {r['episodes']} | {r['decisions']:.0f} | {r['parameter']} | {r['truth']:g} | "
            f"{_fmt(r['bias'])} | {_fmt(r['rmse'])} | {_fmt(r['profile_width'])} | "
            f"{r['coverage_wald']:.2f} | {r['coverage_profile']:.2f} |"
        )
    if ident:
        lines += ["", "### Identifiability: a predator rarely in sight", "",
                  "| condition | decisions with the predator in sight | parameter | estimate "
                  "| 95 % profile | width / planted | covered |",
                  "|---|---|---|---|---|---|---|"]  # fmt: skip
        for r in ident:
            iv = "-" if r["profile"] is None else f"[{r['profile'][0]:.3g}, {r['profile'][1]:.3g}]"
            lines.append(
                f"| {r['condition']} | {r['predator_in_sight']:.1%} | {r['parameter']} | "
                f"{_fmt(r['estimate'])} | {iv} | {_fmt(r['relative_width'])} | "
                f"{'-' if r['covered'] is None else ('yes' if r['covered'] else 'no')} |"
            )
    if missp:
        lines += ["", "### Demonstrations of other arbitrators fitted as Module Combination", "",
                  "| generator (greedy) | decisions | combination's weights | held-out log-lik "
                  "(combination) | held-out log-lik (generator's family) | ranked first |",
                  "|---|---|---|---|---|---|"]  # fmt: skip
        for r in missp:
            w = ", ".join(f"{k[2:-1]}={v:.3g}" for k, v in r["combination_weights"].items())
            lines.append(
                f"| {r['generator']} | {r['decisions']} | {w} | {r['combination_heldout']:.4f} "
                f"| {r['generator_heldout']:.4f} | {r['first']} |"
            )
    if figure:
        lines += ["", f"![Recovery against the number of episodes]({figure})"]
    return "\n".join(lines) + "\n"


def plot(summary, out: str | os.PathLike[str]) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from modarb._atomic import atomic_write

    names = sorted({r["parameter"] for r in summary})
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.2))
    for name in names:
        rs = [r for r in summary if r["parameter"] == name]
        n = [r["episodes"] for r in rs]
        ax1.plot(n, [np.nan if r["rmse"] is None else r["rmse"] / r["truth"] for r in rs], "o-",
                 label=name)  # fmt: skip
        ax2.plot(n, [r["coverage_profile"] for r in rs], "o-", label=f"{name} (profile)")
    ax1.set_xscale("log")
    ax1.set_yscale("log")
    ax1.set_xlabel("episodes per dataset")
    ax1.set_ylabel("RMSE / planted value")
    ax1.set_title("error of the estimates")
    ax1.grid(alpha=0.3, which="both")
    ax1.legend(fontsize=8)
    ax2.axhline(0.95, color="k", ls="--", lw=1, label="nominal 0.95")
    ax2.set_xscale("log")
    ax2.set_ylim(0, 1.05)
    ax2.set_xlabel("episodes per dataset")
    ax2.set_ylabel("share of datasets covering the planted value")
    ax2.set_title("coverage of the 95 % profile intervals")
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=8)
    fig.tight_layout()
    try:
        return atomic_write(out, lambda fh: fig.savefig(fh, format="png", dpi=90))
    finally:
        plt.close(fig)


def run_study(config: IrlStudyConfig, out: str | os.PathLike[str], modules: ModuleSet | None = None,
              progress=None) -> dict[str, Any]:  # fmt: skip
    """Run the three steps (modules trained at ``config.size`` unless given) and write the
    study's files into the folder ``out``; returns what ``irl-study.json`` holds."""
    from modarb.modules.training import train_modules

    say = progress or (lambda _msg: None)
    out = Path(out)
    modules = modules or train_modules(size=config.size, episodes=config.train_episodes,
                                       seed=config.seed)  # fmt: skip
    say("recovery ...")
    rows = recovery(modules, config)
    summary = summarise(rows)
    say("identifiability ...")
    ident = [] if config.fit_gamma else identifiability(modules, config)
    say("misspecified demonstrators ...")
    missp = misspecified(modules, config) if config.misspecified_episodes else []
    data = {"config": asdict(config), "summary": summary, "identifiability": ident,
            "misspecified": missp, "rows": rows}  # fmt: skip
    write_json(out / "irl-study.json", data)
    figure = plot(summary, out / "irl-study.png")
    write_text(out / "irl-study.md", markdown(summary, ident, missp, config, figure.name))
    return data
