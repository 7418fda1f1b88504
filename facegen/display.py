"""Pictures for Jupyter's rich display: the ``_repr_png_`` / ``_repr_html_`` of
:class:`~facegen.FeaturePoints`, :class:`~facegen.Analysis` and
:class:`~facegen.GenerateResult` all draw here.

Kept light: a photo is shrunk to at most :data:`MAX_SIDE` pixels on its longer side before
anything is drawn on it, and PNGs are written with fast compression. Only numpy and OpenCV:
the core imports nothing else for it.
"""

from __future__ import annotations

import base64
import html
from collections.abc import Iterable, Mapping, Sequence

import numpy as np

__all__ = ["GROUP_COLORS", "MAX_SIDE", "draw_points", "html_figure", "png_bytes",
           "points_canvas", "shrink", "side_by_side"]

#: Longest side of a displayed picture, pixels.
MAX_SIDE = 640

#: Colour of each feature group (RGB), the same as the tuning charts'.
GROUP_COLORS = {"brows": (148, 103, 189), "eyes": (31, 119, 180), "nose": (44, 160, 44),
                "mouth": (214, 39, 40), "face": (255, 127, 14)}


def shrink(image: np.ndarray, max_side: int = MAX_SIDE) -> tuple[np.ndarray, float]:
    """The image at most ``max_side`` on its longer side (area-averaged), RGB uint8, and the
    scale applied (<= 1)."""
    import cv2

    img = np.asarray(image)
    if img.ndim == 2:
        img = np.repeat(img[:, :, None], 3, axis=2)
    img = np.ascontiguousarray(img[:, :, :3]).astype(np.uint8, copy=False)
    h, w = img.shape[:2]
    s = min(1.0, max_side / max(h, w, 1))
    if s < 1.0:
        img = cv2.resize(img, (max(1, round(w * s)), max(1, round(h * s))),
                         interpolation=cv2.INTER_AREA)
    else:
        img = img.copy()
    return img, s


def draw_points(image: np.ndarray, points_xy: Mapping[str, Sequence[float]] | np.ndarray,
                groups: Mapping[str, str] | None = None, *, scale: float = 1.0,
                radius: int | None = None) -> np.ndarray:
    """Dots on ``image`` (drawn in place, returned): a mapping name -> (x, y) coloured by
    ``groups[name]`` (:data:`GROUP_COLORS`), or an (N, 2) array in one colour; coordinates
    times ``scale``."""
    import cv2

    h, w = image.shape[:2]
    r = radius or max(2, round(min(h, w) / 160))
    if isinstance(points_xy, Mapping):
        items: Iterable = (((groups or {}).get(n, ""), xy) for n, xy in points_xy.items())
    else:
        items = (("", xy) for xy in np.asarray(points_xy, dtype=np.float64).reshape(-1, 2))
    for g, (x, y) in items:
        c = (int(round(x * scale)), int(round(y * scale)))
        cv2.circle(image, c, r + 1, (255, 255, 255), -1, cv2.LINE_AA)
        cv2.circle(image, c, r, GROUP_COLORS.get(g, (230, 30, 160)), -1, cv2.LINE_AA)
    return image


def points_canvas(points_xy: Mapping[str, Sequence[float]], groups: Mapping[str, str],
                  image: np.ndarray | None = None) -> np.ndarray:
    """The points alone: on the (shrunk) image when given, else on a white canvas around
    them (their own pixel scale, up to :data:`MAX_SIDE`)."""
    if image is not None:
        img, s = shrink(image)
        return draw_points(img, points_xy, groups, scale=s)
    xy = np.array(list(points_xy.values()), dtype=np.float64).reshape(-1, 2)
    if not len(xy):
        return np.full((60, 160, 3), 255, np.uint8)
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    pad = 0.1 * max(float((hi - lo).max()), 20.0)
    lo = lo - pad
    size = hi + pad - lo
    s = min(1.0, MAX_SIDE / float(size.max()))
    w, h = (max(40, int(np.ceil(v * s))) for v in size)
    canvas = np.full((h, w, 3), 255, np.uint8)
    shifted = {n: ((x - lo[0]), (y - lo[1])) for n, (x, y) in points_xy.items()}
    return draw_points(canvas, shifted, groups, scale=s)


def side_by_side(left: np.ndarray, right: np.ndarray, *, gap: int = 6) -> np.ndarray:
    """Two pictures of one size next to each other, with a white gap."""
    h = max(left.shape[0], right.shape[0])
    out = np.full((h, left.shape[1] + gap + right.shape[1], 3), 255, np.uint8)
    out[:left.shape[0], :left.shape[1]] = left
    out[:right.shape[0], left.shape[1] + gap:] = right
    return out


def png_bytes(image: np.ndarray) -> bytes:
    """An RGB uint8 image as PNG bytes (fast compression)."""
    import cv2

    ok, enc = cv2.imencode(".png", cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2BGR),
                           [cv2.IMWRITE_PNG_COMPRESSION, 1])
    if not ok:  # pragma: no cover - OpenCV encodes any uint8 image
        raise ValueError("could not encode a PNG")
    return enc.tobytes()


def html_figure(image: np.ndarray, caption: str) -> str:
    """An ``<img>`` (inline PNG) with a caption, as Jupyter's ``_repr_html_`` wants it."""
    b64 = base64.b64encode(png_bytes(image)).decode("ascii")
    return (f'<figure style="margin:0"><img src="data:image/png;base64,{b64}" '
            f'style="max-width:100%"/><figcaption style="font-size:90%">'
            f"{html.escape(caption)}</figcaption></figure>")
