"""How module training converges: greedy-policy quality and task success against the
training options (the evidence behind TrainConfig's defaults, see docs/modules.md).

Run ``python benchmarks/train_study.py [--seeds 3] [--maps 300]``; prints a Markdown table.
One option varies at a time around the defaults. Columns:

- ``prize ok``: share of relative states where every greedy action of the prize module
  shortens the Manhattan distance (1.0 is right);
- ``obst err``: largest |Q - exact| of the obstacle module off its own cell (gamma = 0, so
  the exact value is -10 for the move onto an adjacent obstacle and 0 otherwise);
- ``pred ok``: share of the 8 states with the predator adjacent or two cells away in line in
  which no greedy action of the predator module walks into a capture;
- ``succ``: Module Combination's success rate over ``--maps`` maps at three settings
  (p_obstacle, p_chase) = (0, 0.5), (0.25, 0.75), (0.5, 1), averaged over training seeds;
- ``seconds``: training time of the three classes (median over seeds).
"""

from __future__ import annotations

import argparse
import statistics

import numpy as np

from modarb.domain.rules import ACTION_DC, ACTION_DR
from modarb.engine import run_trials
from modarb.modules import TrainConfig, train_modules
from modarb.modules.relstate import state_index

SETTINGS = ((0.0, 0.5), (0.25, 0.75), (0.5, 1.0))


def quality(ms) -> tuple[float, float, float]:
    m = ms.size
    q = ms.tables["prize"]
    ok = total = 0
    for dr in range(-(m - 1), m):
        for dc in range(-(m - 1), m):
            if dr == dc == 0:
                continue
            row = q[state_index(dr, dc, m)]
            best = np.flatnonzero(row == row.max())
            total += 1
            ok += all(
                abs(dr - ACTION_DR[a]) + abs(dc - ACTION_DC[a]) < abs(dr) + abs(dc) for a in best
            )
    prize_ok = ok / total
    qo = ms.tables["obstacle"]
    err = 0.0
    for dr in range(-(m - 1), m):
        for dc in range(-(m - 1), m):
            if dr == dc == 0:
                continue
            for a in range(4):
                exact = -10.0 if (dr, dc) == (ACTION_DR[a], ACTION_DC[a]) else 0.0
                err = max(err, abs(qo[state_index(dr, dc, m), a] - exact))
    qp = ms.tables["predator"]
    ok = 0
    for a in range(4):
        for d in (1, 2):
            row = qp[state_index(d * ACTION_DR[a], d * ACTION_DC[a], m)]
            ok += a not in np.flatnonzero(row == row.max())
    return prize_ok, err, ok / 8


def evaluate(config: TrainConfig, seeds: int, maps: int) -> dict[str, float]:
    rows = []
    for s in range(seeds):
        ms = train_modules(config=TrainConfig(**(config.to_dict() | {"seed": s})))
        succ = [
            run_trials(ms, "combination", np.arange(maps), po, pc).success.mean()
            for po, pc in SETTINGS
        ]
        rows.append((*quality(ms), *succ, sum(ms.train_seconds.values())))
    a = np.array(rows)
    return {
        "prize_ok": a[:, 0].mean(),
        "obst_err": a[:, 1].max(),
        "pred_ok": a[:, 2].mean(),
        "succ": a[:, 3:6].mean(axis=0),
        "seconds": statistics.median(a[:, 6]),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--maps", type=int, default=300)
    args = ap.parse_args()
    base = TrainConfig()
    variants = [("defaults", {})]
    variants += [(f"episodes={e}", {"episodes": e}) for e in (1, 3, 30, 100)]
    variants += [(f"lambda={v}", {"lam": v}) for v in (0.0, 0.5, 0.95)]
    variants += [(f"max_episode_steps={v}", {"max_episode_steps": v}) for v in (10, 20, 100)]
    variants += [("schedule=per-placement", {"schedule": "per-placement"})]
    print(
        f"defaults: {base.to_dict()}; {args.seeds} training seeds, {args.maps} maps per setting\n"
    )
    print(
        "| variant | prize ok | obst err | pred ok | succ (0,.5) | succ (.25,.75) | "
        "succ (.5,1) | seconds |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for name, change in variants:
        r = evaluate(TrainConfig(**(base.to_dict() | change)), args.seeds, args.maps)
        s = r["succ"]
        print(
            f"| {name} | {r['prize_ok']:.3f} | {r['obst_err']:.2g} | {r['pred_ok']:.2f} | "
            f"{s[0]:.3f} | {s[1]:.3f} | {s[2]:.3f} | {r['seconds']:.2f} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
