"""``facegen.generate``: a new expression from an image and its feature points.

Points -> Table 1 correction points -> organ meshes (Figures 4b, 6, 9, with anchor rings) ->
displacements (an expression of Tables 2-5 times ``intensity``, plus per-point moves) ->
safety (MeshError, or clamp) -> the backward (t, s) warp with Eq. 12-13.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from facegen.deformation.expressions import (
    Expression,
    get_expression,
    on_stand_ins,
    skin_points,
)
from facegen.deformation.landmarks import moved_points
from facegen.deformation.mesh.build import face_meshes
from facegen.deformation.mesh.field import (
    FadedField,
    OutlineWindow,
    achieved,
    point_arrays,
    safe_field,
)
from facegen.deformation.mesh.frame import (
    CONTOUR_EXPONENT,
    face_contour,
    face_frame,
    jaw_contour,
)
from facegen.deformation.mesh.grid import FieldGrid, field_grid
from facegen.deformation.mesh.smooth import SmoothTransform
from facegen.deformation.mesh.transform import MeshTransform, OrganMesh, signed_areas
from facegen.deformation.warp import warp_field, warp_grid, warp_mesh, warp_smooth
from facegen.errors import InvalidParamsError, MeshError
from facegen.io import load_image
from facegen.params import Params, WarpParams
from facegen.points import CORRECTION_POINTS, FeaturePoints, read_points

__all__ = ["GenerateResult", "applied_share", "generate", "resolve_points", "safe_targets"]


@dataclass
class GenerateResult:
    """What :func:`generate` made.

    Attributes
    ----------
    image : uint8 ndarray (H, W, 3)
        The new expression; same size as the input.
    source_mesh, target_mesh : float ndarray (T, 3, 2)
        Every triangle of every organ mesh as its three (x, y) points, before and after the
        displacement (for drawing).
    meshes : dict organ -> OrganMesh
        The named meshes (points, names, triangles).
    transforms : dict organ -> MeshTransform
    points : FeaturePoints
        The input points with the correction points.
    displacements : dict name -> (dx, dy)
        What was applied, in pixels (after clamping): feature points, and the skin points
        our action units move (``cheek_{s}_center``, ``chin_center``), which lie where
        ``skin_points`` says.
    clamped : dict name -> float
        Points whose displacement ``clamp=True`` shortened, with the factor kept.
    timings : dict name -> seconds
    table : dict name -> (dx, dy)
        The displacement the expression's tables ask for (times ``intensity``, without the
        safety limits of :mod:`facegen.deformation.expressions`), plus the per-point
        ``displacements``.
    applied : dict name -> float
        Per point of ``table``: the share of its table displacement actually applied (the
        applied vector projected on the table's, over the table's length) after the safety
        limits and ``clamp``; 1 where nothing was shortened.
    smooth : dict organ -> SmoothTransform
        With ``WarpParams.mode = "smooth"`` and ``fade = 0``: the C1 deformation each organ
        was warped by (its ``support`` are the triangles whose pixels can change); empty
        otherwise.
    faded : FadedField or None
        With ``WarpParams.fade > 0``: the faded backward displacement field
        (:mod:`facegen.deformation.mesh.field`) the image was warped by; ``meshes["face"]``
        and ``transforms["face"]`` are then the field sampled on a mesh (what the
        "triangles" mode warps by).
    target_points68 : ndarray (68, 2) or None
        When a 68-point set came in: where the deformation carried each of its points (the
        ``q`` the backward warp maps exactly onto the input point,
        :func:`facegen.deformation.landmarks.moved_points`); None otherwise.
    source : uint8 ndarray (H, W, 3) or None
        The input image (the "before" of the rich display; not a copy).
    skin_points : dict name -> (x, y)
        Where the moved skin points of :data:`facegen.deformation.expressions.SKIN_POINTS`
        were (the faded field moves them as points of its own; empty with ``fade = 0``, whose
        triangles move their Table 1 stand-ins): with ``points`` it places every key of
        ``displacements``.
    """

    image: np.ndarray
    source_mesh: np.ndarray
    target_mesh: np.ndarray
    meshes: dict[str, OrganMesh]
    transforms: dict[str, MeshTransform]
    points: FeaturePoints
    displacements: dict[str, tuple[float, float]]
    clamped: dict[str, float] = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict)
    table: dict[str, tuple[float, float]] = field(default_factory=dict)
    applied: dict[str, float] = field(default_factory=dict)
    smooth: dict[str, SmoothTransform] = field(default_factory=dict)
    faded: FadedField | None = None
    target_points68: np.ndarray | None = None
    source: np.ndarray | None = field(default=None, repr=False)
    skin_points: dict[str, tuple[float, float]] = field(default_factory=dict)

    def picture(self) -> np.ndarray:
        """Before (``source``) and after side by side, cropped to the face (the meshes'
        extent, with a margin) and shrunk for display (:mod:`facegen.display`): what
        Jupyter shows."""
        from facegen.display import shrink, side_by_side

        h, w = self.image.shape[:2]
        x0, y0, x1, y1 = 0, 0, w, h
        if self.source_mesh.size:
            lo, hi = self.source_mesh.reshape(-1, 2).min(0), self.source_mesh.reshape(-1, 2).max(0)
            pad = 0.25 * (hi - lo)
            x0, y0 = (max(0, int(v)) for v in lo - pad)
            x1, y1 = min(w, int(hi[0] + pad[0]) + 1), min(h, int(hi[1] + pad[1]) + 1)
        after = shrink(self.image[y0:y1, x0:x1], 480)[0]
        if self.source is None:
            return after
        return side_by_side(shrink(self.source[y0:y1, x0:x1], 480)[0], after)

    def _repr_png_(self) -> bytes:
        from facegen.display import png_bytes

        return png_bytes(self.picture())

    def _repr_html_(self) -> str:
        from facegen.display import html_figure

        return html_figure(self.picture(), ("before | after: " if self.source is not None
                                             else "") + self.summary())

    @property
    def target_points(self) -> FeaturePoints:
        """Where every feature point went: each of :attr:`points` plus the displacement
        actually applied (the backward warp maps each target exactly onto its source), with
        :attr:`target_points68` as its 68-point set when 68 came in."""
        return self.points.translated(self.displacements).with_points68(self.target_points68)

    @property
    def share(self) -> float:
        """The share of the table's displacement applied, over all points: the sum over
        points of the applied vector projected on the table's, over the sum of the table's
        lengths (1: the whole table; 1 when nothing moves)."""
        return applied_share(self.table, self.displacements)[1]

    def summary(self) -> str:
        """One line: the applied share and the points that were shortened most."""
        share = self.share
        if share >= 0.9995:
            return "applied 100% of the table's displacement"
        worst = sorted(self.applied.items(), key=lambda kv: kv[1])[:3]
        pts = ", ".join(f"{n} {f:.0%}" for n, f in worst if f < 0.9995)
        why = " (clamped to avoid a fold)" if self.clamped else " (safety limits)"
        return f"applied {share:.0%} of the table's displacement{why}: {pts}"



def _lazy_mesh(name: str) -> property:
    def get(self):
        if self._mesh_parts.get(name) is None and self._mesh_args is not None:
            if isinstance(self._mesh_args, FieldGrid):
                mesh, tr = self._mesh_args.mesh()
            else:
                mesh, tr = field_mesh(*self._mesh_args[:4], step=self._mesh_args[4],
                                      min_area_fraction=self._mesh_args[5])
            self._mesh_parts.update(source_mesh=mesh.xy[mesh.triangles],
                                    target_mesh=tr.dst[tr.triangles], meshes={"face": mesh},
                                    transforms={"face": tr})
        return self._mesh_parts.get(name)

    def put(self, value):
        self.__dict__.setdefault("_mesh_parts", {})[name] = value

    return property(get, put, doc=f"GenerateResult.{name}, made when first read.")


class _FieldResult(GenerateResult):
    """A :class:`GenerateResult` of the faded field: the field's mesh as triangles
    (:func:`field_mesh`; in the smooth mode only drawn, in the triangles mode the
    :class:`~facegen.deformation.mesh.grid.FieldGrid` the warp used, its regular cells
    listed) is made when one of ``source_mesh``, ``target_mesh``, ``meshes`` or
    ``transforms`` is first read, not by generate (the warp does not need it)."""

    def __init__(self, *args: Any, mesh_args: tuple | None = None, **kwargs: Any) -> None:
        self._mesh_args = mesh_args
        super().__init__(*args, **kwargs)

    source_mesh = _lazy_mesh("source_mesh")
    target_mesh = _lazy_mesh("target_mesh")
    meshes = _lazy_mesh("meshes")
    transforms = _lazy_mesh("transforms")


def applied_share(table: Mapping[str, Sequence[float]],
                  applied: Mapping[str, Sequence[float]]) -> tuple[dict[str, float], float]:
    """How much of a table displacement was applied, per point and overall.

    Parameters
    ----------
    table : mapping name -> (dx, dy)
        What the tables ask for.
    applied : mapping name -> (dx, dy)
        What was applied (missing: nothing).

    Returns
    -------
    per_point : dict name -> float
        ``applied . table / |table|^2`` clipped to [0, 1] for every point of ``table``
        that moves: a point the field carries past its target (by a fraction of a pixel,
        where its neighbours' moves add to its own) has applied all of its table, not more;
        one carried against it (where every move near it was shortened to nothing), none.
    overall : float
        ``sum(|table| per_point) / sum(|table|)``; 1 when the table moves nothing.
    """
    per, num, den = {}, 0.0, 0.0
    for n, t in table.items():
        t = np.asarray(t, dtype=np.float64)
        length = float(np.hypot(*t))
        if length <= 1e-12:
            continue
        a = np.asarray(applied.get(n, (0.0, 0.0)), dtype=np.float64)
        along = min(max(float(a @ t) / length, 0.0), length)
        per[n] = along / length
        num += along
        den += length
    return per, (num / den if den > 0 else 1.0)


def resolve_points(points: Any) -> FeaturePoints:
    """FeaturePoints from ``analyze``'s points, a mapping, a file path or a 68-point set,
    with the Table 1 correction points added where missing."""
    if isinstance(points, FeaturePoints):
        fp = points
    elif isinstance(points, (str, Path)):
        fp = read_points(points)
    elif isinstance(points, Mapping):
        fp = FeaturePoints.from_dict(points) if ("points" in points or "points68" in points) \
            else FeaturePoints(points, default_source="manual")
    else:
        arr = np.asarray(points, dtype=np.float64) if points is not None else np.zeros(0)
        if arr.shape != (68, 2):
            raise InvalidParamsError("points must be FeaturePoints, a {name: [x, y]} mapping, "
                                     "a points file, or 68 [x, y] pairs")
        fp = FeaturePoints.from_ibug68(arr)
    if any(n not in fp for n in CORRECTION_POINTS):
        fp = fp.with_corrections(overwrite=False)
    return fp


def safe_targets(mesh: OrganMesh, disp: np.ndarray, shape: Sequence[int], *,
                 clamp: bool, min_area_fraction: float = WarpParams.min_area_fraction
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Target points of a mesh, checked (or clamped) for folds and points off the image.

    Parameters
    ----------
    mesh : OrganMesh
    disp : ndarray (N, 2)
        Displacement of each mesh point, pixels.
    shape : (H, W, ...)
    clamp : bool
        False: raise MeshError naming the point. True: shorten the displacement of the
        offending points to the largest safe fraction (bisection), repeatedly, until no
        triangle folds and every point is on the image.
    min_area_fraction : float
        A target triangle below this fraction of its source area counts as folded.

    Returns
    -------
    dst : ndarray (N, 2)
    keep : ndarray (N,)
        The fraction of each point's displacement applied (1 where nothing was clamped).

    Raises
    ------
    MeshError
    """
    h, w = int(shape[0]), int(shape[1])
    src, tri = mesh.xy, mesh.triangles
    a0 = signed_areas(src, tri)

    moves = np.hypot(*np.asarray(disp, dtype=np.float64).T) > 0

    def problems(k):
        dst = src + k[:, None] * disp
        off = np.flatnonzero(moves & ((dst[:, 0] < 0) | (dst[:, 0] > w - 1) | (dst[:, 1] < 0)
                                      | (dst[:, 1] > h - 1)))
        fold = np.flatnonzero(signed_areas(dst, tri) < min_area_fraction * a0)
        return dst, off, fold

    k = np.ones(len(src))
    for _ in range(4 * len(src) + 1):
        dst, off, fold = problems(k)
        if off.size == 0 and fold.size == 0:
            return dst, k
        moved = np.hypot(*disp.T) * k > 0
        if not clamp:
            if off.size:
                n = mesh.names[off[0]]
                raise MeshError(f"moving {n!r} to ({dst[off[0], 0]:.1f}, {dst[off[0], 1]:.1f}) "
                                f"puts it off the {w}x{h} image; use a smaller displacement "
                                "or clamp=True", point=n)
            t = tri[fold[0]]
            culprit = int(t[np.argmax(np.hypot(*disp[t].T) * k[t])])
            tname = tuple(mesh.names[i] for i in t)
            raise MeshError(f"moving {mesh.names[culprit]!r} folds triangle {tname}; use a "
                            "smaller displacement or intensity, or clamp=True",
                            point=mesh.names[culprit], triangle=tname)
        blame = set(off.tolist())
        for t in tri[fold]:
            blame.update(int(i) for i in t if moved[i])
        blame_idx = np.array(sorted(blame), dtype=np.int64)
        lo, hi = 0.0, 1.0
        for _ in range(30):
            mid = 0.5 * (lo + hi)
            kk = k.copy()
            kk[blame_idx] *= mid
            _, o2, f2 = problems(kk)
            bad = set(o2.tolist()) | {int(i) for t in tri[f2] for i in t}
            if bad & blame:
                hi = mid
            else:
                lo = mid
        k[blame_idx] *= lo
    dst, off, fold = problems(k)
    if off.size or fold.size:
        raise MeshError("could not find a safe displacement; move the points less",
                        point=mesh.names[int(off[0] if off.size else tri[fold[0]][0])])
    return dst, k


def _smooth_safe(mesh: OrganMesh, dst: np.ndarray, min_area_fraction: float, clamp: bool
                 ) -> tuple[MeshTransform, SmoothTransform, np.ndarray]:
    """The smooth deformation to ``dst``, or (``clamp``) with the displacements of the points
    of the triangles where its C1 map folds (Jacobian determinant at or below
    ``min_area_fraction`` where sampled, :meth:`SmoothTransform.jacobian_dets`) shortened to
    the largest safe fraction, as :func:`safe_targets` does for the triangles; MeshError
    without ``clamp``. Returns the transforms and each point's kept fraction."""
    disp = dst - mesh.xy
    moved = np.hypot(*disp.T) > 0

    def build(k):
        tr = MeshTransform.from_mesh(mesh, mesh.xy + k[:, None] * disp,
                                     min_area_fraction=min_area_fraction)
        st = SmoothTransform(tr)
        return tr, st, np.flatnonzero(st.jacobian_dets() <= min_area_fraction)

    k = np.ones(len(disp))
    tr, st, bad = build(k)
    if not bad.size:
        return tr, st, k
    if not clamp:
        t = mesh.triangles[bad[0]]
        n = mesh.names[int(t[np.argmax(np.hypot(*disp[t].T))])]
        raise MeshError(f"the smooth deformation folds in triangle "
                        f"{tuple(mesh.names[i] for i in t)} (moving {n!r}); use a smaller "
                        "intensity, clamp=True, or mode='triangles'", point=n)
    every = [int(i) for i in np.flatnonzero(moved)]
    for _ in range(len(disp)):
        blame = sorted({int(i) for t in mesh.triangles[bad] for i in t if moved[i]})
        # the blamed points first; when shortening only them folds a triangle they share
        # with a point that keeps its move, every moved point of the mesh together
        for who in (blame, every):
            lo, hi = 0.0, 1.0
            for _ in range(14):
                mid = 0.5 * (lo + hi)
                kk = k.copy()
                kk[who] *= mid
                try:
                    b2 = build(kk)[2]
                    fails = bool({int(i) for t in mesh.triangles[b2] for i in t} & set(who))
                except MeshError:
                    fails = True
                if fails:
                    hi = mid
                else:
                    lo = mid
            kk = k.copy()
            kk[who] *= lo
            try:
                tr, st, bad = build(kk)
            except MeshError:
                continue
            k = kk
            break
        if not bad.size:
            break
    return tr, st, k


def _add_moves(disp: dict, table: dict, displacements: Mapping | None, movable: set) -> None:
    """Add the per-point ``displacements`` to the expression's (checked)."""
    for n, d in (displacements or {}).items():
        if n not in movable:
            raise InvalidParamsError(f"point {n!r} is in no organ mesh and cannot be moved; "
                                     f"movable points: {', '.join(sorted(movable))}")
        try:
            dx, dy = (float(v) for v in d)
        except (TypeError, ValueError):
            raise InvalidParamsError(f"displacement of {n!r} must be (dx, dy), got {d!r}") \
                from None
        if not (np.isfinite(dx) and np.isfinite(dy)):
            raise InvalidParamsError(f"displacement of {n!r} is not finite: {d!r}")
        old = disp.get(n, (0.0, 0.0))
        disp[n] = (old[0] + dx, old[1] + dy)
        old = table.get(n, (0.0, 0.0))
        table[n] = (old[0] + dx, old[1] + dy)


def field_mesh(field: FadedField, names: Sequence[str], targets: np.ndarray,
               shape: Sequence[int], *, step: int | None = None,
               min_area_fraction: float = WarpParams.min_area_fraction
               ) -> tuple[OrganMesh, MeshTransform]:
    """The faded field sampled on a mesh (:func:`facegen.deformation.mesh.grid.field_grid`,
    every triangle listed: :meth:`~facegen.deformation.mesh.grid.FieldGrid.mesh`): the
    points' targets and a grid ``step`` pixels apart over the field's support (a sixth of
    the smallest radius by default; generate uses a tenth in the triangles mode); each
    vertex's source is its target plus the field there. What ``WarpParams.mode =
    "triangles"`` warps by (one affine map per triangle; :func:`warp_grid` does it without
    listing the regular cells), and what is drawn in the other mode.

    Returns
    -------
    mesh : OrganMesh
        ``"face"``: source positions; grid vertices are named ``field_NNNN``.
    transform : MeshTransform
    """
    return field_grid(field, names, targets, shape, step=step,
                      min_area_fraction=min_area_fraction).mesh()


def outline_window(points: Mapping[str, Sequence[float]],
                   scale: float = WarpParams.contour_scale,
                   band: float = WarpParams.contour_fade, *,
                   jaw: np.ndarray | None = None) -> OutlineWindow | None:
    """The window that keeps the faded field inside the face (generate passes
    ``contour_scale - contour_band`` as ``scale`` and ``contour_fade`` as ``band``): 1
    within ``scale - band`` times the face contour, 0 beyond ``scale`` (the jaw line, the
    silhouette and the background stay). The contour is fitted to ``jaw`` (the 17 jaw
    points of a 68-point set, :func:`facegen.deformation.mesh.jaw_contour`) when it is
    given and usable, else estimated from the feature points
    (:func:`facegen.deformation.mesh.face_contour`). None when ``scale`` is infinite or
    the contour's points are missing."""
    if not np.isfinite(scale):
        return None
    try:
        c, half_width, b = face_contour(points)
        u, v = face_frame(points)
    except MeshError:
        return None
    if jaw is not None:
        try:
            c, half_width, b = jaw_contour(points, jaw, centre=c, frame=(u, v))
        except MeshError:
            pass                    # the estimate stands
    return OutlineWindow(c, (float(half_width[0]), float(half_width[1])), float(b), u, v,
                         CONTOUR_EXPONENT, float(scale - band), float(scale))


def corner_holds(points: Mapping[str, Sequence[float]], hold: float = WarpParams.corner_hold
                 ) -> dict[str, np.ndarray]:
    """The skin beside each mouth corner that the faded field holds still (ours,
    ``WarpParams.corner_hold``): ``cheek_{s}_hold``, ``hold`` lip lengths from the corner
    straight out across the face (:func:`facegen.deformation.mesh.face_frame`). A corner
    pulled up and back (AU12) or down (AU15) then bunches the cheek between itself and that
    point, where the face's own folds are, instead of carrying the whole lower face and the
    jaw line with it over the field's radius (the face looked wider, not happier: an
    independent classifier's P(happy) rose +0.15 on the dev faces without the holds, +0.40
    at 0.5 lip lengths, +0.21 at 0.7). Empty when ``hold`` is 0 or a corner or an eye
    corner is missing."""
    if not hold > 0:
        return {}
    try:
        r, left = (np.asarray(points[f"mouth_{s}_corner"], float) for s in ("r", "l"))
        u, _ = face_frame(points)
    except (KeyError, MeshError):
        return {}
    lip = float(np.hypot(*(left - r)))
    if lip <= 0:
        return {}
    return {"cheek_r_hold": r - hold * lip * u, "cheek_l_hold": left + hold * lip * u}


def _achieved_targets(faded: FadedField, xy: np.ndarray, asked: np.ndarray) -> np.ndarray:
    """Where the faded field really takes each point (:func:`achieved`), with Newton's
    method checked: a point whose solve did not converge (a tiny face whose points nearly
    coincide) is solved again from the first-order guess ``xy - B(xy)`` with more steps, and
    keeps the target it was asked for when that does not converge either."""
    if faded.empty:
        return xy.copy()
    tol = 1e-3
    t = achieved(faded, xy, asked)

    def bad(t):
        r = np.hypot(*(t + faded(t) - xy).T)
        return ~np.isfinite(r) | (r > tol)

    miss = bad(t)
    if miss.any():
        again = achieved(faded, xy[miss], xy[miss] - faded(xy[miss]), steps=30)
        t[miss] = again
        miss = bad(t)
        t[miss] = asked[miss]
    return t


def _generate_faded(img, fp, disp, table, wp, mode, clamp, timings, t_start, t0,
                    skin: Mapping[str, np.ndarray] | None = None) -> GenerateResult:
    """generate() with ``WarpParams.fade > 0``: the faded field of
    :mod:`facegen.deformation.mesh.field`; ``skin``: the moved skin points
    (:data:`facegen.deformation.expressions.SKIN_POINTS`), centres of the field beside the
    feature points."""
    pts = {n: np.asarray(p, dtype=np.float64) for n, p in fp.items()}
    located = [n for n in pts if not (n in CORRECTION_POINTS
                                      and fp.meta[n].source == "correction")]
    pts.update(skin or {})
    for n, p in corner_holds(pts, wp.corner_hold).items():
        pts[n] = p
        located.append(n)
    names, xy, d, pinned = point_arrays(pts, disp, located)
    window = outline_window(pts, wp.contour_scale - wp.contour_band, wp.contour_fade,
                            jaw=None if fp.points68 is None else fp.points68[:17])
    eye_dist = float(np.hypot(*(0.5 * (pts["eye_l_inner"] + pts["eye_l_outer"])
                                - 0.5 * (pts["eye_r_inner"] + pts["eye_r_outer"]))))
    if eye_dist < 1:
        raise MeshError("the two eyes are at the same place; check the eye points",
                        point="eye_l_inner")
    faded, keep = safe_field(xy, d, names, pinned, img.shape[:2], eye_dist, strict=not clamp,
                             fade=wp.fade, fade_min=wp.fade_min,
                             min_area_fraction=wp.min_area_fraction, window=window)
    t_field = time.perf_counter()
    applied: dict[str, tuple[float, float]] = {}
    clamped: dict[str, float] = {}
    # the named points and the 68 (when 68 came in) in one solve: where the backward field
    # takes each (Newton's method; a 68-point one from the first-order guess)
    p68 = None if fp.points68 is None else np.asarray(fp.points68, dtype=np.float64)
    if p68 is None or faded.empty:
        targets = _achieved_targets(faded, xy, xy + d * keep[:, None])
    else:
        both = _achieved_targets(faded, np.vstack([xy, p68]),
                                 np.vstack([xy + d * keep[:, None], p68 - faded(p68)]))
        targets, target68 = both[:len(xy)], both[len(xy):]
    t_targets = time.perf_counter()
    for i, n in enumerate(names):
        if d[i].any():
            move = targets[i] - xy[i]
            applied[n] = (float(move[0]), float(move[1]))
            if keep[i] < 1:
                clamped[n] = float(keep[i])
    # the triangles mode warps by this mesh: a tenth of the smallest radius apart; the smooth
    # mode only draws it: half, made when first asked for (the warp does not need it)
    grid = None if faded.empty else max(2, int(float(faded.radii.min())
                                               / (10 if mode == "triangles" else 2)))
    mesh_args: tuple | FieldGrid = (faded, names, targets, img.shape[:2], grid,
                                    wp.min_area_fraction)
    if faded.empty:
        mesh, tr = field_mesh(faded, names, targets, img.shape[:2], step=grid,
                              min_area_fraction=wp.min_area_fraction)
    elif mode == "triangles":
        mesh_args = field_grid(faded, names, targets, img.shape[:2], step=grid,
                               min_area_fraction=wp.min_area_fraction)
    t1 = time.perf_counter()
    # mesh: everything from the points to the warp; of it, the fold-checked field, the
    # points' targets and the field's mesh
    timings["mesh"] = t1 - t0
    timings["field"] = t_field - t0
    timings["targets"] = t_targets - t_field
    timings["field_mesh"] = t1 - t_targets
    out = img.copy()
    if not faded.empty:
        if mode == "smooth":
            warp_field(img, faded, kernel=wp.kernel, a=wp.cubic_a, out=out, timings=timings)
        else:
            warp_grid(img, mesh_args, kernel=wp.kernel, a=wp.cubic_a, out=out,
                      timings=timings)
    timings["total"] = time.perf_counter() - t_start
    per_point, _ = applied_share(table, applied)
    if faded.empty:
        result = GenerateResult(out, mesh.xy[mesh.triangles], tr.dst[tr.triangles],
                                {"face": mesh}, {"face": tr}, fp, applied, clamped, timings,
                                table, per_point, {}, faded)
    else:
        result = _FieldResult(out, None, None, None, None, fp, applied, clamped, timings,
                              table, per_point, {}, faded, mesh_args=mesh_args)
    result.source = img
    result.skin_points = {n: (float(q[0]), float(q[1])) for n, q in (skin or {}).items()}
    if p68 is not None:
        # a point beyond every support stays where it is
        result.target_points68 = p68.copy() if faded.empty else target68
    return result


def generate(image: Any, points: Any, expression: str | Expression | Mapping | None = None,
             intensity: float = 1.0, displacements: Mapping[str, Sequence[float]] | None = None,
             params: Params | None = None, clamp: bool | None = None, *,
             strict: bool | None = None) -> GenerateResult:
    """A new facial expression by triangular deformation (section 2.4).

    Parameters
    ----------
    image : array, path or bytes
        The neutral face (anything :func:`facegen.load_image` takes); RGB uint8 (H, W, 3).
    points : FeaturePoints, mapping, path or (68, 2) array
        Feature points from ``analyze``, a points file (``.json``, ``.pts``, ``.csv``), a
        ``{name: (x, y)}`` mapping, or a 68-point set (iBUG order). Missing Table 1
        correction points are added.
    expression : str, Expression, dict or None
        A name of :data:`facegen.EXPRESSIONS` (``"happy"``, ``"frown"``...), an Expression
        (``EXPRESSIONS["happy"] + EXPRESSIONS["frown"]``), its JSON dict, or a ``.json`` path.
        None: only ``displacements``.
    intensity : float
        Scales the expression continuously: 0 is the identity, 1 the paper's amounts, up to
        1.5.
    displacements : mapping name -> (dx, dy), optional
        Per-point moves in pixels, added on top of the expression.
    params : Params, optional
        ``params.warp`` chooses the kernel (Eq. 13, ``cubic_a=-1``), the anchor ring and the
        fold threshold.
    clamp : bool, optional
        Shorten unsafe displacements instead of raising (default ``params.warp.clamp``,
        on); ``clamp=False`` is ``strict=True``.
    strict : bool, optional
        Raise MeshError where a displacement would fold or leave the image, instead of
        shortening it (:attr:`GenerateResult.share` and :meth:`GenerateResult.summary` say
        by how much it was shortened). Default: ``not clamp``.

    Returns
    -------
    GenerateResult

    Raises
    ------
    InvalidImageError, InvalidParamsError
        Bad image, points or expression.
    MeshError
        ``strict`` and a displacement would fold a triangle or push a point off the image
        (names the point); a point outside the image; a point set the paper's triangles
        cannot mesh (``WarpParams.fade = 0``).

    Notes
    -----
    Section 2.4 and Tables 1-5 of [1]_; the additions (anchor rings, brow headroom, the
    numbers for "slightly"/"lightly") are described in :mod:`facegen.deformation.mesh` and
    :mod:`facegen.deformation.expressions`.

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    """
    t_start = time.perf_counter()
    timings: dict[str, float] = {}
    params = params or Params()
    wp = params.warp
    clamp = wp.clamp if clamp is None else bool(clamp)
    if strict is not None:
        clamp = not strict
    if isinstance(image, np.ndarray) and image.dtype == np.uint8 and image.ndim == 3 \
            and image.shape[2] == 3:
        img = np.ascontiguousarray(image)      # already RGB uint8: skip load_image's checks
    else:
        img = load_image(image)
    fp = resolve_points(points)
    h, w = img.shape[:2]
    for n, (x, y) in fp.items():
        if n in CORRECTION_POINTS and fp.meta[n].source == "correction":
            continue            # derived by Table 1: the mesh takes them off the image too
        if not (0 <= x <= w - 1 and 0 <= y <= h - 1):
            raise MeshError(f"point {n!r} at ({x:.1f}, {y:.1f}) is outside the {w}x{h} image; "
                            "check that the points belong to this image", point=n)
    t0 = time.perf_counter()
    timings["points"] = t0 - t_start
    mode = getattr(wp, "mode", "triangles")
    if mode not in ("triangles", "smooth"):
        raise InvalidParamsError(f"unknown warp mode {mode!r}; choose triangles or smooth")
    expr = get_expression(expression)
    # the limits of the warp that will run: the faded field is as smooth as the C1 mode
    limits_mode = mode if wp.fade == 0 else "smooth"
    table = dict(expr.displacements(fp, intensity=intensity, limits=False, mode=limits_mode))
    if wp.fade > 0:
        # the limits of the smooth mode: the brow heads only stop short of crossing
        # (FROWN_KEEP_GAP_SMOOTH); without any gap kept they met, their targets merged and
        # the field could reach neither
        disp = dict(expr.displacements(fp, intensity=intensity, mode="smooth"))
        skin = skin_points(fp)
        _add_moves(disp, table, displacements, set(fp.keys()) | set(skin))
        return _generate_faded(img, fp, disp, table, wp, mode, clamp, timings, t_start, t0,
                               {n: p for n, p in skin.items() if n in disp})
    # the paper's triangles have no vertex at a skin point: its Table 1 stand-ins move
    table = on_stand_ins(table)
    disp = on_stand_ins(expr.displacements(fp, intensity=intensity, mode=limits_mode))
    meshes = face_meshes(tuple(fp.items()), img.shape[:2], wp)
    names_in_mesh = {n for m in meshes.values() for n in m.names}
    _add_moves(disp, table, displacements, names_in_mesh)
    transforms: dict[str, MeshTransform] = {}
    smooth_cache: dict[str, SmoothTransform] = {}
    applied: dict[str, tuple[float, float]] = {}
    clamped: dict[str, float] = {}
    for organ, mesh in meshes.items():
        d = np.zeros_like(mesh.xy)
        for i, n in enumerate(mesh.names):
            if n in disp:
                d[i] = disp[n]
        dst, keep = safe_targets(mesh, d, img.shape, clamp=clamp,
                                 min_area_fraction=wp.min_area_fraction)
        transforms[organ] = MeshTransform.from_mesh(mesh, dst,
                                                    min_area_fraction=wp.min_area_fraction)
        if getattr(wp, "mode", "triangles") == "smooth" and transforms[organ].moved.any():
            transforms[organ], smooth_tr, f = _smooth_safe(
                mesh, dst, wp.min_area_fraction, clamp)
            smooth_cache[organ] = smooth_tr
            keep = keep * f
        for i, n in enumerate(mesh.names):
            if d[i].any():
                applied[n] = (float(d[i, 0] * keep[i]), float(d[i, 1] * keep[i]))
                if keep[i] < 1:
                    clamped[n] = float(keep[i])
    t1 = time.perf_counter()
    timings["mesh"] = t1 - t0
    out = img.copy()
    smooth: dict[str, SmoothTransform] = {}
    for organ, tr in transforms.items():
        if not tr.moved.any():
            continue
        if mode == "smooth":
            smooth[organ] = smooth_cache.get(organ) or SmoothTransform(tr)
            warp_smooth(img, smooth[organ], kernel=wp.kernel, a=wp.cubic_a, out=out,
                        timings=timings)
        else:
            warp_mesh(img, tr, kernel=wp.kernel, a=wp.cubic_a, out=out, timings=timings)
    timings["total"] = time.perf_counter() - t_start
    src_tris = np.concatenate([m.xy[m.triangles] for m in meshes.values()])
    dst_tris = np.concatenate([tr.dst[tr.triangles] for tr in transforms.values()])
    per_point, _ = applied_share(table, applied)
    result = GenerateResult(out, src_tris, dst_tris, meshes, transforms, fp, applied, clamped,
                            timings, table, per_point, smooth)
    result.source = img
    if fp.points68 is not None:
        result.target_points68 = moved_points(fp.points68, transforms, smooth)[0]
    return result

