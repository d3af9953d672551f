"""Module classes, their SARSA(lambda) trainer and trained module sets."""

from modarb.modules.artifact import (
    ModuleSet,
    ModulesFileError,
    load_modules,
    modules_from_bytes,
    q_weights,
)
from modarb.modules.classes import OBSTACLE, PREDATOR, PRIZE, THESIS_CLASSES, ModuleClass
from modarb.modules.config import TrainConfig
from modarb.modules.training import (
    TrainingCurve,
    train_class,
    train_modules,
    train_modules_curves,
)

__all__ = [
    "OBSTACLE",
    "PREDATOR",
    "PRIZE",
    "THESIS_CLASSES",
    "ModuleClass",
    "ModuleSet",
    "ModulesFileError",
    "TrainConfig",
    "TrainingCurve",
    "load_modules",
    "modules_from_bytes",
    "q_weights",
    "train_class",
    "train_modules",
    "train_modules_curves",
]
