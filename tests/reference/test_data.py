"""The original experiment's data files ship inside the package, unchanged."""

import hashlib
import shutil
import subprocess
import sys
import zipfile
from importlib import resources
from pathlib import Path

import pytest

from modarb.reference import (
    ORIGINAL_COMMIT,
    ORIGINAL_FILES,
    ORIGINAL_REPOSITORY,
    ORIGINAL_SHA256,
    Q3_COPY,
    Q3_COPY_COMMIT,
    SOURCE_COMMIT,
    read_original,
    sha256,
)

ROOT = Path(__file__).resolve().parents[2]


def test_every_file_is_packaged_unchanged():
    folder = resources.files("modarb.reference").joinpath("original")
    for name in ORIGINAL_FILES:
        data = folder.joinpath(name).read_bytes()
        assert hashlib.sha256(data).hexdigest() == ORIGINAL_SHA256[name], name
        got, where = read_original(name)
        assert got == data and name in where


def test_readme_names_the_source():
    text = resources.files("modarb.reference").joinpath("original", "README.md").read_text()
    assert ORIGINAL_REPOSITORY in text and ORIGINAL_COMMIT in text and Q3_COPY_COMMIT in text
    for name in ORIGINAL_FILES:
        assert f"`{name}`" in text, name
    assert set(SOURCE_COMMIT) == set(ORIGINAL_FILES) == set(ORIGINAL_SHA256)
    assert SOURCE_COMMIT[Q3_COPY] == Q3_COPY_COMMIT != ORIGINAL_COMMIT


def test_the_copy_is_q3_before_its_hand_edit():
    """Q3 (copy).txt equals Q3.txt but for 12 values, read line by line here: at each of the
    four offsets next to the agent, the three moves that do not step onto the predator, -100
    in the copy and 0 in Q3.txt. The training-parameter lines are the same."""
    edited = read_original("Q3.txt")[0].decode().splitlines()
    copy = read_original(Q3_COPY)[0].decode().splitlines()
    assert len(edited) == len(copy) == 7 * 7 * 4 + 4
    assert edited[196:] == copy[196:]
    moves = {0: (-1, 0), 1: (1, 0), 2: (0, -1), 3: (0, 1)}  # Up, Down, Left, Right
    differ = set()
    for i in range(196):
        if edited[i] != copy[i]:
            assert (float(edited[i]), float(copy[i])) == (0.0, -100.0), i
            cell, action = divmod(i, 4)
            differ.add((cell // 7 - 3, cell % 7 - 3, action))
    adjacent = {(-1, 0), (1, 0), (0, -1), (0, 1)}
    expected = {(dr, dc, a) for dr, dc in adjacent for a in range(4) if moves[a] != (dr, dc)}
    assert len(expected) == 12 and differ == expected


def test_read_from_a_folder(tmp_path):
    (tmp_path / "Q1.txt").write_bytes(b"1.0\n")
    data, where = read_original("Q1.txt", tmp_path)
    assert data == b"1.0\n" and sha256(data) == hashlib.sha256(b"1.0\n").hexdigest()
    assert str(tmp_path / "Q1.txt") in where


def test_read_errors_name_the_file(tmp_path):
    with pytest.raises(ValueError, match=r"Q2\.txt.* does not exist"):
        read_original("Q2.txt", tmp_path)
    (tmp_path / "Q3.txt").mkdir()
    with pytest.raises(ValueError, match=r"Q3\.txt.* is not a file"):
        read_original("Q3.txt", tmp_path)
    with pytest.raises(ValueError, match=r"folder .*nowhere.* does not exist"):
        read_original("Q1.txt", tmp_path / "nowhere")


@pytest.mark.slow
def test_a_built_wheel_ships_the_data(tmp_path):
    """A non-editable install gets the files: build a wheel from a copy of the sources."""
    src = tmp_path / "src"
    shutil.copytree(
        ROOT / "src", src / "src", ignore=shutil.ignore_patterns("__pycache__", "*.egg-info")
    )
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, src / name)
    out = tmp_path / "wheel"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            str(src),
            "--no-deps",
            "--no-build-isolation",
            "-q",
            "-w",
            str(out),
        ],
        check=True,
        capture_output=True,
    )
    (wheel,) = out.glob("modarb-*.whl")
    with zipfile.ZipFile(wheel) as zf:
        names = set(zf.namelist())
        for name in (*ORIGINAL_FILES, "README.md"):
            assert f"modarb/reference/original/{name}" in names, name
        for name in ORIGINAL_FILES:
            data = zf.read(f"modarb/reference/original/{name}")
            assert hashlib.sha256(data).hexdigest() == ORIGINAL_SHA256[name], name
