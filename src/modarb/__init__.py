"""modarb: modular reinforcement learning with arbitrated module instances."""

from modarb._version import __version__
from modarb.domain import Map, WorldConfig, draw_map, parse_layout
from modarb.env import PredatorPrizeEnv, PredatorPrizeMOEnv, register_envs

register_envs()

__all__ = [
    "Map",
    "PredatorPrizeEnv",
    "PredatorPrizeMOEnv",
    "WorldConfig",
    "__version__",
    "draw_map",
    "parse_layout",
]
