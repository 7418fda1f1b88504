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

import cv2
import numpy as np

from facegen.errors import MeshError
from facegen.params import WarpParams

__all__ = ["FadedField", "OutlineWindow", "achieved", "faded_field", "grid_determinants",
           "grid_values", "keys_weights", "organ_group", "pixel_map", "point_arrays",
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

    def evaluate(self, xy: np.ndarray, *, jacobian: bool = False,
                 window_values: tuple[np.ndarray, np.ndarray] | None = None
                 ) -> tuple[np.ndarray, np.ndarray | None]:
        """``B`` at ``(N, 2)`` points and, when asked, its Jacobian ``(N, 2, 2)``;
        ``window_values``: the window's :meth:`OutlineWindow.evaluate` at ``xy`` when the
        caller has it (the fold test asks many fields at the same points)."""
        xy = np.ascontiguousarray(np.asarray(xy, dtype=np.float64).reshape(-1, 2))
        out = np.zeros_like(xy)
        jac = np.zeros((len(xy), 2, 2)) if jacobian else None
        kern = _compiled()
        if kern is not None and len(self.centres) and len(xy):
            kern(xy, np.ascontiguousarray(self.centres, dtype=np.float64),
                 np.ascontiguousarray(self.radii, dtype=np.float64),
                 np.ascontiguousarray(self.coef, dtype=np.float64), out,
                 jac if jac is not None else np.zeros((0, 2, 2)), jac is not None)
        for k in range(len(self.centres) if kern is None else 0):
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
            if jac is not None:
                m, gm = window_values if window_values is not None \
                    else self.window.evaluate(xy)
                jac = m[:, None, None] * jac + out[:, :, None] * gm[:, None, :]
            else:
                m = window_values[0] if window_values is not None else self.window.value(xy)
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
    widen : float
        From 0.3 half heights below the centre up to 0.1 above it the half widths grow
        smoothly by this share (the temples beside the brow ends).
    """

    centre: np.ndarray
    half_width: tuple[float, float]
    half_height: float
    u: np.ndarray
    v: np.ndarray
    exponent: float
    inner: float
    outer: float
    widen: float = 0.3

    def radius(self, xy: np.ndarray) -> np.ndarray:
        d = np.asarray(xy, dtype=np.float64).reshape(-1, 2) - self.centre
        du, dv = d @ self.u, d @ self.v
        # from below the eye line up the window widens smoothly by ``widen`` (the temples
        # beside the brow ends, which the contour's half widths reach)
        s = 1.0 + self.widen * smootherstep((0.3 * self.half_height - dv)
                                            / (0.4 * self.half_height))
        x = np.abs(du) / (np.where(du < 0, self.half_width[0], self.half_width[1]) * s)
        y = np.maximum(dv, 0.0) / self.half_height
        p = self.exponent
        return (x ** p + y ** p) ** (1 / p)

    def value(self, xy: np.ndarray) -> np.ndarray:
        """The window at ``(N, 2)`` points (what :meth:`evaluate` gives first)."""
        span = max(self.outer - self.inner, 1e-9)
        kern = _compiled_window()
        if kern is not None:
            q = np.ascontiguousarray(np.asarray(xy, dtype=np.float64).reshape(-1, 2))
            out = np.empty(len(q))
            kern(q, float(self.centre[0]), float(self.centre[1]), float(self.half_width[0]),
                 float(self.half_width[1]), float(self.half_height), float(self.u[0]),
                 float(self.u[1]), float(self.v[0]), float(self.v[1]), float(self.exponent),
                 float(self.inner), span, float(self.widen), out)
            return out
        return 1.0 - smootherstep((self.radius(xy) - self.inner) / span)

    def evaluate(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The window at ``(N, 2)`` points and its gradient ``(N, 2)`` (central
        differences, a hundredth of a pixel)."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        h = 0.01
        kern = _compiled_window_grad()
        if kern is not None:
            q = np.ascontiguousarray(xy)
            val, grad = np.empty(len(q)), np.empty((len(q), 2))
            kern(q, float(self.centre[0]), float(self.centre[1]), float(self.half_width[0]),
                 float(self.half_width[1]), float(self.half_height), float(self.u[0]),
                 float(self.u[1]), float(self.v[0]), float(self.v[1]), float(self.exponent),
                 float(self.inner), max(self.outer - self.inner, 1e-9), float(self.widen),
                 float(self.outer), h, val, grad)
            return val, grad
        ex, ey = np.array([h, 0.0]), np.array([0.0, h])
        # the five stencils in one call (the same numbers as five calls)
        v = self.value(np.vstack([xy, xy + ex, xy - ex, xy + ey, xy - ey])).reshape(5, -1)
        g = np.stack([(v[1] - v[2]) / (2 * h), (v[3] - v[4]) / (2 * h)], axis=1)
        return v[0], g

    def box(self) -> tuple[int, int, int, int]:
        """(x0, y0, x1, y1) bounding the window's lower part and its sides (unbounded
        upwards: very large)."""
        big = 1e7
        c, u, v = self.centre, self.u, self.v
        wide = self.outer * (1 + self.widen)
        corners = [c + s * a * wide * u + t * v
                   for s, a in ((-1, self.half_width[0]), (1, self.half_width[1]))
                   for t in (-big, self.outer * self.half_height)]
        q = np.array(corners)
        return (int(np.floor(q[:, 0].min())), int(np.floor(q[:, 1].min())),
                int(np.ceil(q[:, 0].max())) + 1, int(np.ceil(q[:, 1].max())) + 1)


def _eval_kernel(xy, centres, radii, coef, out, jac, want_jac):  # pragma: no cover (numba)
    """The sum of :meth:`FadedField.evaluate` (and its Jacobian), one point at a time."""
    rad2 = radii * radii
    inv = 1.0 / radii
    for i in range(xy.shape[0]):
        px, py = xy[i, 0], xy[i, 1]
        for k in range(centres.shape[0]):
            rk = radii[k]
            dx, dy = px - centres[k, 0], py - centres[k, 1]
            d2 = dx * dx + dy * dy
            if d2 >= rad2[k]:
                continue
            r = d2 ** 0.5 * inv[k]
            q = 1.0 - r
            q3 = q * q * q
            phi = q3 * q * (4.0 * r + 1.0)
            out[i, 0] += phi * coef[k, 0]
            out[i, 1] += phi * coef[k, 1]
            if want_jac:
                g = -20.0 * q3 / (rk * rk)
                gx, gy = g * dx, g * dy
                jac[i, 0, 0] += coef[k, 0] * gx
                jac[i, 0, 1] += coef[k, 0] * gy
                jac[i, 1, 0] += coef[k, 1] * gx
                jac[i, 1, 1] += coef[k, 1] * gy


def _window_kernel(xy, cx, cy, hw0, hw1, hh, u0, u1, v0, v1, p, inner, span, widen,
                   out):  # pragma: no cover (numba)
    """:meth:`OutlineWindow.value`, one point at a time (the same formulas as
    :meth:`OutlineWindow.radius` and :func:`smootherstep`); the radius, a p-norm
    (``p >= 1``) between ``max(x, y)`` and ``x + y``, is not computed where those bounds
    already put the point off the band (the window is exactly 1 or 0 there)."""
    for i in range(xy.shape[0]):
        dx, dy = xy[i, 0] - cx, xy[i, 1] - cy
        du = dx * u0 + dy * u1
        dv = dx * v0 + dy * v1
        t = (0.3 * hh - dv) / (0.4 * hh)
        t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
        sc = 1.0 + widen * (t * t * t * (t * (6 * t - 15) + 10))
        x = abs(du) / ((hw0 if du < 0 else hw1) * sc)
        y = (dv if dv > 0.0 else 0.0) / hh
        if p >= 1.0:
            if x + y < inner - 1e-9:
                out[i] = 1.0
                continue
            if (x if x > y else y) > inner + span + 1e-9:
                out[i] = 0.0
                continue
        r = (x ** p + y ** p) ** (1 / p)
        t = (r - inner) / span
        t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
        out[i] = 1.0 - t * t * t * (t * (6 * t - 15) + 10)


def _window_grad_kernel(xy, cx, cy, hw0, hw1, hh, u0, u1, v0, v1, p, inner, span, widen,
                        outer, h, out, grad):  # pragma: no cover (numba)
    """:meth:`OutlineWindow.evaluate`: the window and its central differences, the same
    numbers; the four shifted stencils are computed only where they can differ from the
    centre's flat 1 or 0. Off the band by more than the radius can change over ``h`` pixels
    (``r`` is a p-norm, ``p >= 1``, of coordinates whose slopes are bounded by the half
    widths and heights), every stencil is flat there and the differences are exactly 0."""
    hmin = hw0 if hw0 < hw1 else hw1
    hmin = hmin if hmin < hh else hh
    vals = np.empty(5)
    for i in range(xy.shape[0]):
        x0, y0 = xy[i, 0], xy[i, 1]
        for s in range(5):
            px = x0 + h if s == 1 else (x0 - h if s == 2 else x0)
            py = y0 + h if s == 3 else (y0 - h if s == 4 else y0)
            dx, dy = px - cx, py - cy
            du = dx * u0 + dy * u1
            dv = dx * v0 + dy * v1
            t = (0.3 * hh - dv) / (0.4 * hh)
            t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
            sc = 1.0 + widen * (t * t * t * (t * (6 * t - 15) + 10))
            x = abs(du) / ((hw0 if du < 0 else hw1) * sc)
            y = (dv if dv > 0.0 else 0.0) / hh
            if s == 0 and p >= 1.0:
                # how far r can move over h: |dx| <= h (1 / hw + x widen 1.875 / (0.4 hh)),
                # |dy| <= h / hh, |dr| <= |dx| + |dy|; doubled. max(x, y) <= r <= x + y
                reach = 2.0 * h * (1.0 / hmin + 1.0 / hh + x * widen * 4.6875 / hh) + 1e-12
                if x + y + reach < inner:
                    vals[0] = 1.0
                    break
                if (x if x > y else y) - reach > outer:
                    vals[0] = 0.0
                    break
            r = (x ** p + y ** p) ** (1 / p)
            t = (r - inner) / span
            t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
            vals[s] = 1.0 - t * t * t * (t * (6 * t - 15) + 10)
            if s == 0 and p >= 1.0 and (r + reach < inner or r - reach > outer):
                break
        out[i] = vals[0]
        if s == 0:
            grad[i, 0] = 0.0
            grad[i, 1] = 0.0
        else:
            grad[i, 0] = (vals[1] - vals[2]) / (2 * h)
            grad[i, 1] = (vals[3] - vals[4]) / (2 * h)


_JITTED: dict = {}


def _jit(kernel):
    """``kernel`` compiled by numba on first use, once (None without numba: the numpy forms
    give the same numbers up to rounding)."""
    if kernel not in _JITTED:
        try:
            import numba
        except ImportError:
            _JITTED[kernel] = None
            return None
        try:
            _JITTED[kernel] = numba.njit(cache=True, nogil=True)(kernel)
        except RuntimeError:            # no writable cache folder
            _JITTED[kernel] = numba.njit(cache=False, nogil=True)(kernel)
    return _JITTED[kernel]


def _compiled_window():
    """:func:`_window_kernel` compiled (or None)."""
    return _jit(_window_kernel)


def _compiled_window_grad():
    """:func:`_window_grad_kernel` compiled (or None)."""
    return _jit(_window_grad_kernel)


def _compiled():
    """:func:`_eval_kernel` compiled (or None; the numpy loop of :meth:`FadedField.evaluate`
    gives the same numbers up to rounding)."""
    return _jit(_eval_kernel)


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
    kern = _compiled_fit()
    if kern is not None and levels:
        n = len(xy)
        own_all = np.array([own for _, _, own in levels], dtype=np.bool_).reshape(-1, n)
        rad = np.array([r for r, _, _ in levels], dtype=np.float64)
        cen, rr, cc = np.empty((len(levels) * n, 2)), np.empty(len(levels) * n), \
            np.empty((len(levels) * n, 2))
        try:
            k = kern(np.ascontiguousarray(tgt), np.ascontiguousarray(want), pinned, rad,
                     own_all, float(merge), float(ridge), cen, rr, cc)
        except np.linalg.LinAlgError:
            k = -1                          # a singular level: numpy's least squares below
        if k >= 0:
            return FadedField(cen[:k].copy(), rr[:k].copy(), cc[:k].copy(), window)
    cs, rs, cf = [], [], []
    field = FadedField(np.zeros((0, 2)), np.zeros(0), np.zeros((0, 2)), window)
    for radius, _, own in levels:
        near = (np.hypot(*(tgt[:, None] - tgt[own][None]).transpose(2, 0, 1))
                < radius).any(axis=1)
        use = own | (near & pinned)
        idx = np.flatnonzero(use)
        have = dataclasses.replace(field, window=None)(tgt[idx])
        # own points: what they still lack; the others: held (no change from this level)
        res = np.where(own[idx][:, None], want[idx] - have, 0.0)
        # merge points that coincide
        pd = np.hypot(*(tgt[idx][:, None] - tgt[idx][None]).transpose(2, 0, 1))
        keep_j: list[int] = []
        rows: list[list[int]] = []
        if not np.triu(pd < merge, 1).any():
            keep_j, rows = list(range(len(idx))), [[j] for j in range(len(idx))]
        else:
            for j in range(len(idx)):
                hit = np.flatnonzero(pd[j, keep_j] < merge) if keep_j else ()
                if len(hit):
                    rows[int(hit[0])].append(j)
                else:
                    keep_j.append(j)
                    rows.append([j])
        keep = idx[keep_j]
        c = tgt[keep]
        r = res[[rr[0] for rr in rows]]
        for kk, rr in enumerate(rows):
            if len(rr) > 1:
                r[kk] = res[rr].mean(axis=0)
        coef = _fit_level(c, r, radius, ridge)
        cs.append(c)
        rs.append(np.full(len(c), radius))
        cf.append(coef)
        field = FadedField(np.vstack(cs), np.concatenate(rs), np.vstack(cf), window)
    return field


def _fit_kernel(tgt, want, pinned, level_radius, level_own, merge, ridge, centres, radii,
                coef):  # pragma: no cover (numba)
    """:func:`faded_field`'s levels (the same steps as its numpy loop): at each, the points it
    fits (its organ's, and every pinned point within its radius of them), what the field
    fitted so far lacks there, coinciding points merged (their residuals averaged), and the
    coefficients of its radial functions; written into ``centres``, ``radii``, ``coef``.
    Returns how many were written."""
    n = tgt.shape[0]
    k = 0
    idx = np.empty(n, np.int64)
    res = np.empty((n, 2))
    group = np.empty(n, np.int64)
    count = np.empty(n, np.int64)
    for lv in range(level_radius.shape[0]):
        rad = level_radius[lv]
        m = 0
        for i in range(n):
            use = level_own[lv, i]
            if not use and pinned[i]:
                for j in range(n):
                    if level_own[lv, j] and np.hypot(tgt[i, 0] - tgt[j, 0],
                                                     tgt[i, 1] - tgt[j, 1]) < rad:
                        use = True
                        break
            if use:
                idx[m] = i
                m += 1
        # what the levels so far give at each (without the window), and the residual
        for a in range(m):
            i = idx[a]
            hx = 0.0
            hy = 0.0
            for q in range(k):
                dx, dy = tgt[i, 0] - centres[q, 0], tgt[i, 1] - centres[q, 1]
                d2 = dx * dx + dy * dy
                if d2 >= radii[q] * radii[q]:
                    continue
                r = d2 ** 0.5 * (1.0 / radii[q])
                s = 1.0 - r
                phi = s * s * s * s * (4.0 * r + 1.0)
                hx += phi * coef[q, 0]
                hy += phi * coef[q, 1]
            if level_own[lv, i]:
                res[a, 0] = want[i, 0] - hx
                res[a, 1] = want[i, 1] - hy
            else:
                res[a, 0] = 0.0
                res[a, 1] = 0.0
        # merge the points that coincide: each joins the first kept one within ``merge``
        nk = 0
        for a in range(m):
            hit = -1
            for b in range(nk):
                i, j = idx[a], idx[group[b]]
                if np.hypot(tgt[i, 0] - tgt[j, 0], tgt[i, 1] - tgt[j, 1]) < merge:
                    hit = b
                    break
            if hit < 0:
                group[nk] = a
                count[nk] = 1
                centres[k + nk, 0] = tgt[idx[a], 0]
                centres[k + nk, 1] = tgt[idx[a], 1]
                coef[k + nk, 0] = res[a, 0]
                coef[k + nk, 1] = res[a, 1]
                nk += 1
            else:
                count[hit] += 1
                coef[k + hit, 0] += res[a, 0]
                coef[k + hit, 1] += res[a, 1]
        phi_m = np.empty((nk, nk))
        rhs = np.empty((nk, 2))
        for a in range(nk):
            rhs[a, 0] = coef[k + a, 0] / count[a]
            rhs[a, 1] = coef[k + a, 1] / count[a]
            for b in range(nk):
                r = np.hypot(centres[k + a, 0] - centres[k + b, 0],
                             centres[k + a, 1] - centres[k + b, 1]) / rad
                s = 1.0 - r if r < 1.0 else 0.0
                phi_m[a, b] = s ** 4 * (4.0 * r + 1.0) + (ridge if a == b else 0.0)
        sol = np.linalg.solve(phi_m, rhs)
        for a in range(nk):
            coef[k + a, 0] = sol[a, 0]
            coef[k + a, 1] = sol[a, 1]
            radii[k + a] = rad
        k += nk
    return k


def _compiled_fit():
    """:func:`_fit_kernel` compiled (or None: :func:`faded_field`'s numpy loop, the same
    numbers up to rounding)."""
    return _jit(_fit_kernel)


def _check_axes(box: tuple[int, int, int, int], eye_dist: float
                ) -> tuple[np.ndarray, np.ndarray]:
    """Where the fold test samples the field besides the points: the nodes of the image's
    lattice a 12th of the eye distance apart (multiples of that step, whatever the box) in
    ``box`` (x0, y0, x1, y1), as their columns and rows."""
    x0, y0, x1, y1 = box
    step = max(1, int(eye_dist / 12))
    xs = np.arange(-(-x0 // step) * step, max(x1, x0 + 1), step, dtype=np.float64)
    ys = np.arange(-(-y0 // step) * step, max(y1, y0 + 1), step, dtype=np.float64)
    return xs, ys


def _grid_sum_kernel(xs, ys, centres, radii, coef, want_jac,
                     acc):  # pragma: no cover (numba)
    """The sum of :func:`_eval_kernel` (and its Jacobian when ``want_jac``) on the nodes of
    the sorted axes ``xs`` x ``ys``, added into ``acc`` (``(len(ys) * len(xs), 6)``, row by
    row: ``bx, by, dbx/dx, dbx/dy, dby/dx, dby/dy``): each radial function visits only the
    nodes of its own support's box, the sum at each node in the functions' order (the same
    numbers as the point-by-point kernel)."""
    nx = xs.shape[0]
    for k in range(centres.shape[0]):
        rk = radii[k]
        rad2 = rk * rk
        inv = 1.0 / rk
        cx, cy = centres[k, 0], centres[k, 1]
        i0 = np.searchsorted(xs, cx - rk)
        i1 = np.searchsorted(xs, cx + rk, side="right")
        j0 = np.searchsorted(ys, cy - rk)
        j1 = np.searchsorted(ys, cy + rk, side="right")
        c0, c1 = coef[k, 0], coef[k, 1]
        for j in range(j0, j1):
            dy = ys[j] - cy
            for i in range(i0, i1):
                dx = xs[i] - cx
                d2 = dx * dx + dy * dy
                if d2 >= rad2:
                    continue
                r = d2 ** 0.5 * inv
                q = 1.0 - r
                q3 = q * q * q
                phi = q3 * q * (4.0 * r + 1.0)
                a = acc[j * nx + i]
                a[0] += phi * c0
                a[1] += phi * c1
                if want_jac:
                    g = -20.0 * q3 / (rk * rk)
                    gx, gy = g * dx, g * dy
                    a[2] += c0 * gx
                    a[3] += c0 * gy
                    a[4] += c1 * gx
                    a[5] += c1 * gy


def _grid_sums(field: FadedField, xs: np.ndarray, ys: np.ndarray, jacobian: bool
               ) -> np.ndarray | None:
    """:func:`_grid_sum_kernel`'s sums without the window (None without numba)."""
    kern = _compiled_grid_sum()
    if kern is None:
        return None
    acc = np.zeros((len(xs) * len(ys), 6))
    if len(field.centres):
        kern(np.ascontiguousarray(xs, dtype=np.float64),
             np.ascontiguousarray(ys, dtype=np.float64),
             np.ascontiguousarray(field.centres, dtype=np.float64),
             np.ascontiguousarray(field.radii, dtype=np.float64),
             np.ascontiguousarray(field.coef, dtype=np.float64), bool(jacobian), acc)
    return acc


#: Where the fold test looks closer: check nodes whose area ratio ``det(I + J)`` is below
#: this (or above its inverse) have the cells round them sampled again
#: :data:`FINE_CHECK_DIVISIONS` times finer. A fold smaller than the check grid (a 12th of
#: the eye distance: 20 px on a 1280x1600 portrait) hides between its nodes, which see
#: the compression round it but not the fold: on the dev faces, angry's accepted fields
#: folded over 8-112 px on 9 of 12 faces when only the coarse nodes were looked at.
FINE_CHECK_BELOW = 0.3
FINE_CHECK_DIVISIONS = 4


def _fine_folds(field: FadedField, xs: np.ndarray, ys: np.ndarray, det: np.ndarray,
                lo_det: float, hi_det: float, shape: tuple[int, int]) -> np.ndarray:
    """The places between the check nodes ``xs`` x ``ys`` (their determinants ``det``, row by
    row) where the field folds: the nodes of a lattice :data:`FINE_CHECK_DIVISIONS` times
    finer, over the cells round each patch of nodes whose determinant is below
    :data:`FINE_CHECK_BELOW` or above its inverse (but none of them folds: that fold is
    found), whose determinant is at or below ``lo_det`` or at or above ``hi_det``; (0, 2)
    when there are none."""
    near = (det < FINE_CHECK_BELOW) | (det > 1.0 / FINE_CHECK_BELOW)
    if not near.any() or len(xs) < 2 or len(ys) < 2:
        return np.zeros((0, 2))
    step = float(xs[1] - xs[0])
    fine = max(1.0, step / FINE_CHECK_DIVISIONS)
    h, w = shape
    # one finer lattice per patch of such nodes (8-connected), over the cells round it
    n, labels, stats, _ = cv2.connectedComponentsWithStats(
        near.reshape(len(ys), len(xs)).astype(np.uint8), connectivity=8)
    folds = ((det <= lo_det) | (det >= hi_det)).reshape(len(ys), len(xs))
    # (a patch where a node folds already is a fold found: no closer look)
    found = set(np.unique(labels[folds]).tolist())
    out = []
    for c in range(1, n):
        if c in found:
            continue
        cx, cy, cw, ch = (int(v) for v in stats[c, :4])
        x0 = max(float(xs[max(cx - 1, 0)]), 0.0)
        x1 = min(float(xs[min(cx + cw, len(xs) - 1)]), w - 1.0)
        y0 = max(float(ys[max(cy - 1, 0)]), 0.0)
        y1 = min(float(ys[min(cy + ch, len(ys) - 1)]), h - 1.0)
        fx = np.arange(x0, x1 + 0.5 * fine, fine)
        fy = np.arange(y0, y1 + 0.5 * fine, fine)
        fdet = grid_determinants(field, fx, fy)
        out.append(_nodes(fx, fy)[(fdet <= lo_det) | (fdet >= hi_det)])
    return np.vstack(out) if out else np.zeros((0, 2))


def _nodes(xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """The nodes of the axes ``xs`` x ``ys``, ``(N, 2)`` row by row."""
    gx, gy = np.meshgrid(np.asarray(xs, dtype=np.float64), np.asarray(ys, dtype=np.float64))
    return np.stack([gx.ravel(), gy.ravel()], axis=1)


def grid_values(field: FadedField, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """``B`` at the nodes of the sorted axes ``xs`` x ``ys`` (row by row), the same numbers as
    ``field(nodes)``; compiled, each radial function visits only the nodes of its own
    support."""
    acc = _grid_sums(field, xs, ys, False)
    if acc is None:
        return field(_nodes(xs, ys))
    out = acc[:, :2]
    if field.window is not None:
        out = out * field.window.value(_nodes(xs, ys))[:, None]
    return out


def grid_determinants(field: FadedField, xs: np.ndarray, ys: np.ndarray,
                      window_values: tuple[np.ndarray, np.ndarray] | None = None
                      ) -> np.ndarray:
    """``det(I + J)`` of the backward map ``p -> p + B(p)`` at the nodes of the sorted axes
    ``xs`` x ``ys`` (row by row): where it is at or below 0 the map folds. The same numbers
    as ``FadedField.evaluate(..., jacobian=True)`` there; compiled, each radial function
    visits only the nodes of its own support. ``window_values``: the window's
    :meth:`OutlineWindow.evaluate` at the nodes, when the caller has it."""
    if field.window is not None and window_values is None:
        window_values = field.window.evaluate(_nodes(xs, ys))
    acc = _grid_sums(field, xs, ys, True)
    if acc is None:
        jac = field.evaluate(_nodes(xs, ys), jacobian=True, window_values=window_values)[1]
        j00, j01, j10, j11 = jac[:, 0, 0], jac[:, 0, 1], jac[:, 1, 0], jac[:, 1, 1]
    elif window_values is None:
        j00, j01, j10, j11 = acc[:, 2], acc[:, 3], acc[:, 4], acc[:, 5]
    else:
        # the window's product rule, as FadedField.evaluate
        m, gm = window_values
        j00 = m * acc[:, 2] + acc[:, 0] * gm[:, 0]
        j01 = m * acc[:, 3] + acc[:, 0] * gm[:, 1]
        j10 = m * acc[:, 4] + acc[:, 1] * gm[:, 0]
        j11 = m * acc[:, 5] + acc[:, 1] * gm[:, 1]
    return (1 + j00) * (1 + j11) - j01 * j10


def _compiled_grid_sum():
    """:func:`_grid_sum_kernel` compiled (or None)."""
    return _jit(_grid_sum_kernel)


def safe_field(xy: np.ndarray, disp: np.ndarray, names: Sequence[str], pinned: np.ndarray,
               shape: Sequence[int], eye_dist: float, *, strict: bool = False,
               fade: float = WarpParams.fade, fade_min: float = WarpParams.fade_min,
               min_area_fraction: float = WarpParams.min_area_fraction,
               window: OutlineWindow | None = None, symmetric: bool = True
               ) -> tuple[FadedField, np.ndarray]:
    """:func:`faded_field`, with the moves of an organ whose field would fold shortened.

    The backward map ``p -> p + B(p)`` folds where the determinant of its Jacobian is at or
    below ``min_area_fraction`` (or above its inverse), sampled on a grid a 12th of the eye
    distance apart (over the box the full moves' supports can reach) and at the points.
    Each organ whose support holds such a place gets its moves scaled by the largest safe
    factor (bisection), until none folds; a point moved off the image is shortened the
    same way.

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
    symmetric : bool
        Shorten a point's mirror image (``brow_r_top`` for ``brow_l_top``) with it when both
        move by about the same length (within a quarter), as a symmetric preset moves them:
        one brow lowered and the other not reads as a sneer, not as the expression.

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
    h, w = int(shape[0]), int(shape[1])
    moved = np.hypot(*disp.T) > 1e-9
    lo_det, hi_det = float(min_area_fraction), 1.0 / max(float(min_area_fraction), 1e-12)
    tgt0 = xy + disp
    close = np.hypot(*(tgt0[:, None] - tgt0[None]).transpose(2, 0, 1)) < eye_dist / 12
    ii, jj = np.nonzero(np.triu(close, 1))
    mids = 0.5 * (tgt0[ii] + tgt0[jj])
    # one grid for every trial: the box any shortened field can reach (each radial
    # function sits on a point's target, between its source and its full target, with at
    # most its organ's full radius), and the window there computed once
    length = np.hypot(*disp.T)
    rmax = max([fade * float(length[moved & (np.asarray(groups) == g)].max())
                for g in set(np.asarray(groups)[moved].tolist())] + [fade_min * eye_dist, 2.0])
    # (a pinned point gets a function only within a radius of a moved point's target, which
    # lies on the segment from its source to its full target)
    a, b = xy[moved], tgt0[moved]
    ab = b - a
    t = np.clip(np.einsum("nmk,mk->nm", xy[:, None] - a[None], ab)
                / np.maximum((ab * ab).sum(axis=1), 1e-12)[None], 0.0, 1.0)
    seg = np.hypot(*(xy[:, None] - (a[None] + t[..., None] * ab[None])).transpose(2, 0, 1))
    reach = moved | (pinned & (seg < rmax).any(axis=1)) if moved.any() else moved
    hull = FadedField(np.vstack([xy[reach], tgt0[reach]]), np.full(2 * int(reach.sum()), rmax),
                      np.ones((2 * int(reach.sum()), 2)), window)
    if moved.any():
        xs, ys = _check_axes(hull.box(shape), eye_dist)
    else:
        xs, ys = np.zeros(0), np.zeros(0)
    grid = _nodes(xs, ys)
    grid_window = window.evaluate(grid) if window is not None and len(grid) else None
    tried: dict[bytes, tuple] = {}

    def trial(k):
        key = k.tobytes()
        if key in tried:
            return tried[key]
        d = disp * k[:, None]
        f = faded_field(xy, d, groups, pinned, eye_dist, fade=fade, fade_min=fade_min,
                        window=window)
        t = xy + d
        off = np.flatnonzero(moved & ((t[:, 0] < 0) | (t[:, 0] > w - 1) | (t[:, 1] < 0)
                                      | (t[:, 1] > h - 1)))
        extra = np.vstack([t[moved], mids])
        pts = np.vstack([grid, extra])
        jac = f.evaluate(extra, jacobian=True)[1]
        det = np.concatenate([grid_determinants(f, xs, ys, grid_window),
                              (1 + jac[:, 0, 0]) * (1 + jac[:, 1, 1])
                              - jac[:, 0, 1] * jac[:, 1, 0]])
        bad = pts[(det <= lo_det) | (det >= hi_det)]
        if len(grid):
            fine = _fine_folds(f, xs, ys, det[:len(grid)], lo_det, hi_det, (h, w))
            if len(fine):
                bad = np.vstack([bad, fine])
        tried[key] = (f, off, bad)
        return tried[key]

    def blame(off, bad, k):
        """The moved points to shorten: those off the image, and for each place that folds
        the moved points nearest it (within 1.5 times the nearest one's distance plus a
        tenth of the eye distance)."""
        who = set(int(i) for i in off)
        if len(bad):
            mi = np.flatnonzero(moved)
            t = xy[mi] + disp[mi] * k[mi, None]
            dd = np.hypot(*(bad[:, None, :] - t[None]).transpose(2, 0, 1))
            lim = 1.5 * dd.min(axis=1, keepdims=True) + eye_dist / 10
            who.update(int(i) for i in mi[(dd <= lim).any(axis=0)])
        return who

    k = np.ones(len(xy))
    f, off, bad = trial(k)
    if not off.size and not len(bad):
        return f, k
    if strict:
        if off.size:
            n = names[off[0]]
            raise MeshError(f"moving {n!r} puts it off the {w}x{h} image; use a smaller "
                            "displacement, or strict=False to shorten it", point=n)
        who = sorted(blame(off, bad, k))
        n = names[who[0]] if who else names[int(np.flatnonzero(moved)[0])]
        raise MeshError(f"moving {', '.join(names[i] for i in who[:4])} folds the face near "
                        f"({bad[0][0]:.0f}, {bad[0][1]:.0f}); use a smaller intensity, or "
                        "strict=False to shorten it", point=n)
    garr = np.asarray(groups)
    twin = _mirror_pairs(names, disp) if symmetric else {}
    for _ in range(8):
        who = blame(off, bad, k)
        if not who:
            break
        who |= {twin[i] for i in who if i in twin}
        # the blamed points first; when less than half of their moves is safe, every moved
        # point of their organs together: holding a brow's head while its middle and its
        # upper point go down kinks the brow (and when no share of the blamed moves is safe,
        # shortening only some points of an organ folds it between them and the others)
        organs = set(garr[sorted(who)].tolist())
        whole = {int(i) for i in np.flatnonzero(moved & np.isin(garr, list(organs)))}

        def safe_share(cand):
            sel = np.zeros(len(xy), bool)
            sel[sorted(cand)] = True
            lo, hi = 0.0, 1.0
            for _ in range(7):
                mid = 0.5 * (lo + hi)
                kk = k.copy()
                kk[sel] *= mid
                _, o2, b2 = trial(kk)
                if (o2.size or len(b2)) and blame(o2, b2, kk) & cand:
                    hi = mid
                else:
                    lo = mid
            return sel, lo

        sel, lo = safe_share(who)
        if lo < 0.5 and whole != who:
            sel_w, lo_w = safe_share(whole)
            if lo_w > 0 or lo == 0:
                sel, lo = sel_w, lo_w
        k[sel] *= lo
        f, off, bad = trial(k)
        if not off.size and not len(bad):
            return f, k
    if off.size or len(bad):
        k[:] = 0.0
        f, _, _ = trial(k)
    return f, k


def _mirror_pairs(names: Sequence[str], disp: np.ndarray) -> dict[int, int]:
    """index -> index of its mirror image (``_r_`` for ``_l_``), for the moved pairs whose
    moves are of about the same length."""
    where = {n: i for i, n in enumerate(names)}
    length = np.hypot(disp[:, 0], disp[:, 1])
    out = {}
    for n, i in where.items():
        for a, b in (("_r_", "_l_"), ("_l_", "_r_")):
            if a in f"{n}_":
                j = where.get(f"{n}_".replace(a, b, 1)[:-1])
                if (j is not None and length[i] > 1e-9 and length[j] > 1e-9
                        and abs(length[i] - length[j]) <= 0.25 * max(length[i], length[j])):
                    out[i] = j
    return out


def achieved(field: FadedField, xy: np.ndarray, targets: np.ndarray, *, steps: int = 6
             ) -> np.ndarray:
    """Where the backward field really takes each source point: the ``t`` with
    ``t + B(t) = xy`` (Newton's method from ``targets``). Differs from the targets where the
    outline window or the merging of close points keeps the field from reaching them."""
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    t = np.asarray(targets, dtype=np.float64).reshape(-1, 2).copy()
    for _ in range(steps):
        b, jac = field.evaluate(t, jacobian=True)
        r = t + b - xy
        a = jac + np.eye(2)[None]
        det = a[:, 0, 0] * a[:, 1, 1] - a[:, 0, 1] * a[:, 1, 0]
        ok = np.abs(det) > 1e-6
        step = np.zeros_like(r)
        step[ok, 0] = (a[ok, 1, 1] * r[ok, 0] - a[ok, 0, 1] * r[ok, 1]) / det[ok]
        step[ok, 1] = (-a[ok, 1, 0] * r[ok, 0] + a[ok, 0, 0] * r[ok, 1]) / det[ok]
        t -= step
    return t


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


def keys_weights(t: np.ndarray, a: float = -0.5) -> np.ndarray:
    """Keys' cubic convolution weights ``(..., 4)`` of the nodes -1, 0, 1, 2 at fractional
    positions ``t`` in [0, 1); ``a = -0.5`` reproduces quadratics (third-order accurate)."""
    t = np.asarray(t, dtype=np.float64)[..., None]
    u = 1.0 - t
    return np.concatenate([a * t * (t - 1) ** 2, ((a + 2) * t - (a + 3)) * t * t + 1,
                           ((a + 2) * u - (a + 3)) * u * u + 1, a * u * t * t], axis=-1)


def _map_kernel(g, step, x0, y0, x1, y1, cls, wt, centres, radii, coef, win, wimg, eps,
                flat, sx, sy):  # pragma: no cover (numba)
    """:func:`pixel_map`, a cell of the grid at a time: each pixel's ``S`` by Keys' cubic
    from the 4 x 4 nodes around its cell (``cls`` 1 or 3) or by the exact sum (2 or 4), times
    the outline window where the cell crosses its band (3: its radius, ``g[..., 2]``,
    interpolated the same way; 4, and 5 with the cubic ``S``: exact); written when it
    moves."""
    m = 0
    ncy, ncx = cls.shape
    cx, cy, hw0, hw1, hh = win[0], win[1], win[2], win[3], win[4]
    u0, u1, v0, v1, p, inner, span, widen = (win[5], win[6], win[7], win[8], win[9], win[10],
                                             win[11], win[12])
    rows = np.empty((ncx, 4, step, 3))
    rad2 = radii * radii
    inv = 1.0 / radii
    for cj in range(ncy):
        for ci in range(ncx):
            c = cls[cj, ci]
            if c == 1 or c == 3 or c == 5:
                # separably: the four node rows interpolated at each column of the cell
                for k in range(4):
                    for dx in range(step):
                        r0 = 0.0
                        r1 = 0.0
                        r2 = 0.0
                        for ll in range(4):
                            r0 += wt[dx, ll] * g[cj + k, ci + ll, 0]
                            r1 += wt[dx, ll] * g[cj + k, ci + ll, 1]
                            r2 += wt[dx, ll] * g[cj + k, ci + ll, 2]
                        rows[ci, k, dx, 0] = r0
                        rows[ci, k, dx, 1] = r1
                        rows[ci, k, dx, 2] = r2
        # the pixels row by row (the sampler reads the image in that order)
        for dy in range(step):
            y = y0 + cj * step + dy
            if y >= y1:
                break
            for ci in range(ncx):
                c = cls[cj, ci]
                if c == 0:
                    continue
                cubic = c == 1 or c == 3 or c == 5
                for dx in range(step):
                    x = x0 + ci * step + dx
                    if x >= x1:
                        break
                    b0 = 0.0
                    b1 = 0.0
                    rw = 0.0
                    if cubic:
                        for k in range(4):
                            b0 += wt[dy, k] * rows[ci, k, dx, 0]
                            b1 += wt[dy, k] * rows[ci, k, dx, 1]
                            rw += wt[dy, k] * rows[ci, k, dx, 2]
                    else:
                        for k in range(centres.shape[0]):
                            ex, ey = x - centres[k, 0], y - centres[k, 1]
                            d2 = ex * ex + ey * ey
                            if d2 >= rad2[k]:
                                continue
                            r = d2 ** 0.5 * inv[k]
                            q = 1.0 - r
                            q2 = q * q
                            phi = q2 * q2 * (4.0 * r + 1.0)
                            b0 += phi * coef[k, 0]
                            b1 += phi * coef[k, 1]
                    if c == 3:
                        # the window's radius is smooth (C2): interpolated like S
                        t = (rw - inner) / span
                        t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
                        mv = 1.0 - t * t * t * (t * (6 * t - 15) + 10)
                        b0 *= mv
                        b1 *= mv
                    elif c >= 4:
                        ex, ey = x - cx, y - cy
                        du = ex * u0 + ey * u1
                        dv = ex * v0 + ey * v1
                        t = (0.3 * hh - dv) / (0.4 * hh)
                        t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
                        sc = 1.0 + widen * (t * t * t * (t * (6 * t - 15) + 10))
                        xx = abs(du) / ((hw0 if du < 0 else hw1) * sc)
                        yy = (dv if dv > 0.0 else 0.0) / hh
                        if p == 2.5:
                            r = (xx * xx * xx ** 0.5 + yy * yy * yy ** 0.5) ** 0.4
                        else:
                            r = (xx ** p + yy ** p) ** (1 / p)
                        t = (r - inner) / span
                        t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
                        mv = 1.0 - t * t * t * (t * (6 * t - 15) + 10)
                        b0 *= mv
                        b1 *= mv
                    if abs(b0) > eps or abs(b1) > eps:
                        flat[m] = y * wimg + x
                        sx[m] = np.float32(x + b0)
                        sy[m] = np.float32(y + b1)
                        m += 1
    return m


_NUMBA_MAP = None


def _compiled_map():
    """:func:`_map_kernel` compiled by numba on first use (None without numba)."""
    global _NUMBA_MAP
    if _NUMBA_MAP is None:
        try:
            import numba
        except ImportError:
            _NUMBA_MAP = False
            return None
        try:
            _NUMBA_MAP = numba.njit(cache=True, nogil=True)(_map_kernel)
        except RuntimeError:
            _NUMBA_MAP = numba.njit(cache=False, nogil=True)(_map_kernel)
    return _NUMBA_MAP or None


def pixel_map(field: FadedField, shape: Sequence[int], *, step: int | None = None,
              tol: float = 0.04, eps: float = 1e-3, exact: bool = False
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The pixels a faded field moves and where each samples the input: ``p + B(p)``.

    ``B = window * S``: the radial sum ``S`` is evaluated on nodes ``step`` pixels apart
    and interpolated to the pixels with Keys' cubic (third order); on the cells where that
    interpolation would miss (close feature points pinned to different moves make ``S``
    steep there), and on the cells around them, ``S`` is summed exactly at every pixel.
    The check uses the nodes themselves: Keys' cubic over every other node, at the nodes
    between them, misses by about eight times what the cubic over all nodes misses (third
    order); cells whose nodes see it miss by more than ``2 tol`` are summed exactly.

    The outline window is 1 on the cells inside its inner radius and 0 beyond its outer
    one (those cells are left out); across its band its radius (smooth) is interpolated
    the same way, and evaluated exactly where that estimate, times the window's slope and
    the move, exceeds ``4 tol`` (near the centre line, where the two half widths meet).
    Pixels moved by less than ``eps`` keep their value.

    Parameters
    ----------
    field : FadedField
    shape : (H, W, ...)
    step : int, optional
        Node spacing; default a twelfth of the smallest radius, 2 to 6 pixels.
    tol : float
        The interpolation's error bound aimed at, pixels (the tests hold it to ``tol`` on
        the dev faces and the hard cases).
    eps : float
    exact : bool
        Sum the field exactly at every pixel (the reference; the form used without numba).

    Returns
    -------
    flat : int64 ndarray (P,)
        Row-major pixel indices.
    sx, sy : float32 ndarray (P,)
        Source positions.
    """
    h, w = int(shape[0]), int(shape[1])
    x0, y0, x1, y1 = field.box((h, w))
    none = (np.zeros(0, np.int64), np.zeros(0, np.float32), np.zeros(0, np.float32))
    if field.empty or x1 <= x0 or y1 <= y0:
        return none
    kern = _compiled_map()
    if exact or kern is None:
        yy, xx = np.mgrid[y0:y1, x0:x1]
        flat = (yy * w + xx).ravel().astype(np.int64)
        b = field(np.stack([xx.ravel(), yy.ravel()], axis=1).astype(np.float64))
        keep = np.abs(b).max(axis=1) > eps
        return (flat[keep], (xx.ravel()[keep] + b[keep, 0]).astype(np.float32),
                (yy.ravel()[keep] + b[keep, 1]).astype(np.float32))
    if step is None:
        step = int(np.clip(round(float(field.radii.min()) / 12), 2, 6))
    bare = dataclasses.replace(field, window=None)
    ncx, ncy = -(-(x1 - x0) // step), -(-(y1 - y0) // step)
    xs = x0 + step * np.arange(-1, ncx + 3, dtype=np.float64)
    ys = y0 + step * np.arange(-1, ncy + 3, dtype=np.float64)
    gx, gy = np.meshgrid(xs, ys)
    need = np.ones(gx.shape, bool)
    beyond = np.zeros((ncy, ncx), bool)
    if field.window is not None:
        wd = field.window
        # the window's radius at the cells' corners: inside its inner radius (by a margin)
        # the window is 1, beyond the outer one 0 (the cell is left out), between: its band
        rn = wd.radius(np.stack([gx.ravel(), gy.ravel()], axis=1)).reshape(gx.shape)
        r = rn[1:ncy + 2, 1:ncx + 2]
        corners = np.stack([r[:-1, :-1], r[:-1, 1:], r[1:, :-1], r[1:, 1:]])
        margin = 0.01 * (wd.outer - wd.inner) + 0.002
        inside = corners.max(axis=0) <= wd.inner - margin
        beyond = corners.min(axis=0) >= wd.outer + margin
        # the nodes some cell within the window needs (its 4 x 4), and three more each way
        # (the error estimate's reach)
        need[:] = False
        for k in range(4):
            for ll in range(4):
                need[k:k + ncy, ll:ll + ncx] |= ~beyond
        for _ in range(3):
            grown = need.copy()
            grown[1:] |= need[:-1]
            grown[:-1] |= need[1:]
            grown[:, 1:] |= grown[:, :-1].copy()
            grown[:, :-1] |= grown[:, 1:].copy()
            need = grown
    g = np.zeros((len(ys), len(xs), 3))
    g[need, :2] = bare(np.stack([gx[need], gy[need]], axis=1))
    if field.window is not None:
        g[..., 2] = rn
    wt = np.ascontiguousarray(keys_weights(np.arange(step) / step))      # (step, 4)
    # the 4 x 4 nodes of each cell: zero everywhere -> nothing moves there
    gs = g[..., :2]
    mag = np.abs(gs).max(axis=2)
    live = np.zeros((ncy, ncx), bool)
    for k in range(4):
        for ll in range(4):
            live |= mag[k:k + ncy, ll:ll + ncx] > 0
    # the interpolation's error estimated from the nodes themselves: Keys' cubic over every
    # other node, at the nodes in between, misses them by about 8 times what the cubic over
    # all nodes misses between them (third order); cells whose 4 x 4 nodes see more than
    # ``2 tol`` (a quarter of 8 tol: a margin of 4) there, and the cells around them, are summed
    # exactly
    half = np.array([-1.0, 9.0, 9.0, -1.0]) / 16.0
    est = np.zeros(mag.shape)
    ex = np.abs(gs[:, 3:-3:2] - sum(half[k] * gs[:, 2 * k:2 * k + g.shape[1] - 6:2]
                                    for k in range(4))).max(axis=2)
    est[:, 3:-3:2] = ex
    ey = np.abs(gs[3:-3:2] - sum(half[k] * gs[2 * k:2 * k + g.shape[0] - 6:2]
                                 for k in range(4))).max(axis=2)
    est[3:-3:2] = np.maximum(est[3:-3:2], ey)
    # the rim of nodes the estimate cannot reach: taken as missing when they carry a move
    rim = np.ones(mag.shape, bool)
    rim[3:-3, 3:-3] = False
    est[rim & (mag > 0)] = np.inf
    miss = np.zeros((ncy, ncx), bool)
    for k in range(4):
        for ll in range(4):
            miss |= est[k:k + ncy, ll:ll + ncx] > 2 * tol
    miss &= live
    grow = miss.copy()
    grow[1:] |= miss[:-1]
    grow[:-1] |= miss[1:]
    grow[:, 1:] |= grow[:, :-1].copy()
    grow[:, :-1] |= grow[:, 1:].copy()
    cls = np.where(live, np.where(grow, 2, 1), 0).astype(np.int8)
    win = np.zeros(13)
    if field.window is not None:
        cls[beyond] = 0
        cls[(cls > 0) & ~inside] += 2
        # the window's radius is only C2 where the face's half widths meet (the centre
        # line): where its interpolation, times the window's slope and the move, would
        # miss by more than ``4 tol`` (the same estimate as for S), it is evaluated exactly
        rn2 = g[..., 2]
        er = np.zeros(mag.shape)
        er[:, 3:-3:2] = np.abs(rn2[:, 3:-3:2] - sum(half[k] * rn2[:, 2 * k:2 * k + g.shape[1]
                                                                   - 6:2] for k in range(4)))
        er[3:-3:2] = np.maximum(er[3:-3:2], np.abs(
            rn2[3:-3:2] - sum(half[k] * rn2[2 * k:2 * k + g.shape[0] - 6:2] for k in range(4))))
        er = er * mag * (1.875 / max(wd.outer - wd.inner, 1e-9))
        er[rim] = np.inf
        rmiss = np.zeros((ncy, ncx), bool)
        for k in range(4):
            for ll in range(4):
                rmiss |= er[k:k + ncy, ll:ll + ncx] > 4 * tol
        cls[(cls == 3) & rmiss] = 5
        win[:] = (wd.centre[0], wd.centre[1], wd.half_width[0], wd.half_width[1],
                  wd.half_height, wd.u[0], wd.u[1], wd.v[0], wd.v[1], wd.exponent, wd.inner,
                  max(wd.outer - wd.inner, 1e-9), wd.widen)
    n = (x1 - x0) * (y1 - y0)
    flat = np.empty(n, np.int64)
    sx, sy = np.empty(n, np.float32), np.empty(n, np.float32)
    m = kern(g, int(step), int(x0), int(y0), int(x1), int(y1), cls, wt,
             np.ascontiguousarray(field.centres, dtype=np.float64),
             np.ascontiguousarray(field.radii, dtype=np.float64),
             np.ascontiguousarray(field.coef, dtype=np.float64), win, w, float(eps), flat, sx,
             sy)
    return flat[:m], sx[:m], sy[:m]
