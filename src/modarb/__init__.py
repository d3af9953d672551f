"""modarb: modular reinforcement learning with arbitrated module instances.

Train module classes once (:func:`train_modules`), load them from a safe file
(:func:`load_modules`), act in ``modarb/PredatorPrize-v0`` with :class:`ModularAgent`, or play
many trials in compiled code with :func:`modarb.engine.run_trials`.

The layers, each importing only from layers below it (``tests/test_layers.py`` checks every
import, lazy ones included)::

    cli            thin typer commands over the layers below
    studies        workflows that run trials, then report: reproduce, optimal-gap, refine-study
    analysis       reads stored results: metrics, statistics, figures, reports (document model)
    baselines      deep RL baselines on the same maps (SB3, optional extra)
    experiments    sweep configs, the sweep runner, backends (local, Ray), run storage, seeds
    engine | replay
                   compiled batched rollouts; in-task learners (refinement, W-learning) | one
                   episode recorded with the agent's explanations, as GIF, MP4 and HTML
    arbitration    one file per arbitrator, the agent rules, ModularAgent
    modules | exact | env
                   module classes, relative states, Q-table files, trainers | the exact model
                   and solver of small worlds | the Gymnasium adapter over domain
    domain | schema | reference
                   the grid world: config, layouts, rules of one step, generator, rendering |
                   the columns of a run's tables and every derived column | shipped data
    _atomic, _named, _fielddocs, _jitcache, _version   helpers (atomic writes, bounded reads)

Layers of one rank (domain, schema, reference; modules, exact, env; engine, replay) do not
import each other.
"""

from modarb import _jitcache

_previous_cache = _jitcache.use_code_keyed_cache()
_jitcache.collect_less_while_compiling()

# Declare every compiled function under the keyed cache (_jitcache.COMPILED_PACKAGES).
import modarb.engine  # noqa: E402
import modarb.engine.intask  # noqa: E402
import modarb.exact.flat  # noqa: E402
import modarb.exact.mdp  # noqa: E402
import modarb.modules.training  # noqa: E402, F401
from modarb._version import __version__  # noqa: E402
from modarb.arbitration import ARBITRATORS  # noqa: E402
from modarb.arbitration.agent import ModularAgent  # noqa: E402
from modarb.domain import Map, WorldConfig, draw_map, parse_layout  # noqa: E402
from modarb.env import PredatorPrizeEnv, PredatorPrizeMOEnv, register_envs  # noqa: E402
from modarb.modules import (  # noqa: E402
    ModuleClass,
    ModuleSet,
    ModulesFileError,
    TrainConfig,
    load_modules,
    train_modules,
)

_jitcache.restore(_previous_cache)
register_envs()


def __getattr__(name: str):
    # ``load_run`` loads the analysis layer (and pandas) on first use only.
    if name == "load_run":
        from modarb.analysis.frames import run_frames

        globals()["load_run"] = run_frames
        return run_frames
    raise AttributeError(f"module 'modarb' has no attribute {name!r}")


__all__ = [
    "ARBITRATORS",
    "Map",
    "ModularAgent",
    "ModuleClass",
    "ModuleSet",
    "ModulesFileError",
    "PredatorPrizeEnv",
    "PredatorPrizeMOEnv",
    "TrainConfig",
    "WorldConfig",
    "__version__",
    "draw_map",
    "load_modules",
    "load_run",
    "parse_layout",
    "train_modules",
]
