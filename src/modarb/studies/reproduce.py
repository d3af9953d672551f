"""Reproduce the thesis end to end: the experiment as it was run, then as its text reads.

:func:`reproduce` is what ``modarb reproduce`` runs. Its output folder holds::

    DIR/
      original/              the thesis as it was run (the default, and the headline)
        modules.npz          the original Q tables, imported from the package
        run/                 original rules, chase probability 0:0.5:0.05 (the thesis's
                             0.5 .. 1.0), combination, selection and voting (greedy)
          summary.*, figures/*.png, report.md, report.html (with the published comparison)
      trained/seed-K/        modules trained by modarb under the original procedure, played
                             under the original rules (combination, selection): trials and
                             summary (``modarb plot`` draws their figures and report)
      standard/              today's rules as the text reads, on the text's axis
        modules.npz, run/    (modarb's own training with the first training seed, the
                             standard rules); its report's aggregate statistics fold in
        seed-K/              the same sweep with modules of each further training seed K
          modules.npz, run/  (trials and summary)
      ablation.csv           each original rule switched back to the text alone (paired)
      voting.csv             greedy against softmax voting on the original run's maps
      report.md, report.html the overview: published comparisons, ablation, claims

Every part is reused when it is complete and matches: a sweep, a run's summary, figures and
report when nothing they read has changed (``analysis.stamp``: the run's manifest, the
caller's facts, modarb's code; when only the facts changed, the report alone is rewritten),
and the overview with its records (published counts, voting replay, ablation, claims) when
no run, module set, option or code changed (``reproduce.stamp``); an interrupted sweep
resumes.
"""

from __future__ import annotations

import csv
import hashlib
import importlib
import json
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from modarb._atomic import atomic_write
from modarb._version import __version__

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


def parse_seeds(text: str | int | Sequence[int], name: str = "train_seeds") -> tuple[int, ...]:
    """Training seeds from ``"0:5"`` (0, 1, 2, 3, 4: start and end, the end left out, as a
    Python range), ``"0,3,7"``, ``"4"`` or a sequence of integers; ``ValueError`` naming
    ``name`` unless they are distinct integers >= 0, at least one.

    >>> parse_seeds("0:5"), parse_seeds("3,1"), parse_seeds(2)
    ((0, 1, 2, 3, 4), (3, 1), (2,))
    """
    from modarb.domain.rng import MAX_SEED

    allowed = (
        f"{name} must be distinct integers >= 0 as 'START:END' (END left out), 'A,B,...' or 'N'"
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
                        f"{MAX_TRAIN_SEEDS} (each trains a module set and plays a sweep)"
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
        raise ValueError(
            f"{name}: {len(seeds):,} seeds, more than {MAX_TRAIN_SEEDS} (each trains a module "
            f"set and plays a sweep)"
        )
    if max(seeds) > MAX_SEED - 16:  # each set's classes train on seed + class index
        raise ValueError(f"{name} must be below 2**63 - 16, got {max(seeds)}")
    return seeds


def _analyse(
    run_dir: Path, extra: dict[str, Any], say: Progress, label: str, baselines=(), seed_runs=()
):
    from modarb.analysis.figures import draw_all, draw_run
    from modarb.analysis.report import write_report
    from modarb.analysis.run import load_run
    from modarb.analysis.summary import write_summary
    from modarb.studies.cost import module_cost

    joint = None
    if baselines:
        from modarb.analysis.joint import join_baselines

        joint = join_baselines(load_run(run_dir), list(baselines))
        say(f"baselines: {', '.join(b.name for b in joint.baselines)} played this sweep's maps")
    stamp = _analysis_stamp(run_dir, extra, baselines, seed_runs)
    figures_stamp = _analysis_stamp(run_dir, None, baselines, seed_runs)
    found = _last_analysis(run_dir)
    if _up_to_date(found, stamp):
        say(f"{label}: summary, figures and report are up to date (nothing they read changed)")
        figures = [f for f in found[1] if f.suffix == ".png"]
        return run_dir / "summary.parquet", figures, run_dir / "report.md", joint
    draw = True
    if found is not None:
        last, files = found
        try:
            pictures = [run_dir / f for f in last["pictures"]]
            if last["figures_stamp"] == figures_stamp and all(
                f.is_file() for f in files + pictures
            ):
                draw = False  # only the caller's facts changed: the summary and figures stand
        except (KeyError, TypeError):
            pass  # not one of ours: analyse
    if draw:
        say(f"{label}: summary, figures and report")
        summary = write_summary(run_dir, baselines)
        figures = draw_run(joint.combined) if joint is not None else draw_all(run_dir)
    else:
        say(f"{label}: summary and figures are up to date; report")
        summary = run_dir / "summary.parquet"
        figures = [f for f in files if f.suffix == ".png"]
    cost = module_cost(joint.sweep) if joint is not None else None
    report = write_report(
        run_dir,
        extra=extra,
        baselines=baselines,
        redraw=False,
        seed_runs=seed_runs,
        draw=draw,
        cost=cost,
    )
    written = [summary, report, report.with_suffix(".html"), *figures]
    body = {
        "stamp": stamp,
        "figures_stamp": figures_stamp,
        "files": [Path(f).relative_to(run_dir).as_posix() for f in written],
        "pictures": sorted(
            f.relative_to(run_dir).as_posix() for f in run_dir.glob("figures/*.png")
        ),
    }
    atomic_write(run_dir / ANALYSIS_STAMP, lambda fh: fh.write(json.dumps(body, indent=1).encode()))
    return summary, figures, report, joint


def _last_analysis(run_dir: Path) -> tuple[dict[str, Any], list[Path]] | None:
    """The record of ``run_dir``'s last analysis (``analysis.stamp``) and the files it
    wrote, or None when there is no stamp or not one of ours."""
    try:
        last = json.loads((run_dir / ANALYSIS_STAMP).read_text())
        return last, [run_dir / f for f in last["files"]]
    except (OSError, ValueError, KeyError, TypeError, RecursionError):
        return None  # no stamp, or not one of ours (a nested one too): analyse again


def _up_to_date(found: tuple[dict[str, Any], list[Path]] | None, stamp: str) -> bool:
    """Whether the last analysis (:func:`_last_analysis`) was made from ``stamp`` and its
    files are all there."""
    return (
        found is not None and found[0].get("stamp") == stamp and all(f.is_file() for f in found[1])
    )


def _analysed(run_dir: Path, extra: dict[str, Any], seed_runs) -> bool:
    """True when ``run_dir``'s summary, figures and report are up to date (no baselines)."""
    return _up_to_date(_last_analysis(run_dir), _analysis_stamp(run_dir, extra, (), seed_runs))


ANALYSIS_MODULES = [
    "modarb.analysis.figures",
    "modarb.analysis.report",
    "modarb.analysis.published",
    "modarb.analysis.published_report",
    "modarb.analysis.claims",
    "modarb.analysis.overview",
    "scipy.stats",
]
"""What the analyses import (matplotlib, scipy): the analyses' worker and the main process
load them before the first sweep."""


def _analyses_worker(say: Progress):
    """The analyses' worker (:func:`modarb.studies.jobs.start`), its first job importing
    :data:`ANALYSIS_MODULES`; ``None`` on one core."""
    from modarb.studies import jobs

    worker = jobs.start(say)
    if worker is not None:
        worker.submit({"kind": "import", "modules": ANALYSIS_MODULES})
    return worker


ANALYSIS_STAMP = "analysis.stamp"
"""File in a run folder holding :func:`_analysis_stamp` of its last analysis."""


def _manifest_sha(folder: str | os.PathLike[str]) -> str:
    """SHA-256 of a run folder's ``manifest.json`` (which lists its chunks' SHA-256), or ""
    when it has none."""
    path = Path(folder) / "manifest.json"
    return hashlib.sha256(path.read_bytes()).hexdigest() if path.is_file() else ""


def _analysis_stamp(run_dir: Path, extra: dict[str, Any] | None, baselines, seed_runs) -> str:
    """What a run's summary, figures and report are a function of: the run's manifest (its
    chunks' SHA-256), those of the seed runs and baselines folded in, the caller's facts and
    the code of modarb that reads them. A rerun whose stamp matches leaves them as they are;
    one whose stamp without the facts (``extra=None``: what the summary and figures read)
    matches rewrites the report only."""
    from modarb._jitcache import COMPILED_PACKAGES, source_fingerprint

    parts = {
        "run": _manifest_sha(run_dir),
        "seed_runs": [_manifest_sha(p) for p in seed_runs],
        "baselines": [_manifest_sha(p) for p in baselines],
        "extra": extra,
        "version": __version__,
        "code": source_fingerprint("analysis", "studies", *COMPILED_PACKAGES),
    }
    return hashlib.sha256(json.dumps(parts, sort_keys=True, default=str).encode()).hexdigest()


def _published_counts(run_dir: Path, label: str) -> list[dict[str, Any]]:
    from modarb.analysis.published import compare_all
    from modarb.analysis.run import load_run
    from modarb.analysis.summary import summarize

    out = []
    for c in compare_all(summarize(load_run(run_dir).trials)):
        out.append(
            {
                "modules": label,
                "arbitrator": c.arbitrator,
                "settings": c.n_settings,
                "differ": c.n_differ,
                "differ_holm": c.n_differ_holm,
                "expected": c.expected_by_chance,
            }
        )
    return out


def _claims(run_dir: Path) -> dict[str, list[tuple[str, str, str]]]:
    from modarb.analysis.claims import check_claims
    from modarb.analysis.report import on_thesis_axis, rules_of, with_published_reward
    from modarb.analysis.run import load_run

    run = on_thesis_axis(load_run(run_dir))
    out = {rules_of(run): [(c.key, c.title, c.verdict) for c in check_claims(run.trials)]}
    if rules_of(run) == "original":
        pub = check_claims(with_published_reward(run.trials))
        out["original, published reward"] = [(c.key, c.title, c.verdict) for c in pub]
    return out


def _voting(run_dir: Path, modules, say: Progress) -> list[dict[str, Any]]:
    """Greedy voting (the original profile's default), softmax voting (tau 1, what the
    original config.py sets) and combination on the original run's own maps: success per
    task band on the thesis's axis."""
    from modarb.analysis.claims import difficulty_bands
    from modarb.analysis.metrics import arbitrator_codes, distinct_settings
    from modarb.analysis.run import load_run
    from modarb.domain.config import THESIS_AXIS_OFFSET
    from modarb.engine import run_trials

    trials = load_run(run_dir).trials
    names, codes = arbitrator_codes(trials)
    if not {"voting", "combination"} <= set(names):
        return []
    col = {c: trials.column(c).to_numpy(zero_copy_only=False) for c in trials.column_names}
    v = codes == names.index("voting")
    is_comb = codes == names.index("combination")
    soft = run_trials(
        modules, "voting", col["seed"][v], col["p_obstacle"][v], col["p_chase"][v],
        rules="original", tau=1.0,
    )  # fmt: skip
    say("voting: softmax voting (tau 1) replayed on the original run's maps")
    pc_thesis = np.round(col["p_chase"] + THESIS_AXIS_OFFSET, 9)
    pairs, of_trial = distinct_settings(col["p_obstacle"], pc_thesis)
    settings = [(float(a), float(b)) for a, b in pairs.tolist()]
    bands, _ = difficulty_bands(set(settings))
    rows = []
    for band, members in bands.items():
        member = set(members)
        mask = np.isin(of_trial, [k for k, s in enumerate(settings) if s in member])
        row: dict[str, Any] = {"band": band, "settings": len(members)}
        for name, sel, succ in (
            ("combination", mask & is_comb, col["success"]),
            ("voting (greedy)", mask & v, col["success"]),
        ):
            row[name] = float(np.mean(succ[sel])) if sel.any() else float("nan")
        sm = mask[v]
        row["voting (softmax)"] = float(np.mean(soft.success[sm])) if sm.any() else float("nan")
        row["trials"] = int(sm.sum())
        rows.append(row)
    return rows


def _write_csv(path: Path, rows: list[dict[str, Any]]) -> None:

    if not rows:
        return

    def write(fh) -> None:
        import io

        text = io.StringIO()
        w = csv.DictWriter(text, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
        fh.write(text.getvalue().encode())

    atomic_write(path, write)


def _trained_original(
    out: Path, seeds: Sequence[int], maps: int, config_kw, say: Progress, pretrained=None
) -> list[tuple[str, Path]]:
    """Modules trained by modarb under the original procedure, one folder per training seed,
    played under the original rules; returns ``(label, run folder)`` of each.
    ``pretrained``: as :func:`_modules`."""
    from modarb.domain.config import WorldConfig
    from modarb.experiments import SweepConfig
    from modarb.modules import load_modules

    runs = []
    for k in seeds:
        folder = out / "trained" / f"seed-{k}"
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / "modules.npz"
        if path.exists():
            modules = load_modules(path)
            if str(path) not in (pretrained or {}):
                say(f"trained: reusing {path}")
        else:
            modules, seconds = train_set("original", k)
            modules.save(path)
            say(f"trained: seed {k} trained in {seconds:.1f} s into {path}")
        config = SweepConfig(
            arbitrators=("combination", "selection"),
            maps=maps,
            world=WorldConfig(rules="original"),
            **config_kw,
        )
        _sweep(config, modules, folder / "run", path, say, f"trained seed {k}")
        runs.append((f"trained by modarb, seed {k}", folder / "run"))
    return runs


OVERVIEW_STAMP = "reproduce.stamp"
"""File in the output folder holding the overview's stamp and records (:func:`_overview`)."""


def _overview_stamp(parts: dict[str, Any]) -> str:
    """What the overview is a function of: the manifests of every run it reads, the module
    sets the ablation and voting replay play, the options, modarb's version and code."""
    from modarb._jitcache import COMPILED_PACKAGES, source_fingerprint

    body = {
        **{k: v for k, v in parts.items() if k != "runs"},
        "runs": {k: _manifest_sha(v) for k, v in parts["runs"].items()},
        "version": __version__,
        "code": source_fingerprint("analysis", "studies", "experiments", *COMPILED_PACKAGES),
    }
    return hashlib.sha256(json.dumps(body, sort_keys=True, default=str).encode()).hexdigest()


def _records_sha(records: Any) -> str:
    """SHA-256 of the overview's records as JSON (sorted keys): what reproduce.stamp
    records beside them, so that records edited since are not trusted."""
    text = json.dumps(records, sort_keys=True, default=_json_value)
    return hashlib.sha256(text.encode()).hexdigest()


def _reused_overview(out: Path, stamp: str, say: Progress) -> dict[str, Any] | None:
    """The records of the last overview when its stamp is ``stamp``, its records are the
    ones it wrote (their digest) and its files are all there as it wrote them (each file's
    digest), else None: then the overview is computed again."""
    from modarb.experiments.storage import sha256_file

    try:
        last = json.loads((out / OVERVIEW_STAMP).read_text())
        if last["stamp"] != stamp:
            return None
        files, records = last["files"], last["records"]
        if not isinstance(files, dict):
            return None  # a stamp of an earlier version, without digests
        changed = [
            f for f, d in files.items() if not (out / f).is_file() or sha256_file(out / f) != d
        ]
        if changed or _records_sha(records) != last["records_sha256"]:
            what = ", ".join(changed) if changed else f"the records in {OVERVIEW_STAMP}"
            say(f"overview: {what} changed since it was written; computing it again")
            return None
        records["claims"] = {k: [tuple(c) for c in v] for k, v in records["claims"].items()}
        return records
    except (OSError, ValueError, KeyError, TypeError, AttributeError, RecursionError):
        return None  # no stamp, or not one of ours: compute


def _json_value(x: Any) -> Any:
    if isinstance(x, np.generic):
        return x.item()
    raise TypeError(f"not a record value: {type(x).__name__}")


def reproduce(
    out_dir: str | os.PathLike[str] = "runs/reproduce",
    maps: int = 300,
    workers: int | None = None,
    seed: int = 0,
    progress: Progress | None = None,
    p_obstacle: Any = None,
    p_chase: Any = None,
    train_seed: int | None = None,
    baselines: Sequence[str | os.PathLike[str]] = (),
    ablation_maps: int = 1000,
    trained_seeds: Sequence[int] | None = None,
    standard: bool = True,
    train_seeds: str | Sequence[int] = (0, 1, 2),
) -> ReproduceResult:
    """Reproduce the thesis as it was run, then as its text reads (see the module docstring).

    ``maps`` is the number of random maps per setting (thesis: 300), ``workers`` the local
    worker processes, ``seed`` the sweeps' root seed. ``p_obstacle`` / ``p_chase`` override the
    grids (``p_chase`` on the thesis's axis; the original runs play it minus 0.5), for quick
    checks. ``train_seeds`` (:func:`parse_seeds`) are the seeds of every module set modarb
    trains: one run under the original procedure each (``trained/seed-K/``), and one
    standard run each, the first in ``standard/`` (the headline) and the rest in
    ``standard/seed-K/``, all folded into the standard report's aggregate statistics. The
    older options still work and take precedence for their part: ``train_seed`` alone seeds
    the standard run (one training seed), ``trained_seeds`` the runs under the original
    procedure (empty: none). ``ablation_maps`` maps per ablation
    cell (0: no ablation). ``baselines`` (``modarb baseline`` folders) are evaluated on the
    standard run's maps. Raises ``ValueError`` for bad options, files that fail their
    checksum, or folders that hold other runs.
    """
    from modarb.domain.config import ORIGINAL_P_CHASE, THESIS_AXIS_OFFSET, WorldConfig, check_int
    from modarb.experiments import SweepConfig
    from modarb.experiments.ablation import MAX_ABLATION_MAPS
    from modarb.experiments.storage import take_lock

    say = progress or (lambda _msg: None)
    seeds = parse_seeds(train_seeds)
    std_seeds = seeds if train_seed is None else parse_seeds(train_seed, "train_seed")
    orig_seeds = seeds if trained_seeds is None else tuple(trained_seeds)
    orig_grids: dict[str, Any] = {"p_chase": ORIGINAL_P_CHASE}
    std_grids: dict[str, Any] = {}
    if p_obstacle is not None:
        orig_grids["p_obstacle"] = std_grids["p_obstacle"] = p_obstacle
    if p_chase is not None:
        std_grids["p_chase"] = p_chase
        orig_grids["p_chase"] = _thesis_grid(p_chase, -THESIS_AXIS_OFFSET)
    common = {"workers": workers, "seed": seed}
    orig_config = SweepConfig(
        maps=maps, world=WorldConfig(rules="original"), **orig_grids, **common
    )
    std_config = SweepConfig(maps=maps, **std_grids, **common)
    check_int(ablation_maps, "ablation_maps", 0, MAX_ABLATION_MAPS)
    if len(orig_seeds) > MAX_TRAIN_SEEDS:
        raise ValueError(
            f"trained_seeds: {len(orig_seeds):,} runs, more than {MAX_TRAIN_SEEDS} (each "
            f"trains a module set and plays a sweep)"
        )
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ValueError(f"out: {out} exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    # Locked before anything is trained or written: a second reproduction into this folder
    # is refused here, not after it has trained and rewritten module files.
    lock = take_lock(out, REPRODUCE_LOCK, "reproduce")

    # On two cores or more, a worker process compiles the engine (one core's work) while
    # this one trains every module set modarb needs; once either is done, a second worker
    # imports the analyses' libraries on the core that would otherwise wait for the other,
    # then analyses each finished run while the next sweeps play (see modarb.studies.jobs).
    from modarb.studies import jobs

    orig_path = out / "original" / "modules.npz"
    orig_run = out / "original" / "run"
    std_path = out / "standard" / "modules.npz"
    std_run = out / "standard" / "run"
    std_sets = [(std_path, std_run, std_seeds[0])]
    if standard:
        for k in std_seeds[1:]:
            folder = out / "standard" / f"seed-{k}"
            std_sets.append((folder / "modules.npz", folder / "run", k))
    try:
        for path, run_dir, k in std_sets:
            _reusable(path, run_dir, k, lambda _msg: None)  # a refusal comes before any work
    except BaseException:
        lock.close()
        raise
    to_train = [(p, "standard", k) for p, _, k in std_sets if not p.exists()]
    to_train += [
        (p, "original", k)
        for k in orig_seeds
        if not (p := out / "trained" / f"seed-{k}" / "modules.npz").exists()
    ]
    try:
        compiler = jobs.start(say)
    except BaseException:
        lock.close()
        raise
    worker: jobs.Background | None = None  # the analyses' (see above)
    queued: dict[str, tuple[jobs.Background, int]] = {}  # job -> its worker and number there

    def done(name: str) -> tuple[bool, Any]:
        if name not in queued:
            return False, None
        background, k = queued[name]
        return background.result(k)

    def claims_of(name: str, run_dir: Path) -> dict[str, list[tuple[str, str, str]]]:
        """The claims checked on a run: those the worker returned with its analysis when
        that is done, else tested here (rather than wait for the worker)."""
        if name in queued and queued[name][0].ready(queued[name][1]):
            ok, result = done(name)
            if ok and isinstance(result, dict) and isinstance(result.get("claims"), dict):
                return {k: [tuple(c) for c in v] for k, v in result["claims"].items()}
        return _claims(run_dir)

    def finish() -> tuple[Path, list[Path]]:
        """The analyses the worker ran, found complete (or done here if it failed);
        returns the original run's summary and figures."""
        quiet = lambda _msg: None  # noqa: E731
        orig_say = quiet if done("original")[0] else say
        summary, figures, _, _ = _analyse(orig_run, orig_extra, orig_say, "original")
        if "standard" in queued:
            std_say = quiet if done("standard")[0] else say
            _analyse(std_run, std_extra, std_say, "standard", (), seed_runs)
        return summary, figures

    try:
        pretrained: dict[str, float] = {}
        if compiler is not None:
            engine = {
                "kind": "engine",
                "arbitrator": orig_config.arbitrators[0],
                "rules": "original",
            }
            queued["engine"] = (compiler, compiler.submit(engine))
            compiler.close()  # its one job: it ends once the engine is in numba's cache
            say("engine: compiling (or loading from numba's cache) in a worker process")
            from modarb.engine.rollout import compile_leaves

            compile_leaves()  # the worker reaches them later and loads them from the cache
            if to_train:
                from modarb.modules import train_modules

                train_modules(size=3, episodes=1)  # compiles the trainer: the seconds below
            for path, procedure, k in to_train:  # are training's
                modules_k, pretrained[str(path)] = train_set(procedure, k)
                path.parent.mkdir(parents=True, exist_ok=True)
                modules_k.save(path)
                seconds = pretrained[str(path)]
                say(f"modules: {procedure} seed {k} trained in {seconds:.2f} s into {path}")
                if worker is None and compiler.ready(queued["engine"][1]):
                    worker = _analyses_worker(say)  # on the core the engine's worker freed
            for name in ANALYSIS_MODULES:  # needed later; loaded while the engine compiles
                importlib.import_module(name)
            if worker is None:  # (not before: a third process would slow the engine's compile)
                worker = _analyses_worker(say)
            ok, compiled = done("engine")  # compiled into the cache: the sweep loads it
            if ok:
                say(f"engine: ready in {compiled:.1f} s in the worker")

        from modarb.analysis.overview import write_overview  # (matplotlib: after the
        from modarb.analysis.run import load_run  # worker has started)
        from modarb.analysis.summary import headline

        # 1. The thesis as it was run.
        original = _original_modules(orig_path, say)
        seconds = _sweep(orig_config, original, orig_run, orig_path, say, "original")
        orig_extra = {"modules": "the original Q tables (imported)"}
        orig_job = {"run_dir": str(orig_run), "extra": orig_extra, "label": "original"}
        if worker is not None and not _analysed(orig_run, orig_extra, []):
            job = {"kind": "analyse", **orig_job, "seed_runs": []}
            queued["original"] = (worker, worker.submit(job))

        # 2. Today's rules as the text reads.
        modules, reused, train_seconds = _modules(std_path, std_run, say, std_seeds[0], pretrained)
        std_headline = None
        seed_runs: list[Path] = []
        if standard:
            seconds += _sweep(std_config, modules, std_run, std_path, say, "standard")
            for path, run_dir, k in std_sets[1:]:
                path.parent.mkdir(parents=True, exist_ok=True)
                mods_k, _, _ = _modules(path, run_dir, say, k, pretrained)
                seconds += _sweep(std_config, mods_k, run_dir, path, say, f"standard seed {k}")
                seed_runs.append(run_dir)
            std_extra = {
                "modules": _trained_text(modules),
                "training seeds": ", ".join(map(str, std_seeds)),
            }
            if (
                worker is not None
                and not baselines
                and not _analysed(std_run, std_extra, seed_runs)
            ):
                # (with baselines, the analysis joins them here)
                std_job = {"run_dir": str(std_run), "extra": std_extra, "label": "standard"}
                seeds_job = {"seed_runs": [str(r) for r in seed_runs]}
                job = {"kind": "analyse", **std_job, **seeds_job}
                queued["standard"] = (worker, worker.submit(job))
            joint = None
            if "standard" not in queued:
                _, _, _, joint = _analyse(std_run, std_extra, say, "standard", baselines, seed_runs)
            std_headline = headline(
                joint.combined.trials if joint is not None else load_run(std_run).trials
            )

        if worker is not None:
            worker.close()  # no more jobs

        # 3. Modules trained by modarb under the original procedure.
        orig_kw = {**orig_grids, **common}
        trained = _trained_original(out, orig_seeds, maps, orig_kw, say, pretrained)

        headlines = {"original": headline(load_run(orig_run).trials)}
        if std_headline is not None:
            headlines["standard"] = std_headline
        runs = {"original": orig_run, **({"standard": std_run} if standard else {})}

        # 4. The overview: published counts, voting, ablation (which differences explain the
        # gap), claims; reused when nothing it reads changed.
        summarised = [r for _, r in trained] + seed_runs  # summaries only (`modarb plot` draws)
        stamp = _overview_stamp(
            {
                "runs": {
                    **{str(p.relative_to(out)): p for p in (orig_run, *summarised)},
                    **({"standard": std_run} if standard else {}),
                    **{f"baseline {i}": Path(b) for i, b in enumerate(baselines)},
                },
                "modules": [original.checksum, modules.checksum],
                "ablation_maps": ablation_maps,
                "seed": seed,
                "standard": standard,
            }
        )
        records = _reused_overview(out, stamp, say)
        if records is not None:
            summary, figures = finish()
            say("overview: counts, voting, ablation, claims and report are up to date")
            published, voting = records["published"], records["voting"]
            ablation, claims = records["ablation"], records["claims"]
            report = out / "report.md"
        else:
            from modarb.analysis.summary import write_summary

            written = [
                Path(write_summary(r)).relative_to(out) for r in summarised
            ]  # (and summary.csv beside each)
            published = _published_counts(orig_run, "original tables")
            for label, run_dir in trained:
                published += _published_counts(run_dir, label)
            voting = _voting(orig_run, original, say)
            _write_csv(out / "voting.csv", voting)
            ablation: list[dict[str, Any]] = []
            if ablation_maps:
                from modarb.experiments.ablation import run_ablation

                say(
                    f"ablation: each original rule switched back alone, {ablation_maps} maps a cell"
                )
                ablation = run_ablation(
                    original, modules, maps=ablation_maps, seed=seed, progress=say
                )
                _write_csv(out / "ablation.csv", ablation)
            claims = claims_of("original", orig_run)
            if standard:
                claims.update(claims_of("standard", std_run))
            # The overview only links the runs' reports: written while the worker may still
            # be drawing them, then the analyses are waited for.
            report = write_overview(
                out,
                headlines=headlines,
                published=published,
                ablation=ablation,
                claims=claims,
                voting=voting,
                runs=runs,
            )
            summary, figures = finish()
            files = [
                Path(report).relative_to(out),
                Path(report).with_suffix(".html").relative_to(out),
            ]
            files += written + [w.with_suffix(".csv") for w in written]
            tables = (("voting.csv", voting), ("ablation.csv", ablation))
            files += [Path(n) for n, rows in tables if rows]
            from modarb.experiments.storage import sha256_file

            kept = {
                "published": published,
                "voting": voting,
                "ablation": ablation,
                "claims": claims,
            }
            body = {
                "stamp": stamp,
                "files": {f.as_posix(): sha256_file(out / f) for f in files},
                "records": kept,
                "records_sha256": _records_sha(json.loads(json.dumps(kept, default=_json_value))),
            }
            text = json.dumps(body, indent=1, default=_json_value)
            atomic_write(out / OVERVIEW_STAMP, lambda fh: fh.write(text.encode()))
    finally:
        for background in (compiler, worker):
            if background is not None:
                background.stop()
        lock.close()
    return ReproduceResult(
        out_dir=out,
        modules_path=orig_path,
        modules_reused=reused,
        train_seconds=train_seconds,
        run_dir=orig_run,
        sweep_seconds=seconds,
        summary=summary,
        figures=figures,
        report=report,
        report_html=report.with_suffix(".html"),
        headline=headlines["original"],
        standard_run_dir=std_run if standard else None,
        standard_headline=std_headline,
        published=published,
        ablation=ablation,
        claims=claims,
        voting=voting,
    )
