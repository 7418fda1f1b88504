"""Where a deformation carries points that are not its mesh's vertices (e.g. a 68-point set).

The warp is backward: each output pixel ``q`` inside a moved target triangle of an organ takes
the input's colour at ``B(q)``, ``B`` that organ's backward map (piecewise affine in the
paper's mode, :class:`~facegen.deformation.mesh.smooth.SmoothTransform` in the smooth one).
A point ``p`` of the input therefore goes to the ``q`` with ``B(q) = p``. For the mesh's own
vertices that is the vertex plus its displacement; for any other point it is found here:
the forward piecewise-affine map gives ``q`` exactly in the triangles mode, and the start of
a Newton solve of ``B(q) = p`` in the smooth mode. Not in the paper.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from facegen.deformation.mesh.smooth import SmoothTransform
from facegen.deformation.mesh.transform import MeshTransform, barycentric

__all__ = ["moved_points"]


def _in_moved(tr: MeshTransform, xy: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Per point, whether it lies in a moved triangle of ``ref`` (tr.src or tr.dst)."""
    tri = tr.triangles[tr.moved]
    if not len(tri) or not len(xy):
        return np.zeros(len(xy), bool)
    lam = barycentric(ref, tri, xy)                        # (N, T, 3)
    return (lam.min(axis=2) >= -1e-9).any(axis=1)


def _solve_smooth(st: SmoothTransform, p: np.ndarray, q: np.ndarray, *, iters: int = 30,
                  tol: float = 1e-9, h: float = 1e-4) -> np.ndarray:
    """Newton's method for ``st.inverse(q) = p`` from ``q`` (Jacobian by central
    differences of the backward map); points whose step leaves the mesh keep their last
    ``q``."""
    q = q.copy()
    ex, ey = np.array([h, 0.0]), np.array([0.0, h])
    for _ in range(iters):
        r = st.inverse(q) - p
        if not np.isfinite(r).all() or np.abs(r).max() <= tol:
            break
        jx = (st.inverse(q + ex) - st.inverse(q - ex)) / (2 * h)
        jy = (st.inverse(q + ey) - st.inverse(q - ey)) / (2 * h)
        j = np.stack([jx, jy], axis=2)                       # (N, 2, 2): d B / d q
        ok = np.isfinite(j).all(axis=(1, 2)) & np.isfinite(r).all(axis=1)
        det = j[:, 0, 0] * j[:, 1, 1] - j[:, 0, 1] * j[:, 1, 0]
        ok &= np.abs(det) > 1e-12
        step = np.zeros_like(q)
        step[ok] = np.linalg.solve(j[ok], r[ok][:, :, None])[:, :, 0]
        q = q - step
    return q


def moved_points(xy: np.ndarray, transforms: Mapping[str, MeshTransform],
                 smooth: Mapping[str, SmoothTransform] | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Where the deformation that :func:`facegen.generate` applied carries input points.

    Parameters
    ----------
    xy : ndarray (N, 2)
        Points of the input image.
    transforms : mapping organ -> MeshTransform
        ``GenerateResult.transforms``.
    smooth : mapping organ -> SmoothTransform, optional
        ``GenerateResult.smooth`` (the smooth mode); empty or None: the triangles mode.

    Returns
    -------
    targets : ndarray (N, 2)
        ``q`` with ``B(q) = p`` for every point inside a moved triangle (the backward map of
        the organ whose pixels the output takes there; organs in the warp's order, the last
        one winning as in the warp); the point itself elsewhere, where nothing moves.
    residual : ndarray (N,)
        ``|B(q) - p|`` in pixels (0 where nothing moves): how exactly each target was found.
    """
    p = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    q = p.copy()
    residual = np.zeros(len(p))
    smooth = smooth or {}
    for organ, tr in transforms.items():
        if not tr.moved.any():
            continue
        hit = _in_moved(tr, p, tr.src)
        if not hit.any():
            continue
        cand = tr(p[hit])                                     # the piecewise-affine forward map
        back = tr.inverse
        st = smooth.get(organ)
        if st is not None:
            cand = _solve_smooth(st, p[hit], cand)
            back = st.inverse
        ok = np.isfinite(cand).all(axis=1)
        ok[ok] = _in_moved(tr, cand[ok], tr.dst)
        idx = np.flatnonzero(hit)[ok]
        q[idx] = cand[ok]
        residual[idx] = np.hypot(*(back(cand[ok]) - p[idx]).T)
    return q, residual
