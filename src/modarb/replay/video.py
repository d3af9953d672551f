"""An episode as an animated GIF (Pillow) or an MP4 video (imageio with ffmpeg, the ``video``
extra): one frame per step, each with the step, the reward so far and the action taken.

A frame is the env's ``rgb_array`` render, enlarged by a whole factor (nearest neighbour, so
cells stay sharp) to at least :data:`MIN_SIDE` pixels, under a two-line caption. The cell of
the instance that decided alone (:attr:`~modarb.arbitration.agent.Explanation.decider`) is
outlined in green and an arrow from the agent shows the action, as on the HTML page.
"""

from __future__ import annotations

import itertools
import os
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np

from modarb._atomic import atomic_write
from modarb.domain.rules import ACTION_NAMES
from modarb.replay.record import Episode, ReplayStep

FORMATS = ("gif", "mp4", "html")
"""The file formats of a replay."""
FPS = 4
"""Frames per second of the GIF and the MP4 (the env's ``render_fps``)."""
HOLD_LAST_S = 2.0
"""Seconds the GIF holds its last frame before it loops."""
MIN_SIDE = 400
"""Smallest side of the map in a video frame, in pixels."""
DECIDER_RGB = (22, 163, 74)
"""Outline of the instance that decided (green: no object on the map is drawn in it)."""
ARROW_RGB = (220, 30, 30)
CAPTION_H = 46
"""Height of the caption above the map, in pixels."""
MARGIN = 6
"""White space under the map, in pixels."""


class MissingExtraError(ImportError):
    """A format needs an optional dependency that is not installed."""


def check_formats(formats: Iterable[str]) -> tuple[str, ...]:
    """``formats`` as a tuple of known names without repeats; ``ValueError`` for an unknown
    one, :class:`MissingExtraError` naming the extra when ``"mp4"`` lacks imageio/ffmpeg."""
    out: list[str] = []
    for f in formats:
        if f not in FORMATS:
            raise ValueError(f"formats must be among {', '.join(FORMATS)}; got {f!r}")
        if f not in out:
            out.append(f)
    if not out:
        raise ValueError(f"formats must name at least one of {', '.join(FORMATS)}")
    if "mp4" in out:
        _ffmpeg()
    return tuple(out)


def _ffmpeg():
    """The ``imageio`` module, after checking that ffmpeg is there (``video`` extra)."""
    try:
        import imageio
        import imageio_ffmpeg

        imageio_ffmpeg.get_ffmpeg_exe()
    except (ImportError, RuntimeError) as exc:
        raise MissingExtraError(
            f"MP4 needs the 'video' extra (imageio, imageio-ffmpeg): pip install "
            f"'modarb[video]' ({exc})"
        ) from None
    return imageio


def _scale(side: int) -> int:
    return max(1, -(-MIN_SIDE // side))


def caption(ep: Episode, st: ReplayStep) -> tuple[str, str]:
    """The two caption lines of step ``st``: step, reward so far and prizes; the action
    taken (and who decided it), or the outcome at the last frame."""
    first = (
        f"step {st.step}/{ep.n_steps}   reward so far {st.reward:+g}   "
        f"prizes {st.collected}/{ep.n_prizes}"
    )
    exp = st.explanation
    if exp is None:
        return first, f"{ep.outcome} ({ep.arbitrator})"
    second = f"action {ACTION_NAMES[exp.action]} ({ep.arbitrator}"
    if exp.decider is not None:
        inst = exp.instances[exp.decider]
        second += f": {inst.cls} at {inst.position} decided"
    return first, second + ")"


def arrow_reach(r: int, c: int, size: int) -> float:
    """How far the action arrow reaches from the agent's centre, in cells: into the target
    cell ``(r, c)``, or to the agent cell's edge when the move would leave the grid."""
    return 0.95 if 0 <= r < size and 0 <= c < size else 0.5


def annotated_frame(ep: Episode, t: int) -> np.ndarray:
    """Step ``t``'s frame as a video frame: ``uint8 (h, w, 3)``, the enlarged map under its
    caption, the decider outlined and the action drawn as an arrow from the agent."""
    from PIL import Image, ImageDraw, ImageFont

    st = ep.steps[t]
    frame = st.frame
    k = _scale(frame.shape[0])
    big = np.repeat(np.repeat(frame, k, axis=0), k, axis=1)
    h, w = big.shape[:2]
    width = max(w, MIN_SIDE)
    img = Image.new("RGB", (width, h + CAPTION_H + MARGIN), (255, 255, 255))
    x0 = (width - w) // 2
    img.paste(Image.fromarray(big), (x0, CAPTION_H))
    # The caption's smoothed text in six grey levels: few colours keep the GIF exact.
    text = Image.new("L", (width, CAPTION_H), 255)
    pen = ImageDraw.Draw(text)
    font = ImageFont.load_default(size=14)
    line1, line2 = caption(ep, st)
    pen.text((6, 4), line1, fill=0, font=font)
    pen.text((6, 23), line2, fill=0, font=font)
    img.paste(text.point(lambda v: round(v / 51) * 51).convert("RGB"), (0, 0))
    draw = ImageDraw.Draw(img)
    exp = st.explanation
    if exp is not None:
        c = ep.cell * k

        def box(r: int, col: int) -> tuple[int, int, int, int]:
            return (x0 + col * c, CAPTION_H + r * c, x0 + (col + 1) * c, CAPTION_H + (r + 1) * c)

        if exp.decider is not None:
            r, col = exp.instances[exp.decider].position
            draw.rectangle(box(r, col), outline=DECIDER_RGB, width=max(2, k + 1))
        ar, ac = exp.agent
        left, top, right, bottom = box(ar, ac)
        cx, cy = (left + right) / 2, (top + bottom) / 2
        dr, dc = ((-1, 0), (1, 0), (0, -1), (0, 1))[exp.action]
        reach = arrow_reach(ar + dr, ac + dc, ep.size)
        tip = (cx + dc * c * reach, cy + dr * c * reach)
        start = (cx + dc * c * min(0.4, reach - 0.3), cy + dr * c * min(0.4, reach - 0.3))
        draw.line([start, tip], fill=ARROW_RGB, width=max(2, k))
        head = c * 0.22
        px, py = -dr, dc  # perpendicular to the arrow
        draw.polygon(
            [
                tip,
                (tip[0] - dc * head + px * head * 0.7, tip[1] - dr * head + py * head * 0.7),
                (tip[0] - dc * head - px * head * 0.7, tip[1] - dr * head - py * head * 0.7),
            ],
            fill=ARROW_RGB,
        )
    return np.asarray(img)


def _paletted(frames: Callable[[], Iterable[np.ndarray]]) -> list:
    """The frames as palette images sharing one exact palette (they hold a dozen or two
    colours: the map's and the caption's grey levels); median-cut quantizing per frame if
    there were more than 256. ``frames()`` gives them afresh each time it is called: once to
    collect the colours, once to convert, so that no RGB frame is held."""
    from PIL import Image

    colours: set[tuple[int, int, int]] = set()
    for f in frames():
        found = Image.fromarray(f).getcolors(maxcolors=256)  # (count, (r, g, b)) pairs
        colours.update((int(c[0]), int(c[1]), int(c[2])) for _, c in found or ())  # type: ignore[index]
        if found is None or len(colours) > 256:
            return [
                Image.fromarray(f).convert("P", palette=Image.Palette.ADAPTIVE, colors=256)
                for f in frames()
            ]
    table = sorted(colours)
    lut = np.zeros(1 << 24, dtype=np.uint8)
    for k, (r, g, b) in enumerate(table):
        lut[(r << 16) | (g << 8) | b] = k
    palette = [v for rgb in table for v in rgb]
    out = []
    for f in frames():
        packed = (f[..., 0].astype(np.int32) << 16) | (f[..., 1].astype(np.int32) << 8) | f[..., 2]
        img = Image.fromarray(lut[packed], mode="P")
        img.putpalette(palette)
        out.append(img)
    return out


def write_gif(ep: Episode, path: str | os.PathLike[str]) -> Path:
    """Write ``ep`` as an animated GIF at :data:`FPS` frames per second, looping, its last
    frame held :data:`HOLD_LAST_S` seconds; one frame per step (``n_steps + 1``), each drawn
    when it is needed (the encoder holds them as palette images, a byte a pixel)."""

    frames = _paletted(lambda: (annotated_frame(ep, t) for t in range(len(ep.steps))))
    durations = [round(1000 / FPS)] * len(frames)
    durations[-1] = round(1000 * HOLD_LAST_S)

    def write(fh) -> None:
        frames[0].save(
            fh,
            format="GIF",
            save_all=True,
            append_images=frames[1:],
            duration=durations,
            loop=0,
        )

    return atomic_write(path, write)


def write_mp4(ep: Episode, path: str | os.PathLike[str]) -> Path:
    """Write ``ep`` as an H.264 MP4 at :data:`FPS` frames per second, one frame per step
    (``n_steps + 1``), each drawn and sent to the encoder in turn; frames are padded with white
to a multiple of 16 pixels. Needs the
    ``video`` extra (:class:`MissingExtraError` otherwise)."""
    imageio = _ffmpeg()
    frames = (annotated_frame(ep, t) for t in range(len(ep.steps)))  # drawn one at a time
    first = next(frames)
    h, w = first.shape[:2]
    ph, pw = -(-h // 16) * 16, -(-w // 16) * 16
    path = Path(path)
    with tempfile.TemporaryDirectory(dir=path.parent if path.parent.exists() else None) as tmp:
        out = Path(tmp) / "replay.mp4"
        writer = imageio.get_writer(
            out,
            format="FFMPEG",
            mode="I",
            fps=FPS,
            codec="libx264",
            pixelformat="yuv420p",
            macro_block_size=16,
            ffmpeg_log_level="error",
        )
        try:
            for f in itertools.chain([first], frames):
                padded = np.full((ph, pw, 3), 255, dtype=np.uint8)
                padded[:h, :w] = f
                writer.append_data(padded)
        finally:
            writer.close()
        data = out.read_bytes()
    return atomic_write(path, lambda fh: fh.write(data))
