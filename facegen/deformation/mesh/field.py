"""A displacement field that fades to zero: compactly supported radial functions, each
organ's move spread over a radius proportional to its length (ours).

The paper's triangles end at a fixed ring of points; a move about as long as its distance
to that ring shears the skin between into a thin strip, which shows as an edge (the paper's
own Figure 5). Here each organ's moves are interpolated with Wendland's C2 function
(:func:`wendland`) of a radius ``fade`` times the organ's longest move (at least
``fade_min`` eye distances), so that the displacement and its slope are zero at the support's
edge and the move fades over several times its own length. The organs are fitted one after
the other, longest radius first, each pinning the feature points of the others within its
reach (they keep the displacement they are asked for), so where two supports meet the moves
add up continuously. The field is built backward (at the target positions, pointing at the
source), so the warp needs no inversion: output pixel ``p`` samples the input at
``p + B(p)``.

References: Arad & Reisfeld, "Image warping using few anchor points and radial functions",
Computer Graphics Forum 14(1), 1995 (radial warps of faces); Wendland, "Piecewise polynomial,
positive definite and compactly supported radial functions of minimal degree", Adv. Comput.
Math. 4, 1995 (the function).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from facegen.errors import MeshError
from facegen.params import WarpParams

__all__ = ["FadedField", "OutlineWindow", "faded_field", "organ_group", "point_arrays",
           "safe_field", "smootherstep", "wendland", "wendland_slope"]


def wendland(r: np.ndarray) -> np.ndarray:
    """Wendland's C2 function ``(1 - r)^4 (4 r + 1)`` for ``r < 1``, else 0.

    Positive definite in the plane, 1 at 0; value and slope are zero at ``r = 1``.
    """
    r = np.asarray(r, dtype=np.float64)
    q = np.clip(1.0 - r, 0.0, None)
    return q ** 4 * (4.0 * r + 1.0)


def wendland_slope(r: np.ndarray) -> np.ndarray:
    """``d wendland / d r = -20 r (1 - r)^3`` (0 beyond 1)."""
    r = np.asarray(r, dtype=np.float64)
    q = np.clip(1.0 - r, 0.0, None)
    return -20.0 * r * q ** 3


def organ_group(name: str) -> str:
    """The organ a point belongs to: ``brow_r``, ``brow_l``, ``eye_r``, ``eye_l``, ``mouth``,
    ``nose`` or its first word (``face`` for ``face_bottom``)."""
    parts = name.split("_")
    if parts[0] in ("brow", "eye") and len(parts) > 1:
        return f"{parts[0]}_{parts[1]}"
    return parts[0]


@dataclass(frozen=True)
class FadedField:
    """A backward displacement ``B(p) = sum_k c_k wendland(|p - y_k| / r_k)``.

    Attributes
    ----------
    centres : ndarray (K, 2)
        Target positions the radial functions sit on.
    radii : ndarray (K,)
    coef : ndarray (K, 2)
    window : OutlineWindow, optional
        The sum is multiplied by it (zero beyond the face outline).
    """

    centres: np.ndarray
    radii: np.ndarray
    coef: np.ndarray
    window: OutlineWindow | None = None

    @property
    def empty(self) -> bool:
        return not (len(self.centres) and np.abs(self.coef).max() > 0)

    def box(self, shape: Sequence[int] | None = None) -> tuple[int, int, int, int]:
        """(x0, y0, x1, y1), exclusive ends: the pixels the field can move (on the image
        when ``shape`` is given)."""
        if self.empty:
            return (0, 0, 0, 0)
        live = np.abs(self.coef).max(axis=1) > 0
        c, r = self.centres[live], self.radii[live]
        x0 = int(np.floor((c[:, 0] - r).min()))
        y0 = int(np.floor((c[:, 1] - r).min()))
        x1 = int(np.ceil((c[:, 0] + r).max())) + 1
        y1 = int(np.ceil((c[:, 1] + r).max())) + 1
        if self.window is not None:
            wx0, wy0, wx1, wy1 = self.window.box()
            x0, y0, x1, y1 = max(x0, wx0), max(y0, wy0), min(x1, wx1), min(y1, wy1)
        if shape is not None:
            h, w = int(shape[0]), int(shape[1])
            x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, w), min(y1, h)
        return (x0, y0, max(x1, x0), max(y1, y0))

    def __call__(self, xy: np.ndarray) -> np.ndarray:
        """``B`` at points ``(N, 2)``: the source of each target point is ``xy + B(xy)``."""
        return self.evaluate(xy)[0]

    def evaluate(self, xy: np.ndarray, *, jacobian: bool = False
                 ) -> tuple[np.ndarray, np.ndarray | None]:
        """``B`` at ``(N, 2)`` points and, when asked, its Jacobian ``(N, 2, 2)``."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        out = np.zeros_like(xy)
        jac = np.zeros((len(xy), 2, 2)) if jacobian else None
        for k in range(len(self.centres)):
            ck, rk = self.coef[k], float(self.radii[k])
            if not ck.any():
                continue
            d = xy - self.centres[k]
            near = np.flatnonzero((np.abs(d[:, 0]) < rk) & (np.abs(d[:, 1]) < rk))
            if not near.size:
                continue
            dn = d[near]
            r = np.hypot(dn[:, 0], dn[:, 1]) / rk
            out[near] += wendland(r)[:, None] * ck
            if jac is not None:
                # grad phi(|d| / R) = -20 (1 - r)^3 d / R^2
                g = (-20.0 * np.clip(1 - r, 0, None) ** 3 / (rk * rk))[:, None] * dn
                jac[near] += ck[None, :, None] * g[:, None, :]
        if self.window is not None:
            m, gm = self.window.evaluate(xy)
            if jac is not None:
                jac = m[:, None, None] * jac + out[:, :, None] * gm[:, None, :]
            out = out * m[:, None]
        return out, jac

    def grid(self, x0: int, y0: int, x1: int, y1: int, step: int) -> tuple[np.ndarray,
                                                                            np.ndarray]:
        """``B`` on the nodes ``x0 + step i``, ``y0 + step j`` covering the box (one node past
        each end): (xs, ys) node coordinates flattened row by row, and ``(ny, nx, 2)``."""
        xs = np.arange(x0, x1 + step, step, dtype=np.float64)
        ys = np.arange(y0, y1 + step, step, dtype=np.float64)
        gx, gy = np.meshgrid(xs, ys)
        vals = self(np.stack([gx.ravel(), gy.ravel()], axis=1))
        return (xs, ys), vals.reshape(len(ys), len(xs), 2)


def smootherstep(t: np.ndarray) -> np.ndarray:
    """``6 t^5 - 15 t^4 + 10 t^3`` on [0, 1] (0 below, 1 above): C2, flat at both ends."""
    t = np.clip(np.asarray(t, dtype=np.float64), 0.0, 1.0)
    return t * t * t * (t * (6 * t - 15) + 10)


@dataclass(frozen=True)
class OutlineWindow:
    """1 inside the face, falling smoothly (C2, :func:`smootherstep`) to 0 between contour
    radii ``inner`` and ``outer`` of the super-ellipse of
    :func:`facegen.deformation.mesh.face_contour` (its lower half; above its centre only the
    distance across counts), so that the face's outline and the background beyond it stay.

    Attributes
    ----------
    centre : ndarray (2,)
    half_width : (float, float)
        Right and left half widths, pixels.
    half_height : float
    u, v : ndarray (2,)
        The face frame.
    exponent : float
    inner, outer : float
    """

    centre: np.ndarray
    half_width: tuple[float, float]
    half_height: float
    u: np.ndarray
    v: np.ndarray
    exponent: float
    inner: float
    outer: float

    def radius(self, xy: np.ndarray) -> np.ndarray:
        d = np.asarray(xy, dtype=np.float64).reshape(-1, 2) - self.centre
        du = d @ self.u
        x = np.abs(du) / np.where(du < 0, self.half_width[0], self.half_width[1])
        y = np.maximum(d @ self.v, 0.0) / self.half_height
        p = self.exponent
        return (x ** p + y ** p) ** (1 / p)

    def evaluate(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The window at ``(N, 2)`` points and its gradient ``(N, 2)`` (central
        differences, a hundredth of a pixel)."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        span = max(self.outer - self.inner, 1e-9)

        def m(q):
            return 1.0 - smootherstep((self.radius(q) - self.inner) / span)

        h = 0.01
        ex, ey = np.array([h, 0.0]), np.array([0.0, h])
        g = np.stack([(m(xy + ex) - m(xy - ex)) / (2 * h), (m(xy + ey) - m(xy - ey)) / (2 * h)],
                     axis=1)
        return m(xy), g

    def box(self) -> tuple[int, int, int, int]:
        """(x0, y0, x1, y1) bounding the window's lower part and its sides (unbounded
        upwards: very large)."""
        big = 1e7
        c, u, v = self.centre, self.u, self.v
        corners = [c + s * a * self.outer * u + t * v for s, a in ((-1, self.half_width[0]),
                                                                  (1, self.half_width[1]))
                   for t in (-big, self.outer * self.half_height)]
        q = np.array(corners)
        return (int(np.floor(q[:, 0].min())), int(np.floor(q[:, 1].min())),
                int(np.ceil(q[:, 0].max())) + 1, int(np.ceil(q[:, 1].max())) + 1)


def _fit_level(centres: np.ndarray, targets: np.ndarray, radius: float, ridge: float
               ) -> np.ndarray:
    """Coefficients of the radial functions of one radius through ``targets``."""
    d = np.hypot(*(centres[:, None, :] - centres[None, :, :]).transpose(2, 0, 1))
    phi = wendland(d / radius) + ridge * np.eye(len(centres))
    try:
        return np.linalg.solve(phi, targets)
    except np.linalg.LinAlgError:
        return np.linalg.lstsq(phi, targets, rcond=None)[0]


def faded_field(xy: np.ndarray, disp: np.ndarray, groups: Sequence[str], pinned: np.ndarray,
                eye_dist: float, *, fade: float = WarpParams.fade,
                fade_min: float = WarpParams.fade_min, merge: float = 0.5,
                ridge: float = 1e-9, window: OutlineWindow | None = None) -> FadedField:
    """The faded backward field that takes every point ``xy[i]`` to ``xy[i] + disp[i]``.

    Parameters
    ----------
    xy : ndarray (N, 2)
        Source positions of the points.
    disp : ndarray (N, 2)
        Their displacements (zero: the point stays where it is when ``pinned``).
    groups : sequence of str (N,)
        The organ of each point (:func:`organ_group`).
    pinned : bool ndarray (N,)
        Points that keep their displacement (the located feature points and every moved
        point); the others (unmoved correction points) follow the field.
    eye_dist : float
        The distance between the eyes' centres, pixels.
    fade : float
        Each organ's radius in multiples of its longest move.
    fade_min : float
        The least radius, in eye distances.
    merge : float
        Points closer than this many pixels in the target count as one (their targets
        averaged).
    ridge : float
        Added to the diagonal of each level's system.
    window : OutlineWindow, optional
        Multiplies the result (points beyond its inner radius do not get their move
        exactly).

    Returns
    -------
    FadedField
        ``B(xy + disp) = -disp`` at the pinned points within each organ's reach, up to the
        merging and the ridge; zero value and slope at the support's edge.

    Notes
    -----
    Levels in decreasing radius; at each, the organ's moved points are fitted to what the
    field still lacks there and every other pinned point within the radius is held where
    the field already has it.
    """
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    disp = np.asarray(disp, dtype=np.float64).reshape(-1, 2)
    pinned = np.asarray(pinned, dtype=bool)
    groups = np.asarray(list(groups))
    length = np.hypot(disp[:, 0], disp[:, 1])
    moved = length > 1e-9
    tgt = xy + disp
    want = -disp
    levels = []
    for g in np.unique(groups[moved]):
        own = moved & (groups == g)
        radius = max(fade * float(length[own].max()), fade_min * eye_dist, 2.0)
        levels.append((radius, g, own))
    levels.sort(key=lambda t: -t[0])
    cs, rs, cf = [], [], []
    field = FadedField(np.zeros((0, 2)), np.zeros(0), np.zeros((0, 2)), window)
    for radius, _, own in levels:
        near = np.zeros(len(xy), bool)
        for i in np.flatnonzero(own):
            near |= np.hypot(*(tgt - tgt[i]).T) < radius
        use = own | (near & pinned)
        idx = np.flatnonzero(use)
        have = dataclasses.replace(field, window=None)(tgt[idx])
        # own points: what they still lack; the others: held (no change from this level)
        res = np.where(own[idx][:, None], want[idx] - have, 0.0)
        # merge points that coincide
        keep, rows = [], []
        for j, i in enumerate(idx):
            for kk, m in enumerate(keep):
                if np.hypot(*(tgt[i] - tgt[m])) < merge:
                    rows[kk].append(j)
                    break
            else:
                keep.append(i)
                rows.append([j])
        c = tgt[keep]
        r = np.array([res[rr].mean(axis=0) for rr in rows])
        coef = _fit_level(c, r, radius, ridge)
        cs.append(c)
        rs.append(np.full(len(c), radius))
        cf.append(coef)
        field = FadedField(np.vstack(cs), np.concatenate(rs), np.vstack(cf), window)
    return field


def _check_points(field: FadedField, shape: Sequence[int], eye_dist: float,
                  extra: np.ndarray) -> np.ndarray:
    """Where the fold test samples the field: a grid over its box (a few pixels apart) and
    ``extra`` (the moved points' targets and the midpoints between close ones)."""
    x0, y0, x1, y1 = field.box(shape)
    step = max(1, int(eye_dist / 24))
    xs = np.arange(x0, max(x1, x0 + 1), step, dtype=np.float64)
    ys = np.arange(y0, max(y1, y0 + 1), step, dtype=np.float64)
    gx, gy = np.meshgrid(xs, ys)
    return np.vstack([np.stack([gx.ravel(), gy.ravel()], axis=1), extra])


def safe_field(xy: np.ndarray, disp: np.ndarray, names: Sequence[str], pinned: np.ndarray,
               shape: Sequence[int], eye_dist: float, *, strict: bool = False,
               fade: float = WarpParams.fade, fade_min: float = WarpParams.fade_min,
               min_area_fraction: float = WarpParams.min_area_fraction,
               window: OutlineWindow | None = None) -> tuple[FadedField, np.ndarray]:
    """:func:`faded_field`, with the moves of an organ whose field would fold shortened.

    The backward map ``p -> p + B(p)`` folds where the determinant of its Jacobian is at or
    below ``min_area_fraction`` (or above its inverse), sampled on a grid a 24th of the eye
    distance apart and at the points. Each organ whose support holds such a place gets its
    moves scaled by the largest safe factor (bisection), until none folds; a point moved
    off the image is shortened the same way.

    Parameters
    ----------
    xy, disp, pinned, eye_dist, fade, fade_min
        As in :func:`faded_field`.
    names : sequence of str
        The points' names (their organs by :func:`organ_group`; error messages).
    shape : (H, W, ...)
    strict : bool
        Raise MeshError instead of shortening.
    min_area_fraction : float
    window : OutlineWindow, optional
        As in :func:`faded_field`.

    Returns
    -------
    field : FadedField
    keep : ndarray (N,)
        The factor of each point's move kept (1: all of it).

    Raises
    ------
    MeshError
        ``strict`` and a move folds the field or leaves the image.
    """
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    disp = np.asarray(disp, dtype=np.float64).reshape(-1, 2)
    groups = [organ_group(n) for n in names]
    garr = np.asarray(groups)
    h, w = int(shape[0]), int(shape[1])
    moved = np.hypot(*disp.T) > 1e-9
    lo_det, hi_det = float(min_area_fraction), 1.0 / max(float(min_area_fraction), 1e-12)
    tgt0 = xy + disp
    close = np.hypot(*(tgt0[:, None] - tgt0[None]).transpose(2, 0, 1)) < eye_dist / 12
    ii, jj = np.nonzero(np.triu(close, 1))
    mids = 0.5 * (tgt0[ii] + tgt0[jj])

    def trial(k):
        d = disp * k[:, None]
        f = faded_field(xy, d, groups, pinned, eye_dist, fade=fade, fade_min=fade_min,
                        window=window)
        t = xy + d
        off = np.flatnonzero(moved & ((t[:, 0] < 0) | (t[:, 0] > w - 1) | (t[:, 1] < 0)
                                      | (t[:, 1] > h - 1)))
        pts = _check_points(f, shape, eye_dist, np.vstack([t[moved], mids]))
        _, jac = f.evaluate(pts, jacobian=True)
        det = (1 + jac[:, 0, 0]) * (1 + jac[:, 1, 1]) - jac[:, 0, 1] * jac[:, 1, 0]
        bad = pts[(det <= lo_det) | (det >= hi_det)]
        return f, off, bad

    def blame(off, bad):
        gs = {groups[i] for i in off}
        if len(bad):
            for g in set(garr[moved]):
                own = np.flatnonzero(moved & (garr == g))
                t = xy[own] + disp[own] * k[own, None]
                radius = max(fade * float(np.hypot(*(disp[own] * k[own, None]).T).max()),
                             fade_min * eye_dist, 2.0)
                dd = np.hypot(*(bad[:, None, :] - t[None]).transpose(2, 0, 1))
                if (dd < radius).any():
                    gs.add(g)
        return gs

    k = np.ones(len(xy))
    f, off, bad = trial(k)
    if not off.size and not len(bad):
        return f, k
    if strict:
        if off.size:
            n = names[off[0]]
            raise MeshError(f"moving {n!r} puts it off the {w}x{h} image; use a smaller "
                            "displacement, or strict=False to shorten it", point=n)
        gs = sorted(blame(off, bad))
        first = next(n for n, g, m in zip(names, groups, moved, strict=True)
                     if g in gs and m)
        raise MeshError(f"the displacement of the {', '.join(gs)} points folds the face near "
                        f"({bad[0][0]:.0f}, {bad[0][1]:.0f}); use a smaller intensity, or "
                        "strict=False to shorten it", point=first)
    for _ in range(8):
        gs = blame(off, bad)
        if not gs:
            break
        sel = moved & np.isin(garr, sorted(gs))
        lo, hi = 0.0, 1.0
        for _ in range(10):
            mid = 0.5 * (lo + hi)
            kk = k.copy()
            kk[sel] *= mid
            _, o2, b2 = trial(kk)
            if (o2.size or len(b2)) and blame(o2, b2) & gs:
                hi = mid
            else:
                lo = mid
        k[sel] *= lo
        f, off, bad = trial(k)
        if not off.size and not len(bad):
            return f, k
    if off.size or len(bad):
        k[:] = 0.0
        f, _, _ = trial(k)
    return f, k


def point_arrays(points: Mapping[str, Sequence[float]], disp: Mapping[str, Sequence[float]],
                 located: Sequence[str]) -> tuple[list[str], np.ndarray, np.ndarray,
                                                  np.ndarray]:
    """(names, xy, disp, pinned) of a point set for :func:`safe_field`: every point; the
    located ones and the moved ones pinned."""
    names = list(points)
    xy = np.array([points[n] for n in names], dtype=np.float64).reshape(-1, 2)
    d = np.array([disp.get(n, (0.0, 0.0)) for n in names], dtype=np.float64).reshape(-1, 2)
    loc = set(located)
    pinned = np.array([(n in loc) or bool(np.any(d[i])) for i, n in enumerate(names)])
    return names, xy, d, pinned
