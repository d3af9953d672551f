"""The worker process of a study (modarb.studies.jobs): the same files as in process,
progress relayed, and a failed job leaves the work to the caller."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from modarb.engine.rollout import _leaf_signatures
from modarb.studies import jobs


@pytest.mark.slow
def test_engine_job_compiles_the_engine_into_the_cache_for_this_process(tmp_path, monkeypatch):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    said: list[str] = []
    worker = jobs.start(said.append)
    assert worker is not None
    try:
        first = worker.submit({"kind": "engine", "arbitrator": "voting", "rules": "original"})
        second = worker.submit({"kind": "import", "modules": ["modarb.analysis.report"]})
        ok, seconds = worker.result(first)
        assert ok and seconds > 0
        assert worker.result(second) == (True, None)
        worker.close()
        assert worker.proc.wait(timeout=60) == 0  # ends once its queue is done
    finally:
        worker.stop()
    assert list(tmp_path.rglob("*rollout*.nbi"))  # the engine's index, written by the child

    # The leaves reproduce's main process compiles while a worker compiles the engine
    # (compile_leaves) are those the engine's compile wrote: all of them load from it.
    code = (
        "from modarb.engine.rollout import compile_leaves, _leaf_signatures\n"
        "compile_leaves()\n"
        "for f, _ in _leaf_signatures():\n"
        "    print(f.py_func.__name__, sum(f.stats.cache_hits.values()),"
        " sum(f.stats.cache_misses.values()))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True,
        env=dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path)),
    ).stdout  # fmt: skip
    rows = [line.split() for line in out.splitlines()]
    leaves = [f.py_func.__name__ for f, _ in _leaf_signatures()]
    assert [r[0] for r in rows] == leaves and all(r[1:] == ["1", "0"] for r in rows), out


def test_no_worker_on_one_core(monkeypatch):
    monkeypatch.setattr(os, "cpu_count", lambda: 1)
    assert jobs.start(print) is None


def test_a_failing_job_ends_the_worker_and_later_jobs_are_not_done(tmp_path):
    said: list[str] = []
    worker = jobs.start(said.append)
    assert worker is not None
    try:
        missing = {"kind": "analyse", "run_dir": str(tmp_path / "missing"), "extra": {},
                   "label": "x", "seed_runs": []}  # fmt: skip
        bad = worker.submit(missing)
        later = worker.submit({"kind": "import", "modules": ["json"]})
        assert worker.result(bad) == (False, None)
        assert worker.result(later) == (False, None)
        assert worker.proc.wait(timeout=60) != 0
    finally:
        worker.stop()  # harmless once it ended
    assert worker.submit({"kind": "import", "modules": ["json"]}) == 2  # no error either


@pytest.mark.slow
def test_an_analyse_job_returns_the_claims_checked_in_process(tmp_path):
    from analysis.helpers import synthetic_trials, write_run  # tests/analysis (on sys.path)
    from modarb.studies.reproduce import _claims

    skill = {"combination": 0.1, "voting": 0.0, "selection": -0.1}
    trials = synthetic_trials(("combination", "voting", "selection"), maps=30, skill=skill)
    run = write_run(tmp_path / "run", trials)
    worker = jobs.start(print)
    assert worker is not None
    try:
        job = {"kind": "analyse", "run_dir": str(run), "extra": {}, "label": "x", "seed_runs": []}
        k = worker.submit(job)
        ok, result = worker.result(k)
        assert ok and worker.ready(k)
    finally:
        worker.stop()
    assert (run / "report.md").is_file()
    here = _claims(run)
    assert here and all(here.values())
    assert {name: [tuple(c) for c in v] for name, v in result["claims"].items()} == here


def test_an_import_job_freezes_what_it_imported():
    import gc

    gc.unfreeze()
    before = gc.get_threshold()
    try:
        jobs.RUNNERS["import"]({"kind": "import", "modules": ["json"]}, lambda _m: None)
        assert gc.get_freeze_count() > 0  # later full collections skip these objects
        assert gc.get_threshold() == (700, 10, 100)  # and come a tenth as often
    finally:
        gc.unfreeze()
        gc.set_threshold(*before)


def test_a_worker_whose_caller_is_gone_runs_no_job():
    """The worker is told its caller's pid and ends with it (the kernel's parent-death
    signal on Linux, a check of its parent elsewhere): one started after its caller died, as
    after a SIGKILL of reproduce, exits at once without running the job it is sent."""
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    child = subprocess.run(
        [sys.executable, "-m", "modarb.studies.jobs", str(gone.pid)],
        input=b'{"kind": "import", "modules": ["json"]}\n',
        capture_output=True,
        timeout=120,
    )
    assert child.returncode != 0
    assert b'"done"' not in child.stdout
