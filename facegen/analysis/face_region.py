"""The face region (paper sections 2.3 and 3.1, and the fallback of the Conclusions).

From the cleaned skin component::

    width, row, left, right = face_width(component)       # the widest row (at the ears)
    center, axes = face_ellipse(component)                # 1.1 x width, hung from the top edge
    face, neck = neck_cut(component, bottom)              # below the ellipse is neck
    ratio = skin_ratio(skin, center, axes)                # Conclusions: is this a face at all?

:func:`find_face_region` tries the components in order of size until one passes the skin-ratio
test and returns a :class:`~facegen.analysis.FaceRegion` with the candidates it looked at.
Everything here is data (centres, axes, rows, masks); drawing is the front ends' business.

Departures from the paper (each a named parameter; :func:`paper_params` turns them all off):

- ``CleanupParams.reference_size = 240``: the 3x3 opening/closing is scaled with the image
  (3 at 240 px, 7 at 512 px, 11 at 900 px). At 512 px a 3x3 opening keeps the blond hair of
  skimage's astronaut (it passes Eq. 4 and Eq. 6) joined to the face, so the "top edge" is the
  top of the hair; the scaled element removes it (and thin ears).
- ``FaceRegionParams.neck_mode = "junction"``: the neck is cut where the jaw meets it
  (:func:`neck_junction`) when that is above the ellipse's bottom. With the 1.1 ratio alone
  the neck stayed in the face mask of every synthetic face (IoU 0.84-0.88 instead of >= 0.92).
- ``FaceRegionParams.length_mode = "measured"``: the ellipse runs from the top edge to the
  chin (the end of the component, or the junction plus ``chin_allowance``), clamped to the
  paper's range of ratios ``[1.05, 1.3]`` x width, instead of exactly 1.1 x width (1.1 left
  the astronaut's chin outside; the synthetic faces measure about 1.07 without ears).
- ``FaceRegionParams.reject_frame = True``: a component that reaches the top, left and
  right borders of the picture is a skin-coloured backdrop, not a face, whatever its skin
  ratio (the paper's test alone accepts such a backdrop: its ellipse is all "skin").
- ``FaceRegionParams.margin = 0.1``: the semi-axes are 10 % larger than the face, so that the
  region holds the face's outline points too (the widest row of the skin lies a few pixels
  inside the jaw line that a landmark detector marks).

``face_mask`` is the ellipse intersected with the chosen component (holes filled) above the
neck cut: the face's skin plus the eyes, brows and mouth that it encloses (the non-skin holes
the feature stages look for), without the background at the ellipse's edge nor the neck.
``face_ellipse`` is the ellipse alone.

Coordinates: points are ``(x, y)`` with the centre of pixel ``[row, col]`` at ``(col, row)``;
a pixel is inside the ellipse when its centre is (the rule of ``FaceRegion.mask``).

References
----------
.. [1] C.-Y. Sheu, W.-T. Hsieh, Y.-W. Shou, "Automatic Generation of Facial Expression Using
   Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014, sections 2.3 and 3.1
   and the Conclusions.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from facegen.analysis.cleanup import check_mask, component_mask, fill_holes
from facegen.analysis.records import FaceRegion
from facegen.errors import FaceNotFoundError, InvalidParamsError
from facegen.params import FaceRegionParams, Params

__all__ = [
    "ellipse_mask",
    "ellipse_window",
    "face_ellipse",
    "face_geometry",
    "face_region_stage",
    "face_width",
    "find_face_region",
    "neck_cut",
    "agrees_with_box",
    "neck_junction",
    "order_by_target",
    "region_from_box",
    "paper_params",
    "refusal",
    "region_of",
    "row_extents",
    "skin_ratio",
]


def row_extents(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Leftmost and rightmost column of the mask in each row (-1 where the row is empty).

    Parameters
    ----------
    mask : ndarray of bool, shape (H, W)

    Returns
    -------
    left, right : ndarray of int64, shape (H,)
    """
    m = check_mask(mask)
    w = m.shape[1]
    has = m.any(axis=1)
    left = np.where(has, m.argmax(axis=1), -1)
    right = np.where(has, w - 1 - m[:, ::-1].argmax(axis=1), -1)
    return left, right


def face_width(mask: np.ndarray) -> tuple[int, int, int, int]:
    """The face width: the widest horizontal extent of the face component.

    Parameters
    ----------
    mask : ndarray of bool, shape (H, W)
        The face component (hole-filled).

    Returns
    -------
    width : int
        ``right - left + 1`` of the widest row, pixels (0 for an empty mask).
    row, left, right : int
        That row (the first one when several tie) and its outermost columns.

    Notes
    -----
    Section 2.3 of [1]_: "The face area can be obtained using the face width based on the
    maximum length from the left to the right side of the face"; section 3.1: "the face width
    is at its widest at the line connecting both ears".

    References
    ----------
    .. [1] Sheu, Hsieh, Shou (2014), sections 2.3 and 3.1.
    """
    left, right = row_extents(mask)
    ext = np.where(left >= 0, right - left + 1, 0)
    row = int(ext.argmax())
    return int(ext[row]), row, int(left[row]), int(right[row])


def face_ellipse(mask: np.ndarray, *, aspect_ratio: float = FaceRegionParams.aspect_ratio,
                 ) -> tuple[tuple[float, float], tuple[float, float]]:
    """The face ellipse: face width as minor axis, ``aspect_ratio`` x width as major axis,
    hung from the top edge of the component.

    Parameters
    ----------
    mask : ndarray of bool, shape (H, W)
        The face component.
    aspect_ratio : float, optional
        Face length / face width, default 1.1 (section 3.1: 1.3 with hair, 1.1 without,
        1.05 with a covered forehead).

    Returns
    -------
    center : (cx, cy)
        ``cx`` is the middle of the widest row; ``cy = top - 0.5 + ay``: the ellipse touches
        the top edge of the component's first row.
    axes : (ax, ay)
        Semi-axes: ``width / 2`` and ``aspect_ratio * width / 2``.

    Raises
    ------
    FaceNotFoundError
        For an empty mask (reason ``"no_skin_region"``).

    Notes
    -----
    Section 3.1 of [1]_: "Face aspect ratio is delineated by the top edge of the face and the
    face width ... The possible face area can be described by an oval, with the face length as
    the long axis and face width as the short axis."

    References
    ----------
    .. [1] Sheu, Hsieh, Shou (2014), sections 2.3 and 3.1.
    """
    m = check_mask(mask)
    width, _, left, right = face_width(m)
    if width == 0:
        raise FaceNotFoundError("the face component is empty; nothing to fit an ellipse to",
                                reason="no_skin_region")
    top = int(m.any(axis=1).argmax())
    ax = width / 2.0
    ay = aspect_ratio * width / 2.0
    return ((left + right) / 2.0, top - 0.5 + ay), (ax, ay)


def _ellipse_box(shape: tuple[int, ...], center, axes) -> tuple[int, int, int, int]:
    """Integer (x0, y0, x1, y1), exclusive ends, of the pixels whose centres may lie in the
    ellipse, clipped to the image."""
    h, w = shape[:2]
    cx, cy = center
    ax, ay = axes
    x0 = max(0, math.ceil(cx - ax))
    x1 = min(w, math.floor(cx + ax) + 1)
    y0 = max(0, math.ceil(cy - ay))
    y1 = min(h, math.floor(cy + ay) + 1)
    return x0, y0, max(x0, x1), max(y0, y1)


def ellipse_mask(shape: tuple[int, ...], center: tuple[float, float],
                 axes: tuple[float, float]) -> np.ndarray:
    """Bool ``(H, W)`` mask of an axis-aligned ellipse (pixel centres inside or on it).

    Parameters
    ----------
    shape : tuple
        ``(H, W)`` or ``(H, W, 3)`` of the image.
    center : (cx, cy)
        Centre, pixels (``x`` = column of the pixel centre).
    axes : (ax, ay)
        Semi-axes, pixels.

    Returns
    -------
    ndarray of bool, shape (H, W)
        ``((x - cx) / ax)^2 + ((y - cy) / ay)^2 <= 1``: the same pixels as
        :meth:`FaceRegion.mask`, computed on the ellipse's box only (faster).

    Notes
    -----
    The oval of section 2.3 of [1]_.

    References
    ----------
    .. [1] Sheu, Hsieh, Shou (2014), section 2.3.
    """
    h, w = shape[:2]
    out = np.zeros((h, w), bool)
    ax, ay = axes
    if ax <= 0 or ay <= 0:
        return out
    x0, y0, x1, y1 = _ellipse_box(shape, center, axes)
    if x1 <= x0 or y1 <= y0:
        return out
    out[y0:y1, x0:x1] = ellipse_window((x0, y0, x1, y1), center, axes)
    return out


def ellipse_window(box: tuple[int, int, int, int], center: tuple[float, float],
                   axes: tuple[float, float]) -> np.ndarray:
    """Bool ``(y1 - y0, x1 - x0)`` mask of an axis-aligned ellipse over the pixel box
    ``(x0, y0, x1, y1)`` (exclusive ends), in image coordinates: the pixels of
    :func:`ellipse_mask` inside that box."""
    x0, y0, x1, y1 = box
    dx = (np.arange(x0, x1, dtype=np.float64) - center[0]) / axes[0]
    dy = (np.arange(y0, y1, dtype=np.float64) - center[1]) / axes[1]
    return (dy[:, None] ** 2 + dx[None, :] ** 2) <= 1.0


def neck_cut(mask: np.ndarray, bottom: int) -> tuple[np.ndarray, np.ndarray]:
    """Split the face component below row ``bottom``: ``(face, neck)``.

    Parameters
    ----------
    mask : ndarray of bool, shape (H, W)
        The face component.
    bottom : int
        The last face row: the ellipse's lowest pixel row (``floor(cy + ay)``, the paper) or
        the neck junction (``FaceRegion.bottom`` holds the one in use).

    Returns
    -------
    face : ndarray of bool
        The component down to row ``bottom``.
    neck : ndarray of bool
        The component below it.

    Notes
    -----
    Section 3.1 of [1]_: the chin contour from Canny edges is too broken to separate face and
    neck, "therefore, the face aspect ratio is used as the segmentation standard".

    References
    ----------
    .. [1] Sheu, Hsieh, Shou (2014), section 3.1.
    """
    m = check_mask(mask)
    cut = min(max(int(bottom) + 1, 0), m.shape[0])  # first neck row
    face = m.copy()
    face[cut:] = False
    neck = np.zeros_like(m)
    neck[cut:] = m[cut:]
    return face, neck


def neck_junction(mask: np.ndarray, *,
                  width_fraction: float = FaceRegionParams.neck_width_fraction,
                  window: float = 0.04, stall: float = 0.25, neck_length: float = 0.15,
                  neck_keep: float = 0.8, neck_end: float = 0.95) -> int | None:
    """The row where the jaw meets the neck, from the component's row extents.

    Below the widest row the extent shrinks along the jaw and then stays about constant down
    the neck. The junction is the first row below the widest row that is at most
    ``width_fraction`` x width wide and from which the extent shrinks by less than ``stall``
    pixels per row over the next ``window`` x width rows, and below which the component goes
    on for ``neck_length`` x width rows at least ``neck_keep`` times as wide, ending at least
    ``neck_end`` times as wide (a neck, which widens towards the shoulders, not the last rows
    of a broad chin, which narrow). None when there is no such row (no neck: the component ends
    at the chin).

    Parameters
    ----------
    mask : ndarray of bool, shape (H, W)
        The face component.
    width_fraction : float, optional
        Default 0.65.
    window, stall : float, optional
        Look-ahead in face widths (0.04) and the largest shrink rate that counts as "no longer
        shrinking" (0.25 pixel of width per row).
    neck_length, neck_keep, neck_end : float, optional
        How far the neck must go on (0.15 face widths), how wide it must stay there (0.8 of
        the width at the junction) and how wide it must be at that distance (0.95).

    Returns
    -------
    int or None

    Notes
    -----
    Ours: section 3.1 of [1]_ cuts the neck by the 1.1 aspect ratio alone, which leaves the
    neck in the face when the width (at the ears) and the length from the top edge do not
    follow that ratio. Used when ``FaceRegionParams.neck_mode == "junction"``.

    References
    ----------
    .. [1] Sheu, Hsieh, Shou (2014), section 3.1.
    """
    left, right = row_extents(mask)
    ext = np.where(left >= 0, right - left + 1, 0).astype(np.float64)
    width = ext.max()
    if width <= 0:
        return None
    widest = int(ext.argmax())
    k = max(2, int(round(window * width)))
    n = max(k, int(round(neck_length * width)))
    ys = np.arange(widest, ext.size - n)
    if ys.size == 0:
        return None
    shrink = ext[ys + k] - ext[ys]
    # narrowest row over the n rows below each row
    below = np.lib.stride_tricks.sliding_window_view(ext, n + 1).min(axis=1)[ys]
    ok = ((ext[ys] > 0) & (ext[ys] <= width_fraction * width) & (shrink >= -stall * k)
          & (below >= neck_keep * ext[ys]) & (ext[ys + n] >= neck_end * ext[ys]))
    hits = ys[ok]
    return int(hits[0]) if hits.size else None


def skin_ratio(skin: np.ndarray, center: tuple[float, float], axes: tuple[float, float],
               ) -> float:
    """Share of skin pixels among the ellipse's pixels inside the image (0 when none).

    Parameters
    ----------
    skin : ndarray of bool, shape (H, W)
        The skin mask (Eq. 4 AND Eq. 6).
    center, axes : the ellipse.

    Returns
    -------
    float
        In [0, 1]. Pixels of the ellipse outside the image are not counted (a face cut by
        the image border keeps its ratio).

    Notes
    -----
    The test of the Conclusions of [1]_: "the percentage of pixels judged as skin color inside
    the oval is tested. If the number of skin color pixels is too low, the area is not the
    face area."

    References
    ----------
    .. [1] Sheu, Hsieh, Shou (2014), Conclusions.
    """
    s = check_mask(skin, "skin")
    x0, y0, x1, y1 = _ellipse_box(s.shape, center, axes)
    if x1 <= x0 or y1 <= y0:
        return 0.0
    win = ellipse_mask((y1 - y0, x1 - x0), (center[0] - x0, center[1] - y0), axes)
    n = int(np.count_nonzero(win))
    if n == 0:
        return 0.0
    return int(np.count_nonzero(s[y0:y1, x0:x1] & win)) / n


def region_of(component: np.ndarray, skin: np.ndarray, *,
              params: FaceRegionParams | None = None, label: int = 0, rank: int = 0,
              ) -> FaceRegion:
    """The :class:`FaceRegion` of one (hole-filled) component mask.

    With the default ``length_mode="ratio"`` the ellipse is the paper's (:func:`face_ellipse`).
    With ``"measured"`` its length runs from the top edge to the chin (the end of the
    component, or the neck junction plus ``chin_allowance`` x width), clamped to
    ``[min_aspect_ratio, max_aspect_ratio]`` x width. ``margin`` enlarges both semi-axes about
    the centre. ``bottom`` is the neck-cut row: the ellipse's lowest pixel row, or (with
    ``neck_mode="junction"``) the junction plus the chin allowance when that is higher.
    ``bbox`` is the ellipse's pixel box clipped to the image and to the neck cut (``x1``/``y1``
    exclusive).
    """
    p = params or FaceRegionParams()
    m = check_mask(component)
    h = m.shape[0]
    (cx, cy), (ax, ay) = face_ellipse(m, aspect_ratio=p.aspect_ratio)
    width = 2.0 * ax
    rows = np.flatnonzero(m.any(axis=1))
    top, last = int(rows[0]), int(rows[-1])
    junction = neck_junction(m, width_fraction=p.neck_width_fraction)
    chin = last if junction is None else junction + p.chin_allowance * width
    if p.length_mode == "measured":
        length = min(max(chin + 0.5 - (top - 0.5), p.min_aspect_ratio * width),
                     p.max_aspect_ratio * width)
        ay = length / 2.0
        cy = top - 0.5 + ay
    elif p.length_mode != "ratio":
        raise InvalidParamsError(
            f"face.length_mode must be 'ratio' or 'measured', got {p.length_mode!r}")
    if p.neck_mode not in ("junction", "ellipse"):
        raise InvalidParamsError(
            f"face.neck_mode must be 'junction' or 'ellipse', got {p.neck_mode!r}")
    ax *= 1.0 + p.margin
    ay *= 1.0 + p.margin
    bottom = math.floor(cy + ay)
    if p.neck_mode == "junction" and junction is not None:
        bottom = min(bottom, math.floor(chin))
    bottom = min(h - 1, bottom)
    x0, y0, x1, y1 = _ellipse_box(m.shape, (cx, cy), (ax, ay))
    y1 = max(y0, min(y1, bottom + 1))
    return FaceRegion(bbox=(x0, y0, x1, y1), center=(float(cx), float(cy)),
                      axes=(float(ax), float(ay)), top=top, bottom=int(bottom),
                      width=float(width), length=float(2.0 * ay / (1.0 + p.margin)),
                      label=int(label), skin_ratio=float(skin_ratio(skin, (cx, cy), (ax, ay))),
                      rank=int(rank))


def paper_params(params: Params | None = None) -> Params:
    """``params`` (default: the defaults) with every departure of this module turned off:
    the fixed 3x3 element, the 1.1 ratio, the neck cut at the ellipse, no margin, no
    backdrop test."""
    p = params or Params()
    return p.replace(cleanup={"reference_size": 0},
                     face={"length_mode": "ratio", "neck_mode": "ellipse", "margin": 0.0,
                           "reject_frame": False})


def order_by_target(labels: np.ndarray, components: list[dict[str, Any]],
                    target: tuple[float, float, float, float]) -> list[dict[str, Any]]:
    """The components reordered for a chosen face: by how many of their pixels lie in the
    ``target`` box (x0, y0, x1, y1), most first; those with none keep their order of size
    after them (ours: the candidate that :func:`facegen.find_faces` chose, or a box a user
    drew, picks the component instead of the paper's "largest")."""
    h, w = labels.shape
    x0, y0, x1, y1 = target
    r0, r1 = max(0, int(np.floor(y0))), min(h, int(np.ceil(y1)))
    c0, c1 = max(0, int(np.floor(x0))), min(w, int(np.ceil(x1)))
    if r1 <= r0 or c1 <= c0 or not components:
        return list(components)
    n = max(c["label"] for c in components) + 1
    counts = np.bincount(labels[r0:r1, c0:c1].ravel(), minlength=n)
    inside = [c for c in components if c["label"] < counts.size and counts[c["label"]] > 0]
    inside.sort(key=lambda c: -counts[c["label"]])
    rest = [c for c in components if c not in inside]
    return inside + rest


def refusal(region: FaceRegion, comp: dict[str, Any], shape: tuple[int, ...], *,
            params: FaceRegionParams | None = None) -> str:
    """Why a component's face region is no face ("" when it passes): ``"too_small"``
    (narrower than ``min_face_width`` or under ``min_face_fraction`` of the image),
    ``"background"`` (with ``reject_frame``: it reaches the top, left and right borders, a
    backdrop) or ``"low_skin_ratio"`` (the Conclusions' skin-ratio test)."""
    p = params or FaceRegionParams()
    x0, y0, x1, _ = comp["bbox"]
    if region.width < p.min_face_width or comp["area"] < p.min_face_fraction * shape[0] * shape[1]:
        return "too_small"
    if p.reject_frame and y0 == 0 and x0 == 0 and x1 == shape[1]:
        return "background"
    if region.skin_ratio < p.min_skin_ratio:
        return "low_skin_ratio"
    return ""


def find_face_region(skin: np.ndarray, labels: np.ndarray, components: list[dict[str, Any]],
                     *, params: FaceRegionParams | None = None,
                     target: tuple[float, float, float, float] | None = None,
                     ) -> tuple[FaceRegion, np.ndarray, list[dict[str, Any]]]:
    """The face region with the fallback of the Conclusions.

    Parameters
    ----------
    skin : ndarray of bool, shape (H, W)
        The skin mask (Eq. 4 AND Eq. 6), for the skin ratio.
    labels : ndarray of int32, shape (H, W)
        Component labels (:func:`facegen.analysis.cleanup.label_components`).
    components : list of dict
        The components, largest first (after small-area removal).
    params : FaceRegionParams, optional
    target : (x0, y0, x1, y1), optional
        The chosen face's box: the components are tried in the order of
        :func:`order_by_target` instead of size.

    Returns
    -------
    region : FaceRegion
        The first component (by size, at most ``max_candidates`` tried) whose ellipse holds at
        least ``min_skin_ratio`` skin and whose width is at least ``min_face_width`` pixels.
    component : ndarray of bool, shape (H, W)
        That component, holes filled.
    candidates : list of dict
        Every component tried: ``label``, ``rank``, ``area``, ``width``, ``skin_ratio``,
        ``accepted`` and ``reason`` (why it was refused, "" when accepted).

    Raises
    ------
    FaceNotFoundError
        ``reason="no_skin_region"`` when there is no component, ``"too_small"`` when every
        candidate is narrower than ``min_face_width``, ``"background"`` when every candidate
        reaches the top, left and right borders (with ``reject_frame``),
        ``"low_skin_ratio"`` otherwise.

    Notes
    -----
    The Conclusions of [1]_: when a skin-coloured background is the largest block, "the
    percentage of pixels judged as skin color inside the oval is tested ... Labeling
    statistics are then used to determine the candidate areas in descending order".

    References
    ----------
    .. [1] Sheu, Hsieh, Shou (2014), Conclusions.
    """
    p = params or FaceRegionParams()
    s = check_mask(skin, "skin")
    if not components:
        raise FaceNotFoundError("no skin region to take as the face; use a well-lit colour "
                                "photo of a face", reason="no_skin_region")
    if target is not None:
        components = order_by_target(labels, components, target)
    candidates: list[dict[str, Any]] = []
    for rank, comp in enumerate(components[:max(1, p.max_candidates)]):
        mask = component_mask(labels, comp, fill=True)
        region = region_of(mask, s, params=p, label=comp["label"], rank=rank)
        reason = refusal(region, comp, s.shape, params=p)
        candidates.append({"label": comp["label"], "rank": rank, "area": comp["area"],
                           "width": region.width, "skin_ratio": round(region.skin_ratio, 4),
                           "accepted": not reason, "reason": reason})
        if not reason:
            return region, mask, candidates
    if all(c["reason"] == "background" for c in candidates):
        exc = FaceNotFoundError(
            "the only skin-coloured region is the background (it reaches the top, left and "
            "right borders); use a photo with a background that is not skin-coloured",
            reason="background")
    elif all(c["reason"] == "too_small" for c in candidates):
        widest = max(c["width"] for c in candidates)
        exc = FaceNotFoundError(
            f"the skin regions are too small for a face (widest {widest:.0f} px, need "
            f"{p.min_face_width}); use a photo where the face is larger",
            reason="too_small")
    else:
        # the skin-ratio test is what refused the regions of a face's size
        low = [c for c in candidates if c["reason"] == "low_skin_ratio"] or candidates
        best = max(c["skin_ratio"] for c in low)
        others = len(candidates) - len(low)
        exc = FaceNotFoundError(
            f"no skin region looks like a face: the best ellipse is {best:.0%} skin, below "
            f"{p.min_skin_ratio:.0%} ({len(low)} tried"
            + (f"; {others} more too small or the background" if others else "")
            + "); use a frontal, well-lit photo or lower face.min_skin_ratio",
            reason="low_skin_ratio")
    exc.candidates = candidates
    raise exc


def region_from_box(box: tuple[float, float, float, float], skin: np.ndarray, *,
                    params: FaceRegionParams | None = None) -> FaceRegion:
    """A face region built from a face detector's box instead of a skin component (ours).

    For OpenCV's frontal cascade the face's top edge (the hairline) lies about at the box's
    top, the chin about ``chin`` = 1.1 box heights below it, and the face (ear to ear, the
    paper's widest row) is about 0.9 box widths wide: measured on the synthetic faces' exact
    points (eye line at 0.42, chin at 1.07 box heights) and close to a 68-point detector's on
    real photos. The ellipse spans that, enlarged by ``margin`` like :func:`region_of`'s.
    """
    p = params or FaceRegionParams()
    h, w = skin.shape[:2]
    x0, y0, x1, y1 = (float(v) for v in box)
    bw, bh = x1 - x0, y1 - y0
    width = 0.9 * bw
    top = y0
    length = 1.1 * bh
    cx, cy = (x0 + x1) / 2.0 - 0.5, top - 0.5 + length / 2.0
    ax, ay = width / 2.0 * (1.0 + p.margin), length / 2.0 * (1.0 + p.margin)
    bottom = min(h - 1, math.floor(cy + ay))
    ex0, ey0, ex1, ey1 = _ellipse_box(skin.shape, (cx, cy), (ax, ay))
    ey1 = max(ey0, min(ey1, bottom + 1))
    return FaceRegion(bbox=(ex0, ey0, ex1, ey1), center=(float(cx), float(cy)),
                      axes=(float(ax), float(ay)), top=int(max(0, round(top))),
                      bottom=int(bottom), width=float(width), length=float(length), label=0,
                      skin_ratio=float(skin_ratio(skin, (cx, cy), (ax, ay))), rank=-1)


def agrees_with_box(region: FaceRegion, box: tuple[float, float, float, float]) -> bool:
    """Whether a skin component's face region fits a detector's face box (ours): its centre
    within a quarter box width of the box's, its width 0.7-1.6 box widths, its top edge
    between 0.8 box heights above the box and a quarter below its top."""
    x0, y0, x1, y1 = box
    bw, bh = x1 - x0, y1 - y0
    return (abs(region.center[0] - (x0 + x1) / 2.0) <= 0.25 * bw
            and 0.7 * bw <= region.width <= 1.6 * bw
            and y0 - 0.8 * bh <= region.top <= y0 + 0.25 * bh)


def face_region_stage(a) -> None:
    """Pipeline stage ``face``: sets ``a.face`` and adds maps ``face_mask``,
    ``face_ellipse`` and ``neck``; ``info["face_candidates"]`` lists the components tried and
    ``info["face_geometry"]`` the construction (:func:`face_geometry`).

    ``face_mask`` is the ellipse intersected with the chosen component with its holes filled:
    the face's skin plus the eyes, brows and mouth it encloses (the non-skin holes the feature
    stages look for), without the background at the ellipse's edge nor the neck.
    ``face_ellipse`` is the ellipse alone (``a.face.mask(shape)``).
    """
    p: FaceRegionParams = a.params.face
    skin = a.maps["skin"]
    prior = a.info.get("face_prior")
    use_prior = prior is not None and p.prior_check
    if use_prior and not a.info.get("components"):
        # no skin region at all (very dark or very light skin, weak light): the prior's box
        a.info["face_candidates"] = []
        _region_from_prior(a, prior, p)
        return
    try:
        region, comp, cands = find_face_region(skin, a.maps["labels"],
                                               a.info.get("components", []), params=p,
                                               target=a.info.get("face_target"))
    except FaceNotFoundError as exc:
        a.info["face_candidates"] = getattr(exc, "candidates", [])
        if not use_prior:
            raise
        # skin regions, none of them a face (a grey or washed-out face, only a hand or the
        # neck skin-coloured): the detector's face stands in, as when there is no skin
        a.info["face_region_refused"] = exc.reason
        _region_from_prior(a, prior, p)
        return
    a.info["face_candidates"] = cands
    if use_prior and not agrees_with_box(region, prior):
        # the skin component is not this face (a hand, hair, a broken-up face)
        _region_from_prior(a, prior, p)
        return
    a.info["face_region_from"] = "skin"
    _set_region(a, region, comp, p)


def _region_from_prior(a, prior, p: FaceRegionParams) -> None:
    """The face region from the prior's box; its "component" is the skin inside it."""
    skin = a.maps["skin"]
    a.info["face_region_from"] = "prior"
    region = region_from_box(prior, skin, params=p)
    _set_region(a, region, fill_holes(a.maps["closed"] & region.mask(skin.shape)), p)


def _set_region(a, region: FaceRegion, comp: np.ndarray, p: FaceRegionParams) -> None:
    skin = a.maps["skin"]
    ell = ellipse_mask(skin.shape, region.center, region.axes)
    if a.info.get("face_region_from") == "prior" and comp.sum() < 0.2 * ell.sum():
        comp = ell        # hardly any skin in the prior's ellipse: the ellipse is the face
    face, neck = neck_cut(comp, region.bottom)
    a.face = region
    a.maps["face_ellipse"] = ell
    a.maps["face_mask"] = ell & face
    a.maps["neck"] = neck
    a.info["face_geometry"] = face_geometry(comp, region, params=p)


def face_geometry(component: np.ndarray, region: FaceRegion, *,
                  params: FaceRegionParams | None = None) -> dict[str, Any]:
    """Plain data for drawing the construction of a face region (the workbench draws it).

    Returns
    -------
    dict
        ``ellipse``: ``{"center": [cx, cy], "axes": [ax, ay], "angle": 0}`` (the layout of
        the synthetic truth); ``top`` and ``bottom`` rows; ``widest_row``: ``[row, left,
        right]`` (the face width); ``junction``: the jaw/neck row or None; ``width``,
        ``length``, ``skin_ratio``, ``rank``.
    """
    p = params or FaceRegionParams()
    width, row, left, right = face_width(component)
    return {"ellipse": {"center": list(region.center), "axes": list(region.axes), "angle": 0.0},
            "top": region.top, "bottom": region.bottom, "widest_row": [row, left, right],
            "junction": neck_junction(component, width_fraction=p.neck_width_fraction),
            "width": region.width, "length": region.length, "skin_ratio": region.skin_ratio,
            "rank": region.rank}
