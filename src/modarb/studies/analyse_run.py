"""A run's analysis inside a study: its summary, figures and report, kept while nothing they
read changed (``analysis.stamp``), and the thesis's claims checked on it.

:func:`analyse_step` is the step :func:`modarb.studies.reproduce.plan` gives the worker
process for each finished run.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from modarb._atomic import atomic_write
from modarb._version import __version__

Progress = Callable[[str], None]


def analyse(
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
    stamp = analysis_stamp(run_dir, extra, baselines, seed_runs)
    figures_stamp = analysis_stamp(run_dir, None, baselines, seed_runs)
    found = last_analysis(run_dir)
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


def last_analysis(run_dir: Path) -> tuple[dict[str, Any], list[Path]] | None:
    """The record of ``run_dir``'s last analysis (``analysis.stamp``) and the files it
    wrote, or None when there is no stamp or not one of ours."""
    try:
        last = json.loads((run_dir / ANALYSIS_STAMP).read_text())
        return last, [run_dir / f for f in last["files"]]
    except (OSError, ValueError, KeyError, TypeError, RecursionError):
        return None  # no stamp, or not one of ours (a nested one too): analyse again


def _up_to_date(found: tuple[dict[str, Any], list[Path]] | None, stamp: str) -> bool:
    """Whether the last analysis (:func:`last_analysis`) was made from ``stamp`` and its
    files are all there."""
    return (
        found is not None and found[0].get("stamp") == stamp and all(f.is_file() for f in found[1])
    )


ANALYSIS_MODULES = [
    "modarb.analysis.figures",
    "modarb.analysis.report",
    "modarb.analysis.published",
    "modarb.analysis.published_report",
    "modarb.analysis.claims",
    "modarb.analysis.overview",
    "scipy.stats",
]
"""What the analyses import (matplotlib, scipy): the worker and this process load them
before the first sweep."""


ANALYSIS_STAMP = "analysis.stamp"
"""File in a run folder holding :func:`analysis_stamp` of its last analysis."""


def manifest_sha(folder: str | os.PathLike[str]) -> str:
    """SHA-256 of a run folder's ``manifest.json`` (which lists its chunks' SHA-256), or ""
    when it has none."""
    path = Path(folder) / "manifest.json"
    return hashlib.sha256(path.read_bytes()).hexdigest() if path.is_file() else ""


def analysis_stamp(run_dir: Path, extra: dict[str, Any] | None, baselines, seed_runs) -> str:
    """What a run's summary, figures and report are a function of: the run's manifest (its
    chunks' SHA-256), those of the seed runs and baselines folded in, the caller's facts and
    the code of modarb that reads them. A rerun whose stamp matches leaves them as they are;
    one whose stamp without the facts (``extra=None``: what the summary and figures read)
    matches rewrites the report only."""
    from modarb._jitcache import COMPILED_PACKAGES, source_fingerprint

    parts = {
        "run": manifest_sha(run_dir),
        "seed_runs": [manifest_sha(p) for p in seed_runs],
        "baselines": [manifest_sha(p) for p in baselines],
        "extra": extra,
        "version": __version__,
        "code": source_fingerprint("analysis", "studies", *COMPILED_PACKAGES),
    }
    return hashlib.sha256(json.dumps(parts, sort_keys=True, default=str).encode()).hexdigest()


def claims_of(run_dir: Path) -> dict[str, list[tuple[str, str, str]]]:
    from modarb.analysis.claims import check_claims
    from modarb.analysis.report import on_thesis_axis, rules_of, with_published_reward
    from modarb.analysis.run import load_run

    run = on_thesis_axis(load_run(run_dir))
    out = {rules_of(run): [(c.key, c.title, c.verdict) for c in check_claims(run.trials)]}
    if rules_of(run) == "original":
        pub = check_claims(with_published_reward(run.trials))
        out["original, published reward"] = [(c.key, c.title, c.verdict) for c in pub]
    return out


def analyse_step(run_dir: Path, extra, label: str, seed_runs, baselines=(), *, say) -> dict:
    """A run's summary, figures and report, and the claims checked on it."""
    summary, figures, report, joint = analyse(
        run_dir, extra, say, label, tuple(baselines), list(seed_runs)
    )
    result = {
        "summary": summary,
        "figures": figures,
        "report": report,
        "claims": claims_of(run_dir),
    }
    if joint is not None:
        result["headline_trials"] = joint.combined.trials
    return result
