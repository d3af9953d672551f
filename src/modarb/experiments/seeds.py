"""Trial seeds of a sweep: one per (setting, map), shared by every arbitrator.

The thesis compares arbitrators setting by setting (Chapter 4 section 5); modarb makes the
comparison paired: in each setting, every arbitrator plays the same ``maps`` maps with the
same predator draws, because the trial seed depends only on the root seed, the setting's
grid indices and the map's index, never on the arbitrator. The engine draws a trial's map
and predator from that seed (``modarb.domain.rng.STREAM_WORLD``) and the arbitrator's own
randomness from a separate stream of it.
"""

from __future__ import annotations

import functools

import numpy as np

from modarb.domain.config import check_int
from modarb.domain.rng import MAX_SEED, spawn_seeds, spawn_seeds_many

SEED_RULE = (
    "SeedSequence(entropy=root_seed, spawn_key=(i_obstacle, i_chase, map_index))"
    ".generate_state(1, uint64)[0] >> 1"
)
"""How :func:`trial_seeds` derives a trial seed (recorded in each run's manifest)."""


def trial_seed(root_seed: int, i_obstacle: int, i_chase: int, map_index: int) -> int:
    """The seed, in ``[0, 2**63)``, of map ``map_index`` in setting ``(i_obstacle, i_chase)``
    (indices into the p_obstacle and p_chase grids)."""
    return int(spawn_seeds(root_seed, (i_obstacle, i_chase, map_index))[0])


def trial_seeds(root_seed: int, n_obs: int, n_chase: int, maps: int) -> np.ndarray:
    """``int64[n_obs, n_chase, maps]``: the seed of every trial of a sweep (see
    :data:`SEED_RULE`).

    Entry ``[i, j, k]`` depends on ``(root_seed, i, j, k)`` only, so a larger grid or more
    maps keep every existing seed: ``trial_seeds(r, 2, 2, 3)`` equals
    ``trial_seeds(r, 3, 4, 5)[:2, :2, :3]``.

    >>> s = trial_seeds(0, 2, 3, 4)
    >>> s.shape, s.dtype.name, bool((s >= 0).all())
    ((2, 3, 4), 'int64', True)
    """
    root_seed = check_int(root_seed, "seed", 0)
    if root_seed > MAX_SEED:
        raise ValueError(f"seed must be an integer in [0, 2**63), got {root_seed}")
    n_obs = check_int(n_obs, "n_obs", 0)
    n_chase = check_int(n_chase, "n_chase", 0)
    maps = check_int(maps, "maps", 0)
    return _trial_seeds(root_seed, n_obs, n_chase, maps).copy()


@functools.lru_cache(maxsize=8)
def _trial_seeds(root_seed: int, n_obs: int, n_chase: int, maps: int) -> np.ndarray:
    """:func:`trial_seeds`, computed once per shape (a study runs several sweeps on one grid),
    all keys at once (:func:`~modarb.domain.rng.spawn_seeds_many`, equal to
    :func:`trial_seed` entry by entry)."""
    keys = np.indices((n_obs, n_chase, maps)).reshape(3, -1).T
    out = spawn_seeds_many(root_seed, keys).reshape((n_obs, n_chase, maps))
    out.flags.writeable = False
    return out
