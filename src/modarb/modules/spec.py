"""Module classes from a spec file: a TOML file of ``[[class]]`` tables and one ``[train]``
table, read by ``modarb train --classes FILE`` (docs/modules.md, "Classes from a spec file").

A ``[[class]]`` table holds the fields of :class:`~modarb.modules.classes.ModuleClass`
(``name``, ``reward``, ``gamma``, ``plane``, ``contact``, ``terminal``, ``motion``,
``p_chase``, ``vision``); ``[train]`` the fields of
:class:`~modarb.modules.config.TrainConfig` (``procedure``, ``size``, ``episodes``,
``lambda``, ``max_episode_steps``, ``schedule``, ``seed``, ``original_episodes``,
``rules``), which apply to every class of the file, as a modules file records one training
config. Missing fields take their defaults. The thesis's and the original experiment's
classes are shipped in this format (:data:`BUILTIN_SPECS`); :func:`spec_toml` writes one.
"""

from __future__ import annotations

import dataclasses
import math
import textwrap
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from modarb._fielddocs import field_docs
from modarb.modules.classes import ModuleClass
from modarb.modules.config import ORIGINAL_SIZE, TrainConfig

SPEC_DIR = Path(__file__).parent / "specs"
BUILTIN_SPECS = ("thesis", "original")
"""Names of the shipped spec files (``specs/NAME.toml``): the thesis's classes with the
standard trainer, and the original experiment's classes with its procedure."""

_TRAIN_KEYS = {"lambda": "lam"}
"""Spec keys of the ``[train]`` table whose TrainConfig field has another name."""
_KINDS = {
    "str": (str,),
    "float": (int, float),
    "int": (int,),
    "bool": (bool,),
    "int | None": (int,),
    "tuple[int, ...]": (list,),
    "WorldRules": (str, dict),
}


@dataclass(frozen=True)
class ClassSpec:
    """What a spec file defines: the classes to train and how to train them."""

    classes: tuple[ModuleClass, ...]
    config: TrainConfig
    train_fields: tuple[str, ...] = ()
    """TrainConfig fields the file set (the others took their defaults)."""


def spec_path(name_or_path: str | Path) -> Path:
    """The file of a built-in spec name (:data:`BUILTIN_SPECS`), else the path itself."""
    if str(name_or_path) in BUILTIN_SPECS:
        return SPEC_DIR / f"{name_or_path}.toml"
    return Path(name_or_path)


def read_spec(path: str | Path) -> ClassSpec:
    """Read a spec file (or a built-in spec's name); a one-line ``ValueError`` naming the
    file, the table and the field on anything it does not allow."""
    p = spec_path(path)
    where = f"classes file {str(p)!r}"
    try:
        data = tomllib.loads(p.read_text())
    except OSError as exc:
        raise ValueError(f"{where}: cannot read it ({exc.strerror})") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{where}: not valid TOML ({exc})") from None
    return spec_from_dict(data, where)


def spec_from_dict(data: dict[str, Any], where: str = "classes spec") -> ClassSpec:
    """:func:`read_spec` of data already parsed."""
    unknown = sorted(set(data) - {"class", "train"})
    if unknown:
        raise ValueError(
            f"{where}: unknown table(s) or key(s) {', '.join(unknown)}; allowed: "
            "[[class]] tables and one [train] table"
        )
    tables = data.get("class")
    if not isinstance(tables, list) or not tables or not all(isinstance(t, dict) for t in tables):
        raise ValueError(f"{where}: needs one or more [[class]] tables")
    classes = tuple(
        _build(ModuleClass, t, f"{where}: [[class]] {i + 1}", {}) for i, t in enumerate(tables)
    )
    names = [c.name for c in classes]
    if len(set(names)) != len(names):
        raise ValueError(f"{where}: class names must be unique, got {names}")
    train = data.get("train", {})
    if not isinstance(train, dict):
        raise ValueError(f"{where}: train must be a table ([train])")
    fields = dict(train)
    if fields.get("procedure") == "original" and "size" not in fields:
        fields["size"] = ORIGINAL_SIZE  # the original procedure's own table size
    config = _build(TrainConfig, fields, f"{where}: [train]", _TRAIN_KEYS)
    from modarb.modules.training import check_class

    for c in classes:
        try:
            check_class(c, config)
        except ValueError as exc:
            raise ValueError(f"{where}: {exc}") from None
    set_fields = tuple(_TRAIN_KEYS.get(k, k) for k in train)
    return ClassSpec(classes=classes, config=config, train_fields=set_fields)


def _build(cls: type, table: dict[str, Any], where: str, renamed: dict[str, str]) -> Any:
    """Dataclass ``cls`` from a TOML table whose keys are its fields (``renamed``: spec key
    to field), each value checked for its field's type before the class checks its range."""
    key_of = {field: key for key, field in renamed.items()}
    known = {key_of.get(f.name, f.name): f for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(table) - set(known))
    if unknown:
        raise ValueError(
            f"{where}: unknown field(s) {', '.join(unknown)}; allowed: {', '.join(known)}"
        )
    required = [
        key
        for key, f in known.items()
        if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
    ]
    missing = [key for key in required if key not in table]
    if missing:
        raise ValueError(
            f"{where}: needs {', '.join(missing)} (required: {', '.join(required)}; the other "
            "fields take their defaults)"
        )
    kwargs = {}
    for key, value in table.items():
        f = known[key]
        kinds = _KINDS.get(str(f.type), ())
        ok = isinstance(value, kinds) and not (isinstance(value, bool) and bool not in kinds)
        if isinstance(value, float) and not math.isfinite(value):
            ok = False
        if not ok:
            raise ValueError(f"{where}: {key} must be {_kind_text(str(f.type))}, got {value!r}")
        kwargs[f.name] = tuple(value) if isinstance(value, list) else value
    try:
        return cls(**kwargs)
    except ValueError as exc:
        text = str(exc)
        for key, field in renamed.items():
            for said in (f"{field} ({key}) ", f"{field} "):
                if text.startswith(said):
                    text = f"{key} {text[len(said) :]}"
                    break
        raise ValueError(f"{where}: {text}") from None


def _kind_text(annotation: str) -> str:
    return {
        "str": "a string",
        "float": "a finite number",
        "int": "an integer",
        "bool": "true or false",
        "int | None": "an integer (leave it out for none)",
        "tuple[int, ...]": "an array of integers",
        "WorldRules": "a rule set's name ('standard', 'original') or a table of its fields",
    }.get(annotation, annotation)


def _toml(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {_toml(x)}" for k, x in v.items()) + "}"
    return repr(v)


def spec_toml(classes: tuple[ModuleClass, ...], config: TrainConfig, title: str = "") -> str:
    """A spec file that :func:`read_spec` reads back to ``classes`` and ``config``, each
    field with its docstring as a comment."""
    class_docs, train_docs = field_docs(ModuleClass), field_docs(TrainConfig)
    key_of = {field: key for key, field in _TRAIN_KEYS.items()}
    lines = [f"# {title or 'Module classes'}: modarb train --classes FILE", ""]
    lines.append("[train]")
    for field, value in {"procedure": config.procedure, **config.to_dict()}.items():
        lines += _commented(key_of.get(field, field), value, train_docs.get(field, ""))
    for i, c in enumerate(classes):  # the fields' comments once, on the first class
        lines += ["", "[[class]]"]
        for field, value in c.to_dict().items():
            lines += _commented(field, value, class_docs.get(field, "") if i == 0 else "")
    return "\n".join(lines) + "\n"


def _commented(key: str, value: Any, doc: str) -> list[str]:
    comment = textwrap.wrap(doc.replace("``", ""), 88, initial_indent="# ", subsequent_indent="# ")
    return [*comment, f"{key} = {_toml(value)}"]


__all__ = ["BUILTIN_SPECS", "ClassSpec", "read_spec", "spec_from_dict", "spec_path", "spec_toml"]
