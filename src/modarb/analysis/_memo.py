"""Values derived from a trials table, computed once per table object.

A :class:`pyarrow.Table` never changes, so whatever is computed from one (its summary, its
paired keys, the claims tested on it) holds for as long as the table lives. The report, the
figures and ``modarb reproduce`` read the same run many times over; :func:`derived` lets them
share the work without passing results around. An entry goes when its table does.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable, Hashable
from typing import Any, TypeVar

T = TypeVar("T")

_DERIVED: dict[int, tuple[weakref.ref, dict[Hashable, Any]]] = {}


def _forget(ref: weakref.ref, key: int) -> None:
    entry = _DERIVED.get(key)
    if entry is not None and entry[0] is ref:
        del _DERIVED[key]


def derived(table: Any, key: Hashable, compute: Callable[[], T]) -> T:
    """``compute()``, computed once for ``table`` (by identity) and ``key``. ``table`` must
    be immutable (a pyarrow Table) and ``compute`` a function of it and ``key`` alone."""
    tid = id(table)
    entry = _DERIVED.get(tid)
    if entry is None or entry[0]() is not table:
        entry = (weakref.ref(table, lambda r, tid=tid: _forget(r, tid)), {})
        _DERIVED[tid] = entry
    values = entry[1]
    if key not in values:
        values[key] = compute()
    return values[key]
