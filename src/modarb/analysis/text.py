"""Numbers of the tables as text, in each metric's display unit (rates in percent): one
copy for the report, the published comparison and the overview."""

from __future__ import annotations

import math

from modarb.analysis.metrics import Metric


def number(metric: Metric, x: float) -> str:
    """``x`` (in the summary's unit) in the metric's display unit."""
    if x is None or not math.isfinite(x):
        return "n/a"
    x = x * metric.scale
    return f"{x:.1f}" if is_percent(metric) else f"{x:.2f}"


def is_percent(metric: Metric) -> bool:
    return metric.scale == 100.0


def estimate(metric: Metric, mean: float, lo: float, hi: float) -> str:
    """``mean [lo, hi]`` in the metric's display unit, the interval clipped to the metric's
    possible range (a t interval of a few step counts can reach below 0); 'n/a' where
    undefined. Arguments are in the summary's unit (rates as fractions)."""
    unit = "%" if is_percent(metric) else ""
    if mean is None or not math.isfinite(mean):
        return "n/a"
    if lo is None or hi is None or not (math.isfinite(lo) and math.isfinite(hi)):
        return f"{number(metric, mean)}{unit} [n/a]"
    low, high = (b / metric.scale for b in metric.bounds)
    lo, hi = min(max(lo, low), high), min(max(hi, low), high)
    return f"{number(metric, mean)}{unit} [{number(metric, lo)}, {number(metric, hi)}]"


__all__ = ["estimate", "is_percent", "number"]
