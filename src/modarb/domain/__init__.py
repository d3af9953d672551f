"""The predator-prize grid world: its rules, maps, generator and pictures.

Nothing here knows that modules or arbitrators exist.
"""

from modarb.domain.config import WorldConfig
from modarb.domain.layout import Map, draw_map, parse_layout

__all__ = ["Map", "WorldConfig", "draw_map", "parse_layout"]
