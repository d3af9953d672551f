"""Plugins: modules that register user arbitrators, imported by name or from a ``.py`` file
(``modarb sweep --plugin``), and what a worker process must import to know them
(re-exported by :mod:`modarb.arbitration`)."""

from __future__ import annotations

import importlib
import importlib.util
import sys
from collections.abc import Callable, Iterable

from modarb.arbitration.registry import ARBITRATORS, get_arbitrator

_PLUGIN_FILES: dict[str, str] = {}
"""Module name -> absolute path of each plugin loaded from a ``.py`` file."""


def _check_spec(spec: object) -> str:
    if not isinstance(spec, str) or not spec.strip():
        raise ValueError(f"plugin must be a module name ('mypkg.arbs') or a .py file, got {spec!r}")
    return spec.strip()


def plugin_loaded(spec: str) -> bool:
    """Whether the plugin ``spec`` (as :func:`load_plugin` takes it) is imported already;
    imports nothing."""
    from pathlib import Path

    spec = _check_spec(spec)
    if not spec.endswith(".py"):
        return spec in sys.modules
    path = Path(spec).resolve()
    for m in list(sys.modules.values()):
        f = getattr(m, "__file__", None)
        if f and Path(f).resolve() == path:
            return True
    return False


def load_plugin(spec: str, log: Callable[[str], None] | None = None) -> None:
    """Import one plugin: a module name (``"mypkg.arbs"``, importable from ``sys.path``) or
    the path of a ``.py`` file (imported as a module named after the file). Importing it
    runs its :func:`~modarb.arbitration.registry.register` calls. ``ValueError`` if it cannot be imported. ``log``
    receives a line naming what is about to be imported (nothing for a plugin imported
    already)."""
    from pathlib import Path

    spec = _check_spec(spec)
    if plugin_loaded(spec):
        return  # imported already (under this or another name)
    if not spec.endswith(".py"):
        try:  # found first, so that the line names its file (a dotted name's parents load)
            found = importlib.util.find_spec(spec)
        except (ImportError, ValueError) as exc:
            raise ValueError(f"plugin: cannot import {spec!r} ({exc})") from None
        if found is None:
            raise ValueError(f"plugin: cannot import {spec!r} (no module named {spec!r})")
        if log is not None:
            where = f" from {found.origin!r}" if found.origin else ""
            log(f"plugins: importing module {spec!r}{where} (its code runs)")
        try:
            importlib.import_module(spec)
        except ImportError as exc:
            raise ValueError(f"plugin: cannot import {spec!r} ({exc})") from None
        return
    path = Path(spec).resolve()
    name = path.stem
    if not path.is_file():
        raise ValueError(f"plugin: no file {spec!r}")
    if name in sys.modules:
        raise ValueError(f"plugin: a module named {name!r} is loaded already; rename {spec!r}")
    loader = importlib.util.spec_from_file_location(name, path)
    if loader is None or loader.loader is None:
        raise ValueError(f"plugin: cannot import {spec!r}")
    module = importlib.util.module_from_spec(loader)
    if log is not None:
        log(f"plugins: importing {str(path)!r} (its code runs)")
    sys.modules[name] = module
    _PLUGIN_FILES[name] = str(path)
    try:
        loader.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise


def load_plugins(specs: Iterable[str], log: Callable[[str], None] | None = None) -> list[str]:
    """:func:`load_plugin` each of ``specs`` (``log`` as there); returns the names of the
    arbitrators they registered."""
    before = set(ARBITRATORS)
    for spec in specs:
        load_plugin(spec, log)
    return [n for n in ARBITRATORS if n not in before]


def plugin_modules(names: Iterable[str]) -> tuple[str, ...]:
    """What a worker process must :func:`load_plugin` to know the user arbitrators among
    ``names``: the module (or ``.py`` file) that registered each, in first-use order.
    ``ValueError`` for one registered in ``__main__`` (a script or notebook), which no other
    process can import."""
    out: list[str] = []
    for n in names:
        mod = get_arbitrator(n).module
        if mod is None:
            continue
        if mod == "__main__":
            raise ValueError(
                f"arbitrator {n!r} was registered in __main__ (a script or notebook), which "
                f"worker processes cannot import: register it in a module or .py file and "
                f"pass that as a plugin, or run in this process (workers=1)"
            )
        mod = _PLUGIN_FILES.get(mod, mod)
        if mod not in out:
            out.append(mod)
    return tuple(out)
