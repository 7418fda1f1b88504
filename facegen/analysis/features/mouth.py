"""Mouth feature points (paper sections 2.3 and 3.1) from the binarised MouthMap (Eq. 10) and
the lip colour (Eq. 8-9) in the lower half of the face; and ``face_bottom``.

Points: ``mouth_{r,l}_corner``, ``mouth_top``, ``mouth_bottom``, ``mouth_center``,
``mouth_{r,l}_upper`` and ``mouth_{r,l}_lower`` (the four mid points), ``face_bottom``.
"""

from __future__ import annotations

import cv2
import numpy as np

from facegen.analysis.cleanup import fill_holes
from facegen.analysis.features._common import (
    Tracer,
    clip_box,
    components,
    ellipse_mask,
    require_maps,
)
from facegen.analysis.records import colour_image
from facegen.params import MouthParams

__all__ = ["chin_arc_profile", "chin_point", "extend_corner", "locate_chin", "mouth_box",
           "mouth_mask", "mouth_points_of_mask", "mouth_stage", "teeth_mask"]


def mouth_box(face, shape, *, half_width: float = MouthParams.box_half_width,
              top: float = MouthParams.box_top, bottom: float = MouthParams.box_bottom,
              eyes: tuple[tuple[float, float], tuple[float, float]] | None = None,
              rows_from_eyes: tuple[float, float] = MouthParams.rows_from_eyes
              ) -> tuple[int, int, int, int]:
    """The mouth search box: the lower half of the face region, around its axis; or, when
    the eyes are known, a box below them.

    Parameters
    ----------
    face : FaceRegion
    shape : tuple
    half_width : float, keyword-only
        Columns within this share of the face width from the axis (the face axis, or the
        eyes' mid x).
    top, bottom : float, keyword-only
        Rows ``face.top + top * length`` to ``face.top + bottom * length`` (the paper's lower
        half).
    eyes : ((x, y), (x, y)), optional, keyword-only
        The two eye centres. When given, the rows are ``rows_from_eyes`` eye distances below
        the eye line instead (ours: the face region's lower half misses the mouth whenever
        hair of skin colour moves its top edge up).
    rows_from_eyes : (float, float), keyword-only

    Returns
    -------
    (x0, y0, x1, y1) : int

    Notes
    -----
    Section 2.3 of [1]_: the lip-coloured parts "should be in the lower half of the face".

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    """
    if eyes is not None:
        (rx, ry), (lx, ly) = eyes
        d = float(np.hypot(lx - rx, ly - ry))
        ey = 0.5 * (ry + ly)
        cx = 0.5 * (rx + lx)
        return clip_box((cx - half_width * face.width, ey + rows_from_eyes[0] * d,
                         cx + half_width * face.width, ey + rows_from_eyes[1] * d), shape)
    cx = face.center[0]
    return clip_box((cx - half_width * face.width, face.top + top * face.length,
                     cx + half_width * face.width, face.top + bottom * face.length), shape)


def mouth_mask(mouthmap: np.ndarray, lip_color: np.ndarray | None = None, *,
               threshold: float = MouthParams.mouthmap_threshold,
               low_threshold: float = MouthParams.mouthmap_low_threshold,
               lip_reach: float = 3.0, lip_gap: float = 0.0,
               reference_percentile: float = MouthParams.mouthmap_reference,
               teeth: np.ndarray | None = None, min_area: int = 4) -> np.ndarray:
    """The mouth: the largest connected region of the binarised MouthMap (with the lip
    colour pixels when given), holes filled.

    Parameters
    ----------
    mouthmap : ndarray of float32 (h, w)
        Eq. 10 over the search box.
    lip_color : ndarray of bool (h, w), optional
        Eq. 8-9; added to the binarised MouthMap within ``lip_reach`` pixels of it.
    threshold : float, keyword-only
        Binarisation at this share of the box's MouthMap maximum.
    reference_percentile : float, keyword-only
        The "maximum" is this percentile of the box (ours: 100 is the paper's maximum, which
        a few bright gum or lip-gloss pixels can set far above the rest of the lips).
    low_threshold : float, keyword-only
        Hysteresis (ours): pixels above this share of the maximum count when connected to
        pixels above ``threshold``; ``low_threshold >= threshold`` is the paper's single
        binarisation.
    lip_reach : float, keyword-only
        How far (pixels) from the binarised MouthMap a lip-colour pixel may be (ours: on
        reddish skin Eq. 8-9 accept much of the cheeks and chin).
    lip_gap : float, keyword-only
        A second seeded component (the other lip, parted by teeth or a dark lip line) within
        this many pixels above or below the main one joins it, and the gap between them is
        closed (ours). 0: the main component only.
    teeth : ndarray of bool (h, w), optional, keyword-only
        Bright, colourless pixels (:func:`teeth_mask`); those within ``lip_gap`` of the
        binarised MouthMap join the mouth (ours: in an open smile the MouthMap marks only the
        gums and the lips' edges, not the teeth between them).
    min_area : int, keyword-only

    Returns
    -------
    ndarray of bool (h, w)

    Notes
    -----
    Section 2.3 of [1]_: connected-component labelling of the lip colour gives the mouth's
    range; the binarised MouthMap and the lip mask "are compared and combined". Here the
    MouthMap is the seed and lip-colour pixels near it are added; a closing with a
    flat 3x3 joins the two lips across a dark lip line.

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    """
    if mouthmap.size == 0:
        return np.zeros(mouthmap.shape, bool)
    top = float(np.percentile(mouthmap, reference_percentile)) if reference_percentile < 100 \
        else float(mouthmap.max())
    if top <= 0:
        top = float(mouthmap.max())
    if top <= 0:
        return np.zeros(mouthmap.shape, bool)
    seed = mouthmap >= threshold * top
    m = mouthmap >= low_threshold * top if 0 < low_threshold < threshold else seed.copy()
    if lip_color is not None and lip_reach > 0:
        k = 2 * int(lip_reach) + 1
        near = cv2.dilate(seed.astype(np.uint8), np.ones((k, k), np.uint8)) > 0
        m |= lip_color & near
    if teeth is not None and lip_gap > 0:
        k = 2 * int(lip_gap) + 1
        near = cv2.dilate(seed.astype(np.uint8), np.ones((k, k), np.uint8)) > 0
        m |= teeth & near
        seed = seed | (teeth & near)
    m = cv2.morphologyEx(m.astype(np.uint8), cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8)) > 0
    comps = components(m, min_area=min_area)
    if not comps:
        return np.zeros(mouthmap.shape, bool)
    labels = comps[0]["labels"]
    # hysteresis: only components holding seed pixels; the main one has the most
    counts = np.bincount(labels[seed], minlength=labels.max() + 1)
    by_label = {c["label"]: c for c in comps}
    kept = np.zeros(counts.size, bool)
    kept[list(by_label)] = True
    counts[~kept] = 0          # seeds in components below min_area do not choose the main one
    if counts.size <= 1 or counts[1:].max() == 0:
        return np.zeros(mouthmap.shape, bool)
    main = int(np.argmax(counts[1:]) + 1)
    mx0, my0, mx1, my1 = by_label[main]["bbox"]
    keep = labels == main
    # the other lip: a seeded component above or below the main one, overlapping it in x
    for c in comps:
        if c["label"] == main or counts[c["label"]] < 0.15 * counts[main]:
            continue
        x0, y0, x1, y1 = c["bbox"]
        overlap = min(x1, mx1) - max(x0, mx0)
        vgap = max(y0 - my1, my0 - y1, 0)
        if overlap >= 0.3 * min(x1 - x0, mx1 - mx0) and vgap <= lip_gap:
            keep |= labels == c["label"]
    if lip_gap > 0 and keep.any():
        kv = 2 * int(lip_gap) + 1
        keep = cv2.morphologyEx(keep.astype(np.uint8), cv2.MORPH_CLOSE,
                                np.ones((kv, 1), np.uint8)) > 0
    # fill holes (teeth, the dark gap of an open mouth)
    return fill_holes(keep)


def teeth_mask(rgb: np.ndarray, *, min_value: float = MouthParams.teeth_min_value,
               max_saturation: float = MouthParams.teeth_max_saturation) -> np.ndarray:
    """Bright, nearly colourless pixels: teeth (and eye whites, specular highlights).

    Parameters
    ----------
    rgb : ndarray of uint8 (h, w, 3)
    min_value : float, keyword-only
        HSV value (max of R, G, B) at least this (0-255).
    max_saturation : float, keyword-only
        HSV saturation at most this (0-1).

    Returns
    -------
    ndarray of bool (h, w)

    Notes
    -----
    Ours: not in [1]_, whose mouth is the lip colour and the MouthMap; used only near the
    binarised MouthMap.

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    """
    f = rgb.astype(np.float32)
    v = f.max(axis=2)
    sat = (v - f.min(axis=2)) / np.maximum(v, 1.0)
    return (v >= min_value) & (sat <= max_saturation)


def mouth_points_of_mask(mask: np.ndarray) -> dict | None:
    """The nine mouth points of a mouth mask, in the mask's pixels.

    Parameters
    ----------
    mask : ndarray of bool (h, w)

    Returns
    -------
    dict r_corner, l_corner, top, bottom, center, r_upper, l_upper, r_lower, l_lower -> (x, y)

    Notes
    -----
    Section 2.3 of [1]_: the centre x is the midpoint of the leftmost and rightmost pixels;
    the uppermost and lowermost pixels at that x are the lip upper and lower points and their
    midpoint the centre; of the leftmost (rightmost) pixels, the one nearest the centre's y is
    the corner; at the x midway between centre and corner, the uppermost and lowermost pixels
    are the four mid points. (The subject's right corner is on the image's left.)

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    """
    cols = np.flatnonzero(mask.any(axis=0))
    if cols.size < 3:
        return None
    cl, cr = int(cols[0]), int(cols[-1])
    cx = 0.5 * (cl + cr)

    def extent(x):
        c = int(round(x))
        for d in range(0, max(2, (cr - cl) // 6)):
            for cc in (c - d, c + d):
                if cl <= cc <= cr:
                    rows = np.flatnonzero(mask[:, cc])
                    if rows.size:
                        return float(rows[0]), float(rows[-1])
        return None

    ext = extent(cx)
    if ext is None:
        return None
    top, bottom = ext
    cy = 0.5 * (top + bottom)

    def corner(c):
        rows = np.flatnonzero(mask[:, c])
        return float(c), float(rows[np.argmin(np.abs(rows - cy))])

    out = {"top": (cx, top), "bottom": (cx, bottom), "center": (cx, cy),
           "r_corner": corner(cl), "l_corner": corner(cr)}
    for side, c in (("r", cl), ("l", cr)):
        mx = 0.5 * (cx + c)
        e = extent(mx) or (top, bottom)
        out[f"{side}_upper"] = (mx, e[0])
        out[f"{side}_lower"] = (mx, e[1])
    return out


def extend_corner(grey: np.ndarray, canny: np.ndarray, corner: tuple[float, float],
                  direction: int, *, reach: float, rows: int, dark: float) -> tuple[float, float]:
    """Follow the lip line outward from a mouth corner while it stays dark or edged.

    Parameters
    ----------
    grey : ndarray of uint8 (h, w)
    canny : ndarray of bool (h, w)
    corner : (x, y)
        The corner of the mouth mask, in the same pixels.
    direction : {-1, 1}
        -1 walks left (the subject's right corner), 1 right.
    reach : float, keyword-only
        At most this many pixels beyond the mask.
    rows : int, keyword-only
        At each column the line may move up or down by up to ``rows`` pixels from the last
        row found.
    dark : float, keyword-only
        A pixel at or below this grey value counts as the lip line.

    Returns
    -------
    (x, y)
        The last column reached (the corner itself when the line stops at once). A column
        that is dark ``3 * rows`` above and below the line too (a beard) does not count.

    Notes
    -----
    Ours, after the paper's remark that "the mouth corner can be easily detected by Canny
    edge detection" [1]_: a smile's corners are dark creases, not lip-coloured, and the
    binarised MouthMap stops short of them.

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    """
    h, w = grey.shape
    x, y = int(round(corner[0])), int(round(corner[1]))
    best = (float(corner[0]), float(corner[1]))
    misses = 0
    for step in range(1, int(reach) + 1):
        c = x + direction * step
        if not 0 <= c < w:
            break
        r0, r1 = max(0, y - rows), min(h, y + rows + 1)
        col = (canny[r0:r1, c]) | (grey[r0:r1, c] <= dark)
        # a crease is a thin line: skin (not dark) some rows above and below it; a beard or
        # a mustache is dark all the way and stops the walk
        above, below = max(0, y - 3 * rows - 1), min(h - 1, y + 3 * rows + 1)
        if grey[above, c] <= dark and grey[below, c] <= dark:
            col[:] = False
        hits = np.flatnonzero(col)
        if hits.size == 0:
            misses += 1
            if misses > 1:
                break
            continue
        misses = 0
        y = r0 + int(hits[np.argmin(np.abs(r0 + hits - y))])
        best = (float(c), float(y))
    return best


def chin_arc_profile(grey: np.ndarray, x: float, rows: np.ndarray, *, unit: float,
                     half_width: float = MouthParams.chin_arc_half_width,
                     rise: float = MouthParams.chin_arc_rise,
                     against: float = MouthParams.chin_arc_against,
                     samples: int = 25) -> np.ndarray:
    """How strongly a chin-shaped contour passes through each row of ``rows`` (ours).

    For a row ``y`` the arc ``y - rise * dx^2 / unit`` over ``|dx| <= half_width * unit``
    (the chin's contour rises towards the jaw on both sides) is sampled on the vertical
    brightness drop (lit chin above, shaded neck below; grey smoothed by a Gaussian of
    sigma 1 px); the mean drop along it, less ``against`` x the (positive) mean along the
    arc curved the other way (a collar or shoulder line bulges up, the chin down). The
    defaults follow the chin of real faces: the arc is 0.72 eye-centre distances wide
    (about half an outer-corner distance) and its ends lie 0.07 eye-centre distances
    (0.05 outer-corner distances) above its middle, as a 68-point detector's jaw points 7
    and 9 lie above point 8.

    Parameters
    ----------
    grey : ndarray (H, W)
        Grey image.
    x : float
        The arc's centre column (the mouth centre's).
    rows : ndarray of int
        The centre rows to score.
    unit : float, keyword-only
        The length unit of ``half_width`` and ``rise`` (the eye-centre distance), pixels.

    Returns
    -------
    ndarray of float, one score per row (grey levels per pixel).
    """
    h, w = grey.shape[:2]
    hw = half_width * unit
    dxs = np.linspace(-hw, hw, samples)
    xs = np.clip(np.round(x + dxs).astype(int), 0, w - 1)
    lift = rise * dxs ** 2 / max(unit, 1e-6)
    rows = np.asarray(rows, dtype=np.int64)
    r0 = max(0, int(rows.min() - lift.max()) - 2) if rows.size else 0
    r1 = min(h, int(rows.max() + lift.max()) + 3) if rows.size else 0
    x0, x1 = int(xs.min()), int(xs.max()) + 1
    if rows.size == 0 or r1 - r0 < 3:
        return np.zeros(rows.shape, np.float64)
    g = cv2.GaussianBlur(np.ascontiguousarray(grey[r0:r1, x0:x1]).astype(np.float32), (0, 0), 1.0)
    drop = np.zeros_like(g)
    drop[1:-1] = g[:-2] - g[2:]

    def along(sign: float) -> np.ndarray:
        yy = np.round(rows[:, None] - sign * lift[None, :]).astype(np.int64) - r0
        inside = (yy >= 0) & (yy < g.shape[0])
        vals = drop[np.clip(yy, 0, g.shape[0] - 1), (xs - x0)[None, :]]
        return np.where(inside, vals, 0.0).mean(axis=1)

    return along(1.0) - against * np.maximum(along(-1.0), 0.0)


def chin_point(grey: np.ndarray, canny: np.ndarray, face, x: float, y_from: float, *,
               unit: float, method: str = MouthParams.chin,
               search: tuple[float, float] = MouthParams.chin_search,
               expected: float = MouthParams.chin_expected,
               arc: MouthParams | None = None) -> tuple[float, float]:
    """``face_bottom``: the lower edge of the face below the mouth.

    Parameters
    ----------
    grey, canny : ndarray (H, W)
        Grey image (uint8) and Canny edges (bool).
    face : FaceRegion
    x : float
        The column (the mouth centre's x).
    y_from : float
        The lip lower point's row.
    unit : float, keyword-only
        The length unit of ``search`` and ``expected`` (the eye-centre distance).
    method : {"edge", "arc", "region"}, keyword-only
        "region": the face ellipse's lowest row (the neck cut of the face region).
        "edge": the chin contour, a brightness drop (lit chin above, shaded neck below) of
        the grey column (+-2 px) between ``search[0]`` and ``search[1]`` units below
        ``y_from``: the drop times a Gaussian prior centred ``expected`` units below the lip
        (width a quarter of ``search``'s span), snapped to a Canny pixel (+-1 row) when
        Canny found one; "region" when the range is empty or flat.
        "arc" (ours, the robust mode): as "edge", the drop measured along the chin's curved
        contour (:func:`chin_arc_profile`), not in one column: the edge of a collar, a
        shoulder or a beard's texture is not shaped like a chin.
    search : (float, float), keyword-only
    expected : float, keyword-only
    arc : MouthParams, optional, keyword-only
        The arc's shape for "arc" (``chin_arc_*``; default: MouthParams()).

    Returns
    -------
    (x, y)

    Notes
    -----
    Section 3.1 of [1]_ finds the chin contour too broken (light, beards) to cut the neck and
    uses the face aspect ratio for the face region; Table 1 still needs the lower face edge.
    The ellipse of the 1.1 aspect ratio often ends well below the chin, so the default is the
    chin contour below the mouth, with the ellipse as the fallback; Canny's paper thresholds
    (50/150) miss the soft chin shadow, so the contour is found on the grey profile and
    snapped to Canny. The prior keeps the collar or shoulder line below the chin (often a
    stronger edge) out: the chin lies 0.36 to 0.70 eye distances below the lower lip on our
    synthetic and real faces.

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    """
    yb = float(face.center[1] + face.axes[1])
    h, w = canny.shape
    if method in ("edge", "arc"):
        c = int(round(x))
        c0, c1 = max(0, c - 2), min(w, c + 3)
        r0 = max(1, int(np.ceil(y_from + search[0] * unit)))
        r1 = min(h - 1, int(y_from + search[1] * unit) + 1)
        if r0 < r1 and c0 < c1:
            if method == "arc":
                ap = arc if arc is not None else MouthParams()
                drop = chin_arc_profile(grey, x, np.arange(r0, r1), unit=unit,
                                        half_width=ap.chin_arc_half_width,
                                        rise=ap.chin_arc_rise, against=ap.chin_arc_against)
            else:
                g = grey[r0 - 1:r1 + 1, c0:c1].astype(np.float32).mean(axis=1)
                drop = g[:-2] - g[2:]              # brighter above than below
            rows = np.arange(r0, r1, dtype=np.float64)
            sigma = 0.25 * (search[1] - search[0]) * unit
            prior = np.exp(-0.5 * ((rows - (y_from + expected * unit)) / sigma) ** 2)
            k = int(np.argmax(drop * prior))
            if drop[k] > 0:
                y = r0 + k
                near = np.flatnonzero(canny[max(0, y - 1):y + 2, c0:c1].any(axis=1))
                if near.size:
                    y = max(0, y - 1) + int(near[np.argmin(np.abs(max(0, y - 1) + near - y))])
                return float(x), float(y)
    return float(x), min(yb, float(h - 1))


_NAMES = ("r_corner", "l_corner", "top", "bottom", "center", "r_upper", "l_upper",
          "r_lower", "l_lower")


def mouth_stage(a) -> None:
    """Locate the nine mouth points, then ``face_bottom``.

    Adds maps ``mouth_mask`` (bool) and info ``mouth_box``.
    """
    require_maps(a, "mouth", ("mouthmap",))
    p = a.params.mouth
    face = a.face
    shape = a.image.shape
    tr = Tracer(a)
    eyes = None
    if all(f"eye_{sd}_{k}" in a.points for sd in "rl" for k in ("inner", "outer")) \
            and p.box_from_eyes:
        eyes = tuple(tuple(0.5 * (np.array(a.points[f"eye_{sd}_inner"])
                                  + np.array(a.points[f"eye_{sd}_outer"]))) for sd in "rl")
    box = mouth_box(face, shape, half_width=p.box_half_width, top=p.box_top,
                    bottom=p.box_bottom, eyes=eyes, rows_from_eyes=p.rows_from_eyes)
    a.info["mouth_box"] = box
    names = [f"mouth_{k}" for k in _NAMES]
    full = np.zeros(shape[:2], bool)
    a.maps["mouth_mask"] = full
    x0, y0, x1, y1 = box
    if x1 - x0 < 4 or y1 - y0 < 4:
        raise tr.give_up("mouth", "mouth box", "the lower half of the face region is empty",
                         names)
    # the paper's box lies in the face ellipse; the box below the eyes may leave it
    inside = ellipse_mask(face, box) if eyes is None else np.ones((y1 - y0, x1 - x0), bool)
    mm = np.where(inside, a.maps["mouthmap"][y0:y1, x0:x1], 0.0).astype(np.float32)
    lip = (a.maps["lip_color"][y0:y1, x0:x1] & inside) if p.use_lip_color else None
    teeth = teeth_mask(np.ascontiguousarray(colour_image(a)[y0:y1, x0:x1]),
                       min_value=p.teeth_min_value, max_saturation=p.teeth_max_saturation) \
        & inside if p.teeth else None
    m = mouth_mask(mm, lip, teeth=teeth, threshold=p.mouthmap_threshold,
                   low_threshold=p.mouthmap_low_threshold,
                   lip_reach=p.lip_reach * face.width, lip_gap=p.lip_gap * face.width,
                   reference_percentile=p.mouthmap_reference)
    pts = mouth_points_of_mask(m) if m.any() else None
    if pts is None:
        raise tr.give_up("mouth", "MouthMap", "no mouth in the binarised MouthMap", names)
    full[y0:y1, x0:x1] = m
    if p.corner_reach > 0:
        g = a.maps["grey"][y0:y1, x0:x1]
        skin_vals = g[~m & (g > 0)]
        dark = float(np.median(skin_vals)) * (1 - p.corner_contrast) if skin_vals.size else 0
        rows = max(1, int(round(0.02 * face.width)))
        for side, direction in (("r_corner", -1), ("l_corner", 1)):
            pts[side] = extend_corner(g, a.maps["canny"][y0:y1, x0:x1], pts[side], direction,
                                      reach=p.corner_reach * face.width, rows=rows, dark=dark)
    for k in _NAMES:
        tr.place(f"mouth_{k}", (pts[k][0] + x0, pts[k][1] + y0), "mouth candidate",
                 "binarised MouthMap and lip colour")
    cx, by = a.points["mouth_center"][0], a.points["mouth_bottom"][1]
    unit = float(np.hypot(*np.subtract(eyes[1], eyes[0]))) if eyes is not None \
        else 0.45 * face.width
    tr.place("face_bottom", locate_chin(a, cx, by, unit=unit), f"face bottom ({p.chin})")


def locate_chin(a, x: float, y_from: float, *, unit: float | None = None,
                points=None) -> tuple[float, float]:
    """``face_bottom`` of the Analysis ``a`` below the lower lip at ``(x, y_from)``, by
    ``mouth.chin`` (:func:`chin_point` on the image's own grey; the "grey" map is zero below
    the face box). ``unit``: the length unit, pixels (default: the distance between the eye
    centres of ``points``, default ``a.points``; without the eyes 0.45 face widths)."""
    p = a.params.mouth
    face = a.face
    shape = a.image.shape
    pts = a.points if points is None else points
    if unit is None:
        if all(f"eye_{sd}_{k}" in pts for sd in "rl" for k in ("inner", "outer")):
            r, l_ = (0.5 * (np.array(pts[f"eye_{sd}_inner"])
                            + np.array(pts[f"eye_{sd}_outer"])) for sd in "rl")
            unit = float(np.hypot(*(l_ - r)))
        else:
            unit = 0.45 * face.width
    c = int(round(x))
    reach = 3 + (int(np.ceil(p.chin_arc_half_width * unit)) if p.chin == "arc" else 0)
    strip = np.zeros(shape[:2], np.uint8)
    c0, c1 = max(0, c - reach), min(shape[1], c + reach + 1)
    if c0 < c1:
        strip[:, c0:c1] = cv2.cvtColor(np.ascontiguousarray(colour_image(a)[:, c0:c1]),
                                       cv2.COLOR_RGB2GRAY)
    return chin_point(strip, a.maps["canny"], face, x, y_from, unit=unit, method=p.chin,
                      search=p.chin_search, expected=p.chin_expected, arc=p)
