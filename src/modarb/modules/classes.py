"""Module classes: the small MDPs that the task is decomposed into (thesis Chapter 3, 2.1).

A module class describes one kind of object relative to the agent: its state is the
object's position minus the agent's, the actions are the four shared moves, and the class
fixes its reward, its discount, how its objects move, when contact happens and whether
contact ends a training episode. A module *instance* is one object of that class in the
world; every object on the class's observation ``plane`` is an instance.

The three classes of the thesis are built in (:data:`PRIZE`, :data:`OBSTACLE`,
:data:`PREDATOR`). A new class needs no change to modarb: construct a ``ModuleClass``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

PLANES = ("prize", "obstacle", "predator")
CONTACTS = ("enter", "capture")
MOTIONS = ("static", "chase")


@dataclass(frozen=True)
class ModuleClass:
    """One module class: a module MDP over the relative position of one object."""

    name: str
    """Identifier, unique within a module set (letters, digits, '_' and '-')."""
    reward: float
    """Reward on contact with the object (thesis: prize +10, obstacle -10, predator -100)."""
    gamma: float
    """Discount in [0, 1) (thesis: prize 0.7, obstacle 0.0, predator 0.1)."""
    plane: str = "prize"
    """Observation plane whose objects are this class's instances: prize, obstacle, predator."""
    contact: str = "enter"
    """'enter': the agent ends a step on the object's cell; 'capture': same cell or swap."""
    terminal: bool = True
    """Whether contact ends a training episode (prize, predator) or not (obstacle)."""
    motion: str = "static"
    """'static' objects never move; 'chase' objects move by the predator's policy."""
    p_chase: float = 1.0
    """For motion='chase': the chase probability used in training (thesis: 1.0)."""
    vision: int | None = None
    """How far the agent sees this class's objects: an object is an instance only while
    ``|dr| <= vision`` and ``|dc| <= vision`` (``None``: the whole map). The original
    experiment's classes see prizes and obstacles within 9, the predator within 3."""

    def __post_init__(self) -> None:
        if (
            not isinstance(self.name, str)
            or not self.name
            or not all(ch.isalnum() or ch in "_-" for ch in self.name)
        ):
            raise ValueError(f"name must be a non-empty identifier, got {self.name!r}")
        if not math.isfinite(float(self.reward)):
            raise ValueError(f"reward of module class {self.name!r} must be finite")
        if not 0.0 <= float(self.gamma) < 1.0:
            raise ValueError(
                f"gamma of module class {self.name!r} must be in [0, 1), got {self.gamma}"
            )
        for field, allowed in (("plane", PLANES), ("contact", CONTACTS), ("motion", MOTIONS)):
            if getattr(self, field) not in allowed:
                raise ValueError(
                    f"{field} of module class {self.name!r} must be one of "
                    f"{allowed}, got {getattr(self, field)!r}"
                )
        if not 0.0 <= float(self.p_chase) <= 1.0:
            raise ValueError(f"p_chase of module class {self.name!r} must be in [0, 1]")
        object.__setattr__(self, "reward", float(self.reward))
        object.__setattr__(self, "gamma", float(self.gamma))
        object.__setattr__(self, "p_chase", float(self.p_chase))
        object.__setattr__(self, "terminal", bool(self.terminal))
        if self.vision is not None:
            if isinstance(self.vision, bool) or not isinstance(self.vision, int) or self.vision < 0:
                raise ValueError(
                    f"vision of module class {self.name!r} must be None or an integer >= 0, "
                    f"got {self.vision!r}"
                )

    def to_dict(self) -> dict[str, Any]:
        """The class as JSON-able fields (``vision`` only when set, so that files written
        before it existed keep their checksum)."""
        d = asdict(self)
        if d["vision"] is None:
            del d["vision"]
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ModuleClass:
        return cls(**d)


PRIZE = ModuleClass(
    "prize", reward=10.0, gamma=0.7, plane="prize", contact="enter", terminal=True, motion="static"
)
"""Collect one prize: +10 on entering its cell, the episode ends there (gamma 0.7)."""
OBSTACLE = ModuleClass(
    "obstacle",
    reward=-10.0,
    gamma=0.0,
    plane="obstacle",
    contact="enter",
    terminal=False,
    motion="static",
)
"""Avoid one obstacle: -10 for every step that ends on it; episodes run to their cap."""
PREDATOR = ModuleClass(
    "predator",
    reward=-100.0,
    gamma=0.1,
    plane="predator",
    contact="capture",
    terminal=True,
    motion="chase",
    p_chase=1.0,
)
"""Escape one predator that always chases: -100 on capture, which ends the episode."""

THESIS_CLASSES = (PRIZE, OBSTACLE, PREDATOR)

ORIGINAL_PRIZE = ModuleClass(
    "prize",
    reward=10.0,
    gamma=0.7,
    plane="prize",
    contact="enter",
    terminal=True,
    motion="static",
    vision=9,
)
"""The prize class as the thesis's experiment ran it (``config.py``: VRANGE_M1 9, GAMMA_M1
0.7): the prize class with a vision of 9."""
ORIGINAL_OBSTACLE = ModuleClass(
    "obstacle",
    reward=-10.0,
    gamma=0.0,
    plane="obstacle",
    contact="enter",
    terminal=True,
    motion="static",
    vision=9,
)
"""The obstacle class as run (VRANGE_M2 9, GAMMA_M2 0.0). Unlike :data:`OBSTACLE`, hitting
the obstacle ends a training episode (``reinforceM2.py`` loops while the agent is not on it)."""
ORIGINAL_PREDATOR = ModuleClass(
    "predator",
    reward=-100.0,
    gamma=0.0,
    plane="predator",
    contact="enter",
    terminal=True,
    motion="chase",
    p_chase=1.0,
    vision=3,
)
"""The predator class as run (VRANGE_M3 3, GAMMA_M3 0.0; the thesis's text says 0.1). A
capture is the same cell after both moves, so agent and predator that swap cells pass each
other: the ``enter`` contact (``reinforceM3.py`` loops while the two positions differ)."""

ORIGINAL_CLASSES = (ORIGINAL_PRIZE, ORIGINAL_OBSTACLE, ORIGINAL_PREDATOR)
"""The three classes of the original experiment, for ``TrainConfig(procedure='original')``."""
