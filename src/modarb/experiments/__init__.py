"""Sweeps: every arbitrator on a grid of world settings, run and stored so nothing is lost.

The thesis's experiment (Chapter 3 section 3, Chapter 4 section 5) is the default
:class:`SweepConfig`: 3 arbitrators x 11 x 11 (p_obstacle, p_chase) settings x 300 maps.
:func:`run_sweep` runs it on local processes or a Ray cluster into a run folder
(``trials.parquet``, ``manifest.json``), resuming an interrupted run; :func:`load_trials`
and :func:`load_manifest` read a run back. See ``docs/sweeps.md``.
"""

from modarb.experiments.config import IDENTITY_FIELDS, SweepConfig, parse_grid, to_toml
from modarb.experiments.runner import SweepProgress, SweepTerminated, plan_chunks, run_sweep
from modarb.experiments.seeds import SEED_RULE, trial_seed, trial_seeds
from modarb.experiments.storage import TRIAL_SCHEMA, load_manifest, load_trials

__all__ = [
    "IDENTITY_FIELDS",
    "SEED_RULE",
    "TRIAL_SCHEMA",
    "SweepConfig",
    "SweepProgress",
    "SweepTerminated",
    "load_manifest",
    "load_trials",
    "parse_grid",
    "plan_chunks",
    "run_sweep",
    "to_toml",
    "trial_seed",
    "trial_seeds",
]
