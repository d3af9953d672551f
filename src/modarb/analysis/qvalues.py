"""Figure 6 of the thesis, for every module class: what a trained table says.

Per class, three panels: the greedy action at every relative position of the object
(arrows pointing where the agent moves; a dot where all four actions tie), the weight (the
standard deviation of the Q row) as a heatmap, and the four Q-values along the line of
offsets ``(d, 0)`` straight below the agent, from far to adjacent.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from modarb.domain.rules import ACTION_DC, ACTION_DR, ACTION_NAMES
from modarb.modules.artifact import ModuleSet
from modarb.modules.relstate import state_index

ACTION_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red")


def plot_qvalues(modules: ModuleSet, out: str | os.PathLike[str]) -> Path:
    """Draw the figure to ``out`` (PNG) and return its path."""
    from matplotlib.figure import Figure

    from modarb.analysis.plotstyle import save_png

    m = modules.size
    offs = np.arange(-(m - 1), m)
    n = len(modules.classes)
    fig = Figure(figsize=(15, 4.6 * n), layout="tight")
    axes = fig.subplots(n, 3, squeeze=False)
    for k, cls in enumerate(modules.classes):
        q = modules.tables[cls.name]
        w = modules.weights[cls.name]
        grid_w = np.zeros((2 * m - 1, 2 * m - 1))
        ax_g, ax_w, ax_l = axes[k]
        for i, dr in enumerate(offs):
            for j, dc in enumerate(offs):
                s = state_index(int(dr), int(dc), m)
                grid_w[i, j] = w[s]
                row = q[s]
                best = np.flatnonzero(row == row.max())
                # Near-flat rows (weight under 1 % of the class's largest) have no greedy action
                # worth drawing: their arrows would only show noise.
                flat = w[s] < 0.01 * w.max()
                if flat or len(best) == 4 or (dr == 0 and dc == 0 and cls.terminal):
                    ax_g.plot(dc, dr, ".", color="0.6", ms=3)
                    continue
                for a in best:
                    ax_g.arrow(
                        dc,
                        dr,
                        0.32 * ACTION_DC[a],
                        0.32 * ACTION_DR[a],
                        head_width=0.18,
                        head_length=0.12,
                        color=ACTION_COLOURS[a],
                        length_includes_head=True,
                    )
        ax_g.plot(0, 0, "s", color="red", ms=7)
        ax_g.set_xlim(-m, m)
        ax_g.set_ylim(m, -m)
        ax_g.set_aspect("equal")
        ax_g.set_title(
            f"{cls.name}: greedy action by object offset\n"
            "(agent: red square; dot: flat Q row, weight < 1% of max)"
        )
        ax_g.set_xlabel("object column - agent column")
        ax_g.set_ylabel("object row - agent row")
        im = ax_w.imshow(grid_w, extent=(-m + 0.5, m - 0.5, m - 0.5, -m + 0.5), cmap="viridis")
        fig.colorbar(im, ax=ax_w, shrink=0.8, label="weight = std of Q row")
        ax_w.set_title(f"{cls.name}: weight by object offset")
        ax_w.set_xlabel("object column - agent column")
        ax_w.set_ylabel("object row - agent row")
        start = 0 if not cls.terminal else 1
        ds = np.arange(m - 1, start - 1, -1)
        for action in range(4):
            ax_l.plot(
                ds,
                [q[state_index(int(d), 0, m), action] for d in ds],
                "o-",
                color=ACTION_COLOURS[action],
                label=ACTION_NAMES[action],
            )
        ax_l.invert_xaxis()
        ax_l.set_xlabel("object this many rows below the agent (far -> near)")
        ax_l.set_ylabel("Q(s, a)")
        ax_l.set_title(f"{cls.name} (gamma {cls.gamma:g}): Q along offsets (d, 0)")
        ax_l.legend()
        ax_l.grid(alpha=0.3)
    fig.suptitle(
        f"Trained module classes (size {m}, {modules.config.episodes} episodes per "
        f"placement, lambda {modules.config.lam:g})"
    )
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    return save_png(fig, out)
