"""A stored run, as the analysis reads it: ``trials.parquet`` and ``manifest.json``.

Analysis never reruns a trial (STYLE principle 7): every number and figure comes from these
two files.
"""

from __future__ import annotations

import copy
import os
import re
from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from modarb.analysis._memo import derived
from modarb.analysis.metrics import SETTING, arbitrator_codes, arbitrator_order, check_trials
from modarb.domain.config import THESIS_AXIS_OFFSET

_COLOUR = re.compile(r"#[0-9a-fA-F]{6}")


@dataclass(frozen=True)
class Run:
    """A run folder's results: its path, trials table and manifest."""

    path: Path
    trials: pa.Table
    manifest: dict[str, Any] = field(default_factory=dict)

    @property
    def arbitrators(self) -> list[str]:
        """Arbitrators present in the trials, in the order the sweep was given them (its
        config's ``arbitrators``, ``--arbitrators``), then any others (e.g. baselines joined)
        in order of appearance; the thesis's three first for a run that records no order."""
        present = arbitrator_codes(self.trials)[0]
        config = self.manifest.get("config")
        given = config.get("arbitrators") if isinstance(config, dict) else None
        if not isinstance(given, list) or not all(isinstance(a, str) for a in given):
            return arbitrator_order(present)
        first = [a for a in dict.fromkeys(given) if a in present]
        return first + [a for a in present if a not in first]

    def recorded_labels(self) -> dict[str, tuple[str | None, str | None]]:
        """``{arbitrator: (label, colour)}`` that the sweep recorded for its user
        arbitrators (their registered label and ``#rrggbb`` colour), so that a report shows
        them without importing their plugin; ``{}`` for a run that recorded none."""
        entries = self.manifest.get("arbitrators")
        out: dict[str, tuple[str | None, str | None]] = {}
        if not isinstance(entries, dict):
            return out
        for name, entry in entries.items():
            if not isinstance(entry, dict):
                continue
            label, colour = entry.get("label"), entry.get("colour")
            label = label if isinstance(label, str) and label.strip() else None
            colour = colour if isinstance(colour, str) and _COLOUR.fullmatch(colour) else None
            if label is not None or colour is not None:
                out[str(name)] = (label, colour)
        return out

    def grid(self) -> tuple[np.ndarray, np.ndarray]:
        """Sorted distinct ``p_obstacle`` and ``p_chase`` values present in the trials."""
        po, pc = (np.unique(self.trials.column(c).to_numpy(zero_copy_only=False)) for c in SETTING)
        return po, pc

    def setting(self, key: str, default: Any = None) -> Any:
        """A setting of the run from its manifest: looked up under ``world`` (size, p_prize,
        max_steps, rules), then ``config.world`` and ``config`` (the resolved sweep config, in
        its present and its earlier flat form), then the top level; ``default`` when none has
        it."""
        config = self.manifest.get("config")
        inner = config.get("world") if isinstance(config, dict) else None
        for sub in (self.manifest.get("world"), inner, config, self.manifest):
            if isinstance(sub, dict) and key in sub:
                return sub[key]
        return default


def load_run(run_dir: str | os.PathLike[str]) -> Run:
    """Read a complete run folder written by :func:`modarb.experiments.run_sweep`.

    Reading goes through :func:`modarb.experiments.load_manifest` and
    :func:`~modarb.experiments.load_trials` (one copy of the storage rules), then checks the
    columns the analysis needs. Raises ``ValueError`` naming the folder for a missing folder,
    an incomplete run, a foreign file or an empty trials table.
    """
    from modarb.experiments import load_manifest, load_trials

    path = Path(run_dir)
    if not path.is_dir():
        raise ValueError(f"run folder {str(path)!r} does not exist")
    key = _content_key(path)
    if key is not None and key in _LOADED:
        _LOADED.move_to_end(key)
        known = _LOADED[key]
        return Run(path=path, trials=known.trials, manifest=copy.deepcopy(known.manifest))
    manifest = load_manifest(path)
    trials = load_trials(path)
    try:
        check_trials(trials)
    except ValueError as exc:
        raise ValueError(f"{str(path)!r}: {exc}") from None
    if trials.num_rows == 0:
        raise ValueError(f"run {str(path)!r} has no trials")
    if key is not None:
        _LOADED[key] = Run(path=path, trials=trials, manifest=copy.deepcopy(manifest))
        while len(_LOADED) > _LOADED_MAX:
            _LOADED.popitem(last=False)
    return Run(path=path, trials=trials, manifest=manifest)


_LOADED: OrderedDict[tuple[str, str, str], Run] = OrderedDict()
"""Runs read lately, by :func:`_content_key`: a run folder read again with the same bytes
gives the same trials table, so what was derived from it (``analysis._memo``) is shared."""
_LOADED_MAX = 8


def _content_key(path: Path) -> tuple[str, str, str] | None:
    """``(folder, SHA-256 of manifest.json, SHA-256 of trials.parquet)``, or None when a file
    cannot be read (:func:`load_run` then reports why)."""
    from modarb.experiments.storage import MANIFEST, TRIALS, sha256_file

    try:
        return (
            str(path.resolve()),
            sha256_file(path / MANIFEST),
            sha256_file(path / TRIALS),
        )
    except OSError:
        return None


def rules_of(run: Run) -> str:
    """The rule set a run was played under ('standard' for runs made before rule sets): the
    manifest's ``world.rules``, else (the earlier flat config) ``config.rules``."""
    rules = run.setting("rules", "standard")
    return rules if isinstance(rules, str) else "standard"


def on_thesis_axis(run: Run) -> Run:
    """``run`` with ``p_chase`` on the thesis's axis: for a run under the original rules, whose
    ``p_chase`` is the chase probability the original loop ran (0 .. 0.5), that plus 0.5, the
    label the thesis's text and figures give it; any other run unchanged."""
    if rules_of(run) != "original":
        return run

    def shift() -> pa.Table:
        pc = run.trials.column("p_chase").to_numpy(zero_copy_only=False)
        shifted = np.round(pc + THESIS_AXIS_OFFSET, 9)
        i = run.trials.column_names.index("p_chase")
        return run.trials.set_column(i, "p_chase", pa.array(shifted, type=pa.float64()))

    # The same shifted table for the same trials, so that what is derived from it is shared.
    return Run(run.path, derived(run.trials, "thesis axis", shift), run.manifest)
