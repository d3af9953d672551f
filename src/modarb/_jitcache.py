"""Where numba caches modarb's compiled core, keyed by the code that is compiled.

numba's on-disk cache checks the file that defines a function, not the files of the
functions it inlines: after an edit to, say, ``domain/rules.py``, a cached engine in
``engine/rollout.py`` would still run the old rules. modarb therefore keeps its cache in a
folder named after :func:`code_fingerprint`, a hash of the source of every compiled
subpackage, so a changed rule can never meet a stale compiled caller. The folder lives under
``$NUMBA_CACHE_DIR`` when that is set, else under ``$XDG_CACHE_HOME/modarb`` (``~/.cache``).
Only modarb's own functions are affected: numba's setting is restored after they are
declared.

While numba compiles one of modarb's functions, Python's cyclic garbage collector runs less
often (:func:`collect_less_while_compiling`): the compiler makes millions of short-lived
objects, and each full collection traverses every object of the process.
"""

from __future__ import annotations

import gc
import hashlib
import os
import sys
from functools import cache
from pathlib import Path

COMPILED_PACKAGES = ("domain", "modules", "arbitration", "engine", "exact")
"""Subpackages of modarb whose code is compiled: every one is fingerprinted, and
``modarb/__init__.py`` declares every compiled function of them under the keyed cache,
whatever a program imports first."""


@cache
def source_fingerprint(*packages: str) -> str:
    """SHA-256 over the source of modarb's subpackages ``packages`` (paths and contents)."""
    root = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for pkg in packages:
        for path in sorted((root / pkg).rglob("*.py")):
            h.update(path.relative_to(root).as_posix().encode())
            h.update(path.read_bytes())
    return h.hexdigest()


def code_fingerprint() -> str:
    """SHA-256 over the source of :data:`COMPILED_PACKAGES` (paths and contents)."""
    return source_fingerprint(*COMPILED_PACKAGES)


def cache_dir() -> Path:
    """The cache folder for this code, numba and Python."""
    import numba

    base = os.environ.get("NUMBA_CACHE_DIR")
    if base:
        root = Path(base)
    else:
        root = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "modarb"
    tag = (
        f"{code_fingerprint()[:16]}-numba{numba.__version__}-py{sys.version_info[0]}"
        f"{sys.version_info[1]}"
    )
    return root / tag


def use_code_keyed_cache() -> tuple[str, str]:
    """Point numba's cache at :func:`cache_dir` and return the previous setting, to be given
    back to :func:`restore` once modarb's compiled functions are declared. When the folder
    cannot be created, numba's own default is kept."""
    import numba.core.config as config

    previous = (config.CACHE_DIR, os.environ.get("NUMBA_CACHE_DIR", ""))  # type: ignore[attr-defined]
    path = cache_dir()
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError:
        return previous  # e.g. a read-only home: numba then caches beside the sources
    if os.access(path, os.W_OK):
        config.CACHE_DIR = str(path)  # type: ignore[attr-defined]
    return previous


def restore(previous: tuple[str, str]) -> None:
    import numba.core.config as config

    config.CACHE_DIR = previous[0]  # type: ignore[attr-defined]


COMPILE_GC_THRESHOLD = (5_000, 10, 1_000)
"""Python's garbage-collector thresholds while numba compiles a modarb function (the
default is ``(700, 10, 10)``): young collections a seventh as often and almost no full ones,
which traverse every object of the process (numba's and LLVM's included). A cold compile of
the engine and its leaves spent 1.8 s of about 21 CPU-s in full collections before, 0.06 s
after (docs/performance-log.md, round 7)."""


class CollectLess:
    """While numba compiles a function of ``modarb`` (with the compiles nested in it), the
    garbage collector's thresholds are :data:`COMPILE_GC_THRESHOLD`; the thresholds found
    before are restored when it ends. Fed numba's ``"numba:compile"`` events, which are sent
    only when a function is compiled, not when it is loaded from the cache; numba compiles
    under one lock, so the events of one process never interleave."""

    def __init__(self) -> None:
        self.depth = 0
        self.saved: tuple[int, int, int] | None = None

    def on_start(self, event) -> None:
        if self.depth == 0:
            dispatcher = (event.data or {}).get("dispatcher")
            module = getattr(getattr(dispatcher, "py_func", None), "__module__", None) or ""
            if not module.startswith("modarb."):
                return  # someone else's function: their process, their settings
            self.saved = gc.get_threshold()
            gc.set_threshold(
                *(max(a, b) for a, b in zip(self.saved, COMPILE_GC_THRESHOLD, strict=True))
            )
        self.depth += 1

    def on_end(self, event) -> None:
        if self.depth == 0:
            return
        self.depth -= 1
        if self.depth == 0 and self.saved is not None:
            gc.set_threshold(*self.saved)
            self.saved = None


_REGISTERED: list[CollectLess] = []


def collect_less_while_compiling() -> CollectLess:
    """Register a :class:`CollectLess` for numba's compile events, once per process
    (``modarb/__init__.py`` does); returns it."""
    if not _REGISTERED:
        from numba.core import event

        class Listener(CollectLess, event.Listener):
            pass

        _REGISTERED.append(Listener())
        event.register("numba:compile", _REGISTERED[0])
    return _REGISTERED[0]
