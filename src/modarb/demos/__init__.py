"""Demonstrations: recorded behaviour in the grid world, one row per decision.

The layout (:mod:`modarb.demos.format`) is the one format that every recorder writes and every
reader takes: ``modarb demos`` (any arbitrator, plugins and deep baselines), the
:class:`~modarb.demos.wrapper.RecordDemos` Gymnasium wrapper (any policy driving the env),
``modarb play --human`` (a person at the keyboard), ``modarb replay --demos`` and the fit of
module weights and discounts (``modarb irl``). docs/demos.md describes every column.

A recorded episode replays exactly from its seed and actions through the rules core
(:func:`~modarb.demos.replay.replay_actions`); :func:`~modarb.demos.replay.verify` checks a
whole file that way.
"""

from modarb.demos.format import (
    FORMAT,
    SOURCES,
    DemoEpisode,
    Demos,
    DemosError,
    DemoWriter,
    EpisodeSettings,
    load_demos,
)
from modarb.demos.replay import replay_actions, verify
from modarb.demos.wrapper import RecordDemos

__all__ = [
    "FORMAT",
    "SOURCES",
    "DemoEpisode",
    "DemoWriter",
    "Demos",
    "DemosError",
    "EpisodeSettings",
    "RecordDemos",
    "load_demos",
    "replay_actions",
    "verify",
]
