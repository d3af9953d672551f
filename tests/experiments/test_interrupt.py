"""Interrupted sweeps, for real: a child process killed with SIGKILL or stopped with Ctrl-C
(SIGINT), then the same sweep again, against an uninterrupted run.

The child slows itself down with a progress callback that sleeps after every stored chunk,
so the signal surely lands mid-sweep; the work it does is the real runner's.
"""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from modarb.experiments import SweepConfig, load_manifest, load_trials, run_sweep
from modarb.modules import load_modules

CONFIG = dict(
    maps=6,
    p_obstacle="0:0.5:0.1",
    p_chase="0.5,0.75,1",
    world={"max_steps": 300},
    chunk_trials=12,
    seed=11,
)  # 3 arbitrators x 9 blocks: 27 chunks

# Each child restores Python's Ctrl-C handler first: a process started from a background job
# of a non-interactive shell inherits SIGINT ignored, and Python then installs none.
CHILD_API = """
import signal, sys, time
signal.signal(signal.SIGINT, signal.default_int_handler)
from modarb.experiments import SweepConfig, run_sweep
from modarb.modules import load_modules
config = SweepConfig(**{config})
run_sweep(config, load_modules(sys.argv[1]), sys.argv[2], modules_path=sys.argv[1],
          progress=lambda p: time.sleep(0.25))
"""

# The CLI in a child, with run_sweep wrapped so that its progress callback also sleeps.
CHILD_CLI = """
import signal, sys, time
signal.signal(signal.SIGINT, signal.default_int_handler)
import modarb.experiments as ex
real = ex.run_sweep
def slow(*a, progress=None, **k):
    def wrapped(p):
        progress(p)
        time.sleep(0.25)
    return real(*a, progress=wrapped, **k)
ex.run_sweep = slow
from modarb.cli import main
sys.argv = ["modarb", *sys.argv[1:]]
main()
"""


def _wait_for_chunks(proc, out, n, timeout=120.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.communicate()
        chunks = out / "chunks"
        if chunks.is_dir() and len(list(chunks.glob("*.parquet"))) >= n:
            return
        time.sleep(0.02)
    proc.kill()
    pytest.fail("the child stored no chunk in time")


@pytest.fixture
def reference(modules_file, tmp_path):
    out = run_sweep(SweepConfig(**CONFIG), load_modules(modules_file), tmp_path / "reference")
    return load_trials(out)


@pytest.mark.slow
def test_sigkill_then_rerun_resumes_to_the_same_table(modules_file, tmp_path, reference):
    out = tmp_path / "killed"
    proc = subprocess.Popen(
        [sys.executable, "-c", CHILD_API.format(config=CONFIG), str(modules_file), str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    _wait_for_chunks(proc, out, 2)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    stored = len(list((out / "chunks").glob("*.parquet")))
    assert 2 <= stored < 27
    assert load_manifest(out)["status"] == "incomplete"
    with pytest.raises(ValueError, match="incomplete"):
        load_trials(out)

    # The same sweep again: only the missing chunks run.
    run_sweep(SweepConfig(**CONFIG), load_modules(modules_file), out)
    assert load_trials(out).equals(reference)
    attempts = load_manifest(out)["attempts"]
    assert [a["status"] for a in attempts] == ["interrupted", "complete"]
    assert attempts[1]["chunks_found"] == stored
    assert attempts[1]["chunks_found"] + attempts[1]["chunks_run"] == 27
    assert not list(out.rglob(".*.tmp"))


@pytest.mark.slow
def test_ctrl_c_on_the_cli_stops_cleanly_and_the_same_command_resumes(
    modules_file, tmp_path, reference
):
    out = tmp_path / "interrupted"
    args = [
        "sweep",
        "--modules",
        str(modules_file),
        "--out",
        str(out),
        "--workers",
        "2",
        "--maps",
        "6",
        "--p-obstacle",
        "0:0.5:0.1",
        "--p-chase",
        "0.5,0.75,1",
        "--max-steps",
        "300",
        "--chunk-trials",
        "12",
        "--seed",
        "11",
    ]
    proc = subprocess.Popen(
        [sys.executable, "-c", CHILD_CLI, *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    _wait_for_chunks(proc, out, 1)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    last = err.strip().splitlines()[-1]
    assert last.startswith("interrupted: ") and "run the same command again to resume" in last
    m = json.loads((out / "manifest.json").read_text())
    assert m["status"] == "incomplete" and m["attempts"][-1]["status"] == "interrupted"

    done = subprocess.run(
        [sys.executable, "-m", "modarb", *args], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    assert load_trials(out).equals(reference)


# --- SIGTERM and a killed driver: no process of the sweep is left -----------------------


def _session_pids(sid):
    """Processes (not zombies) whose session is ``sid``, from /proc."""
    pids = []
    for stat in os.listdir("/proc"):
        if not stat.isdigit():
            continue
        try:
            with open(f"/proc/{stat}/stat") as fh:
                fields = fh.read().rsplit(")", 1)[1].split()
        except OSError:
            continue  # gone meanwhile
        if fields[0] != "Z" and int(fields[3]) == sid:
            pids.append(int(stat))
    return pids


def _wait_until_no_process_of(sid, timeout=60.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and _session_pids(sid):
        time.sleep(0.1)
    return _session_pids(sid)


def _cli_sweep_in_own_session(modules_file, out):
    args = [
        "sweep",
        "--modules",
        str(modules_file),
        "--out",
        str(out),
        "--workers",
        "2",
        *("--maps", "6", "--p-obstacle", "0:0.5:0.1", "--p-chase", "0.5,0.75,1"),
        *("--max-steps", "300", "--chunk-trials", "12", "--seed", "11"),
    ]
    return subprocess.Popen(
        [sys.executable, "-c", CHILD_CLI, *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )


def _wait_for_workers(sid, timeout=60.0):
    """Wait until the driver has started its worker processes (more than itself and the
    resource tracker in its session)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if len(_session_pids(sid)) >= 4:
            return
        time.sleep(0.05)
    pytest.fail("the sweep started no worker processes in time")


@pytest.mark.slow
@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="needs /proc to list processes")
def test_sigterm_stops_the_workers_says_what_is_stored_and_marks_the_attempt(
    modules_file, tmp_path
):
    out = tmp_path / "terminated"
    proc = _cli_sweep_in_own_session(modules_file, out)
    _wait_for_chunks(proc, out, 1)
    _wait_for_workers(proc.pid)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert "Traceback" not in err
    last = err.strip().splitlines()[-1]
    assert last.startswith("interrupted: ") and " chunks are stored in " in last
    m = json.loads((out / "manifest.json").read_text())
    assert m["status"] == "incomplete" and m["attempts"][-1]["status"] == "interrupted"
    assert _wait_until_no_process_of(proc.pid) == []


@pytest.mark.slow
@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="needs /proc to list processes")
def test_workers_exit_when_their_driver_is_killed(modules_file, tmp_path):
    out = tmp_path / "killed"
    proc = _cli_sweep_in_own_session(modules_file, out)
    _wait_for_chunks(proc, out, 1)
    _wait_for_workers(proc.pid)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    proc.stdout.close()
    proc.stderr.close()
    assert _wait_until_no_process_of(proc.pid) == []
