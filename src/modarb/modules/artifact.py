"""Trained module sets and their files.

A modules file is a NumPy ``.npz`` archive holding only numeric arrays: one Q table per
class (``q/<name>``, ``float64[(2M-1)**2, 4]``), optionally learned W values per class
(``w/<name>``, ``float64[(2M-1)**2]``, from W-learning) and ``meta``, a ``uint8`` array
with UTF-8 JSON metadata (format version, class definitions, training options, seed,
what was done after training, modarb version and a SHA-256 checksum). It is read with
``allow_pickle=False``: loading never runs code from the file. Any missing, truncated,
tampered or mismatched file gives a :class:`ModulesFileError` with a one-line message.
"""

from __future__ import annotations

import hashlib
import json
import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from modarb._atomic import atomic_write
from modarb._version import __version__
from modarb.domain.rules import N_ACTIONS
from modarb.modules.classes import ModuleClass
from modarb.modules.relstate import n_states
from modarb.modules.training import TrainConfig

FORMAT = "modarb-modules"
FORMAT_VERSION = 1


class ModulesFileError(ValueError):
    """A modules file that cannot be used; the message is one line naming the problem."""


def q_weights(q: np.ndarray) -> np.ndarray:
    """Per-state module weight: the population standard deviation of the four Q-values.

    Thesis Chapter 4, section 2: a flat Q row (an indifferent instance) weighs little.
    """
    return np.ascontiguousarray(q.std(axis=1, ddof=0))


def unique_greedy(q: np.ndarray) -> np.ndarray:
    """Per-state greedy action when it is unique, else -1 (ties are drawn at decision time).

    Equals :func:`~modarb.domain.rng.argmax_random_tie` wherever that makes no draw.
    """
    best = q.max(axis=1, keepdims=True)
    ties = (q == best).sum(axis=1)
    return np.ascontiguousarray(np.where(ties == 1, q.argmax(axis=1), -1).astype(np.int64))


def _frozen(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


@dataclass(frozen=True)
class ModuleSet:
    """Trained module classes: each class's Q table and its precomputed weights."""

    classes: tuple[ModuleClass, ...]
    tables: dict[str, np.ndarray]
    config: TrainConfig
    train_seconds: dict[str, float] = field(default_factory=dict)
    learned_w: dict[str, np.ndarray] = field(default_factory=dict)
    """W-learning's learned W per relative state, by class (empty until ``modarb wlearn``)."""
    history: tuple[dict[str, Any], ...] = ()
    """What was done to the tables after training, in order (e.g. on-policy refinement,
    W-learning): one JSON-able record each, kept in the file's metadata."""
    weights: dict[str, np.ndarray] = field(init=False)
    greedy: dict[str, np.ndarray] = field(init=False)

    def __post_init__(self) -> None:
        names = [c.name for c in self.classes]
        if len(set(names)) != len(names):
            raise ValueError(f"module class names must be unique, got {names}")
        expected = (n_states(self.config.size), N_ACTIONS)
        tables = {}
        for c in self.classes:
            if c.name not in self.tables:
                raise ValueError(f"no Q table for module class {c.name!r}")
            t = np.ascontiguousarray(self.tables[c.name], dtype=np.float64)
            if t.shape != expected:
                raise ValueError(
                    f"Q table of {c.name!r} has shape {t.shape}, expected "
                    f"{expected} for size {self.config.size}"
                )
            if not np.isfinite(t).all():
                raise ValueError(f"Q table of {c.name!r} holds non-finite values")
            t.flags.writeable = False
            tables[c.name] = t
        object.__setattr__(self, "tables", tables)
        learned = {}
        for name, wv in self.learned_w.items():
            if name not in tables:
                raise ValueError(f"learned W for unknown module class {name!r}")
            wv = np.ascontiguousarray(wv, dtype=np.float64)
            if wv.shape != expected[:1]:
                raise ValueError(
                    f"learned W of {name!r} has shape {wv.shape}, expected {expected[:1]}"
                )
            if not np.isfinite(wv).all():
                raise ValueError(f"learned W of {name!r} holds non-finite values")
            learned[name] = _frozen(wv)
        object.__setattr__(self, "learned_w", learned)
        object.__setattr__(self, "history", tuple(dict(h) for h in self.history))
        # Derived per-state data, computed once here (never stored in files).
        object.__setattr__(self, "weights", {n: _frozen(q_weights(t)) for n, t in tables.items()})
        object.__setattr__(
            self, "greedy", {n: _frozen(unique_greedy(t)) for n, t in tables.items()}
        )

    @property
    def size(self) -> int:
        """Side of the world the tables were trained on."""
        return self.config.size

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.classes)

    def by_name(self, name: str) -> ModuleClass:
        for c in self.classes:
            if c.name == name:
                return c
        raise KeyError(f"no module class {name!r}; have {list(self.names)}")

    def on_plane(self, plane: str) -> tuple[ModuleClass, ...]:
        """Classes whose instances are the objects of observation ``plane``."""
        return tuple(c for c in self.classes if c.plane == plane)

    def replace(self, other: ModuleSet, name: str, replaces: str) -> ModuleSet:
        """A copy where class ``replaces`` gives way to class ``name`` of ``other``."""
        if other.size != self.size:
            raise ValueError(f"cannot combine modules trained at size {other.size} and {self.size}")
        new = other.by_name(name)
        classes = tuple(new if c.name == replaces else c for c in self.classes)
        tables = {
            c.name: (other.tables[name] if c.name == name else self.tables[c.name]) for c in classes
        }
        return ModuleSet(
            classes=classes,
            tables=tables,
            config=self.config,
            train_seconds=dict(self.train_seconds),
        )

    def evolve(
        self,
        tables: dict[str, np.ndarray] | None = None,
        learned_w: dict[str, np.ndarray] | None = None,
        record: dict[str, Any] | None = None,
    ) -> ModuleSet:
        """A copy with new ``tables`` and/or ``learned_w`` and ``record`` appended to the
        history. New tables invalidate learned W (it was learned on the old ones)."""
        if tables is not None and learned_w is None:
            learned_w = {}
        return ModuleSet(
            classes=self.classes,
            tables=dict(self.tables if tables is None else tables),
            config=self.config,
            train_seconds=dict(self.train_seconds),
            learned_w=dict(self.learned_w if learned_w is None else learned_w),
            history=self.history + ((record,) if record is not None else ()),
        )

    def metadata(self) -> dict[str, Any]:
        meta: dict[str, Any] = {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "modarb_version": __version__,
            "classes": [c.to_dict() for c in self.classes],
            "size": self.size,
            "train": self.config.to_dict(),
            "train_seconds": self.train_seconds,
        }
        if self.history:
            meta["history"] = list(self.history)
        if self.learned_w:
            meta["learned_w"] = [n for n in self.names if n in self.learned_w]
        return meta

    @property
    def checksum(self) -> str:
        """SHA-256 over the tables (in class order), learned W and the metadata."""
        return _checksum(self.metadata(), self.tables, self.names, self.learned_w)

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the set to ``path`` atomically (a temporary file, then a rename)."""
        path = Path(path)
        meta = self.metadata()
        meta["checksum"] = self.checksum
        arrays = {f"q/{n}": self.tables[n] for n in self.names}
        arrays.update({f"w/{n}": w for n, w in self.learned_w.items()})
        arrays["meta"] = np.frombuffer(json.dumps(meta, sort_keys=True).encode(), dtype=np.uint8)
        return atomic_write(path, lambda fh: np.savez(fh, **arrays))  # type: ignore[arg-type]


def _checksum(
    meta: dict[str, Any],
    tables: dict[str, np.ndarray],
    names: tuple[str, ...],
    learned_w: dict[str, np.ndarray],
) -> str:
    h = hashlib.sha256()
    body = {k: v for k, v in meta.items() if k not in ("checksum", "train_seconds")}
    h.update(json.dumps(body, sort_keys=True).encode())
    for n in names:
        h.update(n.encode())
        h.update(np.ascontiguousarray(tables[n], dtype="<f8").tobytes())
    for n in names:
        if n in learned_w:
            h.update(b"w/" + n.encode())
            h.update(np.ascontiguousarray(learned_w[n], dtype="<f8").tobytes())
    return h.hexdigest()


def load_modules(path: str | os.PathLike[str]) -> ModuleSet:
    """Read a modules file written by :meth:`ModuleSet.save` (never unpickles anything)."""
    p = Path(path)
    where = f"modules file {str(p)!r}"
    if not p.exists():
        raise ModulesFileError(f"{where} does not exist")
    if not p.is_file():
        raise ModulesFileError(f"{where} is not a file")
    with open(p, "rb") as fh:
        if fh.read(4) != b"PK\x03\x04":
            raise ModulesFileError(f"{where} is not an .npz archive (not a modules file)")
    try:
        with np.load(p, allow_pickle=False) as npz:
            files = set(npz.files)
            if "meta" not in files:
                raise ModulesFileError(f"{where} is not a modarb modules file (no metadata)")
            raw = npz["meta"]
            if raw.dtype != np.uint8 or raw.ndim != 1:
                raise ModulesFileError(f"{where} has malformed metadata")
            meta = json.loads(raw.tobytes().decode())
            arrays = {k: npz[k] for k in files if k.startswith(("q/", "w/"))}
    except ModulesFileError:
        raise
    except (zipfile.BadZipFile, EOFError, OSError) as exc:
        raise ModulesFileError(f"{where} is truncated or not an .npz archive ({exc})") from None
    except ValueError as exc:
        if "allow_pickle" in str(exc) or "pickle" in str(exc).lower():
            raise ModulesFileError(
                f"{where} contains a pickled object array; modarb never unpickles files"
            ) from None
        raise ModulesFileError(f"{where} is not a readable modules file ({exc})") from None
    except (UnicodeDecodeError, json.JSONDecodeError):
        raise ModulesFileError(f"{where} has metadata that is not JSON") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise ModulesFileError(f"{where} is not a modarb modules file")
    version = meta.get("format_version")
    if version != FORMAT_VERSION:
        raise ModulesFileError(
            f"{where} has format version {version!r}; this modarb reads version {FORMAT_VERSION}"
        )
    try:
        classes = tuple(ModuleClass.from_dict(d) for d in meta["classes"])
        config = TrainConfig(**meta["train"])
        tables = {c.name: arrays[f"q/{c.name}"] for c in classes}
        learned_w = {n: arrays[f"w/{n}"] for n in meta.get("learned_w", [])}
        history = tuple(meta.get("history", []))
        if not all(isinstance(h, dict) for h in history):
            raise TypeError("history must be a list of records")
    except (KeyError, TypeError, ValueError) as exc:
        raise ModulesFileError(f"{where} has inconsistent metadata ({exc})") from None
    for name, t in (*tables.items(), *learned_w.items()):
        if t.dtype != np.float64:
            raise ModulesFileError(f"{where}: array {name!r} has dtype {t.dtype}, expected float64")
    names = tuple(c.name for c in classes)
    if _checksum(meta, tables, names, learned_w) != meta.get("checksum"):
        raise ModulesFileError(
            f"{where} fails its checksum: the tables or metadata were changed after it was written"
        )
    try:
        return ModuleSet(
            classes=classes,
            tables=tables,
            config=config,
            train_seconds=dict(meta.get("train_seconds", {})),
            learned_w=learned_w,
            history=history,
        )
    except ValueError as exc:
        raise ModulesFileError(f"{where}: {exc}") from None
