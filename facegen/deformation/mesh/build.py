"""Organ meshes from feature points: the paper's triangles with Table 1's correction points,
joined and wrapped in a ring of fixed anchors (ours).

Why each addition exists and what it guards against: ``docs/design/mesh.md``.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence

import numpy as np

from facegen.deformation.mesh.frame import (
    CONTOUR_EXPONENT,
    contour_half_width,
    contour_radius,
    face_contour,
    face_frame,
)
from facegen.deformation.mesh.transform import OrganMesh, signed_areas
from facegen.deformation.mesh.triangles import ORGANS
from facegen.errors import MeshError
from facegen.params import WarpParams
from facegen.points import CORRECTION_POINTS, correction_points

# --------------------------------------------------------------------------------------------
# Organ meshes


def build_meshes(points: Mapping[str, Sequence[float]], image_shape: Sequence[int], *,
                 organs: Sequence[str] = ("face",),
                 ring_scale: float = WarpParams.ring_scale,
                 ring_pad: float = WarpParams.ring_pad,
                 ring_points: int = WarpParams.ring_points,
                 brow_headroom: float = WarpParams.brow_headroom,
                 cheek_reach: float = WarpParams.cheek_reach,
                 chin_headroom: float = WarpParams.chin_headroom,
                 contour_scale: float = WarpParams.contour_scale,
                 contour_band: float = WarpParams.contour_band) -> dict[str, OrganMesh]:
    """The organ meshes of the paper's Figures 4b, 6 and 9, each wrapped in an anchor ring.

    Parameters
    ----------
    points : mapping name -> (x, y)
        Located and Table 1 correction points (``FeaturePoints.with_corrections()``).
    image_shape : (H, W, ...)
        Anchors are kept on the image.
    organs : sequence of str
        Which meshes to build: ``"face"`` (default: eyes, brows, nose and mouth joined in
        one mesh with one anchor ring) or the organs alone, ``"eyes"`` and ``"mouth"`` (then
        their rings stay apart at a line between the nose bridge and the nose wings).
    ring_scale, ring_pad, ring_points : float, float, int
        The anchor ring: an ellipse in the face frame through the organ's farthest boundary
        point, scaled by ``ring_scale``, plus ``ring_pad`` eye distances, with ``ring_points``
        anchors (see the module notes).
    brow_headroom : float
        Minimum height, in brow lengths, of the upper brow correction points above the brow
        start/end points (see the module notes).
    chin_headroom : float
        The Table 1 points below the mouth are placed at least this many lip lengths below
        the mouth corner of their side (see the module notes).
    cheek_reach : float
        The fixed cheek point beside each mouth corner lies this many times the corner's
        distance to the brow-end vertical beyond that vertical (see the module notes).
    contour_scale, contour_band : float
        Below the nose wings, the anchors stay within ``contour_scale`` times the face contour
        of :func:`face_contour`, the cheek points and the points below the mouth within
        ``contour_scale - contour_band`` (see the module notes); ``contour_scale=inf``
        turns the bound off.

    Returns
    -------
    dict organ -> OrganMesh

    Raises
    ------
    MeshError
        A needed point is missing or the points do not make a valid mesh.

    Notes
    -----
    Triangles per Figures 4b, 6 and 9 of [1]_ (the Figure 9 eyelid triangulation, under which
    the eye white shrinks as the lid closes); the anchor ring is our addition.

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    """
    if ring_points < 8:
        raise MeshError(f"ring_points must be at least 8, got {ring_points}")
    h, w = int(image_shape[0]), int(image_shape[1])
    pts = {n: np.asarray(p, dtype=np.float64) for n, p in points.items()}
    u, v = face_frame(pts)
    pts = frame_corrections(pts)
    pts = _bridge_inside(pts, u)
    pts = _with_headroom(pts, v, brow_headroom)
    pts, contour = _mouth_fixed(pts, u, v, (h, w), cheek_reach=cheek_reach,
                                chin_headroom=chin_headroom, contour_scale=contour_scale,
                                contour_band=contour_band)
    eye_dist = float(np.hypot(*(0.5 * (pts["eye_l_inner"] + pts["eye_l_outer"])
                                - 0.5 * (pts["eye_r_inner"] + pts["eye_r_outer"]))))
    split = _split_level(pts, v)
    out = {}
    for organ in organs:
        if organ not in ORGANS:
            raise MeshError(f"unknown organ {organ!r}; choose from {', '.join(ORGANS)}")
        tris, boundary = ORGANS[organ]
        names: list[str] = []
        for t in tris:
            for n in t:
                if n not in names:
                    names.append(n)
        missing = [n for n in names if n not in pts]
        if missing:
            raise MeshError(f"the {organ} mesh needs point {missing[0]!r}; add the Table 1 "
                            "correction points with FeaturePoints.with_corrections()",
                            point=missing[0])
        xy = np.array([pts[n] for n in names])
        ring = _ring(np.array([pts[n] for n in boundary]), u, v, organ=organ,
                     split=None if organ == "face" else split,
                     scale=ring_scale, pad=ring_pad * eye_dist, n=ring_points, shape=(h, w))
        if contour is not None:
            ring = _ring_inside(ring, np.array([pts[n] for n in boundary]), contour_scale,
                                contour, u, v, beyond=organ == "face")
        ring_names = [f"{organ}_ring_{k:02d}" for k in range(len(ring))]
        all_names = names + ring_names
        index = {n: i for i, n in enumerate(all_names)}
        all_xy = np.vstack([xy, ring])
        stitch = _stitch([index[n] for n in boundary], list(range(len(names), len(all_names))),
                         all_xy, u, v)
        inner_tri = [[index[a], index[b], index[c]] for a, b, c in _brow_diagonals(tris, pts)]
        tri = np.array(inner_tri + stitch, dtype=np.int64)
        area = signed_areas(all_xy, tri)
        if _overlaps(all_xy, tri, area, len(names)):
            # the angular walk failed (an anchor close beside a boundary point, as the
            # contour bound makes them): clip ears off the band instead
            stitch = _stitch_ears([index[n] for n in boundary],
                                  list(range(len(names), len(all_names))), all_xy)
            tri = np.array(inner_tri + stitch, dtype=np.int64)
            area = signed_areas(all_xy, tri)
        tri[area < 0] = tri[area < 0][:, [0, 2, 1]]
        _check_mesh(organ, all_names, all_xy, tri)
        all_xy.flags.writeable = False     # meshes are shared (cached by generate)
        tri.flags.writeable = False
        out[organ] = OrganMesh(organ, tuple(all_names), all_xy, tri, tuple(boundary))
    return out


def mouth_fixed_points(points: Mapping[str, Sequence[float]],
                       image_shape: Sequence[int] | None = None, *,
                       cheek_reach: float = WarpParams.cheek_reach,
                       chin_headroom: float = WarpParams.chin_headroom,
                       contour_scale: float = WarpParams.contour_scale,
                       contour_band: float = WarpParams.contour_band
                       ) -> dict[str, np.ndarray]:
    """Where :func:`build_meshes` puts the fixed points around the mouth.

    Parameters
    ----------
    points : mapping name -> (x, y)
        Located and Table 1 correction points.
    image_shape : (H, W, ...), optional
        The points are kept on the image when given.
    cheek_reach, chin_headroom, contour_scale, contour_band : float
        As in :func:`build_meshes`.

    Returns
    -------
    dict name -> ndarray (2,)
        ``mouth_{r,l}_cheek`` and ``mouth_{r,l}_below`` (Table 1's points below the mouth,
        moved as the module notes say); the expressions keep the mouth corners short of the
        line between them (:data:`facegen.deformation.expressions.CHEEK_KEEP`).
    """
    pts = {n: np.asarray(p, dtype=np.float64) for n, p in points.items()}
    u, v = face_frame(pts)
    pts = frame_corrections(pts)
    shape = (np.inf, np.inf) if image_shape is None else (int(image_shape[0]),
                                                          int(image_shape[1]))
    pts, _ = _mouth_fixed(pts, u, v, shape, cheek_reach=cheek_reach,
                          chin_headroom=chin_headroom, contour_scale=contour_scale,
                          contour_band=contour_band)
    return {n: pts[n] for n in ("mouth_r_cheek", "mouth_l_cheek", "mouth_r_below",
                                "mouth_l_below") if n in pts}


def _mouth_fixed(pts, u, v, shape, *, cheek_reach, chin_headroom, contour_scale,
                 contour_band):
    pts = _with_chin_headroom(pts, v, chin_headroom, shape)
    pts = _with_cheeks(pts, u, cheek_reach, shape)
    contour = None
    if np.isfinite(contour_scale) and "face_bottom" in pts:
        contour = face_contour(pts)
        inner = contour_scale - contour_band
        for s in ("r", "l"):
            for n in (f"mouth_{s}_cheek", f"mouth_{s}_below"):
                if n in pts:                        # across, at the same height
                    pts[n] = _pull_across(pts[n], inner, contour, u, v)
            below, corner = f"mouth_{s}_below", f"mouth_{s}_corner"
            if below in pts and corner in pts and "mouth_bottom" in pts:
                # but not in from under the corner, nor up beside the lip lower point
                pts[below] = _under(pts[below], pts[corner], pts["mouth_bottom"], inner,
                                    contour, u, v)
    return pts, contour


def frame_corrections(points: Mapping[str, Sequence[float]], *, tol: float = 0.01
                      ) -> dict[str, np.ndarray]:
    """The points with Table 1's correction points re-derived in the face frame.

    Table 1 places the correction points by image x and y (the brow's upper points at the
    brow upper point's height above the brow start and end, the points below the eyes and
    the mouth at the brow end's x...). On a rolled face that puts them across the organs
    (at 45 degrees the brow's upper points fall beside the eyes) and the mesh folds. Here
    the located points are turned into the face frame of :func:`face_frame` (x along the
    eyes, y down the face, about the eyes' centre), :func:`facegen.points.correction_points`
    applied there and the result turned back. A correction point that is not where Table 1
    puts it in image axes (within ``tol`` px: moved by hand, or the brow centre found on the
    brow mask) is kept, and a missing one stays missing; on an upright face both are the
    same.

    Parameters
    ----------
    points : mapping name -> (x, y)
    tol : float
        Pixels within which a given correction point counts as Table 1's (image axes).

    Returns
    -------
    dict name -> ndarray (2,)

    Notes
    -----
    Not in [1]_, whose faces are upright.

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    """
    pts = {n: np.asarray(p, dtype=np.float64) for n, p in points.items()}
    u, v = face_frame(pts)
    located = {n: p for n, p in pts.items() if n not in CORRECTION_POINTS}
    c = 0.25 * (pts["eye_r_inner"] + pts["eye_r_outer"] + pts["eye_l_inner"]
                + pts["eye_l_outer"])
    axes = correction_points({n: (float(p[0]), float(p[1])) for n, p in located.items()})
    framed = correction_points({n: (float((p - c) @ u), float((p - c) @ v))
                                for n, p in located.items()})
    for n, (fx, fy) in framed.items():
        given = pts.get(n)
        if given is not None and n in axes and float(np.hypot(*(given - axes[n]))) <= tol:
            pts[n] = c + fx * u + fy * v
    return pts


def _bridge_inside(pts: dict[str, np.ndarray], u: np.ndarray, margin: float = 0.25
                   ) -> dict[str, np.ndarray]:
    """Each nose bridge point moved across (along ``u``) to between the eye's inner corner
    and the nose ridge (the bridges' midpoint), at least ``margin`` of that gap from the
    corner. On a turned face the 68-point estimate of the near side's bridge point (a fixed
    share of the nostril width from the ridge) lands beyond the eye corner, which turns the
    triangle (brow start, eye inner corner, bridge point) over."""
    names = ("nose_r_bridge", "nose_l_bridge", "eye_r_inner", "eye_l_inner")
    if not all(n in pts for n in names):
        return pts
    pts = dict(pts)
    ridge = 0.5 * float((pts["nose_r_bridge"] + pts["nose_l_bridge"]) @ u)
    for s, sign in (("r", -1.0), ("l", 1.0)):
        b, e = pts[f"nose_{s}_bridge"], pts[f"eye_{s}_inner"]
        gap = sign * (float(e @ u) - ridge)          # > 0: the corner is out from the ridge
        at = sign * (float(b @ u) - ridge)
        if gap > 0 and at > (1 - margin) * gap:
            pts[f"nose_{s}_bridge"] = b + sign * ((1 - margin) * gap - at) * u
    return pts


def _with_headroom(pts: dict[str, np.ndarray], v: np.ndarray, headroom: float):
    pts = dict(pts)
    for s in ("r", "l"):
        need = [f"brow_{s}_{k}" for k in ("inner", "outer", "inner_upper", "outer_upper")]
        if not all(n in pts for n in need):
            continue
        length = float(np.hypot(*(pts[f"brow_{s}_outer"] - pts[f"brow_{s}_inner"])))
        for k in ("inner", "outer"):
            base, up = pts[f"brow_{s}_{k}"], pts[f"brow_{s}_{k}_upper"]
            height = float(np.dot(base - up, v))           # how far the upper point is above
            if height < headroom * length:
                pts[f"brow_{s}_{k}_upper"] = up - (headroom * length - height) * v
        if f"brow_{s}_top" in pts:
            # a fixed point above the brow upper point, on the line of the two upper points
            # or higher, so the upper point is inside the mesh and can move up or down
            top = pts[f"brow_{s}_top"]
            a, b = pts[f"brow_{s}_inner_upper"], pts[f"brow_{s}_outer_upper"]
            t = float(np.clip(np.dot(top - b, a - b) / max(np.dot(a - b, a - b), 1e-9), 0, 1))
            on_line = b + t * (a - b)
            lift = max(float(np.dot(top - on_line, v)), 0.0) + headroom * length
            pts[f"brow_{s}_top_upper"] = top - lift * v
    return pts


def _cross(p: np.ndarray, q: np.ndarray) -> float:
    return float(p[0] * q[1] - p[1] * q[0])


def _tri_quality(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> float:
    """Area over the squared longest edge (0 for a sliver, 0.43 for an equilateral)."""
    cross = _cross(b - a, c - a)
    longest = max(float(np.dot(b - a, b - a)), float(np.dot(c - b, c - b)),
                  float(np.dot(a - c, a - c)), 1e-12)
    return 0.5 * abs(float(cross)) / longest


def _brow_diagonals(tris: Sequence[tuple[str, str, str]], pts: Mapping[str, np.ndarray]
                    ) -> list[tuple[str, str, str]]:
    """The brow triangles with the diagonal of each quad beside the brow centre chosen for
    this face (see ``brow diagonals`` in the module notes)."""
    out = list(tris)
    for s in ("r", "l"):
        b = f"brow_{s}_"
        for upper, end in ((b + "inner_upper", b + "inner"), (b + "outer_upper", b + "outer")):
            # the quad top - upper - end - centre, split by default along upper - centre
            top, cen = b + "top", b + "center"
            names = (top, upper, end, cen)
            if not all(n in pts for n in names):
                continue
            old = [t for t in out if set(t) in ({top, upper, cen}, {upper, end, cen})]
            if len(old) != 2:
                continue
            q = [pts[n] for n in names]
            # convex: the four turns round the quad have one sign (else the flip overlaps)
            turns = [_cross(q[(k + 1) % 4] - q[k], q[(k + 2) % 4] - q[(k + 1) % 4])
                     for k in range(4)]
            if not (all(t > 0 for t in turns) or all(t < 0 for t in turns)):
                continue
            now = min(_tri_quality(q[0], q[1], q[3]), _tri_quality(q[1], q[2], q[3]))
            flip = min(_tri_quality(q[0], q[1], q[2]), _tri_quality(q[0], q[2], q[3]))
            if flip > now:
                i = out.index(old[0])
                out.remove(old[0])
                out.remove(old[1])
                out[i:i] = [(top, upper, end), (top, end, cen)]
    return out


def _with_chin_headroom(pts, v, headroom, shape):
    pts = dict(pts)
    if "mouth_r_corner" not in pts or "mouth_l_corner" not in pts:
        return pts
    lip = float(np.hypot(*(pts["mouth_l_corner"] - pts["mouth_r_corner"])))
    for s in ("r", "l"):
        below, corner = pts.get(f"mouth_{s}_below"), pts[f"mouth_{s}_corner"]
        if below is None:
            continue
        depth = float(np.dot(below - corner, v))
        if depth < headroom * lip:
            pts[f"mouth_{s}_below"] = below + (headroom * lip - depth) * v
    return pts


def _with_cheeks(pts, u, reach, shape):
    pts = dict(pts)
    for s in ("r", "l"):
        corner, outer = pts.get(f"mouth_{s}_corner"), pts.get(f"brow_{s}_outer")
        if corner is None or outer is None:
            continue
        out = -u if s == "r" else u
        dist = max(float(np.dot(outer - corner, out)), 1.0)
        p = corner + (1 + reach) * dist * out
        pts[f"mouth_{s}_cheek"] = p
    return pts


def _split_level(pts: dict[str, np.ndarray], v: np.ndarray) -> float | None:
    """The v-coordinate between the eye mesh (above) and the mouth mesh (below)."""
    upper = [n for n in ("nose_r_bridge", "nose_l_bridge") if n in pts]
    lower = [n for n in ("nose_r_wing", "nose_l_wing", "nose_center") if n in pts]
    if not upper or not lower:
        return None
    top = max(float(np.dot(pts[n], v)) for n in upper)
    bottom = min(float(np.dot(pts[n], v)) for n in lower)
    if bottom <= top:
        raise MeshError("the nose wings are not below the nose bridge points; check the nose "
                        "points", point="nose_center")
    return 0.5 * (top + bottom)


def _ring(boundary: np.ndarray, u, v, *, organ, split, scale, pad, n, shape) -> np.ndarray:
    c = boundary.mean(axis=0)
    pu = (boundary - c) @ u
    pv = (boundary - c) @ v
    eu = max(float(np.abs(pu).max()), 1.0)
    ev = max(float(np.abs(pv).max()), 1.0)
    k = float(np.sqrt((pu / eu) ** 2 + (pv / ev) ** 2).max()) * scale
    ang = 2 * np.pi * (np.arange(n) + 0.5) / n
    ru = eu * k + pad
    rv = ev * k + pad
    qu = ru * np.cos(ang)
    qv = rv * np.sin(ang)
    if split is not None:
        s = split - float(c @ v)
        qv = np.minimum(qv, s) if organ == "eyes" else np.maximum(qv, s)
    return c + qu[:, None] * u + qv[:, None] * v


def _pull_across(p: np.ndarray, limit: float, contour, u, v) -> np.ndarray:
    """A point outside ``limit`` times the contour moved across the face (along ``u``, to
    the midline) onto it, at the same height."""
    if contour_radius(p, contour, u, v)[0] <= limit:
        return p
    c, a, b = contour
    d = p - c
    y = max(float(d @ v), 0.0) / b
    x = max(limit ** CONTOUR_EXPONENT - y ** CONTOUR_EXPONENT, 0.0) ** (1 / CONTOUR_EXPONENT)
    du = float(d @ u)
    return p + (np.sign(du) * x * float(contour_half_width(a, du)) - du) * u


def _under(p: np.ndarray, corner: np.ndarray, bottom: np.ndarray, limit: float, contour,
           u, v) -> np.ndarray:
    """A point below the mouth that is nearer the midline than the mouth corner above it,
    moved up along ``limit`` times the contour towards below the corner, but staying at
    least half way from the lip lower point's height down to the contour's bottom."""
    c, a, b = contour
    side = float((corner - c) @ u)
    x_corner = abs(side)
    a = float(contour_half_width(a, side))
    if abs(float((p - c) @ u)) >= x_corner:
        return p
    e = CONTOUR_EXPONENT
    x = min(x_corner / a, limit)
    y = (limit ** e - x ** e) ** (1 / e)
    y_bottom = max(float((bottom - c) @ v) / b, 0.0)
    y_min = y_bottom + 0.5 * max(limit - y_bottom, 0.0)
    if y < y_min:
        y = y_min
        x = max(limit ** e - y ** e, 0.0) ** (1 / e)
    return c + np.sign(side) * x * a * u + y * b * v


def _ray_polygon(c: np.ndarray, d: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """For rays ``c + t d`` (d: (A, 2)), the largest t where each meets the closed polygon."""
    p0 = poly - c
    e = np.roll(poly, -1, axis=0) - poly
    den = d[:, None, 0] * e[None, :, 1] - d[:, None, 1] * e[None, :, 0]      # (A, B)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (p0[None, :, 0] * e[None, :, 1] - p0[None, :, 1] * e[None, :, 0]) / den
        s = (p0[None, :, 0] * d[:, None, 1] - p0[None, :, 1] * d[:, None, 0]) / den
    hit = np.isfinite(t) & (t > 0) & (s >= -1e-9) & (s <= 1 + 1e-9)
    return np.where(hit, t, 0.0).max(axis=1)


def _ring_inside(ring, boundary, limit, contour, u, v, *, clearance=1.02,
                 beyond: bool = True):
    """Anchors moved along their ray from the boundary's centre to within ``limit`` times
    the face contour, but never closer to the centre than ``clearance`` times the boundary
    polygon along that ray (the ring must still wrap the organ), and then out to the convex
    hull of the ring, so that it has no dent that the stitching could not follow."""
    c = boundary.mean(axis=0)
    d = ring - c
    t_b = _ray_polygon(c, d, boundary)
    # the largest fraction of each ray inside the contour limit: bisection, all at once
    lo, hi = np.zeros(len(ring)), np.ones(len(ring))
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        ok = contour_radius(c + d * mid[:, None], contour, u, v) <= limit
        lo = np.where(ok, mid, lo)
        hi = np.where(ok, hi, mid)
    f = np.maximum(lo, np.minimum(1.0, clearance * t_b))
    # every boundary point inside the chord of the two anchors either side of it (the
    # anchors are in order of angle), pushing those two out a little at a time
    ang_a = np.arctan2(d @ v, d @ u)
    rel = boundary - c
    for _ in range(60):
        q = c + d * f[:, None]
        need = []
        for b in rel:
            ab = float(np.arctan2(b @ v, b @ u))
            k = int(np.argmin(np.mod(ang_a - ab, 2 * np.pi)))     # the next anchor
            j = (k - 1) % len(q)
            e = q[k] - q[j]
            n = np.array([e[1], -e[0]]) / max(float(np.hypot(*e)), 1e-9)
            if np.dot(q[j] - c, n) < 0:
                n = -n                                             # outwards
            margin = max(1.5, (clearance - 1) * float(np.hypot(*b)))
            if float(np.dot(q[j] - c - b, n)) < margin:
                need += [j, k]
        if not need:
            break
        f[np.unique(need)] *= 1.03
    q = c + d * f[:, None]
    hull = q[_hull(q)]
    f = np.maximum(f, _ray_polygon(c, d, hull))
    if not beyond:              # never beyond where _ring put them (the rings of separate
        f = np.minimum(f, 1.0)  # organ meshes stay apart)
    return c + d * f[:, None]


def _hull(q: np.ndarray) -> np.ndarray:
    """Indices of the convex hull of points (N, 2), in order round it (monotone chain)."""
    order = np.lexsort((q[:, 1], q[:, 0]))

    def half(idx):
        out: list[int] = []
        for i in idx:
            while len(out) >= 2:
                (ax, ay), (bx, by) = q[out[-2]], q[out[-1]]
                if (bx - ax) * (q[i, 1] - ay) - (by - ay) * (q[i, 0] - ax) <= 0:
                    out.pop()
                else:
                    break
            out.append(int(i))
        return out

    lower, upper = half(order), half(order[::-1])
    return np.array(lower[:-1] + upper[:-1])


def _overlaps(xy, tri, area, first_anchor) -> bool:
    """Whether triangles (oriented like ``area``'s signs) fail to tile the ring polygon."""
    ring = xy[first_anchor:]
    hull_area = 0.5 * abs(np.dot(ring[:, 0], np.roll(ring[:, 1], -1))
                          - np.dot(ring[:, 1], np.roll(ring[:, 0], -1)))
    return bool(abs(np.abs(area).sum() - hull_area) > 1e-6 * hull_area + 1e-6)


def _stitch_ears(bidx: list[int], aidx: list[int], xy: np.ndarray) -> list[list[int]]:
    """Triangulate the band between the boundary and the ring by ear clipping: the band cut
    open along the shortest anchor-to-boundary edge is one simple polygon; each step clips
    the convex, empty ear with the largest smallest angle."""

    def shoelace(idx):
        q = xy[idx]
        return 0.5 * float(np.dot(q[:, 0], np.roll(q[:, 1], -1))
                           - np.dot(q[:, 1], np.roll(q[:, 0], -1)))

    ring = list(aidx)
    bnd = list(bidx)
    if np.sign(shoelace(bnd)) != np.sign(shoelace(ring)):
        bnd = bnd[::-1]
    d = np.hypot(*(xy[ring][:, None] - xy[bnd][None]).transpose(2, 0, 1))
    k, j = np.unravel_index(np.argmin(d), d.shape)
    ring = ring[k:] + ring[:k]
    bnd = bnd[j:] + bnd[:j]
    poly = ring + [ring[0]] + [bnd[0]] + bnd[::-1][:-1] + [bnd[0]]
    # poly: a_0 .. a_n-1, a_0, b_0, b_n-1 .. b_1, b_0 (then back to a_0)
    sense = np.sign(shoelace(poly))
    verts = list(poly)
    tris: list[list[int]] = []
    while len(verts) > 3:
        best = _best_ear(verts, xy, sense)
        if best is None:
            break                        # leave the rest to the mesh check
        n = len(verts)
        tris.append([verts[best - 1], verts[best], verts[(best + 1) % n]])
        del verts[best]
    if len(verts) == 3:
        tris.append(list(verts))
    return tris


def _best_ear(verts: list[int], xy: np.ndarray, sense: float) -> int | None:
    """The position in ``verts`` (a polygon of indices into ``xy``, turning like ``sense``)
    of the ear to clip: convex, no other vertex strictly inside, the largest smallest
    angle (the first of equals); None when there is no ear. All candidates at once."""
    v = np.asarray(verts)
    pa, pb, pc = xy[np.roll(v, 1)], xy[v], xy[np.roll(v, -1)]
    ab, ac = pb - pa, pc - pa
    cr = ab[:, 0] * ac[:, 1] - ab[:, 1] * ac[:, 0]
    cand = np.flatnonzero(cr * sense > 1e-9)
    if cand.size == 0:
        return None
    others = np.unique(v)
    q = xy[others]                                          # (m, 2)
    a_, b_, c_ = np.roll(v, 1)[cand], v[cand], np.roll(v, -1)[cand]
    dq = q[None, :, :] - pa[cand][:, None, :]               # (k, m, 2)
    abk, ack, det = ab[cand], ac[cand], cr[cand]
    # q - a = s (b - a) + t (c - a)
    s_ = (dq[..., 0] * ack[:, None, 1] - dq[..., 1] * ack[:, None, 0]) / det[:, None]
    t_ = (abk[:, None, 0] * dq[..., 1] - abk[:, None, 1] * dq[..., 0]) / det[:, None]
    inside = (s_ > 1e-9) & (t_ > 1e-9) & (s_ + t_ < 1 - 1e-9)
    inside &= (others[None, :] != a_[:, None]) & (others[None, :] != b_[:, None]) \
        & (others[None, :] != c_[:, None])
    ok = ~inside.any(axis=1)
    if not ok.any():
        return None
    cand = cand[ok]
    e = np.stack([pb[cand] - pa[cand], pc[cand] - pb[cand], pa[cand] - pc[cand]], axis=1)
    ln = np.maximum(np.hypot(e[..., 0], e[..., 1]), 1e-12)   # (k, 3)
    prev = np.roll(e, 1, axis=1)
    lp = np.roll(ln, 1, axis=1)
    cos = -(e * prev).sum(axis=2) / (ln * lp)
    smallest = np.arccos(np.clip(cos, -1, 1)).min(axis=1)
    return int(cand[int(np.argmax(smallest))])


def _stitch(bidx: list[int], aidx: list[int], xy: np.ndarray, u, v) -> list[list[int]]:
    """Triangulate the band between a star-shaped boundary and the anchor ring around it,
    walking both in order of angle around the boundary's centre."""
    c = xy[bidx].mean(axis=0)

    def ang(k):
        return float(np.arctan2((xy[k] - c) @ v, (xy[k] - c) @ u))

    # the boundary in its own order, turning the way the angle grows; a vertex whose angle
    # steps back (a concavity) keeps its predecessor's, so it shares that anchor
    bang = np.unwrap([ang(k) for k in bidx])
    if bang[-1] < bang[0]:
        bidx = bidx[::-1]
        bang = np.unwrap([ang(k) for k in bidx])
    bang = np.maximum.accumulate(bang) - bang[0] + ang(bidx[0])
    items = [(float(b), 0, k) for b, k in zip(bang, bidx, strict=True)]
    lo = float(bang[0])
    items += [(lo + float(np.mod(ang(k) - lo, 2 * np.pi)), 1, k) for k in aidx]
    items.sort()
    start = next(i for i, it in enumerate(items) if it[1] == 0)
    seq = items[start + 1:] + items[:start]
    bs = [it[2] for it in seq if it[1] == 0] + [items[start][2]]     # b_1 .. b_n, b_0
    as_ = [it[2] for it in seq if it[1] == 1]
    a_prev = as_[-1]                                                # the anchor before b_0
    anchors = [a_prev, *as_]                                        # a_0 (= a_n) .. a_n
    uv = np.stack([(xy - c) @ u, (xy - c) @ v], axis=1)

    def cross(p, q, r):
        (px, py), (qx, qy), (rx, ry) = uv[p], uv[q], uv[r]
        return (qx - px) * (ry - py) - (qy - py) * (rx - px)

    def d2(p, q):
        return float(np.sum((uv[p] - uv[q]) ** 2))

    # merge the two chains: each step adds the triangle on the next boundary point or on
    # the next anchor; take the one that is not inverted, and of two, the shorter diagonal
    b_cur, bi, ai = items[start][2], 0, 1
    tris = []
    while bi < len(bs) or ai < len(anchors):
        a_cur = anchors[ai - 1]
        can_b = bi < len(bs) and cross(b_cur, bs[bi], a_cur) < 0
        can_a = ai < len(anchors) and cross(b_cur, anchors[ai], a_cur) < 0
        if can_b and can_a:
            take_b = d2(bs[bi], a_cur) <= d2(b_cur, anchors[ai])
        elif can_b or can_a:
            take_b = can_b
        else:
            take_b = ai >= len(anchors)       # nothing valid: leave it to the mesh check
        if take_b:
            tris.append([b_cur, bs[bi], a_cur])
            b_cur = bs[bi]
            bi += 1
        else:
            tris.append([b_cur, anchors[ai], a_cur])
            ai += 1
    return tris


def _check_mesh(organ: str, names: list[str], xy: np.ndarray, tri: np.ndarray) -> None:
    area = signed_areas(xy, tri)
    scale = max(1.0, float(np.ptp(xy, axis=0).max()))
    bad = np.flatnonzero(area <= 1e-6 * scale * scale)
    if bad.size:
        t = [names[i] for i in tri[bad[0]]]
        raise MeshError(f"the {organ} mesh has a degenerate triangle {tuple(t)}; the points "
                        "are out of order (check them) or too close to the image edge",
                        point=t[0], triangle=tuple(t))
    # no two triangles overlap: their areas add up to the area inside the ring (a polygon
    # in the order the anchors were made, round the organ)
    ring = xy[[i for i, n in enumerate(names) if "_ring_" in n]]
    hx, hy = ring[:, 0], ring[:, 1]
    hull_area = 0.5 * abs(np.dot(hx, np.roll(hy, -1)) - np.dot(hy, np.roll(hx, -1)))
    if abs(area.sum() - hull_area) > 1e-6 * hull_area + 1e-6:
        raise MeshError(f"the {organ} mesh overlaps itself (triangle areas {area.sum():.1f} "
                        f"vs region {hull_area:.1f}); check that the points are in their "
                        "usual order")


@functools.lru_cache(maxsize=32)
def face_meshes(points: tuple, shape: tuple, wp: WarpParams) -> dict[str, OrganMesh]:
    """The organ meshes of a point set (``points``: a tuple of (name, (x, y)) items) with
    ``wp``'s construction parameters, cached: moving a slider of intensity or expression in
    the workbench re-uses them (they are never modified). Raises MeshError as
    :func:`build_meshes` does."""
    return build_meshes(dict(points), shape, ring_scale=wp.ring_scale, ring_pad=wp.ring_pad,
                        ring_points=wp.ring_points, brow_headroom=wp.brow_headroom,
                        cheek_reach=wp.cheek_reach, chin_headroom=wp.chin_headroom,
                        contour_scale=wp.contour_scale, contour_band=wp.contour_band)
