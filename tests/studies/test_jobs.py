"""The worker process of a study (modarb.studies.jobs): the same files as in process,
progress relayed, and a failed job leaves the work to the caller."""

from __future__ import annotations

import os

import numpy as np

from modarb.modules import load_modules
from modarb.studies import jobs
from modarb.studies.reproduce import train_set


def test_train_job_writes_the_set_the_caller_would_train(tmp_path):
    path = tmp_path / "a" / "modules.npz"
    worker = jobs.start(print)
    assert worker is not None
    try:
        job = {"kind": "train", "path": str(path), "procedure": "original", "seed": 3}
        first, second = worker.submit(job), worker.submit(job)
        ok, result = worker.result(first)
        assert ok and result["path"] == str(path) and result["seconds"] > 0
        assert worker.result(second) == (True, None)  # the file exists by then: left alone
        worker.close()
        assert worker.proc.wait(timeout=60) == 0  # ends once its queue is done
    finally:
        worker.stop()
    here, _ = train_set("original", 3)
    found = load_modules(path)
    assert found.checksum == here.checksum
    for name in here.tables:
        np.testing.assert_array_equal(found.tables[name], here.tables[name])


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
