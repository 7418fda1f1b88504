"""Pictures of what the method sees and does, drawn with OpenCV on RGB uint8 arrays.

Every function returns a new RGB uint8 ``(H, W, 3)`` array and leaves its input unchanged:

- maps as pictures: :func:`as_picture` (bool masks, label images, float maps),
  :func:`labels_picture`, :func:`heat_picture`, :func:`overlay`;
- on a photo: :func:`draw_points` (the feature points coloured by group),
  :func:`draw_ellipse`, :func:`draw_box`, :func:`draw_face_region` (the ellipse, its box,
  the top and bottom rows), :func:`draw_mesh` (an organ mesh's triangles coloured by organ),
  :func:`draw_triangles` (bare triangle outlines), :func:`draw_arrows`, :func:`draw_moves`
  (where points were and where they went), :func:`draw_text`;
- comparisons: :func:`mask_difference` (two masks), :func:`image_difference` (two photos),
  :func:`difference_edges` (where a deformation stops), :func:`before_after` (before, after
  and their difference side by side);
- layout: :func:`crop`, :func:`label`, :func:`strip` (panels side by side with titles;
  :func:`show` displays one in a notebook), :func:`grid` (a contact sheet).

The drawing is for people: nothing here is part of the method, and no result of the library
depends on it. Text is drawn with OpenCV's Hershey font, which has ASCII only; other
characters are written as their nearest ASCII (``x`` for a multiplication sign, ``-`` for a
dash) or ``?``.
"""

from __future__ import annotations

import math
import unicodedata
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from facegen.points import POINT_SPECS

__all__ = [
    "GROUP_COLORS",
    "as_picture",
    "before_after",
    "changed_box",
    "crop",
    "difference_edges",
    "draw_arrows",
    "draw_box",
    "draw_ellipse",
    "draw_face_region",
    "draw_mesh",
    "draw_moves",
    "draw_points",
    "draw_text",
    "draw_triangles",
    "grid",
    "heat_picture",
    "image_difference",
    "label",
    "labels_picture",
    "mask_difference",
    "overlay",
    "show",
    "strip",
]

#: The colour of each point group (``POINT_SPECS[name].group``).
GROUP_COLORS: dict[str, tuple[int, int, int]] = {
    "brows": (255, 170, 0), "eyes": (0, 200, 255), "nose": (255, 80, 200),
    "mouth": (255, 60, 60), "face": (120, 255, 120)}

_FONT = cv2.FONT_HERSHEY_SIMPLEX
_SHIFT = 2                      # sub-pixel bits of OpenCV's drawing
_ONE = 1 << _SHIFT
_ASCII = {"\u00d7": "x", "\u2013": "-", "\u2014": "-", "\u00b7": ".", "\u2264": "<=",
          "\u2265": ">=", "\u2192": "->", "\u2190": "<-", "\u00b0": " deg", "\u2212": "-",
          "\u2248": "~", "\u03b7": "eta", "\u03bb": "lambda", "\u00b1": "+/-"}


def _text(s: str) -> str:
    """``s`` in the Hershey font's ASCII."""
    out = []
    for ch in str(s):
        if ch.isascii():
            out.append(ch)
        elif ch in _ASCII:
            out.append(_ASCII[ch])
        else:
            base = unicodedata.normalize("NFKD", ch).encode("ascii", "ignore").decode()
            out.append(base or "?")
    return "".join(out)


def _copy(rgb: Any) -> np.ndarray:
    return np.ascontiguousarray(np.array(as_picture(rgb), dtype=np.uint8, copy=True))


def _thickness(shape: tuple[int, ...]) -> int:
    return max(1, round(max(shape[:2]) / 300))


def _at(x: float, y: float) -> tuple[int, int]:
    return (round(x * _ONE), round(y * _ONE))


# --- maps as pictures ------------------------------------------------------------------------

def as_picture(a: Any) -> np.ndarray:
    """Any image or map as an RGB uint8 picture.

    An ``(H, W, 3)`` uint8 array is returned as it is (another dtype is clipped to 0..255);
    a bool mask becomes white (255) on black; an integer label image (not uint8, labels
    0..65535) one colour per label, 0 black (:func:`labels_picture`); any other map is
    scaled from its minimum (black) to its maximum (white), non-finite values black.

    Raises
    ------
    ValueError
        Not ``(H, W)`` or ``(H, W, 3)``, or empty.
    """
    a = np.asarray(a)
    if a.ndim == 3 and a.shape[2] == 3:
        return a if a.dtype == np.uint8 else \
            np.clip(np.nan_to_num(a.astype(np.float64)), 0, 255).astype(np.uint8)
    if a.ndim != 2 or a.size == 0:
        raise ValueError(f"a picture is a non-empty (H, W) or (H, W, 3) array, got shape "
                         f"{a.shape}")
    if a.dtype == np.bool_:
        grey = np.where(a, np.uint8(255), np.uint8(0))
    elif (np.issubdtype(a.dtype, np.integer) and a.dtype != np.uint8
          and 0 <= int(a.min()) and int(a.max()) <= 65535):
        return labels_picture(a)
    else:
        f = a.astype(np.float64)
        finite = np.isfinite(f)
        if not finite.any():
            grey = np.zeros(a.shape, np.uint8)
        else:
            lo, hi = float(f[finite].min()), float(f[finite].max())
            scaled = (f - lo) / (hi - lo) if hi > lo else np.zeros_like(f)
            grey = np.where(finite, np.rint(np.clip(scaled, 0, 1) * 255), 0).astype(np.uint8)
    return np.repeat(grey[..., None], 3, axis=2)


def labels_picture(labels: np.ndarray, keep: int | None = None) -> np.ndarray:
    """A label image (0..65535) as colours: 0 black, each label its own colour (the same
    colour for a label in every picture); with ``keep``, that label bright green and the
    others muted (no channel above 170), so that the kept one stands out."""
    lab = np.asarray(labels).astype(np.int64)
    top = int(lab.max(initial=0))
    palette = np.random.default_rng(12345).integers(60, 256, (top + 1, 3), dtype=np.uint8)
    if keep is not None:
        palette = (60 + (palette.astype(np.int32) - 60) * 110 // 196).astype(np.uint8)
    palette[0] = 0
    if keep is not None and 0 < keep <= top:
        palette[keep] = (40, 230, 90)
    return palette[np.clip(lab, 0, top)]


def heat_picture(m: np.ndarray, *, colormap: int = cv2.COLORMAP_INFERNO,
                 lo: float | None = None, hi: float | None = None) -> np.ndarray:
    """A float map as a heat map from ``lo`` to ``hi`` (default its 1st and 99.5th
    percentiles); NaN as ``lo``."""
    a = np.asarray(m, dtype=np.float32)
    finite = a[np.isfinite(a)]
    if finite.size == 0:
        return np.zeros(a.shape + (3,), np.uint8)
    lo = float(np.percentile(finite, 1.0)) if lo is None else lo
    hi = float(np.percentile(finite, 99.5)) if hi is None else hi
    if hi <= lo:
        hi = lo + 1e-6
    u8 = np.clip((np.nan_to_num(a, nan=lo) - lo) / (hi - lo) * 255 + 0.5, 0, 255)
    return cv2.cvtColor(cv2.applyColorMap(u8.astype(np.uint8), colormap), cv2.COLOR_BGR2RGB)


def overlay(rgb: np.ndarray, mask: np.ndarray, color: Sequence[int] = (0, 200, 255),
            alpha: float = 0.45, *, dim_outside: float = 0.0) -> np.ndarray:
    """The picture with ``mask`` tinted in ``color`` (``alpha`` of it); ``dim_outside``
    darkens the rest by that share."""
    src = np.ascontiguousarray(as_picture(rgb))
    m = np.asarray(mask, dtype=bool)
    if m.shape != src.shape[:2]:
        raise ValueError(f"mask {m.shape} does not match the picture {src.shape[:2]}")
    out = cv2.convertScaleAbs(src, alpha=1.0 - dim_outside) if dim_outside else src.copy()
    solid = np.empty_like(src)
    solid[:] = np.asarray(color, np.uint8)
    tinted = cv2.addWeighted(src, 1.0 - alpha, solid, alpha, 0.0)
    cv2.copyTo(tinted, np.ascontiguousarray(m).view(np.uint8), out)
    return out


# --- on a photo ------------------------------------------------------------------------------

def draw_points(rgb: np.ndarray, points: Mapping[str, Sequence[float]],
                color: Sequence[int] | None = None, *, names: Iterable[str] | None = None,
                groups: Iterable[str] | None = None, radius: float | None = None,
                labels: bool = False, marker: str = "dot", boxed: Iterable[str] = (),
                selected: str | None = None) -> np.ndarray:
    """The picture with a dot on each point.

    Parameters
    ----------
    points : mapping name -> (x, y)
        E.g. a :class:`facegen.FeaturePoints`. Names that are not feature points are drawn too
        (in white, or ``color``).
    color : (r, g, b), optional
        One colour for every point; default the colour of each point's group
        (:data:`GROUP_COLORS`), correction points (Table 1) hollow.
    names : iterable of str, optional
        Only these points (default all).
    groups : iterable of str, optional
        Only the points of these groups (``POINT_SPECS[name].group``; default all); the
        ``selected`` point is drawn whatever its group.
    radius : float, optional
        Dot radius in pixels; default from the picture's size.
    labels : bool
        Write each point's name beside it.
    marker : {"dot", "cross"}
        A dot with a black rim, or a cross (to show found points over reference dots).
    boxed : iterable of str
        Points drawn inside a white square too (e.g. the ones placed by hand).
    selected : str, optional
        A point marked with a crosshair and its name on a dark label beside it (kept inside
        the picture).
    """
    if marker not in ("dot", "cross"):
        raise ValueError(f"marker must be 'dot' or 'cross', got {marker!r}")
    out = _copy(rgb)
    r = max(2.0, max(out.shape[:2]) / 160) if radius is None else float(radius)
    keep = None if names is None else set(names)
    keep_groups = None if groups is None else set(groups)
    boxed = set(boxed)
    for name, xy in points.items():
        if keep is not None and name not in keep:
            continue
        spec = POINT_SPECS.get(name)
        if keep_groups is not None and name != selected and \
                (spec.group if spec else "") not in keep_groups:
            continue
        x, y = float(xy[0]), float(xy[1])
        if not (math.isfinite(x) and math.isfinite(y)):
            continue
        c = tuple(int(v) for v in color) if color is not None else \
            GROUP_COLORS.get(spec.group if spec else "", (255, 255, 255))
        hollow = color is None and spec is not None and spec.correction
        p = _at(x, y)
        if name in boxed:
            q = round((r + 3) * _ONE)
            for ink, t in (((0, 0, 0), 3), ((255, 255, 255), 1)):
                cv2.rectangle(out, (p[0] - q, p[1] - q), (p[0] + q, p[1] + q), ink, t,
                              cv2.LINE_AA, shift=_SHIFT)
        if marker == "cross":
            cv2.drawMarker(out, (round(x), round(y)), c, cv2.MARKER_CROSS, round(4 * r),
                           max(1, round(r / 2)))
        else:
            cv2.circle(out, p, round((r + 1) * _ONE), (0, 0, 0), -1, cv2.LINE_AA, shift=_SHIFT)
            cv2.circle(out, p, round(r * _ONE), c, 1 if hollow else -1, cv2.LINE_AA,
                       shift=_SHIFT)
        if labels:
            cv2.putText(out, _text(name), (round(x + r + 2), round(y - r)), _FONT,
                        max(0.3, 0.15 * r), c, 1, cv2.LINE_AA)
    if selected is not None and selected in points:
        x, y = (float(v) for v in points[selected][:2])
        if math.isfinite(x) and math.isfinite(y):
            _crosshair(out, x, y, r, selected)
    return out


def _crosshair(out: np.ndarray, x: float, y: float, r: float, name: str) -> None:
    """A white crosshair with a black rim around ``(x, y)`` (clear of a dot of radius ``r``)
    and ``name`` on a dark label above right of it, or to its left where the picture ends."""
    p = _at(x, y)
    g = 3 * r
    for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1)):
        a = (p[0] + round(dx * (r + 2) * _ONE), p[1] + round(dy * (r + 2) * _ONE))
        b = (p[0] + round(dx * g * _ONE), p[1] + round(dy * g * _ONE))
        cv2.line(out, a, b, (0, 0, 0), 3, cv2.LINE_AA, shift=_SHIFT)
        cv2.line(out, a, b, (255, 255, 255), 1, cv2.LINE_AA, shift=_SHIFT)
    text = _text(name)
    scale = max(0.45, r / 8)
    (tw, th), _ = cv2.getTextSize(text, _FONT, scale, 1)
    ix, iy, gi = round(x), round(y), round(g)
    ox = min(ix + gi + 2, out.shape[1] - tw - 4)
    oy = max(iy - gi, th + 4)
    if ox < ix + gi and oy > iy - gi - th:  # no room to the right: to the left
        ox = max(2, ix - gi - 2 - tw)
    _put_text(out, (ox, oy), text, (255, 255, 255), scale, 1, background=(20, 20, 20))


def _put_text(out: np.ndarray, org: tuple[int, int], text: str, color: Sequence[int],
              scale: float, thickness: int, *, outline: bool = False,
              background: Sequence[int] | None = None) -> None:
    if background is not None:
        (tw, th), base = cv2.getTextSize(text, _FONT, scale, thickness)
        cv2.rectangle(out, (org[0] - 3, org[1] - th - 3), (org[0] + tw + 3, org[1] + base + 1),
                      tuple(int(v) for v in background), -1)
    if outline:  # a black halo: the text one pixel off in each direction
        for dx, dy in ((-1, -1), (0, -1), (1, -1), (-1, 0), (1, 0), (-1, 1), (0, 1), (1, 1)):
            cv2.putText(out, text, (org[0] + dx, org[1] + dy), _FONT, scale, (0, 0, 0),
                        thickness, cv2.LINE_AA)
    cv2.putText(out, text, org, _FONT, scale, tuple(int(v) for v in color), thickness,
                cv2.LINE_AA)


def draw_text(rgb: np.ndarray, xy: Sequence[float], text: str,
              color: Sequence[int] = (255, 255, 255), *, scale: float = 0.5,
              thickness: int = 1, outline: bool = False,
              background: Sequence[int] | None = None) -> np.ndarray:
    """The picture with ``text`` written from ``xy`` (the left end of its baseline, in
    pixels): over a black stroke with ``outline`` (legible on any photo), or on a box of
    ``background`` colour."""
    out = _copy(rgb)
    _put_text(out, (round(float(xy[0])), round(float(xy[1]))), _text(text), color, scale,
              thickness, outline=outline, background=background)
    return out


def draw_ellipse(rgb: np.ndarray, center: Sequence[float], axes: Sequence[float],
                 color: Sequence[int] = (255, 220, 0), thickness: int | None = None
                 ) -> np.ndarray:
    """The picture with the outline of an axis-aligned ellipse (centre and semi-axes in
    pixels)."""
    out = _copy(rgb)
    t = _thickness(out.shape) + 1 if thickness is None else thickness
    cv2.ellipse(out, _at(*center), (max(1, round(axes[0] * _ONE)), max(1, round(axes[1] * _ONE))),
                0, 0, 360, tuple(int(v) for v in color), t, cv2.LINE_AA, shift=_SHIFT)
    return out


def draw_face_region(rgb: np.ndarray, face: Any) -> np.ndarray:
    """The picture with the face region (a :class:`facegen.FaceRegion`): the ellipse
    (yellow), its bounding box (cyan), the top row (green) and the bottom row, where the
    neck is cut (red)."""
    out = draw_ellipse(rgb, face.center, face.axes)
    t = _thickness(out.shape)
    x0, y0, x1, y1 = (int(v) for v in face.bbox)
    cv2.rectangle(out, (x0, y0), (x1 - 1, y1 - 1), (0, 220, 255), t, cv2.LINE_AA)
    w = out.shape[1]
    cv2.line(out, (0, int(face.bottom)), (w - 1, int(face.bottom)), (255, 40, 40), t,
             cv2.LINE_AA)
    cv2.line(out, (0, int(face.top)), (w - 1, int(face.top)), (120, 255, 120), t, cv2.LINE_AA)
    return out


def draw_box(rgb: np.ndarray, box: Sequence[float], color: Sequence[int] = (255, 220, 0), *,
             thickness: int = 1, outline: bool = False) -> np.ndarray:
    """The picture with the outline of the box ``(x0, y0, x1, y1)`` (exclusive ends); with
    ``outline`` over a black line two pixels wider (legible on any photo)."""
    out = _copy(rgb)
    x0, y0, x1, y1 = (int(round(float(v))) for v in box)
    if outline:
        cv2.rectangle(out, (x0, y0), (x1 - 1, y1 - 1), (0, 0, 0), thickness + 2)
    cv2.rectangle(out, (x0, y0), (x1 - 1, y1 - 1), tuple(int(v) for v in color), thickness)
    return out


def draw_triangles(rgb: np.ndarray, triangles: np.ndarray, color: Sequence[int] = (0, 255, 255),
                   *, thickness: int = 1) -> np.ndarray:
    """The picture with triangle outlines; ``triangles`` is ``(T, 3, 2)`` of ``(x, y)``."""
    out = _copy(rgb)
    tri = np.round(np.asarray(triangles, np.float64).reshape(-1, 3, 2) * _ONE).astype(np.int32)
    cv2.polylines(out, list(tri), True, tuple(int(v) for v in color), thickness, cv2.LINE_AA,
                  shift=_SHIFT)
    return out


def draw_mesh(rgb: np.ndarray, mesh: Any, xy: np.ndarray | None = None, **kwargs: Any
              ) -> np.ndarray:
    """An organ mesh's triangles over the picture, each organ in its colour, with a legend
    naming the paper's figure (:func:`facegen.deformation.explain.draw_organs`, whose
    keywords ``paper_only``, ``scale``, ``origin``, ``legend``, ``fill_moved``, ``bad`` it
    takes)."""
    from facegen.deformation.explain import draw_organs

    return draw_organs(_copy(rgb), mesh, xy, **kwargs)


def draw_arrows(rgb: np.ndarray, start: np.ndarray, end: np.ndarray, *,
                color: Sequence[int] = (255, 40, 40), thickness: int = 1) -> np.ndarray:
    """The picture with an arrow from each ``start`` point to its ``end`` point (``(N, 2)``
    of ``(x, y)``); points that do not move get none."""
    out = _copy(rgb)
    a = np.asarray(start, np.float64).reshape(-1, 2)
    b = np.asarray(end, np.float64).reshape(-1, 2)
    c = tuple(int(v) for v in color)
    for p, q in zip(a, b, strict=True):
        if np.all(np.isfinite(p)) and np.all(np.isfinite(q)) and np.hypot(*(q - p)) >= 0.5:
            cv2.arrowedLine(out, _at(*p), _at(*q), c, thickness, cv2.LINE_AA, shift=_SHIFT,
                            tipLength=0.25)
    return out


def draw_moves(rgb: np.ndarray, start: Sequence[Any], end: Sequence[Any], *,
               color: Sequence[int] = (255, 255, 0), from_color: Sequence[int] = (255, 60, 60),
               radius: float | None = None, thickness: int = 1) -> np.ndarray:
    """Where points were and where they went: a ring in ``from_color`` at each ``start``
    point, a dot in ``color`` at its ``end`` and a line between them (each over a black
    rim). ``start`` and ``end`` are sequences of ``(x, y)`` of one length; a None (or
    non-finite) entry draws only the other end."""
    if len(start) != len(end):
        raise ValueError(f"{len(start)} start points but {len(end)} end points")
    out = _copy(rgb)
    r = max(2.0, max(out.shape[:2]) / 160) if radius is None else float(radius)
    ring, dot = round((r + 1) * _ONE), round(r * _ONE)
    c, c0 = tuple(int(v) for v in color), tuple(int(v) for v in from_color)

    def at(p: Any) -> tuple[int, int] | None:
        if p is None:
            return None
        x, y = float(p[0]), float(p[1])
        return _at(x, y) if math.isfinite(x) and math.isfinite(y) else None

    for a, b in zip(map(at, start), map(at, end), strict=True):
        if a is not None and b is not None:
            cv2.line(out, a, b, (0, 0, 0), thickness + 2, cv2.LINE_AA, shift=_SHIFT)
            cv2.line(out, a, b, c, thickness, cv2.LINE_AA, shift=_SHIFT)
        if a is not None:
            cv2.circle(out, a, ring, (0, 0, 0), 3, cv2.LINE_AA, shift=_SHIFT)
            cv2.circle(out, a, ring, c0, 1, cv2.LINE_AA, shift=_SHIFT)
        if b is not None:
            cv2.circle(out, b, ring, (0, 0, 0), -1, cv2.LINE_AA, shift=_SHIFT)
            cv2.circle(out, b, dot, c, -1, cv2.LINE_AA, shift=_SHIFT)
    return out


# --- comparisons -----------------------------------------------------------------------------

def mask_difference(before: np.ndarray, after: np.ndarray) -> np.ndarray:
    """Two masks compared: light grey where both are on, dark where both are off, green where
    only ``after`` is on, red where only ``before`` is."""
    b, a = np.asarray(before, bool), np.asarray(after, bool)
    if a.shape != b.shape:
        raise ValueError(f"masks of different shapes: {b.shape} and {a.shape}")
    out = np.where((a & b)[..., None], np.uint8(200), np.uint8(40)).repeat(3, axis=2)
    out[a & ~b] = (40, 220, 40)
    out[b & ~a] = (230, 40, 40)
    return out

def _compared(before, after, changed):
    """The two pictures, a black picture of their size, and the box they may differ in
    (None: nowhere) for :func:`image_difference` and :func:`difference_edges`."""
    b, a = as_picture(before), as_picture(after)
    if a.shape != b.shape:
        raise ValueError(f"pictures of different shapes: {b.shape} and {a.shape}")
    out = np.zeros(a.shape[:2] + (3,), np.uint8)
    box = changed_box(b, a) if changed is None else _clip_box(changed, a.shape)
    return b, a, out, box


def image_difference(before: np.ndarray, after: np.ndarray, *, hi: float | None = None,
                     changed: Sequence[int] | None = None) -> np.ndarray:
    """Where two pictures of one size differ: the largest channel difference as a heat map,
    black where they are identical, brightest at ``hi`` (default the 98th percentile of the
    changed pixels, at least 16).

    ``changed``: a box ``(x0, y0, x1, y1)`` outside which the two are known to be identical
    (a warp changes a few organs, not the photo); found here when not given. Only that box
    is compared and coloured (through a 256-entry table: the difference is 8-bit), so a
    picture of a small change on a large photo takes a few milliseconds.
    """
    b, a, out, box = _compared(before, after, changed)
    if box is None:
        return out
    x0, y0, x1, y1 = box
    d = _max_channel(cv2.absdiff(np.ascontiguousarray(b[y0:y1, x0:x1]),
                                 np.ascontiguousarray(a[y0:y1, x0:x1])))
    counts = np.bincount(d.reshape(-1), minlength=256)
    counts[0] = 0
    n = int(counts.sum())
    if hi is None:
        hi = max(16.0, _percentile_of_counts(counts, n, 98.0)) if n else 16.0
    hi = max(float(hi), 1e-6)
    levels = np.arange(256, dtype=np.float32)
    u8 = np.clip(levels / np.float32(hi) * 255 + 0.5, 0, 255).astype(np.uint8)
    lut = cv2.cvtColor(cv2.applyColorMap(u8[:, None], cv2.COLORMAP_MAGMA),
                       cv2.COLOR_BGR2RGB)[:, 0]
    lut[0] = 0
    out[y0:y1, x0:x1] = lut[d]
    return out


def difference_edges(before: np.ndarray, after: np.ndarray, *, gain: float = 8.0,
                     color: Sequence[int] = (0, 200, 255),
                     changed: Sequence[int] | None = None) -> np.ndarray:
    """Where a deformation stops: ``min(255, gain * d)`` in grey, ``d`` the largest channel
    difference of two pictures of one size, with the outline of where they differ (``d > 0``)
    in ``color``. A warp that stops abruptly shows a bright rim along the outline; one that
    fades out goes dark before it. ``changed``: as for :func:`image_difference` (nothing
    outside it differs; an empty box gives a black picture)."""
    b, a, out, box = _compared(before, after, changed)
    if box is None:
        return out
    d = _max_channel(cv2.absdiff(np.ascontiguousarray(b), np.ascontiguousarray(a)))
    out[...] = np.clip(d.astype(np.float32) * np.float32(gain), 0, 255).astype(np.uint8)[..., None]
    contours, _ = cv2.findContours((d > 0).astype(np.uint8), cv2.RETR_EXTERNAL,
                                   cv2.CHAIN_APPROX_NONE)
    cv2.drawContours(out, contours, -1, tuple(int(v) for v in color), 1, cv2.LINE_AA)
    return out


def changed_box(before: np.ndarray, after: np.ndarray) -> tuple[int, int, int, int] | None:
    """The box ``(x0, y0, x1, y1)`` (exclusive ends) around every pixel where two RGB uint8
    pictures of one size differ, or None when they are identical."""
    d = cv2.absdiff(np.ascontiguousarray(before), np.ascontiguousarray(after))
    ch = d.shape[2] if d.ndim == 3 else 1
    bx, by, bw, bh = cv2.boundingRect(d.reshape(d.shape[0], -1))  # (H, W * 3): the bytes
    if bw == 0 or bh == 0:
        return None
    return bx // ch, by, (bx + bw - 1) // ch + 1, by + bh


def _max_channel(d: np.ndarray) -> np.ndarray:
    if d.ndim == 2:
        return d
    r, g, b = cv2.split(d)
    return cv2.max(cv2.max(r, g), b)


def _clip_box(box: Sequence[int], shape: tuple[int, ...]) -> tuple[int, int, int, int] | None:
    h, w = shape[:2]
    x0, y0 = max(0, int(box[0])), max(0, int(box[1]))
    x1, y1 = min(w, int(box[2])), min(h, int(box[3]))
    return (x0, y0, x1, y1) if x1 > x0 and y1 > y0 else None


def _percentile_of_counts(counts: np.ndarray, n: int, q: float) -> float:
    """``np.percentile`` (linear interpolation) of the ``n`` values whose histogram over
    0..len(counts)-1 is ``counts``."""
    rank = (n - 1) * q / 100.0
    lo_i, hi_i = int(np.floor(rank)), int(np.ceil(rank))
    cum = np.cumsum(counts)
    v_lo = float(np.searchsorted(cum, lo_i, side="right"))
    v_hi = float(np.searchsorted(cum, hi_i, side="right"))
    return v_lo + (v_hi - v_lo) * (rank - lo_i)


def before_after(before: np.ndarray, after: np.ndarray, *, height: int | None = None,
                 titles: Sequence[str] = ("before", "after", "difference")) -> np.ndarray:
    """Before, after and their difference (:func:`image_difference`, or
    :func:`mask_difference` for two masks) side by side, titled (:func:`strip`)."""
    b, a = np.asarray(before), np.asarray(after)
    diff = mask_difference(b, a) if b.dtype == bool and a.dtype == bool else \
        image_difference(b, a)
    return strip([b, a, diff], titles=titles, height=height)


# --- layout ----------------------------------------------------------------------------------

def crop(a: np.ndarray, box: Sequence[float], pad: int = 0) -> np.ndarray:
    """``a[y0:y1, x0:x1]`` of an ``(x0, y0, x1, y1)`` box grown by ``pad`` pixels, clipped to
    the array."""
    arr = np.asarray(a)
    x0, y0, x1, y1 = (int(round(float(v))) for v in box)
    h, w = arr.shape[:2]
    return arr[max(0, y0 - pad):min(h, y1 + pad), max(0, x0 - pad):min(w, x1 + pad)]


def label(picture: np.ndarray, text: str, *, top: bool = False, scale: float = 0.36
          ) -> np.ndarray:
    """The picture with ``text`` in white on a darkened band at its bottom (or ``top``)."""
    out = _copy(picture)
    (_, th), base = cv2.getTextSize("Ag", _FONT, scale, 1)
    h = th + base + 4
    y = 0 if top else max(0, out.shape[0] - h)
    out[y:y + h] = (0.35 * out[y:y + h]).astype(np.uint8)
    cv2.putText(out, _text(text), (3, y + th + 2), _FONT, scale, (255, 255, 255), 1,
                cv2.LINE_AA)
    return out


def _resize_to_height(p: np.ndarray, height: int) -> np.ndarray:
    h, w = p.shape[:2]
    new_w = max(1, round(w * height / h))
    interp = cv2.INTER_NEAREST if h < height else cv2.INTER_AREA
    return cv2.resize(p, (new_w, height), interpolation=interp)


def strip(panels: Sequence[Any], *, titles: Sequence[str] = (), height: int | None = None,
          gap: int = 6, scale: float = 0.45) -> np.ndarray:
    """Pictures side by side on white, each ``height`` pixels high (default the first one's
    height), each with its title above it (``\\n`` starts a new line).

    A picture shown smaller than it is is resized by area averaging, one shown larger by
    repeating pixels (so a small mask stays sharp).
    """
    if not len(panels):
        raise ValueError("no panels to lay out")
    pics = [as_picture(p) for p in panels]
    height = int(height or pics[0].shape[0])
    names = [_text(titles[i]) if i < len(titles) else "" for i in range(len(pics))]
    (_, th), base = cv2.getTextSize("Ag", _FONT, scale, 1)
    line = th + base + 3
    top = 4 + line * max(n.count("\n") + 1 for n in names) if any(names) else 0
    tiles = []
    for p, name in zip(pics, names, strict=True):
        im = _resize_to_height(p, height)
        tile = np.full((height + top, im.shape[1], 3), 255, np.uint8)
        tile[top:] = im
        for k, text in enumerate(name.split("\n") if name else []):
            cv2.putText(tile, text, (2, 2 + th + k * line), _FONT, scale, (0, 0, 0), 1,
                        cv2.LINE_AA)
        tiles.append(tile)
    out = tiles[0]
    for t in tiles[1:]:
        out = np.hstack([out, np.full((out.shape[0], gap, 3), 255, np.uint8), t])
    return out


def show(*panels: Any, titles: Sequence[str] = (), height: int = 240, save: str | None = None,
         save_dir: str | Path | None = None) -> None:
    """Show pictures side by side in a notebook (:func:`strip`, displayed through IPython).

    With ``save_dir`` and ``save`` the strip is also written to ``save_dir/<save>.png``.
    Outside IPython nothing is displayed.
    """
    sheet = strip(panels, titles=titles, height=height)
    if save and save_dir:
        from facegen.io import save_image

        save_image(Path(save_dir) / f"{save}.png", sheet)
    try:
        from IPython.display import display
        from PIL import Image
    except ImportError:  # pragma: no cover - not in a notebook
        return
    display(Image.fromarray(sheet))


def grid(cells: Sequence[Any], *, cols: int, cell: tuple[int, int] | int | None = None,
         titles: Sequence[str] = (), header: str | None = None, gap: int = 4,
         top_titles: bool = False) -> np.ndarray:
    """A contact sheet: pictures in rows of ``cols`` on white.

    Parameters
    ----------
    cells : sequence of pictures
    cols : int
        Pictures per row.
    cell : int or (width, height), optional
        The size every picture is resized to (area averaging); an int is a square. Default:
        the first picture's size (the others must then have it too).
    titles : sequence of str, optional
        A label for each cell (:func:`label`), at its bottom (or top with ``top_titles``).
    header : str, optional
        A title over the whole sheet.
    gap : int
        White pixels around each cell (half on each side).
    """
    if cols < 1:
        raise ValueError(f"cols must be >= 1, got {cols}")
    pics = [as_picture(c) for c in cells]
    if cell is None:
        cw, ch = (pics[0].shape[1], pics[0].shape[0]) if pics else (1, 1)
    else:
        cw, ch = (cell, cell) if isinstance(cell, int) else (int(cell[0]), int(cell[1]))
    rows = max(1, math.ceil(len(pics) / cols))
    head = 28 if header else 0
    out = np.full((head + rows * (ch + gap), cols * (cw + gap), 3), 255, np.uint8)
    if header:
        cv2.putText(out, _text(header), (6, 21), _FONT, 0.7, (0, 0, 0), 2, cv2.LINE_AA)
    half = gap // 2
    for i, p in enumerate(pics):
        if p.shape[:2] != (ch, cw):
            p = cv2.resize(p, (cw, ch), interpolation=cv2.INTER_AREA)
        if i < len(titles) and titles[i]:
            p = label(p, titles[i], top=top_titles)
        r, c = divmod(i, cols)
        y, x = head + r * (ch + gap) + half, c * (cw + gap) + half
        out[y:y + ch, x:x + cw] = p
    return out
