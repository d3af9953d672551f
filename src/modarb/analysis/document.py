"""A small document model, rendered twice: Markdown with linked figures and one
self-contained HTML page with the figures inline.

Every report of modarb (a run's, the overview of ``modarb reproduce``, the optimal-gap
study's) is a list of blocks: :class:`Heading`, :class:`Para`, :class:`Table` (text cells) and
:class:`Image` (a PNG file and its caption). :func:`to_markdown` links images relative to the
Markdown file's folder; :func:`to_html` embeds them as base64 PNG; :func:`write` writes both
atomically.
"""

from __future__ import annotations

import base64
import html
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from modarb._atomic import atomic_write


@dataclass(frozen=True)
class Heading:
    """A heading; ``level`` 1 is the title."""

    level: int
    text: str


@dataclass(frozen=True)
class Para:
    """A paragraph of plain text (Markdown inline marks pass through to report.md)."""

    text: str


@dataclass(frozen=True)
class Table:
    """A table of text cells; every row has as many cells as ``header``."""

    header: list[str]
    rows: list[list[str]]


@dataclass(frozen=True)
class Image:
    """A PNG figure on disk and its caption."""

    path: Path
    caption: str


@dataclass(frozen=True)
class Gallery:
    """Small figures side by side, each a link to another report: ``(image, caption,
    report)`` with ``report`` a Markdown file (the HTML page links its ``.html`` twin).
    Unlike :class:`Image`, the figures are linked by relative path, not embedded: they
    belong to the reports they stand for (and may be drawn after this page is written)."""

    items: list[tuple[Path, str, Path]]


Block = Heading | Para | Table | Image | Gallery

CSS = (
    "body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;"
    "line-height:1.45;color:#222}table{border-collapse:collapse;margin:0.6em 0 1.2em}"
    "td,th{border:1px solid #bbb;padding:3px 8px;font-size:0.9em;vertical-align:top}"
    "th{background:#eee}img{max-width:100%}figure{margin:1em 0}code{background:#f3f3f3}"
    "figcaption{font-style:italic;font-size:0.9em}"
    ".thumb{display:inline-block;width:320px;margin:0 1em 1em 0;vertical-align:top}"
    ".thumb img{width:100%;border:1px solid #bbb}"
)


def _md_cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def to_markdown(blocks: Sequence[Block], base: Path) -> str:
    """Markdown of ``blocks``; image links are relative to the folder ``base``."""
    out: list[str] = []
    for b in blocks:
        if isinstance(b, Heading):
            out.append(f"{'#' * b.level} {b.text}")
        elif isinstance(b, Para):
            out.append(b.text)
        elif isinstance(b, Table):
            out.append("| " + " | ".join(_md_cell(h) for h in b.header) + " |")
            out.append("|" + "|".join("---" for _ in b.header) + "|")
            out.extend("| " + " | ".join(_md_cell(c) for c in row) + " |" for row in b.rows)
        elif isinstance(b, Image):
            rel = os.path.relpath(b.path, base)
            out.append(f"![{b.caption}]({rel})\n\n*{b.caption}*")
        elif isinstance(b, Gallery):
            out.extend(
                f"[![{caption}]({_rel(img, base)})]({_rel(report, base)})\n\n"
                f"[{caption}]({_rel(report, base)})\n"
                for img, caption, report in b.items
            )
        out.append("")
    return "\n".join(out)


_CODE = re.compile(r"`([^`]+)`")
_STRONG = re.compile(r"\*\*([^*]+)\*\*")


def inline_html(text: str) -> str:
    """``text`` escaped for HTML, with its Markdown inline marks as HTML (`` `code` `` as
    ``<code>``, ``**bold**`` as ``<strong>``), so that no mark shows literally on the page."""
    out = _CODE.sub(r"<code>\1</code>", html.escape(text))
    return _STRONG.sub(r"<strong>\1</strong>", out)


def _rel(path: Path, base: Path) -> str:
    return Path(os.path.relpath(path, base)).as_posix()


def to_html(blocks: Sequence[Block], title: str, base: Path | None = None) -> str:
    """One HTML page of ``blocks``, titled ``title``: images inline, so that the page is
    self-contained, except a :class:`Gallery`'s, linked relative to the folder ``base``
    (required with a gallery) with its reports."""
    out = [
        "<!DOCTYPE html>",
        "<html><head><meta charset='utf-8'>",
        f"<title>{html.escape(title)}</title><style>{CSS}</style></head><body>",
    ]
    for b in blocks:
        if isinstance(b, Heading):
            out.append(f"<h{b.level}>{inline_html(b.text)}</h{b.level}>")
        elif isinstance(b, Para):
            out.append(f"<p>{inline_html(b.text)}</p>")
        elif isinstance(b, Table):
            out.append(
                "<table><tr>" + "".join(f"<th>{inline_html(h)}</th>" for h in b.header) + "</tr>"
            )
            out.extend(
                "<tr>" + "".join(f"<td>{inline_html(c)}</td>" for c in row) + "</tr>"
                for row in b.rows
            )
            out.append("</table>")
        elif isinstance(b, Image):
            data = base64.b64encode(b.path.read_bytes()).decode("ascii")
            out.append(
                f"<figure><img alt='{html.escape(b.caption, quote=True)}' "
                f"src='data:image/png;base64,{data}'><figcaption>"
                f"{inline_html(b.caption)}</figcaption></figure>"
            )
        elif isinstance(b, Gallery):
            if base is None:
                raise ValueError("a gallery's links need the page's folder (base)")
            for img, caption, report in b.items:
                href = html.escape(_rel(report.with_suffix(".html"), base), quote=True)
                out.append(
                    f"<a class='thumb' href='{href}'><figure><img alt='"
                    f"{html.escape(caption, quote=True)}' src='"
                    f"{html.escape(_rel(img, base), quote=True)}'><figcaption>"
                    f"{inline_html(caption)}</figcaption></figure></a>"
                )
    out.append("</body></html>")
    return "\n".join(out) + "\n"


def write(
    folder: str | os.PathLike[str], blocks: Sequence[Block], title: str, name: str = "report"
) -> tuple[Path, Path]:
    """Write ``name.md`` and ``name.html`` of ``blocks`` into ``folder`` (atomically, the
    HTML first); returns both paths."""
    folder = Path(folder)
    md = to_markdown(blocks, folder)
    page = to_html(blocks, title, folder)
    html_path = atomic_write(folder / f"{name}.html", lambda fh: fh.write(page.encode("utf-8")))
    md_path = atomic_write(folder / f"{name}.md", lambda fh: fh.write(md.encode("utf-8")))
    return md_path, html_path


__all__ = [
    "CSS",
    "Block",
    "Gallery",
    "Heading",
    "Image",
    "Para",
    "Table",
    "inline_html",
    "to_html",
    "to_markdown",
    "write",
]
