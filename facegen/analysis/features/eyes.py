"""Eye feature points (paper sections 2.3 and 3.1): EyeMap, non-skin and Canny in the upper
band of the face, then the scanning rules 1-3.

The four points of each eye: ``eye_{r,l}_inner`` / ``_outer`` (the corners near the nose and
near the ear), ``eye_{r,l}_top`` / ``_bottom`` (the upper and lower lid at the corners'
mid-x). ``r`` is the subject's right eye, on the image's left.
"""

from __future__ import annotations

import cv2
import numpy as np

from facegen.analysis.features._common import (
    Tracer,
    clip_box,
    components,
    ellipse_mask,
    require_maps,
)
from facegen.analysis.features.maps import eye_map, eye_map_chroma
from facegen.analysis.records import colour_image
from facegen.params import EyeParams

__all__ = ["eye_band", "eye_mask", "eye_points_of_mask", "eye_rule_1", "eye_rule_2", "iris_map",
           "sclera_mask",
           "eye_rule_3", "eyes_stage", "find_eye_centers"]



def eye_band(face, shape, *, band_top: float = EyeParams.band_top,
             search_fraction: float = EyeParams.search_fraction) -> tuple[int, int, int, int]:
    """The eye search band ``(x0, y0, x1, y1)``: rows ``top + band_top * length`` to
    ``top + search_fraction * length`` of the face region, its full width.

    Parameters
    ----------
    face : FaceRegion
    shape : tuple
        Image shape.
    band_top, search_fraction : float, keyword-only
        Fractions of the face length from the face's top edge. The paper searches the upper
        two fifths (``0 .. 0.4``).

    Returns
    -------
    (x0, y0, x1, y1) : int, exclusive ends

    Notes
    -----
    Section 2.3 of [1]_: "the eye ... can be identified in approximately the upper two-fifth
    section of the capture face region". The paper's band is ``0 .. 0.4``; the default here
    is ``0.15 .. 0.55`` because the eye lines of our synthetic and real faces lie at 0.30 to
    0.52 of the face length below the face region's top (which is the hairline, or the top
    of hair of skin colour); the stage searches down to ``max_fraction`` with the band as a
    prior.

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    """
    x0, _, x1, _ = face.bbox
    return clip_box((x0, face.top + band_top * face.length, x1,
                     face.top + search_fraction * face.length), shape)


def find_eye_centers(eyemap: np.ndarray, nonskin: np.ndarray, face, box, *,
                     window: float = EyeParams.peak_window,
                     min_offset: float = EyeParams.min_center_offset,
                     max_offset: float = EyeParams.max_center_offset,
                     max_tilt: float = EyeParams.max_pair_tilt,
                     max_asymmetry: float = EyeParams.max_pair_asymmetry,
                     preferred_rows: tuple[float, float] | None = None,
                     outside_weight: float = EyeParams.outside_weight,
                     chroma: np.ndarray | None = None,
                     chroma_power: float = EyeParams.chroma_power,
                     skin_weight: float = EyeParams.skin_weight,
                     separation: tuple[float, float] | None = EyeParams.separation,
                     iris: np.ndarray | None = None,
                     iris_floor: float = EyeParams.iris_floor,
                     n_peaks: int = 6):
    """Where the EyeMap marks the two eyes: the best symmetric pair of peaks.

    Parameters
    ----------
    eyemap, nonskin : ndarray (h, w) over ``box``
        EyeMap (Eq. 7) and the non-skin mask cropped to the band (bool: non-skin counts 1,
        skin ``skin_weight``), or a float32 weight per pixel.
    face : FaceRegion
    box : (x0, y0, x1, y1)
        The band in image pixels.
    window : float, keyword-only
        Side of the box filter applied to ``(EyeMap - 1) * non-skin``, as a share of the face
        width (the scale of an eye).
    min_offset, max_offset : float, keyword-only
        The two eye centres lie ``2 * min_offset`` to ``2 * max_offset`` face widths apart.
    max_tilt : float, keyword-only
        Largest height difference of the two eyes, in face widths; within it a pair's score
        is weighted by a Gaussian of the difference with half this as its width.
    max_asymmetry : float, keyword-only
        Largest offset of the pair's midpoint from the face axis, in face widths.
    preferred_rows : (y0, y1), optional, keyword-only
        Image rows of the paper's band; a pair outside it has its score multiplied by
        ``outside_weight``.
    outside_weight : float, keyword-only
    chroma : ndarray of float32 (h, w), optional, keyword-only
        Hsu's chroma EyeMap over the band (:func:`facegen.analysis.features.maps.eye_map_chroma`);
        when given the response is multiplied by ``chroma ** chroma_power`` (ours, after
        Hsu: tells the eyes from teeth and lips, whose luma EyeMap is as strong).
    chroma_power : float, keyword-only
    separation : (mean, sd), optional, keyword-only
        A Gaussian prior on the eye-centre distance in face widths (ours: glasses frames
        and their bridge make pairs too close together); None or sd 0 switches it off.
    iris : ndarray of float32 (h, w), optional, keyword-only
        :func:`iris_map` over the band; when given the response is multiplied by
        ``iris_floor + iris`` (ours: the eyes over glasses frames).
    iris_floor : float, keyword-only
    skin_weight : float, keyword-only
        The response on skin pixels counts this much (1 on non-skin): an eye behind a lens or
        in a shadow can pass the skin tests. 0 is a hard non-skin gate.
    n_peaks : int, keyword-only
        Twice this many local maxima (after non-maximum suppression) are paired.

    Returns
    -------
    (x, y) or None, (x, y) or None
        The subject's right eye (image left) and left eye (image right), image pixels.

    Notes
    -----
    The paper "labels the eye area in the EyeMap" and scans left and right from the face
    centre [1]_. This takes the local maxima of the EyeMap restricted to non-skin pixels and
    averaged over an eye-sized window (which ignores isolated specular highlights and hair
    strands), and keeps the pair with the largest weaker response among the pairs that are
    level, eye-distance apart and about symmetric around the axis (ours; the paper gives no
    pairing rule, and an ear inside the face region moves its axis).

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    """
    x0, y0, _, _ = box
    k = max(3, int(round(window * face.width)) | 1)
    resp = eyemap.astype(np.float32) - 1.0
    weight = np.where(nonskin, 1.0, skin_weight) if nonskin.dtype == bool else nonskin
    resp = (np.maximum(resp, 0.0) * weight).astype(np.float32)
    if chroma is not None:
        resp *= chroma ** chroma_power
    if iris is not None:
        resp *= iris_floor + iris
    resp = cv2.blur(resp, (k, max(3, (k // 2) | 1)))
    peaks = (resp >= cv2.dilate(resp, np.ones((k, k), np.uint8))) & (resp > 0)
    cx = face.center[0] - x0
    w = face.width
    ys, xs = np.nonzero(peaks)
    vals = resp[ys, xs]
    order = np.argsort(-vals, kind="stable")
    kept: list[tuple[float, float, float]] = []
    for t in order:          # non-maximum suppression: one peak per eye-sized window
        c = (float(xs[t]), float(ys[t]), float(vals[t]))
        if all(abs(c[0] - q[0]) > k / 2 or abs(c[1] - q[1]) > k / 4 for q in kept):
            kept.append(c)
            if len(kept) == 2 * n_peaks:
                break
    best, best_score = (None, None), 0.0
    for rx, ry, rv in kept:
        for lx, ly, lv in kept:
            sep = (lx - rx) / w
            if not 2 * min_offset <= sep <= 2 * max_offset:
                continue          # lx > rx: the image-left peak is the subject's right eye
            if abs(ly - ry) > max_tilt * w or abs(0.5 * (lx + rx) - cx) > max_asymmetry * w:
                continue
            score = min(rv, lv)
            # a soft preference for level pairs: a brow beside an eye is a tilted "pair"
            score *= np.exp(-0.5 * ((ly - ry) / (0.5 * max_tilt * w)) ** 2)
            if separation is not None and separation[1] > 0:
                score *= np.exp(-0.5 * ((sep - separation[0]) / separation[1]) ** 2)
            if preferred_rows is not None:
                my = 0.5 * (ly + ry) + y0
                if not preferred_rows[0] <= my <= preferred_rows[1]:
                    score *= outside_weight
            if score > best_score:
                best_score = score
                best = ((rx + x0, ry + y0), (lx + x0, ly + y0))
    if best[0] is None:
        # no level pair: the strongest response on each side of the axis alone
        sides = [[q for q in kept if q[0] < cx], [q for q in kept if q[0] >= cx]]
        best = tuple((sd[0][0] + x0, sd[0][1] + y0) if sd else None for sd in sides)
    return best


def sclera_mask(grey: np.ndarray, skin: np.ndarray, *,
                delta: float = EyeParams.sclera_delta) -> np.ndarray:
    """Pixels clearly brighter than the skin around them: the eye white.

    Parameters
    ----------
    grey : ndarray of uint8 (h, w)
        The eye window.
    skin : ndarray of bool (h, w)
        The skin mask over the window.
    delta : float, keyword-only
        A pixel is sclera when its grey exceeds the window's median skin grey by this.

    Returns
    -------
    ndarray of bool (h, w)

    Notes
    -----
    Ours: a warm-tinted eye white can pass the skin tests of Eq. 1-6 and leave only the
    iris as "non-skin", which puts the corners on the iris. The eye area of [1]_ is the
    non-skin area; this adds the white back.

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    """
    vals = grey[skin]
    if vals.size == 0:
        return np.zeros(grey.shape, bool)
    return grey > float(np.median(vals)) + delta


def iris_map(grey: np.ndarray, face_width: float, *,
             iris: float = EyeParams.iris_size) -> np.ndarray:
    """Compact dark blobs of about an iris' size, in [0, 1] (float32).

    Parameters
    ----------
    grey : ndarray of uint8 (h, w)
    face_width : float
        In the same pixels.
    iris : float, keyword-only
        The iris diameter as a share of the face width.

    Returns
    -------
    ndarray of float32 (h, w)
        The black top-hat (closing minus image) with a disc of twice the iris, opened with a
        disc of half the iris, over its maximum: thin dark lines (glasses frames, lashes,
        hair strands) vanish and the iris stays.

    Notes
    -----
    Ours: glasses frames are as strong as the eyes in the EyeMap of Eq. 7 [1]_.

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    """
    d_big = max(3, int(round(2 * iris * face_width)) | 1)
    d_small = max(3, int(round(0.5 * iris * face_width)) | 1)
    big = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (d_big, d_big))
    small = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (d_small, d_small))
    hat = cv2.morphologyEx(grey, cv2.MORPH_BLACKHAT, big)
    blobs = cv2.morphologyEx(hat, cv2.MORPH_OPEN, small).astype(np.float32)
    top = float(blobs.max())
    return blobs / top if top > 0 else blobs


def eye_mask(nonskin: np.ndarray, canny: np.ndarray, seed_xy, *, max_dist: float) -> np.ndarray:
    """The eye's pixels: the non-skin component at (or nearest to) the seed, within
    ``max_dist`` pixels, with the Canny edge pixels that touch it.

    Parameters
    ----------
    nonskin, canny : ndarray of bool (h, w)
        Non-skin mask and Canny edges over the eye window.
    seed_xy : (x, y)
        The EyeMap's eye centre in window pixels.
    max_dist : float, keyword-only
        A component farther than this from the seed is not the eye.

    Returns
    -------
    ndarray of bool (h, w)
        Empty when no component is near the seed.

    Notes
    -----
    Section 3.1 of [1]_: "the non-skin color area determined by skin color segmentation,
    and Canny edge detection can be used to identify and label the eye FPs".

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    """
    comps = components(nonskin, min_area=3)
    if not comps:
        return np.zeros_like(nonskin)
    sx, sy = seed_xy
    labels = comps[0]["labels"]
    best, best_d = None, np.inf
    si, sj = int(round(sy)), int(round(sx))
    for c in comps:
        m = labels == c["label"]
        if 0 <= si < m.shape[0] and 0 <= sj < m.shape[1] and m[si, sj]:
            best, best_d = m, 0.0
            break
        ys, xs = np.nonzero(m)
        d = float(np.min((xs - sx) ** 2 + (ys - sy) ** 2)) ** 0.5
        if d < best_d:
            best, best_d = m, d
    if best is None or best_d > max_dist:
        return np.zeros_like(nonskin)
    grown = cv2.dilate(best.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    return best | (canny & grown)


def eye_points_of_mask(mask: np.ndarray, *, rows: tuple[int, int] | None = None,
                       inner_is_right: bool) -> dict[str, tuple[float, float]] | None:
    """Corners, upper and lower points of an eye mask, in the mask's pixels.

    Parameters
    ----------
    mask : ndarray of bool (h, w)
    rows : (r0, r1), optional, keyword-only
        Only rows ``r0 .. r1`` (inclusive) count for the corners (rule 2's rescan).
    inner_is_right : bool, keyword-only
        The inner corner (near the nose) is the mask's rightmost pixel (subject's right
        eye, on the image's left).

    Returns
    -------
    dict with keys inner, outer, top, bottom -> (x, y), or None when the mask is empty

    Notes
    -----
    The corners are the leftmost and rightmost pixels (the mean row of the extreme column);
    the upper and lower points are the first and last pixel of the column at the corners'
    mid-x (section 3.1 of [1]_: "the center of the line connecting the left and right end
    points is used as the X coordinate in scanning to set the upper and lower end points").

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    """
    m = mask
    if rows is not None:
        m = np.zeros_like(mask)
        r0, r1 = max(0, rows[0]), min(mask.shape[0] - 1, rows[1])
        m[r0:r1 + 1] = mask[r0:r1 + 1]
    cols = np.flatnonzero(m.any(axis=0))
    if cols.size == 0:
        return None
    c_left, c_right = int(cols[0]), int(cols[-1])
    left = (float(c_left), float(np.flatnonzero(m[:, c_left]).mean()))
    right = (float(c_right), float(np.flatnonzero(m[:, c_right]).mean()))
    inner, outer = (right, left) if inner_is_right else (left, right)
    top, bottom = _lids(mask, 0.5 * (c_left + c_right))
    if top is None:
        return None
    return {"inner": inner, "outer": outer, "top": top, "bottom": bottom}


def _lids(mask: np.ndarray, x: float):
    c = int(round(x))
    c = min(max(c, 0), mask.shape[1] - 1)
    for d in range(0, max(2, mask.shape[1] // 8)):
        for cc in (c - d, c + d):
            if 0 <= cc < mask.shape[1]:
                rows = np.flatnonzero(mask[:, cc])
                if rows.size:
                    return (float(x), float(rows[0])), (float(x), float(rows[-1]))
    return None, None


def eye_rule_1(mask, pts, *, max_height_to_width: float = EyeParams.max_height_to_width,
               inner_is_right: bool, center_y: float | None = None):
    """Rule 1: the eye height is at most 2/3 of its width; else the upper and lower points
    are rescanned within a band of that height (the points fell on the brow).

    Parameters
    ----------
    mask : ndarray of bool
    pts : dict inner/outer/top/bottom -> (x, y)
    max_height_to_width : float, keyword-only
        2/3 in [1]_.
    inner_is_right : bool, keyword-only
    center_y : float, optional, keyword-only
        The row the band is centred on: the EyeMap's eye centre when given (ours: when the
        brow has merged with the eye, the extreme columns, hence the corners, are the
        brow's), else the corners' mean row.

    Returns
    -------
    pts, changed : dict, bool

    Notes
    -----
    The band of height ``2/3 * width`` is centred on ``center_y``, and the upper and lower
    points are the first and last mask pixels of the mid column inside that band; rule 2
    then rescans the corners between them.

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    """
    width = abs(pts["inner"][0] - pts["outer"][0])
    height = pts["bottom"][1] - pts["top"][1]
    if height <= max_height_to_width * width:
        return pts, False
    cy = 0.5 * (pts["inner"][1] + pts["outer"][1]) if center_y is None else float(center_y)
    half = 0.5 * max_height_to_width * width
    r0, r1 = int(np.floor(cy - half)), int(np.ceil(cy + half))
    clipped = np.zeros_like(mask)
    clipped[max(0, r0):max(0, r1 + 1)] = mask[max(0, r0):max(0, r1 + 1)]
    top, bottom = _lids(clipped, pts["top"][0])
    out = dict(pts)
    if top is None:
        top, bottom = (pts["top"][0], cy - half), (pts["top"][0], cy + half)
    out["top"], out["bottom"] = top, bottom
    return out, True


def eye_rule_2(mask, pts, *, inner_is_right: bool):
    """Rule 2: each corner's y lies between the upper and lower points; else the left and
    right ends are rescanned with the upper and lower points as borders.

    Parameters
    ----------
    mask : ndarray of bool
    pts : dict inner/outer/top/bottom -> (x, y)
    inner_is_right : bool, keyword-only

    Returns
    -------
    pts, changed : dict, bool

    Notes
    -----
    Section 3.1 of [1]_, rule 2: "the Y coordinates of two eye corners should not be beyond
    the upper and lower FPs. If [they] are, the left and right ends should be scanned with
    the upper and lower FPs as the borders". A corner still outside after the rescan is
    clipped to the lids' rows.

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    """
    t, b = pts["top"][1], pts["bottom"][1]
    ok = all(t <= pts[k][1] <= b for k in ("inner", "outer"))
    if ok:
        return pts, False
    again = eye_points_of_mask(mask, rows=(int(np.ceil(t)), int(np.floor(b))),
                               inner_is_right=inner_is_right)
    out = dict(pts)
    if again is not None:
        out["inner"], out["outer"] = again["inner"], again["outer"]
    for k in ("inner", "outer"):
        out[k] = (out[k][0], float(np.clip(out[k][1], t, b)))
    return out, True


def eye_rule_3(mask, pts, *, max_width_to_height: float = EyeParams.max_width_to_height,
               inner_is_right: bool):
    """Rule 3: the eye width is at most 2.5 times its height; else the inner corner stays
    and the outer corner moves to 2.5 heights from it, and the upper and lower points are
    rescanned at the new mid-x.

    Parameters
    ----------
    mask : ndarray of bool
    pts : dict inner/outer/top/bottom -> (x, y)
    max_width_to_height : float, keyword-only
        2.5 in [1]_; ``inf`` switches the rule off.
    inner_is_right : bool, keyword-only

    Returns
    -------
    pts, changed : dict, bool

    Notes
    -----
    Section 3.1 of [1]_, rule 3, with the paper's 2.5 as an option: the default 4.0 is ours,
    because true eyes are 2.6 to 5.5 times as wide as high (lid to lid) on our synthetic and
    real faces, and 2.5 cuts the outer corner of nearly every one.

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    """
    width = abs(pts["inner"][0] - pts["outer"][0])
    height = pts["bottom"][1] - pts["top"][1]
    if not np.isfinite(max_width_to_height) or height <= 0 \
            or width <= max_width_to_height * height:
        return pts, False
    ix, iy = pts["inner"]
    direction = -1.0 if inner_is_right else 1.0  # outer lies left of inner on the r eye
    ox = ix + direction * max_width_to_height * height
    out = dict(pts)
    out["outer"] = (ox, pts["outer"][1])
    top, bottom = _lids(mask, 0.5 * (ix + ox))
    if top is not None:
        out["top"], out["bottom"] = top, bottom
    return out, True


_NAMES = ("inner", "outer", "top", "bottom")


class _Scaled:
    """The two FaceRegion attributes find_eye_centers reads, in resampled pixels."""

    def __init__(self, center, width):
        self.center = center
        self.width = width


def eyes_stage(a) -> None:
    """Locate the eight eye points with the EyeMap, non-skin and Canny, then rules 1-3.

    Adds maps ``eye_mask`` (bool, both eyes' pixels) and info ``eye_band`` (x0, y0, x1, y1),
    ``eye_centers`` and, per eye, ``eye_r_window``/``eye_l_window``. Every point's trace holds
    the candidate and each rule that moved it.
    """
    require_maps(a, "eyes", ("eyemap", "canny"))
    p = a.params.eyes
    face = a.face
    shape = a.image.shape
    tr = Tracer(a)
    paper_band = eye_band(face, shape, band_top=p.band_top, search_fraction=p.search_fraction)
    band = eye_band(face, shape, band_top=p.band_top,
                    search_fraction=max(p.search_fraction, p.max_fraction))
    a.info["eye_band"] = paper_band
    a.info["eye_search_band"] = band
    x0, y0, x1, y1 = band
    if x1 - x0 < 8 or y1 - y0 < 4:
        raise tr.give_up("eyes", "eye band", "the eye band of the face region is empty")
    skin = a.maps.get("skin")
    inside = ellipse_mask(face, band, p.ellipse_scale)
    nonskin = ~skin[y0:y1, x0:x1] if skin is not None else np.ones((y1 - y0, x1 - x0), bool)
    nonskin = nonskin & inside
    cleaned = a.maps.get("cleaned")
    if p.holes_only and cleaned is not None:
        # ours: the eyes are holes of the face component ("black in the binarised image",
        # section 2.3); a beard or hair on the outline is non-skin but not a hole, and
        # counts outline_weight (skin counts skin_weight)
        hole = nonskin & cleaned[y0:y1, x0:x1].astype(bool)
        nonskin = np.where(hole, 1.0, np.where(nonskin, p.outline_weight, p.skin_weight)) \
            .astype(np.float32)
    kw = dict(window=p.peak_window, min_offset=p.min_center_offset, skin_weight=p.skin_weight,
              iris_floor=p.iris_floor,
              separation=p.separation,
              max_offset=p.max_center_offset, max_tilt=p.max_pair_tilt,
              max_asymmetry=p.max_pair_asymmetry, outside_weight=p.outside_weight)
    scale = p.search_width / face.width if p.search_width > 0 else 1.0
    if scale < 1.0 / 1.25:
        # ours: the 7x7 SE of Eq. 7 has the scale of an eye in the paper's small photos; on
        # a large face, search the pair on the band resampled to search_width face widths
        sw, sh = max(8, int(round((x1 - x0) * scale))), max(4, int(round((y1 - y0) * scale)))
        small = cv2.resize(np.ascontiguousarray(colour_image(a)[y0:y1, x0:x1]), (sw, sh),
                           interpolation=cv2.INTER_AREA)
        ns_small = cv2.resize(nonskin.astype(np.float32), (sw, sh),
                              interpolation=cv2.INTER_NEAREST)
        if nonskin.dtype == bool:
            ns_small = ns_small > 0
        sx, sy = sw / (x1 - x0), sh / (y1 - y0)
        sface = _Scaled(((face.center[0] - x0) * sx, (face.center[1] - y0) * sy),
                        face.width * sx)
        c_small = find_eye_centers(eye_map(small), ns_small, sface, (0, 0, sw, sh),
                                   preferred_rows=((paper_band[1] - y0) * sy,
                                                   (paper_band[3] - y0) * sy),
                                   chroma=eye_map_chroma(small) if p.use_chroma else None,
                                   iris=iris_map(cv2.cvtColor(small, cv2.COLOR_RGB2GRAY),
                                                 sface.width, iris=p.iris_size)
                                   if p.iris_floor >= 0 else None, **kw)
        centers = tuple(None if c is None else (x0 + c[0] / sx, y0 + c[1] / sy)
                        for c in c_small)
        a.info["eye_search_scale"] = (sx, sy)
    else:
        em = a.maps["eyemap"][y0:y1, x0:x1]
        chroma = eye_map_chroma(np.ascontiguousarray(colour_image(a)[y0:y1, x0:x1])) \
            if p.use_chroma else None
        irs = iris_map(a.maps["grey"][y0:y1, x0:x1], face.width, iris=p.iris_size) \
            if p.iris_floor >= 0 else None
        centers = find_eye_centers(em, nonskin, face, band, chroma=chroma, iris=irs,
                                   preferred_rows=(paper_band[1], paper_band[3]), **kw)
    a.info["eye_centers"] = centers
    full_mask = np.zeros(shape[:2], dtype=bool)
    half_w = p.window_width * face.width / 2
    half_h = p.window_height * face.width / 2
    found = {}
    for side, c in zip(("r", "l"), centers, strict=True):
        names = [f"eye_{side}_{k}" for k in _NAMES]
        if c is None:
            a.maps["eye_mask"] = full_mask
            raise tr.give_up("eyes", "EyeMap", f"no EyeMap response for the {side} eye "
                             "in the eye band", names)
        win = clip_box((c[0] - half_w, c[1] - half_h, c[0] + half_w + 1, c[1] + half_h + 1),
                       shape)
        a.info[f"eye_{side}_window"] = win
        wx0, wy0, wx1, wy1 = win
        ns = ~skin[wy0:wy1, wx0:wx1] if skin is not None else \
            np.ones((wy1 - wy0, wx1 - wx0), bool)
        ns = ns & ellipse_mask(face, win, p.ellipse_scale)
        if skin is not None and np.isfinite(p.sclera_delta):
            ns = ns | sclera_mask(a.maps["grey"][wy0:wy1, wx0:wx1],
                                  skin[wy0:wy1, wx0:wx1], delta=p.sclera_delta)
        m = eye_mask(ns, a.maps["canny"][wy0:wy1, wx0:wx1], (c[0] - wx0, c[1] - wy0),
                     max_dist=p.max_seed_distance * face.width)
        inner_is_right = side == "r"
        pts = eye_points_of_mask(m, inner_is_right=inner_is_right) if m.any() else None
        if pts is None:
            a.maps["eye_mask"] = full_mask
            raise tr.give_up("eyes", "non-skin eye area",
                             f"no non-skin eye area near the EyeMap peak of the {side} eye",
                             names)
        full_mask[wy0:wy1, wx0:wx1] |= m

        def put(pts, rule, note="", side=side, wx0=wx0, wy0=wy0):
            for k in _NAMES:
                tr.place(f"eye_{side}_{k}", (pts[k][0] + wx0, pts[k][1] + wy0), rule, note)

        put(pts, "eye candidate", "EyeMap peak, non-skin component and Canny")
        for rule, fn, kw in (
                ("eye rule 1", eye_rule_1, {"max_height_to_width": p.max_height_to_width,
                                            "center_y": c[1] - wy0}),
                ("eye rule 2", eye_rule_2, {}),
                ("eye rule 3", eye_rule_3, {"max_width_to_height": p.max_width_to_height})):
            pts, changed = fn(m, pts, inner_is_right=inner_is_right, **kw)
            if changed:
                put(pts, rule)
            else:
                tr.check(names, rule)
        found[side] = pts
    a.maps["eye_mask"] = full_mask
