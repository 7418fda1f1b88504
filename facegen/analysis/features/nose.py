"""Nose feature points (paper sections 2.3 and 3.1): the nostrils (dark) give
``nose_center``, Canny the wings ``nose_{r,l}_wing``, the vertical Sobel the bridge points
``nose_{r,l}_bridge``; searched between the eye line and the upper lip.
"""

from __future__ import annotations

import cv2
import numpy as np

from facegen.analysis.features._common import (
    Tracer,
    clip_box,
    components,
    require_maps,
    require_points,
)
from facegen.params import NoseParams

__all__ = ["bridge_points", "nose_box", "nose_stage", "nostrils", "wing_points"]


def nose_box(eye_r: tuple[float, float], eye_l: tuple[float, float], mouth_top_y: float,
             shape, *, half_width: float = NoseParams.box_half_width
             ) -> tuple[int, int, int, int]:
    """The nose search box: from the eye line to the upper lip, around the eyes' mid x.

    Parameters
    ----------
    eye_r, eye_l : (x, y)
        The eye centres.
    mouth_top_y : float
        The lip upper point's row.
    shape : tuple
    half_width : float, keyword-only
        Columns within this many eye distances of the eyes' mid x.

    Returns
    -------
    (x0, y0, x1, y1) : int

    Notes
    -----
    Section 2.3 of [1]_: "the nose can be found in the area from the center of the line
    connecting the two eyes and the upper part of the mouth".

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    """
    d = float(np.hypot(eye_l[0] - eye_r[0], eye_l[1] - eye_r[1]))
    mx = 0.5 * (eye_r[0] + eye_l[0])
    ey = 0.5 * (eye_r[1] + eye_l[1])
    return clip_box((mx - half_width * d, ey, mx + half_width * d, mouth_top_y), shape)


def nostrils(grey: np.ndarray, *, percentile: float = NoseParams.dark_percentile,
             axis_x: float | None = None, exclude: np.ndarray | None = None
             ) -> tuple[float, float] | None:
    """The nose centre from the nostrils: the darkest pixels of the lower nose box.

    Parameters
    ----------
    grey : ndarray of uint8 (h, w)
        The nose box (lower part).
    percentile : float, keyword-only
        Pixels at or below this percentile of the box are nostril candidates.
    axis_x : float, optional, keyword-only
        The face axis in box pixels (default: the box's middle column).
    exclude : ndarray of bool (h, w), optional, keyword-only
        Pixels that cannot be nostrils (the mouth, when the lip upper point is too high).

    Returns
    -------
    (x, y) or None
        ``y``: the lowest pixel of the nostrils; ``x``: the midpoint of the two nostrils (the
        largest dark blob each side of the axis); with one nostril only, the blob's centre
        when it straddles the axis, else the axis (ours).

    Notes
    -----
    Section 2.3 of [1]_: "the lowest points of the nostrils are used as the Y coordinate of
    the central point of the nose, and the central point of the nostrils is used as the X
    coordinate".

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    """
    if grey.size == 0:
        return None
    vals = grey[~exclude] if exclude is not None and (~exclude).any() else grey.ravel()
    t = np.percentile(vals, percentile)
    dark = grey < t if (grey < t).any() else grey <= t
    if exclude is not None:
        dark &= ~exclude
    comps = components(dark, min_area=2)
    if not comps:
        return None
    labels = comps[0]["labels"]
    mid = 0.5 * (grey.shape[1] - 1) if axis_x is None else axis_x
    # the largest dark blob on each side of the axis (one blob across it: its centre)
    left = [c for c in comps if c["centroid"][0] < mid]
    right = [c for c in comps if c["centroid"][0] >= mid]
    big = max(comps, key=lambda c: c["area"])
    if left and right:
        cl = max(left, key=lambda c: c["area"])
        cr = max(right, key=lambda c: c["area"])
        if min(cl["area"], cr["area"]) >= 0.2 * big["area"]:
            x = 0.5 * (cl["centroid"][0] + cr["centroid"][0])
            sel = (labels == cl["label"]) | (labels == cr["label"])
            y = float(np.flatnonzero(sel.any(axis=1))[-1])
            return float(x), y
    sel = labels == big["label"]
    y = float(np.flatnonzero(sel.any(axis=1))[-1])
    x = big["centroid"][0]
    bx0, _, bx1, _ = big["bbox"]
    if not bx0 <= mid < bx1:
        x = mid  # one nostril only: the face axis
    return float(x), y


def wing_points(canny: np.ndarray, center_xy: tuple[float, float], *, half_width: float,
                rows_above: float) -> tuple[tuple[float, float], tuple[float, float]] | None:
    """The nose wings: the outermost Canny pixels left and right of the nose centre.

    Parameters
    ----------
    canny : ndarray of bool (h, w)
        Over the nose box.
    center_xy : (x, y)
        The nose centre in box pixels.
    half_width, rows_above : float, keyword-only
        Search columns within ``half_width`` pixels of the centre, rows from ``rows_above``
        pixels above the centre down to it.

    Returns
    -------
    (right wing, left wing) : (x, y) each, or None
        The subject's right wing is on the image's left.

    Notes
    -----
    Section 2.3 of [1]_: "the positions scanned first are the points outside of the nose. If
    more than one leftmost and rightmost point exists, the points at the lowest position are
    the FPs of the nose wings".

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    """
    cx, cy = center_xy
    h, w = canny.shape
    r0, r1 = max(0, int(cy - rows_above)), min(h, int(cy) + 2)
    out = []
    for sign in (-1, 1):
        c_lo = int(round(cx)) if sign > 0 else max(0, int(round(cx - half_width)))
        c_hi = min(w, int(round(cx + half_width)) + 1) if sign > 0 else int(round(cx)) + 1
        sub = canny[r0:r1, c_lo:c_hi]
        cols = np.flatnonzero(sub.any(axis=0))
        # skip edges at the centre column itself
        cols = cols[np.abs(c_lo + cols - cx) >= 2]
        if cols.size == 0:
            return None
        c = int(cols[0] if sign < 0 else cols[-1])
        rows = np.flatnonzero(sub[:, c])
        out.append((float(c_lo + c), float(r0 + rows[-1])))
    return out[0], out[1]


def bridge_points(sobel: np.ndarray, row: float, x_range: tuple[float, float], *,
                  threshold: float = NoseParams.bridge_threshold, rows: int = 2
                  ) -> tuple[tuple[float, float], tuple[float, float]] | None:
    """The nose bridge points: the leftmost and rightmost strong vertical edges on a row.

    Parameters
    ----------
    sobel : ndarray of float32 (h, w)
        Vertical Sobel (``dI/dx``) over the nose box.
    row : float
        The bridge row (box pixels).
    x_range : (x0, x1)
        Columns searched (between the inner eye corners).
    threshold : float, keyword-only
        An edge is ``|Sobel|`` at least this share of the row's maximum.
    rows : int, keyword-only
        Rows averaged each side of ``row``.

    Returns
    -------
    (right bridge, left bridge) or None

    Notes
    -----
    Section 2.3 of [1]_: the bridge row is midway between the nose's centre and the eye
    centres; "the leftmost and rightmost points in the vertical Sobel operation are the nose
    bridge FPs".

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    """
    h, w = sobel.shape
    r = int(round(row))
    r0, r1 = max(0, r - rows), min(h, r + rows + 1)
    c0, c1 = max(0, int(np.floor(x_range[0]))), min(w, int(np.ceil(x_range[1])) + 1)
    if r0 >= r1 or c1 - c0 < 3:
        return None
    prof = np.abs(sobel[r0:r1, c0:c1]).mean(axis=0)
    top = float(prof.max())
    if top <= 0:
        return None
    cols = np.flatnonzero(prof >= threshold * top)
    if cols.size < 2 or cols[-1] - cols[0] < 2:
        return None
    return (float(c0 + cols[0]), float(row)), (float(c0 + cols[-1]), float(row))


def nose_stage(a) -> None:
    """Locate the nose centre, wings and bridge points.

    Adds map ``nose_band`` (bool, the search box) and info ``nose_box``.
    """
    require_maps(a, "nose", ("grey", "canny", "sobel"))
    p = a.params.nose
    tr = Tracer(a)
    shape = a.image.shape
    names = ["nose_center", "nose_r_wing", "nose_l_wing", "nose_r_bridge", "nose_l_bridge"]
    need = [f"eye_{s}_{k}" for s in "rl" for k in ("inner", "outer", "top", "bottom")]
    require_points(a, "nose", tuple(need) + ("mouth_top",), "nose needs the eyes and mouth")
    ec = {s: tuple(np.mean([a.points[f"eye_{s}_{k}"] for k in ("inner", "outer")], axis=0))
          for s in "rl"}
    box = nose_box(ec["r"], ec["l"], a.points["mouth_top"][1], shape, half_width=p.box_half_width)
    a.info["nose_box"] = box
    band = np.zeros(shape[:2], bool)
    x0, y0, x1, y1 = box
    band[y0:y1, x0:x1] = True
    a.maps["nose_band"] = band
    if x1 - x0 < 4 or y1 - y0 < 6:
        raise tr.give_up("nose", "nose box", "no room between the eyes and the mouth", names)
    d = float(np.hypot(ec["l"][0] - ec["r"][0], ec["l"][1] - ec["r"][1]))
    # nostrils: the lower half of the box
    # the lower half of the box, and (ours) the rows where nostrils are found on real and
    # synthetic faces: the nose centre lies 0.62-0.90 eye distances below the eye line, and a
    # mustache or an open mouth below that is darker than the nostrils
    eye_line = 0.5 * (ec["r"][1] + ec["l"][1])
    ly0 = max(y0 + (y1 - y0) // 2, int(np.floor(eye_line + p.nostril_rows[0] * d)))
    ly1 = min(y1, int(np.ceil(eye_line + p.nostril_rows[1] * d)) + 1)
    if ly1 - ly0 < 3:
        ly0, ly1 = y0 + (y1 - y0) // 2, y1
    axis = 0.5 * (ec["r"][0] + ec["l"][0]) - x0
    mouth = a.maps.get("mouth_mask")
    excl = None
    if mouth is not None:
        k = 2 * max(1, int(round(p.mouth_clearance * d))) + 1
        excl = cv2.dilate(mouth[ly0:ly1, x0:x1].astype(np.uint8), np.ones((k, k), np.uint8)) > 0
    c = nostrils(a.maps["grey"][ly0:ly1, x0:x1], percentile=p.dark_percentile, axis_x=axis,
                 exclude=excl)
    if c is None:
        raise tr.give_up("nose", "nostrils", "no dark nostrils between the eyes and the mouth",
                         names)
    center = (c[0] + x0, c[1] + ly0)
    tr.place("nose_center", center, "nose centre (nostrils)")
    canny = a.maps["canny"][y0:y1, x0:x1]
    local = (center[0] - x0, center[1] - y0)
    wings = wing_points(canny, local, half_width=p.wing_half_width * d,
                        rows_above=p.wing_rows * d)
    wing_rule = "nose wings (Canny)"
    if wings is None:
        # ours: a second look, twice as high above the nostrils
        wings = wing_points(canny, local, half_width=p.wing_half_width * d,
                            rows_above=2 * p.wing_rows * d)
        wing_rule = "nose wings (Canny, wider rows)"
    failed = None
    if wings is None:
        failed = tr.give_up("nose", "nose wings (Canny)", "no Canny edges beside the nostrils",
                            names[1:3])
    else:
        tr.place("nose_r_wing", (wings[0][0] + x0, wings[0][1] + y0), wing_rule)
        tr.place("nose_l_wing", (wings[1][0] + x0, wings[1][1] + y0), wing_rule)
    eye_y = 0.5 * (ec["r"][1] + ec["l"][1])
    row = 0.5 * (eye_y + center[1]) - y0
    xr = (a.points["eye_r_inner"][0] - x0, a.points["eye_l_inner"][0] - x0)
    br = bridge_points(a.maps["sobel"][y0:y1, x0:x1], row, xr, threshold=p.bridge_threshold)
    if br is None:
        raise tr.give_up("nose", "nose bridge (Sobel)", "no vertical edges on the bridge row",
                         names[3:])
    tr.place("nose_r_bridge", (br[0][0] + x0, br[0][1] + y0), "nose bridge (Sobel)")
    tr.place("nose_l_bridge", (br[1][0] + x0, br[1][1] + y0), "nose bridge (Sobel)")
    if failed is not None:
        raise failed    # the bridge points are kept (analyze(partial=True) returns them)
