"""modarb: modular reinforcement learning with arbitrated module instances.

Train module classes once (:func:`train_modules`), load them from a safe file
(:func:`load_modules`), act in ``modarb/PredatorPrize-v0`` with :class:`ModularAgent`, or play
many trials in compiled code with :func:`modarb.engine.run_trials`.
"""

from modarb._version import __version__
from modarb.arbitration import ARBITRATORS
from modarb.arbitration.agent import ModularAgent
from modarb.domain import Map, WorldConfig, draw_map, parse_layout
from modarb.env import PredatorPrizeEnv, PredatorPrizeMOEnv, register_envs
from modarb.modules import (
    ModuleClass,
    ModuleSet,
    ModulesFileError,
    TrainConfig,
    load_modules,
    train_modules,
)

register_envs()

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
    "parse_layout",
    "train_modules",
]
