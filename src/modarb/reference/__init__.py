"""Reference data shipped inside the package: the thesis's original experiment.

``original/`` holds six data files of the thesis author's public repository
(:data:`ORIGINAL_REPOSITORY` at :data:`ORIGINAL_COMMIT`), copied unchanged: the trained Q
tables ``Q1.txt`` (prize), ``Q2.txt`` (obstacle), ``Q3.txt`` (predator) and the result tables
``ModuleCombination``, ``ModuleSelection`` and ``ModuleVoting`` (its README says what each
holds). A seventh, ``Q3 (copy).txt`` (:data:`Q3_COPY`), is the same repository's file of that
name at commit :data:`Q3_COPY_COMMIT`, also copied unchanged: the predator table before what
looks like a hand edit. It equals ``Q3.txt`` except for 12 values, the three moves that do not
step onto an adjacent predator at each of the four adjacent offsets, which are -100 in the
copy and 0 in ``Q3.txt``. The files are read through :mod:`importlib.resources`, so they work
from an installed wheel as well as from a source checkout, and tests and ``modarb reproduce``
need nothing from outside the package.

Readers of the formats live with their users: :mod:`modarb.modules.original` (the Q tables)
and :mod:`modarb.analysis.published` (the result tables). This module only finds the bytes.
"""

from __future__ import annotations

import hashlib
import os
from importlib import resources
from pathlib import Path

from modarb._atomic import read_limited

ORIGINAL_REPOSITORY = "corgiTrax/Modular-Reinforcement-Learning"
"""GitHub repository of the thesis's original code and data."""
ORIGINAL_COMMIT = "ba59aca13708ca8f067fa250870076c790c67815"
"""The commit ("experiment version", 2014-08-07) the packaged files were copied from."""
Q_FILES = ("Q1.txt", "Q2.txt", "Q3.txt")
"""The trained Q tables of the prize, obstacle and predator modules, in that order."""
RESULT_FILES = ("ModuleCombination", "ModuleSelection", "ModuleVoting")
"""The published result tables (ModuleVoting is a 5-trial test run, not the experiment)."""
Q3_COPY = "Q3 (copy).txt"
"""The predator's table before its hand edit (the repository's file name, spaces included)."""
Q3_COPY_COMMIT = "a1de31e7a84a5a2033f7475e5fe0c9dc76c2e298"
"""The commit of :data:`ORIGINAL_REPOSITORY` that :data:`Q3_COPY` was copied from."""
ORIGINAL_FILES = (*Q_FILES, *RESULT_FILES, Q3_COPY)
"""Every packaged file of the original repository."""
SOURCE_COMMIT = {name: ORIGINAL_COMMIT for name in (*Q_FILES, *RESULT_FILES)} | {
    Q3_COPY: Q3_COPY_COMMIT
}
"""The commit each packaged file was copied from."""
ORIGINAL_SHA256 = {
    "Q1.txt": "ac8d2de833745c371edfe54a824b367fa928302d525757654e9650867f76c383",
    "Q2.txt": "f9588612631a95252e62fbde89b82227627da681a763a63975a8af7b6bfbb174",
    "Q3.txt": "5337dbf65466a7d9e2acf26ac894a8794bbefabc9934cab62866ebf3d01121d6",
    "ModuleCombination": "8a6598cb4f0cecfb0b3fa5ea880bfa143f7eee17cd6ccba698f69363a44ab8d2",
    "ModuleSelection": "1d91e4cb456fbbc725f42d61ec26509aa6bd87d6de4c8d5d174c7685effa1d3d",
    "ModuleVoting": "3abffa97dc6ccddb1536e3d2da325236cf959d9a01de322f8b847bb12036588c",
    Q3_COPY: "43091f00f436c869f3e08e7a8a7e843952b1d834222709892919be685e557e32",
}
"""SHA-256 of each file as it is at its :data:`SOURCE_COMMIT` (the packaged copies match)."""


MAX_ORIGINAL_BYTES = 1_000_000
"""Most bytes of an original file read from a folder: the largest packaged one (``Q1.txt``,
1,448 lines) is about 30 KB, so a larger file is refused by its size before it is read."""


def read_original(name: str, folder: str | os.PathLike[str] | None = None) -> tuple[bytes, str]:
    """``(content, where)``: the bytes of original file ``name`` and a name for messages.

    ``folder=None`` reads the packaged copy; otherwise ``folder/name``. Raises ``ValueError``
    (one line, naming the file) when the file is missing, is not a file, is larger than
    :data:`MAX_ORIGINAL_BYTES` or cannot be read.
    """
    if folder is None:
        res = resources.files(__name__).joinpath("original", name)
        where = f"packaged original file {name!r}"
        if not res.is_file():
            raise ValueError(f"{where} is missing from this installation of modarb")
        return res.read_bytes(), where
    path = Path(folder) / name
    where = f"{str(path)!r}"
    if not Path(folder).is_dir():
        raise ValueError(f"original data folder {str(folder)!r} does not exist or is no folder")
    if not path.exists():
        raise ValueError(f"{where} does not exist")
    if not path.is_file():
        raise ValueError(f"{where} is not a file")
    try:
        return read_limited(path, MAX_ORIGINAL_BYTES, where), where
    except OSError as exc:
        raise ValueError(f"{where} cannot be read: {exc.strerror or exc}") from None
    except ValueError as exc:
        raise ValueError(
            f"{exc}: the original tables are kilobytes, so this is not one of them"
        ) from None


def sha256(data: bytes) -> str:
    """Hex SHA-256 of ``data`` (what :data:`ORIGINAL_SHA256` records)."""
    return hashlib.sha256(data).hexdigest()


__all__ = [
    "MAX_ORIGINAL_BYTES",
    "ORIGINAL_COMMIT",
    "ORIGINAL_FILES",
    "ORIGINAL_REPOSITORY",
    "ORIGINAL_SHA256",
    "Q3_COPY",
    "Q3_COPY_COMMIT",
    "Q_FILES",
    "RESULT_FILES",
    "SOURCE_COMMIT",
    "read_original",
    "sha256",
]
