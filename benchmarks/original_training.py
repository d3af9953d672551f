"""How close the original training procedure comes to the original experiment's tables.

Run ``python benchmarks/original_training.py DIR [--seeds 0 1 2]``, where DIR holds the
original ``Q1.txt``, ``Q2.txt``, ``Q3.txt`` (one value per line in the order row offset,
column offset, action, then four lines of training parameters; index = object position -
agent position + VRANGE). Trains ``ORIGINAL_CLASSES`` with ``TrainConfig.original(seed=S)``
for each seed and prints, per table, a Markdown row with:

- ``corr``: Pearson correlation of all values (the centre state, never updated, included);
- ``max |diff|``: the largest absolute difference of a value;
- ``greedy``: share of states (the centre excluded) whose set of greedy actions (all
  actions at the row's maximum) is the same in both tables;
- ``seconds``: training time of the class (after compilation).

Rows "seed a vs seed b" compare two of modarb's own training seeds, for scale. A last line
gives, for the prize tables, the share of states (centre excluded) where every greedy action
shortens the Manhattan distance to the prize.

Prints figures; it asserts nothing (docs/modules.md quotes its output).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from modarb.domain.rules import ACTION_DC, ACTION_DR
from modarb.modules import TrainConfig
from modarb.modules.classes import ORIGINAL_CLASSES
from modarb.modules.original import read_q_file
from modarb.modules.relstate import state_index
from modarb.modules.training import train_class_counted

FILES = {"prize": ("Q1.txt", 9), "obstacle": ("Q2.txt", 9), "predator": ("Q3.txt", 3)}


def window(q: np.ndarray, vrange: int, size: int) -> np.ndarray:
    """Rows of a size-``size`` table for the offsets within ``vrange``, row-major."""
    rows = [
        state_index(dr, dc, size)
        for dr in range(-vrange, vrange + 1)
        for dc in range(-vrange, vrange + 1)
    ]
    return q[rows]


def compare(ours: np.ndarray, theirs: np.ndarray, vrange: int) -> tuple[float, float, float]:
    corr = float(np.corrcoef(ours.ravel(), theirs.ravel())[0, 1])
    diff = float(np.abs(ours - theirs).max())
    centre = vrange * (2 * vrange + 1) + vrange
    same = 0
    for i in range(ours.shape[0]):
        if i == centre:
            continue
        a = set(np.flatnonzero(ours[i] == ours[i].max()).tolist())
        b = set(np.flatnonzero(theirs[i] == theirs[i].max()).tolist())
        same += a == b
    return corr, diff, same / (ours.shape[0] - 1)


def closes_distance(q: np.ndarray, vrange: int) -> float:
    """Share of states of a window table whose greedy actions all near the object."""
    good = total = 0
    side = 2 * vrange + 1
    for i in range(q.shape[0]):
        dr, dc = i // side - vrange, i % side - vrange
        if dr == dc == 0:
            continue
        best = np.flatnonzero(q[i] == q[i].max())
        d = abs(dr) + abs(dc)
        good += all(abs(dr - ACTION_DR[a]) + abs(dc - ACTION_DC[a]) < d for a in best)
        total += 1
    return good / total


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("original", type=Path, help="folder with Q1.txt, Q2.txt, Q3.txt")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    args = ap.parse_args()
    theirs = {name: read_q_file(args.original / f, v).table for name, (f, v) in FILES.items()}
    for k, cls in enumerate(ORIGINAL_CLASSES):  # compile before timing
        train_class_counted(cls, TrainConfig.original(seed=0, original_episodes=(1, 1, 1)), k)
    ours: dict[tuple[str, int], np.ndarray] = {}
    print("| table | compared | corr | max abs diff | greedy sets equal | seconds |")
    print("|---|---|---|---|---|---|")
    for seed in args.seeds:
        config = TrainConfig.original(seed=seed)
        for k, cls in enumerate(ORIGINAL_CLASSES):
            t0 = time.perf_counter()
            q = train_class_counted(cls, config, k)[0]
            seconds = time.perf_counter() - t0
            fname, v = FILES[cls.name]
            ours[cls.name, seed] = window(q, v, config.size)
            corr, diff, same = compare(ours[cls.name, seed], theirs[cls.name], v)
            print(
                f"| {fname} | seed {seed} vs file | {corr:.4f} | {diff:.3g} | {same:.3f} "
                f"| {seconds:.2f} |"
            )
    # The spread between two training seeds of modarb, for scale.
    for a, b in zip(args.seeds, args.seeds[1:], strict=False):
        for cls in ORIGINAL_CLASSES:
            fname, v = FILES[cls.name]
            corr, diff, same = compare(ours[cls.name, a], ours[cls.name, b], v)
            print(f"| {fname} | seed {a} vs seed {b} | {corr:.4f} | {diff:.3g} | {same:.3f} | |")
    shares = [f"file {closes_distance(theirs['prize'], 9):.3f}"] + [
        f"seed {s} {closes_distance(ours['prize', s], 9):.3f}" for s in args.seeds
    ]
    print(
        "\nprize: every greedy action nears the prize in a share of the states:", ", ".join(shares)
    )


if __name__ == "__main__":
    main()
