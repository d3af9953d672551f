"""What the modules cost to train, in wall time and environment steps (the baselines' cost
table, the optimal-gap study's manifest).

Training is a deterministic function of its :class:`~modarb.modules.TrainConfig` and
classes, so :func:`module_training_cost` replays it class by class with
:func:`~modarb.modules.training.train_class_counted` (the trainer itself, which counts its
episodes and steps), checks that every replayed Q table equals the stored one bit for bit
(else the count would be of some other training), and returns the steps counted and the
replay's wall time (compilation excluded). Tables changed after training (refined ones) do
not replay; ``require_match=False`` then reports ``verified=False`` instead of raising.

A training step of a module class is one step of its two-object training world (agent and
one object, thesis Figure 3), which is cheaper than a step of the full world; the table says
so.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from modarb.modules.artifact import ModuleSet
from modarb.modules.training import train_class_counted


@dataclass(frozen=True)
class ModuleCost:
    """Training cost of a module set, per class and in total."""

    classes: tuple[str, ...]
    steps: dict[str, int]
    """Env steps of the training world, per class."""
    episodes: dict[str, int]
    seconds: dict[str, float]
    """Wall time of the replay per class (compiled trainer, already compiled)."""
    stored_seconds: dict[str, float]
    """Wall time the module set recorded when it was trained (may include compiling)."""
    verified: bool = True
    """Whether every replayed table equals the stored one bit for bit."""

    @property
    def total_steps(self) -> int:
        return sum(self.steps.values())

    @property
    def total_seconds(self) -> float:
        return sum(self.seconds.values())

    def to_dict(self) -> dict[str, object]:
        return {
            "classes": list(self.classes),
            "steps": self.steps,
            "episodes": self.episodes,
            "seconds": {k: round(v, 4) for k, v in self.seconds.items()},
            "stored_seconds": {k: round(v, 4) for k, v in self.stored_seconds.items()},
            "total_steps": self.total_steps,
            "total_seconds": round(self.total_seconds, 4),
            "verified": self.verified,
        }


def module_training_cost(
    modules: ModuleSet, *, require_match: bool = True, timed: bool = True
) -> ModuleCost:
    """Replay the training of ``modules`` and count its steps (see the module docstring).

    Raises ``ValueError`` if a replayed table differs from the stored one (a module set
    trained by another trainer or another version of it), unless ``require_match`` is false.
    ``timed`` replays each class twice (the first compiles and warms up) and times the second;
    untimed, each class is replayed once and ``seconds`` are 0.
    """
    config = modules.config
    if config is None:
        raise ValueError("the module set records no training options; its cost is unknown")
    steps: dict[str, int] = {}
    episodes: dict[str, int] = {}
    seconds: dict[str, float] = {}
    verified = True
    for k, cls in enumerate(modules.classes):
        if timed:
            train_class_counted(cls, config, k)  # compile and warm up before timing
        t0 = time.perf_counter()
        q, n_episodes, n_steps = train_class_counted(cls, config, k)
        seconds[cls.name] = time.perf_counter() - t0 if timed else 0.0
        matches = bool(np.array_equal(q, modules.tables[cls.name]))
        verified = verified and matches
        if require_match and not matches:
            raise ValueError(
                f"replaying the training of class {cls.name!r} does not give its stored Q "
                f"table; the modules were trained otherwise, so their cost cannot be counted"
            )
        episodes[cls.name] = n_episodes
        steps[cls.name] = n_steps
    stored = {k: float(v) for k, v in (modules.train_seconds or {}).items()}
    return ModuleCost(
        classes=tuple(c.name for c in modules.classes),
        steps=steps,
        episodes=episodes,
        seconds=seconds,
        stored_seconds=stored,
        verified=verified,
    )


__all__ = ["ModuleCost", "module_training_cost"]
