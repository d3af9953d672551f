"""The thesis's original trained Q tables, read into a modarb module set.

The experiment behind the thesis's Chapter 4 was run by the author's code (repository
:data:`~modarb.reference.ORIGINAL_REPOSITORY`, commit :data:`~modarb.reference.ORIGINAL_COMMIT`)
with three trained tables, ``Q1.txt`` (prize), ``Q2.txt`` (obstacle) and ``Q3.txt`` (predator),
shipped in :mod:`modarb.reference`. :func:`import_original` turns them into a
:class:`~modarb.modules.ModuleSet` that the engine can play (``modarb import-original``).

``Q3.txt`` looks edited by hand: the same repository holds ``Q3 (copy).txt`` at commit
:data:`~modarb.reference.Q3_COPY_COMMIT` (packaged as :data:`~modarb.reference.Q3_COPY`),
which equals it except for the 12 values of the three moves that do not step onto an adjacent
predator, at each of the four adjacent offsets: -100 in the copy, 0 in ``Q3.txt``. No training
by the commit's code gives zeros there (docs/modules.md). ``import_original(predator_table=
"copy")`` imports the set with that unedited predator table instead (:data:`PREDATOR_TABLES`).

The text format (written by ``mathtool.writeQToFile`` and ``writeTrainParamsToFile``): one
value per line, the table ``Q[row offset][column offset][action]`` in row-major order, then
four lines of training parameters::

    Vrange: 9
    Reward: 10
    Gamma: 0.7
    Alpha, epsilon, number of episodes and steps/episode: 100 100

(the last line holds, despite its label, two numbers: episodes per placement and the step cap
of an episode). A table of vision range VRANGE has ``(2 VRANGE + 1)**2 * 4`` values: 1444 for
the prize and obstacle tables (VRANGE 9, 19 x 19 x 4), 196 for the predator's (VRANGE 3,
7 x 7 x 4).
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from modarb.domain.rules import N_ACTIONS
from modarb.modules.artifact import ModuleSet, q_weights
from modarb.modules.classes import ORIGINAL_CLASSES, ModuleClass
from modarb.modules.config import TrainConfig
from modarb.modules.relstate import embed_table
from modarb.reference import (
    ORIGINAL_COMMIT,
    ORIGINAL_REPOSITORY,
    ORIGINAL_SHA256,
    Q3_COPY,
    Q_FILES,
    SOURCE_COMMIT,
    read_original,
    sha256,
)

ORIGINAL_SIZE = 10
"""Table size of the imported set: VRANGE 9 gives offsets -9 .. 9, the 19 = 2 * 10 - 1 rows
per axis of a modarb table trained at size 10 (enough for every offset of the 9 x 9 world)."""

PREDATOR_TABLES = {"Q3": "Q3.txt", "copy": Q3_COPY}
"""The predator tables :func:`import_original` reads, by name: ``"Q3"`` the table the
experiment ran with (the default), ``"copy"`` the same table before its hand edit."""

# The classes as run (gammas, visions, contact and episode ends from the training code).
ORIGINAL_PRIZE, ORIGINAL_OBSTACLE, ORIGINAL_PREDATOR = ORIGINAL_CLASSES

_PARAMS = (
    ("Vrange", r"Vrange:\s*(\S+)"),
    ("Reward", r"Reward:\s*(\S+)"),
    ("Gamma", r"Gamma:\s*(\S+)"),
    ("episodes", r"Alpha, epsilon, number of episodes and steps/episode:\s*(\S+)\s+(\S+)"),
)
_PARAM_TEXT = {
    "Vrange": "'Vrange: <integer>'",
    "Reward": "'Reward: <number>'",
    "Gamma": "'Gamma: <number>'",
    "episodes": "'Alpha, epsilon, number of episodes and steps/episode: <episodes> <steps>'",
}


@dataclass(frozen=True)
class OriginalQ:
    """One table of the original text format, as read."""

    vrange: int
    """Vision range VRANGE: the table covers offsets ``-vrange .. vrange`` on both axes."""
    table: np.ndarray
    """``float64[(2 vrange + 1)**2, 4]``: row ``(dr + vrange) * (2 vrange + 1) + (dc + vrange)``
    for the object at offset ``(dr, dc)`` from the agent; columns Up, Down, Left, Right."""
    reward: float
    gamma: float
    episodes: int
    """Training episodes per (agent cell, object cell) placement."""
    max_episode_steps: int
    """Step cap of one training episode."""

    def to_dict(self) -> dict[str, Any]:
        """The training parameters (not the table) as JSON-able fields."""
        return {
            "vrange": self.vrange,
            "reward": self.reward,
            "gamma": self.gamma,
            "episodes": self.episodes,
            "max_episode_steps": self.max_episode_steps,
        }


def _shape_text(vrange: int) -> str:
    side = 2 * vrange + 1
    return f"{side * side * N_ACTIONS} values ({side} x {side} x {N_ACTIONS} for VRANGE {vrange})"


def _shown(text: str) -> str:
    """``text`` as an error message quotes it: at most 40 characters of it."""
    return repr(text) if len(text) <= 40 else f"{text[:37]!r}... ({len(text):,} characters)"


def _number(text: str, where: str, line: int, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ValueError(
            f"{where}: line {line} holds {_shown(text)}, not a number ({what})"
        ) from None
    if not math.isfinite(value):
        raise ValueError(
            f"{where}: line {line} holds {_shown(text)}, not a finite number ({what})"
        )
    return value


def _integer(text: str, where: str, line: int, what: str) -> int:
    value = _number(text, where, line, what)
    if value != int(value) or value < 0:
        raise ValueError(
            f"{where}: line {line} holds {_shown(text)}, not a whole number ({what})"
        )
    return int(value)


def parse_q_text(data: bytes, where: str, vrange: int) -> OriginalQ:
    """Read a table of the original text format (module docstring) that must have vision
    range ``vrange``.

    ``where`` names the file in messages. Raises ``ValueError`` with one line naming the file
    and what is wrong: not text, empty, a line that is not a (finite) number, too few values
    (short), a table of another VRANGE or another number of values (wrongly sized), or
    missing or malformed training-parameter lines.
    """
    expected = (2 * vrange + 1) ** 2 * N_ACTIONS
    try:
        text = data.decode("ascii")
    except UnicodeDecodeError:
        raise ValueError(
            f"{where} is not a text file of numbers (it holds non-ASCII bytes)"
        ) from None
    lines = text.splitlines()
    while lines and not lines[-1].strip():
        lines.pop()
    if not lines:
        raise ValueError(f"{where} is empty; expected {_shape_text(vrange)}")
    n_values = next((i for i, s in enumerate(lines) if s.lstrip().startswith("Vrange")), None)
    params = [] if n_values is None else lines[n_values:]
    body = lines if n_values is None else lines[:n_values]
    # A table of another vision range says so in its first parameter line: name it.
    if params:
        m = re.fullmatch(_PARAMS[0][1], params[0].strip())
        if m is not None:
            got = _integer(m.group(1), where, len(body) + 1, "Vrange")
            if got != vrange:
                raise ValueError(
                    f"{where} is wrongly sized: a VRANGE {got} table ({len(body)} values), "
                    f"expected {_shape_text(vrange)}"
                )
    values = np.empty(len(body), dtype=np.float64)
    for i, s in enumerate(body):
        if not s.strip():
            raise ValueError(f"{where}: line {i + 1} is empty, expected a Q value")
        values[i] = _number(s.strip(), where, i + 1, "a Q value")
    if len(body) < expected:
        raise ValueError(f"{where} is short: {len(body)} values, expected {_shape_text(vrange)}")
    if len(body) > expected:
        raise ValueError(
            f"{where} is wrongly sized: {len(body)} values, expected {_shape_text(vrange)}"
        )
    if len(params) < len(_PARAMS):
        raise ValueError(
            f"{where} is short: it ends after {len(lines)} lines, before its four "
            f"training-parameter lines (Vrange, Reward, Gamma, episodes and steps) are complete"
        )
    if len(params) > len(_PARAMS):
        raise ValueError(
            f"{where}: line {expected + len(_PARAMS) + 1} follows the four training-parameter "
            f"lines; expected the file to end there"
        )
    found: dict[str, tuple[str, ...]] = {}
    for k, ((key, pattern), s) in enumerate(zip(_PARAMS, params, strict=True)):
        m = re.fullmatch(pattern, s.strip())
        if m is None:
            raise ValueError(
                f"{where}: line {expected + k + 1} should read {_PARAM_TEXT[key]}, got {s!r}"
            )
        found[key] = m.groups()
    line = expected + 1
    return OriginalQ(
        vrange=_integer(found["Vrange"][0], where, line, "Vrange"),
        table=values.reshape(-1, N_ACTIONS),
        reward=_number(found["Reward"][0], where, line + 1, "Reward"),
        gamma=_number(found["Gamma"][0], where, line + 2, "Gamma"),
        episodes=_integer(found["episodes"][0], where, line + 3, "episodes"),
        max_episode_steps=_integer(found["episodes"][1], where, line + 3, "steps per episode"),
    )


def read_q_file(path: str | os.PathLike[str], vrange: int) -> OriginalQ:
    """:func:`parse_q_text` of the file at ``path`` (errors name it; a missing file too)."""
    p = Path(path)
    data, where = read_original(p.name, p.parent)
    return parse_q_text(data, where, vrange)


def import_original(
    folder: str | os.PathLike[str] | None = None, predator_table: str = "Q3"
) -> ModuleSet:
    """The original experiment's three tables as a module set (``folder=None``: the copies
    packaged in :mod:`modarb.reference`; else a folder holding ``Q1.txt`` .. ``Q3.txt``).

    ``predator_table`` (a key of :data:`PREDATOR_TABLES`) picks the predator's file:
    ``"Q3"`` reads ``Q3.txt``, the table the experiment ran with; ``"copy"`` reads
    ``Q3 (copy).txt``, the same table before its hand edit (the module docstring). The
    prize and obstacle tables are the same either way.

    Classes are :data:`ORIGINAL_CLASSES`: prize (+10, gamma 0.7, vision 9), obstacle (-10,
    gamma 0.0, vision 9, terminal: ``reinforceM2.py`` ends an episode on the obstacle),
    predator (-100, gamma 0.0, contact 'enter': the same cell after both moves, as
    ``reinforceM3.py`` tests it; chase, vision 3).

    **Index order.** The original code maps an object to the state
    ``[obj_row - agent_row + VRANGE, obj_col - agent_col + VRANGE]`` (``stateMapping_M1`` ..
    ``_M3`` in ``reinforceM1.py`` .. ``reinforceM3.py``), writes ``Q[row][col][action]``
    row-major (``mathtool.writeQToFile``) and numbers the actions Up 0 (row - 1), Down 1,
    Left 2, Right 3 (``config.py``, ``reinforceClass.Agent.move``). modarb's relative state
    (:mod:`modarb.modules.relstate`) is ``(dr, dc) = object - agent`` at row
    ``(dr + M - 1) * (2M - 1) + (dc + M - 1)`` with the same four actions in the same order
    (:data:`modarb.domain.rules.ACTION_DR`). With ``M = ORIGINAL_SIZE = 10``, ``M - 1 = 9`` is
    the prize and obstacle tables' VRANGE, so their values go in unchanged, in file order; the
    predator's 7 x 7 table (VRANGE 3) is placed at the offsets ``-3 .. 3`` by
    :func:`~modarb.modules.relstate.embed_table` (zeros elsewhere, never read: the class sees
    only 3 cells). Every imported value equals the file's, value for value.

    The set's :class:`~modarb.modules.TrainConfig` records the table size (10) and the
    shared 100-step episode cap only: the classes were trained with different numbers of
    episodes by the original code, which the ``history`` record holds per class as each file
    states it, beside the repository, commit and every file's SHA-256 (``imported: true``).

    With ``predator_table="copy"`` the record also says ``"predator_table": "copy"`` and
    names each file's commit (``"file_commits"``: the copy's is not ``commit``).

    Raises ``ValueError`` (one line naming the file and what is wrong) for a missing, short,
    non-numeric or wrongly sized file, or one whose reward or gamma is not the class's, and
    for a ``predator_table`` that is not a key of :data:`PREDATOR_TABLES`.
    """
    if not isinstance(predator_table, str) or predator_table not in PREDATOR_TABLES:
        allowed = ", ".join(f"{k!r} ({v})" for k, v in PREDATOR_TABLES.items())
        raise ValueError(f"predator_table: {predator_table!r} is not one of {allowed}")
    files = (*Q_FILES[:2], PREDATOR_TABLES[predator_table])
    tables: dict[str, np.ndarray] = {}
    training: dict[str, dict[str, Any]] = {}
    hashes: dict[str, str] = {}
    for name, cls in zip(files, ORIGINAL_CLASSES, strict=True):
        data, where = read_original(name, folder)
        vrange = _vision(cls)
        q = parse_q_text(data, where, vrange)
        for field, got, want in (("reward", q.reward, cls.reward), ("gamma", q.gamma, cls.gamma)):
            if got != want:
                raise ValueError(
                    f"{where} was trained with {field} {got:g}; the original {cls.name} "
                    f"module has {field} {want:g}"
                )
        with np.errstate(over="ignore", invalid="ignore"):
            finite = bool(np.isfinite(q_weights(q.table)).all())
        if not finite:
            raise ValueError(
                f"{where} holds Q values too large to weigh (largest magnitude "
                f"{np.abs(q.table).max():g}): their module weights, the spread of each row, "
                f"are not finite numbers; the original's values are within a few hundred"
            )
        tables[cls.name] = embed_table(q.table, vrange, ORIGINAL_SIZE)
        training[cls.name] = {"file": name, **q.to_dict()}
        hashes[name] = sha256(data)
    record = {
        "step": "import-original",
        "imported": True,
        "repository": ORIGINAL_REPOSITORY,
        "commit": ORIGINAL_COMMIT,
        "files": hashes,
        "files_as_at_commit": all(hashes[n] == ORIGINAL_SHA256[n] for n in files),
        "training": training,
    }
    if predator_table != "Q3":  # the default's record (and so its checksum) stays as it was
        record["predator_table"] = predator_table
        record["file_commits"] = {n: SOURCE_COMMIT[n] for n in files}
    return ModuleSet(
        classes=ORIGINAL_CLASSES,
        tables=tables,
        config=TrainConfig.original(),
        history=(record,),
    )


def _vision(cls: ModuleClass) -> int:
    assert cls.vision is not None
    return cls.vision


__all__ = [
    "ORIGINAL_CLASSES",
    "ORIGINAL_OBSTACLE",
    "ORIGINAL_PREDATOR",
    "ORIGINAL_PRIZE",
    "ORIGINAL_SIZE",
    "OriginalQ",
    "PREDATOR_TABLES",
    "import_original",
    "parse_q_text",
    "read_q_file",
]
