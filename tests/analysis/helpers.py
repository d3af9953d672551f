"""Small hand-made trials tables and run folders for the analysis tests.

The tables follow the trials.parquet contract exactly; their outcomes are drawn from a seeded
generator (they need not come from the engine), but each trial's prize and obstacle counts
are those of the map its seed draws, so Figure 4 can check them.
"""

from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from modarb.analysis.metrics import TRIAL_COLUMNS
from modarb.domain import draw_map
from modarb.experiments.storage import R_PREDATOR
from modarb.schema import published_reward

MAX_STEPS = 1000


def table(rows: dict[str, list]) -> pa.Table:
    """A trials table from column lists, cast to the trials.parquet types; an empty
    ``cum_reward_published`` is derived at the thesis's r_predator, as a sweep stores it."""
    rows = dict(rows)
    if not rows.get("cum_reward_published"):
        rows["cum_reward_published"] = published_reward(
            rows["cum_reward"], rows["captured"], R_PREDATOR
        ).tolist()
    return pa.table({k: pa.array(rows[k], type=t) for k, t in TRIAL_COLUMNS.items()})


def hand_rows(
    arbitrator: str, p_obstacle: float, p_chase: float, outcomes: list[tuple], first_map: int = 0
) -> dict[str, list]:
    """Rows from ``(success, captured, steps, cum_reward, perc_collected)`` tuples; the seed is
    the map index (equal for every arbitrator, as in a paired sweep)."""
    rows: dict[str, list] = {k: [] for k in TRIAL_COLUMNS}
    for k, (success, captured, steps, reward, perc) in enumerate(outcomes):
        rows["arbitrator"].append(arbitrator)
        rows["p_obstacle"].append(p_obstacle)
        rows["p_chase"].append(p_chase)
        rows["map_index"].append(first_map + k)
        rows["seed"].append(first_map + k)
        rows["n_prizes"].append(4)
        rows["n_obstacles"].append(0)
        rows["success"].append(success)
        rows["captured"].append(captured)
        rows["truncated"].append(not success and not captured)
        rows["steps"].append(steps)
        rows["cum_reward"].append(reward)
        rows["collected"].append(round(perc * 4 / 100))
        rows["collected_fraction"].append(perc / 100.0)
        rows["obstacle_hits"].append(0)
    return rows


def concat(*parts: dict[str, list]) -> pa.Table:
    out: dict[str, list] = {k: [] for k in TRIAL_COLUMNS}
    for p in parts:
        for k in out:
            out[k] += p[k]
    return table(out)


def synthetic_trials(
    arbitrators=("combination", "voting"),
    p_obstacle=(0.0, 0.5),
    p_chase=(0.5, 1.0),
    maps=20,
    size=9,
    p_prize=0.2,
    seed=0,
    skill=None,
    rules="standard",
) -> pa.Table:
    """A plausible sweep: success falls with difficulty; ``skill[arb]`` shifts an arbitrator's
    success probability. Every arbitrator plays the same seeds in a setting; the maps are
    those of ``rules`` (a rule set's name)."""
    skill = skill or {}
    rows: dict[str, list] = {k: [] for k in TRIAL_COLUMNS}
    drawn = {}
    for a_i, arb in enumerate(arbitrators):
        rng = np.random.default_rng([seed, a_i])
        for i, po in enumerate(p_obstacle):
            for j, pc in enumerate(p_chase):
                for k in range(maps):
                    s = seed * 1_000_003 + (i * len(p_chase) + j) * 10_007 + k
                    if (po, s) not in drawn:
                        drawn[(po, s)] = draw_map(size, p_prize, po, s, rules)
                    m = drawn[(po, s)]
                    p = float(
                        np.clip(0.9 - 0.8 * (po + pc - 0.5) + skill.get(arb, 0.0), 0.02, 0.98)
                    )
                    success = bool(rng.random() < p)
                    captured = (not success) and bool(rng.random() < 0.7)
                    steps = (
                        int(rng.integers(40, 300))
                        if success
                        else int(rng.integers(5, 500))
                        if captured
                        else MAX_STEPS
                    )
                    n = m.n_prizes
                    collected = n if success else int(rng.integers(0, n))
                    hits = int(rng.integers(0, 5))
                    rows["arbitrator"].append(arb)
                    rows["p_obstacle"].append(po)
                    rows["p_chase"].append(pc)
                    rows["map_index"].append(k)
                    rows["seed"].append(s)
                    rows["n_prizes"].append(n)
                    rows["n_obstacles"].append(m.n_obstacles)
                    rows["success"].append(success)
                    rows["captured"].append(captured)
                    rows["truncated"].append(not success and not captured)
                    rows["steps"].append(steps)
                    rows["cum_reward"].append(10.0 * collected - 10.0 * hits - 100.0 * captured)
                    rows["collected"].append(collected)
                    rows["collected_fraction"].append(collected / n)
                    rows["obstacle_hits"].append(hits)
    return table(rows)


def write_run(folder: Path, trials: pa.Table, **manifest) -> Path:
    """A complete run folder as :func:`modarb.experiments.run_sweep` leaves it."""
    from modarb.experiments import storage

    folder.mkdir(parents=True, exist_ok=True)
    pq.write_table(trials, folder / storage.TRIALS)
    po = sorted(set(trials.column("p_obstacle").to_pylist()))
    pc = sorted(set(trials.column("p_chase").to_pylist()))
    arbs = list(dict.fromkeys(trials.column("arbitrator").to_pylist()))
    maps = len(set(trials.column("map_index").to_pylist()))
    body = {
        "format": storage.FORMAT,
        "format_version": storage.FORMAT_VERSION,
        "status": "complete",
        "created": "2025-01-01T00:00:00+00:00",
        "config": {
            "arbitrators": arbs,
            "maps": maps,
            "p_obstacle": po,
            "p_chase": pc,
            "p_prize": 0.2,
            "max_steps": MAX_STEPS,
            "size": 9,
            "seed": 0,
        },
        "world": {"size": 9, "p_prize": 0.2, "max_steps": MAX_STEPS},
        "modules": {
            "path": None,
            "checksum": "0" * 64,
            "size": 9,
            "classes": ["prize", "obstacle", "predator"],
        },
        "timings": {"chunk_seconds_total": 1.5, "wall_seconds_total": 2.0},
    }
    body.update(manifest)
    (folder / storage.MANIFEST).write_text(json.dumps(body))
    return folder


def png_size(path: Path) -> tuple[int, int]:
    """(width, height) from a PNG's header; fails unless the file is a PNG."""
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path} is not a PNG"
    width, height = struct.unpack(">II", data[16:24])
    return width, height


def scripted_trials(outcome, arbitrators, p_obstacle, p_chase, maps) -> pa.Table:
    """Trials whose outcome is ``outcome(arbitrator, p_obstacle, p_chase, map_index)`` ->
    ``(success, captured, steps, cum_reward, perc_collected)``; seeds shared across
    arbitrators."""
    parts = []
    for arb in arbitrators:
        for i, po in enumerate(p_obstacle):
            for j, pc in enumerate(p_chase):
                rows = hand_rows(arb, po, pc, [outcome(arb, po, pc, k) for k in range(maps)])
                rows["seed"] = [1000 * (i * len(p_chase) + j) + k for k in range(maps)]
                parts.append(rows)
    return concat(*parts)
