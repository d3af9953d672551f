"""The ``baseline`` command: deep RL baselines on a sweep's maps (``modarb[baselines]``)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from modarb.cli._common import (
    THESIS_CHASE_GRID,
    THESIS_OBSTACLE_GRID,
    app,
    fail,
    with_flag,
)

PANEL = "Baselines"


def _eval_sweep(like: Path | None, maps, p_obstacle, p_chase, seed, max_steps):
    """The sweep whose maps a baseline plays: a run folder's (--like), else the options'."""
    from modarb.experiments import SweepConfig, load_manifest, parse_grid
    from modarb.experiments.config import WORLD_FIELDS, split_world

    base = SweepConfig()
    if like is not None:  # the run's maps and seeds, in its whole world (rules and rewards)
        cfg, world = split_world(load_manifest(like).get("config", {}))
        keep = ("maps", "p_obstacle", "p_chase", "seed")
        base = SweepConfig(
            **{k: cfg[k] for k in keep if k in cfg},
            world={k: world[k] for k in WORLD_FIELDS if k in world},
        )
    given: dict[str, Any] = {"maps": maps, "seed": seed, "max_steps": max_steps}
    given = {k: v for k, v in given.items() if v is not None}
    if p_obstacle is not None:
        given["p_obstacle"] = parse_grid(p_obstacle, "--p-obstacle")
    if p_chase is not None:
        given["p_chase"] = parse_grid(p_chase, "--p-chase")
    return base.updated(**given)


@app.command(rich_help_panel=PANEL)
def baseline(
    out: Annotated[
        Path,
        typer.Option(
            "--out",
            help="Baseline run folder: new (train, then evaluate) or one that holds a trained "
            "baseline (evaluate it again, e.g. on another sweep's maps).",
        ),
    ],
    algo: Annotated[
        str | None,
        typer.Option("--algo", help="'ppo' or 'dqn', Stable-Baselines3 (default: ppo)."),
    ] = None,
    timesteps: Annotated[
        int | None,
        typer.Option(
            "--timesteps",
            help="Env steps of training (default: 300000). PPO trains in whole rollouts "
            "(8 envs x 256 steps = 2048), so it stops at the first that reaches this count.",
        ),
    ] = None,
    name: Annotated[
        str | None,
        typer.Option("--name", help="Name in the results' arbitrator column (default: the algo)."),
    ] = None,
    train_seed: Annotated[
        int, typer.Option("--train-seed", help="Seed of the network, SB3 and the training maps.")
    ] = 0,
    train_p_obstacle: Annotated[
        str,
        typer.Option("--train-p-obstacle", help="p_obstacle grid drawn from per training episode."),
    ] = THESIS_OBSTACLE_GRID,
    train_p_chase: Annotated[
        str, typer.Option("--train-p-chase", help="p_chase grid drawn from per training episode.")
    ] = THESIS_CHASE_GRID,
    train_max_steps: Annotated[
        int, typer.Option("--train-max-steps", help="Step cap of a training episode.")
    ] = 200,
    checkpoint_every: Annotated[
        int, typer.Option("--checkpoint-every", help="Save a checkpoint every N env steps (0: no).")
    ] = 50_000,
    progress_every: Annotated[
        int, typer.Option("--progress-every", help="Print progress every N env steps.")
    ] = 10_000,
    like: Annotated[
        Path | None,
        typer.Option(
            "--like", help="Sweep run folder whose maps and seeds to evaluate on (its config)."
        ),
    ] = None,
    maps: Annotated[
        int | None, typer.Option("--maps", help="Evaluation maps per setting (default: 300).")
    ] = None,
    p_obstacle: Annotated[
        str | None,
        typer.Option("--p-obstacle", help="Evaluation p_obstacle grid (default: 0:0.5:0.05)."),
    ] = None,
    p_chase: Annotated[
        str | None,
        typer.Option("--p-chase", help="Evaluation p_chase grid (default: 0.5:1.0:0.05)."),
    ] = None,
    seed: Annotated[
        int | None, typer.Option("--seed", help="Root seed of the evaluation sweep (default: 0).")
    ] = None,
    max_steps: Annotated[
        int | None,
        typer.Option("--max-steps", help="Step limit of an evaluation trial (default: 1000)."),
    ] = None,
    eval_policy: Annotated[
        str | None,
        typer.Option(
            "--eval-policy",
            help="'greedy' (best action) or 'sample' (PPO only: its action distribution, "
            "seeded per trial); default: greedy.",
        ),
    ] = None,
    trust: Annotated[
        bool,
        typer.Option(
            "--trust",
            help="Load the model even without modarb's signed sidecar. SB3 files can run "
            "pickled code: only for files you vouch for.",
        ),
    ] = False,
    tensorboard: Annotated[
        bool,
        typer.Option(
            "--tensorboard",
            help="Also log training to TensorBoard, in OUT/tensorboard "
            "(view with: tensorboard --logdir OUT/tensorboard).",
        ),
    ] = False,
) -> None:
    """Train a flat deep RL baseline (PPO or DQN) and evaluate it on a sweep's maps.

    Trains on random maps of the thesis's settings, printing progress and saving checkpoints
    in --out, then plays every map and seed of the sweep (--like RUN, or the options) and
    writes trials.parquet in the sweep's columns, for 'modarb report RUN --baseline OUT'.

    **Examples**

    * `modarb baseline --algo ppo --out runs/ppo --like runs/reproduce/standard/run`
    """
    try:
        from modarb.baselines.deep import (
            BaselineConfig,
            BaselinesUnavailable,
            evaluate_baseline,
            load_baseline_manifest,
            require_sb3,
            require_tensorboard,
            train_baseline,
        )

        require_sb3()
        if tensorboard:
            require_tensorboard()
    except ImportError as exc:
        fail(str(exc))
    flags = {
        "algo": "--algo",
        "timesteps": "--timesteps",
        "name": "--name",
        "seed": "--train-seed",
        "train_p_obstacle": "--train-p-obstacle",
        "train_p_chase": "--train-p-chase",
        "checkpoint_every": "--checkpoint-every",
        "progress_every": "--progress-every",
        "maps": "--maps",
        "max_steps": "--max-steps",
        "policy": "--eval-policy",
    }
    from dataclasses import replace

    from modarb.baselines.deep import EVAL_POLICIES, TRAIN_WORLD
    from modarb.experiments import parse_grid

    try:
        if like is not None and not (like / "manifest.json").is_file():
            raise ValueError(f"--like: {str(like)!r} is not a sweep run folder (no manifest.json)")
        sweep_cfg = _eval_sweep(like, maps, p_obstacle, p_chase, seed, max_steps)
        trained = (out / "manifest.json").is_file()
        if trained:
            found = load_baseline_manifest(out)
            for key, value in (("algo", algo), ("timesteps", timesteps), ("name", name)):
                if value is not None and found["config"].get(key) != value:
                    raise ValueError(
                        f"{flags[key]}: {out} holds a baseline trained with {key} "
                        f"{found['config'].get(key)!r}; use a new --out to train another"
                    )
        else:
            try:
                train_world = replace(TRAIN_WORLD, max_steps=train_max_steps)
            except ValueError as exc:
                raise ValueError(f"--train-max-steps: {exc}") from None
            config = BaselineConfig(
                algo=algo or "ppo",
                timesteps=300_000 if timesteps is None else timesteps,
                name=name,
                seed=train_seed,
                train_p_obstacle=parse_grid(train_p_obstacle, "--train-p-obstacle"),
                train_p_chase=parse_grid(train_p_chase, "--train-p-chase"),
                world=train_world,
                checkpoint_every=checkpoint_every,
                progress_every=progress_every,
            )
        will_be = found["config"].get("algo") if trained else config.algo
        if eval_policy is not None and eval_policy not in EVAL_POLICIES:
            raise ValueError(
                f"--eval-policy must be one of {', '.join(EVAL_POLICIES)}, got {eval_policy!r}"
            )
        if eval_policy == "sample" and will_be == "dqn":
            raise ValueError("--eval-policy 'sample' needs a stochastic policy (ppo); use 'greedy'")
    except ValueError as exc:
        fail(with_flag(str(exc), flags))
    try:
        if not trained:
            typer.echo(
                f"training {config.algo} for {config.timesteps} env steps on random maps "
                f"(p_obstacle {train_p_obstacle}, p_chase {train_p_chase}) into {out}",
                err=True,
            )

            def show(p) -> None:
                eta = (p.total - p.timesteps) * p.elapsed / max(p.timesteps, 1)
                line = (
                    f"  {p.timesteps}/{p.total} steps, {p.elapsed:.0f} s, {p.episodes} episodes; "
                    f"last 200: success {100 * p.recent_success:.1f}%, cum_reward "
                    f"{p.recent_reward:.1f}, length {p.recent_length:.1f}"
                )
                if p.timesteps < p.total:
                    line += f"; about {eta:.0f} s left"
                if p.checkpoint is not None:
                    line += f"; checkpoint {p.checkpoint.name}"
                typer.echo(line, err=True)

            train_baseline(config, out, progress=show, tensorboard=tensorboard)
            from modarb.analysis.curves import baseline_curve, write_curve_figure
            from modarb.baselines.deep import CURVES

            write_curve_figure(
                baseline_curve(out),
                out / CURVES,
                f"{config.label} training: the last 200 episodes at each progress report",
            )
            typer.echo(f"wrote {out / CURVES} (learning curve of progress.csv)", err=True)
        else:
            if tensorboard:
                fail("--tensorboard logs training; --out holds a trained baseline already")
            typer.echo(f"{out} holds a trained baseline; evaluating it", err=True)
        typer.echo(
            f"evaluating on {sweep_cfg.n_settings} settings x {sweep_cfg.maps} maps "
            f"(sweep seed {sweep_cfg.seed})",
            err=True,
        )
        path = evaluate_baseline(
            out,
            sweep_cfg,
            policy=eval_policy,
            trust=trust,
            progress=lambda d, n: typer.echo(f"  {d}/{n} trials", err=True),
        )
    except BaselinesUnavailable as exc:
        fail(str(exc))
    except ValueError as exc:
        fail(str(exc))
    except KeyboardInterrupt:
        typer.echo(f"interrupted: checkpoints so far are in {out / 'checkpoints'}", err=True)
        raise typer.Exit(code=130) from None
    typer.echo(f"wrote {path}")
