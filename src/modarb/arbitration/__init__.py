"""Arbitrators: turn the advice of module instances into one action.

Each built-in arbitrator is one file satisfying
:class:`~modarb.arbitration.interface.ArbitratorFile` (its decision over explicit rows,
``choose``, and its own ``explain``); the four files whose code the rollout engine runs also
satisfy :class:`~modarb.arbitration.interface.EngineCode` (``prepare``/``decide`` over one
:class:`~modarb.arbitration.interface.Tables`). The others name one of those four as their
``ENGINE``.

:mod:`~modarb.arbitration.registry` holds every registered arbitrator by name
(:data:`ARBITRATORS`, built-ins first), the engine ids and :func:`register` for user code (a
decision over the instances' Q rows and weights,
:class:`~modarb.arbitration.interface.Decision`); :mod:`~modarb.arbitration.plugins` imports
modules that register some (:func:`load_plugins`, ``modarb sweep --plugin``). This package
re-exports both.
"""

from __future__ import annotations

from modarb.arbitration import (
    combination,
    greatest_mass,
    negotiated_w,
    selection,
    top_q,
    voting,
    w_learning,
)
from modarb.arbitration.interface import ArbitratorFile, Decision, EngineCode, Tables
from modarb.arbitration.plugins import load_plugin, load_plugins, plugin_loaded, plugin_modules
from modarb.arbitration.registry import (
    ALL,
    ARBITRATORS,
    COMBINATION,
    ENGINE_IDS,
    ENGINES,
    LITERATURE_ARBITRATORS,
    NAMES,
    NEGOTIATED_W,
    PLUGIN,
    SELECTION,
    THESIS_ARBITRATORS,
    VOTING,
    WEIGHT_KINDS,
    Arbitrator,
    check_action,
    check_tau,
    display_name,
    get_arbitrator,
    register,
    unregister,
)
from modarb.domain.rng import argmax_random_tie

__all__ = [
    "ALL",
    "ARBITRATORS",
    "COMBINATION",
    "ENGINE_IDS",
    "ENGINES",
    "LITERATURE_ARBITRATORS",
    "NAMES",
    "NEGOTIATED_W",
    "PLUGIN",
    "SELECTION",
    "THESIS_ARBITRATORS",
    "VOTING",
    "WEIGHT_KINDS",
    "Arbitrator",
    "ArbitratorFile",
    "Decision",
    "EngineCode",
    "Tables",
    "argmax_random_tie",
    "check_action",
    "check_tau",
    "display_name",
    "get_arbitrator",
    "load_plugin",
    "load_plugins",
    "plugin_loaded",
    "plugin_modules",
    "register",
    "unregister",
]
