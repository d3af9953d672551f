"""The generic step runner of the studies (modarb.studies.steps): pool steps in a spawned
worker with their progress relayed, here-steps in order, a step failed in the worker run
again here, the worker ending with its caller."""

from __future__ import annotations

import multiprocessing
import os
import signal
import subprocess
import sys

import pytest

from modarb.studies.steps import Ref, Step, StepRunner, check_plan, describe, import_modules


def _pid(tag: str, *, say) -> int:
    say(f"{tag} in {os.getpid()}")
    return os.getpid()


def _plus(a: int, b: int, *, say) -> int:
    return a + b


def _only_here(value: int, *, say) -> int:
    if multiprocessing.parent_process() is not None:
        raise RuntimeError("refused in the worker")
    return value


def _dies_in_the_worker(value: int, *, say) -> int:
    if multiprocessing.parent_process() is not None:
        os.kill(os.getpid(), signal.SIGKILL)
    return value


def _sleeps(seconds: float, *, say) -> None:
    import time

    time.sleep(seconds)


def _never(*, say) -> None:
    raise ValueError("the real error")


def test_pool_steps_run_in_the_worker_and_their_progress_reaches_the_caller():
    said: list[str] = []
    runner = StepRunner(said.append, worker=True)
    steps = [
        Step("a", _pid, ("a",), pool=True),
        Step("b", _plus, (Ref("a"), 1)),
        Step("c", _pid, ("c",), pool=True, after=("b",)),
    ]
    try:
        results = runner.run(steps)
    finally:
        runner.close()
    assert results["a"] != os.getpid() and results["c"] == results["a"]  # one worker
    assert results["b"] == results["a"] + 1
    assert f"a in {results['a']}" in said and f"c in {results['c']}" in said


def test_without_a_worker_pool_steps_run_here_with_the_same_results():
    said: list[str] = []
    runner = StepRunner(said.append, worker=False)
    steps = [Step("a", _plus, (1, 2), pool=True), Step("b", _plus, (Ref("a"), 10))]
    assert runner.run(steps) == {"b": 13, "a": 3}
    assert not runner.has_worker
    assert runner.run([Step("p", _pid, ("p",), pool=True)])["p"] == os.getpid()
    runner.close()  # harmless without a worker


def test_a_step_failed_in_the_worker_is_run_again_here():
    runner = StepRunner(lambda _m: None, worker=True)
    try:
        results = runner.run([Step("x", _only_here, (7,), pool=True)])
        assert results["x"] == 7 and not runner.in_worker("x")
        with pytest.raises(ValueError, match="the real error"):  # raised here, in the caller
            runner.run([Step("y", _never, pool=True)])
    finally:
        runner.close()


def test_a_step_whose_worker_died_is_run_here():
    runner = StepRunner(lambda _m: None, worker=True)
    try:
        steps = [Step("x", _dies_in_the_worker, (5,), pool=True),
                 Step("y", _plus, (Ref("x"), 1), pool=True)]  # fmt: skip
        assert runner.run(steps) == {"x": 5, "y": 6}  # both here: the pool is broken
        assert not runner.in_worker("x")
    finally:
        runner.close()


def test_an_error_here_stops_the_step_running_in_the_worker():
    import time

    runner = StepRunner(lambda _m: None, worker=True)
    steps = [Step("long", _sleeps, (120,), pool=True), Step("here", _never)]
    with pytest.raises(ValueError, match="the real error"):
        runner.run(steps)
    processes = list(runner._pool._processes.values())
    t0 = time.monotonic()
    runner.close()  # the sleeping worker is ended, not waited for
    assert time.monotonic() - t0 < 30 and not any(p.is_alive() for p in processes)


def test_close_ends_the_worker():
    runner = StepRunner(lambda _m: None, worker=True)
    runner.run([Step("a", _pid, ("a",), pool=True)])
    processes = list(runner._pool._processes.values())
    assert processes and all(p.is_alive() for p in processes)
    runner.close()
    assert not any(p.is_alive() for p in processes)


def test_a_plan_is_refused_when_a_step_comes_after_one_not_listed_before_it():
    with pytest.raises(ValueError, match="'b' comes after 'a', not listed before it"):
        check_plan([Step("b", _plus, (Ref("a"), 1)), Step("a", _plus, (1, 1))])
    with pytest.raises(ValueError, match="'a' is listed twice"):
        check_plan([Step("a", _plus, (1, 1)), Step("a", _plus, (1, 1))])
    rows = describe([Step("a", _plus, (1, 1), pool=True, outputs=("x.csv",), stamp="x.stamp"),
                     Step("b", _plus, (Ref("a"), 1), after=("a",))])  # fmt: skip
    assert rows == [
        ["a", "worker", "-", "-", "x.csv", "x.stamp"],
        ["b", "here", "a", "-", "-", "-"],
    ]


def test_a_worker_whose_caller_is_gone_runs_nothing():
    """The worker is told its caller's pid and ends with it (the kernel's parent-death
    signal on Linux, a check of its parent elsewhere): one started after its caller died, as
    after a SIGKILL of reproduce, exits at once."""
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    code = (
        "from modarb.studies.steps import _start_worker\n"
        f"_start_worker({gone.pid}, None)\n"
        "print('ran')\n"
    )
    child = subprocess.run([sys.executable, "-c", code], capture_output=True, timeout=60)
    assert child.returncode == 1 and b"ran" not in child.stdout


def test_import_modules_freezes_what_it_imported():
    import gc

    gc.unfreeze()
    before = gc.get_threshold()
    try:
        import_modules(["json"], False, say=print)
        assert gc.get_freeze_count() == 0  # the caller's process is left as it is
        import_modules(["json"], say=print)
        assert gc.get_freeze_count() > 0  # later full collections skip these objects
        assert gc.get_threshold() == (700, 10, 100)  # and come a tenth as often
    finally:
        gc.unfreeze()
        gc.set_threshold(*before)


@pytest.mark.slow
def test_the_engine_step_compiles_into_the_cache_this_process_loads(tmp_path, monkeypatch):
    from modarb.engine.rollout import _leaf_signatures
    from modarb.studies.reproduce import ENGINE_STEP, _compile_engine

    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))  # the spawned worker inherits it
    runner = StepRunner(print, worker=True)
    try:
        seconds = runner.run([Step(ENGINE_STEP, _compile_engine, ("voting", "original"),
                                   pool=True)])[ENGINE_STEP]  # fmt: skip
        assert seconds > 0 and runner.in_worker(ENGINE_STEP)
    finally:
        runner.close()
    assert list(tmp_path.rglob("*rollout*.nbi"))  # the engine's index, written by the worker
    # The leaves reproduce's main process compiles while the worker compiles the engine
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


@pytest.mark.slow
def test_an_analysis_in_the_worker_returns_the_claims_checked_here(tmp_path):
    from analysis.helpers import synthetic_trials, write_run  # tests/analysis (on sys.path)
    from modarb.studies.analyse_run import analyse_step, claims_of

    skill = {"combination": 0.1, "voting": 0.0, "selection": -0.1}
    trials = synthetic_trials(("combination", "voting", "selection"), maps=30, skill=skill)
    run = write_run(tmp_path / "run", trials)
    said: list[str] = []
    runner = StepRunner(said.append, worker=True)
    try:
        step = Step("analyse", analyse_step, (run, {}, "x", ()), pool=True)
        result = runner.run([step])["analyse"]
        assert runner.in_worker("analyse")
    finally:
        runner.close()
    assert (run / "report.md").is_file() and result["report"] == run / "report.md"
    assert "x: summary, figures and report" in said
    here = claims_of(run)
    assert here and all(here.values()) and result["claims"] == here
