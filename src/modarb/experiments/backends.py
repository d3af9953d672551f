"""Where a sweep's chunks run: local processes, or tasks on a Ray cluster.

A chunk is a pure function of (modules, world, task) -> columns (:func:`execute_chunk`),
so every backend gives bit-for-bit the same numbers; only the order in which chunks finish
differs, and the runner stores each chunk under its own name.

Both backends receive the modules as data (:func:`modules_payload`: the bytes of the set's
modules file, learned W and history included), never as a path, so workers need no access
to the modules file; a worker reads the set from those bytes with every check of
:func:`~modarb.modules.load_modules` and compares its checksum and modarb version with the
driver's.

A backend is a context manager with one method, ``run(tasks) -> iterator of ChunkResult``,
yielding results as chunks finish. Leaving the context (also on Ctrl-C or SIGTERM) stops its
workers, and a local worker whose driver dies (even by SIGKILL) exits by itself.
"""

from __future__ import annotations

import contextlib
import ctypes
import multiprocessing
import os
import signal
import socket
import sys
import threading
import time
from collections.abc import Iterable, Iterator
from concurrent.futures import (
    FIRST_COMPLETED,
    Future,
    ProcessPoolExecutor,
    ThreadPoolExecutor,
    wait,
)
from dataclasses import dataclass
from typing import Any

import numpy as np

from modarb._version import __version__
from modarb.domain.config import WorldConfig
from modarb.modules.artifact import ModuleSet


@dataclass(frozen=True)
class ChunkTask:
    """One chunk: an arbitrator on a list of trials (all arrays have the chunk's length)."""

    name: str
    """File stem of the chunk, e.g. ``voting-003``."""
    arbitrator: str
    seeds: np.ndarray
    """``int64[n]`` trial seeds."""
    p_obstacle: np.ndarray
    """``float64[n]`` obstacle probability of each trial."""
    p_chase: np.ndarray
    """``float64[n]`` chase probability of each trial."""
    source_sha256: str | None = None
    """A user arbitrator's code digest in the driver
    (:attr:`~modarb.arbitration.Arbitrator.source_sha256`): a worker whose plugin reads
    otherwise refuses the chunk, so a run never mixes two versions of a plugin."""


@dataclass(frozen=True)
class ChunkResult:
    """What a worker sends back for one chunk."""

    name: str
    columns: dict[str, np.ndarray]
    """The engine's :meth:`~modarb.engine.TrialResults.columns`, in trial order."""
    seconds: float
    """Wall time of the engine call in the worker, in seconds."""
    host: str
    pid: int


def modules_payload(modules: ModuleSet) -> dict[str, Any]:
    """The module set as plain data for workers: its modules file's bytes (tables, learned
    W, history and metadata), its checksum and the driver's modarb version."""
    return {
        "modules": modules.to_bytes(),
        "checksum": modules.checksum,
        "modarb_version": __version__,
    }


def modules_from_payload(payload: dict[str, Any]) -> ModuleSet:
    """The set a :func:`modules_payload` carries, or ``RuntimeError`` if the worker's modarb
    differs from the driver's or the set read here has another checksum."""
    from modarb.modules.artifact import modules_from_bytes

    host = socket.gethostname()
    if payload["modarb_version"] != __version__:
        raise RuntimeError(
            f"worker on {host} has modarb {__version__}, the "
            f"driver {payload['modarb_version']}; install the same version "
            f"on every node"
        )
    ms = modules_from_bytes(payload["modules"], where=f"modules sent to the worker on {host}")
    if ms.checksum != payload["checksum"]:
        raise RuntimeError(
            f"modules read on {host} have checksum "
            f"{ms.checksum[:12]}, the driver's {payload['checksum'][:12]}"
        )
    return ms


def execute_chunk(modules: ModuleSet, world: WorldConfig, task: ChunkTask) -> ChunkResult:
    """Run one chunk with the engine (the only place a backend touches it); ``ValueError``
    if the arbitrator's code here is not the driver's (:attr:`ChunkTask.source_sha256`)."""
    from modarb.arbitration import get_arbitrator
    from modarb.engine import run_trials

    arb = get_arbitrator(task.arbitrator)
    if arb.source_sha256 != task.source_sha256:
        files = ", ".join(arb.source) or "its plugin"
        raise ValueError(
            f"worker on {socket.gethostname()}: the code of arbitrator {task.arbitrator!r} "
            f"({files}) is not the code the sweep started with (sha256 "
            f"{str(arb.source_sha256)[:12]}, the driver's {str(task.source_sha256)[:12]}): "
            f"the plugin changed during the run; nothing of this chunk is stored. Restore "
            f"it, or run the changed plugin into a new folder"
        )
    t0 = time.perf_counter()
    res = run_trials(
        modules,
        task.arbitrator,
        task.seeds,
        p_obstacle=task.p_obstacle,
        p_chase=task.p_chase,
        world=world,
    )
    return ChunkResult(
        task.name, res.columns(), time.perf_counter() - t0, socket.gethostname(), os.getpid()
    )


def _max_numba_threads() -> int:
    """Most threads numba may use in this process (``NUMBA_NUM_THREADS``, default: cores)."""
    from numba import config

    return int(config.NUMBA_NUM_THREADS)  # type: ignore[attr-defined]


def usable_cores() -> int:
    """Cores this process may run on (its CPU affinity where the platform has one)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not on Linux
        return max(1, os.cpu_count() or 1)


def local_workers(requested: int, chunks: int) -> int:
    """Worker processes a local sweep starts for ``requested`` and ``chunks`` to run: at
    most one a usable core (:func:`usable_cores`; more only share the cores and multiply
    the memory) and one a chunk, and at least one."""
    return max(1, min(requested, usable_cores(), chunks))


def numba_threads_per_worker(workers: int) -> int:
    """Compiled-engine threads for each of ``workers`` processes sharing this machine."""
    return max(1, _max_numba_threads() // workers)


# --- local processes ------------------------------------------------------------------

_WORKER: dict[str, Any] = {}


PARENT_POLL_SECONDS = 0.5
"""How often a local worker checks that its driver is still alive."""


def stop_pool(pool: ProcessPoolExecutor) -> None:
    """Stop a process pool now: queued tasks are dropped, running workers ended (SIGTERM,
    then SIGKILL), and the pool's management thread let finish, so that neither this call
    nor the interpreter's exit waits for a worker stopped in the middle of a message."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    # shutdown(wait=False) forgets the pool's management thread and its result queue,
    # so hold them here.
    manager = getattr(pool, "_executor_manager_thread", None)
    results = getattr(pool, "_result_queue", None)
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        if p.is_alive():
            p.terminate()
    for p in procs:
        p.join(timeout=5)
        if p.is_alive():
            p.kill()
            p.join(timeout=5)
    # A worker stopped while it sent a result leaves half a message in the result pipe,
    # and the management thread waits for the rest for ever: this process holds the
    # pipe's write end too, so no end of file comes, and the interpreter's exit hook
    # joins that thread without a timeout. With every worker gone, close this end: the
    # thread reads the end of file, marks the pool broken and returns.
    writer = getattr(results, "_writer", None)
    if writer is not None and not any(p.is_alive() for p in procs):
        with contextlib.suppress(OSError):
            writer.close()
    # Let the management thread see the stopped workers and finish now; left running,
    # it races the interpreter's exit hook over the pool's wake-up pipe (an "Exception
    # ignored ... Bad file descriptor" traceback at exit).
    if manager is not None:
        manager.join(timeout=10)


def exit_with_parent(parent: int) -> None:
    """Make this worker process exit once process ``parent`` (its driver) is gone (also
    used by the worker of :mod:`modarb.studies.steps`).

    On Linux the kernel sends SIGTERM at the driver's death (``PR_SET_PDEATHSIG``), which
    also stops a worker inside compiled code; everywhere a daemon thread sees the worker
    re-parented and exits the process.
    """
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGTERM), 0, 0, 0)  # 1 = PR_SET_PDEATHSIG
    if os.getppid() != parent:  # the driver died before this worker got here
        os._exit(1)

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(PARENT_POLL_SECONDS)
        os._exit(1)

    threading.Thread(target=watch, name="modarb-driver-watch", daemon=True).start()


def load_worker_plugins(plugins: tuple[str, ...]) -> None:
    """Load the driver's plugins in a worker (:func:`modarb.arbitration.load_plugin`), or
    ``RuntimeError`` saying that the worker cannot."""
    from modarb.arbitration import load_plugins

    try:
        load_plugins(plugins)
    except ValueError as exc:
        raise RuntimeError(
            f"worker on {socket.gethostname()} cannot load the driver's user arbitrators "
            f"({exc}); make the plugin importable there (installed, or the .py file at the "
            f"same path)"
        ) from None


def _init_local_worker(
    payload: dict[str, Any],
    world: WorldConfig,
    threads: int,
    parent: int,
    plugins: tuple[str, ...] = (),
) -> None:
    # Ctrl-C reaches the whole process group; only the driver handles it (and then
    # terminates the workers), so a worker never prints a KeyboardInterrupt traceback.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    exit_with_parent(parent)
    import numba

    numba.set_num_threads(threads)
    load_worker_plugins(plugins)
    _WORKER["modules"] = modules_from_payload(payload)
    _WORKER["world"] = world


def _run_local_chunk(task: ChunkTask) -> ChunkResult:
    return execute_chunk(_WORKER["modules"], _WORKER["world"], task)


_END = object()


def _one_ahead(fn, items: Iterable[Any]) -> Iterator[Any]:
    """``fn(item)`` for each of ``items``, in order, each computed in a second thread while
    the caller handles the previous result: the engine plays the next chunk while the sweep
    stores the last (the engine's threads hold no GIL while they play). Results and their
    order are those of a plain loop; a caller that stops early waits for the chunk in
    flight."""
    it = iter(items)
    with ThreadPoolExecutor(1, thread_name_prefix="modarb-chunk") as ex:
        item = next(it, _END)
        pending = ex.submit(fn, item) if item is not _END else None
        while pending is not None:
            result = pending.result()
            item = next(it, _END)
            pending = ex.submit(fn, item) if item is not _END else None
            yield result


class LocalBackend:
    """Chunks on this machine: in this process (``workers=1``) or in ``workers`` spawned
    processes (at most one a usable core, :func:`usable_cores`), each with
    ``NUMBA_NUM_THREADS // workers`` engine threads, which first load ``plugins`` (the
    modules or ``.py`` files that register user arbitrators)."""

    def __init__(
        self,
        modules: ModuleSet,
        world: WorldConfig,
        workers: int = 1,
        plugins: tuple[str, ...] = (),
    ) -> None:
        self.modules = modules
        self.world = world
        self.workers = max(1, min(int(workers), usable_cores()))
        self.plugins = tuple(plugins)
        self._pool: ProcessPoolExecutor | None = None

    def __enter__(self) -> LocalBackend:
        if self.workers > 1:
            # 'spawn', not 'fork': forking a process whose numba threads are running is
            # unsafe with some threading layers.
            self._pool = ProcessPoolExecutor(
                max_workers=self.workers,
                mp_context=multiprocessing.get_context("spawn"),
                initializer=_init_local_worker,
                initargs=(
                    modules_payload(self.modules),
                    self.world,
                    numba_threads_per_worker(self.workers),
                    os.getpid(),
                    self.plugins,
                ),
            )
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        pool, self._pool = self._pool, None
        if pool is None:
            return
        if exc_type is None:
            pool.shutdown(wait=True)
            return
        # Interrupted or failed: drop queued chunks and stop running ones now, rather
        # than wait for them (their results would be thrown away).
        stop_pool(pool)

    def run(self, tasks: Iterable[ChunkTask]) -> Iterator[ChunkResult]:
        if self._pool is None:
            yield from _one_ahead(lambda t: execute_chunk(self.modules, self.world, t), tasks)
            return
        pending: set[Future[ChunkResult]] = {self._pool.submit(_run_local_chunk, t) for t in tasks}
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for f in done:
                yield f.result()


# --- Ray -------------------------------------------------------------------------------


def import_ray():
    """The ``ray`` module, or a ``ValueError`` saying how to install it."""
    try:
        import ray
    except ImportError:
        raise ValueError("backend 'ray' needs Ray: pip install 'modarb[ray]'") from None
    return ray


def _ray_chunk(
    payload: dict[str, Any], world: WorldConfig, task: ChunkTask, plugins: tuple[str, ...] = ()
) -> ChunkResult:
    import numba
    import ray

    cpus = ray.get_runtime_context().get_assigned_resources().get("CPU", 1.0)
    numba.set_num_threads(max(1, min(int(cpus), _max_numba_threads())))
    load_worker_plugins(plugins)
    return execute_chunk(modules_from_payload(payload), world, task)


class RayBackend:
    """Chunks as Ray tasks (one CPU each, one engine thread each).

    Uses the Ray instance this process has already initialised, if any; otherwise calls
    ``ray.init(address=address)`` (``None``: a running local cluster, else a new local
    instance) and shuts it down on leaving. The module set goes into the object store once
    and every task reads it from there. ``max_in_flight`` caps chunks submitted at once.
    Each task first loads ``plugins`` (the modules or ``.py`` files that register user
    arbitrators), which must be importable on every node: user arbitrators are not shipped.
    """

    def __init__(
        self,
        modules: ModuleSet,
        world: WorldConfig,
        address: str | None = None,
        max_in_flight: int | None = None,
        plugins: tuple[str, ...] = (),
    ) -> None:
        self.modules = modules
        self.world = world
        self.address = address
        self.max_in_flight = max_in_flight
        self.plugins = tuple(plugins)
        self._ray: Any = None
        self._owns = False
        self._payload_ref: Any = None

    def __enter__(self) -> RayBackend:
        ray = import_ray()
        if not ray.is_initialized():
            try:
                ray.init(address=self.address, include_dashboard=False, log_to_driver=False)
            except (ConnectionError, RuntimeError, ValueError) as exc:
                where = self.address or "a local instance"
                first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc)
                raise ValueError(
                    f"address: cannot start or reach Ray at {where} ({first})"
                ) from None
            self._owns = True
        self._ray = ray
        self._payload_ref = ray.put(modules_payload(self.modules))
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self._payload_ref = None
        if self._owns:
            self._ray.shutdown()
            self._owns = False

    def run(self, tasks: Iterable[ChunkTask]) -> Iterator[ChunkResult]:
        ray = self._ray
        remote = ray.remote(num_cpus=1, max_retries=2)(_ray_chunk)
        queue = list(tasks)
        limit = self.max_in_flight or max(1, len(queue))
        pending: list[Any] = []
        try:
            while queue or pending:
                while queue and len(pending) < limit:
                    task = queue.pop(0)
                    pending.append(remote.remote(self._payload_ref, self.world, task, self.plugins))
                done, pending = ray.wait(pending, num_returns=1)
                for ref in done:
                    yield ray.get(ref)
        finally:
            for ref in pending:
                ray.cancel(ref, force=True)
