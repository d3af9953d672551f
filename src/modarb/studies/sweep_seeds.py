"""The thesis's claims over sweep seeds, after ``modarb reproduce`` (``--sweep-seeds``).

For each of the reproduction's runs (``original/run``, ``standard/run``) the same sweep is
played again with other sweep seeds (other maps and predator moves; the same modules, grid
and arbitrators), into ``RUN_FOLDER/../sweep-seeds/seed-S/run`` (resumed like any sweep; the
run's own seed is the run itself). The claims are then tested per seed and on all seeds
together (:mod:`modarb.analysis.seeds`), and written to ``OUT/claims_over_seeds.csv`` and
``OUT/claims_over_seeds.md`` / ``.html``.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from pathlib import Path

RUNS = ("original", "standard")
"""The reproduction's runs whose claims are tested over seeds (those that exist)."""


def claims_over_sweep_seeds(
    out: str | os.PathLike[str],
    seeds: Sequence[int],
    workers: int = 1,
    progress: Callable[[str], None] | None = None,
) -> Path:
    """Play the reproduction in ``out``'s runs again with each of ``seeds`` (sweep seeds)
    and write the claims' verdicts per seed, combined and seed-sensitive; returns the
    Markdown path. ``ValueError`` if ``out`` holds no reproduction run or ``seeds`` is
    empty."""
    import pyarrow as pa
    import pyarrow.csv as pacsv

    from modarb._atomic import atomic_write
    from modarb.analysis import document as doc
    from modarb.analysis.run import load_run, on_thesis_axis
    from modarb.analysis.seeds import claims_over_seeds, seed_rows
    from modarb.experiments import SweepConfig, run_sweep
    from modarb.modules import load_modules

    out = Path(out)
    seeds = tuple(dict.fromkeys(int(s) for s in seeds))
    if not seeds:
        raise ValueError("sweep_seeds: need at least one seed")
    say = progress or (lambda _line: None)
    rows: list[list[str]] = []
    for label in RUNS:
        base = out / label / "run"
        if not (base / "config.toml").is_file():
            continue
        config = SweepConfig.from_toml(base / "config.toml")
        modules_path = out / label / "modules.npz"
        modules = load_modules(modules_path)
        by_seed = {}
        for s in seeds:
            run_dir = base
            if s != config.seed:
                run_dir = out / label / "sweep-seeds" / f"seed-{s}" / "run"
                say(f"{label}, sweep seed {s}: {config.n_trials} trials into {run_dir}")
                cfg = config.updated(seed=s, workers=workers)
                run_sweep(cfg, modules, run_dir, modules_path=modules_path)
            by_seed[s] = on_thesis_axis(load_run(run_dir)).trials
        rows += seed_rows(label, claims_over_seeds(by_seed))
    if not rows:
        raise ValueError(
            f"out: {str(out)!r} holds no reproduction run (original/run, standard/run)"
        )
    header = ["run", "claim", *(f"seed {s}" for s in seeds), "combined", "seed-sensitive"]
    table = pa.table({h: [r[i] for r in rows] for i, h in enumerate(header)})
    atomic_write(out / "claims_over_seeds.csv", lambda fh: pacsv.write_csv(table, fh))
    blocks = [
        doc.Heading(1, "The thesis's claims over sweep seeds"),
        doc.Para(
            f"Each run's sweep played with the sweep seeds {', '.join(map(str, seeds))} (other "
            "maps and predator moves; the same modules, grid and arbitrators). 'seed S' is a "
            "claim's verdict on that seed's trials alone; 'combined' its verdict on every "
            "seed's trials together, each seed's maps added as further maps of the same "
            "settings with every pair of arbitrators kept within its seed, so the same paired "
            "tests run on all the maps; 'seed-sensitive' marks a claim whose verdict is not "
            "the same at every seed: its single-seed verdict rests on the maps drawn."
        ),
        doc.Table(header, rows),
    ]
    return doc.write(out, blocks, "The thesis's claims over sweep seeds", "claims_over_seeds")[0]


__all__ = ["RUNS", "claims_over_sweep_seeds"]
