"""The smooth (C1) deformation over the same mesh: Clough-Tocher patches (ours, not in the
paper), and the crease measure of the paper's piecewise-affine one.
"""

from __future__ import annotations

import numpy as np

from facegen.deformation.mesh.transform import MeshTransform, barycentric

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


def barycentric_table(xy: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """``(T, 3, 3)``: per triangle, row ``v`` holds ``(ax, ay, c)``, vertex ``v``'s barycentric
    coordinate being ``ax x + ay y + c``."""
    a = xy[tri]
    m = np.stack([a[:, 1] - a[:, 0], a[:, 2] - a[:, 0]], axis=2)
    inv = np.linalg.inv(m)                                            # (T, 2, 2)
    off = np.einsum("kij,kj->ki", inv, a[:, 0])
    bary = np.empty((len(tri), 3, 3))
    bary[:, 1:, :2] = inv
    bary[:, 1:, 2] = -off
    bary[:, 0, :2] = -inv.sum(axis=1)
    bary[:, 0, 2] = 1 + off.sum(axis=1)
    return bary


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
    cubes = (b1 ** 3, b2 ** 3, b3 ** 3, b4 ** 3)
    basis = np.stack(clough_tocher_basis(b1, b2, b3, b4, cubes), axis=1)   # (P, 19)
    return np.einsum("pk,pkc->pc", basis, coef)


def clough_tocher_basis(b1, b2, b3, b4, cubes=None) -> tuple:
    """The 19 cubic Bernstein polynomials of a Clough-Tocher sub-triangle, in the order of
    :data:`CT_ORDINATES`.

    Parameters
    ----------
    b1, b2, b3, b4 : float or ndarray
        The sub-triangle's barycentric coordinates: ``b_k = lambda_k - m`` for the macro
        triangle's coordinates ``lambda`` and ``m`` the smallest (or chosen) one, ``b4 = 3 m``.
    cubes : 4-tuple, optional
        ``b1^3, b2^3, b3^3, b4^3``; default the products ``b * b * b``, which are what the
        compiled warp loop computes (numpy's ``b ** 3`` may differ from them in the last bit).

    Returns
    -------
    tuple of 19 floats or arrays
        ``3000, 0300, 0030, 2100, ...`` as :data:`CT_ORDINATES` names them (``cIJKL``:
        ``n! / (I! J! K! L!) b1^I b2^J b3^K b4^L``).
    """
    c1, c2, c3, c4 = cubes if cubes is not None else (b1 * b1 * b1, b2 * b2 * b2,
                                                      b3 * b3 * b3, b4 * b4 * b4)
    return (c1, c2, c3,
            3 * b1 * b1 * b2, 3 * b1 * b1 * b3, 3 * b1 * b2 * b2,
            3 * b2 * b2 * b3, 3 * b1 * b3 * b3, 3 * b2 * b3 * b3,
            3 * b1 * b1 * b4, 3 * b2 * b2 * b4, 3 * b3 * b3 * b4,
            6 * b1 * b2 * b4, 6 * b1 * b3 * b4, 6 * b2 * b3 * b4,
            3 * b1 * b4 * b4, 3 * b2 * b4 * b4, 3 * b3 * b4 * b4, c4)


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
        self.bary = barycentric_table(dst, tri)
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
        lam = barycentric(self.dst, self.triangles, xy)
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
