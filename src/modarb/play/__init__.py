"""People play the task: ``modarb play --human`` serves a page on this machine where a
person moves the agent with the keyboard.

:class:`~modarb.play.session.PlaySession` holds a session: the env (the one rules core
steps every move; the page holds no rule), the advice of every arbitrator from
:meth:`~modarb.arbitration.agent.ModularAgent.explain`, the recording in the
demonstrations layout (:class:`~modarb.demos.RecordDemos`, source ``"person"``) and the
scoreboard of the same maps played by each arbitrator. :class:`~modarb.play.server.PlayServer`
serves it (standard library, 127.0.0.1, a per-session token); :mod:`modarb.play.page` is the
page, built from the replay page's board and advice pieces. docs/play.md tells the rest.

Why a package of its own: it plays the env with people and agents (above arbitration and
demos) and reuses the replay page (rank of replay), so it sits above both; nothing but the
command line imports it.
"""

from modarb.play.server import PlayServer, serve
from modarb.play.session import (
    PERSON,
    OutOfTurn,
    PlaySession,
    PlaySettings,
    arbitrator_result,
)

__all__ = [
    "PERSON",
    "OutOfTurn",
    "PlayServer",
    "PlaySession",
    "PlaySettings",
    "arbitrator_result",
    "serve",
]
