"""An expression as an animation: intensity 0 to 1 and back, as a GIF or an MP4.

The workbench's Expression page and ``facegen animate`` make their frames with the same
intensities (:func:`intensities`) and encode them with the same :func:`encode`, so the
file the command writes is the one the page shows, at the photo's full size.
"""

from __future__ import annotations

import io
import logging
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from facegen.errors import InvalidParamsError

__all__ = ["FORMATS", "encode", "expression_frames", "intensities", "write_animation"]

log = logging.getLogger("facegen")

#: Suffixes :func:`encode` writes (``.mp4`` needs the ``imageio-ffmpeg`` package).
FORMATS = (".gif", ".mp4")


def intensities(frames: int) -> np.ndarray:
    """The intensities of an animation's frames: ``frames`` values evenly from 0 to 1
    (both included); :func:`encode` plays them forth and back.

    Raises
    ------
    InvalidParamsError
        Fewer than 2 frames.
    """
    if int(frames) != frames or frames < 2:
        raise InvalidParamsError(f"an animation needs at least 2 frames (0 and 1), got {frames}")
    return np.linspace(0.0, 1.0, int(frames))


def expression_frames(image: Any, points: Any, expression: Any, frames: int = 24, *,
                      displacements: Mapping[str, Sequence[float]] | None = None,
                      params: Any = None, clamp: bool | None = None,
                      progress: Callable[[int, int], None] | None = None
                      ) -> list[np.ndarray]:
    """The frames of an expression from intensity 0 to 1: ``facegen.generate`` at each of
    :func:`intensities` (``frames``), RGB uint8 at the image's size.

    ``progress(i, n)`` is called after each frame.
    """
    from facegen.deformation.generate import generate, resolve_points
    from facegen.io import load_image

    img = load_image(image)
    pts = resolve_points(points)
    ks = intensities(frames)
    out = []
    for i, k in enumerate(ks):
        if k == 0 and not displacements:
            out.append(img.copy())      # intensity 0 is the input, bit for bit
        else:
            out.append(generate(img, pts, expression, intensity=float(k),
                                displacements=None if displacements is None else
                                {n: (k * d[0], k * d[1]) for n, d in displacements.items()},
                                params=params, clamp=clamp).image)
        if progress is not None:
            progress(i + 1, len(ks))
    return out


def _forth_and_back(frames: Sequence[np.ndarray]) -> list[np.ndarray]:
    seq = list(frames)
    return seq + seq[-2:0:-1]


def encode(frames: Sequence[np.ndarray], suffix: str = ".gif", *, duration: float = 0.12,
           loop: int = 0) -> bytes:
    """Frames (RGB uint8, intensity 0 to 1) as an animation that plays them forth and back.

    Parameters
    ----------
    frames : sequence of ndarray (H, W, 3)
    suffix : ".gif" or ".mp4"
        The MP4 is H.264 through ``imageio-ffmpeg`` (``pip install 'facegen[video]'``); its
        frames are cropped to even sizes, which H.264 needs.
    duration : float
        Seconds per frame.
    loop : int
        GIF: how often it plays (0: for ever).

    Returns
    -------
    bytes
    """
    import imageio.v3 as iio

    suffix = suffix.lower()
    if suffix not in FORMATS:
        raise InvalidParamsError(f"an animation is written as {' or '.join(FORMATS)}, "
                                 f"not {suffix!r}")
    if len(frames) < 1:
        raise InvalidParamsError("no frames to encode")
    seq = np.stack(_forth_and_back(frames))
    if suffix == ".gif":
        buf = io.BytesIO()
        iio.imwrite(buf, seq, extension=".gif", duration=int(round(duration * 1000)),
                    loop=loop)
        return buf.getvalue()
    import importlib.util

    if importlib.util.find_spec("imageio_ffmpeg") is None:
        raise InvalidParamsError("an .mp4 needs the imageio-ffmpeg package: pip install "
                                 "'facegen[video]' (or write a .gif)")
    import tempfile

    import imageio_ffmpeg

    h, w = seq.shape[1] // 2 * 2, seq.shape[2] // 2 * 2
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "a.mp4"
        writer = imageio_ffmpeg.write_frames(str(path), (w, h), fps=1.0 / duration,
                                             codec="libx264", pix_fmt_out="yuv420p",
                                             macro_block_size=1, ffmpeg_log_level="error")
        writer.send(None)
        try:
            for frame in seq:
                writer.send(np.ascontiguousarray(frame[:h, :w]))
        finally:
            writer.close()
        return path.read_bytes()


def write_animation(path: str | Path, frames: Sequence[np.ndarray], *,
                    duration: float = 0.12) -> Path:
    """:func:`encode` by the suffix of ``path`` and write it (atomically)."""
    import os

    path = Path(path)
    data = encode(frames, path.suffix, duration=duration)
    tmp = path.with_name(f".{path.name}.part")
    try:
        tmp.write_bytes(data)
        os.replace(tmp, path)
    except OSError as exc:
        raise InvalidParamsError(f"cannot write {path}: {exc.strerror or exc}") from None
    log.info("wrote %s (%d frames, %d bytes)", path, 2 * len(frames) - 2, len(data))
    return path
