"""Parts of a study run in a second Python process, while the first one goes on.

``modarb reproduce`` is one core's work at a time in two long stretches: numba compiling the
engine (single-threaded) and matplotlib drawing a run's figures (single-threaded), while the
sweeps between them use every core. On a machine with two cores or more it therefore
compiles the engine (into numba's on-disk cache) in a worker process while it imports and
trains its module sets itself; a second worker, started once the engine is compiled or the
main process has trained and imported what it needs (whichever comes first, so that neither
core waits), imports matplotlib and scipy, then analyses each finished run while the next
sweeps play (:func:`start`).

A job is a JSON object, sent on a line of the child's standard input; the child runs its
jobs in order and writes one JSON object per line to its standard output: ``{"say":
message}`` for progress, ``{"done": k, "result": ...}`` when job ``k`` ends (an ``import``
job loads modules a later job needs, while the child would otherwise wait, then takes
them out of the garbage collector's sight: :func:`_keep_imported`). Everything a
job writes is written atomically and is the same bytes as when the main process does it
itself: the caller waits for a job (:meth:`Background.result`), then runs the same step in
process, which finds the child's files complete and reuses them, or, if the child failed or
was stopped, does the work (and raises its error) itself. The child ends with the process
that started it, even when that one is killed (SIGKILL): it writes nothing after its caller
is gone.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

Progress = Callable[[str], None]


class Background:
    """A child process running the jobs it is given, in order (see the module docstring):
    :meth:`submit` a job, :meth:`result` waits for it. Its progress lines go to ``say`` as
    they come."""

    def __init__(self, say: Progress) -> None:
        self._say = say
        self._results: dict[int, Any] = {}
        self._ended = False
        self._submitted = 0
        self._cond = threading.Condition()
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "modarb.studies.jobs", str(os.getpid())],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
        )
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for raw in self.proc.stdout:
            try:
                msg = json.loads(raw)
            except ValueError:
                continue  # not one of ours: ignore
            if "say" in msg:
                try:
                    self._say(str(msg["say"]))
                except Exception:  # a failing progress callback must not stop the reader:
                    pass  # the child would then block on a full pipe
            elif "done" in msg:
                with self._cond:
                    self._results[int(msg["done"])] = msg.get("result")
                    self._cond.notify_all()
        with self._cond:
            self._ended = True
            self._cond.notify_all()

    def submit(self, job: dict[str, Any]) -> int:
        """Queue ``job``; returns its number for :meth:`result`."""
        assert self.proc.stdin is not None
        try:
            self.proc.stdin.write((json.dumps(job) + "\n").encode())
            self.proc.stdin.flush()
        except (OSError, ValueError):  # the child has ended, or close() was called
            pass  # result() says the job was not done
        self._submitted += 1
        return self._submitted - 1

    def ready(self, k: int) -> bool:
        """Whether job ``k`` has ended (done, or the child ended without it): then
        :meth:`result` returns at once."""
        with self._cond:
            return k in self._results or self._ended

    def result(self, k: int) -> tuple[bool, Any]:
        """Wait for job ``k``; ``(True, its result)``, or ``(False, None)`` when the child
        ended (failed or was stopped) before completing it."""
        with self._cond:
            while k not in self._results and not self._ended:
                self._cond.wait()
            return (True, self._results[k]) if k in self._results else (False, None)

    def close(self) -> None:
        """No more jobs: the child ends after those it has."""
        if self.proc.stdin is not None and not self.proc.stdin.closed:
            try:
                self.proc.stdin.close()
            except OSError:
                pass

    def stop(self) -> None:
        """End the child if it still runs (after an error or an interrupt in the caller)."""
        self.close()
        if self.proc.poll() is None:
            self.proc.terminate()
        self.proc.wait()
        self._reader.join(timeout=5)


def start(say: Progress) -> Background | None:
    """A child process for jobs; ``None`` (the caller does the work itself) when the
    machine has one core, where a second process only competes."""
    if (os.cpu_count() or 1) < 2:
        return None
    return Background(say)


def _analyse(job: dict[str, Any], say: Progress) -> dict[str, Any]:
    """The run's summary, figures and report; returns the claims checked on it (which the
    report has just derived from the same trials: the caller need not test them again)."""
    from modarb.studies.reproduce import _analyse as analyse
    from modarb.studies.reproduce import _claims

    run_dir = Path(job["run_dir"])
    analyse(run_dir, job["extra"], say, job["label"], (), [Path(p) for p in job["seed_runs"]])
    return {"run_dir": str(run_dir), "claims": _claims(run_dir)}


def _engine(job: dict[str, Any], say: Progress) -> float:
    from modarb.domain.config import WorldConfig
    from modarb.engine import warm_up
    from modarb.modules.original import import_original

    return warm_up(import_original(), job["arbitrator"], WorldConfig(rules=job["rules"]))


def _import(job: dict[str, Any], say: Progress) -> None:
    import importlib

    for name in job["modules"]:
        importlib.import_module(name)
    _keep_imported()


def _keep_imported() -> None:
    """Move every object alive now out of the garbage collector's sight (``gc.freeze``: the
    libraries imported, numba's compiled functions), and make full collections a tenth as
    frequent (``gc.set_threshold(700, 10, 100)``; young ones stay as they are, and they are
    where a drawn figure's cycles end). A full collection traverses every object of the
    process, and the analyses' worker made eight of them over matplotlib's, scipy's and
    arrow's objects: 1.7-1.9 s of its 18-22 CPU-s before, 0.25 s after, for about 100 MB
    more at its peak (580 MB). Only a worker does this, once it has imported what its jobs
    need (the caller's process is left as it is): nothing frozen is ever collected, which
    costs nothing for objects that live until the process ends."""
    import gc

    gc.freeze()
    gc.set_threshold(700, 10, 100)


RUNNERS: dict[str, Callable[[dict[str, Any], Progress], Any]] = {
    "engine": _engine,
    "analyse": _analyse,
    "import": _import,
}
"""What each job ``kind`` runs."""


def _main() -> None:
    if len(sys.argv) > 1:  # the caller's pid: this process ends with it (even by SIGKILL)
        from modarb.experiments.backends import exit_with_parent

        exit_with_parent(int(sys.argv[1]))
    out = sys.stdout

    def emit(obj: dict[str, Any]) -> None:
        out.write(json.dumps(obj) + "\n")
        out.flush()

    def say(message: str) -> None:
        emit({"say": message})

    sys.stdout = sys.stderr  # a library's prints stay out of the protocol
    for k, line in enumerate(sys.stdin):
        job = json.loads(line)
        emit({"done": k, "result": RUNNERS[job["kind"]](job, say)})


if __name__ == "__main__":
    _main()
