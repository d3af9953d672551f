"""Commands of modular inverse RL (:mod:`modarb.irl`): ``irl`` and ``irl-study``."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated

import typer

from modarb.cli._common import (
    app,
    check_out_folder,
    config_option,
    fail,
    load_modules_or_fail,
    with_flag,
)
from modarb.irl.fit import FitConfig
from modarb.studies.irl_study import IrlStudyConfig

PANEL = "Inverse RL"


def load_setup(demos: Path, modules: Path):
    """The checked instances of ``demos`` under ``modules`` (exit 2 with one line if not)."""
    from modarb.demos import DemosError, load_demos
    from modarb.irl.run import setup

    mods = load_modules_or_fail(modules)
    try:
        return setup(load_demos(demos), mods, demos)
    except DemosError as exc:
        fail(str(exc))
    except ValueError as exc:
        fail(f"{demos}: {exc}")


def _say(message: str) -> None:
    typer.echo(message, err=True)


@app.command(rich_help_panel=PANEL)
def irl(
    demos: Annotated[
        Path, typer.Argument(help="Demonstrations file (modarb demos, RecordDemos, play --human).")
    ],
    modules: Annotated[
        Path, typer.Option("--modules", help="Modules file whose classes explain the behaviour.")
    ],
    out: Annotated[
        Path,
        typer.Option(
            "--out",
            help="Folder for irl.json, irl.md and irl.png (compare.json and compare.md with "
            "--compare).",
        ),
    ] = Path("runs/irl"),
    fit_gamma: Annotated[
        bool,
        typer.Option(
            "--fit-gamma",
            help="Fit each class's discount too, its Q solved exactly on the class's own MDP "
            "per candidate discount.",
        ),
    ] = False,
    model: Annotated[
        str,
        typer.Option(
            "--model",
            help="q: the modules' Q values (or, with --fit-gamma, their MDPs' exact "
            "solutions); distance: the original driving code's w * r * gamma**d.",
        ),
    ] = "q",
    starts: Annotated[int, config_option(FitConfig, "starts")] = 4,
    bootstrap: Annotated[
        int | None,
        typer.Option(
            "--bootstrap",
            help="Bootstrap resamples of the episodes (0: none) [default: 100; 30 with "
            "--fit-gamma].",
        ),
    ] = None,
    folds: Annotated[int, config_option(FitConfig, "folds")] = 5,
    seed: Annotated[int, config_option(FitConfig, "seed")] = 0,
    profile: Annotated[
        bool, typer.Option("--profile/--no-profile", help="Profile-likelihood intervals.")
    ] = True,
    compare: Annotated[
        bool,
        typer.Option(
            "--compare",
            help="Instead of one fit: rank the arbitrator families (combination, selection, "
            "voting) and the references (uniform, behavioural cloning) by held-out "
            "log-likelihood.",
        ),
    ] = False,
) -> None:
    """Fit the module weights (and discounts) that explain recorded behaviour.

    Maximum likelihood of the demonstrated actions under Module Combination's softmax,
    ``p(a) = softmax(sum_c w_c F_c(a))`` with ``F_c(a)`` the summed Q values of class ``c``'s
    instances; the temperature is fixed at 1 (the scale convention: a demonstrator at
    temperature tau with weights v is fitted as v / tau). Intervals: observed information,
    profile likelihood and a bootstrap over episodes; held-out fit by cross-validation.

    **Examples**

    * `modarb irl demos.parquet --modules modules.npz --out runs/irl`
    * `modarb irl demos.parquet --modules modules.npz --fit-gamma`
    * `modarb irl demos.parquet --modules modules.npz --compare`
    """
    from modarb.irl.models import MODELS

    if model not in MODELS:
        fail(f"--model must be one of {', '.join(MODELS)}; got {model!r}")
    if bootstrap is None:
        bootstrap = 30 if fit_gamma else 100
    try:
        config = FitConfig(
            starts=starts, seed=seed, bootstrap=bootstrap, folds=folds, profile=profile
        )
    except ValueError as exc:
        fail(with_flag(str(exc), FitConfig))
    s = load_setup(demos, modules)
    check_out_folder(out)
    if compare:
        _compare(s, config, out, demos)
        return
    from modarb.irl.report import markdown, plot, recovery_table, write_json, write_text
    from modarb.irl.run import fit_demos, surface

    t0 = time.perf_counter()
    _say(f"fitting {len(s.inst.action):,} decisions ({s.demos.n_episodes:,} episodes) ...")
    result, m = fit_demos(s, model, fit_gamma, config)
    seconds = time.perf_counter() - t0
    surf = None
    w_idx = [k for k, p in enumerate(result.parameters) if p.identified and p.name.startswith("w[")]
    if len(w_idx) >= 2:
        i, j = w_idx[0], w_idx[1]
        spans = []
        for k in (i, j):
            p = result.parameters[k]
            half = 4 * (p.se or 0.1 * max(p.estimate or 1.0, 1.0))
            spans.append((max(0.0, p.estimate - half), p.estimate + half))
        surf = surface(m, s.inst.action, result.theta, i, j, spans)
    data = result.to_dict()
    data.update(demos=str(demos), modules=str(modules), seconds=seconds)
    if surf:
        data["surface"] = {
            "x": surf["x"],
            "y": surf["y"],
            "loglik": surf["loglik"],
            "x_name": result.names[surf["i"]],
            "y_name": result.names[surf["j"]],
        }
    write_json(out / "irl.json", data)
    figure = plot(result, surf, out / "irl.png")
    write_text(out / "irl.md", markdown(result, f"`{demos.name}`", figure.name))
    typer.echo("\n".join(recovery_table(result)))
    o = result.optimum
    typer.echo(
        f"log-likelihood {o.loglik:.2f} ({o.loglik / len(s.inst.action):.4f} per decision); "
        + ("converged" if o.converged else o.message)
    )
    if result.cv and result.cv.get("folds"):
        cv = result.cv
        typer.echo(
            f"held out: {cv['loglik_per_decision']:.4f} per decision, accuracy {cv['accuracy']:.3f}"
        )
    typer.echo(f"written: {out / 'irl.json'}, {out / 'irl.md'}, {figure} ({seconds:.1f} s)")


def _compare(s, config: FitConfig, out: Path, demos: Path) -> None:
    from modarb.irl.compare import compare, ranked_table
    from modarb.irl.report import write_json, write_text

    _say(f"comparing behaviour models on {len(s.inst.action):,} decisions ...")
    cands = compare(s, config)
    rows = ranked_table(cands)
    sources = ", ".join(sorted({f"{x.source}:{x.policy}" for x in s.demos.settings}))
    text = "\n".join([f"## Which arbitrator explains `{demos.name}` ({sources})", "", *rows, ""])
    write_json(out / "compare.json", {"demos": str(demos), "ranking": [c.row() for c in cands]})
    write_text(out / "compare.md", text)
    typer.echo("\n".join(rows))
    typer.echo(f"written: {out / 'compare.json'}, {out / 'compare.md'}")


@app.command("irl-study", rich_help_panel=PANEL)
def irl_study(
    out: Annotated[
        Path, typer.Option("--out", help="Folder for irl-study.json, irl-study.md, irl-study.png.")
    ] = Path("runs/irl-study"),
    episodes: Annotated[
        str,
        typer.Option(
            "--episodes", help="Comma list of episodes per dataset [default: 10,30,100,300,1000]."
        ),
    ] = "10,30,100,300,1000",
    repeats: Annotated[int, config_option(IrlStudyConfig, "repeats")] = 10,
    size: Annotated[int, config_option(IrlStudyConfig, "size")] = 9,
    max_steps: Annotated[int, config_option(IrlStudyConfig, "max_steps")] = 200,
    tau: Annotated[float, config_option(IrlStudyConfig, "tau")] = 1.0,
    fit_gamma: Annotated[
        bool, typer.Option("--fit-gamma", help="Plant and fit discounts too.")
    ] = False,
    misspecified_episodes: Annotated[
        int, config_option(IrlStudyConfig, "misspecified_episodes")
    ] = 100,
    seed: Annotated[int, config_option(IrlStudyConfig, "seed")] = 0,
) -> None:
    """Plant class weights (and discounts), record demonstrations, fit them back.

    Error and 95 % interval coverage against the number of episodes over repeated datasets;
    how wide the intervals are when the predator is rarely in sight; and what the fit says of
    greedy Module Selection and Module Voting (docs/irl.md).

    **Examples**

    * `modarb irl-study --out runs/irl-study`
    * `modarb irl-study --episodes 10,100 --repeats 4 --size 5 --out runs/irl-small`
    * `modarb irl-study --fit-gamma --episodes 30,300 --out runs/irl-gamma`
    """
    from modarb.studies.irl_study import run_study

    try:
        counts = tuple(int(e) for e in episodes.split(","))
    except ValueError:
        fail(f"--episodes must be a comma list of whole numbers; got {episodes!r}")
    try:
        config = IrlStudyConfig(
            episodes=counts, repeats=repeats, size=size, max_steps=max_steps, tau=tau,
            fit_gamma=fit_gamma, misspecified_episodes=misspecified_episodes, seed=seed,
        )  # fmt: skip
        config.world  # noqa: B018 (checks the world's fields)
    except ValueError as exc:
        fail(with_flag(str(exc), IrlStudyConfig))
    check_out_folder(out)
    t0 = time.perf_counter()
    data = run_study(config, out, progress=_say)
    from modarb.cli._common import plain_table

    rows = []
    for r in data["summary"]:
        rmse = "-" if r["rmse"] is None else f"{r['rmse']:.3g}"
        rows.append([str(r["episodes"]), r["parameter"], f"{r['truth']:g}", rmse,
                     f"{r['coverage_wald']:.2f}", f"{r['coverage_profile']:.2f}"])  # fmt: skip
    typer.echo(plain_table(["episodes", "parameter", "planted", "RMSE", "cover Wald",
                            "cover profile"], rows))  # fmt: skip
    typer.echo(f"written: {out / 'irl-study.md'} ({time.perf_counter() - t0:.0f} s)")
