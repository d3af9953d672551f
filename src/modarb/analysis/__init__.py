"""Analysis of stored runs: metrics, intervals, paired tests, figures and the reproduction report.

Everything here reads a run folder written by :func:`modarb.experiments.run_sweep`
(``trials.parquet``, ``manifest.json``) and never reruns a trial:

* :func:`summarize` / :func:`write_summary`: per arbitrator and setting, with 95 % intervals;
* :func:`draw_all`: the thesis's Figures 4, 5 and 7-10 as PNG files;
* :func:`write_report`: our results beside the thesis's, with paired tests of its claims
  (built from :mod:`modarb.analysis.document`'s blocks).

The studies that run trials and then call these (``modarb reproduce``, ``optimal-gap``,
``refine-study``) are in :mod:`modarb.studies`.

Names are imported on first use, so ``import modarb.analysis`` stays cheap (matplotlib and
scipy.stats load only when a figure or a test is needed).
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "summarize": "summary",
    "summarize_by_difficulty": "summary",
    "headline": "summary",
    "write_summary": "summary",
    "draw_all": "figures",
    "write_report": "report",
    "check_claims": "claims",
    "check_values": "claims",
    "compare_settings": "compare",
    "pooled_test": "compare",
    "paired_samples": "compare",
    "wilson_interval": "stats",
    "mean_interval": "stats",
    "mcnemar_exact": "stats",
    "paired_t_test": "stats",
    "wilcoxon_signed_rank": "stats",
    "sign_test": "stats",
    "load_run": "run",
    "Run": "run",
    "METRICS": "metrics",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        value = getattr(importlib.import_module(f"modarb.analysis.{_EXPORTS[name]}"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'modarb.analysis' has no attribute {name!r}")
