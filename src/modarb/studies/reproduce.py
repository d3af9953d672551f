"""Reproduce the thesis end to end: the experiment as it was run, then as its text reads.

:func:`reproduce` is what ``modarb reproduce`` runs: a :class:`ReproduceConfig` and the
steps :func:`plan` makes of it (train, sweep, analyse, overview; each with what it reads and
writes and the file that records what its outputs were made from), run by
:class:`modarb.studies.steps.StepRunner`. Its output folder holds::

    DIR/
      original/              the thesis as it was run (the default, and the headline)
        modules.npz          the original Q tables, imported from the package
        run/                 original rules, chase probability 0:0.5:0.05 (the thesis's
                             0.5 .. 1.0), combination, selection and voting (greedy)
          summary.*, figures/*.png, report.md, report.html (with the published comparison)
        sweep-seeds/seed-S/run/  the same sweep with each further sweep seed S
      trained/seed-K/        modules trained by modarb under the original procedure, played
                             under the original rules (combination, selection): trials and
                             summary (``modarb plot`` draws their figures and report)
      standard/              today's rules as the text reads, on the text's axis
        modules.npz, run/    (modarb's own training with the first training seed, the
                             standard rules); its report's aggregate statistics fold in
        seed-K/              the same sweep with modules of each further training seed K
          modules.npz, run/  (trials and summary)
        sweep-seeds/seed-S/run/  the same sweep with each further sweep seed S
      ablation.csv           each original rule switched back to the text alone, and the
                             original run with the predator's table before its hand edit
                             (paired)
      voting.csv             greedy against softmax voting on the original run's maps
      claims_over_seeds.*    each claim's verdict per sweep seed, combined, seed-sensitive
      report.md, report.html the overview: published comparisons, ablation, claims (over
                             the sweep seeds too)

Every part is reused when it is complete and matches: a sweep, a run's summary, figures and
report when nothing they read has changed (``analysis.stamp``: the run's manifest, the
caller's facts, modarb's code; when only the facts changed, the report alone is rewritten),
and the overview with its records (published counts, voting replay, ablation, claims) when
no run, module set, option or code changed (``reproduce.stamp``); an interrupted sweep
resumes.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pyarrow as pa

from modarb._atomic import atomic_write, atomic_write_rows
from modarb.studies.analyse_run import ANALYSIS_MODULES, ANALYSIS_STAMP, analyse_step, claims_of
from modarb.studies.overview_records import (
    OVERVIEW_STAMP,
    json_value,
    kept_part,
    overview_stamp,
    part_stamp,
    published_counts,
    records_sha,
    reused_overview,
    voting_replay,
)
from modarb.studies.steps import Ref, Step, StepRunner, import_modules

Progress = Callable[[str], None]


@dataclass(frozen=True)
class ReproduceResult:
    """Where :func:`reproduce` put everything, and the headline numbers."""

    out_dir: Path
    modules_path: Path
    """The original run's modules (the imported tables)."""
    modules_reused: bool
    """True when the standard run's modules.npz was reused instead of trained."""
    train_seconds: float
    """Training wall time of the standard run's modules in seconds (0 when reused)."""
    run_dir: Path
    """The original run (the thesis as it was run)."""
    sweep_seconds: float
    """Wall time of the sweep calls in seconds (near 0 when the runs were complete)."""
    summary: Path
    figures: list[Path]
    report: Path
    """The overview report (``DIR/report.md``)."""
    report_html: Path
    headline: pa.Table
    """The original run per arbitrator over all settings (see
    :func:`modarb.analysis.summary.headline`)."""
    standard_run_dir: Path | None = None
    standard_headline: pa.Table | None = None
    published: list[dict[str, Any]] = field(default_factory=list)
    """Settings that differ from the published tables: one record per (modules, arbitrator)."""
    ablation: list[dict[str, Any]] = field(default_factory=list)
    claims: dict[str, list[tuple[str, str, str]]] = field(default_factory=dict)
    """Per run ('original', 'original, published reward', 'standard'): (key, title, verdict)."""
    voting: list[dict[str, Any]] = field(default_factory=list)
    over_seeds: dict[str, Any] = field(default_factory=dict)
    """The claims over sweep seeds: ``header`` and ``rows`` (empty with one sweep seed)."""


def train_set(
    procedure: str, seed: int, on_class: Callable[[str, float], None] | None = None
) -> tuple[Any, float]:
    """The module set a study trains: the thesis's classes with the default options and
    ``seed`` (``procedure="standard"``), or the original experiment's classes under its
    procedure (``"original"``); returns ``(ModuleSet, wall seconds)``."""
    from modarb.modules import TrainConfig, train_modules
    from modarb.modules.classes import ORIGINAL_CLASSES, THESIS_CLASSES

    t0 = time.perf_counter()
    if procedure == "original":
        modules = train_modules(ORIGINAL_CLASSES, TrainConfig.original(seed=seed), on_class)
    else:
        modules = train_modules(THESIS_CLASSES, TrainConfig(seed=seed), on_class)
    return modules, time.perf_counter() - t0


def _reusable(path: Path, run_dir: Path, train_seed: int, say: Progress):
    """The module set at ``path`` when it matches the default training with ``train_seed``;
    None when there is none, or one a run does not use (it is then retrained);
    ``ValueError`` when it differs and ``run_dir`` holds a run made with it."""
    from modarb.modules import THESIS_CLASSES, TrainConfig, load_modules

    if not path.exists():
        return None
    wanted = TrainConfig(seed=train_seed)
    found = load_modules(path)  # ValueError (ModulesFileError) if it fails its checksum
    if found.config == wanted and tuple(found.classes) == tuple(THESIS_CLASSES):
        return found
    why = "training options" if found.config != wanted else "module classes"
    if run_dir.exists():
        raise ValueError(
            f"{path} was trained with other {why} than the defaults, and {run_dir} holds "
            f"a run made with it; choose a new --out folder or delete {path.parent}"
        )
    say(f"modules: {path} has other {why} than the defaults; retraining")
    return None


def _modules(path: Path, run_dir: Path, say: Progress, train_seed: int = 0, pretrained=None):
    """Reuse ``path`` when it matches the default training (with ``train_seed``), else train
    (and save). ``pretrained`` maps the files trained earlier in this run to their
    training seconds (the sets :func:`reproduce` trains before the sweeps): they count as
    trained in this run, not reused."""
    from modarb.modules import THESIS_CLASSES, TrainConfig

    found = _reusable(path, run_dir, train_seed, say)
    if found is not None:
        seconds = (pretrained or {}).get(str(path))
        if seconds is not None:  # trained above, in this run
            return found, False, seconds
        say(f"modules: reusing {path} (checksum {found.checksum[:12]}, training options match)")
        return found, True, 0.0
    options = TrainConfig(seed=train_seed).to_dict()
    say(
        f"modules: training {len(THESIS_CLASSES)} classes with the default options "
        f"({', '.join(f'{k}={v}' for k, v in options.items())})"
    )
    modules, seconds = train_set(
        "standard", train_seed, lambda name, s: say(f"modules: {name} trained in {s:.2f} s")
    )
    modules.save(path)
    say(f"modules: wrote {path} (checksum {modules.checksum[:12]})")
    return modules, False, seconds


def _trained_text(modules) -> str:
    """How the report's Setup describes a module set modarb trained: its training time as
    the modules file records it. The same words whether this run trained the set or reused
    it (the log says which), so a rerun finds the report up to date."""
    seconds = modules.train_seconds
    if not seconds:
        return "trained by modarb (the modules file records no training time)"
    return f"trained by modarb in {sum(seconds.values()):.2f} s (as its modules file records)"


def _thesis_grid(value: Any, offset: float) -> Any:
    """A grid given on the thesis's axis, moved by ``offset`` (the original runs' chase)."""
    if value is None:
        return None
    from modarb.experiments import parse_grid

    values = parse_grid(value, "p_chase") if isinstance(value, str) else tuple(value)
    return tuple(round(max(0.0, float(v) + offset), 9) for v in values)


def _original_modules(path: Path, say: Progress):
    from modarb.modules import load_modules
    from modarb.modules.original import import_original

    imported = import_original()
    if path.exists():
        found = load_modules(path)
        if found.checksum == imported.checksum:
            say(f"original: reusing {path} (the imported tables)")
            return found
        raise ValueError(
            f"{path} is not the imported original tables; choose a new --out folder or "
            f"delete {path.parent}"
        )
    path.parent.mkdir(parents=True, exist_ok=True)
    imported.save(path)
    say(f"original: imported the original Q tables into {path}")
    return imported


def _sweep(config, modules, run_dir: Path, modules_path: Path, say: Progress, label: str):
    from modarb.engine import warm_up
    from modarb.experiments import run_sweep

    say(
        f"{label}: {len(config.arbitrators)} arbitrators x {config.n_settings} settings x "
        f"{config.maps} maps = {config.n_trials} trials into {run_dir} ({config.rule_set} rules)"
    )
    say(f"{label}: engine ready in {warm_up(modules, config.arbitrators[0], config.world):.1f} s")

    def sweep_progress(p) -> None:
        say(
            f"{label}: {p.chunks_done}/{p.chunks_total} chunks, {p.trials_done}/"
            f"{p.trials_total} trials, {p.elapsed:.1f} s, {p.trials_per_second:,.0f} trials/s"
        )

    t0 = time.perf_counter()
    run_sweep(config, modules, run_dir, modules_path=modules_path, progress=sweep_progress)
    return time.perf_counter() - t0


MAX_TRAIN_SEEDS = 100
"""Most training seeds of one reproduction (each trains a module set and plays a sweep, a
minute or more at the thesis's size); more are refused before any work."""
REPRODUCE_LOCK = ".reproduce.lock"
"""File in the output folder locked while a reproduction runs there (a second is refused
before it trains or writes anything)."""


def parse_seeds(
    text: str | int | Sequence[int],
    name: str = "train_seeds",
    each: str = "trains a module set and plays a sweep",
) -> tuple[int, ...]:
    """Training seeds from ``"0:5"`` (0, 1, 2, 3, 4: start and end, the end left out, as a
    Python range), ``"0,3,7"``, ``"4"`` or a sequence of integers; ``ValueError`` naming
    ``name`` unless they are distinct integers >= 0, at least one.

    >>> parse_seeds("0:5"), parse_seeds("3,1"), parse_seeds(2)
    ((0, 1, 2, 3, 4), (3, 1), (2,))
    """
    from modarb.domain.rng import MAX_SEED

    allowed = (
        f"{name} must be distinct integers >= 0 as 'START:END' (END excluded), 'A,B,...' or 'N'"
    )
    if isinstance(text, int) and not isinstance(text, bool):
        seeds: tuple[int, ...] = (text,)
    elif isinstance(text, str):
        t = text.strip()
        try:
            if ":" in t:
                a, b = t.split(":")
                if int(b) - int(a) > MAX_TRAIN_SEEDS:
                    raise ValueError(
                        f"{name}: {t!r} is {int(b) - int(a):,} seeds, more than "
                        f"{MAX_TRAIN_SEEDS} (each {each})"
                    )
                seeds = tuple(range(int(a), int(b)))
            else:
                seeds = tuple(int(x) for x in t.split(","))
        except ValueError as exc:
            if str(exc).startswith(f"{name}: "):
                raise
            raise ValueError(f"{allowed}, got {text!r}") from None
    else:
        try:
            seeds = tuple(int(x) for x in text)
        except (TypeError, ValueError):
            raise ValueError(f"{allowed}, got {text!r}") from None
    if not seeds or min(seeds) < 0 or len(set(seeds)) != len(seeds):
        raise ValueError(f"{allowed}, got {text!r}")
    if len(seeds) > MAX_TRAIN_SEEDS:
        raise ValueError(f"{name}: {len(seeds):,} seeds, more than {MAX_TRAIN_SEEDS} (each {each})")
    if max(seeds) > MAX_SEED - 16:  # each set's classes train on seed + class index
        raise ValueError(f"{name} must be below 2**63 - 16, got {max(seeds)}")
    return seeds


def _trained_original(
    out: Path, seeds: Sequence[int], config, say: Progress
) -> list[tuple[str, Path]]:
    """Modules trained by modarb under the original procedure, one folder per training seed
    (trained here unless found), played with ``config`` (the original rules); returns
    ``(label, run folder)`` of each."""
    from modarb.modules import load_modules

    runs = []
    for k in seeds:
        folder = out / "trained" / f"seed-{k}"
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / "modules.npz"
        if path.exists():
            modules = load_modules(path)
        else:
            modules, seconds = train_set("original", k)
            modules.save(path)
            say(f"trained: seed {k} trained in {seconds:.1f} s into {path}")
        _sweep(config, modules, folder / "run", path, say, f"trained seed {k}")
        runs.append((f"trained by modarb, seed {k}", folder / "run"))
    return runs


@dataclass(frozen=True)
class ReproduceConfig:
    """What :func:`reproduce` runs: every option, checked when made (``ValueError`` naming
    the field) so that nothing is trained or written for a bad one.

    One option per kind of seed: ``train_seeds`` (:func:`parse_seeds`) seed every module set
    modarb trains, one run under the original procedure each (``trained/seed-K/``) and one
    standard run each, the first in ``standard/`` (the headline) and the rest in
    ``standard/seed-K/``, all folded into the standard report's aggregate statistics;
    ``sweep_seeds`` seed the sweeps' maps and predator moves: the first plays every run,
    each further one plays the original and standard runs again
    (``LABEL/sweep-seeds/seed-S/``) so that each claim's verdict is stated per seed, on
    all seeds together, and marked when it is seed-sensitive.
    """

    out_dir: Path = Path("runs/reproduce")
    maps: int = 300
    """Random maps per setting (thesis: 300)."""
    workers: int | None = None
    """Local worker processes of the sweeps (default 1: the engine uses every core)."""
    train_seeds: tuple[int, ...] = (0, 1, 2)
    sweep_seeds: tuple[int, ...] = (0, 1, 2, 3)
    p_obstacle: Any = None
    """Override of the p_obstacle grid (grid text or values), for quick checks."""
    p_chase: Any = None
    """Override of the p_chase grid on the thesis's axis (the original runs play it minus
    0.5, the chase probability their loop ran)."""
    baselines: tuple[Path, ...] = ()
    """``modarb baseline`` folders, evaluated on the standard run's maps."""
    ablation_maps: int = 1000
    """Maps per ablation cell (0: no ablation)."""
    standard: bool = True
    """Play today's rules as the text reads (``standard/``)."""
    trained: bool = True
    """Play modules trained by modarb under the original procedure (``trained/``)."""

    def __post_init__(self) -> None:
        from modarb.domain.config import check_int
        from modarb.experiments.ablation import MAX_ABLATION_MAPS

        set_ = object.__setattr__
        set_(self, "out_dir", Path(self.out_dir))
        set_(self, "train_seeds", parse_seeds(self.train_seeds, "train_seeds"))
        set_(self, "sweep_seeds", parse_seeds(self.sweep_seeds, "sweep_seeds", "plays two sweeps"))
        set_(self, "baselines", tuple(Path(b) for b in self.baselines))
        check_int(self.ablation_maps, "ablation_maps", 0, MAX_ABLATION_MAPS)
        for name in ("standard", "trained"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be true or false, got {getattr(self, name)!r}")
        self.sweeps()  # ValueError for maps, grids, workers

    @property
    def seed(self) -> int:
        """The sweep seed of every run (the first of ``sweep_seeds``)."""
        return self.sweep_seeds[0]

    def original_grids(self) -> dict[str, Any]:
        """The original runs' grids: the chase probability their loop ran."""
        from modarb.domain.config import ORIGINAL_P_CHASE, THESIS_AXIS_OFFSET

        grids: dict[str, Any] = {"p_chase": ORIGINAL_P_CHASE}
        if self.p_obstacle is not None:
            grids["p_obstacle"] = self.p_obstacle
        if self.p_chase is not None:
            grids["p_chase"] = _thesis_grid(self.p_chase, -THESIS_AXIS_OFFSET)
        return grids

    def sweeps(self) -> tuple[Any, Any]:
        """The original and the standard run's :class:`~modarb.experiments.SweepConfig`."""
        from modarb.domain.config import WorldConfig
        from modarb.experiments import SweepConfig

        common = {"maps": self.maps, "workers": self.workers, "seed": self.seed}
        std_grids = {
            k: v for k, v in (("p_obstacle", self.p_obstacle), ("p_chase", self.p_chase))
            if v is not None
        }  # fmt: skip
        original = SweepConfig(
            world=WorldConfig(rules="original"), **self.original_grids(), **common
        )
        return original, SweepConfig(**std_grids, **common)


ENGINE_STEP = "compile engine"
"""The step that compiles the engine (in the worker, while this process trains)."""


def _compile_engine(arbitrator: str, rules: str, *, say: Progress) -> float:
    """Compile the engine into numba's on-disk cache (the sweeps load it from there)."""
    from modarb.domain.config import WorldConfig
    from modarb.engine import warm_up
    from modarb.modules.original import import_original

    seconds = warm_up(import_original(), arbitrator, WorldConfig(rules=rules))
    say(f"engine: ready in {seconds:.1f} s")
    return seconds


def _compile_here(training: bool, *, say: Progress) -> None:
    """The leaves this process's sweeps call (:func:`~modarb.engine.rollout.compile_leaves`)
    and, when it trains, the trainer, so that the training seconds are training's."""
    from modarb.engine.rollout import compile_leaves

    compile_leaves()  # the worker reaches them later and loads them from the cache
    if training:
        from modarb.modules import train_modules

        train_modules(size=3, episodes=1)


def _train_into(path: Path, procedure: str, seed: int, *, say: Progress) -> float:
    """Train a module set into ``path``; returns its training seconds."""
    modules, seconds = train_set(procedure, seed)
    path.parent.mkdir(parents=True, exist_ok=True)
    modules.save(path)
    say(f"modules: {procedure} seed {seed} trained in {seconds:.2f} s into {path}")
    return seconds


def _standard_modules(path: Path, run_dir: Path, seed: int, trained: float | None, *, say):
    """The standard set of ``seed``: ``(ModuleSet, reused, training seconds)``; ``trained``
    is the seconds of a training step of this run (None: none)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    return _modules(path, run_dir, say, seed, None if trained is None else {str(path): trained})


def _sweep_step(config, modules, run_dir: Path, modules_path: Path, label: str, *, say) -> float:
    modules = modules[0] if isinstance(modules, tuple) else modules
    run_dir.parent.mkdir(parents=True, exist_ok=True)
    return _sweep(config, modules, run_dir, modules_path, say, label)


def _facts(std_modules, seeds: tuple[int, ...], *, say: Progress) -> dict[str, Any]:
    """What the standard report's Setup says of its modules."""
    return {"modules": _trained_text(std_modules[0]), "training seeds": ", ".join(map(str, seeds))}


def _sweep_trained(out: Path, seed: int, config, *, say: Progress) -> tuple[str, Path]:
    """The run of the modules trained under the original procedure with ``seed``."""
    return _trained_original(out, (seed,), config, say)[0]


def plan(config: ReproduceConfig) -> list[Step]:
    """The steps of a reproduction (see the module docstring): train, sweep, analyse,
    overview. Reads what ``config.out_dir`` already holds (a module set found is not
    trained again)."""
    from modarb.studies.sweep_seeds import CLAIMS_FILE, claims_at_seed, sweep_at_seed

    out = config.out_dir
    orig_config, std_config = config.sweeps()
    orig_path, orig_run = out / "original" / "modules.npz", out / "original" / "run"
    std_sets = _standard_sets(config)
    trained_seeds = config.train_seeds if config.trained else ()
    to_train = [(p, "standard", k) for p, _, k in std_sets if not p.exists()]
    to_train += [
        (p, "original", k)
        for k in trained_seeds
        if not (p := out / "trained" / f"seed-{k}" / "modules.npz").exists()
    ]
    rel = lambda p: Path(p).relative_to(out).as_posix()  # noqa: E731
    steps = [
        Step(ENGINE_STEP, _compile_engine, (orig_config.arbitrators[0], "original"), pool=True,
             outputs=("numba's cache",)),
        Step("compile here", _compile_here, (bool(to_train),)),
    ]  # fmt: skip
    for path, procedure, k in to_train:
        steps.append(
            Step(f"train {procedure} seed {k}", _train_into, (path, procedure, k),
                 outputs=(rel(path),), stamp=f"{rel(path)} (its checksum and training options)")
        )  # fmt: skip
    steps += [
        Step("import analyses", import_modules, (ANALYSIS_MODULES, True), pool=True,
             after=(ENGINE_STEP,)),
        Step("import analyses here", import_modules, (ANALYSIS_MODULES, False)),
        Step("original modules", _original_modules_step, (orig_path,), outputs=(rel(orig_path),)),
        Step("sweep original", _sweep_step,
             (orig_config, Ref("original modules"), orig_run, orig_path, "original"),
             after=(ENGINE_STEP,), inputs=(rel(orig_path),), outputs=(rel(orig_run),),
             stamp=f"{rel(orig_run)}/manifest.json"),
        Step("analyse original", analyse_step,
             (orig_run, ORIGINAL_FACTS, "original", ()), pool=True,
             after=("sweep original", "import analyses"), inputs=(rel(orig_run),),
             outputs=(f"{rel(orig_run)}/summary.*, figures/, report.*",),
             stamp=f"{rel(orig_run)}/{ANALYSIS_STAMP}"),
    ]  # fmt: skip
    trained_step = {str(p): f"train standard seed {k}" for p, pr, k in to_train if pr == "standard"}
    std_sweeps = []
    for i, (path, run_dir, k) in enumerate(std_sets):
        suffix = "" if i == 0 else f" seed {k}"
        made = Ref(trained_step[str(path)]) if str(path) in trained_step else None
        steps.append(
            Step(f"standard modules{suffix}", _standard_modules, (path, run_dir, k, made),
                 outputs=(rel(path),), stamp=f"{rel(path)} (its checksum and training options)")
        )  # fmt: skip
        if config.standard:
            std_sweeps.append(f"sweep standard{suffix}")
            steps.append(
                Step(std_sweeps[-1], _sweep_step,
                     (std_config, Ref(f"standard modules{suffix}"), run_dir, path,
                      f"standard{suffix}"),
                     after=(ENGINE_STEP,), inputs=(rel(path),), outputs=(rel(run_dir),),
                     stamp=f"{rel(run_dir)}/manifest.json")
            )  # fmt: skip
    std_run = std_sets[0][1]
    if config.standard:
        seed_runs = tuple(r for _, r, _ in std_sets[1:])
        pool = not config.baselines  # (with baselines, the analysis joins them here)
        steps += [
            Step("standard facts", _facts, (Ref("standard modules"), config.train_seeds)),
            Step("analyse standard", analyse_step,
                 (std_run, Ref("standard facts"), "standard", seed_runs, config.baselines),
                 pool=pool, after=tuple(std_sweeps) + (("import analyses",) if pool else ()),
                 inputs=(rel(std_run), *map(rel, seed_runs), *map(str, config.baselines)),
                 outputs=(f"{rel(std_run)}/summary.*, figures/, report.*",),
                 stamp=f"{rel(std_run)}/{ANALYSIS_STAMP}"),
        ]  # fmt: skip
    names = {s.name for s in steps}
    for k in trained_seeds:
        folder = out / "trained" / f"seed-{k}"
        trained_config = _trained_config(config)
        steps.append(
            Step(f"sweep trained seed {k}", _sweep_trained, (out, k, trained_config),
                 after=(ENGINE_STEP, *({f"train original seed {k}"} & names)),
                 inputs=(rel(folder / "modules.npz"),), outputs=(rel(folder / "run"),),
                 stamp=f"{rel(folder / 'run')}/manifest.json")
        )  # fmt: skip
    labels = ("original", "standard") if config.standard else ("original",)
    checked = []  # the claims at each sweep seed, checked in the worker as its sweeps end
    for i, s in enumerate(config.sweep_seeds if len(config.sweep_seeds) > 1 else ()):
        sweeps = []
        for label in labels:
            if i == 0:
                sweeps.append(f"sweep {label}")
                continue
            sweeps.append(f"sweep {label}, sweep seed {s}")
            folder = f"{label}/sweep-seeds/seed-{s}/run"
            steps.append(
                Step(sweeps[-1], sweep_at_seed, (out, label, s, config.workers),
                     after=(f"sweep {label}",), inputs=(f"{label}/modules.npz",),
                     outputs=(folder,), stamp=f"{folder}/manifest.json")
            )  # fmt: skip
        checked.append(f"claims at sweep seed {s}")
        steps.append(
            Step(checked[-1], claims_at_seed, (out, labels, s), pool=True,
                 after=(*sweeps, "import analyses"),
                 inputs=tuple(f"{b}/run" if i == 0 else f"{b}/sweep-seeds/seed-{s}/run"
                              for b in labels),
                 outputs=(f"{CLAIMS_FILE} of each run at seed {s}",),
                 stamp=f"{CLAIMS_FILE} (the run's manifest, modarb's code)")
        )  # fmt: skip
    steps.append(
        Step("overview", _overview_step,
             (config, Ref("original modules"), Ref("standard modules"), Peek()),
             after=tuple(s.name for s in steps if s.name.startswith("sweep ")) + tuple(checked),
             inputs=("every run above",),
             outputs=("report.md", "report.html", "voting.csv", "ablation.csv",
                      "claims_over_seeds.*", "trained/seed-K/run/summary.*"),
             stamp=OVERVIEW_STAMP)
    )  # fmt: skip
    return steps


ORIGINAL_FACTS = {"modules": "the original Q tables (imported)"}
"""What the original report's Setup says of its modules."""


def _original_modules_step(path: Path, *, say: Progress):
    return _original_modules(path, say)


def _standard_sets(config: ReproduceConfig) -> list[tuple[Path, Path, int]]:
    """``(modules file, run folder, training seed)`` of every standard set: the first in
    ``standard/``, the others (when the standard runs are played) in ``standard/seed-K/``."""
    out = config.out_dir
    seeds = config.train_seeds
    sets = [(out / "standard" / "modules.npz", out / "standard" / "run", seeds[0])]
    if config.standard:
        for k in seeds[1:]:
            folder = out / "standard" / f"seed-{k}"
            sets.append((folder / "modules.npz", folder / "run", k))
    return sets


def _trained_config(config: ReproduceConfig):
    """The sweep of the modules trained under the original procedure."""
    from modarb.domain.config import WorldConfig
    from modarb.experiments import SweepConfig

    return SweepConfig(
        arbitrators=("combination", "selection"),
        maps=config.maps,
        world=WorldConfig(rules="original"),
        workers=config.workers,
        seed=config.seed,
        **config.original_grids(),
    )


class Peek:
    """An argument of the overview: the results of the analyses' steps, read without
    waiting (claims not checked yet are tested here, rather than wait for the worker's
    figures); :func:`reproduce` sets it to the runner."""

    def __init__(self) -> None:
        self.runner: Any = None

    def found(self, name: str) -> Any:
        """Step ``name``'s result when it has ended, else None."""
        if self.runner is not None and self.runner.ready(name):
            return self.runner.result(name)
        return None

    def claims(self, name: str, run_dir: Path) -> dict[str, list[tuple[str, str, str]]]:
        found = self.found(name)
        if isinstance(found, dict) and isinstance(found.get("claims"), dict):
            return dict(found["claims"])
        return claims_of(run_dir)


def _overview_step(config: ReproduceConfig, original, std_modules, peek: Peek, *, say):
    """The overview: published counts, voting, ablation (which differences explain the
    gap), claims and claims over sweep seeds, written into ``OUT/report.*``; its records
    come back from ``reproduce.stamp`` when nothing it reads changed."""
    from modarb.analysis.overview import write_overview
    from modarb.analysis.run import load_run
    from modarb.analysis.summary import headline, write_summary
    from modarb.experiments.storage import sha256_file
    from modarb.modules.original import import_original
    from modarb.studies.sweep_seeds import over_seeds_table, seed_run_dir, write_over_seeds

    out = config.out_dir
    modules = std_modules[0]
    orig_run = out / "original" / "run"
    std_sets = _standard_sets(config)
    std_run = std_sets[0][1]
    trained = [
        (f"trained by modarb, seed {k}", out / "trained" / f"seed-{k}" / "run")
        for k in (config.train_seeds if config.trained else ())
    ]
    seed_runs = [r for _, r, _ in std_sets[1:]]
    labels = ("original", "standard") if config.standard else ("original",)
    over_runs = [seed_run_dir(out, label, s) for s in config.sweep_seeds[1:] for label in labels]
    runs = {"original": orig_run, **({"standard": std_run} if config.standard else {})}
    unedited = import_original(predator_table="copy")  # the ablation's unedited Q3
    summarised = [r for _, r in trained] + seed_runs  # summaries only (`modarb plot` draws)
    stamp = overview_stamp(
        {
            "runs": {
                **{str(p.relative_to(out)): p for p in (orig_run, *summarised, *over_runs)},
                **({"standard": std_run} if config.standard else {}),
                **{f"baseline {i}": Path(b) for i, b in enumerate(config.baselines)},
            },
            "modules": [original.checksum, modules.checksum, unedited.checksum],
            "ablation_maps": config.ablation_maps,
            "seed": config.seed,
            "sweep_seeds": list(config.sweep_seeds),
            "standard": config.standard,
        }
    )
    headlines = {"original": headline(load_run(orig_run).trials)}
    if config.standard:
        joint = (peek.found("analyse standard") or {}).get("headline_trials")  # baselines
        headlines["standard"] = headline(joint if joint is not None else load_run(std_run).trials)
    records = reused_overview(out, stamp, say)
    if records is not None:
        say("overview: counts, voting, ablation, claims and report are up to date")
        return {**records, "report": out / "report.md", "headlines": headlines}
    written = [Path(write_summary(r)).relative_to(out) for r in summarised]  # (and .csv)
    published = published_counts(orig_run, "original tables")
    for label, run_dir in trained:
        published += published_counts(run_dir, label)
    parts = {
        "voting": part_stamp({"modules": original.checksum}, {"original": orig_run}),
        "ablation": part_stamp(
            {
                "modules": [original.checksum, modules.checksum, unedited.checksum],
                "maps": config.ablation_maps,
                "seed": config.seed,
            }
        ),
    }
    voting = kept_part(out, "voting", parts["voting"])
    if voting is None:
        voting = voting_replay(orig_run, original, say)
        atomic_write_rows(out / "voting.csv", voting)
    ablation: list[dict[str, Any]] = []
    if config.ablation_maps:
        from modarb.experiments.ablation import run_ablation

        found = kept_part(out, "ablation", parts["ablation"])
        maps = config.ablation_maps
        if found is not None:
            ablation = found
            say("ablation: kept (its modules, maps, seed and code are as before)")
        else:
            say(f"ablation: each original rule switched back alone, {maps} maps a cell")
            ablation = run_ablation(
                original, modules, maps=maps, seed=config.seed, progress=say, unedited=unedited
            )
            atomic_write_rows(out / "ablation.csv", ablation)
    claims = peek.claims("analyse original", orig_run)
    if config.standard:
        claims.update(peek.claims("analyse standard", std_run))
    over_seeds: dict[str, Any] = {}
    files: list[Path] = []
    if len(config.sweep_seeds) > 1:
        say(f"claims over sweep seeds {', '.join(map(str, config.sweep_seeds))}")
        header, rows = over_seeds_table(out, config.sweep_seeds)
        md = write_over_seeds(out, config.sweep_seeds, header, rows)
        over_seeds = {"header": header, "rows": rows}
        files += [
            md.relative_to(out),
            *(md.with_suffix(x).relative_to(out) for x in (".html", ".csv")),
        ]
    # The overview only links the runs' reports: written while the worker may still be
    # drawing them (the runner waits for the analyses after this step).
    report = write_overview(
        out,
        headlines=headlines,
        published=published,
        ablation=ablation,
        claims=claims,
        voting=voting,
        runs=runs,
        over_seeds=over_seeds,
    )
    files += [Path(report).relative_to(out), Path(report).with_suffix(".html").relative_to(out)]
    files += written + [w.with_suffix(".csv") for w in written]
    tables = (("voting.csv", voting), ("ablation.csv", ablation))
    files += [Path(n) for n, rows in tables if rows]
    kept = {
        "published": published,
        "voting": voting,
        "ablation": ablation,
        "claims": claims,
        "over_seeds": over_seeds,
    }
    body = {
        "stamp": stamp,
        "parts": parts,
        "files": {f.as_posix(): sha256_file(out / f) for f in files},
        "records": kept,
        "records_sha256": records_sha(json.loads(json.dumps(kept, default=json_value))),
    }
    text = json.dumps(body, indent=1, default=json_value)
    atomic_write(out / OVERVIEW_STAMP, lambda fh: fh.write(text.encode()))
    return {**kept, "report": report, "headlines": headlines}


def reproduce(
    config: ReproduceConfig | str | os.PathLike[str] | None = None,
    progress: Progress | None = None,
    **options: Any,
) -> ReproduceResult:
    """Reproduce the thesis as it was run, then as its text reads (see the module docstring).

    ``config`` is a :class:`ReproduceConfig`, or the output folder with the config's other
    fields as keyword ``options`` (``reproduce("runs/r", maps=100)``). Runs :func:`plan`'s
    steps: on two cores or more the engine compiles in a worker process while this one
    trains every module set, and the same worker then analyses each finished run while the
    next sweeps play here (:mod:`modarb.studies.steps`). Raises ``ValueError`` for bad
    options, files that fail their checksum, or folders that hold other runs, before any
    work.
    """
    from modarb.experiments.storage import take_lock

    if not isinstance(config, ReproduceConfig):
        if config is not None:
            options["out_dir"] = config
        config = ReproduceConfig(**options)
    elif options:
        raise ValueError("reproduce: give a ReproduceConfig or options, not both")
    say = progress or (lambda _msg: None)
    out = config.out_dir
    if out.exists() and not out.is_dir():
        raise ValueError(f"out: {out} exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    # Locked before anything is trained or written: a second reproduction into this folder
    # is refused here, not after it has trained and rewritten module files.
    lock = take_lock(out, REPRODUCE_LOCK, "reproduce")
    runner = None
    try:
        for path, run_dir, k in _standard_sets(config):
            _reusable(path, run_dir, k, lambda _msg: None)  # a refusal comes before any work
        steps = plan(config)
        peek = next(a for s in steps for a in s.args if isinstance(a, Peek))
        runner = StepRunner(say, worker=(os.cpu_count() or 1) >= 2)
        peek.runner = runner
        if runner.has_worker:
            say("engine: compiling (or loading from numba's cache) in a worker process")
        results = runner.run(steps)
    finally:
        if runner is not None:
            runner.close()
        lock.close()
    _, reused, train_seconds = results["standard modules"]
    analysed = results["analyse original"]
    overview = results["overview"]
    std_run = out / "standard" / "run"
    report = Path(overview["report"])
    return ReproduceResult(
        out_dir=out,
        modules_path=out / "original" / "modules.npz",
        modules_reused=reused,
        train_seconds=train_seconds,
        run_dir=out / "original" / "run",
        sweep_seconds=sum(v for k, v in results.items() if k.startswith("sweep ") and
                          isinstance(v, float)),
        summary=analysed["summary"],
        figures=analysed["figures"],
        report=report,
        report_html=report.with_suffix(".html"),
        headline=overview["headlines"]["original"],
        standard_run_dir=std_run if config.standard else None,
        standard_headline=overview["headlines"].get("standard"),
        published=overview["published"],
        ablation=overview["ablation"],
        claims=overview["claims"],
        voting=overview["voting"],
        over_seeds=overview.get("over_seeds") or {},
    )  # fmt: skip
