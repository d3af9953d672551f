"""modarb's command line: thin wrappers that parse options, call the library and print."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from modarb._version import __version__

app = typer.Typer(
    name="modarb",
    help="Modular reinforcement learning on the predator-prize grid world.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    # Help texts are Markdown: a docstring's paragraphs are rewrapped to the terminal.
    rich_markup_mode="markdown",
)


def _fail(message: str) -> None:
    """Print a one-line error and exit with code 2."""
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(code=2)


def _interrupted_code(exc: KeyboardInterrupt) -> int:
    """Exit code of an interrupted sweep: 130 for Ctrl-C, 143 for SIGTERM (128 + signal)."""
    from modarb.experiments import SweepTerminated

    return 143 if isinstance(exc, SweepTerminated) else 130


def _version(value: bool) -> None:
    if value:
        typer.echo(f"modarb {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool,
        typer.Option(
            "--version", callback=_version, is_eager=True, help="Print the version and exit."
        ),
    ] = False,
) -> None:
    """Modular reinforcement learning on the predator-prize grid world."""


def _read_layout(path: Path | None) -> str | None:
    if path is None:
        return None
    try:
        return path.read_text()
    except OSError as exc:
        _fail(f"--layout: cannot read {path}: {exc.strerror}")
    return None


def _make_env(
    size: int,
    p_obstacle: float,
    p_chase: float,
    max_steps: int,
    layout: str | None,
    rules: str = "standard",
):
    from modarb.domain.layout import parse_layout
    from modarb.env import PredatorPrizeEnv

    if layout is not None:
        size = parse_layout(layout).size
    return PredatorPrizeEnv(
        size=size,
        p_obstacle=p_obstacle,
        p_chase=p_chase,
        max_steps=max_steps,
        render_mode="ansi",
        rules=_rules_name(rules),
    )


def _rules_name(rules: str) -> str:
    """``rules`` if it names a rule set, else a ValueError listing the choices."""
    from modarb.domain.rules import RULE_SETS

    if rules not in RULE_SETS:
        raise ValueError(f"--rules must be one of {', '.join(RULE_SETS)}; got {rules!r}")
    return rules


SeedOpt = Annotated[int, typer.Option("--seed", help="Seed of the map and the predator.")]
SizeOpt = Annotated[int, typer.Option("--size", help="Side m of the m x m grid (>= 3).")]
PObsOpt = Annotated[float, typer.Option("--p-obstacle", help="Obstacle probability per cell.")]
PChaseOpt = Annotated[float, typer.Option("--p-chase", help="Probability the predator chases.")]
RulesOpt = Annotated[
    str,
    typer.Option(
        "--rules",
        help="Rule set: 'standard' (the thesis's text) or 'original' (the rules its "
        "experiment ran: same-cell capture, scored capture step, two-draw maps, one more "
        "step, predator seen within 3, coin-flip ties; docs/domain.md).",
    ),
]
LayoutOpt = Annotated[
    Path | None,
    typer.Option(
        "--layout",
        help="Text file with a fixed map: . empty, A agent, X predator, * prize, # obstacle.",
    ),
]


@app.command()
def show(
    seed: SeedOpt = 0,
    size: SizeOpt = 9,
    p_obstacle: PObsOpt = 0.2,
    p_chase: PChaseOpt = 1.0,
    layout: LayoutOpt = None,
    rules: RulesOpt = "standard",
) -> None:
    """Print a map: a random one from --seed, or the one in --layout."""
    text = _read_layout(layout)
    try:
        env = _make_env(size, p_obstacle, p_chase, 1000, text, rules)
        _, info = env.reset(seed=seed, options={"layout": text} if text else None)
    except ValueError as exc:
        _fail(str(exc))
    typer.echo(env.render(), nl=False)
    typer.echo(
        f"{info['n_prizes']} prizes, {int(env.trial_arrays[2].sum())} obstacles; "
        f"A agent, X predator, * prize, # obstacle"
    )


@app.command()
def play(
    seed: SeedOpt = 0,
    size: SizeOpt = 9,
    p_obstacle: PObsOpt = 0.2,
    p_chase: PChaseOpt = 1.0,
    layout: LayoutOpt = None,
    max_steps: Annotated[int, typer.Option("--max-steps", help="Step limit of the trial.")] = 1000,
    modules: Annotated[
        Path | None,
        typer.Option(
            "--modules", help="Modules file from 'modarb train'; without it a random agent plays."
        ),
    ] = None,
    arbitrator: Annotated[
        str, typer.Option("--arbitrator", help="Arbitrator of the modular agent.")
    ] = "combination",
    frames: Annotated[
        bool, typer.Option("--frames/--summary", help="Print every frame, or only the summary.")
    ] = True,
    explain: Annotated[
        bool, typer.Option("--explain", help="Print what each module instance argued.")
    ] = False,
    rules: RulesOpt = "standard",
) -> None:
    """Play one episode and print its frames and summary."""
    import numpy as np

    text = _read_layout(layout)
    try:
        env = _make_env(size, p_obstacle, p_chase, max_steps, text, rules)
        obs, info = env.reset(seed=seed, options={"layout": text} if text else None)
        agent = None
        if modules is not None:
            from modarb.arbitration.agent import ModularAgent
            from modarb.modules.artifact import load_modules

            agent = ModularAgent(
                load_modules(modules), arbitrator=arbitrator, seed=seed, rules=rules
            )
    except ValueError as exc:
        _fail(str(exc))
    rng = np.random.default_rng(seed)
    names = ("Up", "Down", "Left", "Right")
    total = 0.0
    if frames:
        typer.echo(f"step 0\n{env.render()}")
    while True:
        if agent is not None:
            if explain:
                typer.echo(agent.explain(obs).format())
            action = agent.act(obs)
        else:
            action = int(rng.integers(4))
        obs, reward, terminated, truncated, info = env.step(action)
        total += reward
        if frames:
            typer.echo(f"step {info['steps']}: {names[action]}, reward {reward:+g}\n{env.render()}")
        if terminated or truncated:
            break
    outcome = "success" if info["success"] else ("captured" if info["captured"] else "truncated")
    typer.echo(
        f"{outcome} after {info['steps']} steps: cum_reward {total:+g}, collected "
        f"{info['collected']}/{info['n_prizes']}, obstacle hits {info['obstacle_hits']}"
    )


@app.command()
def train(
    out: Annotated[Path, typer.Option("--out", help="Modules file to write (.npz).")] = Path(
        "modules.npz"
    ),
    size: Annotated[
        int | None,
        typer.Option("--size", help="Side m of the training world (default 9; original: 10)."),
    ] = None,
    seed: Annotated[int, typer.Option("--seed", help="Root seed of training.")] = 0,
    episodes: Annotated[
        int | None,
        typer.Option(
            "--episodes",
            help="Episodes per (agent, object) placement (default 10; original: 100 / 10 / 20 "
            "per class, which a given number replaces for all three).",
        ),
    ] = None,
    lam: Annotated[
        float | None, typer.Option("--lambda", help="Trace decay lambda (default 0.8).")
    ] = None,
    max_episode_steps: Annotated[
        int | None,
        typer.Option("--max-episode-steps", help="Step cap of a training episode (default 40)."),
    ] = None,
    schedule: Annotated[
        str | None,
        typer.Option(
            "--schedule", help="Annealing counter: 'global' (default) or 'per-placement'."
        ),
    ] = None,
    rules: Annotated[
        str,
        typer.Option(
            "--rules",
            help="'standard': modarb's trainer with the options above; 'original': the "
            "thesis experiment's own training procedure and module classes (vision 9 / 9 / 3, "
            "gamma 0.7 / 0 / 0), which fix lambda, the step cap and the schedule.",
        ),
    ] = "standard",
) -> None:
    """Train the prize, obstacle and predator module classes with SARSA(lambda)."""
    from modarb.modules import THESIS_CLASSES, TrainConfig, train_modules
    from modarb.modules.classes import ORIGINAL_CLASSES
    from modarb.modules.training import PROCEDURES, check_class

    if rules not in PROCEDURES:
        _fail(f"--rules must be one of {', '.join(PROCEDURES)}, got {rules!r}")
    classes = THESIS_CLASSES
    try:
        if rules == "original":
            for flag, value in (
                ("--lambda", lam),
                ("--max-episode-steps", max_episode_steps),
                ("--schedule", schedule),
            ):
                if value is not None:
                    _fail(f"{flag} does not apply to --rules original, which fixes it per class")
            classes = ORIGINAL_CLASSES
            extra: dict[str, Any] = {} if size is None else {"size": size}
            if episodes is not None:
                if episodes < 1:
                    _fail(f"--episodes must be an integer >= 1, got {episodes}")
                extra["original_episodes"] = (episodes,) * 3
            config = TrainConfig.original(seed=seed, **extra)
            budget = "/".join(str(n) for n in config.original_episodes)
            what = f"by the original procedure, {budget} episodes per placement"
        else:
            config = TrainConfig(
                size=9 if size is None else size,
                episodes=10 if episodes is None else episodes,
                lam=0.8 if lam is None else lam,
                max_episode_steps=40 if max_episode_steps is None else max_episode_steps,
                schedule="global" if schedule is None else schedule,
                seed=seed,
            )
            what = (
                f"on a {config.size} x {config.size} world, {config.episodes} episodes per "
                f"placement ({config.size**4} placements), lambda {config.lam:g}"
            )
        for cls in classes:  # classes and config together, before anything is trained
            check_class(cls, config)
    except ValueError as exc:
        _fail(_with_flag(str(exc), _TRAIN_FLAGS))
    _check_writable(out)
    typer.echo(f"training 3 module classes {what}", err=True)

    def report(name: str, seconds: float) -> None:
        typer.echo(f"  {name:<9} trained in {seconds:6.2f} s", err=True)

    modules = train_modules(classes, config=config, on_class=report)
    path = modules.save(out)
    typer.echo(f"wrote {path} (checksum {modules.checksum[:12]})")


@app.command("import-original")
def import_original(
    folder: Annotated[
        Path | None,
        typer.Argument(
            help="Folder holding Q1.txt, Q2.txt and Q3.txt in the original text format "
            "(default: the copies packaged with modarb)."
        ),
    ] = None,
    out: Annotated[Path, typer.Option("--out", help="Modules file to write (.npz).")] = Path(
        "modules-original.npz"
    ),
) -> None:
    """Import the thesis's original trained Q tables (prize, obstacle, predator) into a modules file."""  # noqa: E501
    from modarb.modules.original import import_original as run_import

    try:
        modules = run_import(folder)
    except ValueError as exc:
        _fail(str(exc))
    _check_writable(out)
    path = modules.save(out)
    source = "the packaged copies" if folder is None else str(folder)
    typer.echo(
        f"imported {', '.join(modules.names)} from {source} (table size {modules.size}, "
        f"vision {', '.join(str(c.vision) for c in modules.classes)})",
        err=True,
    )
    typer.echo(f"wrote {path} (checksum {modules.checksum[:12]})")


@app.command("plot-qvalues")
def plot_qvalues(
    modules: Annotated[Path, typer.Argument(help="Modules file from 'modarb train'.")],
    out: Annotated[Path, typer.Option("--out", help="PNG file to write.")] = Path("qvalues.png"),
) -> None:
    """Draw each class's greedy action, weight and Q-values by relative position."""
    from modarb.analysis.qvalues import plot_qvalues as draw
    from modarb.modules import load_modules

    try:
        ms = load_modules(modules)
    except ValueError as exc:
        _fail(str(exc))
    _check_writable(out)
    typer.echo(f"wrote {draw(ms, out)}")


@app.command()
def bench(
    json_out: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    modules: Annotated[
        Path | None,
        typer.Option("--modules", help="Modules file (default: train the defaults first)."),
    ] = None,
    repeats: Annotated[int, typer.Option("--repeats", help="Timed runs per figure.")] = 3,
    maps: Annotated[int, typer.Option("--maps", help="Maps per setting.")] = 300,
) -> None:
    """Measure the engine: agent-steps/s per arbitrator, the thesis experiment's wall time and the cost per step against the number of objects."""  # noqa: E501
    import json

    from modarb.engine.bench import run_benchmark
    from modarb.modules import load_modules, train_modules

    try:
        ms = load_modules(modules) if modules is not None else train_modules()
        if repeats < 1 or maps < 1:
            raise ValueError("--repeats and --maps must be >= 1")
        from modarb.experiments.config import MAX_TRIALS

        if 121 * maps > MAX_TRIALS:
            raise ValueError(f"--maps must be at most {MAX_TRIALS // 121:,} (121 settings each)")
    except ValueError as exc:
        _fail(str(exc))

    def say(msg: str) -> None:
        if not json_out:
            typer.echo(msg)
        else:
            typer.echo(msg, err=True)

    result = run_benchmark(ms, repeats=repeats, maps=maps, log=say)
    if json_out:
        typer.echo(json.dumps(result, indent=2))


_TRAIN_FLAGS = {
    "size": "--size",
    "episodes": "--episodes",
    "original_episodes": "--episodes",
    "lam": "--lambda",
    "max_episode_steps": "--max-episode-steps",
    "schedule": "--schedule",
    "seed": "--seed",
}


def _with_flag(message: str, flags: dict[str, str]) -> str:
    """Prefix a library message that starts with a field name with the option that set it."""
    for field, flag in flags.items():
        if message.startswith(f"{field} ") or message.startswith(f"{field}:"):
            return f"{flag}: {message}"
    return message


def _plain_table(header: list[str], rows: list[list[str]]) -> str:
    """Columns padded to their widest cell, for the terminal."""
    cells = [header, *rows]
    widths = [max(len(str(r[i])) for r in cells) for i in range(len(header))]
    lines = ["  ".join(str(c).ljust(w) for c, w in zip(r, widths, strict=True)) for r in cells]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(line.rstrip() for line in lines)


def _check_writable(path: Path) -> None:
    """Fail (exit 2) unless ``path`` can be created or replaced."""
    import os

    parent = path.parent if str(path.parent) else Path(".")
    if path.is_dir():
        _fail(f"{path} is a folder, expected a file name")
    if parent.exists() and not os.access(parent, os.W_OK):
        _fail(f"cannot write to {parent}: permission denied")
    if not parent.exists():
        try:
            parent.mkdir(parents=True)
        except OSError as exc:
            _fail(f"cannot create {parent}: {exc.strerror}")
    _probe_folder(parent)


def _probe_folder(folder: Path) -> None:
    """Fail (exit 2) unless a file can really be created in ``folder`` (permission bits do
    not tell, e.g. for root or on special file systems)."""
    import tempfile

    try:
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".modarb-probe-"):
            pass
    except OSError as exc:
        _fail(f"cannot write to {folder}: {exc.strerror or exc}")


def _check_out_folder(folder: Path) -> None:
    """Fail (exit 2) unless ``folder`` is, or can be made, a writable folder."""
    if folder.exists() and not folder.is_dir():
        _fail(f"--out: {folder} exists and is not a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        _fail(f"--out: cannot create {folder}: {exc.strerror or exc}")
    _probe_folder(folder)


# --- analysis commands ---
@app.command()
def reproduce(
    out: Annotated[
        Path,
        typer.Option(
            "--out",
            help="Folder for original/, trained/, standard/ (modules and run folders), "
            "ablation.csv, voting.csv and the overview report (an existing one is reused or "
            "resumed).",
        ),
    ] = Path("runs/reproduce"),
    maps: Annotated[
        int,
        typer.Option("--maps", help="Random maps per (p_obstacle, p_chase) setting (thesis: 300)."),
    ] = 300,
    workers: Annotated[
        int | None,
        typer.Option(
            "--workers",
            help="Local worker processes of the sweep [default: 1; the engine "
            "already uses every core].",
        ),
    ] = None,
    seed: Annotated[int, typer.Option("--seed", help="Root seed of the sweep's maps.")] = 0,
    train_seed: Annotated[
        int,
        typer.Option(
            "--train-seed",
            help="Seed of module training (results vary between training seeds; "
            "see docs/modules.md).",
        ),
    ] = 0,
    p_obstacle: Annotated[
        str | None,
        typer.Option(
            "--p-obstacle",
            help="Override the p_obstacle grid (grid text, e.g. 0,0.5; for quick checks).",
        ),
    ] = None,
    p_chase: Annotated[
        str | None,
        typer.Option(
            "--p-chase",
            help="Override the p_chase grid on the thesis's axis (e.g. 0.5,1.0); the original "
            "runs play it minus 0.5, the chase probability their loop ran.",
        ),
    ] = None,
    with_baseline: Annotated[
        list[Path] | None,
        typer.Option(
            "--with-baseline",
            help="Baseline run folder from 'modarb baseline', evaluated on the standard run's "
            "maps, shown beside the arbitrators with a cost table (repeatable).",
        ),
    ] = None,
    ablation_maps: Annotated[
        int,
        typer.Option("--ablation-maps", help="Maps per ablation cell (0: no ablation)."),
    ] = 1000,
    trained_seeds: Annotated[
        int,
        typer.Option(
            "--trained-seeds",
            help="Training seeds of modules trained under the original procedure (0: none).",
        ),
    ] = 3,
) -> None:
    """Reproduce the thesis as it was run, then as its text reads.

    By default: the original Q tables (shipped in the package) under the original rules on
    the chase probabilities 0 .. 0.5 (the thesis's 0.5 .. 1.0), 300 maps, compared setting
    by setting with the published tables; modules trained by modarb under the original
    procedure (3 training seeds); today's rules as the text reads (modarb's own training);
    an ablation of each original rule; and the claims under both rule sets. Writes OUT/
    (original/, trained/, standard/, ablation.csv, voting.csv, report.md and report.html);
    an existing folder is reused or resumed.
    """
    from modarb.analysis.overview import ablation_rows, published_rows
    from modarb.analysis.report import format_headline
    from modarb.analysis.reproduce import reproduce as run_reproduction

    try:
        result = run_reproduction(
            out,
            maps=maps,
            workers=workers,
            seed=seed,
            progress=lambda line: typer.echo(line, err=True),
            p_obstacle=p_obstacle,
            p_chase=p_chase,
            train_seed=train_seed,
            baselines=list(with_baseline or []),
            ablation_maps=ablation_maps,
            trained_seeds=tuple(range(trained_seeds)),
        )
    except ValueError as exc:
        _fail(str(exc))
    except KeyboardInterrupt as exc:
        typer.echo(
            f"interrupted: finished chunks are stored in {out}; run the same command again "
            f"to resume",
            err=True,
        )
        raise typer.Exit(code=_interrupted_code(exc)) from None
    typer.echo(f"original run: {result.run_dir}")
    if result.standard_run_dir is not None:
        typer.echo(f"standard run: {result.standard_run_dir}")
    typer.echo(f"report:       {result.report} and {result.report_html}")
    typer.echo("")
    typer.echo("The thesis as it was run (original rules, original Q tables):")
    typer.echo(format_headline(result.headline))
    typer.echo("")
    typer.echo("Settings that differ from the published tables (Fisher exact, two-sided):")
    typer.echo(_plain_table(
        ["modules", "arbitrator", "settings", "differ at 5%", "after Holm", "by chance"],
        published_rows(result.published),
    ))  # fmt: skip
    if result.ablation:
        typer.echo("")
        typer.echo(
            "Each original rule switched back to the text alone (paired, headline settings):"
        )
        rows = [
            [r[0].split(":")[0], r[1], r[2], r[3], r[4]] for r in ablation_rows(result.ablation)
        ]
        header = ["difference", "arbitrator", "base success", "change in success", "in cum_reward"]
        typer.echo(_plain_table(header, rows))
    typer.echo("")
    typer.echo("The thesis's claims (verdicts of the paired tests):")
    names = list(result.claims)
    keys = sorted({k for rows in result.claims.values() for k, _, _ in rows})
    verdict = {n: {k: v for k, _, v in rows} for n, rows in result.claims.items()}
    typer.echo(_plain_table(
        ["claim", *names], [[f"({k})", *(verdict[n].get(k, "-") for n in names)] for k in keys]
    ))  # fmt: skip
    if result.standard_headline is not None:
        typer.echo("")
        typer.echo("Today's rules as the text reads (modarb's training):")
        typer.echo(format_headline(result.standard_headline))


@app.command()
def plot(
    run: Annotated[Path, typer.Argument(help="Run folder of a finished sweep (runs/NAME).")],
) -> None:
    """Redraw a stored run's figures, summary and report (no trial is rerun)."""
    from modarb.analysis.figures import draw_all
    from modarb.analysis.report import write_report
    from modarb.analysis.summary import write_summary

    if (run / "manifest.json").is_file():
        _probe_folder(run)  # a read-only run folder: one line, before anything is drawn
    try:
        summary = write_summary(run)
        figures = draw_all(run)
        report = write_report(run)
    except ValueError as exc:
        _fail(str(exc))
    typer.echo(f"summary: {summary}")
    for path in figures:
        typer.echo(f"figure:  {path}")
    typer.echo(f"report:  {report} and {report.with_suffix('.html')}")


# --- end analysis commands ---


# --- baseline commands (deep RL beside the arbitrators; docs/baselines.md) ---
def _eval_sweep(like: Path | None, maps, p_obstacle, p_chase, seed, max_steps):
    """The sweep whose maps a baseline plays: a run folder's (--like), else the options'."""
    from dataclasses import replace

    from modarb.experiments import SweepConfig, load_manifest, parse_grid

    base = SweepConfig()
    if like is not None:
        cfg = dict(load_manifest(like).get("config", {}))
        keep = ("maps", "p_obstacle", "p_chase", "p_prize", "max_steps", "size", "seed")
        base = SweepConfig(**{k: cfg[k] for k in keep if k in cfg})
    given: dict[str, Any] = {"maps": maps, "seed": seed, "max_steps": max_steps}
    given = {k: v for k, v in given.items() if v is not None}
    if p_obstacle is not None:
        given["p_obstacle"] = parse_grid(p_obstacle, "--p-obstacle")
    if p_chase is not None:
        given["p_chase"] = parse_grid(p_chase, "--p-chase")
    return replace(base, **given)


@app.command()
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
    ] = "0:0.5:0.05",
    train_p_chase: Annotated[
        str, typer.Option("--train-p-chase", help="p_chase grid drawn from per training episode.")
    ] = "0.5:1.0:0.05",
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
) -> None:
    """Train a flat deep RL baseline (PPO or DQN) and evaluate it on a sweep's maps.

    Trains on random maps of the thesis's settings, printing progress and saving checkpoints
    in --out, then plays every map and seed of the sweep (--like RUN, or the options) and
    writes trials.parquet in the sweep's columns, for 'modarb report RUN --baseline OUT'.
    """
    try:
        from modarb.baselines.deep import (
            BaselineConfig,
            BaselinesUnavailable,
            evaluate_baseline,
            load_baseline_manifest,
            require_sb3,
            train_baseline,
        )

        require_sb3()
    except ImportError as exc:
        _fail(str(exc))
    flags = {
        "algo": "--algo",
        "timesteps": "--timesteps",
        "name": "--name",
        "seed": "--train-seed",
        "train_p_obstacle": "--train-p-obstacle",
        "train_p_chase": "--train-p-chase",
        "train_max_steps": "--train-max-steps",
        "checkpoint_every": "--checkpoint-every",
        "progress_every": "--progress-every",
        "maps": "--maps",
        "max_steps": "--max-steps",
        "policy": "--eval-policy",
    }
    from modarb.baselines.deep import EVAL_POLICIES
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
            config = BaselineConfig(
                algo=algo or "ppo",
                timesteps=300_000 if timesteps is None else timesteps,
                name=name,
                seed=train_seed,
                train_p_obstacle=parse_grid(train_p_obstacle, "--train-p-obstacle"),
                train_p_chase=parse_grid(train_p_chase, "--train-p-chase"),
                train_max_steps=train_max_steps,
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
        _fail(_with_flag(str(exc), flags))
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

            train_baseline(config, out, progress=show)
        else:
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
        _fail(str(exc))
    except ValueError as exc:
        _fail(str(exc))
    except KeyboardInterrupt:
        typer.echo(f"interrupted: checkpoints so far are in {out / 'checkpoints'}", err=True)
        raise typer.Exit(code=130) from None
    typer.echo(f"wrote {path}")


@app.command()
def report(
    run: Annotated[Path, typer.Argument(help="Run folder of a finished sweep (runs/NAME).")],
    with_baseline: Annotated[
        list[Path] | None,
        typer.Option(
            "--baseline",
            "--with-baseline",
            help="Baseline run folder from 'modarb baseline', evaluated on RUN's maps "
            "(repeatable).",
        ),
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option("--out", help="Folder for summary, figures and report (default: RUN)."),
    ] = None,
) -> None:
    """Write the summary, figures and report of a sweep run, with deep baselines beside the
    arbitrators and a cost table when --baseline is given (no trial is rerun)."""
    from modarb.analysis.figures import draw_run
    from modarb.analysis.report import write_report
    from modarb.analysis.summary import write_summary

    baselines = list(with_baseline or [])
    try:
        from modarb.analysis.joint import join_baselines
        from modarb.analysis.run import load_run

        joint = join_baselines(load_run(run), baselines)
        summary = write_summary(run, baselines, out)
        figures = draw_run(joint.combined, out)
        written = write_report(run, baselines=baselines, out_dir=out, redraw=False)
    except ValueError as exc:
        _fail(str(exc))
    typer.echo(f"summary: {summary}")
    for path in figures:
        typer.echo(f"figure:  {path}")
    typer.echo(f"report:  {written} and {written.with_suffix('.html')}")


# --- end baseline commands ---


# --- sweep command (experiments) ---
def _sweep_opt(flag: str, field: str, default: str | None = None):
    """A sweep option whose help is the SweepConfig field's docstring."""
    from modarb.experiments.config import field_docs

    text = field_docs().get(field, "")
    return typer.Option(flag, help=text if default is None else f"{text} [default: {default}]")


class _SweepDisplay:
    """Progress of a sweep on stderr: one updating line on a terminal, else a line a chunk."""

    def __init__(self) -> None:
        import sys

        self.tty = sys.stderr.isatty()
        self.width = 0
        self.last = None

    def __call__(self, p) -> None:
        self.last = p
        line = (
            f"sweep: {p.chunks_done}/{p.chunks_total} chunks, {p.trials_done}/"
            f"{p.trials_total} trials, {p.trials_per_second:,.0f} trials/s, "
            f"{p.elapsed:.1f} s"
        )
        if p.trials_per_second > 0 and p.trials_done < p.trials_total:
            line += f", about {(p.trials_total - p.trials_done) / p.trials_per_second:.0f} s left"
        if p.resumed_chunks:
            line += f" ({p.resumed_chunks} chunks from an earlier attempt)"
        if self.tty:
            typer.echo("\r" + line.ljust(self.width), err=True, nl=False)
            self.width = len(line)
        else:
            typer.echo(line, err=True)

    def close(self) -> None:
        if self.tty and self.width:
            typer.echo("", err=True)
            self.width = 0


@app.command()
def sweep(
    modules: Annotated[Path, typer.Option("--modules", help="Modules file from 'modarb train'.")],
    out: Annotated[
        Path,
        typer.Option(
            "--out", help="Run folder: new, or an earlier attempt at the same sweep (resumed)."
        ),
    ],
    config: Annotated[
        Path | None,
        typer.Option(
            "--config",
            help="TOML file of sweep fields (e.g. a run's config.toml); the options "
            "given here override it.",
        ),
    ] = None,
    arbitrators: Annotated[
        str | None, _sweep_opt("--arbitrators", "arbitrators", "combination,selection,voting")
    ] = None,
    plugin: Annotated[str | None, _sweep_opt("--plugin", "plugins")] = None,
    maps: Annotated[int | None, _sweep_opt("--maps", "maps", "300")] = None,
    p_obstacle: Annotated[
        str | None, _sweep_opt("--p-obstacle", "p_obstacle", "0:0.5:0.05")
    ] = None,
    p_chase: Annotated[str | None, _sweep_opt("--p-chase", "p_chase", "0.5:1.0:0.05")] = None,
    p_prize: Annotated[float | None, _sweep_opt("--p-prize", "p_prize", "0.2")] = None,
    max_steps: Annotated[int | None, _sweep_opt("--max-steps", "max_steps", "1000")] = None,
    size: Annotated[int | None, _sweep_opt("--size", "size", "9")] = None,
    seed: Annotated[int | None, _sweep_opt("--seed", "seed", "0")] = None,
    workers: Annotated[int | None, _sweep_opt("--workers", "workers")] = None,
    backend: Annotated[str | None, _sweep_opt("--backend", "backend", "local")] = None,
    address: Annotated[str | None, _sweep_opt("--address", "address")] = None,
    chunk_trials: Annotated[
        int | None, _sweep_opt("--chunk-trials", "chunk_trials", "3300")
    ] = None,
    rules: Annotated[
        str | None,
        _sweep_opt(
            "--rules",
            "rules",
            "standard; with 'original' and no --p-chase the grid is 0:0.5:0.05",
        ),
    ] = None,
) -> None:
    """Run every arbitrator on a grid of (p_obstacle, p_chase) settings (thesis Ch. 4 §5).

    Writes trials.parquet and manifest.json to --out. Rerun the same command to resume.
    """
    import os
    from dataclasses import replace

    from modarb.experiments import SweepConfig, parse_grid, run_sweep
    from modarb.modules import load_modules

    try:
        base = SweepConfig.from_toml(config) if config is not None else SweepConfig()
        given: dict[str, Any] = {
            "plugins": plugin,
            "arbitrators": arbitrators,
            "maps": maps,
            "p_prize": p_prize,
            "max_steps": max_steps,
            "size": size,
            "seed": seed,
            "workers": workers,
            "backend": backend,
            "address": address,
            "chunk_trials": chunk_trials,
            "rules": None if rules is None else _rules_name(rules),
        }
        given = {k: v for k, v in given.items() if v is not None}
        if p_obstacle is not None:
            given["p_obstacle"] = parse_grid(p_obstacle, "--p-obstacle")
        if p_chase is not None:
            given["p_chase"] = parse_grid(p_chase, "--p-chase")
        elif rules == "original" and config is None:
            from modarb.domain.config import ORIGINAL_P_CHASE

            given["p_chase"] = ORIGINAL_P_CHASE
        cfg = replace(base, **given)
        ms = load_modules(modules)
    except ValueError as exc:
        _fail(str(exc))
    display = _SweepDisplay()
    try:
        run_dir = run_sweep(
            cfg,
            ms,
            out,
            modules_path=modules,
            progress=display,
            log=lambda line: typer.echo(line, err=True),
        )
    except ValueError as exc:
        display.close()
        _fail(str(exc))
    except KeyboardInterrupt as exc:
        display.close()
        p = display.last
        done = f"{p.chunks_done} of {p.chunks_total} chunks are" if p else "finished chunks are"
        typer.echo(
            f"interrupted: {done} stored in {out}; run the same command again to resume", err=True
        )
        raise typer.Exit(code=_interrupted_code(exc)) from None
    display.close()
    typer.echo(
        f"{run_dir}: {cfg.n_trials} trials ({len(cfg.arbitrators)} arbitrators x "
        f"{cfg.n_settings} settings x {cfg.maps} maps) in trials.parquet, "
        f"manifest.json"
    )
    try:
        from modarb.analysis.summary import write_summary
    except ImportError as exc:
        if exc.name not in ("modarb.analysis", "modarb.analysis.summary"):
            raise
    else:
        written = write_summary(run_dir)
        if isinstance(written, str | os.PathLike):
            typer.echo(f"wrote {written}")


# --- end sweep command ---


# --- optimal-gap command (exact optimum on small worlds; docs/optimal.md) ---
def _gap_opt(flag: str, field: str):
    """An optimal-gap option whose help is the OptimalGapConfig field's docstring."""
    from modarb.analysis.optimal_gap import field_docs

    return typer.Option(flag, help=field_docs().get(field, ""))


_GAP_FLAGS = {
    "size": "--size",
    "maps": "--maps",
    "rollouts": "--rollouts",
    "p_obstacle": "--p-obstacle",
    "p_chase": "--p-chase",
    "p_prize": "--p-prize",
    "max_steps": "--max-steps",
    "gamma": "--gamma",
    "min_prizes": "--min-prizes",
    "max_prizes": "--max-prizes",
    "seed": "--seed",
    "arbitrators": "--arbitrators",
    "flat_maps": "--flat-maps",
    "flat_steps": "--flat-steps",
}


@app.command("optimal-gap")
def optimal_gap(
    modules: Annotated[
        Path | None,
        typer.Option(
            "--modules", help="Modules file (default: train and learn W with the defaults)."
        ),
    ] = None,
    out: Annotated[
        Path, typer.Option("--out", help="Folder for the tables, figure and report.")
    ] = Path("runs/optimal-gap"),
    size: Annotated[int, _gap_opt("--size", "size")] = 5,
    maps: Annotated[int, _gap_opt("--maps", "maps")] = 200,
    rollouts: Annotated[int, _gap_opt("--rollouts", "rollouts")] = 100,
    p_obstacle: Annotated[float, _gap_opt("--p-obstacle", "p_obstacle")] = 0.2,
    p_chase: Annotated[float, _gap_opt("--p-chase", "p_chase")] = 1.0,
    p_prize: Annotated[float, _gap_opt("--p-prize", "p_prize")] = 0.2,
    max_steps: Annotated[int, _gap_opt("--max-steps", "max_steps")] = 100,
    gamma: Annotated[float, _gap_opt("--gamma", "gamma")] = 1.0,
    min_prizes: Annotated[int, _gap_opt("--min-prizes", "min_prizes")] = 1,
    max_prizes: Annotated[int, _gap_opt("--max-prizes", "max_prizes")] = 8,
    seed: Annotated[int, _gap_opt("--seed", "seed")] = 0,
    arbitrators: Annotated[
        str | None,
        typer.Option(
            "--arbitrators", help="Comma-separated arbitrators (default: every registered one)."
        ),
    ] = None,
    flat_maps: Annotated[int, _gap_opt("--flat-maps", "flat_maps")] = 10,
    flat_steps: Annotated[int, _gap_opt("--flat-steps", "flat_steps")] = 200_000,
) -> None:
    """Compare every arbitrator with the exact optimum on many small random maps.

    Builds each map's full MDP from the rules, solves it exactly, plays every arbitrator on
    the same map in the engine, learns a few maps with flat tabular Q-learning, and writes
    maps/arbitrators/flat tables (.parquet, .csv), gap.csv, optimal_gap.png and report.md/.html.
    """
    from modarb.analysis.optimal_gap import (
        OptimalGapConfig,
        draw_figure,
        gap_rows,
        load,
        run_optimal_gap,
        write_report,
    )
    from modarb.modules import load_modules, train_modules

    try:
        cfg = OptimalGapConfig(
            size=size,
            maps=maps,
            rollouts=rollouts,
            p_obstacle=p_obstacle,
            p_chase=p_chase,
            p_prize=p_prize,
            max_steps=max_steps,
            gamma=gamma,
            min_prizes=min_prizes,
            max_prizes=max_prizes,
            seed=seed,
            arbitrators=tuple(a.strip() for a in (arbitrators or "").split(",") if a.strip()),
            flat_maps=flat_maps,
            flat_steps=flat_steps,
        )
    except ValueError as exc:
        _fail(_with_flag(str(exc), _GAP_FLAGS))
    if out.exists() and not out.is_dir():
        _fail(f"--out: {out} is a file, expected a folder")
    say = lambda line: typer.echo(line, err=True)  # noqa: E731
    try:
        if modules is not None:
            ms = load_modules(modules)
        else:
            from modarb.engine.intask import learn_w

            say("optimal-gap: training the modules and learning W with the default options")
            ms = learn_w(train_modules()).modules
        run_optimal_gap(cfg, ms, out, progress=say, modules_path=str(modules) if modules else None)
        figure = draw_figure(out)
        report, page = write_report(out)
    except ValueError as exc:
        _fail(str(exc))
    for r in gap_rows(load(out)):
        typer.echo(
            f"{r.policy:<24} cum_reward {r.cum_reward[0]:8.2f}  success {100 * r.success[0]:5.1f}%"
            f"  gap {r.gap[0]:8.2f} [{r.gap[1]:.2f}, {r.gap[2]:.2f}]"
        )
    typer.echo(f"tables:  {out}/maps, arbitrators, flat, gap (.parquet, .csv)")
    typer.echo(f"figure:  {figure}")
    typer.echo(f"report:  {report} and {page}")


# --- end optimal-gap command ---


_INTASK_FLAGS = {
    "episodes": "--episodes",
    "alpha": "--alpha",
    "max_steps": "--max-steps",
    "p_obstacle": "--p-obstacle",
    "p_chase": "--p-chase",
    "seed": "--seed",
}


def _intask_config(episodes, alpha, max_steps, p_obstacle, p_chase, seed):
    from modarb.engine.intask import InTaskConfig
    from modarb.experiments.config import parse_grid

    try:
        return InTaskConfig(
            episodes=episodes,
            alpha=alpha,
            max_steps=max_steps,
            p_obstacle=parse_grid(p_obstacle, "p_obstacle"),
            p_chase=parse_grid(p_chase, "p_chase"),
            seed=seed,
        )
    except ValueError as exc:
        _fail(_with_flag(str(exc), _INTASK_FLAGS))


def _load_modules_or_fail(path: Path):
    from modarb.modules import load_modules

    try:
        return load_modules(path)
    except ValueError as exc:
        _fail(str(exc))


def _episode_progress(label: str):
    def say(done: int, total: int) -> None:
        typer.echo(f"  {label}: {done}/{total} episodes", err=True)

    return say


_EPISODES_HELP = "Task episodes to play, each on a fresh random map."
_GRID_HELP = "values drawn per episode: START:STOP:STEP or a comma list"
EpisodesOpt = Annotated[int, typer.Option("--episodes", help=_EPISODES_HELP)]
EpisodeCapOpt = Annotated[int, typer.Option("--max-steps", help="Step cap of a learning episode.")]
EpisodePObsOpt = Annotated[str, typer.Option("--p-obstacle", help=f"p_obstacle {_GRID_HELP}.")]
EpisodePChaseOpt = Annotated[str, typer.Option("--p-chase", help=f"p_chase {_GRID_HELP}.")]
EpisodeSeedOpt = Annotated[int, typer.Option("--seed", help="Root seed of the episodes.")]


@app.command()
def wlearn(
    modules: Annotated[Path, typer.Argument(help="Modules file from 'modarb train'.")],
    out: Annotated[Path, typer.Option("--out", help="Modules file to write, with W.")] = Path(
        "modules-w.npz"
    ),
    episodes: EpisodesOpt = 3000,
    alpha: Annotated[
        float, typer.Option("--alpha", help="Floor of the step size max(1/visits, alpha).")
    ] = 0.05,
    max_steps: EpisodeCapOpt = 300,
    p_obstacle: EpisodePObsOpt = "0:0.5:0.05",
    p_chase: EpisodePChaseOpt = "0.5:1:0.05",
    seed: EpisodeSeedOpt = 0,
) -> None:
    """Learn W-learning's W values in the task, for the 'w-learning' arbitrator."""
    from modarb.engine.intask import learn_w

    config = _intask_config(episodes, alpha, max_steps, p_obstacle, p_chase, seed)
    ms = _load_modules_or_fail(modules)
    _check_writable(out)
    typer.echo(
        f"W-learning: {episodes} episodes on random {ms.size} x {ms.size} maps "
        f"(compiled once, about 20 s, then cached on disk)",
        err=True,
    )
    try:
        res = learn_w(ms, config, progress=_episode_progress("wlearn"))
    except ValueError as exc:
        _fail(str(exc))
    path = res.modules.save(out)
    typer.echo(
        f"learned W in {res.seconds:.1f} s over {res.env_steps:,} steps "
        f"(success while learning {100 * res.success.mean():.1f}%)"
    )
    typer.echo(f"wrote {path} (checksum {res.modules.checksum[:12]})")


@app.command()
def refine(
    modules: Annotated[Path, typer.Argument(help="Modules file from 'modarb train'.")],
    arbitrator: Annotated[
        str, typer.Option("--arbitrator", help="Arbitrator whose actions the updates follow.")
    ] = "combination",
    out: Annotated[Path, typer.Option("--out", help="Refined modules file to write.")] = Path(
        "modules-refined.npz"
    ),
    episodes: EpisodesOpt = 3000,
    alpha: Annotated[float, typer.Option("--alpha", help="SARSA step size.")] = 0.05,
    max_steps: EpisodeCapOpt = 300,
    p_obstacle: EpisodePObsOpt = "0:0.5:0.05",
    p_chase: EpisodePChaseOpt = "0.5:1:0.05",
    seed: EpisodeSeedOpt = 0,
) -> None:
    """Refine the modules by SARSA inside the task, on the arbitrator's actual actions."""
    from modarb.arbitration import get_arbitrator
    from modarb.engine.intask import check_refinable
    from modarb.engine.intask import refine as run_refine

    config = _intask_config(episodes, alpha, max_steps, p_obstacle, p_chase, seed)
    try:
        get_arbitrator(arbitrator)
    except ValueError as exc:
        _fail(f"--arbitrator: {exc}")
    ms = _load_modules_or_fail(modules)
    _check_writable(out)
    try:
        check_refinable(ms, arbitrator)
    except ValueError as exc:
        _fail(f"--arbitrator: {exc}")
    typer.echo(f"refining under {arbitrator}: {episodes} episodes", err=True)
    try:
        res = run_refine(ms, arbitrator, config, progress=_episode_progress("refine"))
    except ValueError as exc:
        _fail(str(exc))
    path = res.modules.save(out)
    typer.echo(f"refined in {res.seconds:.1f} s over {res.env_steps:,} steps")
    typer.echo(f"wrote {path} (checksum {res.modules.checksum[:12]})")


@app.command("refine-study")
def refine_study(
    modules: Annotated[
        Path | None,
        typer.Option("--modules", help="Modules file (default: train with the defaults)."),
    ] = None,
    out: Annotated[Path, typer.Option("--out", help="Folder for the table and report.")] = Path(
        "runs/refine"
    ),
    arbitrators: Annotated[
        str | None,
        typer.Option("--arbitrators", help="Comma list (default: all but w-learning)."),
    ] = None,
    episodes: Annotated[int, typer.Option("--episodes", help=_EPISODES_HELP)] = 3000,
    alpha: Annotated[float, typer.Option("--alpha", help="SARSA step size.")] = 0.05,
    maps: Annotated[int, typer.Option("--maps", help="Evaluation maps per setting.")] = 100,
    seed: Annotated[int, typer.Option("--seed", help="Root seed (episodes and maps).")] = 0,
) -> None:
    """Refine under each arbitrator and measure, on paired maps, what it changes."""
    from modarb.analysis.refinement import run_study
    from modarb.arbitration import get_arbitrator
    from modarb.modules import train_modules

    config = _intask_config(episodes, alpha, 300, "0:0.5:0.05", "0.5:1:0.05", seed)
    names = None
    if arbitrators is not None:
        names = tuple(a.strip() for a in arbitrators.split(",") if a.strip())
        if not names:
            _fail("--arbitrators must name at least one arbitrator")
        for a in names:
            try:
                get_arbitrator(a)
            except ValueError as exc:
                _fail(f"--arbitrators: {exc}")
            if get_arbitrator(a).weight_kind == "learned_w":
                _fail(f"--arbitrators: {a!r} cannot be refined (refinement would drop its W)")
    from modarb.experiments.config import MAX_TRIALS

    if not 1 <= maps <= MAX_TRIALS // 121:
        _fail(f"--maps must be an integer >= 1 and <= {MAX_TRIALS // 121:,}, got {maps}")
    ms = _load_modules_or_fail(modules) if modules is not None else None
    _check_out_folder(out)
    if ms is None:
        typer.echo("training modules with the defaults", err=True)
        ms = train_modules()
    try:
        _, report = run_study(
            ms,
            out,
            names,
            config,
            maps=maps,
            seed=seed,
            progress=lambda msg: typer.echo(f"  {msg}", err=True),
        )
    except ValueError as exc:
        _fail(str(exc))
    typer.echo(f"wrote {report}")


EXIT_IO_ERROR = 74
"""Exit code when the file system fails a read or write (disk full, read-only, I/O error);
74 is EX_IOERR of sysexits.h. Files are written atomically, so none is left half-written."""


def main() -> None:
    """Entry point of the ``modarb`` console script: bad input exits 2, an interrupted sweep
    130 (Ctrl-C) or 143 (SIGTERM), a file-system failure :data:`EXIT_IO_ERROR`, each with a
    one-line message."""
    try:
        app()
    except OSError as exc:
        where = f" {exc.filename!s}" if exc.filename else ""
        typer.echo(
            f"error: cannot read or write{where}: {exc.strerror or exc} (no file was left "
            f"half-written; fix that and run the same command again)",
            err=True,
        )
        raise SystemExit(EXIT_IO_ERROR) from None
    except MemoryError:
        typer.echo("error: not enough memory for these sizes; choose smaller ones", err=True)
        raise SystemExit(2) from None
