"""``modarb demos``: record demonstrations of an arbitrator, a plugin or a deep baseline."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated

import typer

from modarb.cli._common import (
    ArbitratorOpt,
    LayoutOpt,
    PChaseOpt,
    PObsOpt,
    RulesOpt,
    SizeOpt,
    app,
    fail,
    read_layout,
    rules_name,
)

PANEL = "Demonstrations"
BATCH = 2000
"""Episodes the engine records between two writes of the file."""
MAX_EPISODES = 10_000_000


def parse_class_weights(text: str | None) -> dict[str, float] | None:
    """``"prize=1,obstacle=2,predator=0.5"`` as a mapping (``ValueError`` naming the item)."""
    if text is None:
        return None
    out: dict[str, float] = {}
    for item in (t.strip() for t in text.split(",")):
        if not item:
            continue
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise ValueError(f"class-weights: {item!r} is not CLASS=WEIGHT (e.g. prize=1,obstacle=2)")
        try:
            out[name.strip()] = float(value)
        except ValueError:
            raise ValueError(f"class-weights: {value.strip()!r} of {name.strip()} is not a number") from None
    return out


@app.command(rich_help_panel=PANEL)
def demos(
    out: Annotated[Path, typer.Option("--out", help="Demonstrations file to write (.parquet).")],
    episodes: Annotated[int, typer.Option("--episodes", help="Episodes to record.")] = 100,
    seed: Annotated[
        int,
        typer.Option("--seed", help="Episode k plays map seed SEED + k (as 'modarb replay --seed')."),
    ] = 0,
    modules: Annotated[
        Path | None,
        typer.Option("--modules", help="Modules file (default: train the defaults first)."),
    ] = None,
    arbitrator: ArbitratorOpt = "combination",
    class_weights: Annotated[
        str | None,
        typer.Option(
            "--class-weights",
            help="Per-class weights on the Q values, e.g. prize=1,obstacle=2,predator=0.5 "
            "(classes left out keep 1).",
        ),
    ] = None,
    tau: Annotated[
        float | None,
        typer.Option("--tau", help="Arbitrator temperature (default: the arbitrator's; 0 greedy)."),
    ] = None,
    size: SizeOpt = 9,
    p_obstacle: PObsOpt = 0.2,
    p_chase: PChaseOpt = 0.5,
    max_steps: Annotated[int, typer.Option("--max-steps", help="Step limit of a trial.")] = 1000,
    layout: LayoutOpt = None,
    rules: RulesOpt = "standard",
    plugin: Annotated[
        str | None,
        typer.Option("--plugin", help="Comma list of modules or .py files that register arbitrators."),
    ] = None,
    baseline: Annotated[
        Path | None,
        typer.Option(
            "--baseline",
            help="A 'modarb baseline' run folder: record its trained model instead of an "
            "arbitrator (needs the baselines extra).",
        ),
    ] = None,
    baseline_policy: Annotated[
        str, typer.Option("--baseline-policy", help="greedy or sample (PPO's distribution).")
    ] = "greedy",
    append: Annotated[
        bool,
        typer.Option("--append", help="Add to an existing file (its episode k still plays SEED + k)."),
    ] = False,
    overwrite: Annotated[
        bool, typer.Option("--overwrite", help="Replace an existing file.")
    ] = False,
) -> None:
    """Record demonstrations: one row per decision in the layout of docs/demos.md, written
    atomically after each batch of finished episodes. Built-in arbitrators (and plugins with
    a compiled decision) are recorded by the compiled engine; other plugins and deep
    baselines play the Gymnasium env.

    **Examples**

    * `modarb demos --modules modules.npz --class-weights prize=1,obstacle=2,predator=0.5 --episodes 300 --out d.parquet`
    * `modarb demos --arbitrator voting --episodes 1000 --p-chase 0.8 --out voting.parquet`
    * `modarb demos --baseline runs/ppo --episodes 100 --out ppo.parquet`
    """
    from modarb.demos import DemoWriter, DemosError

    text = read_layout(layout)
    try:
        if episodes < 1 or episodes > MAX_EPISODES:
            raise ValueError(f"episodes must be an integer in 1..{MAX_EPISODES:,}, got {episodes}")
        if append and overwrite:
            raise ValueError("append and --overwrite exclude each other")
        if out.exists() and not (append or overwrite):
            raise ValueError(f"out {out} exists: pass --append to add to it or --overwrite")
        if out.suffix != ".parquet":
            raise ValueError(f"out must be a .parquet file, got {out}")
        weights = parse_class_weights(class_weights)
        if plugin is not None:
            from modarb.arbitration import load_plugins

            load_plugins([p for p in plugin.split(",") if p.strip()])
        from modarb.arbitration import get_arbitrator
        from modarb.domain.config import WorldConfig
        from modarb.domain.layout import parse_layout

        world = WorldConfig(
            size=parse_layout(text).size if text else size,
            p_obstacle=p_obstacle,
            p_chase=p_chase,
            max_steps=max_steps,
            rules=rules_name(rules),
        )
        fixed = parse_layout(text, size=world.size) if text else None
        if fixed is None:
            world.require_random_maps()
        from modarb.domain.rng import MAX_SEED, check_seed

        check_seed(seed)
        if seed + episodes - 1 > MAX_SEED:
            raise ValueError(f"seed + episodes - 1 must be at most 2**63 - 1, got seed {seed}")
        arb = None if baseline is not None else get_arbitrator(arbitrator)
        ms = None
        act = None
        if baseline is not None:
            act = _load_baseline(baseline, baseline_policy, world.size)
        if baseline is None:
            if modules is not None:
                from modarb.modules import load_modules

                ms = load_modules(modules)
            else:
                from modarb.modules import train_modules

                typer.echo("training modules with the defaults", err=True)
                ms = train_modules()
            from modarb.modules.artifact import check_class_weights

            check_class_weights(weights, ms.names)
            if arb is not None:
                arb.tau(tau)
        writer = DemoWriter(out, flush_seconds=0.0, overwrite=overwrite)
    except (ValueError, DemosError, ImportError) as exc:
        fail(_option_message(str(exc), out))
    # Episode k of the file plays seed SEED + k, appended ones too (numbered after the old).
    first = seed + writer.existing
    try:
        if first + episodes - 1 > MAX_SEED:
            raise ValueError(
                f"seed + episodes - 1 must be at most 2**63 - 1 (appended episodes continue "
                f"at seed {seed} + {writer.existing}), got seed {seed}"
            )
        _refuse_repeats(writer, out, world, fixed, first, episodes, arb, act, tau, weights, ms)
    except ValueError as exc:
        writer.close()
        fail(_option_message(str(exc), out))
    t0 = time.perf_counter()
    try:
        with writer:
            if baseline is not None:
                _record_baseline(writer, act, world, text, first, episodes)
            elif _engine_can_play(arb, ms):
                _record_engine(writer, ms, arb.name, world, fixed, first, episodes, tau, weights)
            else:
                _record_agent(writer, ms, arb, world, text, first, episodes, tau, weights)
    except KeyboardInterrupt:
        typer.echo(
            f"interrupted: {writer.written - writer.existing} finished episodes are in {out}",
            err=True,
        )
        raise typer.Exit(130) from None
    except ValueError as exc:
        fail(str(exc))
    seconds = time.perf_counter() - t0
    from modarb.demos import load_demos

    summary = load_demos(out).summary()
    new = writer.written - writer.existing
    typer.echo(
        f"wrote {out}: {new} episodes recorded in {seconds:.1f} s ({summary['episodes']} "
        f"episodes, {summary['decisions']:,} decisions in the file; success "
        f"{summary['success']}, captured {summary['captured']}, truncated {summary['truncated']})"
    )


OPTIONS = frozenset(
    "out episodes seed modules arbitrator class_weights tau size p_obstacle p_chase max_steps "
    "layout rules plugin baseline baseline_policy append overwrite".split()
)
"""The options of ``modarb demos``: an error whose first word is one names it as ``--NAME``."""


def _option_message(message: str, out: Path) -> str:
    """``message`` with its first word as the option it names (``p_chase must ...`` ->
    ``--p-chase must ...``); a message that names no option (the file's, a plugin's) as is."""
    head, _, rest = message.partition(" ")
    name = head.rstrip(":").replace("-", "_")
    if message.startswith(str(out)) or name not in OPTIONS:
        return message
    return f"--{head.replace('_', '-')} {rest}"


def _load_baseline(folder: Path, policy: str, size: int):
    """The baseline's ``(name, act)``; its errors name ``--baseline`` or ``--baseline-policy``."""
    from modarb.baselines.deep import baseline_policy as load_policy

    try:
        return load_policy(folder, policy, size=size)
    except ValueError as exc:
        message = str(exc)
        head, _, rest = message.partition(" ")
        if head == "policy":
            raise ValueError(f"baseline_policy {rest}") from None
        if head.replace("-", "_") in OPTIONS:
            raise
        raise ValueError(f"baseline: {message}") from None


def _refuse_repeats(writer, out, world, fixed, first, episodes, arb, act, tau, weights, ms) -> None:
    """Refuse to append an episode the file already holds: the same seed played by the same
    policy in the same world (an arbitrator's and a baseline's episode is a function of
    them). Only a ``--seed`` other than the first recording's can lead there."""
    if not writer.existing_settings:
        return
    from modarb.demos.format import EpisodeSettings

    if act is not None:
        new = EpisodeSettings("baseline", act[0], first, world, agent_seed=first,
                              layout=None if fixed is None else fixed.to_text())  # fmt: skip
    else:
        new = EpisodeSettings(
            "arbitrator" if arb.builtin else "plugin", arb.name, first, world, agent_seed=first,
            layout=None if fixed is None else fixed.to_text(), tau=arb.tau(tau),
            class_weights={k: float(v) for k, v in weights.items()} if weights else None,
            modules=ms.checksum,
        )  # fmt: skip
    same = {k: v for k, v in new.row().items() if k not in ("seed", "agent_seed")}
    for k, old in enumerate(writer.existing_settings):
        if first <= old.seed < first + episodes:
            row = old.row()
            if all(row[key] == value for key, value in same.items()):
                raise ValueError(
                    f"{out}: episode {k} already plays seed {old.seed} with these settings; "
                    f"appended episodes play seed --seed + their number ({first}.."
                    f"{first + episodes - 1}), so append with the --seed of the first recording"
                )


def _engine_can_play(arb, ms) -> bool:
    from modarb.engine.rollout import thesis_classes

    if not arb.compiled:
        return False
    try:
        thesis_classes(ms)
    except ValueError:
        return False
    return True


def _progress(done: int, total: int, t0: float) -> None:
    typer.echo(f"  {done}/{total} episodes ({time.perf_counter() - t0:.1f} s)", err=True)


def _record_engine(writer, ms, name, world, fixed, seed, episodes, tau, weights) -> None:
    import numpy as np

    from modarb.engine.demos import record_demos_table

    t0 = time.perf_counter()
    for lo in range(0, episodes, BATCH):
        seeds = np.arange(seed + lo, seed + min(lo + BATCH, episodes), dtype=np.int64)
        table = record_demos_table(
            ms, name, seeds, p_obstacle=None if fixed is not None else world.p_obstacle,
            p_chase=world.p_chase, world=world, tau=tau, class_weights=weights, layout=fixed,
        )  # fmt: skip
        writer.add_table(table)
        if episodes > BATCH:
            _progress(lo + len(seeds), episodes, t0)


def _record_agent(writer, ms, arb, world, text, seed, episodes, tau, weights) -> None:
    from modarb.arbitration.agent import ModularAgent
    from modarb.demos.wrapper import RecordDemos, record_policy
    from modarb.env import PredatorPrizeEnv

    name = world.rules.name
    agent = ModularAgent(ms, arb.name, tau=tau, rules=name if name != "custom" else "standard",
                         class_weights=weights)  # fmt: skip
    env = PredatorPrizeEnv(world=world)
    rec = RecordDemos(
        env, writer, source="arbitrator" if arb.builtin else "plugin", policy=arb.name,
        agent_seed=lambda s: s, tau=agent.tau, class_weights=weights or None,
        modules=ms.checksum,
    )  # fmt: skip
    options = {"layout": text} if text else None
    t0 = time.perf_counter()
    every = max(1, episodes // 10)
    for k in range(episodes):
        s = seed + k
        agent.reset(s)
        obs, _ = rec.reset(seed=s, options=options)
        while True:
            obs, _, terminated, truncated, _ = rec.step(agent.act(obs))
            if terminated or truncated:
                break
        if episodes >= 100 and (k + 1) % every == 0:
            _progress(k + 1, episodes, t0)


def _record_baseline(writer, policy, world, text, seed, episodes) -> None:
    import numpy as np

    from modarb.demos.wrapper import RecordDemos
    from modarb.env import PredatorPrizeEnv

    name, act = policy
    env = PredatorPrizeEnv(world=world)
    rec = RecordDemos(env, writer, source="baseline", policy=name, agent_seed=lambda s: s)
    options = {"layout": text} if text else None
    for k in range(episodes):
        s = seed + k
        rng = np.random.default_rng(np.random.SeedSequence(s, spawn_key=(1,)))
        obs, _ = rec.reset(seed=s, options=options)
        while True:
            obs, _, terminated, truncated, _ = rec.step(act(obs, rng))
            if terminated or truncated:
                break
