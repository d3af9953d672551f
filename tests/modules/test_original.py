"""The original Q tables: the text format's reader and their import into a module set."""

from importlib import resources

import numpy as np
import pytest

from modarb.domain.rules import ACTION_DC, ACTION_DR
from modarb.modules import load_modules
from modarb.modules.original import (
    ORIGINAL_CLASSES,
    ORIGINAL_SIZE,
    PREDATOR_TABLES,
    import_original,
    parse_q_text,
    read_q_file,
)
from modarb.modules.relstate import state_index
from modarb.reference import (
    ORIGINAL_COMMIT,
    ORIGINAL_REPOSITORY,
    ORIGINAL_SHA256,
    Q3_COPY,
    Q3_COPY_COMMIT,
    Q_FILES,
)

VRANGE = {"Q1.txt": 9, "Q2.txt": 9, "Q3.txt": 3}
NAMES = {"Q1.txt": "prize", "Q2.txt": "obstacle", "Q3.txt": "predator"}


def packaged_lines(name: str) -> list[str]:
    return resources.files("modarb.reference").joinpath("original", name).read_text().splitlines()


@pytest.fixture
def folder(tmp_path):
    """A folder holding copies of the three packaged tables, to be spoiled by a test."""
    for name in Q_FILES:
        src = resources.files("modarb.reference").joinpath("original", name)
        (tmp_path / name).write_bytes(src.read_bytes())
    return tmp_path


def spoil(folder, name: str, edit) -> None:
    path = folder / name
    path.write_text(edit(path.read_text().splitlines()))


# --- the import -------------------------------------------------------------------------------


def test_import_round_trips_every_value(tmp_path):
    """Saved and loaded again, every table value is the file's value of the same offset and
    action (read here line by line, not by the reader under test)."""
    path = import_original().save(tmp_path / "original.npz")
    loaded = load_modules(path)
    for name in Q_FILES:
        v, lines = VRANGE[name], packaged_lines(name)
        side = 2 * v + 1
        table = loaded.tables[NAMES[name]]
        assert table.shape == ((2 * ORIGINAL_SIZE - 1) ** 2, 4)
        seen = np.zeros(table.shape[0], dtype=bool)
        for dr in range(-v, v + 1):
            for dc in range(-v, v + 1):
                row = state_index(dr, dc, ORIGINAL_SIZE)
                seen[row] = True
                for a in range(4):
                    line = lines[((dr + v) * side + (dc + v)) * 4 + a]
                    assert table[row, a] == float(line), (name, dr, dc, a)
        assert not table[~seen].any()  # outside the vision range: zeros, never read
        assert seen.sum() == side * side


def test_index_order_matches_modarb_relative_state():
    """A prize next to the agent is worth most by the move onto it: the file's row offset is
    modarb's dr and its action order is modarb's (Up, Down, Left, Right)."""
    ms = import_original()
    for a in range(4):
        row = ms.tables["prize"][state_index(int(ACTION_DR[a]), int(ACTION_DC[a]), 10)]
        assert int(np.argmax(row)) == a
        assert row[a] == pytest.approx(10.0, abs=0.01)


def test_classes_as_run():
    ms = import_original()
    assert ms.names == ("prize", "obstacle", "predator")
    assert ms.classes == ORIGINAL_CLASSES
    assert ms.size == ORIGINAL_SIZE == 10 and ms.config.size == 10
    prize, obstacle, predator = ms.classes
    assert (prize.reward, prize.gamma, prize.vision, prize.terminal) == (10.0, 0.7, 9, True)
    # The original's training episodes end on the obstacle (reinforceM2.py) and count a
    # capture only on the same cell (reinforceM3.py): terminal obstacle, 'enter' contact.
    assert (obstacle.reward, obstacle.gamma, obstacle.vision, obstacle.terminal) == (
        -10.0,
        0.0,
        9,
        True,
    )
    assert (predator.reward, predator.gamma, predator.vision) == (-100.0, 0.0, 3)
    assert (predator.contact, predator.motion, predator.plane) == ("enter", "chase", "predator")


def test_history_names_the_source():
    (record,) = import_original().history
    assert record["imported"] is True and record["step"] == "import-original"
    assert record["repository"] == ORIGINAL_REPOSITORY
    assert record["commit"] == ORIGINAL_COMMIT
    assert record["files"] == {n: ORIGINAL_SHA256[n] for n in Q_FILES}
    assert record["files_as_at_commit"] is True
    assert record["training"]["prize"] == {
        "file": "Q1.txt",
        "vrange": 9,
        "reward": 10.0,
        "gamma": 0.7,
        "episodes": 100,
        "max_episode_steps": 100,
    }
    assert record["training"]["obstacle"]["episodes"] == 10
    assert record["training"]["predator"]["episodes"] == 20


def test_a_folder_copy_imports_the_same_set(folder):
    assert import_original(folder).checksum == import_original().checksum


def test_other_files_are_recorded_as_such(folder):
    spoil(folder, "Q1.txt", lambda ls: "\n".join(["0.5", *ls[1:]]) + "\n")
    (record,) = import_original(folder).history
    assert record["files_as_at_commit"] is False
    assert record["files"]["Q1.txt"] != ORIGINAL_SHA256["Q1.txt"]


# --- the predator's table before its hand edit ----------------------------------------------


def test_the_unedited_predator_table_differs_at_the_12_adjacent_entries():
    """predator_table='copy' changes only the predator's table, and there exactly the 12
    entries next to the agent where the copy has -100 (read here line by line)."""
    edited, unedited = import_original(), import_original(predator_table="copy")
    assert unedited.classes == edited.classes and unedited.config == edited.config
    for name in ("prize", "obstacle"):
        assert np.array_equal(unedited.tables[name], edited.tables[name]), name
    lines = packaged_lines(Q3_COPY)
    want = edited.tables["predator"].copy()
    for dr in range(-3, 4):
        for dc in range(-3, 4):
            for a in range(4):
                want[state_index(dr, dc, ORIGINAL_SIZE), a] = float(
                    lines[((dr + 3) * 7 + (dc + 3)) * 4 + a]
                )
    assert np.array_equal(unedited.tables["predator"], want)
    changed = np.argwhere(unedited.tables["predator"] != edited.tables["predator"])
    assert len(changed) == 12
    assert (unedited.tables["predator"][tuple(changed.T)] == -100.0).all()
    assert unedited.checksum != edited.checksum


def test_the_unedited_import_names_its_file_and_commit():
    (record,) = import_original(predator_table="copy").history
    assert record["predator_table"] == "copy"
    assert record["files"] == {
        "Q1.txt": ORIGINAL_SHA256["Q1.txt"],
        "Q2.txt": ORIGINAL_SHA256["Q2.txt"],
        Q3_COPY: ORIGINAL_SHA256[Q3_COPY],
    }
    assert record["files_as_at_commit"] is True
    assert record["file_commits"] == {
        "Q1.txt": ORIGINAL_COMMIT,
        "Q2.txt": ORIGINAL_COMMIT,
        Q3_COPY: Q3_COPY_COMMIT,
    }
    assert record["training"]["predator"]["file"] == Q3_COPY
    # The default's record is as it was: no new keys.
    (default,) = import_original().history
    assert "predator_table" not in default and "file_commits" not in default


def test_the_unedited_table_from_a_folder(folder):
    with pytest.raises(ValueError, match=r"Q3 \(copy\)\.txt.* does not exist"):
        import_original(folder, predator_table="copy")
    src = resources.files("modarb.reference").joinpath("original", Q3_COPY)
    (folder / Q3_COPY).write_bytes(src.read_bytes())
    (folder / "Q3.txt").unlink()  # not read
    got = import_original(folder, predator_table="copy")
    assert got.checksum == import_original(predator_table="copy").checksum


@pytest.mark.parametrize("value", ["q3", "unedited", "", None, 3])
def test_an_unknown_predator_table_is_one_line(value):
    message = r"^predator_table: .* is not one of 'Q3' \(Q3\.txt\), 'copy' \(Q3 \(copy\)\.txt\)$"
    with pytest.raises(ValueError, match=message) as info:
        import_original(predator_table=value)
    assert "\n" not in str(info.value)
    assert set(PREDATOR_TABLES) == {"Q3", "copy"}


# --- the reader -------------------------------------------------------------------------------

PARAMS = ["Vrange: 1", "Reward: 5", "Gamma: 0.5"]
EPISODES = "Alpha, epsilon, number of episodes and steps/episode: 7 30"
TINY = "\n".join([*(str(float(i)) for i in range(36)), *PARAMS, EPISODES])


def test_parse_a_hand_made_table():
    q = parse_q_text(TINY.encode(), "tiny", 1)
    assert q.table.shape == (9, 4)
    assert q.table[2, 3] == 11.0  # row (dr, dc) = (-1, 1), action Right: the 12th value
    assert (q.vrange, q.reward, q.gamma, q.episodes, q.max_episode_steps) == (1, 5.0, 0.5, 7, 30)


def test_read_q_file(folder):
    q = read_q_file(folder / "Q3.txt", 3)
    assert q.table.shape == (49, 4) and q.vrange == 3


@pytest.mark.parametrize(
    ("name", "edit", "message"),
    [
        ("Q3.txt", lambda ls: "\n".join(ls[:100]), r"Q3\.txt.* is short: 100 values, expected 196"),
        (
            "Q2.txt",
            lambda ls: "\n".join(ls[:1444]),
            r"Q2\.txt.* is short: .*training-parameter lines",
        ),
        (
            "Q2.txt",
            lambda ls: "\n".join(ls[:1446]),
            r"Q2\.txt.* is short: .*training-parameter lines",
        ),
        (
            "Q1.txt",
            lambda ls: "\n".join([*ls[:16], "abc", *ls[17:]]),
            r"Q1\.txt.*: line 17 holds 'abc', not a number",
        ),
        (
            "Q1.txt",
            lambda ls: "\n".join([*ls[:4], "nan", *ls[5:]]),
            r"Q1\.txt.*: line 5 holds 'nan', not a finite number",
        ),
        ("Q1.txt", lambda ls: "\n".join([*ls[:3], "", *ls[4:]]), r"Q1\.txt.*: line 4 is empty"),
        (
            "Q1.txt",
            lambda ls: "\n".join(packaged_lines("Q3.txt")),
            r"Q1\.txt.* is wrongly sized: a VRANGE 3 table \(196 values\), expected 1444 values "
            r"\(19 x 19 x 4 for VRANGE 9\)",
        ),
        (
            "Q3.txt",
            lambda ls: "\n".join(ls[:196] + ["0.0"] * 4 + ls[196:]),
            r"Q3\.txt.* is wrongly sized: 200 values, expected 196",
        ),
        (
            "Q2.txt",
            lambda ls: "\n".join([*ls[:1444], "Vrange: 9", "Reward -10", *ls[1446:]]),
            r"Q2\.txt.*: line 1446 should read 'Reward: <number>', got 'Reward -10'",
        ),
        (
            "Q2.txt",
            lambda ls: "\n".join([*ls, "1.0"]),
            r"Q2\.txt.*: line 1449 follows the four training-parameter lines",
        ),
        ("Q3.txt", lambda ls: "", r"Q3\.txt.* is empty"),
        (
            "Q1.txt",
            lambda ls: "\n".join([*ls[:1446], "Gamma: 0.5", *ls[1447:]]),
            r"Q1\.txt.* was trained with gamma 0\.5; the original prize module has gamma 0\.7",
        ),
    ],
    ids=[
        "short",
        "no-parameters",
        "parameters-cut",
        "non-numeric",
        "nan",
        "empty-line",
        "other-vrange",
        "too-many-values",
        "malformed-parameter",
        "trailing-line",
        "empty-file",
        "other-gamma",
    ],
)
def test_bad_files_give_one_line_naming_the_file(folder, name, edit, message):
    spoil(folder, name, edit)
    with pytest.raises(ValueError, match=message) as info:
        import_original(folder)
    assert "\n" not in str(info.value)


def test_a_missing_file_is_named(folder):
    (folder / "Q2.txt").unlink()
    with pytest.raises(ValueError, match=r"Q2\.txt.* does not exist"):
        import_original(folder)


def test_binary_content_is_refused(folder):
    (folder / "Q1.txt").write_bytes(b"\x89PNG\r\n\x1a\n\x00\xff")
    with pytest.raises(ValueError, match=r"Q1\.txt.* is not a text file"):
        import_original(folder)


def test_a_missing_folder_is_named(tmp_path):
    with pytest.raises(ValueError, match="does not exist or is no folder"):
        import_original(tmp_path / "nowhere")
