"""The command line under faults: a full disk, a read-only run folder, sizes too large.
Each gives one line on stderr and a documented exit code, and leaves no half-written file."""

import errno
import os
import sys
import tempfile

import pytest
from typer.testing import CliRunner

import modarb._atomic as atomic
import modarb.experiments.runner as experiments_runner
from modarb import cli
from modarb.cli import app

runner = CliRunner()
TINY = [
    *("--maps", "2", "--p-obstacle", "0,0.2", "--p-chase", "1", "--max-steps", "40"),
    *("--chunk-trials", "2", "--seed", "1", "--arbitrators", "combination"),
]


class _DiskFillsUp:
    """``os`` for modarb._atomic whose ``fsync`` fails with ENOSPC from the n-th call on."""

    def __init__(self, after):
        self.calls, self.after = 0, after

    def __getattr__(self, name):
        return getattr(os, name)

    def fsync(self, fd):
        self.calls += 1
        if self.calls > self.after:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        os.fsync(fd)


def _main(monkeypatch, capsys, *args):
    """Run ``modarb ARGS`` through the console entry point; returns (exit code, stderr)."""
    monkeypatch.setattr(sys, "argv", ["modarb", *map(str, args)])
    with pytest.raises(SystemExit) as done:
        cli.main()
    return done.value.code, capsys.readouterr().err


@pytest.fixture(scope="module")
def small_modules(tmp_path_factory):
    from modarb.modules import train_modules

    return train_modules(size=5, episodes=2).save(tmp_path_factory.mktemp("m") / "m.npz")


def test_a_full_disk_during_a_sweep_is_one_line_exit_74_and_the_rerun_resumes(
    small_modules, tmp_path, monkeypatch, capsys
):
    from modarb.experiments import load_manifest, load_trials

    out = tmp_path / "run"
    reference = tmp_path / "reference"
    code, _ = _main(
        monkeypatch, capsys, "sweep", "--modules", small_modules, "--out", reference, *TINY
    )
    assert code in (0, None)
    # manifest, config.toml, chunk 1, manifest, then the disk is full (the manifest is
    # rewritten after every chunk here, as it is when a chunk takes 2 s or more).
    monkeypatch.setattr(experiments_runner, "MANIFEST_EVERY", 0.0)
    monkeypatch.setattr(atomic, "os", _DiskFillsUp(after=4))
    code, err = _main(monkeypatch, capsys, "sweep", "--modules", small_modules, "--out", out, *TINY)
    assert code == cli.EXIT_IO_ERROR == 74
    lines = err.strip().splitlines()
    assert lines[-1].startswith("error: cannot read or write ") and "No space left" in lines[-1]
    assert "Traceback" not in err
    assert not list(out.rglob("*.tmp"))
    assert load_manifest(out)["status"] == "incomplete"
    assert len(list((out / "chunks").glob("*.parquet"))) == 1

    monkeypatch.setattr(atomic, "os", os)  # space again: the same command finishes the run
    code, _ = _main(monkeypatch, capsys, "sweep", "--modules", small_modules, "--out", out, *TINY)
    assert code in (0, None)
    assert load_trials(out).equals(load_trials(reference))


@pytest.fixture(scope="module")
def finished_run(small_modules, tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "run"
    result = runner.invoke(
        app, ["sweep", "--modules", str(small_modules), "--out", str(out), *TINY]
    )
    assert result.exit_code == 0, result.output
    return out


def _files(folder):
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def test_plot_on_a_read_only_run_folder_is_one_line_and_writes_nothing(finished_run, monkeypatch):
    # As on a read-only file system: nothing can be created in the run folder (root
    # ignores permission bits, so the refusal is simulated where files are created).
    before = _files(finished_run)
    real_mkstemp, real_named = tempfile.mkstemp, tempfile.NamedTemporaryFile

    def refuse(where):
        if where is not None and str(where).startswith(str(finished_run)):
            raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(where))

    def mkstemp(*a, dir=None, **k):
        refuse(dir)
        return real_mkstemp(*a, dir=dir, **k)

    def named(*a, dir=None, **k):
        refuse(dir)
        return real_named(*a, dir=dir, **k)

    monkeypatch.setattr(tempfile, "mkstemp", mkstemp)
    monkeypatch.setattr(tempfile, "NamedTemporaryFile", named)
    result = runner.invoke(app, ["plot", str(finished_run)])
    assert result.exit_code == 2, result.output
    assert result.stderr.strip().splitlines() == [
        f"error: cannot write to {finished_run}: Read-only file system"
    ]
    assert _files(finished_run) == before


def test_a_full_disk_during_plot_is_one_line_exit_74(finished_run, monkeypatch, capsys):
    monkeypatch.setattr(atomic, "os", _DiskFillsUp(after=0))
    code, err = _main(monkeypatch, capsys, "plot", finished_run)
    assert code == 74
    assert len(err.strip().splitlines()) == 1 and "No space left on device" in err
    assert not list(finished_run.rglob("*.tmp"))


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["bench", "--maps", "1000000000000"], "--maps must be at most 82,644"),
        (["refine-study", "--maps", "1000000000000"], "--maps must be an integer >= 1 and <="),
        (
            ["optimal-gap", "--maps", "100000", "--rollouts", "1000"],
            "--maps: maps x rollouts = 100,000,000 trials",
        ),
        (["show", "--size", "10000"], "size must be an integer >= 3 and <= 100"),
        (["play", "--max-steps", str(2**70)], "max_steps must be an integer >= 1 and <= 1,000,000"),
    ],
)
def test_sizes_beyond_the_bounds_are_one_line_before_anything_runs(
    small_modules, tmp_path, monkeypatch, args, message
):
    monkeypatch.chdir(tmp_path)
    if args[0] in ("bench", "refine-study", "optimal-gap"):
        args = [*args, "--modules", str(small_modules)]
    result = runner.invoke(app, args)
    assert result.exit_code == 2, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], result.stderr
    assert list(tmp_path.iterdir()) == []
