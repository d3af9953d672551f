"""Watch one episode: a record of every step with the modules' advice, and files made from it.

:func:`record_episode` plays one episode of ``modarb/PredatorPrize-v0`` with a
:class:`~modarb.arbitration.agent.ModularAgent` and keeps, per step, the env's ``rgb_array``
frame, the reward so far and the agent's :class:`~modarb.arbitration.agent.Explanation` of
the decision taken there (the same object ``modarb play --explain`` prints).
:func:`write_gif`, :func:`write_mp4` and :func:`write_html` turn a record into an animated
GIF, an MP4 video and one self-contained HTML page with a step slider;
:func:`plan_outputs` and :func:`write_replay` are what ``modarb replay`` calls.

Why a package of its own: recording plays the env with the agent, which is not analysis
(analysis reads stored results and never plays anything), and it needs both the env and the
arbitration layer, so it sits above them. The writers read only a record, need nothing of
analysis (whose figures and report are about sweeps) and bring their own optional
dependency (MP4: the ``video`` extra), so they live beside the record they draw. Nothing
below this package imports it; ``cli.py`` calls it.
"""

from modarb.replay.files import file_stem, plan_outputs, write_replay
from modarb.replay.page import write_html
from modarb.replay.record import (
    Episode,
    ReplayStep,
    check_settings,
    episode_from_demos,
    record_episode,
)
from modarb.replay.video import MissingExtraError, check_formats, write_gif, write_mp4

__all__ = [
    "Episode",
    "MissingExtraError",
    "ReplayStep",
    "check_formats",
    "check_settings",
    "file_stem",
    "plan_outputs",
    "episode_from_demos",
    "record_episode",
    "write_gif",
    "write_html",
    "write_mp4",
    "write_replay",
]
