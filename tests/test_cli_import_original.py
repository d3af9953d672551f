"""``modarb import-original``: the original Q tables into a modules file, or a one-line error."""

from importlib import resources

import pytest
from typer.testing import CliRunner

from modarb.cli import app
from modarb.modules import load_modules
from modarb.modules.original import import_original
from modarb.reference import Q_FILES

runner = CliRunner()


@pytest.fixture
def folder(tmp_path):
    src = tmp_path / "original"
    src.mkdir()
    for name in Q_FILES:
        data = resources.files("modarb.reference").joinpath("original", name).read_bytes()
        (src / name).write_bytes(data)
    return src


def test_writes_a_loadable_file_from_the_packaged_copy(tmp_path):
    out = tmp_path / "sub" / "original.npz"
    result = runner.invoke(app, ["import-original", "--out", str(out)])
    assert result.exit_code == 0, result.output
    loaded = load_modules(out)
    assert loaded.checksum == import_original().checksum
    assert loaded.names == ("prize", "obstacle", "predator")
    assert [c.vision for c in loaded.classes] == [9, 9, 3]
    assert f"wrote {out}" in result.stdout


def test_reads_a_folder(folder, tmp_path):
    out = tmp_path / "m.npz"
    result = runner.invoke(app, ["import-original", str(folder), "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert load_modules(out).checksum == import_original().checksum


def _spoil_short(folder):
    lines = (folder / "Q3.txt").read_text().splitlines()
    (folder / "Q3.txt").write_text("\n".join(lines[:50]))
    return "Q3.txt"


def _spoil_text(folder):
    lines = (folder / "Q2.txt").read_text().splitlines()
    lines[9] = "zero"
    (folder / "Q2.txt").write_text("\n".join(lines))
    return "Q2.txt"


def _spoil_size(folder):
    (folder / "Q1.txt").write_bytes((folder / "Q3.txt").read_bytes())
    return "Q1.txt"


def _spoil_missing(folder):
    (folder / "Q2.txt").unlink()
    return "Q2.txt"


@pytest.mark.parametrize("spoil", [_spoil_short, _spoil_text, _spoil_size, _spoil_missing])
def test_bad_folders_exit_2_and_write_nothing(folder, tmp_path, spoil):
    name = spoil(folder)
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    out = out_dir / "m.npz"
    result = runner.invoke(app, ["import-original", str(folder), "--out", str(out)])
    assert result.exit_code == 2, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and name in lines[0]
    assert list(out_dir.iterdir()) == []


def test_an_existing_file_survives_a_failed_import(folder, tmp_path):
    out = tmp_path / "m.npz"
    out.write_bytes(b"keep me")
    _spoil_text(folder)
    result = runner.invoke(app, ["import-original", str(folder), "--out", str(out)])
    assert result.exit_code == 2
    assert out.read_bytes() == b"keep me"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.npz", "original"]


def test_a_missing_folder_and_a_folder_as_out(tmp_path):
    result = runner.invoke(app, ["import-original", str(tmp_path / "nowhere")])
    assert result.exit_code == 2 and "nowhere" in result.stderr
    result = runner.invoke(app, ["import-original", "--out", str(tmp_path)])
    assert result.exit_code == 2 and "is a folder" in result.stderr


def _spoil_huge(folder):
    """A file of lines much larger than any original table: refused by its size."""
    with open(folder / "Q1.txt", "wb") as fh:
        fh.write(b"1.0\n" * 300_000)
    return "is larger than 1,000,000 bytes (1,200,000)"


def _spoil_long_line(folder):
    lines = (folder / "Q2.txt").read_text().splitlines()
    lines[3] = "9" * 200_000 + "x"
    (folder / "Q2.txt").write_text("\n".join(lines))
    return "line 4 holds '9999999999999999999999999999999999999'... (200,001 characters)"


def _spoil_huge_values(folder):
    lines = (folder / "Q1.txt").read_text().splitlines()
    lines[0], lines[1] = "1e308", "-1e308"
    (folder / "Q1.txt").write_text("\n".join(lines))
    return "holds Q values too large to weigh (largest magnitude 1e+308)"


@pytest.mark.parametrize("spoil", [_spoil_huge, _spoil_long_line, _spoil_huge_values])
def test_tables_beyond_the_originals_bounds_are_one_line_and_quick(folder, tmp_path, spoil):
    message = spoil(folder)
    out = tmp_path / "m.npz"
    result = runner.invoke(app, ["import-original", str(folder), "--out", str(out)])
    assert result.exit_code == 2, result.output
    (line,) = result.stderr.strip().splitlines()
    assert line.startswith("error: ") and message in line and len(line) < 300
    assert not out.exists()


def test_a_modules_set_whose_weights_overflow_is_refused():
    import numpy as np

    from modarb.modules import train_modules

    ms = train_modules(size=3, episodes=1)
    big = {n: np.full_like(t, 1e300) for n, t in ms.tables.items()}
    big["prize"][0] = [1e308, -1e308, 0.0, 0.0]
    with pytest.raises(ValueError, match="Q table of 'prize' holds values too large to weigh"):
        ms.evolve(tables=big)


def test_out_may_not_be_one_of_the_input_tables(folder):
    before = (folder / "Q1.txt").read_bytes()
    result = runner.invoke(app, ["import-original", str(folder), "--out", str(folder / "Q1.txt")])
    assert result.exit_code == 2
    assert "is the input table Q1.txt" in result.stderr
    assert (folder / "Q1.txt").read_bytes() == before


def test_the_unedited_predator_table(tmp_path):
    out = tmp_path / "unedited.npz"
    result = runner.invoke(app, ["import-original", "--predator-table", "copy", "--out", str(out)])
    assert result.exit_code == 0, result.output
    loaded = load_modules(out)
    assert loaded.checksum == import_original(predator_table="copy").checksum
    assert loaded.checksum != import_original().checksum
    assert "(predator: Q3 (copy).txt)" in result.stderr
    # The default names the table the experiment ran with.
    out2 = tmp_path / "q3.npz"
    result = runner.invoke(app, ["import-original", "--predator-table", "Q3", "--out", str(out2)])
    assert result.exit_code == 0, result.output
    assert load_modules(out2).checksum == import_original().checksum


def test_an_unknown_predator_table_exits_2_and_writes_nothing(tmp_path):
    out = tmp_path / "m.npz"
    result = runner.invoke(app, ["import-original", "--predator-table", "edited", "--out", str(out)])
    assert result.exit_code == 2
    (line,) = result.stderr.strip().splitlines()
    assert line == (
        "error: --predator-table: 'edited' is not one of 'Q3' (Q3.txt), 'copy' (Q3 (copy).txt)"
    )
    assert not out.exists()
