"""Atomic file writes: a reader sees the old file or the whole new one, never half of it.
And bounded reads: a file is read only up to a size its reader expects. And the two other
helpers of files: an exclusive lock against a second writer, and a file's digest; and rows
written atomically as CSV."""

from __future__ import annotations

import hashlib
import os
import stat
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO, BinaryIO


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write(path: str | os.PathLike[str], write: Callable[[BinaryIO], object]) -> Path:
    """Call ``write(fh)`` on a temporary file beside ``path``, flush it to disk, give it the
    usual permissions (0666 less the umask; ``mkstemp`` makes files private) and rename it
    onto ``path``. On any failure, including Ctrl-C, the temporary file is removed and
    ``path`` is left as it was. A failure of the file system (disk full, read-only, ...) is
    an ``OSError`` whose ``filename`` is ``path``."""
    path = Path(path)
    tmp: str | None = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException as exc:
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)
        if isinstance(exc, OSError) and exc.errno is not None:
            raise OSError(exc.errno, exc.strerror, str(path)) from exc
        raise
    return path


def atomic_write_rows(path: str | os.PathLike[str], rows: list[dict[str, object]]) -> None:
    """Write ``rows`` (dicts with the first row's keys) to ``path`` as CSV with a header,
    atomically (:func:`atomic_write`); nothing is written when there are no rows."""
    if not rows:
        return

    def write(fh: BinaryIO) -> None:
        import csv
        import io

        text = io.StringIO()
        w = csv.DictWriter(text, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
        fh.write(text.getvalue().encode())

    atomic_write(path, write)


def read_limited(path: str | os.PathLike[str], limit: int, what: str) -> bytes:
    """The bytes of ``path``, or ``ValueError`` ``"<what> is larger than <limit> bytes"``
    when it holds more than ``limit``: refused by its size before anything is read when it
    is a regular file, else after reading ``limit + 1`` bytes (a device such as
    ``/dev/zero`` or a pipe, whose size says nothing). ``OSError`` as ``open`` raises it."""
    with open(path, "rb") as fh:
        info = os.fstat(fh.fileno())
        if stat.S_ISREG(info.st_mode) and info.st_size > limit:
            raise ValueError(f"{what} is larger than {limit:,} bytes ({info.st_size:,})")
        data = fh.read(limit + 1)
    if len(data) > limit:
        raise ValueError(f"{what} is larger than {limit:,} bytes")
    return data


def try_lock(path: str | os.PathLike[str]) -> IO[str] | None:
    """Open ``path`` (created if missing) and take an exclusive advisory lock on it
    (``fcntl.flock``, released when the file is closed or the process ends); returns the open
    file, or ``None`` when another holder has it. Without ``fcntl`` (not POSIX) no lock is
    taken. An ``OSError`` of the open is raised as it is."""
    fh = open(path, "a")  # noqa: SIM115 (the caller holds it open)
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not on POSIX
        return fh
    try:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        fh.close()
        return None
    return fh


def sha256_file(path: str | os.PathLike[str]) -> str:
    """SHA-256 of a file's bytes, read a megabyte at a time."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()
