"""The working resolution (ours): the copy of the photo the paper's stages run on.

Photos whose long side is at most ``work.max_size`` are analysed as they are (the paper's
behaviour at its own sizes); larger ones are cropped around the chosen face (``work.context``
face widths on each side), turned upright when the head is tilted (``work.derotate``), and
scaled so that the face is ``work.face_width`` pixels wide: every pixel threshold and
structuring element of the paper then applies at that size.

Coordinates: boxes are ``(x0, y0, x1, y1)`` pixel *edges* of the full image (``x1``, ``y1``
exclusive); points are ``(x, y)`` with the centre of pixel ``[row, col]`` at ``(col, row)``.
The working copy maps a full-image point to ``((x - ox + 0.5) * sx - 0.5, (y - oy + 0.5) * sy
- 0.5)`` (``cv2.resize``'s pixel-centre convention), see :class:`WorkGeometry`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import cv2
import numpy as np

from facegen.analysis.records import FaceCandidate
from facegen.params import WorkParams


def shrink(image: np.ndarray, size: tuple[int, int], *, exact: bool = True) -> np.ndarray:
    """``image`` resized to ``size`` = (width, height): area averaging when it shrinks,
    bilinear when it grows.

    A large reduction halves the image (area averaging; OpenCV's fast integer path when the
    sides are even, which :func:`working_geometry`'s crops are) while it is at least twice
    the target, then interpolates the rest of the way (less than 2x):
    the pixel-centre mapping stays exactly ``(x + 0.5) * W' / W - 0.5``. With ``exact=False``
    (finding face candidates) a reduction of 4x or more takes the nearest pixels at twice the
    target and halves those: it reads a fraction of a 12 MP photo's bytes, and the picture is
    the same but for the aliasing of fine texture.
    """
    h, w = image.shape[:2]
    if size[0] >= w and size[1] >= h:
        return cv2.resize(np.ascontiguousarray(image), size, interpolation=cv2.INTER_LINEAR)
    if not exact and w >= 4 * size[0] and h >= 4 * size[1]:
        # nearest pixels at twice the size, then one exact halving (OpenCV's fast path)
        twice = cv2.resize(image, (2 * size[0], 2 * size[1]), interpolation=cv2.INTER_NEAREST)
        return cv2.resize(twice, size, interpolation=cv2.INTER_AREA)
    # a crop of a photo is read where it lies (its rows are contiguous), never copied first
    if image.ndim == 3 and image.strides[1:] != (image.shape[2] * image.itemsize,
                                                 image.itemsize):
        image = np.ascontiguousarray(image)
    while image.shape[1] >= 2 * size[0] and image.shape[0] >= 2 * size[1]:
        image = cv2.resize(image, (image.shape[1] // 2, image.shape[0] // 2),
                           interpolation=cv2.INTER_AREA)
    # less than 2x left: bilinear (area averaging's general path costs 5x for no visible gain
    # after the halvings)
    return cv2.resize(image, size, interpolation=cv2.INTER_LINEAR)




# the working geometry
@dataclass(frozen=True)
class WorkGeometry:
    """Where the working copy lies in the full image, at what scale and turned how far.

    ``crop`` = (x0, y0, x1, y1) integer pixel edges of the full image; the working copy is that
    crop resized to ``size`` = (width, height); ``sx``, ``sy`` = working / full pixels per axis.
    ``angle`` (degrees, ours, robust mode): the resized crop is then turned about ``pivot``
    (default its centre) by this much, counter-clockwise on screen, so that a face whose roll
    is ``angle`` (its eye line falling to the image's right) stands upright in the working
    copy.
    """

    crop: tuple[int, int, int, int]
    size: tuple[int, int]
    angle: float = 0.0
    #: the point the turn is about, in the resized crop's pixels (None: its centre); the
    #: face's centre, so that turning never moves the face out of the copy
    pivot: tuple[float, float] | None = None

    @property
    def sx(self) -> float:
        return self.size[0] / (self.crop[2] - self.crop[0])

    @property
    def sy(self) -> float:
        return self.size[1] / (self.crop[3] - self.crop[1])

    @property
    def origin(self) -> tuple[int, int]:
        return (self.crop[0], self.crop[1])

    @property
    def identity(self) -> bool:
        return self.size == (self.crop[2] - self.crop[0], self.crop[3] - self.crop[1]) and \
            self.crop[:2] == (0, 0) and self.angle == 0

    @cached_property
    def turn(self) -> np.ndarray:
        """The 2x3 map from the resized crop to the working copy (the identity at angle 0)."""
        w, h = self.size
        c = ((w - 1) / 2.0, (h - 1) / 2.0) if self.pivot is None else self.pivot
        return cv2.getRotationMatrix2D((float(c[0]), float(c[1])), float(self.angle), 1.0)

    @cached_property
    def _turn_back(self) -> np.ndarray:
        return cv2.invertAffineTransform(self.turn)

    def to_work(self, xy: Any) -> np.ndarray:
        """Full-image (x, y) points -> working-copy points (pixel centres kept)."""
        p = np.asarray(xy, np.float64)
        ox, oy = self.origin
        q = np.stack([(p[..., 0] - ox + 0.5) * self.sx - 0.5,
                      (p[..., 1] - oy + 0.5) * self.sy - 0.5], axis=-1)
        if self.angle == 0:
            return q
        m = self.turn
        return q @ m[:, :2].T + m[:, 2]

    def to_full(self, xy: Any) -> np.ndarray:
        """Working-copy (x, y) points -> full-image points."""
        p = np.asarray(xy, np.float64)
        if self.angle != 0:
            m = self._turn_back
            p = p @ m[:, :2].T + m[:, 2]
        ox, oy = self.origin
        return np.stack([(p[..., 0] + 0.5) / self.sx - 0.5 + ox,
                         (p[..., 1] + 0.5) / self.sy - 0.5 + oy], axis=-1)

    def box_to_work(self, box: Sequence[float]) -> tuple[float, float, float, float]:
        """A face's box in the full image -> its box in the working copy: scaled and, turned,
        centred where its centre goes (the face turns with the copy, its box with it)."""
        ox, oy = self.origin
        b = ((box[0] - ox) * self.sx, (box[1] - oy) * self.sy,
             (box[2] - ox) * self.sx, (box[3] - oy) * self.sy)
        if self.angle == 0:
            return b
        cx, cy = self.turn @ np.array([(b[0] + b[2]) / 2.0, (b[1] + b[3]) / 2.0, 1.0])
        hw, hh = (b[2] - b[0]) / 2.0, (b[3] - b[1]) / 2.0
        return (float(cx - hw), float(cy - hh), float(cx + hw), float(cy + hh))

    def box_to_full(self, box: Sequence[float]) -> tuple[float, float, float, float]:
        """A box in the working copy -> the full image's box that holds it (turned: the
        bounding box of its four corners)."""
        if self.angle == 0:
            ox, oy = self.origin
            return (box[0] / self.sx + ox, box[1] / self.sy + oy,
                    box[2] / self.sx + ox, box[3] / self.sy + oy)
        corners = self.to_full([[box[0], box[1]], [box[2], box[1]], [box[0], box[3]],
                                [box[2], box[3]]])
        (x0, y0), (x1, y1) = corners.min(axis=0), corners.max(axis=0)
        return (float(x0), float(y0), float(x1), float(y1))

    def apply(self, rgb: np.ndarray) -> np.ndarray:
        """The working copy of the full image ``rgb``."""
        x0, y0, x1, y1 = self.crop
        crop = rgb[y0:y1, x0:x1]
        if self.size == (x1 - x0, y1 - y0):
            out = crop if self.crop[:2] != (0, 0) or crop.shape[:2] != rgb.shape[:2] else rgb
        else:
            out = shrink(crop, self.size)
        if self.angle == 0:
            return out
        inter = cv2.INTER_NEAREST if out.dtype == np.bool_ else cv2.INTER_LINEAR
        src = out.astype(np.uint8) if out.dtype == np.bool_ else np.ascontiguousarray(out)
        turned = cv2.warpAffine(src, self.turn, self.size, flags=inter,
                                borderMode=cv2.BORDER_REPLICATE)
        return turned.astype(bool) if out.dtype == np.bool_ else turned


def halvings(crop_size: tuple[int, int], size: tuple[int, int]) -> int:
    """How many times :func:`shrink` halves a ``crop_size`` image on its way to ``size``
    (both (width, height))."""
    cw, ch = crop_size
    k = 0
    while cw >= 2 * size[0] and ch >= 2 * size[1]:
        cw, ch, k = cw // 2, ch // 2, k + 1
    return k


def _halvable(crop: tuple[int, int, int, int], s: float,
              shape_wh: tuple[int, int]) -> tuple[int, int, int, int]:
    """``crop`` (x0, y0, x1, y1) grown (or, at the photo's edge, shrunk) by less than 2^k
    pixels per axis so that its width and height are multiples of 2^k, k the halvings of
    :func:`shrink` at scale ``s``: every halving is then OpenCV's exact 2x area average (its
    fast integer path; an odd side makes the scale 2.0009 and takes the general path, 15x
    slower on a 12 MP photo's crop)."""
    x0, y0, x1, y1 = crop
    for _ in range(3):          # the rounded size can change the count: until it holds
        size = (max(1, round((x1 - x0) * s)), max(1, round((y1 - y0) * s)))
        m = 2 ** halvings((x1 - x0, y1 - y0), size)
        if (x1 - x0) % m == 0 and (y1 - y0) % m == 0:
            break
        x0, x1 = _multiple(x0, x1, m, shape_wh[0])
        y0, y1 = _multiple(y0, y1, m, shape_wh[1])
    return x0, y0, x1, y1


def _multiple(a: int, b: int, m: int, limit: int) -> tuple[int, int]:
    """The span [a, b) made a multiple of ``m`` long inside [0, limit): grown at its end,
    then at its start, else shrunk at its end."""
    n = -(b - a) // m * -m                         # rounded up to a multiple of m
    if n <= limit:
        b2 = min(limit, a + n)
        return b2 - n, b2
    n = (b - a) // m * m
    return a, a + max(m, n)


def working_geometry(shape: Sequence[int], face: FaceCandidate | None,
                     params: WorkParams | None = None) -> WorkGeometry:
    """The working copy for a photo of ``shape`` and the chosen candidate ``face``.

    Photos whose long side is at most ``max_size`` (and every photo with ``enabled=False``)
    are analysed whole at their own size. Otherwise, with a candidate: the crop is its box
    widened by ``context`` face widths on every side (clipped to the photo), scaled so that
    the face is ``face_width`` pixels wide (never enlarged beyond ``max_upscale``); without
    one: the whole photo, scaled to a long side of ``max_size``. With ``derotate``, a
    candidate whose roll (``detail["roll"]``) is at least ``min_roll`` degrees is turned
    upright (``angle``). With ``even_crop`` a crop that :func:`shrink` halves has sides that
    are multiples of 2^halvings (:func:`halvings`).
    """
    p = params or WorkParams()
    h, w = int(shape[0]), int(shape[1])
    roll = float(face.detail.get("roll", 0.0) or 0.0) if face is not None else 0.0
    angle = roll if p.enabled and p.derotate and abs(roll) >= p.min_roll else 0.0
    if not p.enabled or max(h, w) <= p.max_size:
        if not angle:
            return WorkGeometry((0, 0, w, h), (w, h))
        cx, cy = face.center
        return WorkGeometry((0, 0, w, h), (w, h), angle, (cx - 0.5, cy - 0.5))
    if face is None:
        s = p.max_size / max(h, w)
        x0, y0, x1, y1 = (0, 0, w, h)
        if p.even_crop:
            x0, y0, x1, y1 = _halvable((x0, y0, x1, y1), s, (w, h))
        return WorkGeometry((x0, y0, x1, y1),
                            (max(1, round((x1 - x0) * s)), max(1, round((y1 - y0) * s))))
    fw = max(1.0, face.width, 0.8 * face.height)
    m = p.context * fw
    x0 = max(0, int(math.floor(face.box[0] - m)))
    y0 = max(0, int(math.floor(face.box[1] - m)))
    x1 = min(w, int(math.ceil(face.box[2] + m)))
    y1 = min(h, int(math.ceil(face.box[3] + m)))
    s = min(p.max_upscale, p.face_width / fw)
    # never larger than the whole photo at max_size would be: a huge face is scaled down
    s = min(s, max(1.0, p.max_size / max(h, w)) if s > 1 else s)
    if p.even_crop:
        x0, y0, x1, y1 = _halvable((x0, y0, x1, y1), s, (w, h))
    size = (max(1, round((x1 - x0) * s)), max(1, round((y1 - y0) * s)))
    if not angle:
        return WorkGeometry((x0, y0, x1, y1), size)
    cx, cy = face.center
    pivot = ((cx - x0) * size[0] / (x1 - x0) - 0.5, (cy - y0) * size[1] / (y1 - y0) - 0.5)
    return WorkGeometry((x0, y0, x1, y1), size, angle, pivot)
