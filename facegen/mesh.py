"""Organ meshes (Figures 4b, 6, 9 of the paper) and the piecewise-affine mesh transform.

The organ triangulations are named triangles over named points: :data:`EYE_TRIANGLES` (both
brows and eyes with the Table 1 eye/brow correction points and the nose bridge points, the
eyelids as in Figure 9) and :data:`MOUTH_TRIANGLES` (Figure 4b: the lips as a fan from the
mouth centre, the nose centre and wings above, the two Table 1 mouth points below). By default
:func:`build_meshes` joins them with :data:`NOSE_TRIANGLES` (nose and cheeks) into one
``"face"`` mesh wrapped in one ring of fixed anchors; ``organs=("eyes", "mouth")`` builds the
two organ meshes alone. Every triangle is a triple of point *names*, so that a mesh can be
drawn, inspected and tested.

Coordinates are ``(x, y)`` floats (``points_xy``), x to the right, y down.

Additions to the paper, each a named parameter of :class:`facegen.params.WarpParams`:

``ring_scale``, ``ring_pad``, ``ring_points``
    A ring of fixed anchor points (an ellipse in the face frame, ``ring_scale`` times the
    organ's extent plus ``ring_pad`` eye distances) is stitched to the outer boundary of each
    organ mesh. Without it the brow upper point and the mouth corners, which lie on the paper's
    outer boundary, could not move outwards without folding a triangle, and any boundary point
    that moves leaves a visible seam where the moved pixels meet the unmoved ones. With it the
    displacement falls linearly to zero at the ring, where the warp is the identity. With
    separate organ meshes, the eye ring stays above and the mouth ring below a line halfway
    between the nose bridge points and the nose wings, so that they never overlap; that line
    showed as a seam across the cheeks when the corners moved up, hence the joined face mesh
    (the nose and cheek triangles are ours too).
``cheek_reach``
    The paper's mouth mesh ends at the line from the nose wing to the point below the mouth
    (at the brow end's x), close beside the mouth corner; the corners moving out and down
    (Table 4) would fold it, or bend the cheek sharply along that line. A fixed point
    ``mouth_{r,l}_cheek`` beside each corner, ``cheek_reach`` times the corner's distance to
    the brow-end vertical beyond it, carries the cheek triangles further out.
``chin_headroom``
    Table 1 puts the points below the mouth 2/5 of the way from the lip lower point to the
    lower edge of the face, at the brow end's x: often hardly lower than the mouth corner.
    The corners moving down and out by 1/3 lip length (Table 4) then pass the line from
    those points to the lip lower points and fold the triangle between. They are placed at
    least ``chin_headroom`` lip lengths below the corner of their side.
``contour_scale``, ``contour_band``
    The face outline must not move. The ring, the cheek points (``cheek_reach``) and Table 1's
    points below the mouth (at the brow end's x, 2/5 of the way to the chin, then
    ``chin_headroom`` lower) all lay beyond the jaw on most faces, so the mouth's
    displacement spread over the jaw line and the background: the jaw bulged on both sides
    with a kink near the chin. :func:`face_contour` estimates the outline from the points
    (the 68-point jaw is not in our set): a super-ellipse through the brow ends and the chin
    (radius 1 on it, :func:`contour_radius`; the 68-point jaws of the dev faces lie at 0.97
    or beyond). The ring anchors are drawn in along their rays to ``contour_scale`` of it, the
    cheek points and the points below the mouth across the face to ``contour_scale -
    contour_band`` (a point below the mouth not in from under the corner, and at least half
    way from the lip lower point down to the contour's bottom). Where a boundary point of
    the paper's mesh (the brow ends, the points below the eyes) lies at the contour, the ring
    keeps clear of it and is made convex, so it may lie a little beyond there. The
    displacement then fades to zero inside the cheek; the mouth corners' Table 4 moves are
    limited to stay inside (:data:`facegen.expressions.CHEEK_KEEP`).
``brow_headroom``
    Table 1 puts the upper brow correction points at the height of the brow upper point, a few
    pixels above the brow start point. Brow raising (Table 3) lifts the brow start by 1/9 of
    the brow length, which can pass that height and fold the triangle above it. The upper
    correction points are therefore placed at least ``brow_headroom`` brow lengths above the
    brow start/end point under them (never lower than Table 1 puts them).
brow diagonals (no parameter)
    Frowning and brow raising (Tables 2, 3) move the brow centre by the upper point's vector,
    so the edge from the centre to the upper point shifts rigidly while the upper correction
    points stay. Where the Table 1 centre lies well out from under the upper point (the
    plain centre of most synthetic faces: 7 px across, 5 px down on a 46 px brow), that
    edge nearly points at the inner upper point, the triangle (upper point, inner upper
    point, centre) is a sliver (14 px^2 on synthetic easy_0001 with ``brow_headroom``; more
    headroom makes it thinner) and a 2 px shift folds it. Each of the two quads beside the
    centre, upper point - inner (outer) upper point - brow start (end) - centre, is therefore
    split along whichever diagonal gives the fatter triangles (larger smallest area over
    squared longest edge), when the quad is convex: on easy_0001 along upper point - brow
    start, whose triangles (111 and 63 px^2) grow under frown and keep 63 % and 50 % under
    brow raise.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from .errors import MeshError
from .params import WarpParams
from .points import CORRECTION_POINTS, correction_points

__all__ = [
    "EYE_TRIANGLES",
    "MOUTH_TRIANGLES",
    "NOSE_TRIANGLES",
    "MeshTransform",
    "OrganMesh",
    "SmoothTransform",
    "build_meshes",
    "clough_tocher_coefficients",
    "clough_tocher_eval",
    "contour_radius",
    "crease",
    "face_contour",
    "face_frame",
    "frame_corrections",
    "mouth_fixed_points",
    "signed_areas",
    "vertex_gradients",
]

# --------------------------------------------------------------------------------------------
# Named triangles


def _side(s: str) -> list[tuple[str, str, str]]:
    """The eye/brow triangles of one side (Figure 6 with the Figure 9 eyelid triangulation)."""
    b, e = f"brow_{s}_", f"eye_{s}_"
    return [
        # the brow, wrapped by its upper correction points and the brow centre (Table 1);
        # build_meshes may split the quads beside the centre the other way (_brow_diagonals)
        (b + "outer_upper", b + "top", b + "center"),
        (b + "top", b + "inner_upper", b + "center"),
        # above the brow upper point (our addition, see brow_headroom)
        (b + "outer_upper", b + "top_upper", b + "top"),
        (b + "top_upper", b + "inner_upper", b + "top"),
        (b + "outer_upper", b + "center", b + "outer"),
        (b + "inner_upper", b + "inner", b + "center"),
        # the eyelid (Figure 9): brow start/end, eye corner and eye upper point
        (b + "outer", b + "center", e + "top"),
        (b + "center", b + "inner", e + "top"),
        (b + "outer", e + "outer", e + "top"),
        (b + "inner", e + "top", e + "inner"),
        # the eye: split along the corner line, so the white shrinks when the lid closes
        (e + "outer", e + "top", e + "inner"),
        (e + "outer", e + "inner", e + "bottom"),
        # below the eye: nose bridge point and the point below outside the eye (Table 1)
        (e + "outer", e + "bottom", e + "below_outer"),
        (e + "bottom", f"nose_{s}_bridge", e + "below_outer"),
        (e + "bottom", e + "inner", f"nose_{s}_bridge"),
        (b + "outer", e + "outer", e + "below_outer"),
        (b + "inner", e + "inner", f"nose_{s}_bridge"),
    ]


#: The eye and brow mesh: both sides and the strip between the brows (so frowning can pull
#: the brow start points towards each other).
EYE_TRIANGLES: tuple[tuple[str, str, str], ...] = tuple(_side("r") + _side("l") + [
    ("brow_r_inner_upper", "brow_l_inner_upper", "brow_l_inner"),
    ("brow_r_inner_upper", "brow_l_inner", "brow_r_inner"),
    ("brow_r_inner", "brow_l_inner", "nose_l_bridge"),
    ("brow_r_inner", "nose_l_bridge", "nose_r_bridge"),
])

#: The outer boundary of the eye mesh, in order around it.
EYE_BOUNDARY: tuple[str, ...] = (
    "brow_r_outer_upper", "brow_r_top_upper", "brow_r_inner_upper", "brow_l_inner_upper",
    "brow_l_top_upper", "brow_l_outer_upper", "brow_l_outer", "eye_l_below_outer", "nose_l_bridge",
    "nose_r_bridge", "eye_r_below_outer", "brow_r_outer",
)

#: The mouth mesh (Figure 4b): a fan from the mouth centre splits upper and lower lip along
#: the lip line; nose centre and wings above, the Table 1 mouth points below.
MOUTH_TRIANGLES: tuple[tuple[str, str, str], ...] = (
    ("mouth_center", "mouth_r_corner", "mouth_r_upper"),
    ("mouth_center", "mouth_r_upper", "mouth_top"),
    ("mouth_center", "mouth_top", "mouth_l_upper"),
    ("mouth_center", "mouth_l_upper", "mouth_l_corner"),
    ("mouth_center", "mouth_l_corner", "mouth_l_lower"),
    ("mouth_center", "mouth_l_lower", "mouth_bottom"),
    ("mouth_center", "mouth_bottom", "mouth_r_lower"),
    ("mouth_center", "mouth_r_lower", "mouth_r_corner"),
    ("nose_r_wing", "mouth_r_corner", "mouth_r_upper"),
    ("nose_r_wing", "mouth_r_upper", "mouth_top"),
    ("nose_r_wing", "mouth_top", "nose_center"),
    ("nose_center", "mouth_top", "nose_l_wing"),
    ("nose_l_wing", "mouth_top", "mouth_l_upper"),
    ("nose_l_wing", "mouth_l_upper", "mouth_l_corner"),
    ("mouth_r_below", "mouth_r_corner", "mouth_r_lower"),
    ("mouth_r_below", "mouth_r_lower", "mouth_bottom"),
    ("mouth_r_below", "mouth_bottom", "mouth_l_below"),
    ("mouth_l_below", "mouth_bottom", "mouth_l_lower"),
    ("mouth_l_below", "mouth_l_lower", "mouth_l_corner"),
)

#: The outer boundary of the mouth mesh. The corners are on it (not inside the paper's
#: wing-to-lower-point triangles), so that they can move out towards the anchor ring.
MOUTH_BOUNDARY: tuple[str, ...] = (
    "nose_r_wing", "nose_center", "nose_l_wing", "mouth_l_corner", "mouth_l_below",
    "mouth_r_below", "mouth_r_corner",
)

#: Between the eye and the mouth meshes (our addition): the nose, from the bridge points to
#: the wings and the nose centre, and the cheeks from the points below outside the eyes to
#: the mouth corners. It joins the organ meshes into one, so that one anchor ring wraps the
#: whole face and no seam runs between the eyes' and the mouth's surroundings.
NOSE_TRIANGLES: tuple[tuple[str, str, str], ...] = (
    ("eye_r_below_outer", "nose_r_bridge", "nose_r_wing"),
    ("nose_r_bridge", "nose_center", "nose_r_wing"),
    ("nose_r_bridge", "nose_l_bridge", "nose_center"),
    ("nose_l_bridge", "nose_l_wing", "nose_center"),
    ("eye_l_below_outer", "nose_l_wing", "nose_l_bridge"),
    ("eye_r_below_outer", "nose_r_wing", "mouth_r_corner"),
    ("eye_l_below_outer", "mouth_l_corner", "nose_l_wing"),
    # the cheeks, out to a fixed point beside each mouth corner (see cheek_reach)
    ("eye_r_below_outer", "mouth_r_corner", "mouth_r_cheek"),
    ("mouth_r_cheek", "mouth_r_corner", "mouth_r_below"),
    ("eye_l_below_outer", "mouth_l_cheek", "mouth_l_corner"),
    ("mouth_l_cheek", "mouth_l_below", "mouth_l_corner"),
)

#: The outer boundary of the joined face mesh.
FACE_BOUNDARY: tuple[str, ...] = EYE_BOUNDARY[:7] + (
    "eye_l_below_outer", "mouth_l_cheek", "mouth_l_below", "mouth_r_below", "mouth_r_cheek",
    "eye_r_below_outer", "brow_r_outer")

_ORGANS = {"face": (EYE_TRIANGLES + NOSE_TRIANGLES + MOUTH_TRIANGLES, FACE_BOUNDARY),
           "eyes": (EYE_TRIANGLES, EYE_BOUNDARY), "mouth": (MOUTH_TRIANGLES, MOUTH_BOUNDARY)}


# --------------------------------------------------------------------------------------------
# Geometry helpers


def signed_areas(xy: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Signed areas of triangles ``(T, 3)`` over points ``xy`` ``(N, 2)``.

    Positive for counter-clockwise in (x, y) with y up, i.e. clockwise on the screen; only
    the sign's consistency matters here.

    Parameters
    ----------
    xy : ndarray (N, 2)
        Points (x, y).
    triangles : int ndarray (T, 3)
        Vertex indices.

    Returns
    -------
    ndarray (T,)
        Half the cross product ``AB x AC``.

    Notes
    -----
    The area of Eq. 11 in [1]_ is the absolute value of this.

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    """
    p = np.asarray(xy, dtype=np.float64)[np.asarray(triangles)]
    # points so far away (1e154 px and more) that the product overflows give an infinite or
    # NaN area, without a warning: the callers find such points off the image first
    with np.errstate(over="ignore", invalid="ignore"):
        ab = p[:, 1] - p[:, 0]
        ac = p[:, 2] - p[:, 0]
        return 0.5 * (ab[:, 0] * ac[:, 1] - ab[:, 1] * ac[:, 0])


def face_frame(points: Mapping[str, Sequence[float]]) -> tuple[np.ndarray, np.ndarray]:
    """The face's horizontal and vertical unit vectors ``(u, v)`` in image (x, y).

    ``u`` points from the subject's right eye to the left eye (to the right in the image),
    ``v`` is ``u`` turned by +90 degrees in image coordinates (downwards). Expressions move
    points "out", "in", "up" and "down" in this frame, so a tilted head moves correctly.
    """
    try:
        r = 0.5 * (np.asarray(points["eye_r_inner"], float)
                   + np.asarray(points["eye_r_outer"], float))
        left = 0.5 * (np.asarray(points["eye_l_inner"], float)
                      + np.asarray(points["eye_l_outer"], float))
    except KeyError as exc:
        raise MeshError(f"point {exc.args[0]!r} is missing; the face frame needs the four eye "
                        "corners", point=exc.args[0]) from None
    u = left - r
    n = float(np.hypot(*u))
    if n < 1e-9:
        raise MeshError("the two eyes are at the same place; check the eye points",
                        point="eye_l_inner")
    u = u / n
    return u, np.array([-u[1], u[0]])


#: The face contour of :func:`face_contour`: a super-ellipse ``|x|^p + |y|^p = 1`` with this
#: exponent (2 is an ellipse; the jaw is squarer), its centre this many eye-line-to-chin
#: heights above the eye line. Fitted to the 68-point jaws of the dev faces and the
#: astronaut: the jaw points lie at radius 0.97 or beyond (the chin at 1).
CONTOUR_EXPONENT = 2.5
CONTOUR_RAISE = 0.2


def face_contour(points: Mapping[str, Sequence[float]]
                 ) -> tuple[np.ndarray, tuple[float, float], float]:
    """An estimate of the face outline from the feature points (the jaw is not among them).

    Parameters
    ----------
    points : mapping name -> (x, y)
        Needs the four eye corners, ``brow_{r,l}_outer`` and ``face_bottom``.

    Returns
    -------
    centre : ndarray (2,)
        (x, y) of the contour's centre: across, under the chin (``face_bottom``);
        :data:`CONTOUR_RAISE` eye-to-chin heights above the eye line.
    half_width : (float, float)
        The distances across (along ``u`` of :func:`face_frame`) from the centre to the
        brow end of the subject's right side (image left) and left side: equal on a frontal
        face, unequal on a turned one, where the chin and nose lie nearer one side (a
        symmetric outline put the near mouth corner and the chin outside it).
    half_height : float
        The centre's distance to ``face_bottom``, in pixels (along ``v``).

    Raises
    ------
    MeshError
        A needed point is missing, or the chin is not below the eyes.

    Notes
    -----
    Not in [1]_: Table 1 bounds the mouth mesh with points at the brow end's x and the lower
    edge of the face, which this follows. See :func:`contour_radius`.

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    """
    u, v = face_frame(points)
    try:
        p = {n: np.asarray(points[n], dtype=np.float64) for n in (
            "brow_r_outer", "brow_l_outer", "face_bottom", "eye_r_inner", "eye_r_outer",
            "eye_l_inner", "eye_l_outer")}
    except KeyError as exc:
        raise MeshError(f"point {exc.args[0]!r} is missing; the face contour needs the brow "
                        "ends, the eye corners and face_bottom", point=exc.args[0]) from None
    eye = 0.25 * (p["eye_r_inner"] + p["eye_r_outer"] + p["eye_l_inner"] + p["eye_l_outer"])
    width = float(np.dot(p["brow_l_outer"] - p["brow_r_outer"], u))
    depth = float(np.dot(p["face_bottom"] - eye, v))
    if depth <= 0:
        raise MeshError("face_bottom is not below the eyes; check the face points",
                        point="face_bottom")
    if width <= 0:
        raise MeshError("the brow ends are in the wrong order across the face; check the "
                        "brow points", point="brow_l_outer")
    # the midline under the chin, kept at least a tenth of the width from either brow end
    ur, ul = float(p["brow_r_outer"] @ u), float(p["brow_l_outer"] @ u)
    cu = float(np.clip(p["face_bottom"] @ u, ur + 0.1 * width, ul - 0.1 * width))
    cv = float(eye @ v) - CONTOUR_RAISE * depth
    centre = cu * u + cv * v
    return centre, (cu - ur, ul - cu), (1 + CONTOUR_RAISE) * depth


def _half_width(a, du) -> np.ndarray:
    """The contour's half width on the side of signed distances ``du`` across (a float, or
    the (right, left) pair of :func:`face_contour`)."""
    a = np.asarray(a, dtype=np.float64)
    if a.ndim == 0:
        return np.broadcast_to(a, np.shape(du))
    return np.where(np.asarray(du) < 0, a[0], a[1])


def contour_radius(xy: np.ndarray, contour: tuple[np.ndarray, float, float], u: np.ndarray,
                   v: np.ndarray) -> np.ndarray:
    """Radius of points ``(N, 2)`` in the face contour: 1 on it, below 1 inside.

    The lower half of the super-ellipse of :func:`face_contour`; above its centre only the
    distance across counts.
    """
    c, a, b = contour
    d = np.asarray(xy, dtype=np.float64).reshape(-1, 2) - c
    x = np.abs(d @ u) / _half_width(a, d @ u)
    y = np.maximum(d @ v, 0.0) / b
    return (x ** CONTOUR_EXPONENT + y ** CONTOUR_EXPONENT) ** (1 / CONTOUR_EXPONENT)


# --------------------------------------------------------------------------------------------
# The mesh transform


#: Largest |x| or |y| of a mesh point, px (a thousand times the side of load_image's
#: largest image): beyond it areas and affine maps lose all precision (and overflow).
MAX_COORDINATE = 1e8


class MeshTransform:
    """Piecewise-affine transform from a source to a target triangle mesh.

    Shaped like :class:`skimage.transform.PiecewiseAffineTransform`, with an explicit,
    named triangulation instead of a Delaunay one: built from source and target points and
    triangles, it exposes the triangles and the affine of each one, maps points forward
    (``__call__``) and backward (:meth:`inverse`), and refuses degenerate or folded triangles.

    Parameters
    ----------
    src_xy, dst_xy : ndarray (N, 2)
        Source (original) and target (deformed) points, (x, y).
    triangles : int ndarray (T, 3)
        Vertex indices into the points.
    names : sequence of str, optional
        Point names, used in error messages and by :attr:`triangle_names`.
    min_area_fraction : float
        A target triangle whose area (with the source's orientation) is below this fraction of
        its source area counts as folded.

    Attributes
    ----------
    triangles : int ndarray (T, 3)
        Oriented so every source triangle has a positive signed area.
    affines : ndarray (T, 2, 3)
        Target -> source affine of each triangle (the backward map of the warp).
    forward_affines : ndarray (T, 2, 3)
        Source -> target.
    moved : bool ndarray (T,)
        Triangles with at least one displaced vertex.

    Raises
    ------
    MeshError
        A source triangle is degenerate, or a target triangle folds; the message names the
        point whose displacement is to blame.

    Notes
    -----
    For P in a target triangle ABC the paper solves AP = t AB + s AC for (t, s) and takes
    the source A' + t A'B' + s A'C' (section 2.4 of [1]_); that is exactly the affine map
    taking ABC to A'B'C', which is what :attr:`affines` holds.

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    """

    def __init__(self, src_xy: np.ndarray, dst_xy: np.ndarray, triangles: np.ndarray, *,
                 names: Sequence[str] | None = None,
                 min_area_fraction: float = WarpParams.min_area_fraction):
        src = np.asarray(src_xy, dtype=np.float64).reshape(-1, 2)
        dst = np.asarray(dst_xy, dtype=np.float64).reshape(-1, 2)
        tri = np.asarray(triangles, dtype=np.int64).reshape(-1, 3).copy()
        if src.shape != dst.shape:
            raise MeshError(f"source and target need the same number of points, got "
                            f"{len(src)} and {len(dst)}")
        if not (np.isfinite(src).all() and np.isfinite(dst).all()):
            raise MeshError("mesh points must be finite numbers")
        if src.size and max(np.abs(src).max(), np.abs(dst).max()) > MAX_COORDINATE:
            raise MeshError(f"mesh points must lie within {MAX_COORDINATE:.0e} px of the "
                            "origin; use a smaller displacement")
        if tri.size and (tri.min() < 0 or tri.max() >= len(src)):
            raise MeshError("a triangle refers to a point that does not exist")
        self.names = list(names) if names is not None else [f"p{i}" for i in range(len(src))]
        area = signed_areas(src, tri)
        flip = area < 0
        tri[flip] = tri[flip][:, [0, 2, 1]]
        area = np.abs(area)
        scale = max(1.0, float(np.ptp(src, axis=0).max()) if len(src) else 1.0)
        bad = np.flatnonzero(area <= 1e-9 * scale * scale)
        if bad.size:
            t = tri[bad[0]]
            raise MeshError(f"source triangle {self._tname(t)} is degenerate (its points are "
                            "on one line); check those points", point=self.names[t[0]],
                            triangle=self._tname(t))
        self.src, self.dst, self.triangles = src, dst, tri
        self.source_areas = area
        self.target_areas = signed_areas(dst, tri)
        disp = np.hypot(*(dst - src).T)
        fold = np.flatnonzero(self.target_areas < min_area_fraction * area)
        if fold.size:
            t = tri[fold[0]]
            culprit = int(t[np.argmax(disp[t])])
            raise MeshError(
                f"moving {self.names[culprit]!r} by {disp[culprit]:.1f} px folds triangle "
                f"{self._tname(t)}; use a smaller displacement or intensity, or clamp=True",
                point=self.names[culprit], triangle=self._tname(t))
        self.moved = (disp[tri] > 0).any(axis=1)
        self.affines = _affines(dst, src, tri)
        self.forward_affines = _affines(src, dst, tri)

    def _tname(self, t) -> tuple[str, str, str]:
        return tuple(self.names[int(i)] for i in t)

    @property
    def triangle_names(self) -> list[tuple[str, str, str]]:
        return [self._tname(t) for t in self.triangles]

    @classmethod
    def from_mesh(cls, mesh: OrganMesh, dst_xy: np.ndarray, *,
                  min_area_fraction: float = WarpParams.min_area_fraction) -> MeshTransform:
        return cls(mesh.xy, dst_xy, mesh.triangles, names=mesh.names,
                   min_area_fraction=min_area_fraction)

    def _apply(self, xy, ref, affines):
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        lam = _barycentric(ref, self.triangles, xy)           # (N, T, 3)
        inside = lam.min(axis=2) >= -1e-9
        idx = np.where(inside.any(axis=1), inside.argmax(axis=1), -1)
        out = np.full_like(xy, np.nan)
        ok = idx >= 0
        a = affines[idx[ok]]
        out[ok] = np.einsum("nij,nj->ni", a[:, :, :2], xy[ok]) + a[:, :, 2]
        return out

    def __call__(self, xy: np.ndarray) -> np.ndarray:
        """Map source points forward to the target; NaN for points outside the mesh."""
        return self._apply(xy, self.src, self.forward_affines)

    def inverse(self, xy: np.ndarray) -> np.ndarray:
        """Map target points back to the source (the warp's direction); NaN outside."""
        return self._apply(xy, self.dst, self.affines)


def _affines(a_xy: np.ndarray, b_xy: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """The (T, 2, 3) affine maps taking each triangle of ``a_xy`` onto the same one of ``b_xy``."""
    a = a_xy[tri]                                               # (T, 3, 2)
    b = b_xy[tri]
    ea = np.stack([a[:, 1] - a[:, 0], a[:, 2] - a[:, 0]], axis=2)  # columns AB, AC
    eb = np.stack([b[:, 1] - b[:, 0], b[:, 2] - b[:, 0]], axis=2)
    lin = eb @ np.linalg.inv(ea)                                # (T, 2, 2)
    off = b[:, 0] - np.einsum("tij,tj->ti", lin, a[:, 0])
    return np.concatenate([lin, off[:, :, None]], axis=2)


def _barycentric(xy_ref: np.ndarray, tri: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Barycentric coordinates ``(N, T, 3)`` of points in every triangle."""
    a = xy_ref[tri]
    ea = np.stack([a[:, 1] - a[:, 0], a[:, 2] - a[:, 0]], axis=2)
    inv = np.linalg.inv(ea)                                     # (T, 2, 2)
    d = pts[:, None, :] - a[None, :, 0]                         # (N, T, 2)
    ts = np.einsum("tij,ntj->nti", inv, d)
    return np.concatenate([1 - ts.sum(axis=2, keepdims=True), ts], axis=2)


# --------------------------------------------------------------------------------------------
# Organ meshes


@dataclass(frozen=True, eq=False)
class OrganMesh:
    """A named triangle mesh over named points (one organ).

    Attributes
    ----------
    organ : str
        ``"eyes"`` or ``"mouth"``.
    names : tuple of str
        Point names: feature and correction points, then the fixed anchors ``<organ>_ring_NN``.
    xy : ndarray (N, 2)
        Source positions (x, y).
    triangles : int ndarray (T, 3)
        Vertex indices, oriented with positive signed area.
    boundary : tuple of str
        The organ's outer boundary (before the anchor ring), in order.
    """

    organ: str
    names: tuple[str, ...]
    xy: np.ndarray
    triangles: np.ndarray
    boundary: tuple[str, ...]

    @property
    def anchors(self) -> tuple[str, ...]:
        return tuple(n for n in self.names if "_ring_" in n)

    @property
    def triangle_names(self) -> list[tuple[str, str, str]]:
        return [tuple(self.names[i] for i in t) for t in self.triangles]

    def index(self, name: str) -> int:
        return self.names.index(name)

    def target(self, displacements: Mapping[str, Sequence[float]]) -> np.ndarray:
        """Target positions: source plus ``displacements[name]`` (anchors never move)."""
        out = self.xy.copy()
        for i, n in enumerate(self.names):
            d = displacements.get(n)
            if d is not None:
                out[i] += np.asarray(d, dtype=np.float64)
        return out

    def as_dict(self) -> dict[str, tuple[float, float]]:
        return {n: (float(x), float(y)) for n, (x, y) in zip(self.names, self.xy, strict=True)}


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
        if organ not in _ORGANS:
            raise MeshError(f"unknown organ {organ!r}; choose from {', '.join(_ORGANS)}")
        tris, boundary = _ORGANS[organ]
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
        line between them (:data:`facegen.expressions.CHEEK_KEEP`).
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
    return p + (np.sign(du) * x * float(_half_width(a, du)) - du) * u


def _under(p: np.ndarray, corner: np.ndarray, bottom: np.ndarray, limit: float, contour,
           u, v) -> np.ndarray:
    """A point below the mouth that is nearer the midline than the mouth corner above it,
    moved up along ``limit`` times the contour towards below the corner, but staying at
    least half way from the lip lower point's height down to the contour's bottom."""
    c, a, b = contour
    side = float((corner - c) @ u)
    x_corner = abs(side)
    a = float(_half_width(a, side))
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


# --------------------------------------------------------------------------------------------
# The smooth (C1) deformation over the same mesh (not in the paper)

#: The Bezier ordinates of a Clough-Tocher macro-triangle, in the order of
#: :func:`clough_tocher_coefficients` (``cIJKL``: the exponents of b1, b2, b3 and the centroid
#: coordinate b4).
CT_ORDINATES = ("3000", "0300", "0030", "2100", "2010", "1200", "0210", "1020", "0120",
                "2001", "0201", "0021", "1101", "1011", "0111", "1002", "0102", "0012", "0003")


def _edge_neighbours(tri: np.ndarray) -> np.ndarray:
    """(T, 3): the triangle across the edge opposite each vertex, -1 on the boundary."""
    tri = np.asarray(tri)
    out = np.full(tri.shape, -1, np.int64)
    seen: dict[tuple[int, int], tuple[int, int]] = {}
    for t, (a, b, c) in enumerate(tri.tolist()):
        for k, (p, q) in enumerate(((b, c), (c, a), (a, b))):
            key = (min(p, q), max(p, q))
            if key in seen:
                t2, k2 = seen.pop(key)
                out[t, k], out[t2, k2] = t2, t
            else:
                seen[key] = (t, k)
    return out


def vertex_gradients(xy: np.ndarray, tri: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Gradients ``(N, C, 2)`` of vertex values ``(N, C)``: the area-weighted mean of the
    gradients of the piecewise-linear interpolant over the triangles round each vertex where
    the value is not zero; zero at every vertex whose value is zero (the fixed points and the
    anchor ring: the deformation meets the identity there with a continuous derivative, and
    a triangle with no moved vertex stays exactly the identity, as in the paper's warp)."""
    xy = np.asarray(xy, np.float64)
    values = np.asarray(values, np.float64).reshape(len(xy), -1)
    p = xy[tri]
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]                  # 2 x area
    inv = np.stack([np.stack([e2[:, 1], -e2[:, 0]], 1), np.stack([-e1[:, 1], e1[:, 0]], 1)],
                   1) / det[:, None, None]                          # rows: d(t, s)/d(x, y)
    f = values[tri]                                                 # (T, 3, C)
    dts = np.stack([f[:, 1] - f[:, 0], f[:, 2] - f[:, 0]], axis=2)  # (T, C, 2)
    g = np.einsum("tck,tkj->tcj", dts, inv)                         # (T, C, 2)
    w = np.abs(det)
    acc = np.zeros((len(xy),) + g.shape[1:])
    wsum = np.zeros(len(xy))
    for k in range(3):
        np.add.at(acc, tri[:, k], g * w[:, None, None])
        np.add.at(wsum, tri[:, k], w)
    grad = acc / np.maximum(wsum, 1e-300)[:, None, None]
    grad[~(np.abs(values) > 0).any(axis=1)] = 0.0
    return grad


def clough_tocher_coefficients(xy: np.ndarray, tri: np.ndarray, values: np.ndarray,
                               grads: np.ndarray) -> np.ndarray:
    """The 19 Bezier ordinates of the Clough-Tocher element on every triangle.

    Parameters
    ----------
    xy : ndarray (N, 2)
        Vertex positions.
    tri : int ndarray (T, 3)
    values : ndarray (N, C)
        Vertex values.
    grads : ndarray (N, C, 2)
        Vertex gradients (:func:`vertex_gradients`).

    Returns
    -------
    ndarray (T, 19, C)
        In the order of :data:`CT_ORDINATES`.

    Notes
    -----
    The reduced Clough-Tocher element (Farin 1986 [1]_): each triangle split at its centroid
    into three cubic Bezier patches, C1 inside, fixed by the vertex values and gradients,
    with the derivative across each edge (towards the neighbour's centroid, an
    affine-invariant direction both triangles share, as scipy's CloughTocher2DInterpolator
    chooses) linear along it; so the whole interpolant is C1 across the mesh's edges.

    References
    ----------
    .. [1] G. Farin, "Triangular Bernstein-Bezier patches", Computer Aided Geometric Design
       3, 83-127 (1986).
    """
    xy = np.asarray(xy, np.float64)
    f = np.asarray(values, np.float64).reshape(len(xy), -1)[tri]        # (T, 3, C)
    df = np.asarray(grads, np.float64).reshape(len(xy), -1, 2)[tri]    # (T, 3, C, 2)
    p = xy[tri]
    e12, e23, e31 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 1], p[:, 0] - p[:, 2]

    def along(g, e):                                    # (T, C, 2) . (T, 2)
        return np.einsum("tcj,tj->tc", g, e)

    df12, df21 = along(df[:, 0], e12), -along(df[:, 1], e12)
    df23, df32 = along(df[:, 1], e23), -along(df[:, 2], e23)
    df31, df13 = along(df[:, 2], e31), -along(df[:, 0], e31)
    c = {"3000": f[:, 0], "0300": f[:, 1], "0030": f[:, 2]}
    c["2100"] = c["3000"] + df12 / 3
    c["2010"] = c["3000"] + df13 / 3
    c["1200"] = c["0300"] + df21 / 3
    c["0210"] = c["0300"] + df23 / 3
    c["1020"] = c["0030"] + df31 / 3
    c["0120"] = c["0030"] + df32 / 3
    c["2001"] = (c["2100"] + c["2010"] + c["3000"]) / 3
    c["0201"] = (c["1200"] + c["0300"] + c["0210"]) / 3
    c["0021"] = (c["1020"] + c["0120"] + c["0030"]) / 3
    # the direction across edge k (opposite vertex k): towards the neighbour's centroid,
    # written as V4 - V_k+1 + g_k (V_k+2 - V_k+1) in barycentric terms
    nb = _edge_neighbours(tri)
    g = np.full(nb.shape, -0.5)
    has = nb >= 0
    if has.any():
        t_idx, k_idx = np.nonzero(has)
        cen = xy[tri[nb[t_idx, k_idx]]].mean(axis=1)                 # neighbour centroids
        a = p[t_idx]
        m = np.stack([a[:, 1] - a[:, 0], a[:, 2] - a[:, 0]], axis=2)
        ts = np.linalg.solve(m, (cen - a[:, 0])[:, :, None])[:, :, 0]
        bc = np.stack([1 - ts.sum(1), ts[:, 0], ts[:, 1]], axis=1)    # (K, 3)
        i1, i2 = (k_idx + 1) % 3, (k_idx + 2) % 3
        # k = 0: (2 c2 + c1 - 1) / (2 - 3 c2 - 3 c1); cyclically for k = 1, 2
        c_a = bc[np.arange(len(k_idx)), i2]
        c_b = bc[np.arange(len(k_idx)), i1]
        g[t_idx, k_idx] = (2 * c_a + c_b - 1) / (2 - 3 * c_a - 3 * c_b)
    g0, g1, g2 = (g[:, k, None] for k in range(3))
    c["0111"] = (g0 * (-c["0300"] + 3 * c["0210"] - 3 * c["0120"] + c["0030"])
                 + (-c["0300"] + 2 * c["0210"] - c["0120"] + c["0021"] + c["0201"])) / 2
    c["1011"] = (g1 * (-c["0030"] + 3 * c["1020"] - 3 * c["2010"] + c["3000"])
                 + (-c["0030"] + 2 * c["1020"] - c["2010"] + c["2001"] + c["0021"])) / 2
    c["1101"] = (g2 * (-c["3000"] + 3 * c["2100"] - 3 * c["1200"] + c["0300"])
                 + (-c["3000"] + 2 * c["2100"] - c["1200"] + c["2001"] + c["0201"])) / 2
    c["1002"] = (c["1101"] + c["1011"] + c["2001"]) / 3
    c["0102"] = (c["1101"] + c["0111"] + c["0201"]) / 3
    c["0012"] = (c["1011"] + c["0111"] + c["0021"]) / 3
    c["0003"] = (c["1002"] + c["0102"] + c["0012"]) / 3
    return np.stack([c[k] for k in CT_ORDINATES], axis=1)


def clough_tocher_eval(coef: np.ndarray, bary: np.ndarray, sub: np.ndarray | None = None
                       ) -> np.ndarray:
    """Evaluate Clough-Tocher elements at barycentric coordinates.

    Parameters
    ----------
    coef : ndarray (P, 19, C)
        Each point's triangle's ordinates (:func:`clough_tocher_coefficients`).
    bary : ndarray (P, 3)
        Barycentric coordinates in that triangle.
    sub : int ndarray (P,), optional
        Use the sub-triangle opposite this vertex (default: the one holding the point, where
        that vertex's coordinate is the smallest); for one-sided derivatives on an edge.

    Returns
    -------
    ndarray (P, C)
    """
    bary = np.asarray(bary, np.float64)
    m = bary.min(axis=1) if sub is None else bary[np.arange(len(bary)), sub]
    b1, b2, b3 = (bary[:, k] - m for k in range(3))
    b4 = 3 * m
    terms = {"3000": b1 ** 3, "0300": b2 ** 3, "0030": b3 ** 3,
             "2100": 3 * b1 * b1 * b2, "2010": 3 * b1 * b1 * b3, "1200": 3 * b1 * b2 * b2,
             "0210": 3 * b2 * b2 * b3, "1020": 3 * b1 * b3 * b3, "0120": 3 * b2 * b3 * b3,
             "2001": 3 * b1 * b1 * b4, "0201": 3 * b2 * b2 * b4, "0021": 3 * b3 * b3 * b4,
             "1101": 6 * b1 * b2 * b4, "1011": 6 * b1 * b3 * b4, "0111": 6 * b2 * b3 * b4,
             "1002": 3 * b1 * b4 * b4, "0102": 3 * b2 * b4 * b4, "0012": 3 * b3 * b4 * b4,
             "0003": b4 ** 3}
    basis = np.stack([terms[k] for k in CT_ORDINATES], axis=1)          # (P, 19)
    return np.einsum("pk,pkc->pc", basis, coef)


class SmoothTransform:
    """A C1 backward deformation over the target mesh of a :class:`MeshTransform`.

    The backward displacement ``source - target`` of every mesh point is interpolated over
    the target triangles by Clough-Tocher elements (:func:`clough_tocher_coefficients`)
    instead of linearly: the same control points and fixed anchors, the same value at each
    of them, but a first derivative that is continuous across every edge (the
    piecewise-affine warp's Jacobian jumps there: a crease, see :func:`crease`) and zero at
    every fixed point and anchor, so the same triangles move as in the paper's warp and the
    rest stays exactly the identity. Not in the paper.

    Parameters
    ----------
    transform : MeshTransform

    Attributes
    ----------
    coef : ndarray (T, 19, 2)
        Each target triangle's ordinates of the displacement (dx, dy).
    bary : ndarray (T, 3, 3)
        Per triangle, vertex v's barycentric coordinate is ``bary[t, v] @ (x, y, 1)``.
    support : bool ndarray (T,)
        Triangles where the displacement is not identically zero: those with a moved vertex,
        ``transform.moved`` (fixed points have a zero gradient, :func:`vertex_gradients`);
        pixels outside them are the input's.
    """

    def __init__(self, transform: MeshTransform):
        self.transform = transform
        dst, tri = transform.dst, transform.triangles
        disp = transform.src - dst
        grad = vertex_gradients(dst, tri, disp)
        self.coef = clough_tocher_coefficients(dst, tri, disp, grad)
        a = dst[tri]
        m = np.stack([a[:, 1] - a[:, 0], a[:, 2] - a[:, 0]], axis=2)
        inv = np.linalg.inv(m)                                            # (T, 2, 2)
        off = np.einsum("kij,kj->ki", inv, a[:, 0])
        bary = np.empty((len(tri), 3, 3))
        bary[:, 1:, :2] = inv
        bary[:, 1:, 2] = -off
        bary[:, 0, :2] = -inv.sum(axis=1)
        bary[:, 0, 2] = 1 + off.sum(axis=1)
        self.bary = bary
        live = (np.abs(disp).max(axis=1) > 0) | (np.abs(grad).reshape(len(dst), -1).max(1) > 0)
        self.support = live[tri].any(axis=1)             # == transform.moved

    @property
    def triangles(self) -> np.ndarray:
        return self.transform.triangles

    @property
    def dst(self) -> np.ndarray:
        return self.transform.dst

    def displacement(self, xy: np.ndarray, triangle: np.ndarray, sub=None) -> np.ndarray:
        """Backward displacement ``(P, 2)`` at target points in the given triangles."""
        xy = np.asarray(xy, np.float64).reshape(-1, 2)
        b = np.einsum("pvj,pj->pv", self.bary[triangle],
                      np.concatenate([xy, np.ones((len(xy), 1))], axis=1))
        return clough_tocher_eval(self.coef[triangle], b, sub)

    def jacobian(self, xy: np.ndarray, triangle: np.ndarray, sub=None, *, h: float = 1e-3
                 ) -> np.ndarray:
        """Jacobians ``(P, 2, 2)`` of the backward map (identity plus the displacement's
        derivative, by central differences of step ``h`` px within each point's triangle's
        polynomial; ``sub`` as in :func:`clough_tocher_eval`)."""
        xy = np.asarray(xy, np.float64).reshape(-1, 2)
        cols = [(self.displacement(xy + e, triangle, sub) - self.displacement(xy - e, triangle,
                                                                               sub)) / (2 * h)
                for e in (np.array([h, 0.0]), np.array([0.0, h]))]
        return np.eye(2) + np.stack(cols, axis=2)

    def jacobian_dets(self) -> np.ndarray:
        """Per triangle (T,), the smallest Jacobian determinant of the backward map, sampled
        at its centroid, the centroids of its three sub-triangles and its edges' midpoints
        (1 where it does not move; > 0: nothing folds)."""
        out = np.ones(len(self.triangles))
        idx = np.flatnonzero(self.support)
        if not idx.size:
            return out
        b = np.array([[2, 2, 2], [4, 1, 1], [1, 4, 1], [1, 1, 4], [0, 3, 3], [3, 0, 3],
                      [3, 3, 0]], float) / 6
        # edge midpoints: pulled a hair inside, so each is evaluated in its own triangle
        b[4:] = 0.999 * b[4:] + 0.001 / 3
        p = self.dst[self.triangles[idx]]                                  # (K, 3, 2)
        xy = np.einsum("sv,kvj->ksj", b, p).reshape(-1, 2)
        tri = np.repeat(idx, len(b))
        j = self.jacobian(xy, tri)
        det = (j[:, 0, 0] * j[:, 1, 1] - j[:, 0, 1] * j[:, 1, 0]).reshape(len(idx), len(b))
        out[idx] = det.min(axis=1)
        return out

    def min_jacobian_det(self) -> float:
        """The smallest of :meth:`jacobian_dets` (> 0: the smooth map folds nowhere it is
        sampled)."""
        return float(self.jacobian_dets().min())

    def inverse(self, xy: np.ndarray) -> np.ndarray:
        """Map target points back to the source; NaN outside the mesh."""
        xy = np.asarray(xy, np.float64).reshape(-1, 2)
        lam = _barycentric(self.dst, self.triangles, xy)
        inside = lam.min(axis=2) >= -1e-9
        idx = np.where(inside.any(axis=1), inside.argmax(axis=1), -1)
        out = np.full_like(xy, np.nan)
        ok = idx >= 0
        out[ok] = xy[ok] + self.displacement(xy[ok], idx[ok])
        return out


def crease(transform: MeshTransform, *, smooth: bool = False, samples: int = 9,
           h: float = 1e-3) -> float:
    """The crease of a deformation: the largest jump of its Jacobian across an edge.

    For every interior edge of the target mesh (two triangles share it), the Frobenius norm
    of the difference between the Jacobians of the backward map on its two sides, at
    ``samples`` points along it; the largest. The piecewise-affine warp of the paper jumps
    by ``|A1 - A2|`` on every edge between differently moved triangles (lines across the
    cheeks); the smooth one of :class:`SmoothTransform` by rounding error only.

    Parameters
    ----------
    transform : MeshTransform
    smooth : bool
        Measure :class:`SmoothTransform` of it instead of the piecewise-affine map.
    samples : int
        Points per edge (at ``(i + 1) / (samples + 1)`` of its length).
    h : float
        Central-difference step, pixels (the smooth map's one-sided Jacobians).

    Returns
    -------
    float
        Dimensionless (pixels per pixel).
    """
    tri = transform.triangles
    nb = _edge_neighbours(tri)
    t1, k1 = np.nonzero(nb >= 0)
    keep = t1 < nb[t1, k1]                                    # each edge once
    t1, k1 = t1[keep], k1[keep]
    t2 = nb[t1, k1]
    if not t1.size:
        return 0.0
    if not smooth:
        a = transform.affines[:, :, :2]
        return float(np.sqrt(((a[t1] - a[t2]) ** 2).sum(axis=(1, 2))).max())
    st = SmoothTransform(transform)
    # the vertex of t2 opposite the shared edge
    p, q = tri[t1, (k1 + 1) % 3], tri[t1, (k1 + 2) % 3]
    k2 = np.array([int(np.flatnonzero((tri[b] != pp) & (tri[b] != qq))[0])
                   for b, pp, qq in zip(t2, p, q, strict=True)])
    s = (np.arange(samples) + 1) / (samples + 1)
    xy = (transform.dst[p][:, None] * (1 - s)[None, :, None]
          + transform.dst[q][:, None] * s[None, :, None]).reshape(-1, 2)
    rep = np.repeat(np.arange(len(t1)), samples)

    j1 = st.jacobian(xy, t1[rep], k1[rep], h=h)
    j2 = st.jacobian(xy, t2[rep], k2[rep], h=h)
    return float(np.sqrt(((j1 - j2) ** 2).sum(axis=(1, 2))).max())
