"""What ``modarb irl`` writes: ``irl.json``, a Markdown report section and its figure."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from modarb._atomic import atomic_write
from modarb.irl.fit import FitResult


def _num(x: Any) -> Any:
    if isinstance(x, dict):
        return {k: _num(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_num(v) for v in x]
    if isinstance(x, np.ndarray):
        return _num(x.tolist())
    if isinstance(x, np.bool_):
        return bool(x)
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, float | np.floating):
        x = float(x)
        return x if math.isfinite(x) else None
    return x


def write_json(path: str | os.PathLike[str], data: dict[str, Any]) -> Path:
    """Write ``data`` (numbers made JSON: NaN and infinities as null) atomically."""
    path = Path(path)
    text = json.dumps(_num(data), indent=2, sort_keys=False) + "\n"
    return write_text(path, text)


def write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` (UTF-8) atomically."""
    return atomic_write(path, lambda fh: fh.write(text.encode()))


def _iv(iv) -> str:
    return "-" if iv is None else f"[{iv[0]:.3g}, {iv[1]:.3g}]"


def _v(x, fmt=".4g") -> str:
    return "-" if x is None else format(x, fmt)


def recovery_table(result: FitResult) -> list[str]:
    """Markdown rows: per parameter its estimate, standard error, the three intervals, the
    recorded value and whether the profile interval holds it."""
    rows = [
        "| parameter | recorded | estimate | s.e. | 95 % Wald | 95 % profile | 95 % bootstrap "
        "| profile covers recorded |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for p in result.parameters:
        if not p.identified:
            rows.append(f"| {p.name} | {_v(p.truth)} | not identified | - | - | - | - | - |")
            continue
        cov = p.covered("profile")
        rows.append(
            f"| {p.name} | {_v(p.truth)} | {_v(p.estimate)}{' (at bound)' if p.at_bound else ''} "
            f"| {_v(p.se, '.3g')} | {_iv(p.wald)} | {_iv(p.profile)} | {_iv(p.bootstrap)} "
            f"| {'-' if cov is None else ('yes' if cov else 'no')} |"
        )
    return rows


def markdown(result: FitResult, source: str, figure: str | None) -> str:
    """The report section of one fit."""
    o = result.optimum
    lines = [
        f"## Module weights that explain {source}",
        "",
        f"Model `{result.model}`: {result.n_decisions:,} decisions in {result.n_episodes:,} "
        f"episodes. Maximised log-likelihood {o.loglik:.2f} "
        f"({o.loglik / max(result.n_decisions, 1):.4f} "
        f"per decision); {'converged' if o.converged else 'NOT CONVERGED: ' + o.message} "
        f"(best of {len(o.starts)} starts).",
        "",
        *recovery_table(result),
        "",
    ]
    if result.cv and result.cv.get("folds"):
        cv = result.cv
        lines += [
            f"Held out ({cv['folds']}-fold cross-validation over episodes): log-likelihood "
            f"{cv['loglik_per_decision']:.4f} ± {cv['loglik_per_decision_se']:.4f} per decision "
            f"(uniform: {math.log(0.25):.4f}), action accuracy {cv['accuracy']:.3f}.",
            "",
        ]
    lines += [f"- {n}" for n in result.notes]
    if figure:
        lines += ["", f"![Estimates and the likelihood surface]({figure})"]
    return "\n".join(lines) + "\n"


def plot(result: FitResult, surf: dict[str, Any] | None, out: str | os.PathLike[str]) -> Path:
    """Per-parameter estimates with their intervals (weights; discounts when fitted) and the
    log-likelihood surface over two parameters."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = [("w[", "class weight w"), ("gamma[", "discount gamma")]
    groups = [(g, t) for g, t in groups if any(p.name.startswith(g) for p in result.parameters)]
    n_panels = len(groups) + (1 if surf else 0)
    fig, axes = plt.subplots(1, n_panels, figsize=(5.2 * n_panels, 4.3), squeeze=False)
    kinds = (("wald", "Wald", -0.2, "tab:blue"), ("profile", "profile", 0.0, "tab:orange"),
             ("bootstrap", "bootstrap", 0.2, "tab:green"))  # fmt: skip
    for ax, (prefix, title) in zip(axes[0], groups, strict=False):
        ps = [p for p in result.parameters if p.name.startswith(prefix)]
        for x, p in enumerate(ps):
            if not p.identified:
                ax.text(x, 0, "not\nidentified", ha="center", va="bottom", fontsize=8)
                continue
            for kind, label, dx, colour in kinds:
                iv = getattr(p, kind)
                if iv is not None:
                    ax.plot([x + dx, x + dx], iv, color=colour, lw=2.5,
                            label=label if x == 0 else None)  # fmt: skip
            ax.plot(x, p.estimate, "ko", ms=5, label="estimate" if x == 0 else None)
            if p.truth is not None:
                ax.plot([x - 0.35, x + 0.35], [p.truth, p.truth], "r--", lw=1, zorder=0,
                        label="recorded" if x == 0 else None)  # fmt: skip
        ax.set_xticks(range(len(ps)), [p.name[len(prefix) : -1] for p in ps])
        ax.set_title(f"{title}: estimate and 95 % intervals")
        ax.grid(alpha=0.3, axis="y")
        ax.legend(fontsize=8)
    if surf:
        ax = axes[0][-1]
        names = result.names
        X, Y = np.meshgrid(surf["x"], surf["y"])
        ll = surf["loglik"] - np.nanmax(surf["loglik"])
        levels = -np.array([50, 20, 10, 3.0, 1.92, 0.5])
        cs = ax.contour(X, Y, ll, levels=np.sort(levels), cmap="viridis")
        ax.clabel(cs, fmt="%g", fontsize=7)
        th = result.theta
        ax.plot(th[surf["i"]], th[surf["j"]], "ko", label="estimate")
        pi, pj = result.parameters[surf["i"]], result.parameters[surf["j"]]
        if pi.truth is not None and pj.truth is not None:
            ax.plot(pi.truth, pj.truth, "r+", ms=12, mew=2, label="recorded")
        ax.set_xlabel(names[surf["i"]])
        ax.set_ylabel(names[surf["j"]])
        ax.set_title("log-likelihood - max, the others at their estimates;\n"
                     "-1.92: one parameter's 95 % level, -3.0: the pair's")  # fmt: skip
        ax.legend(fontsize=8)
    fig.suptitle(f"modarb irl: model {result.model}, {result.n_decisions:,} decisions")
    fig.tight_layout()
    try:
        return atomic_write(out, lambda fh: fig.savefig(fh, format="png", dpi=90))
    finally:
        plt.close(fig)
