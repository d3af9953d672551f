"""One way to name a frozen dataclass of rules: a registered name, an instance, or a mapping
of its fields on top of a registered base (``{"base": "original", "tie": "uniform"}``)."""

from __future__ import annotations

from dataclasses import fields
from typing import Any, TypeVar

T = TypeVar("T")


def named_value(value: object, registry: dict[str, T], cls: type[T], field: str) -> T:
    """``value`` as a ``cls``: a name of ``registry``, a ``cls``, or a mapping of ``cls``'s
    fields with an optional ``"base"`` name (default ``"standard"``); else ``ValueError``
    naming ``field`` and the choices. Lists in a mapping become tuples, and a dict given for
    a tuple field becomes its items (JSON and TOML have neither tuples nor pairs)."""
    if isinstance(value, cls):
        return value
    if isinstance(value, str):
        if value not in registry:
            raise ValueError(f"{field} must be one of {', '.join(registry)}; got {value!r}")
        return registry[value]
    if isinstance(value, dict):
        d: dict[str, Any] = dict(value)
        base = named_value(d.pop("base", "standard"), registry, cls, field)
        known = {f.name for f in fields(cls)}  # type: ignore[arg-type]
        unknown = set(d) - known
        if unknown:
            raise ValueError(
                f"{field} has unknown fields {sorted(unknown)}; allowed: {sorted(known)}"
            )
        for k, v in d.items():
            if isinstance(v, list):
                d[k] = tuple(v)
            elif isinstance(v, dict) and isinstance(getattr(base, k), tuple):
                d[k] = tuple(v.items())
        current = {f.name: getattr(base, f.name) for f in fields(cls)}  # type: ignore[arg-type]
        return cls(**{**current, **d})
    raise ValueError(
        f"{field} must be one of {', '.join(registry)} or a {cls.__name__}, got {value!r}"
    )
