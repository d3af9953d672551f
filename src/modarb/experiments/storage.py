"""A run folder: what a sweep writes, and how it is read back.

::

    runs/NAME/
      manifest.json     resolved config, modules checksum and path, versions, seeds,
                        chunk list with timings, attempts, status complete/incomplete
      config.toml       the resolved config, readable by ``modarb sweep --config``
      chunks/<arbitrator>-<k>.parquet   one arbitrator on block k of the settings
      trials.parquet    every trial, one row each (written once all chunks exist), in
                        :data:`modarb.schema.TRIAL_SCHEMA`

Every file is written to a temporary name in the same folder, flushed to disk and renamed
(``os.replace``), so a file either exists whole or not at all, whatever interrupts the
sweep. Each chunk carries the SHA-256 of its rows (:func:`content_digest`) and the manifest
the SHA-256 of ``trials.parquet``, so damage that still parses is found too. Rows of
``trials.parquet`` are ordered by arbitrator (config order), p_obstacle index, p_chase index
and map index.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from modarb._atomic import atomic_write, sha256_file, try_lock
from modarb.domain.config import WorldConfig
from modarb.schema import TRIAL_SCHEMA, trials_table, upgrade_trials

MANIFEST = "manifest.json"
CONFIG_TOML = "config.toml"
TRIALS = "trials.parquet"
CHUNKS = "chunks"
LOCK = ".lock"
FORMAT = "modarb-sweep"
FORMAT_VERSION = 1
CHUNK_META_KEY = b"modarb.chunk"

R_PREDATOR = WorldConfig().r_predator
"""The capture reward of a run whose manifest records none (runs made before rewards could
be set played the thesis's)."""


def recorded_r_predator(manifest: dict[str, Any]) -> float:
    """The capture reward a run's manifest records (its config's world, or the earlier flat
    form), or :data:`R_PREDATOR` when it records none."""
    config = manifest.get("config")
    for sub in (config.get("world") if isinstance(config, dict) else None, config):
        if isinstance(sub, dict) and isinstance(sub.get("r_predator"), int | float):
            return float(sub["r_predator"])
    return R_PREDATOR


def write_atomic(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file and a rename."""
    atomic_write(path, lambda fh: fh.write(data))


def write_table_atomic(path: Path, table: pa.Table) -> None:
    """Write ``table`` as Parquet to ``path`` through a temporary file and a rename."""
    atomic_write(path, lambda fh: pq.write_table(table, fh))


def remove_temporaries(folder: Path) -> None:
    """Delete temporary files a killed writer left behind (``.NAME.*.tmp``)."""
    for d in (folder, folder / CHUNKS):
        if d.is_dir():
            for p in d.glob(".*.tmp"):
                p.unlink(missing_ok=True)


def content_digest(table: pa.Table) -> str:
    """SHA-256 of a table's rows, column by column in :data:`TRIAL_SCHEMA` order (its
    metadata and Parquet layout play no part)."""
    h = hashlib.sha256()
    for f in TRIAL_SCHEMA:
        col = table.column(f.name)
        h.update(f.name.encode() + b"\0")
        if pa.types.is_string(f.type):
            h.update("\0".join(map(str, col.to_pylist())).encode())
        else:
            h.update(np.ascontiguousarray(col.to_numpy()).tobytes())
    return h.hexdigest()


def chunk_table(columns: dict[str, Any], meta: dict[str, Any], r_predator: float) -> pa.Table:
    """A chunk's rows in :data:`TRIAL_SCHEMA` (the derived columns computed with the run's
    ``r_predator``, :func:`modarb.schema.trial_columns`), with ``meta`` (JSON) in the schema
    metadata; ``meta["content_sha256"]`` is set to the rows' :func:`content_digest`."""
    table = trials_table(columns, r_predator)
    meta["content_sha256"] = content_digest(table)
    return table.replace_schema_metadata({CHUNK_META_KEY: json.dumps(meta).encode()})


def read_verified_chunk(path: Path) -> tuple[dict[str, Any], pa.Table] | None:
    """A chunk's metadata and rows, or None if it is unreadable, not a chunk, or its rows
    differ from the digest stored with them (a damaged chunk that still parses)."""
    found = read_chunk_meta(path)
    if found is None:
        return None
    try:
        table = read_chunk(path)
    except (OSError, ValueError, pa.ArrowException):
        return None
    if table.schema != TRIAL_SCHEMA or found[0].get("content_sha256") != content_digest(table):
        return None
    return found[0], table


def take_lock(folder: Path, name: str, what: str) -> Any:
    """Open ``folder/name`` and take an exclusive advisory lock on it
    (:func:`modarb._atomic.try_lock`); returns the open file, which holds the lock until it
    is closed. ``ValueError`` ``"out: FOLDER is in use by another running WHAT"`` when
    another process holds it, or when the file cannot be opened."""
    try:
        lock = try_lock(folder / name)
    except OSError as exc:
        raise ValueError(f"out: cannot write in {str(folder)!r} ({exc.strerror})") from None
    if lock is None:
        raise ValueError(f"out: {str(folder)!r} is in use by another running {what}")
    return lock


def read_chunk_meta(path: Path) -> tuple[dict[str, Any], int] | None:
    """A chunk file's metadata and row count, or None if it is unreadable or not a chunk."""
    try:
        md = pq.read_metadata(path)
        schema = md.schema.to_arrow_schema()
        meta = json.loads((schema.metadata or {})[CHUNK_META_KEY])
    except (OSError, KeyError, ValueError, RecursionError, pa.ArrowException):
        return None
    if schema.remove_metadata() != TRIAL_SCHEMA or not isinstance(meta, dict):
        return None
    return meta, md.num_rows


def read_chunk(path: Path) -> pa.Table:
    """A chunk's rows in :data:`TRIAL_SCHEMA` (its metadata dropped)."""
    return pq.read_table(path).replace_schema_metadata(None)


def save_manifest(run_dir: Path, manifest: dict[str, Any]) -> None:
    write_atomic(run_dir / MANIFEST, (json.dumps(manifest, indent=2) + "\n").encode())


def read_manifest(
    folder: str | os.PathLike[str], name: str, fmt: str, version: int, kind: str
) -> dict[str, Any]:
    """The JSON manifest ``folder/name`` of format ``fmt`` and ``version``, or ``ValueError``
    saying why not (``kind`` names the folder in the message, e.g. ``"sweep run"``)."""
    path = Path(folder) / name
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise ValueError(f"{str(folder)!r} is not a {kind} folder (no {name})") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{str(path)!r} is not a readable manifest ({exc})") from None
    except RecursionError:
        raise ValueError(f"{str(path)!r} is not a readable manifest (nested too deeply)") from None
    if not isinstance(data, dict) or data.get("format") != fmt:
        raise ValueError(f"{str(path)!r} is not a modarb {kind.split()[0]} manifest")
    if data.get("format_version") != version:
        raise ValueError(
            f"{str(path)!r} has format version {data.get('format_version')!r}; "
            f"this modarb reads version {version}"
        )
    return data


def load_manifest(run_dir: str | os.PathLike[str]) -> dict[str, Any]:
    """The manifest of a run folder, or ``ValueError`` if there is none or it is not one."""
    return read_manifest(run_dir, MANIFEST, FORMAT, FORMAT_VERSION, "sweep run")


def load_trials(run_dir: str | os.PathLike[str]) -> pa.Table:
    """Every trial of a complete run, one row each, in :data:`TRIAL_SCHEMA`.

    Rows are ordered by arbitrator (the config's order), p_obstacle index, p_chase index and
    map index. An incomplete run is a ``ValueError`` saying how far it got.
    """
    run_dir = Path(run_dir)
    manifest = load_manifest(run_dir)
    if manifest.get("status") != "complete":
        chunks = manifest.get("chunks", [])
        done = sum(1 for c in chunks if c.get("done"))
        raise ValueError(
            f"run {str(run_dir)!r} is incomplete ({done} of {len(chunks)} "
            f"chunks); run the same sweep command again to finish it"
        )
    path = run_dir / TRIALS
    damaged = (
        f"{str(path)!r} is damaged or missing; run the same sweep command again to rebuild "
        f"it from the stored chunks"
    )
    try:
        if "trials_sha256" in manifest and sha256_file(path) != manifest["trials_sha256"]:
            raise ValueError(damaged)
        table = pq.read_table(path)
    except (OSError, pa.ArrowException):
        raise ValueError(damaged) from None
    try:
        # Files written before collected_fraction and cum_reward_published were stored
        return upgrade_trials(table, recorded_r_predator(manifest))
    except (KeyError, ValueError, pa.ArrowException):
        raise ValueError(f"{str(path)!r} does not have the trial columns") from None
