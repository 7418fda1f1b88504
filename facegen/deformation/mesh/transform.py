"""The piecewise-affine mesh transform of section 2.4 (Eq. 11 and the (t, s) mapping).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from facegen.errors import MeshError
from facegen.params import WarpParams

# --------------------------------------------------------------------------------------------
# The mesh transform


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
        self.affines = affine_maps(dst, src, tri)
        self.forward_affines = affine_maps(src, dst, tri)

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
        lam = barycentric(ref, self.triangles, xy)           # (N, T, 3)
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


def affine_maps(a_xy: np.ndarray, b_xy: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """The (T, 2, 3) affine maps taking each triangle of ``a_xy`` onto the same one of ``b_xy``."""
    a = a_xy[tri]                                               # (T, 3, 2)
    b = b_xy[tri]
    ea = np.stack([a[:, 1] - a[:, 0], a[:, 2] - a[:, 0]], axis=2)  # columns AB, AC
    eb = np.stack([b[:, 1] - b[:, 0], b[:, 2] - b[:, 0]], axis=2)
    lin = eb @ np.linalg.inv(ea)                                # (T, 2, 2)
    off = b[:, 0] - np.einsum("tij,tj->ti", lin, a[:, 0])
    return np.concatenate([lin, off[:, :, None]], axis=2)


def barycentric(xy_ref: np.ndarray, tri: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Barycentric coordinates ``(N, T, 3)`` of points in every triangle."""
    a = xy_ref[tri]
    ea = np.stack([a[:, 1] - a[:, 0], a[:, 2] - a[:, 0]], axis=2)
    inv = np.linalg.inv(ea)                                     # (T, 2, 2)
    d = pts[:, None, :] - a[None, :, 0]                         # (N, T, 2)
    ts = np.einsum("tij,ntj->nti", inv, d)
    return np.concatenate([1 - ts.sum(axis=2, keepdims=True), ts], axis=2)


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
