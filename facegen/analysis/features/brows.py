"""Eyebrow feature points (paper sections 2.3 and 3.1): dark pixels above each eye, then the
brow rules 1-5.

Points per brow: ``brow_{r,l}_inner`` (the start point, near the nose), ``_outer`` (the end
point, near the ear) and ``_top`` (the upper point).
"""

from __future__ import annotations

import cv2
import numpy as np

from facegen.analysis.features._common import (
    Tracer,
    clip_box,
    components,
    otsu_threshold,
    require_maps,
    require_points,
)
from facegen.params import BrowParams

__all__ = ["brow_box", "brow_mask", "brow_points_of_mask", "brow_rules", "brows_stage",
           "lowest_runs"]


def brow_box(eye: dict, eye_distance: float, *, inner_is_right: bool,
             height: float = BrowParams.search_height, gap: float = BrowParams.search_gap,
             extend_outer: float = BrowParams.extend_outer,
             extend_inner: float = BrowParams.extend_inner) -> tuple[float, float, float, float]:
    """The search box above one eye, ``(x0, y0, x1, y1)`` in image pixels (floats).

    Parameters
    ----------
    eye : dict inner/outer/top/bottom -> (x, y)
    eye_distance : float
        Distance between the two eye centres (the unit of the box).
    inner_is_right : bool, keyword-only
        The inner corner is the eye's rightmost point (subject's right eye).
    height, gap : float, keyword-only
        The box spans ``gap`` to ``gap + height`` eye distances above the eye's upper point.
    extend_outer, extend_inner : float, keyword-only
        It reaches this many eye distances beyond the outer and inner corners.

    Returns
    -------
    (x0, y0, x1, y1)

    Notes
    -----
    Section 2.3 of [1]_: "this study then searches for the eyebrows in the area above the
    eyes"; the box sizes are ours (the paper gives none), in eye distances, which are
    measured more reliably than one eye's width.

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    """
    d = eye_distance
    ty = eye["top"][1]
    lo_x = min(eye["inner"][0], eye["outer"][0])
    hi_x = max(eye["inner"][0], eye["outer"][0])
    if inner_is_right:
        x0, x1 = lo_x - extend_outer * d, hi_x + extend_inner * d
    else:
        x0, x1 = lo_x - extend_inner * d, hi_x + extend_outer * d
    return x0, ty - (gap + height) * d, x1, ty - gap * d


def brow_mask(grey: np.ndarray, nonskin: np.ndarray | None = None, *,
              threshold: float = BrowParams.threshold,
              contrast: float = BrowParams.contrast,
              skin_percentile: float = BrowParams.skin_percentile,
              first_run: bool = BrowParams.first_run,
              max_height: float | None = None) -> np.ndarray:
    """Dark (brow) pixels of a box above the eye.

    Parameters
    ----------
    grey : ndarray of uint8 (h, w)
    nonskin : ndarray of bool (h, w), optional
        When given, a brow pixel must also be non-skin.
    threshold : float, keyword-only
        Where between the darkest pixel (0) and Otsu's threshold (1) of the box the cut lies;
        1 keeps everything darker than Otsu's threshold.
    contrast : float, keyword-only
        Also dark: at least this share darker than the box's ``skin_percentile``-th grey
        percentile (the skin, even when hair fills half the box); ours, for light brows.
        0 switches it off.
    skin_percentile : float, keyword-only
    first_run : bool, keyword-only
        Keep, per column, only the lowest dark run (ours: hair above the brow stays out).
    max_height : float, optional, keyword-only
        With ``first_run``, drop columns whose lowest run is taller than this (pixels),
        unless that drops most columns (then it is a thick brow and all are kept).

    Returns
    -------
    ndarray of bool (h, w)

    Notes
    -----
    "The central area of the eyebrow is relatively black" [1]_: the brow is the dark class of
    the box's grey levels.

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    """
    g = grey.astype(np.float32)
    if g.size == 0:
        return np.zeros(grey.shape, bool)
    t = otsu_threshold(g)
    lo = float(g.min())
    cut = lo + threshold * (t - lo) if threshold < 1 else t
    if contrast > 0:
        # faint brows are lighter than Otsu's cut (which then splits hair from skin)
        cut = max(cut, float(np.percentile(g, skin_percentile)) * (1.0 - contrast))
    m = g <= cut
    if nonskin is not None:
        m &= nonskin
    m = cv2.morphologyEx(m.astype(np.uint8), cv2.MORPH_OPEN, np.ones((2, 2), np.uint8)) > 0
    if first_run:
        runs = lowest_runs(m, max_height)
        if max_height is not None and runs.any(axis=0).sum() < 0.5 * m.any(axis=0).sum():
            runs = lowest_runs(m)     # most columns "too tall": a thick brow, not hair
        m = runs
    return m


def lowest_runs(mask: np.ndarray, max_height: float | None = None) -> np.ndarray:
    """Per column, only the lowest run of True pixels (the first dark run above the eye).

    Parameters
    ----------
    mask : ndarray of bool (h, w)
        Dark pixels of the box above an eye (its last row is next to the eye).
    max_height : float, optional
        Columns whose lowest run is taller than this many pixels are dropped.

    Returns
    -------
    ndarray of bool (h, w)

    Notes
    -----
    Ours: hair above a skin gap does not join the brow, and a tall dark run (hair at the
    temple) is not a brow; the paper's rule 4 [1]_ handles what is left.

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    """
    h, w = mask.shape
    if h == 0 or w == 0:
        return mask.copy()
    f = mask[::-1]                              # row 0 = the box's bottom (next to the eye)
    has = f.any(axis=0)
    start = np.argmax(f, axis=0)
    rows = np.arange(h)[:, None]
    after = rows >= start[None, :]
    gap = ~f & after
    end = np.where(gap.any(axis=0), np.argmax(gap, axis=0), h)
    keep = has
    if max_height is not None:
        keep = keep & (end - start <= max_height)     # a taller run is hair, not a brow
    run = after & (rows < end[None, :]) & keep[None, :]
    return run[::-1]


def _select_component(mask: np.ndarray, eye_x: tuple[float, float], ew: float,
                      lowness: float = BrowParams.lowness):
    # join the fragments of a faint brow along its length before labelling
    k = max(3, int(round(0.15 * ew)) | 1)
    joined = cv2.morphologyEx(mask.astype(np.uint8), cv2.MORPH_CLOSE,
                              np.ones((1, k), np.uint8)) > 0
    comps = components(joined, min_area=max(3, int(0.02 * ew * ew)))
    if not comps:
        return None
    best, best_score = None, 0.0
    lo, hi = eye_x
    for c in comps:
        x0, y0, x1, y1 = c["bbox"]
        overlap = max(0.0, min(hi, x1) - max(lo, x0))
        if overlap <= 0.15 * ew:
            continue
        # wide and low (near the eye) beats hair at the top of the box
        score = overlap * (1.0 + lowness * c["centroid"][1] / mask.shape[0])
        if score > best_score:
            best, best_score = c, score
    if best is None:
        return None
    return (best["labels"] == best["label"]) & mask


def brow_points_of_mask(mask: np.ndarray, *, inner_is_right: bool,
                        end_y: str = BrowParams.end_y, end_columns: int = 2,
                        top_tie: str = BrowParams.top_tie,
                        top_span: float = BrowParams.top_span) -> dict | None:
    """Start, end and upper points of one brow's pixels, in the mask's pixels.

    Parameters
    ----------
    mask : ndarray of bool (h, w)
    inner_is_right : bool, keyword-only
    end_y : {"lowest", "middle", "highest"}, keyword-only
        Which pixel of the extreme columns gives the start/end point's y: the paper takes the
        lowest; "middle" takes the mid-thickness.
    end_columns : int, keyword-only
        Columns averaged at each end.
    top_tie : {"ear", "middle"}, keyword-only
        Of several highest pixels: the one nearest the ear (the paper) or the middle of
        them (ours; the default: a flat-topped brow's upper point is its middle).
    top_span : float, keyword-only
        The upper point is the highest pixel among the middle ``top_span`` of the brow's
        columns (ours; 1 is the paper's whole brow).

    Returns
    -------
    dict inner/outer/top -> (x, y), or None for an empty mask

    Notes
    -----
    Section 2.3 of [1]_: the points nearest the ears (the face centre) with the lowest
    position are the end (start) points; the highest pixel is the upper point, and of several
    the one nearest the ear.

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    """
    cols = np.flatnonzero(mask.any(axis=0))
    if cols.size == 0:
        return None

    def end(cs):
        rows = np.flatnonzero(mask[:, cs].any(axis=1))
        y = {"lowest": rows[-1], "highest": rows[0]}.get(end_y, 0.5 * (rows[0] + rows[-1]))
        return float(np.mean(cs)), float(y)

    k = max(1, end_columns)
    left, right = end(cols[:k]), end(cols[-k:])
    span = mask
    if top_span < 1.0:
        # ours: the upper point is looked for in the middle of the brow's columns, where
        # hair at the temple or over the brow's inner end cannot take it
        c0, c1 = cols[0], cols[-1]
        half = 0.5 * top_span * (c1 - c0)
        mid = 0.5 * (c0 + c1)
        lo, hi = int(np.ceil(mid - half)), int(np.floor(mid + half))
        span = np.zeros_like(mask)
        span[:, lo:hi + 1] = mask[:, lo:hi + 1]
        if not span.any():
            span = mask
    rows = np.flatnonzero(span.any(axis=1))
    r_top = int(rows[0])
    top_cols = np.flatnonzero(span[r_top])
    if top_tie == "ear":
        # the paper: of several highest pixels, the one nearest the ear
        tx = float(top_cols[0] if inner_is_right else top_cols[-1])
    else:
        tx = float(0.5 * (top_cols[0] + top_cols[-1]))
    inner, outer = (right, left) if inner_is_right else (left, right)
    return {"inner": inner, "outer": outer, "top": (tx, float(r_top))}


def brow_rules(mask: np.ndarray, pts: dict, eye: dict, *, inner_is_right: bool,
               max_gap_eye_heights: float = BrowParams.max_gap_eye_heights,
               min_width_to_eye: float = BrowParams.min_width_to_eye):
    """The brow rules 1-5 of section 3.1 [1]_, in order, on one brow.

    Parameters
    ----------
    mask : ndarray of bool
        The brow's pixels (in the same pixels as ``pts`` and ``eye``).
    pts : dict inner/outer/top -> (x, y)
    eye : dict inner/outer/top/bottom -> (x, y)
    inner_is_right : bool, keyword-only
    max_gap_eye_heights : float, keyword-only
        Rule 4: the upper point lies at most this many eye heights above the eye's upper point.
    min_width_to_eye : float, keyword-only
        Rule 2: the brow spans at least this many eye widths, centred on the eye. The paper
        says 1 (at least the eye's width); brows are 1.2 to 2.2 eye widths wide on our
        synthetic and real faces, so the default 1.2 extends a faint brow found only in part.

    Returns
    -------
    list of (rule, dict of corrected points)
        One entry per rule that moved a point; ``pts`` is not modified.

    Notes
    -----
    1. The brow points lie above the eye's upper point (else they are moved to one pixel
       above it).
    2. The brow is at least as wide as the eye (``min_width_to_eye`` eye widths): a start/end
       point inside that span moves out to its end.
    3. The upper point lies between start and end in x (else it moves to the brow's highest
       pixel between them).
    4. The upper point is within ``3 x`` eye height of the eye's upper point, else it is in
       the hair and moves to the highest brow pixel inside that limit (or to the limit).
    5. Start/end may not be above the upper point; else they move down to the lowest brow
       pixel of their column between the upper point and the eye's upper point.

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    """
    cur = dict(pts)
    out = []
    eye_top = eye["top"][1]
    eh = max(1.0, eye["bottom"][1] - eye["top"][1])

    def col_rows(x, lo, hi):
        c = int(round(x))
        if not 0 <= c < mask.shape[1]:
            return np.zeros(0, int)
        r = np.flatnonzero(mask[:, c])
        return r[(r >= lo) & (r <= hi)]

    # rule 1
    ch = {k: (v[0], eye_top - 1.0) for k, v in cur.items() if v[1] >= eye_top}
    if ch:
        cur.update(ch)
    out.append(("brow rule 1", ch))
    # rule 2
    ch = {}
    ix, ox = eye["inner"][0], eye["outer"][0]
    grow = 0.5 * (min_width_to_eye - 1.0) * abs(ox - ix)
    ix, ox = (ix + grow, ox - grow) if inner_is_right else (ix - grow, ox + grow)
    if inner_is_right:
        if cur["inner"][0] < ix:
            ch["inner"] = (ix, cur["inner"][1])
        if cur["outer"][0] > ox:
            ch["outer"] = (ox, cur["outer"][1])
    else:
        if cur["inner"][0] > ix:
            ch["inner"] = (ix, cur["inner"][1])
        if cur["outer"][0] < ox:
            ch["outer"] = (ox, cur["outer"][1])
    cur.update(ch)
    out.append(("brow rule 2", ch))
    # rule 3
    ch = {}
    lo_x, hi_x = sorted((cur["inner"][0], cur["outer"][0]))
    if not lo_x <= cur["top"][0] <= hi_x:
        sub = mask[:, int(np.ceil(lo_x)):int(np.floor(hi_x)) + 1]
        rows = np.flatnonzero(sub.any(axis=1))
        if rows.size:
            cs = np.flatnonzero(sub[rows[0]])
            ch["top"] = (float(int(np.ceil(lo_x)) + cs.mean()), float(rows[0]))
        else:
            ch["top"] = (float(np.clip(cur["top"][0], lo_x, hi_x)), cur["top"][1])
    cur.update(ch)
    out.append(("brow rule 3", ch))
    # rule 4
    ch = {}
    limit = eye_top - max_gap_eye_heights * eh
    if cur["top"][1] < limit:
        lo_r = int(np.ceil(limit))
        sub = mask[lo_r:, int(np.ceil(lo_x)):int(np.floor(hi_x)) + 1] if lo_r < mask.shape[0] \
            else np.zeros((0, 0), bool)
        rows = np.flatnonzero(sub.any(axis=1)) if sub.size else np.zeros(0, int)
        if rows.size:
            cs = np.flatnonzero(sub[rows[0]])
            ch["top"] = (float(int(np.ceil(lo_x)) + cs.mean()), float(lo_r + rows[0]))
        else:
            ch["top"] = (cur["top"][0], float(limit))
    cur.update(ch)
    out.append(("brow rule 4", ch))
    # rule 5
    ch = {}
    for k in ("inner", "outer"):
        if cur[k][1] < cur["top"][1]:
            rows = col_rows(cur[k][0], cur["top"][1], eye_top)
            y = float(rows[-1]) if rows.size else 0.5 * (cur["top"][1] + eye_top)
            ch[k] = (cur[k][0], y)
    cur.update(ch)
    out.append(("brow rule 5", ch))
    return out


_NAMES = ("inner", "outer", "top")


def brows_stage(a) -> None:
    """Locate the six brow points above the located eyes, then brow rules 1-5.

    Adds map ``brow_mask`` (bool, both brows' pixels, used by Table 1's brow centre) and info
    ``brow_r_box`` / ``brow_l_box``.
    """
    require_maps(a, "brows", ("grey",))
    p = a.params.brows
    tr = Tracer(a)
    shape = a.image.shape
    skin = a.maps.get("skin")
    full = np.zeros(shape[:2], bool)
    need = tuple(f"eye_{sd}_{k}" for sd in "rl" for k in ("inner", "outer", "top", "bottom"))
    require_points(a, "brows", need, "brows need the eyes")
    centres = [0.5 * (np.array(a.points[f"eye_{sd}_inner"]) + np.array(a.points[f"eye_{sd}_outer"]))
               for sd in "rl"]
    d = float(np.hypot(*(centres[1] - centres[0])))
    try:
        for side in ("r", "l"):
            eye_names = tuple(f"eye_{side}_{k}" for k in ("inner", "outer", "top", "bottom"))
            require_points(a, "brows", eye_names, "brows need the eyes")
            eye = {k: a.points[f"eye_{side}_{k}"] for k in ("inner", "outer", "top", "bottom")}
            names = [f"brow_{side}_{k}" for k in _NAMES]
            inner_is_right = side == "r"
            box = clip_box(brow_box(eye, d, inner_is_right=inner_is_right,
                                    height=p.search_height,
                                    gap=p.search_gap, extend_outer=p.extend_outer,
                                    extend_inner=p.extend_inner), shape)
            a.info[f"brow_{side}_box"] = box
            x0, y0, x1, y1 = box
            if x1 - x0 < 4 or y1 - y0 < 3:
                raise tr.give_up("brows", "brow box",
                                 f"no room above the {side} eye for a brow", names)
            g = a.maps["grey"][y0:y1, x0:x1]
            ns = ~skin[y0:y1, x0:x1] if (skin is not None and p.require_nonskin) else None
            m = brow_mask(g, ns, threshold=p.threshold, contrast=p.contrast,
                          skin_percentile=p.skin_percentile,
                          max_height=p.max_thickness * d,
                          first_run=p.first_run)
            ew = abs(eye["inner"][0] - eye["outer"][0])
            sel = _select_component(m, (min(eye["inner"][0], eye["outer"][0]) - x0,
                                        max(eye["inner"][0], eye["outer"][0]) - x0), ew,
                                    lowness=p.lowness)
            if sel is None:
                raise tr.give_up("brows", "brow mask",
                                 f"no dark brow pixels above the {side} eye", names)
            full[y0:y1, x0:x1] |= sel
            pts = brow_points_of_mask(sel, inner_is_right=inner_is_right, end_y=p.end_y,
                                      top_tie=p.top_tie, top_span=p.top_span)
            for k in _NAMES:
                tr.place(f"brow_{side}_{k}", (pts[k][0] + x0, pts[k][1] + y0), "brow candidate",
                         "dark pixels above the eye")
            local_eye = {k: (v[0] - x0, v[1] - y0) for k, v in eye.items()}
            for rule, ch in brow_rules(sel, pts, local_eye, inner_is_right=inner_is_right,
                                       max_gap_eye_heights=p.max_gap_eye_heights,
                                       min_width_to_eye=p.min_width_to_eye):
                for k in _NAMES:
                    if k in ch:
                        tr.place(f"brow_{side}_{k}", (ch[k][0] + x0, ch[k][1] + y0), rule)
                    else:
                        tr.check([f"brow_{side}_{k}"], rule)
    finally:
        a.maps["brow_mask"] = full
