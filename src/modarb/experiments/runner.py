"""The sweep runner: every arbitrator on every setting of the grids, stored chunk by chunk.

The thesis's protocol (Chapter 3 section 3, Chapter 4 section 5): a 9 x 9 world, the agent
starting in the centre and the predator in the upper-left corner (the engine's random maps
do that), p_prize 0.2, 1000 steps; 11 x 11 settings of (p_obstacle, p_chase), 300 random
maps per setting, each played once by each arbitrator. modarb pairs the design: in each
setting all arbitrators meet the same maps and seeds (:mod:`modarb.experiments.seeds`).

The work is cut into chunks, one arbitrator on a block of whole settings each
(:attr:`SweepConfig.settings_per_chunk`), stored as soon as they finish. Running the same
sweep into the same folder again runs only the chunks that are missing, so an interrupted
sweep (Ctrl-C, kill -9, a lost machine) resumes; the final ``trials.parquet`` is the same,
row for row, as an uninterrupted run's, for any backend, worker count or finishing order.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import ExitStack, contextmanager, suppress
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from modarb._jitcache import COMPILED_PACKAGES, code_fingerprint
from modarb._version import __version__
from modarb.experiments import storage
from modarb.experiments.backends import (
    ChunkResult,
    ChunkTask,
    LocalBackend,
    RayBackend,
    local_workers,
    usable_cores,
)
from modarb.experiments.config import SweepConfig, to_toml
from modarb.experiments.seeds import SEED_RULE, trial_seeds
from modarb.modules.artifact import ModuleSet

class SweepTerminated(KeyboardInterrupt):
    """SIGTERM reached the driver during :func:`run_sweep`: handled as Ctrl-C (workers
    stopped, the attempt marked interrupted), then raised to the caller."""


@contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """While a sweep runs in the main thread and SIGTERM has its default action, turn
    SIGTERM into :class:`SweepTerminated` (a second SIGTERM then kills at once)."""
    if (
        threading.current_thread() is not threading.main_thread()
        or signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL
    ):
        yield
        return

    def handler(signum: int, frame: object) -> None:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        raise SweepTerminated(f"signal {signum}")

    signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)


@dataclass(frozen=True)
class SweepProgress:
    """How far a sweep is, passed to the ``progress`` callback of :func:`run_sweep`."""

    chunks_done: int
    """Chunks stored so far, including those found from an earlier attempt."""
    chunks_total: int
    trials_done: int
    trials_total: int
    resumed_chunks: int
    """Chunks that were already stored when this attempt started."""
    elapsed: float
    """Seconds since this attempt started."""
    trials_per_second: float
    """Trials run by this attempt per second of its wall time (0 before the first chunk)."""


ProgressCallback = Callable[[SweepProgress], None]


@dataclass(frozen=True)
class ChunkSpec:
    """Where a chunk sits in the sweep: arbitrator, block number, flat setting indices."""

    name: str
    arbitrator: str
    block: int
    start: int
    """First flat setting index ``i_obstacle * len(p_chase) + i_chase`` of the block."""
    stop: int
    """One past the last flat setting index."""


def plan_chunks(config: SweepConfig) -> list[ChunkSpec]:
    """The chunks of a sweep in the order of its rows (arbitrator, then block)."""
    per = config.settings_per_chunk
    n = config.n_settings
    blocks = (n + per - 1) // per
    width = max(3, len(str(blocks - 1)))
    return [
        ChunkSpec(f"{arb}-{k:0{width}d}", arb, k, k * per, min(n, (k + 1) * per))
        for arb in config.arbitrators
        for k in range(blocks)
    ]


def _chunk_keys(config: SweepConfig, spec: ChunkSpec, seeds: np.ndarray) -> dict[str, Any]:
    """The setting, map and seed columns of a chunk's rows, in row order."""
    n_chase = len(config.p_chase)
    flat = np.arange(spec.start, spec.stop)
    i_obs, i_chase = np.divmod(flat, n_chase)
    m = config.maps
    po = np.asarray(config.p_obstacle, dtype=np.float64)[i_obs]
    pc = np.asarray(config.p_chase, dtype=np.float64)[i_chase]
    return {
        "p_obstacle": np.repeat(po, m),
        "p_chase": np.repeat(pc, m),
        "map_index": np.tile(np.arange(m, dtype=np.int64), len(flat)),
        "seed": seeds[i_obs, i_chase, :].reshape(-1),
    }


def _task(config: SweepConfig, spec: ChunkSpec, seeds: np.ndarray) -> ChunkTask:
    from modarb.arbitration import get_arbitrator

    keys = _chunk_keys(config, spec, seeds)
    return ChunkTask(
        spec.name,
        spec.arbitrator,
        keys["seed"],
        keys["p_obstacle"],
        keys["p_chase"],
        get_arbitrator(spec.arbitrator).source_sha256,
    )


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


def _versions(backend: str) -> dict[str, str]:
    import numba

    v = {
        "modarb": __version__,
        "numpy": np.__version__,
        "numba": numba.__version__,
        "pyarrow": pa.__version__,
        "python": platform.python_version(),
    }
    if backend == "ray":
        import ray

        v["ray"] = ray.__version__
    return v


def plugin_sources(config: SweepConfig) -> dict[str, dict[str, Any]]:
    """Each user arbitrator of ``config`` (in its order): its source files and their digest
    as registered (:attr:`~modarb.arbitration.Arbitrator.source_sha256`)."""
    from modarb.arbitration import get_arbitrator

    out = {}
    for name in config.arbitrators:
        arb = get_arbitrator(name)
        if not arb.builtin:
            out[name] = {"files": list(arb.source), "sha256": arb.source_sha256}
    return out


def _identity(config: SweepConfig, modules: ModuleSet) -> dict[str, Any]:
    ident: dict[str, Any] = {
        "config": config.identity(),
        "modules_checksum": modules.checksum,
        "modarb_version": __version__,
        "code_sha256": code_fingerprint(),
    }
    plugins = plugin_sources(config)
    if plugins:  # a sweep of built-ins only keeps the identity it always had
        ident["plugin_sha256"] = {n: p["sha256"] for n, p in plugins.items()}
    return ident


def _identity_hash(identity: dict[str, Any]) -> str:
    return hashlib.sha256(json.dumps(identity, sort_keys=True).encode()).hexdigest()


def _short(v: Any) -> str:
    text = json.dumps(v)
    return text if len(text) <= 60 else text[:57] + "..."


def _differences(old: dict[str, Any], new: dict[str, Any]) -> list[str]:
    out = []
    oc, nc = old.get("config", {}), new["config"]
    for k in nc:
        if oc.get(k) != nc[k]:
            out.append(f"{k} (run: {_short(oc.get(k))}, now: {_short(nc[k])})")
    if old.get("modules_checksum") != new["modules_checksum"]:
        out.append(
            f"modules checksum (run: {str(old.get('modules_checksum'))[:12]}, now: "
            f"{new['modules_checksum'][:12]})"
        )
    old_p, new_p = old.get("plugin_sha256") or {}, new.get("plugin_sha256") or {}
    for name in dict.fromkeys((*new_p, *old_p)):
        if old_p.get(name) != new_p.get(name):
            out.append(
                f"code of arbitrator {name!r}{_files_of(name)} (run: "
                f"{str(old_p.get(name))[:12]}, now: {str(new_p.get(name))[:12]}): its plugin "
                f"changed since the run was made"
            )
    if old.get("modarb_version") != new["modarb_version"]:
        out.append(
            f"modarb version (run: {old.get('modarb_version')}, now: {new['modarb_version']})"
        )
    elif old.get("code_sha256") != new["code_sha256"]:
        out.append(
            f"modarb code of {', '.join(COMPILED_PACKAGES)} (run: "
            f"{str(old.get('code_sha256'))[:12]}, now: {new['code_sha256'][:12]})"
        )
    return out


def _files_of(name: str) -> str:
    """`` in FILE`` for a registered user arbitrator's source files, else nothing."""
    from modarb.arbitration import ARBITRATORS

    arb = ARBITRATORS.get(name)
    return f" in {', '.join(arb.source)}" if arb is not None and arb.source else ""


def _rule_tau(arbitrator: str, rules: str) -> float:
    """The temperature ``arbitrator`` plays at under the rule set ``rules``."""
    from modarb.arbitration import get_arbitrator
    from modarb.arbitration.rules import AGENT_RULES

    tau = AGENT_RULES[rules].default_tau(arbitrator)
    return get_arbitrator(arbitrator).tau(tau)


def _check_out_dir(out: Path, identity: dict[str, Any]) -> dict[str, Any] | None:
    """Refuse an output folder that cannot hold this sweep, writing nothing; return the
    folder's manifest if it holds an earlier attempt at the same sweep."""
    if out.exists() and not out.is_dir():
        raise ValueError(f"out: {str(out)!r} exists and is not a folder")
    if out.is_dir():
        if (out / storage.MANIFEST).exists():
            manifest = storage.load_manifest(out)
            diffs = _differences(manifest.get("identity", {}), identity)
            if diffs:
                raise ValueError(
                    f"out: run folder {str(out)!r} holds a different sweep; differing: "
                    f"{'; '.join(diffs)}. Use a new folder, or the run's own settings "
                    f"({str(out / storage.CONFIG_TOML)!r})"
                )
            return manifest
        if any(not _leftover(p) for p in out.iterdir()):
            if _recoverable(out, _identity_hash(identity)):
                return None  # manifest lost: this sweep's stored chunks are reused
            raise ValueError(
                f"out: {str(out)!r} is not empty and is not a sweep run folder of this sweep "
                f"(no {storage.MANIFEST}, and not only chunks of this sweep); choose a new folder"
            )
        if not os.access(out, os.W_OK | os.X_OK):
            raise ValueError(f"out: cannot write in {str(out)!r} (permission denied)")
        return None
    parent = out.parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise ValueError(f"out: cannot create {str(out)!r}: {str(parent)!r} is not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ValueError(f"out: cannot create {str(out)!r}: {str(parent)!r} is not writable")
    return None


def _leftover(p: Path) -> bool:
    """What an attempt killed before its first manifest may leave: the lock, an empty chunks
    folder, temporary files."""
    if p.name == storage.LOCK or (p.name.startswith(".") and p.name.endswith(".tmp")):
        return True
    return p.name == storage.CHUNKS and p.is_dir() and not any(p.iterdir())


def _recoverable(out: Path, ident_hash: str) -> bool:
    """Whether a folder without a manifest holds what this sweep leaves (chunks, config,
    table) and every readable chunk in it is one of this sweep's (by identity)."""
    allowed = {storage.CHUNKS, storage.CONFIG_TOML, storage.TRIALS}
    if not all(_leftover(p) or p.name in allowed for p in out.iterdir()):
        return False
    chunks = out / storage.CHUNKS
    if not chunks.is_dir():
        return False
    for p in chunks.iterdir():
        if p.name.startswith(".") and p.name.endswith(".tmp"):
            continue
        if p.suffix != ".parquet" or not p.is_file():
            return False
        found = storage.read_chunk_meta(p)
        if found is not None and found[0].get("identity") != ident_hash:
            return False
    return True


def _trials_intact(out: Path, manifest: dict[str, Any]) -> bool:
    """Whether ``trials.parquet`` is the very file the manifest recorded."""
    try:
        return storage.sha256_file(out / storage.TRIALS) == manifest.get("trials_sha256")
    except OSError:
        return False


def _make_out_dir(out: Path) -> tuple[bool, Any]:
    """Create the folder (if needed) and take its lock; returns (created, lock handle)."""
    created = not out.exists()
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ValueError(f"out: cannot write in {str(out)!r} ({exc.strerror})") from None
    return created, storage.take_lock(out, storage.LOCK, "sweep")  # held for the whole run


def _remove_if_unused(out: Path) -> None:
    """Undo :func:`_make_out_dir` for a folder this call created and never used."""
    (out / storage.LOCK).unlink(missing_ok=True)
    with suppress(OSError):
        out.rmdir()


def _stored_chunks(
    out: Path, specs: list[ChunkSpec], maps: int, ident_hash: str
) -> dict[str, dict[str, Any]]:
    """Metadata of the chunks already stored for this sweep; unusable files (unreadable, or
    rows that differ from the digest stored with them) are removed, so they run again."""
    done = {}
    for spec in specs:
        path = out / storage.CHUNKS / f"{spec.name}.parquet"
        if not path.exists():
            continue
        found = storage.read_verified_chunk(path)
        if (
            found is not None
            and found[0].get("name") == spec.name
            and found[0].get("identity") == ident_hash
            and found[1].num_rows == (spec.stop - spec.start) * maps
        ):
            done[spec.name] = found[0]
        else:
            path.unlink()  # unreadable, damaged, or another sweep's: rerun it
    return done


def _chunk_entry(spec: ChunkSpec, maps: int, meta: dict[str, Any] | None) -> dict[str, Any]:
    entry: dict[str, Any] = {
        "name": spec.name,
        "arbitrator": spec.arbitrator,
        "block": spec.block,
        "settings": [spec.start, spec.stop],
        "trials": (spec.stop - spec.start) * maps,
        "done": meta is not None,
    }
    if meta is not None:
        entry.update({k: meta[k] for k in ("seconds", "host", "pid", "finished")})
        entry["content_sha256"] = meta.get("content_sha256")
    return entry


def worker_plugins(config: SweepConfig) -> tuple[str, ...]:
    """The plugins a worker process loads: the config's, then the modules that registered
    its user arbitrators (``ValueError`` for one registered in ``__main__``)."""
    from modarb.arbitration import plugin_modules

    found = plugin_modules(config.arbitrators)
    return tuple(dict.fromkeys((*config.plugins, *found)))


def _open_backend(
    config: SweepConfig, modules: ModuleSet, chunks: int, log: Callable[[str], None] | None
):
    if config.backend == "ray":
        plugins = worker_plugins(config)
        return RayBackend(modules, config.world, config.address, config.workers, plugins)
    requested = config.workers or 1
    workers = local_workers(requested, chunks)
    if workers < requested and log is not None:
        log(
            f"workers: {workers} of the {requested:,} asked for ({usable_cores()} usable "
            f"cores, {chunks} chunks to run; more processes would only share the cores)"
        )
    plugins = worker_plugins(config) if workers > 1 else ()
    return LocalBackend(modules, config.world, workers, plugins)


def _assemble(
    out: Path, config: SweepConfig, specs: list[ChunkSpec], seeds: np.ndarray
) -> pa.Table:
    """All chunks in row order, checked against the sweep's plan of settings and seeds."""
    tables = [storage.read_chunk(out / storage.CHUNKS / f"{s.name}.parquet") for s in specs]
    table = pa.concat_tables(tables)
    for spec, t in zip(specs, tables, strict=True):
        keys = _chunk_keys(config, spec, seeds)
        ok = t.column("arbitrator").to_pylist() == [spec.arbitrator] * t.num_rows and all(
            np.array_equal(t.column(k).to_numpy(), v) for k, v in keys.items()
        )
        if not ok:
            raise RuntimeError(
                f"chunk {spec.name} does not hold the trials it should; "
                f"delete {out / storage.CHUNKS / spec.name!s}.parquet and "
                f"run the sweep again"
            )
    return table


MANIFEST_EVERY = 2.0
"""Seconds between rewrites of the manifest while chunks are stored. Each chunk carries its
own record (:func:`_store_chunk`), from which a rerun rebuilds the chunk list, so a manifest
a few chunks behind loses nothing; rewriting it after every chunk of a large sweep costs
the engine a noticeable share of a core (its JSON grows with the chunk list)."""


def run_sweep(
    config: SweepConfig,
    modules: ModuleSet,
    out_dir: str | os.PathLike[str],
    modules_path: str | os.PathLike[str] | None = None,
    progress: ProgressCallback | None = None,
    log: Callable[[str], None] | None = None,
) -> Path:
    """Run (or resume) a sweep into the run folder ``out_dir``; returns its path.

    ``log`` receives a line when the engine of an arbitrator is being compiled (or loaded
    from numba's disk cache) before the chunks run, which can take tens of seconds.

    Everything is checked before any chunk runs: the config, the modules against each
    arbitrator and the world, and the folder, which must be new, empty, or hold an earlier
    attempt at the same sweep (same :data:`~modarb.experiments.config.IDENTITY_FIELDS`,
    modules checksum and modarb version; otherwise ``ValueError`` naming what differs).
    Chunks already stored are kept; the missing ones run on ``config.backend``. When all
    are stored, ``trials.parquet`` is written and the manifest marked complete.
    ``modules_path`` is recorded in the manifest (the set itself is what runs).
    ``progress`` receives a :class:`SweepProgress` at the start and after each chunk.
    Ctrl-C (``KeyboardInterrupt``) or SIGTERM (:class:`SweepTerminated`, when called from
    the main thread) stops the workers, marks the attempt interrupted and is re-raised.
    """
    from modarb.engine import plan

    if not isinstance(config, SweepConfig):
        raise ValueError(f"config must be a SweepConfig, got {type(config).__name__}")
    if not isinstance(modules, ModuleSet):
        raise ValueError(f"modules must be a ModuleSet, got {type(modules).__name__}")
    for arb in config.arbitrators:
        plan(modules, arb, config.world)
    if config.backend == "ray" or (config.workers or 1) > 1:
        worker_plugins(config)  # every user arbitrator can reach the workers
    if config.backend == "ray":
        from modarb.experiments.backends import import_ray

        import_ray()
    out = Path(out_dir)
    identity = _identity(config, modules)
    ident_hash = _identity_hash(identity)
    previous = _check_out_dir(out, identity)
    seeds = trial_seeds(config.seed, len(config.p_obstacle), len(config.p_chase), config.maps)
    specs = plan_chunks(config)
    by_name = {s.name: s for s in specs}

    with ExitStack() as stack:
        stack.enter_context(_sigterm_as_interrupt())
        created, lock = _make_out_dir(out)
        stack.callback(lock.close)
        storage.remove_temporaries(out)
        finished = (
            previous is not None
            and previous.get("status") == "complete"
            and _trials_intact(out, previous)
        )
        entries = (previous or {}).get("chunks") or []
        listed = {c.get("name"): c for c in entries if isinstance(c, dict)}
        if finished and all(listed.get(s.name, {}).get("done") is True for s in specs):
            # Its table is the one recorded and its manifest lists every chunk: nothing to
            # read or verify (the chunks only matter to a sweep still to be finished or rebuilt).
            _report(
                progress, {s.name: listed[s.name] for s in specs}, config.n_trials, 0,
                len(specs), time.time(),
            )  # fmt: skip
            return out
        stored = _stored_chunks(out, specs, config.maps, ident_hash)
        missing = [s for s in specs if s.name not in stored]
        if not missing and finished:
            _report(
                progress,
                {s.name: _chunk_entry(s, config.maps, stored[s.name]) for s in specs},
                config.n_trials,
                0,
                len(specs),
                time.time(),
            )
            return out
        if missing:
            # Compile the engine here first (one kernel serves every built-in arbitrator,
            # one every user arbitrator), so worker processes on this machine load it from
            # numba's disk cache instead of compiling it side by side (numba's cache index
            # is not safe against concurrent writers).
            from modarb.arbitration import PLUGIN, get_arbitrator
            from modarb.engine import warm_up

            first: dict[bool, str] = {}
            for s in missing:
                first.setdefault(get_arbitrator(s.arbitrator).kind == PLUGIN, s.arbitrator)
            if log is not None:
                log(
                    "engine: preparing the compiled engine (compiled on first use, then cached) ..."
                )
            seconds = sum(warm_up(modules, arb, config.world) for arb in first.values())
            if log is not None:
                log(f"engine: ready in {seconds:.1f} s")
        try:
            backend = (
                stack.enter_context(_open_backend(config, modules, len(missing), log))
                if missing
                else None
            )
        except BaseException:
            if created:
                lock.close()
                _remove_if_unused(out)
            raise

        t_start = time.time()
        manifest = _new_manifest(
            previous, config, modules, modules_path, identity, ident_hash, seeds
        )
        attempt: dict[str, Any] = {
            "started": _now(),
            "finished": None,
            "seconds": None,
            "backend": config.backend,
            "workers": config.workers,
            "workers_used": getattr(backend, "workers", None),
            "address": config.address,
            "chunks_found": len(stored),
            "chunks_run": 0,
            "status": "running",
            "versions": _versions(config.backend),
        }
        manifest["attempts"].append(attempt)
        chunks = {s.name: _chunk_entry(s, config.maps, stored.get(s.name)) for s in specs}

        saved = [0.0]  # when the manifest was last written

        def save(status: str) -> None:
            saved[0] = time.time()
            attempt["seconds"] = round(time.time() - t_start, 3)
            manifest["status"] = status
            manifest["chunks"] = [chunks[s.name] for s in specs]
            manifest["timings"] = _timings(manifest)
            manifest["updated"] = _now()
            storage.save_manifest(out, manifest)

        save("incomplete")
        storage.write_atomic(out / storage.CONFIG_TOML, to_toml(config).encode())
        (out / storage.CHUNKS).mkdir(exist_ok=True)
        trials_run = 0
        _report(progress, chunks, config.n_trials, trials_run, len(stored), t_start)
        try:
            if backend is not None:
                tasks = [_task(config, s, seeds) for s in missing]
                for result in backend.run(tasks):
                    spec = by_name[result.name]
                    meta = _store_chunk(out, config, spec, seeds, result, ident_hash)
                    chunks[spec.name] = _chunk_entry(spec, config.maps, meta)
                    attempt["chunks_run"] += 1
                    trials_run += chunks[spec.name]["trials"]
                    if time.time() - saved[0] >= MANIFEST_EVERY:
                        save("incomplete")
                    _report(progress, chunks, config.n_trials, trials_run, len(stored), t_start)
            table = _assemble(out, config, specs, seeds)
            storage.write_table_atomic(out / storage.TRIALS, table)
            manifest["trials_sha256"] = storage.sha256_file(out / storage.TRIALS)
        except KeyboardInterrupt:
            attempt["status"], attempt["finished"] = "interrupted", _now()
            with suppress(OSError):  # a full disk must not hide the interruption
                save("incomplete")
            raise
        except BaseException:
            attempt["status"], attempt["finished"] = "failed", _now()
            with suppress(OSError):  # e.g. the disk is full: the first error is the one to see
                save("incomplete")
            raise
        attempt["status"], attempt["finished"] = "complete", _now()
        save("complete")
    return out


def _store_chunk(
    out: Path,
    config: SweepConfig,
    spec: ChunkSpec,
    seeds: np.ndarray,
    result: ChunkResult,
    ident_hash: str,
) -> dict[str, Any]:
    keys = _chunk_keys(config, spec, seeds)
    cols = result.columns
    for k in ("seed", "p_obstacle", "p_chase"):
        if not np.array_equal(cols[k], keys[k]):
            raise RuntimeError(f"chunk {spec.name} came back with other {k} values than were sent")
    n = len(keys["seed"])
    columns = dict(cols)
    columns.update(keys)
    columns["arbitrator"] = pa.array([spec.arbitrator] * n, type=pa.string())
    meta = {
        "name": spec.name,
        "identity": ident_hash,
        "seconds": round(result.seconds, 4),
        "host": result.host,
        "pid": result.pid,
        "finished": _now(),
    }
    storage.write_table_atomic(
        out / storage.CHUNKS / f"{spec.name}.parquet",
        storage.chunk_table(columns, meta, config.world.r_predator),
    )
    return meta


def _new_manifest(
    previous: dict[str, Any] | None,
    config: SweepConfig,
    modules: ModuleSet,
    modules_path: str | os.PathLike[str] | None,
    identity: dict[str, Any],
    ident_hash: str,
    seeds: np.ndarray,
) -> dict[str, Any]:
    from modarb.arbitration.rules import AGENT_RULES

    plugins = plugin_sources(config)
    attempts = list(previous.get("attempts", [])) if previous else []
    for a in attempts:
        if a.get("status") == "running":  # its process was killed
            a["status"] = "interrupted"
    return {
        "format": storage.FORMAT,
        "format_version": storage.FORMAT_VERSION,
        "status": "incomplete",
        "created": previous.get("created", _now()) if previous else _now(),
        "updated": _now(),
        "config": config.to_dict(),
        "identity": identity,
        "identity_sha256": ident_hash,
        "modules": {
            "path": None if modules_path is None else str(Path(modules_path).resolve()),
            "checksum": modules.checksum,
            "size": modules.size,
            "classes": list(modules.names),
        },
        "arbitrators": {
            a: {"tau": _rule_tau(a, config.rule_set), **_plugin_entry(a, plugins)}
            for a in config.arbitrators
        },
        "world": {
            "rules": config.rule_set,
            "world_rules": config.world.rules.to_dict(),
            "agent_rules": AGENT_RULES[config.rule_set].to_dict(),
            "size": config.world.size,
            "p_prize": config.world.p_prize,
            "max_steps": config.world.max_steps,
            "start": "agent at the centre, predator "
            "at the upper-left corner (thesis Chapter 3 section 3)",
        },
        "design": {
            "settings": config.n_settings,
            "maps_per_setting": config.maps,
            "trials": config.n_trials,
            "settings_per_chunk": config.settings_per_chunk,
            "paired": "every arbitrator plays the same seeds in each setting",
        },
        "seeds": {
            "root": config.seed,
            "rule": SEED_RULE,
            "shape": list(seeds.shape),
            "sha256": hashlib.sha256(seeds.astype("<i8").tobytes()).hexdigest(),
        },
        "versions": _versions(config.backend),
        "python_executable": sys.executable,
        "attempts": attempts,
        "chunks": [],
        "timings": {},
    }


def _plugin_entry(name: str, plugins: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """A user arbitrator's manifest entry beyond its tau: its plugin files and digest, and
    the label and colour it was registered with (which reports show without importing it)."""
    from modarb.arbitration import ARBITRATORS

    arb = ARBITRATORS.get(name)
    shown = {} if arb is None or arb.builtin else {"label": arb.label, "colour": arb.colour}
    shown = {k: v for k, v in shown.items() if v is not None}
    p = plugins.get(name)
    files = {} if p is None else {"plugin_files": p["files"], "plugin_sha256": p["sha256"]}
    return {**files, **shown}


def _timings(manifest: dict[str, Any]) -> dict[str, Any]:
    done = [c for c in manifest["chunks"] if c["done"]]
    chunk_s = sum(c["seconds"] for c in done)
    wall = sum(a["seconds"] or 0.0 for a in manifest["attempts"])
    trials = sum(c["trials"] for c in done)
    return {
        "chunk_seconds_total": round(chunk_s, 3),
        "wall_seconds_total": round(wall, 3),
        "trials_done": trials,
        "trials_per_chunk_second": round(trials / chunk_s, 1) if chunk_s > 0 else None,
    }


def _report(
    progress: ProgressCallback | None,
    chunks: dict[str, dict[str, Any]],
    trials_total: int,
    trials_run: int,
    resumed: int,
    t_start: float,
) -> None:
    if progress is None:
        return
    done = [c for c in chunks.values() if c["done"]]
    elapsed = time.time() - t_start
    progress(
        SweepProgress(
            chunks_done=len(done),
            chunks_total=len(chunks),
            trials_done=sum(c["trials"] for c in done),
            trials_total=trials_total,
            resumed_chunks=resumed,
            elapsed=elapsed,
            trials_per_second=trials_run / elapsed if elapsed > 0 and trials_run else 0.0,
        )
    )
