"""The records of ``modarb reproduce``'s overview: the published counts, the voting replay,
and the stamp (``reproduce.stamp``) that keeps them, with the digest of each, while nothing
they read changed.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from modarb._version import __version__
from modarb.studies.analyse_run import manifest_sha

Progress = Callable[[str], None]


def published_counts(run_dir: Path, label: str) -> list[dict[str, Any]]:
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


def voting_replay(run_dir: Path, modules, say: Progress) -> list[dict[str, Any]]:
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


OVERVIEW_STAMP = "reproduce.stamp"
"""File in the output folder holding the overview's stamp and records (:func:`overview_stamp`,
:func:`reused_overview`)."""


def overview_stamp(parts: dict[str, Any]) -> str:
    """What the overview is a function of: the manifests of every run it reads, the module
    sets the ablation and voting replay play, the options, modarb's version and code."""
    from modarb._jitcache import COMPILED_PACKAGES, source_fingerprint

    body = {
        **{k: v for k, v in parts.items() if k != "runs"},
        "runs": {k: manifest_sha(v) for k, v in parts["runs"].items()},
        "version": __version__,
        "code": source_fingerprint("analysis", "studies", "experiments", *COMPILED_PACKAGES),
    }
    return hashlib.sha256(json.dumps(body, sort_keys=True, default=str).encode()).hexdigest()


def part_stamp(parts: dict[str, Any], runs: dict[str, Any] | None = None) -> str:
    """What one part of the overview (the ablation, the voting replay) is a function of:
    ``parts`` (module checksums, options), the manifests of ``runs`` and modarb's code."""
    from modarb._jitcache import COMPILED_PACKAGES, source_fingerprint

    body = {
        **parts,
        "runs": {k: manifest_sha(v) for k, v in (runs or {}).items()},
        "version": __version__,
        "code": source_fingerprint("studies", "experiments", *COMPILED_PACKAGES),
    }
    return hashlib.sha256(json.dumps(body, sort_keys=True, default=str).encode()).hexdigest()


def kept_part(out: Path, name: str, stamp: str) -> list[dict[str, Any]] | None:
    """The records of part ``name`` (``"ablation"``, ``"voting"``) of the last overview when
    that part was made from ``stamp`` and its records and its file (``NAME.csv``) are as the
    last overview wrote them; else None (the part is computed again). An overview that
    changed only elsewhere (another sweep seed, say) keeps the part."""
    from modarb.experiments.storage import sha256_file

    try:
        last = json.loads((out / OVERVIEW_STAMP).read_text())
        if last["parts"][name] != stamp or records_sha(last["records"]) != last["records_sha256"]:
            return None
        rows = last["records"][name]
        digest = last["files"].get(f"{name}.csv")
        if rows and (digest is None or sha256_file(out / f"{name}.csv") != digest):
            return None
        return rows if isinstance(rows, list) else None
    except (OSError, ValueError, KeyError, TypeError, AttributeError, RecursionError):
        return None  # no stamp, one without parts, or not one of ours


def records_sha(records: Any) -> str:
    """SHA-256 of the overview's records as JSON (sorted keys): what reproduce.stamp
    records beside them, so that records edited since are not trusted."""
    text = json.dumps(records, sort_keys=True, default=json_value)
    return hashlib.sha256(text.encode()).hexdigest()


def reused_overview(out: Path, stamp: str, say: Progress) -> dict[str, Any] | None:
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
        if changed or records_sha(records) != last["records_sha256"]:
            what = ", ".join(changed) if changed else f"the records in {OVERVIEW_STAMP}"
            say(f"overview: {what} changed since it was written; computing it again")
            return None
        records["claims"] = {k: [tuple(c) for c in v] for k, v in records["claims"].items()}
        return records
    except (OSError, ValueError, KeyError, TypeError, AttributeError, RecursionError):
        return None  # no stamp, or not one of ours: compute


def json_value(x: Any) -> Any:
    if isinstance(x, np.generic):
        return x.item()
    raise TypeError(f"not a record value: {type(x).__name__}")
