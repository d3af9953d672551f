"""The thesis's claims over sweep seeds (``modarb reproduce --sweep-seeds``).

For each of the reproduction's runs (``original/run``, ``standard/run``) the same sweep is
played again with other sweep seeds (other maps and predator moves; the same modules, grid
and arbitrators), into ``OUT/LABEL/sweep-seeds/seed-S/run`` (:func:`sweep_at_seed`, resumed
like any sweep; the run's own seed is the run itself). The claims are then tested per seed
and on all seeds together (:mod:`modarb.analysis.seeds`), and written to
``OUT/claims_over_seeds.csv`` and ``OUT/claims_over_seeds.md`` / ``.html``.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from pathlib import Path

RUNS = ("original", "standard")
"""The reproduction's runs whose claims are tested over seeds (those that exist)."""

Progress = Callable[[str], None]


def seed_run_dir(out: str | os.PathLike[str], label: str, seed: int) -> Path:
    """The run folder of ``label``'s sweep played with sweep seed ``seed``: the run itself
    when that is its own seed."""
    from modarb.experiments import SweepConfig

    base = Path(out) / label / "run"
    if SweepConfig.from_toml(base / "config.toml").seed == seed:
        return base
    return Path(out) / label / "sweep-seeds" / f"seed-{seed}" / "run"


def sweep_at_seed(
    out: str | os.PathLike[str],
    label: str,
    seed: int,
    workers: int | None = None,
    *,
    say: Progress = lambda _line: None,
) -> float:
    """Play ``OUT/label/run``'s sweep again with sweep seed ``seed`` (or resume it; nothing
    when the run has that seed or it is complete); returns the wall seconds."""
    import time

    from modarb.experiments import SweepConfig, run_sweep
    from modarb.modules import load_modules

    out = Path(out)
    run_dir = seed_run_dir(out, label, seed)
    base = out / label / "run"
    if run_dir == base:
        return 0.0
    config = SweepConfig.from_toml(base / "config.toml").updated(seed=seed, workers=workers)
    modules_path = out / label / "modules.npz"
    name = f"{label}, sweep seed {seed}"

    started = []

    def progress(p) -> None:  # two lines: when it starts and when it ends
        if p.resumed_chunks == p.chunks_total:
            return  # stored already
        if not started:
            started.append(True)
            say(f"{name}: {config.n_trials} trials into {run_dir}")
        if p.chunks_done == p.chunks_total:
            say(f"{name}: {p.trials_done} trials in {p.elapsed:.1f} s")

    t0 = time.perf_counter()
    run_sweep(config, load_modules(modules_path), run_dir, modules_path=modules_path,
              progress=progress)  # fmt: skip
    return time.perf_counter() - t0


CLAIMS_FILE = "claims.json"
"""File in a run folder holding the claims' verdicts on its trials (:func:`run_verdicts`)."""


def run_verdicts(run_dir: str | os.PathLike[str]) -> dict[str, str]:
    """The thesis's claims' verdicts on one run's trials (on the thesis's axis): claim key
    -> verdict. Kept in ``RUN/claims.json`` with a stamp of what they were made from (the
    run's manifest, modarb's code) and of the verdicts themselves, and read from there while
    the stamp holds (an edited verdict does not), so that each seed's verdicts are checked
    once, as soon as its sweep is stored."""
    import hashlib
    import json

    from modarb._atomic import atomic_write
    from modarb._jitcache import source_fingerprint
    from modarb._version import __version__
    from modarb.analysis.claims import check_claims
    from modarb.analysis.run import load_run, on_thesis_axis
    from modarb.studies.analyse_run import manifest_sha

    run_dir = Path(run_dir)
    made_of = {"run": manifest_sha(run_dir), "code": source_fingerprint("analysis"),
               "version": __version__}  # fmt: skip

    def stamp_of(verdicts: dict[str, str]) -> str:  # what they were made from, and they
        body = json.dumps({**made_of, "verdicts": verdicts}, sort_keys=True)
        return hashlib.sha256(body.encode()).hexdigest()

    try:
        body = json.loads((run_dir / CLAIMS_FILE).read_text())
        if body["stamp"] == stamp_of(body["verdicts"]) and all(
            isinstance(v, str) for v in body["verdicts"].values()
        ):
            return dict(body["verdicts"])
    except (OSError, ValueError, KeyError, TypeError, AttributeError, RecursionError):
        pass  # none yet, stale, edited, or not one of ours: check them
    trials = on_thesis_axis(load_run(run_dir)).trials
    verdicts = {c.key: c.verdict for c in check_claims(trials)}
    text = json.dumps({"stamp": stamp_of(verdicts), "verdicts": verdicts}, indent=1)
    atomic_write(run_dir / CLAIMS_FILE, lambda fh: fh.write(text.encode()))
    return verdicts


def claims_at_seed(
    out: str | os.PathLike[str], labels: Sequence[str], seed: int, *, say: Progress
) -> None:
    """A step: the claims' verdicts on each of ``labels``' runs at sweep seed ``seed``
    (:func:`run_verdicts`), checked once that seed's sweeps are stored."""
    for label in labels:
        run_verdicts(seed_run_dir(out, label, seed))


def over_seeds_table(
    out: str | os.PathLike[str], seeds: Sequence[int]
) -> tuple[list[str], list[list[str]]]:
    """The header and rows of the claims' verdicts per seed, combined and seed-sensitive,
    of every run of ``out`` whose sweeps at ``seeds`` are stored (:func:`sweep_at_seed`)."""
    from modarb.analysis.run import load_run, on_thesis_axis
    from modarb.analysis.seeds import claims_over_seeds, seed_rows

    out = Path(out)
    rows: list[list[str]] = []
    for label in RUNS:
        if not (out / label / "run" / "config.toml").is_file():
            continue
        runs = {s: seed_run_dir(out, label, s) for s in seeds}
        per_seed = {s: run_verdicts(r) for s, r in runs.items()}
        by_seed = {s: on_thesis_axis(load_run(r)).trials for s, r in runs.items()}
        rows += seed_rows(label, claims_over_seeds(by_seed, per_seed))
    header = ["run", "claim", *(f"seed {s}" for s in seeds), "combined", "seed-sensitive"]
    return header, rows


OVER_SEEDS_TEXT = (
    "Each run's sweep played with the sweep seeds {seeds} (other maps and predator moves; "
    "the same modules, grid and arbitrators). 'seed S' is a claim's verdict on that seed's "
    "trials alone; 'combined' its verdict on every seed's trials together, each seed's maps "
    "added as further maps of the same settings with every pair of arbitrators kept within "
    "its seed, so the same paired tests run on all the maps; 'seed-sensitive' marks a claim "
    "whose verdict is not the same at every seed: its single-seed verdict rests on the maps "
    "drawn."
)
"""How the table of :func:`over_seeds_table` reads (``{seeds}``: the seeds)."""


def write_over_seeds(
    out: str | os.PathLike[str], seeds: Sequence[int], header: list[str], rows: list[list[str]]
) -> Path:
    """Write ``OUT/claims_over_seeds.csv``, ``.md`` and ``.html``; returns the Markdown."""
    import pyarrow as pa
    import pyarrow.csv as pacsv

    from modarb._atomic import atomic_write
    from modarb.analysis import document as doc

    out = Path(out)
    table = pa.table({h: [r[i] for r in rows] for i, h in enumerate(header)})
    atomic_write(out / "claims_over_seeds.csv", lambda fh: pacsv.write_csv(table, fh))
    blocks = [
        doc.Heading(1, "The thesis's claims over sweep seeds"),
        doc.Para(OVER_SEEDS_TEXT.format(seeds=", ".join(map(str, seeds)))),
        doc.Table(header, rows),
    ]
    return doc.write(out, blocks, "The thesis's claims over sweep seeds", "claims_over_seeds")[0]


def claims_over_sweep_seeds(
    out: str | os.PathLike[str],
    seeds: Sequence[int],
    workers: int | None = None,
    progress: Progress | None = None,
) -> Path:
    """Play the reproduction in ``out``'s runs again with each of ``seeds`` (sweep seeds)
    and write the claims' verdicts per seed, combined and seed-sensitive; returns the
    Markdown path. ``ValueError`` if ``out`` holds no reproduction run or ``seeds`` is
    empty."""
    out = Path(out)
    seeds = tuple(dict.fromkeys(int(s) for s in seeds))
    if not seeds:
        raise ValueError("sweep_seeds: need at least one seed")
    say = progress or (lambda _line: None)
    labels = [r for r in RUNS if (out / r / "run" / "config.toml").is_file()]
    if not labels:
        raise ValueError(
            f"out: {str(out)!r} holds no reproduction run (original/run, standard/run)"
        )
    for label in labels:
        for s in seeds:
            sweep_at_seed(out, label, s, workers, say=say)
    header, rows = over_seeds_table(out, seeds)
    return write_over_seeds(out, seeds, header, rows)


__all__ = [
    "CLAIMS_FILE",
    "RUNS",
    "claims_at_seed",
    "claims_over_sweep_seeds",
    "over_seeds_table",
    "run_verdicts",
    "seed_run_dir",
    "sweep_at_seed",
    "write_over_seeds",
]
