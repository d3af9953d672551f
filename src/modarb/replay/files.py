"""Where a replay's files go, and writing them: a folder (one file per format) or files named
by their suffix."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from modarb.replay.page import write_html
from modarb.replay.record import Episode
from modarb.replay.video import FORMATS, check_formats, write_gif, write_mp4

DEFAULT_FORMATS = ("gif", "html")
"""Formats written into a folder when none are named (MP4 needs the ``video`` extra)."""
WRITERS = {"gif": write_gif, "mp4": write_mp4, "html": write_html}
FILE_LIKE = {
    "apng": "gif", "avi": "mp4", "htm": "html", "jpeg": "gif", "jpg": "gif", "mkv": "mp4",
    "mov": "mp4", "pdf": "html", "png": "gif", "svg": "html", "webm": "mp4", "webp": "gif",
}  # fmt: skip
"""Suffixes that name a file, not a folder, but no replay format: ``out`` ending in one is
refused (rather than made a folder of that name), with the nearest format suggested."""


def file_stem(arbitrator: str, seed: int) -> str:
    """The name of a replay's files in a folder, without the suffix."""
    return f"replay-{arbitrator}-seed{seed}"


def plan_outputs(
    out: Sequence[str | os.PathLike[str]],
    formats: Sequence[str] | None,
    stem: str,
) -> dict[str, Path]:
    """The file to write per format.

    ``out`` is one folder, whose files are ``<stem>.<format>`` for each of ``formats``
    (default :data:`DEFAULT_FORMATS`), or one or more files each ending in ``.gif``, ``.mp4``
    or ``.html``, which name the formats themselves (``formats`` must then be ``None``).
    ``ValueError`` (field ``out`` or ``formats``) for anything else, and
    :class:`~modarb.replay.video.MissingExtraError` when MP4 is asked without the ``video``
    extra; both before anything is written.
    """
    paths = [Path(p) for p in out]
    if not paths:
        raise ValueError("out must name a folder or at least one .gif, .mp4 or .html file")
    for p in paths:
        near = FILE_LIKE.get(p.suffix.lower().lstrip("."))
        if near is not None:
            raise ValueError(
                f"out {p}: {p.suffix} is not a replay format; name files ending in .gif, .mp4 "
                f"or .html (e.g. {p.with_suffix('.' + near).name}), or a folder"
            )
    suffixed = [p.suffix.lower().lstrip(".") in FORMATS for p in paths]
    if len(paths) == 1 and not suffixed[0]:
        folder = paths[0]
        if folder.exists() and not folder.is_dir():
            raise ValueError(
                f"out {folder} is a file without a .gif, .mp4 or .html suffix; name a folder "
                f"or files ending in one of those"
            )
        chosen = check_formats(DEFAULT_FORMATS if formats is None else formats)
        return {f: folder / f"{stem}.{f}" for f in chosen}
    if not all(suffixed):
        bad = next(p for p, ok in zip(paths, suffixed, strict=True) if not ok)
        raise ValueError(
            f"out {bad}: several outputs must all be files ending in .gif, .mp4 or .html"
        )
    if formats is not None:
        raise ValueError(
            "formats applies only when out is a folder; the files' suffixes name their formats"
        )
    plan: dict[str, Path] = {}
    for p in paths:
        f = p.suffix.lower().lstrip(".")
        if f in plan:
            raise ValueError(f"out names two .{f} files ({plan[f]}, {p}); give one per format")
        if p.is_dir():
            raise ValueError(f"out {p} is a folder; give a file name ending in .{f}")
        plan[f] = p
    check_formats(plan)
    return plan


def write_replay(ep: Episode, plan: dict[str, Path]) -> list[Path]:
    """Write ``ep`` in every format of ``plan`` (from :func:`plan_outputs`), each file
    atomically; the paths written, in ``plan``'s order."""
    return [WRITERS[f](ep, path) for f, path in plan.items()]
