"""The docstrings of a dataclass's fields, which become the CLI's help texts."""

from __future__ import annotations

import ast
import functools
import inspect
import itertools
import re
import textwrap

_ROLE = re.compile(r":[a-z]+:`~?(?:[\w.]*\.)?(\w+)`")
"""A Sphinx cross-reference (``:data:`~pkg.NAME```), shown in a help text as ``NAME``."""


def field_docs(cls: type) -> dict[str, str]:
    """Each field of dataclass ``cls`` with the string literal that follows it in the class
    body, as one line with Sphinx cross-references as plain names (``{}`` when the source
    cannot be read)."""
    return dict(_read(cls))


@functools.cache
def _read(cls: type) -> dict[str, str]:
    """:func:`field_docs`, read once per class (the CLI asks for every option's help)."""
    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    except (OSError, TypeError):
        return {}
    docs: dict[str, str] = {}
    body = tree.body[0].body if tree.body and isinstance(tree.body[0], ast.ClassDef) else []
    for a, b in itertools.pairwise(body):
        if (
            isinstance(a, ast.AnnAssign)
            and isinstance(a.target, ast.Name)
            and isinstance(b, ast.Expr)
            and isinstance(b.value, ast.Constant)
            and isinstance(b.value.value, str)
        ):
            docs[a.target.id] = _ROLE.sub(r"\1", " ".join(b.value.value.split()))
    return docs
