"""A study as a list of steps, run by one generic runner.

A :class:`Step` names a function, its arguments, the steps it comes after, the files it
reads and writes, and the file that records what its outputs were made from (its stamp:
the step finds its outputs up to date there and keeps them). A step runs either *here*, in
the caller's process (in list order: the sweeps, which use every core), or in the *pool*,
one worker process of the standard library's :class:`~concurrent.futures.ProcessPoolExecutor`
started with ``spawn`` (numba compiling the engine, matplotlib drawing a run's figures:
each one core's work, done while the caller sweeps). Pool steps run in list order, each
submitted once the here-steps it comes after are done; an argument :class:`Ref` is replaced
by the result of the step it names.

Progress: every step function is called with a keyword ``say``; in the pool it writes the
message to a pipe that a thread of the caller reads and hands to the caller's ``say``, so
lines from both processes reach one terminal, each before the result of the step that said
it.

A pool step that fails (its exception, or a worker that died) is run again here when its
result is wanted: every step writes atomically and reuses complete outputs, so the second
run finds what the first finished and raises the real error, if there is one, in the
caller. The worker ends with its caller, even when that one is killed (SIGKILL).
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any

Progress = Callable[[str], None]


@dataclass(frozen=True)
class Ref:
    """An argument of a step: the result of the step named ``step``."""

    step: str


@dataclass(frozen=True)
class Step:
    """One step of a study (see the module docstring)."""

    name: str
    fn: Callable[..., Any]
    """Called as ``fn(*args, say=say)``; a module-level function when ``pool`` is true."""
    args: tuple[Any, ...] = ()
    after: tuple[str, ...] = ()
    """Steps that must end first (besides those its :class:`Ref` arguments name)."""
    pool: bool = False
    """Run in the worker process (when there is one) instead of the caller's."""
    inputs: tuple[str, ...] = ()
    """What it reads (paths, for :func:`describe`)."""
    outputs: tuple[str, ...] = ()
    """What it writes."""
    stamp: str = ""
    """The file that records what its outputs were made from ("" when the outputs carry it
    themselves, as a modules file's checksum)."""

    def needs(self) -> tuple[str, ...]:
        """Every step this one comes after: ``after`` and the steps its arguments name."""
        refs = tuple(a.step for a in self.args if isinstance(a, Ref))
        return tuple(dict.fromkeys(self.after + refs))


def check_plan(steps: Sequence[Step]) -> None:
    """``ValueError`` unless step names are distinct and each step comes after steps listed
    before it (so list order is an order the runner can keep)."""
    seen: set[str] = set()
    for s in steps:
        if s.name in seen:
            raise ValueError(f"steps: {s.name!r} is listed twice")
        missing = [n for n in s.needs() if n not in seen]
        if missing:
            raise ValueError(f"steps: {s.name!r} comes after {missing[0]!r}, not listed before it")
        seen.add(s.name)


def describe(steps: Sequence[Step]) -> list[list[str]]:
    """One row per step: name, where it runs, what it comes after, reads, writes, stamp."""
    return [
        [
            s.name,
            "worker" if s.pool else "here",
            _listed(s.needs()),
            ", ".join(s.inputs) or "-",
            ", ".join(s.outputs) or "-",
            s.stamp or "-",
        ]
        for s in steps
    ]


def _listed(names: Sequence[str], most: int = 4) -> str:
    if len(names) > most:
        return f"{', '.join(names[: most - 1])} and {len(names) - most + 1} more steps"
    return ", ".join(names) or "-"


WAIT_POLL_SECONDS = 2.0
"""How often a wait for a worker's step checks that the worker is still alive."""

_PROGRESS: Any = None
"""In a worker: the write end of the pipe its progress goes to (set by
:func:`_start_worker`)."""


def _start_worker(parent: int, progress: Any) -> None:
    from modarb.experiments.backends import exit_with_parent

    exit_with_parent(parent)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the caller's to handle
    sys.stdout = sys.stderr  # a library's prints stay off the caller's standard output
    global _PROGRESS
    _PROGRESS = progress


def _say_in_worker(message: str) -> None:
    # Written at once, by this thread (no queue's feeder thread, no lock shared with the
    # caller): a line said before a step returns is in the pipe before its result, and a
    # worker stopped in the middle of a line leaves nothing the caller waits on.
    _PROGRESS.send(str(message))


def _call_in_worker(fn: Callable[..., Any], args: tuple[Any, ...]) -> Any:
    return fn(*args, say=_say_in_worker)


class StepRunner:
    """Runs a list of steps (:meth:`run`). ``worker``: whether to start the worker process
    for pool steps (without one, they run here, in list order, when first wanted)."""

    def __init__(self, say: Progress, worker: bool) -> None:
        self._say = say
        self._pool: ProcessPoolExecutor | None = None
        self._reader: Any = None
        self._writer: Any = None
        self._stop = threading.Event()
        self._listener: threading.Thread | None = None
        if worker:
            ctx = multiprocessing.get_context("spawn")
            self._reader, self._writer = ctx.Pipe(duplex=False)
            self._pool = ProcessPoolExecutor(
                max_workers=1,
                mp_context=ctx,
                initializer=_start_worker,
                initargs=(os.getpid(), self._writer),
            )
            self._listener = threading.Thread(target=self._relay, daemon=True)
            self._listener.start()
        self.results: dict[str, Any] = {}
        self._futures: dict[str, Future] = {}
        self._steps: dict[str, Step] = {}

    @property
    def has_worker(self) -> bool:
        return self._pool is not None

    def _relay(self) -> None:
        """Hand the worker's lines to ``say`` until :meth:`close`, then those left."""
        try:
            while True:
                if not self._reader.poll(0.1):
                    if self._stop.is_set():
                        return  # stopped, and every line written is read
                    continue
                message = self._reader.recv()
                try:
                    self._say(message)
                except Exception:  # a failing progress callback must not stop the relay
                    pass
        except (EOFError, OSError):
            return  # the pipe is closed (a worker ended in the middle of a line)

    def _args(self, step: Step) -> tuple[Any, ...]:
        return tuple(self.result(a.step) if isinstance(a, Ref) else a for a in step.args)

    def _submit(self, step: Step) -> None:
        assert self._pool is not None
        try:
            self._futures[step.name] = self._pool.submit(_call_in_worker, step.fn, self._args(step))
        except RuntimeError:  # the pool is broken (a worker died): run it here when wanted
            pass

    def ready(self, name: str) -> bool:
        """Whether step ``name`` has ended (its result is at hand without waiting)."""
        if name in self.results:
            return True
        future = self._futures.get(name)
        return future is not None and future.done()

    def in_worker(self, name: str) -> bool:
        """Whether step ``name`` ran (or runs) in the worker and did not fail there."""
        future = self._futures.get(name)
        if future is None:
            return False
        return not future.done() or future.exception() is None

    def result(self, name: str) -> Any:
        """Step ``name``'s result: waited for in the worker; run here if it failed there
        or had not started."""
        if name in self.results:
            return self.results[name]
        future = self._futures.get(name)
        if future is not None:
            try:
                self.results[name] = self._wait(future)
                return self.results[name]
            except Exception as exc:  # run again here: it finds what the worker finished
                why = str(exc).splitlines()[0] if str(exc) else ""
                self._say(f"{name}: {type(exc).__name__} in the worker process ({why}); "
                          "running it here")  # fmt: skip
        step = self._steps[name]
        self.results[name] = step.fn(*self._args(step), say=self._say)
        return self.results[name]

    def _wait(self, future: Future) -> Any:
        """``future``'s result; ``RuntimeError`` when the worker is gone without it (the
        pool notices a dead worker itself; this check makes sure no wait outlives it)."""
        from concurrent.futures import TimeoutError as Pending

        while True:
            try:
                return future.result(timeout=WAIT_POLL_SECONDS)
            except Pending:
                pool = self._pool
                alive = pool is not None and any(
                    p.is_alive() for p in getattr(pool, "_processes", {}).values()
                )
                if not alive and not future.done():
                    raise RuntimeError("the worker process is gone") from None

    def run(self, steps: Sequence[Step]) -> dict[str, Any]:
        """Run ``steps`` (:func:`check_plan` first): here-steps in order in this process,
        pool steps in the worker as soon as the here-steps they come after have ended;
        waits for every step and returns the results by name."""
        check_plan(steps)
        self._steps.update({s.name: s for s in steps})
        waiting = [s for s in steps if s.pool] if self._pool is not None else []

        def submit_ready() -> None:
            while waiting and all(
                n in self.results or n in self._futures for n in waiting[0].needs()
            ):
                self._submit(waiting.pop(0))

        submit_ready()
        for step in steps:
            if step.pool:
                continue
            for n in step.needs():
                self.result(n)
            self.results[step.name] = step.fn(*self._args(step), say=self._say)
            submit_ready()
        for step in steps:
            self.result(step.name)
        return self.results

    def close(self) -> None:
        """Stop the worker (after the steps, an error or an interrupt): queued steps are
        cancelled, a running one is ended (its outputs are written atomically)."""
        if self._pool is None:
            return
        pool, self._pool = self._pool, None
        if all(f.done() for f in self._futures.values()):
            pool.shutdown(wait=True)  # the worker is idle: it ends on its own
        else:
            from modarb.experiments.backends import stop_pool

            stop_pool(pool)
        self._writer.close()  # the worker is gone: a line it left half written ends here
        self._stop.set()
        if self._listener is not None:
            self._listener.join(timeout=5)
        self._reader.close()


def import_modules(names: Sequence[str], freeze: bool = True, *, say: Progress) -> None:
    """A step that imports ``names`` (so later steps in the same process find them loaded),
    then, when ``freeze``, moves every object alive now out of the garbage collector's sight
    (``gc.freeze``: the libraries imported, numba's compiled functions) and makes full
    collections a tenth as frequent (``gc.set_threshold(700, 10, 100)``). A full collection
    traverses every object of the process: the analyses' worker made eight of them over
    matplotlib's, scipy's and arrow's objects, 1.7-1.9 s of its 18-22 CPU-s, 0.25 s after,
    for about 100 MB more at its peak. Meant for the worker (the caller's process is left as it is):
    nothing frozen is ever collected, which costs nothing for objects that live until the
    process ends."""
    import gc
    import importlib

    for name in names:
        importlib.import_module(name)
    if freeze:
        gc.freeze()
        gc.set_threshold(700, 10, 100)


__all__ = ["Ref", "Step", "StepRunner", "check_plan", "describe", "import_modules"]
