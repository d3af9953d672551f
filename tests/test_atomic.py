"""Atomic writes: on a failing file system the old file stays, no temporary is left, and
the error names the file."""

import errno
import os

import pytest

import modarb._atomic as atomic
from modarb._atomic import atomic_write


class _FailingFsync:
    """``os`` for modarb._atomic, with ``fsync`` failing as on a full disk."""

    def __getattr__(self, name):
        return getattr(os, name)

    @staticmethod
    def fsync(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def test_a_full_disk_keeps_the_old_file_and_names_the_new_one(tmp_path, monkeypatch):
    path = tmp_path / "table.parquet"
    path.write_bytes(b"old")
    monkeypatch.setattr(atomic, "os", _FailingFsync())
    with pytest.raises(OSError) as err:
        atomic_write(path, lambda fh: fh.write(b"new" * 1000))
    assert err.value.errno == errno.ENOSPC and err.value.filename == str(path)
    assert path.read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["table.parquet"]


def test_a_write_that_fails_half_way_leaves_nothing(tmp_path):
    path = tmp_path / "new.bin"

    def write(fh):
        fh.write(b"x" * 4096)
        raise OSError(errno.ENOSPC, "No space left on device")

    with pytest.raises(OSError) as err:
        atomic_write(path, write)
    assert err.value.filename == str(path)
    assert list(tmp_path.iterdir()) == []


def test_an_error_that_is_not_the_file_systems_passes_unchanged(tmp_path):
    with pytest.raises(KeyError):
        atomic_write(tmp_path / "x", lambda fh: {}["missing"])
    assert list(tmp_path.iterdir()) == []
