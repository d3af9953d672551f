"""Trained module sets and their files.

A modules file is a NumPy ``.npz`` archive holding only numeric arrays: one Q table per
class (``q/<name>``, ``float64[(2M-1)**2, 4]``), optionally learned W values per class
(``w/<name>``, ``float64[(2M-1)**2]``, from W-learning) and ``meta``, a ``uint8`` array
with UTF-8 JSON metadata (format version, class definitions, training options, seed,
what was done after training, modarb version and a SHA-256 checksum). Loading never runs
code from the file, reads only the members the metadata names (each header checked first)
and bounds what it reads (:data:`MAX_UNCOMPRESSED_BYTES`). Any missing, truncated,
damaged or mismatched file gives a :class:`ModulesFileError` with a one-line message.

The checksum covers every field that affects behaviour (all but the training times, which
are only reported, and are checked for type and range). It detects accidents, not a
deliberate change: anyone can recompute it. A file saved with a ``key`` also carries an
HMAC-SHA256 signature under that key, and ``load_modules(path, key=...)`` refuses a file
whose signature is missing or was made with another key.
"""

from __future__ import annotations

import dataclasses
import hashlib
import hmac
import io
import json
import math
import os
import re
import struct
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from collections.abc import Mapping
from typing import Any, BinaryIO

import numpy as np

from modarb._atomic import atomic_write
from modarb._version import __version__
from modarb.domain.config import MAX_SIZE
from modarb.domain.rng import greedy_sets
from modarb.domain.rules import N_ACTIONS
from modarb.modules.classes import ModuleClass
from modarb.modules.config import TrainConfig
from modarb.modules.relstate import n_states

FORMAT = "modarb-modules"
FORMAT_VERSION = 1
MAX_CLASSES = 64
"""Most module classes in one file."""
MAX_HISTORY = 10_000
"""Most records in a file's history."""
MAX_META_BYTES = 1 << 20
"""Largest metadata (1 MiB of JSON)."""
MAX_UNCOMPRESSED_BYTES = 1 << 30
"""Largest total size of a file's members once uncompressed (1 GiB; 64 classes of tables
and W at :data:`~modarb.domain.config.MAX_SIZE` take about 100 MB)."""
MIN_KEY_BYTES = 16
"""Shortest signing key accepted by :meth:`ModuleSet.save` and :func:`load_modules`."""
META_FIELDS = (
    "format",
    "format_version",
    "modarb_version",
    "classes",
    "size",
    "train",
    "train_seconds",
    "history",
    "learned_w",
    "checksum",
    "hmac_sha256",
)
"""Every field a file's metadata may hold; any other is refused."""
META_REQUIRED = ("modarb_version", "classes", "size", "train", "checksum")
_UNCHECKED = ("checksum", "train_seconds", "hmac_sha256")
"""Metadata fields outside the checksum: itself, the training times (reported only) and
the signature."""


class ModulesFileError(ValueError):
    """A modules file that cannot be used; the message is one line naming the problem."""


def q_weights(q: np.ndarray) -> np.ndarray:
    """Per-state module weight: the population standard deviation of the four Q-values.

    Thesis Chapter 4, section 2: a flat Q row (an indifferent instance) weighs little.
    """
    return np.ascontiguousarray(q.std(axis=1, ddof=0))


def unique_greedy(q: np.ndarray) -> np.ndarray:
    """Per-state greedy action when it is unique, else -1 (ties are drawn at decision time).

    Equals :func:`~modarb.domain.rng.argmax_random_tie` wherever that makes no draw; read
    from :func:`~modarb.domain.rng.greedy_sets`, the states' greedy actions.
    """
    sets = greedy_sets(q)
    return np.ascontiguousarray(np.where(sets[:, 0] == 1, sets[:, 1], -1))


def check_class_weights(
    class_weights: Mapping[str, float] | None, names: tuple[str, ...]
) -> dict[str, float]:
    """``class_weights`` checked against the classes ``names``: a mapping of class name to a
    finite number >= 0; ``ValueError`` naming the class otherwise."""
    if class_weights is None:
        return {}
    if not isinstance(class_weights, Mapping):
        raise ValueError(f"class_weights must map class names to numbers, got {class_weights!r}")
    out = {}
    for name, value in class_weights.items():
        if name not in names:
            raise ValueError(
                f"class_weights names {name!r}, which is not a module class; have "
                f"{', '.join(names)}"
            )
        if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
            raise ValueError(f"class_weights[{name}] must be a number >= 0, got {value!r}")
        v = float(value)
        if not math.isfinite(v) or v < 0:
            raise ValueError(f"class_weights[{name}] must be a finite number >= 0, got {v!r}")
        out[name] = v
    return out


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
        for name, secs in self.train_seconds.items():
            # What a modules file may hold (load_modules checks the same), so that a set
            # that saves also loads.
            if name not in names or not _finite_number(secs) or secs < 0:
                raise ValueError(
                    f"train_seconds must be seconds >= 0 per module class of the set {names}, "
                    f"got {name!r}: {secs!r}"
                )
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
        with np.errstate(over="ignore", invalid="ignore"):
            weights = {n: q_weights(t) for n, t in tables.items()}
        for n, wv in weights.items():
            if not np.isfinite(wv).all():
                raise ValueError(
                    f"Q table of {n!r} holds values too large to weigh (largest magnitude "
                    f"{np.abs(tables[n]).max():g}): their module weights are not finite"
                )
        object.__setattr__(self, "weights", {n: _frozen(w) for n, w in weights.items()})
        object.__setattr__(
            self, "greedy", {n: _frozen(unique_greedy(t)) for n, t in tables.items()}
        )

    def __repr__(self) -> str:
        """One short line (the tables are ``tables[name]``): the classes, size, training
        procedure and seed, what came after training, and the checksum's first digits."""
        classes = ", ".join(
            f"{c.name} ({c.plane}, reward {c.reward:g}, gamma {c.gamma:g})" for c in self.classes
        )
        extra = f", learned W of {', '.join(self.learned_w)}" if self.learned_w else ""
        extra += f", {len(self.history)} history records" if self.history else ""
        return (
            f"ModuleSet(size {self.size}, {self.config.procedure} training, seed "
            f"{self.config.seed}: {classes}{extra}; checksum {self.checksum[:12]})"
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
        if new.name != replaces and new.name in self.names:
            raise ValueError(f"module class {new.name!r} is already in the set")
        if replaces not in self.names:
            raise KeyError(f"no module class {replaces!r}; have {list(self.names)}")

        def source(c: ModuleClass) -> ModuleSet:
            return other if c.name == name else self

        seconds = {
            c.name: source(c).train_seconds[c.name]
            for c in classes
            if c.name in source(c).train_seconds
        }
        return ModuleSet(
            classes=classes,
            tables={c.name: source(c).tables[c.name] for c in classes},
            config=self.config,
            train_seconds=seconds,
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

    def weighted(self, class_weights: Mapping[str, float] | None) -> ModuleSet:
        """A copy whose classes' Q tables (and learned W) are multiplied by their weights.

        Module Combination over the copy is the weighted sum ``sum_i w_class(i) *
        Q_class(i)(s_i, a)`` of Rothkopf & Ballard's modular model (softmax with the
        arbitrator's temperature): the generative model that ``modarb irl`` inverts. Classes
        left out keep weight 1; ``None`` or an empty mapping returns ``self``. A weight is a
        finite number >= 0 (0 silences a class)."""
        cw = check_class_weights(class_weights, self.names)
        if not cw or all(v == 1.0 for v in cw.values()):
            return self
        tables = {n: self.tables[n] * cw.get(n, 1.0) for n in self.names}
        learned = {n: w * cw.get(n, 1.0) for n, w in self.learned_w.items()}
        return self.evolve(tables=tables, learned_w=learned, record={"class_weights": cw})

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

    def save(self, path: str | os.PathLike[str], key: bytes | None = None) -> Path:
        """Write the set to ``path`` atomically (a temporary file, then a rename); with
        ``key`` (bytes, at least :data:`MIN_KEY_BYTES`), signed under it."""
        data = self.to_bytes(key)
        return atomic_write(Path(path), lambda fh: fh.write(data))

    def to_bytes(self, key: bytes | None = None) -> bytes:
        """The bytes of the set's modules file (what :meth:`save` writes)."""
        meta = self.metadata()
        meta["checksum"] = self.checksum
        if key is not None:
            meta["hmac_sha256"] = _signature(_check_key(key), meta["checksum"], self.train_seconds)
        arrays = {f"q/{n}": self.tables[n] for n in self.names}
        arrays.update({f"w/{n}": self.learned_w[n] for n in self.names if n in self.learned_w})
        arrays["meta"] = np.frombuffer(json.dumps(meta, sort_keys=True).encode(), dtype=np.uint8)
        buf = io.BytesIO()
        np.savez(buf, **arrays)  # type: ignore[arg-type]
        return buf.getvalue()


def _checksum(
    meta: dict[str, Any],
    tables: dict[str, np.ndarray],
    names: tuple[str, ...],
    learned_w: dict[str, np.ndarray],
) -> str:
    h = hashlib.sha256()
    body = {k: v for k, v in meta.items() if k not in _UNCHECKED}
    h.update(json.dumps(body, sort_keys=True).encode())
    for n in names:
        h.update(n.encode())
        h.update(np.ascontiguousarray(tables[n], dtype="<f8").tobytes())
    for n in names:
        if n in learned_w:
            h.update(b"w/" + n.encode())
            h.update(np.ascontiguousarray(learned_w[n], dtype="<f8").tobytes())
    return h.hexdigest()


def _signature(key: bytes, checksum: str, train_seconds: dict[str, float]) -> str:
    """HMAC-SHA256 under ``key`` of the checksum (which covers everything but the training
    times) and the training times."""
    body = json.dumps({"checksum": checksum, "train_seconds": train_seconds}, sort_keys=True)
    return hmac.new(key, b"modarb-modules\0" + body.encode(), hashlib.sha256).hexdigest()


def _check_key(key: object) -> bytes:
    if not isinstance(key, bytes) or len(key) < MIN_KEY_BYTES:
        raise ValueError(f"key must be bytes, at least {MIN_KEY_BYTES} of them")
    return key


# --- reading ---------------------------------------------------------------------------

_ZIP_ERRORS = (
    zipfile.BadZipFile,
    zipfile.LargeZipFile,
    OSError,
    EOFError,
    ValueError,
    NotImplementedError,
    RuntimeError,
    struct.error,
    zlib.error,
    OverflowError,
)
"""What :mod:`zipfile` raises on a damaged archive (a flipped byte in a header can make it
seek before the start, ask for an unknown compression method, read short, ...)."""

_NPY_MAGIC = b"\x93NUMPY"
_NPY_HEADER = re.compile(
    r"\{'descr': '(?P<descr>[^']{1,16})', 'fortran_order': (?P<fortran>True|False), "
    r"'shape': \((?P<shape>[0-9, ]{0,64})\), \} *\n"
)
"""The header NumPy writes for a plain array (``numpy.lib.format``), read by a strict
pattern rather than by evaluating it."""
_MAX_NPY_HEADER = 4096


def _fail(where: str, what: str) -> ModulesFileError:
    return ModulesFileError(f"{where} {what}")


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0][:200] if text else type(exc).__name__


def _read_npy(
    zf: zipfile.ZipFile,
    info: zipfile.ZipInfo,
    descr: str,
    shape: tuple[int, ...] | None,
    max_bytes: int,
    where: str,
) -> np.ndarray:
    """Member ``info`` as an array of ``descr`` (``'<f8'`` or ``'|u1'``) and ``shape``
    (``None``: any 1-D shape of at most ``max_bytes`` bytes). The header is checked before
    any data is read, and the member's declared size must be exactly header plus data."""
    label = f"array {info.filename.removesuffix('.npy')!r}"
    if info.flag_bits & 0x1:
        raise _fail(where, f"has an encrypted member {info.filename!r}")
    if info.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED):
        raise _fail(where, f"has {label} with an unsupported compression")
    with zf.open(info) as fh:
        pre = fh.read(12)
        if len(pre) < 10 or pre[:6] != _NPY_MAGIC or pre[6] not in (1, 2, 3):
            raise _fail(where, f"has {label} that is not a NumPy array")
        if pre[6] == 1:
            (hlen,), start = struct.unpack("<H", pre[8:10]), 10
        else:
            (hlen,), start = struct.unpack("<I", pre[8:12]), 12
        if hlen > _MAX_NPY_HEADER:
            raise _fail(where, f"has {label} with an oversized header ({hlen} bytes)")
        head = pre[start:] + fh.read(hlen - (len(pre) - start))
        match = _NPY_HEADER.fullmatch(head.decode("latin-1"))
        if match is None:
            raise _fail(where, f"has {label} with a malformed header")
        found = match["descr"]
        if "O" in found:
            raise _fail(
                where, f"contains a pickled object array ({label}); modarb never unpickles files"
            )
        if found != descr:
            expected = "float64" if descr == "<f8" else "uint8"
            raise _fail(where, f"has {label} of dtype {found!r}, expected {expected} ({descr!r})")
        if match["fortran"] != "False":
            raise _fail(where, f"has {label} in Fortran order")
        dims = match["shape"].replace(" ", "").split(",")
        if len(dims) > 1 and dims[-1] == "":
            dims = dims[:-1]  # NumPy writes a 1-D shape as (n,)
        if not all(d.isdigit() and len(d) <= 18 for d in dims):
            raise _fail(where, f"has {label} with a malformed shape")
        got = tuple(int(d) for d in dims)
        itemsize = np.dtype(descr).itemsize
        if shape is None:
            if len(got) != 1 or got[0] * itemsize > max_bytes:
                raise _fail(
                    where, f"has {label} of shape {got}, expected at most {max_bytes} bytes"
                )
        elif got != shape:
            raise _fail(where, f"has {label} of shape {got}, expected {shape}")
        nbytes = math.prod(got) * itemsize
        if info.file_size != start + hlen + nbytes:
            raise _fail(where, f"has {label} whose size does not match its header")
        data = fh.read(nbytes + 1)  # one more: reaching the end checks the CRC
        if len(data) != nbytes:
            raise _fail(where, f"has {label} that is truncated")
    return np.frombuffer(data, dtype=descr).reshape(got)


def _annotation_types(annotation: object) -> tuple[type, ...] | None:
    """JSON types a dataclass field of this (string) annotation accepts (None: any scalar)."""
    return {
        "str": (str,),
        "float": (int, float),
        "int": (int,),
        "bool": (bool,),
        "int | None": (int, type(None)),
        "float | None": (int, float, type(None)),
        "str | None": (str, type(None)),
    }.get(str(annotation))


def _check_record(data: object, cls: type, what: str, where: str) -> dict[str, Any]:
    """``data`` as the keyword arguments of dataclass ``cls``: a JSON object whose keys are
    fields of ``cls`` and whose values have the fields' types (no bool for a number)."""
    if not isinstance(data, dict):
        raise _fail(where, f"has metadata {what} that is not an object")
    known = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise _fail(where, f"has unknown metadata field(s) {unknown} in {what}")
    for name, value in data.items():
        if str(known[name].type) == "WorldRules":
            # A rule set by its name, or a table of its fields (TrainConfig.rules).
            ok = isinstance(value, str) or (
                isinstance(value, dict)
                and len(value) <= 16
                and all(isinstance(k, str) and _scalar(v) for k, v in value.items())
            )
            if not ok:
                raise _fail(
                    where, f"has metadata {what}.{name} of the wrong type ({_short(value)})"
                )
            continue
        if str(known[name].type) == "tuple[int, ...]":
            # A tuple of integers is stored as a JSON list (TrainConfig.original_episodes).
            ok = (
                isinstance(value, list)
                and len(value) <= 64
                and all(isinstance(v, int) and not isinstance(v, bool) for v in value)
            )
            if not ok:
                raise _fail(
                    where, f"has metadata {what}.{name} of the wrong type ({_short(value)})"
                )
            data = {**data, name: tuple(value)}
            continue
        types = _annotation_types(known[name].type)
        ok = isinstance(value, types) if types is not None else _scalar(value)
        if isinstance(value, bool) and (types is None or bool not in types):
            ok = False
        if not ok:
            raise _fail(where, f"has metadata {what}.{name} of the wrong type ({_short(value)})")
    return data


def _scalar(value: object) -> bool:
    return value is None or isinstance(value, bool | int | float | str)


def _short(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _finite_number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _check_meta(meta: object, where: str) -> dict[str, Any]:
    """Every metadata field checked for presence, type and range (one-line errors)."""
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise _fail(where, "is not a modarb modules file")
    version = meta.get("format_version")
    if isinstance(version, bool) or version != FORMAT_VERSION:
        raise _fail(
            where, f"has format version {version!r}; this modarb reads version {FORMAT_VERSION}"
        )
    unknown = sorted(set(meta) - set(META_FIELDS))
    if unknown:
        raise _fail(where, f"has unknown metadata field(s) {unknown}")
    missing = [k for k in META_REQUIRED if k not in meta]
    if missing:
        raise _fail(where, f"has no metadata field(s) {missing}")
    if not isinstance(meta["modarb_version"], str) or len(meta["modarb_version"]) > 64:
        raise _fail(where, "has metadata modarb_version that is not a short text")
    checksum = meta["checksum"]
    if not isinstance(checksum, str) or not re.fullmatch(r"[0-9a-f]{64}", checksum):
        raise _fail(where, "has a malformed checksum")
    if "hmac_sha256" in meta and (
        not isinstance(meta["hmac_sha256"], str)
        or not re.fullmatch(r"[0-9a-f]{64}", meta["hmac_sha256"])
    ):
        raise _fail(where, "has a malformed signature")
    classes = meta["classes"]
    if not isinstance(classes, list) or not 1 <= len(classes) <= MAX_CLASSES:
        raise _fail(where, f"has metadata classes that are not a list of 1 to {MAX_CLASSES}")
    for i, c in enumerate(classes):
        _check_record(c, ModuleClass, f"classes[{i}]", where)
    _check_record(meta["train"], TrainConfig, "train", where)
    size = meta["size"]
    if isinstance(size, bool) or not isinstance(size, int) or not 2 <= size <= MAX_SIZE:
        raise _fail(where, f"has metadata size {_short(size)}, expected an integer 2 .. {MAX_SIZE}")
    if meta["train"].get("size", 9) != size:
        raise _fail(where, "has metadata size that differs from the training size")
    names = [c.get("name") for c in classes]
    seconds = meta.get("train_seconds", {})
    if not isinstance(seconds, dict) or not all(
        k in names and _finite_number(v) and v >= 0 for k, v in seconds.items()
    ):
        raise _fail(where, "has metadata train_seconds that are not seconds >= 0 per module class")
    history = meta.get("history", [])
    if (
        not isinstance(history, list)
        or len(history) > MAX_HISTORY
        or not all(isinstance(h, dict) for h in history)
    ):
        raise _fail(
            where, f"has metadata history that is not a list of at most {MAX_HISTORY} records"
        )
    learned = meta.get("learned_w", [])
    if (
        not isinstance(learned, list)
        or not all(isinstance(n, str) and n in names for n in learned)
        or len(set(learned)) != len(learned)
    ):
        raise _fail(where, "has metadata learned_w that does not name module classes once each")
    return meta


def _read_archive(source: BinaryIO, where: str, key: bytes | None) -> ModuleSet:
    if source.read(4) != b"PK\x03\x04":
        raise _fail(where, "is not an .npz archive (not a modules file)")
    source.seek(0)
    try:
        with zipfile.ZipFile(source) as zf:
            infos = zf.infolist()
            members = [i.filename for i in infos]
            if len(members) > 2 * MAX_CLASSES + 1 or len(set(members)) != len(members):
                raise _fail(where, "has too many or repeated members")
            by_name = {i.filename: i for i in infos}
            if "meta.npy" not in by_name:
                raise _fail(where, "is not a modarb modules file (no metadata)")
            raw = _read_npy(zf, by_name["meta.npy"], "|u1", None, MAX_META_BYTES, where)
            try:
                parsed = json.loads(raw.tobytes().decode("utf-8"))
            except (UnicodeDecodeError, ValueError, RecursionError):
                raise _fail(where, "has metadata that is not JSON (or nested too deeply)") from None
            meta = _check_meta(parsed, where)
            names = tuple(c["name"] for c in meta["classes"])
            if len(set(names)) != len(names):
                raise _fail(where, f"has repeated module class names {list(names)}")
            rows = n_states(meta["size"])
            wanted = {f"q/{n}.npy": (rows, N_ACTIONS) for n in names}
            wanted.update({f"w/{n}.npy": (rows,) for n in meta.get("learned_w", [])})
            unknown = sorted(set(members) - set(wanted) - {"meta.npy"})
            if unknown:
                raise _fail(where, f"has member(s) its metadata does not name: {unknown[:5]}")
            missing = sorted(set(wanted) - set(members))
            if missing:
                raise _fail(where, f"lacks the member(s) its metadata names: {missing[:5]}")
            total = sum(by_name[m].file_size for m in members)
            if total > MAX_UNCOMPRESSED_BYTES:
                raise _fail(
                    where,
                    f"holds {total:,} bytes uncompressed, more than {MAX_UNCOMPRESSED_BYTES:,}",
                )
            arrays = {
                m.removesuffix(".npy"): _read_npy(zf, by_name[m], "<f8", shape, 0, where)
                for m, shape in wanted.items()
            }
    except ModulesFileError:
        raise
    except _ZIP_ERRORS as exc:
        raise _fail(where, f"is truncated or damaged ({_first_line(exc)})") from None
    return _assemble(meta, arrays, names, where, key)


def _assemble(
    meta: dict[str, Any],
    arrays: dict[str, np.ndarray],
    names: tuple[str, ...],
    where: str,
    key: bytes | None,
) -> ModuleSet:
    tables = {n: arrays[f"q/{n}"] for n in names}
    learned_w = {n: arrays[f"w/{n}"] for n in meta.get("learned_w", [])}
    if _checksum(meta, tables, names, learned_w) != meta["checksum"]:
        raise _fail(
            where,
            "fails its checksum: it was damaged, or changed after it was written (the "
            "checksum detects accidents; only a signed file detects a deliberate change)",
        )
    train_seconds = {k: float(v) for k, v in meta.get("train_seconds", {}).items()}
    if key is not None:
        sig = meta.get("hmac_sha256")
        if sig is None:
            raise _fail(where, "is not signed, and a key was given; refusing it")
        if not hmac.compare_digest(sig, _signature(key, meta["checksum"], train_seconds)):
            raise _fail(where, "is not signed with this key; refusing it")
    try:
        return ModuleSet(
            classes=tuple(ModuleClass.from_dict(d) for d in meta["classes"]),
            tables=tables,
            config=TrainConfig(**meta["train"]),
            train_seconds=train_seconds,
            learned_w=learned_w,
            history=tuple(meta.get("history", [])),
        )
    except (TypeError, ValueError) as exc:
        raise _fail(where, f"has inconsistent metadata ({_first_line(exc)})") from None


def load_modules(path: str | os.PathLike[str], key: bytes | None = None) -> ModuleSet:
    """Read a modules file written by :meth:`ModuleSet.save` (never unpickles anything).

    Only the members the metadata names are read, each after its header's dtype and shape
    are checked, within :data:`MAX_UNCOMPRESSED_BYTES`; every metadata field is checked for
    type and range. With ``key``, the file must carry a signature made with that key
    (:meth:`ModuleSet.save` with ``key``). Anything else is a :class:`ModulesFileError`.
    """
    p = Path(path)
    where = f"modules file {str(p)!r}"
    if key is not None:
        key = _check_key(key)
    if not p.exists():
        raise _fail(where, "does not exist")
    if not p.is_file():
        raise _fail(where, "is not a file")
    try:
        with open(p, "rb") as fh:
            return _read_archive(fh, where, key)
    except OSError as exc:
        raise _fail(where, f"cannot be read ({exc.strerror or _first_line(exc)})") from None


def modules_from_bytes(
    data: bytes, where: str = "modules data", key: bytes | None = None
) -> ModuleSet:
    """The set whose modules file holds ``data`` (:meth:`ModuleSet.to_bytes`), read with
    every check of :func:`load_modules`."""
    if not isinstance(data, bytes | bytearray | memoryview):
        raise ModulesFileError(f"{where} must be bytes, got {type(data).__name__}")
    return _read_archive(io.BytesIO(bytes(data)), where, None if key is None else _check_key(key))
