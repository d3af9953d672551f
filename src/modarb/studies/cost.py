"""What a run's module set cost to train, for the report's cost table beside the deep
baselines (:func:`modarb.analysis.report.write_report`'s ``cost``).

Measuring it replays the compiled module training
(:func:`modarb.modules.cost.module_training_cost`): a workflow's step, so it lives here and
not in analysis, which only reads stored results. ``modarb report --baseline`` and
``modarb reproduce`` with baselines call it, and the report stores what it was given as
``cost.json``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from modarb.analysis.run import Run


def module_cost(run: Run) -> dict[str, Any] | None:
    """The module set's training cost (:func:`~modarb.modules.cost.module_training_cost`)
    for the modules file the run's manifest names, or None with the reason in ``"why"``
    when that file is gone or holds other modules."""
    from modarb.modules import load_modules
    from modarb.modules.cost import module_training_cost

    found_mods = run.manifest.get("modules")
    mods: dict[str, Any] = found_mods if isinstance(found_mods, dict) else {}
    path = mods.get("path")
    if not path or not Path(path).is_file():
        return {"why": f"the modules file {path!r} the run names is not there"}
    try:
        found = load_modules(path)
    except ValueError as exc:
        return {"why": f"{path} does not load ({exc})"}
    if found.checksum != mods.get("checksum"):
        return {"why": f"{path} now holds other modules than the run's"}
    try:
        return module_training_cost(found).to_dict()
    except ValueError as exc:
        return {"why": str(exc)}


__all__ = ["module_cost"]
