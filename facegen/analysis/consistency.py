"""Geometric consistency of the located points (ours, the robust mode).

Each organ of section 3.1 is located on its own, so one wrong rule leaves a point that breaks
the face's proportions: an eye below the nose, a mouth corner outside the face, brows under the
eyes, a chin in the beard. This step fits a mean face shape to the points that agree with each
other and replaces those that do not (and those not found) by the shape's estimate::

    fit = fit_shape(points)                     # which points agree, the transform, residuals
    fixed, steps = consistent_points(points)    # outliers and missing points replaced

The mean shape (:data:`MEAN_SHAPE`) is a frontal adult face in units of the distance between
the outer eye corners, origin between them, y down, in the convention of the common 68-point
annotations (iBUG/dlib) that our points map to (FEATURE_POINTS.md): the rounded mean of such
points on real photos (eye width about a third of that distance, nose base at 0.55, mouth
corners at 0.77, chin at 1.4); the nose bridge points, which the 68 points lack, from the
synthetic faces' exact ones. Without a face prior, a 2-point similarity proposed from every
pair of trusted points (RANSAC, [1]_) chooses the largest set of points that agree; with one
(a frontal cascade's box), the fit starts from the shape the box predicts and stays drawn
towards it (a Gaussian prior on the map, :data:`PRIOR_SIGMA`). Iteratively reweighted least
squares with Tukey's biweight [2]_ then fits an affine map (it absorbs a long or wide face and
the foreshortening of a turned head) as long as it is one a face gives
(:func:`plausible_affine`), else a similarity. A point farther than its tolerance
(:data:`TOLERANCE`, x ``PointsParams.tolerance``) from its estimate is an outlier.

References
----------
.. [1] M. A. Fischler, R. C. Bolles, "Random sample consensus", Comm. ACM 24(6), 1981.
.. [2] P. W. Holland, R. E. Welsch, "Robust regression using iteratively reweighted
   least-squares", Comm. Statistics - Theory and Methods 6(9), 1977.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from facegen.analysis.features.mouth import locate_chin
from facegen.analysis.records import TraceStep
from facegen.deformation.mesh.build import face_meshes
from facegen.errors import MeshError
from facegen.points import CORRECTION_POINTS

__all__ = ["AFFINE_ASPECT", "AFFINE_SHEAR", "BOX_EYE_DISTANCE", "BOX_EYE_LINE", "MEAN_SHAPE",
           "PRIOR_SIGMA", "TOLERANCE", "ShapeFit", "consistency_stage", "consistent_points",
           "fit_shape", "kept_share", "make_deformable", "plausible_affine",
           "prior_transform"]

#: A frontal face in units of the outer-eye-corner distance (origin between the outer
#: corners, x to the image's right, y down); r is the subject's right (the image's left).
MEAN_SHAPE: dict[str, tuple[float, float]] = {
    "eye_r_outer": (-0.50, 0.00), "eye_l_outer": (0.50, 0.00),
    "eye_r_inner": (-0.20, 0.01), "eye_l_inner": (0.20, 0.01),
    "eye_r_top": (-0.36, -0.06), "eye_l_top": (0.36, -0.06),
    "eye_r_bottom": (-0.36, 0.03), "eye_l_bottom": (0.36, 0.03),
    "brow_r_inner": (-0.12, -0.20), "brow_l_inner": (0.12, -0.20),
    "brow_r_top": (-0.42, -0.27), "brow_l_top": (0.42, -0.27),
    "brow_r_outer": (-0.66, -0.10), "brow_l_outer": (0.66, -0.10),
    "nose_center": (0.00, 0.55), "nose_r_wing": (-0.17, 0.50), "nose_l_wing": (0.17, 0.50),
    "nose_r_bridge": (-0.07, 0.25), "nose_l_bridge": (0.07, 0.25),
    "mouth_r_corner": (-0.33, 0.77), "mouth_l_corner": (0.33, 0.77),
    "mouth_top": (0.00, 0.72), "mouth_bottom": (0.00, 0.95), "mouth_center": (0.00, 0.82),
    "mouth_r_upper": (-0.10, 0.71), "mouth_l_upper": (0.10, 0.71),
    "mouth_r_lower": (-0.10, 0.94), "mouth_l_lower": (0.10, 0.94),
    "face_bottom": (0.00, 1.40),
}

#: How far (outer-eye-corner distances) a point may lie from the fitted shape's estimate:
#: a few standard deviations of real faces' proportions, wider where faces and expressions
#: differ most (the mouth opens and smiles, the chin's length varies most).
TOLERANCE: dict[str, float] = {
    "eyes": 0.15, "brows": 0.22, "nose": 0.22, "mouth": 0.28, "face_bottom": 0.4,
}

#: Points a hypothesis is proposed from (the most reliable, spread over the face).
_TRUSTED = ("eye_r_outer", "eye_l_outer", "eye_r_inner", "eye_l_inner", "nose_center",
            "mouth_r_corner", "mouth_l_corner", "brow_r_top", "brow_l_top")


def _tolerance(name: str) -> float:
    if name == "face_bottom":
        return TOLERANCE["face_bottom"]
    for group in ("eye", "brow"):
        if name.startswith(group + "_"):
            return TOLERANCE[group + "s"]
    return TOLERANCE[name.split("_", 1)[0]]


@dataclass
class ShapeFit:
    """The mean shape fitted to a point set.

    Attributes
    ----------
    names : list of str
        The points used (present in both the set and :data:`MEAN_SHAPE`).
    inliers : list of str
        Those that agree with the fit.
    matrix : ndarray (2, 3)
        Affine map from mean-shape units to image pixels.
    scale : float
        The fitted outer-eye-corner distance, pixels.
    residual : dict str -> float
        Each point's distance from its estimate, in outer-eye-corner distances.
    """

    names: list[str]
    inliers: list[str]
    matrix: np.ndarray
    scale: float
    residual: dict[str, float]

    def estimate(self, name: str) -> tuple[float, float]:
        """The fitted shape's position of ``name`` (image pixels)."""
        c = np.array([*MEAN_SHAPE[name], 1.0])
        x, y = self.matrix @ c
        return (float(x), float(y))

    def outliers(self, tolerance: float = 1.0) -> list[str]:
        return [n for n in self.names if self.residual[n] > tolerance * _tolerance(n)]


def _similarity(c: np.ndarray, p: np.ndarray) -> np.ndarray:
    """2x3 similarity mapping the two points c[0], c[1] to p[0], p[1]."""
    dc, dp = c[1] - c[0], p[1] - p[0]
    zc, zp = complex(*dc), complex(*dp)
    if abs(zc) < 1e-9:
        return np.zeros((2, 3))
    z = zp / zc
    a, b = z.real, z.imag
    m = np.array([[a, -b, 0.0], [b, a, 0.0]])
    m[:, 2] = p[0] - m[:, :2] @ c[0]
    return m


#: The affine fits a face can give: the vertical axis's length over the horizontal one's
#: (a long face, a raised or lowered head, the foreshortening of a turned one) and the angle
#: between the two axes' images (degrees from square).
AFFINE_ASPECT = (0.7, 1.6)
AFFINE_SHEAR = 20.0


def plausible_affine(m: np.ndarray, *, aspect: tuple[float, float] = AFFINE_ASPECT,
                     shear: float = AFFINE_SHEAR) -> bool:
    """Whether the 2x3 map ``m`` from mean-shape units to pixels is one a face gives.

    An affine fit absorbs a long or wide face and a turned head, but fitted to points of
    which several are wrong in the same way (eyes, brows and mouth all found on the glasses'
    lower rim) it can flatten the face to a line; such a fit is not used.
    """
    a = np.asarray(m, np.float64)[:, :2]
    ex, ey = a[:, 0], a[:, 1]
    sx, sy = float(np.linalg.norm(ex)), float(np.linalg.norm(ey))
    if sx < 1e-9 or sy < 1e-9 or np.linalg.det(a) <= 0:
        return False
    cos = float(np.dot(ex, ey)) / (sx * sy)
    off_square = abs(90.0 - np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))
    return aspect[0] <= sy / sx <= aspect[1] and off_square <= shear


def _scale(m: np.ndarray) -> float:
    """The outer-eye-corner distance under ``m`` (pixels)."""
    return float(np.linalg.norm(m[:, :2] @ np.array([1.0, 0.0])))


#: Where the mean shape lies in a frontal cascade's face box: the outer eye corners'
#: distance in box widths, their midpoint's height in box heights (x: the box's centre).
#: Real faces (a 68-point detector's points on photos: 0.50, 0.40) more than the synthetic
#: faces, whose eyes are set wider (0.585, 0.416).
BOX_EYE_DISTANCE = 0.51
BOX_EYE_LINE = 0.41


def prior_transform(box: tuple[float, float, float, float]) -> np.ndarray:
    """The 2x3 map from mean-shape units to pixels that a frontal face box predicts."""
    x0, y0, x1, y1 = (float(v) for v in box)
    d = BOX_EYE_DISTANCE * (x1 - x0)
    return np.array([[d, 0.0, (x0 + x1) / 2.0], [0.0, d, y0 + BOX_EYE_LINE * (y1 - y0)]])


def _residuals(m: np.ndarray, c: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Each point's distance from its estimate under ``m``, in fitted eye distances."""
    return np.linalg.norm(c @ m[:, :2].T + m[:, 2] - p, axis=1) / max(_scale(m), 1e-6)


def _score(r: np.ndarray, tol: np.ndarray) -> tuple[float, np.ndarray]:
    """A hypothesis's support: one per point within its tolerance plus how well within."""
    ok = r < tol
    return float(np.sum(1.0 - r[ok] / tol[ok])) + float(ok.sum()), ok


#: How far the box's own shape may be from the face, in eye distances (one standard
#: deviation, a frontal cascade's box on real photos): the linear part (scale, rotation,
#: aspect) and the position of the eyes' midpoint.
PRIOR_SIGMA = (0.12, 0.08)


def _weighted_fit(c: np.ndarray, p: np.ndarray, weight: np.ndarray, sigma: np.ndarray, *,
                  affine: bool, prior: np.ndarray | None = None,
                  prior_sigma: tuple[float, float] = PRIOR_SIGMA,
                  scale: float = 1.0) -> np.ndarray:
    """Weighted least squares for the map from mean-shape units to pixels, drawn towards
    ``prior`` (a 2x3 map) when given: the maximum a posteriori map for point errors of
    standard deviation ``sigma * scale`` pixels (robust weights ``weight``) and a Gaussian
    prior of :data:`PRIOR_SIGMA` eye distances on the map's linear part and translation.
    """
    x, y = c[:, 0], c[:, 1]
    one, zero = np.ones_like(x), np.zeros_like(x)
    if affine:   # theta = (a11, a12, tx, a21, a22, ty)
        rows_x = np.stack([x, y, one, zero, zero, zero], 1)
        rows_y = np.stack([zero, zero, zero, x, y, one], 1)
    else:        # theta = (a, b, tx, ty): x' = a x - b y + tx, y' = b x + a y + ty
        rows_x = np.stack([x, -y, one, zero], 1)
        rows_y = np.stack([y, x, zero, one], 1)
    k = np.sqrt(np.maximum(weight, 0.0)) / (np.maximum(sigma, 1e-6) * scale)
    a = np.vstack([rows_x * k[:, None], rows_y * k[:, None]])
    b = np.concatenate([p[:, 0] * k, p[:, 1] * k])
    if prior is not None:
        sl, st = prior_sigma[0] * scale, prior_sigma[1] * scale
        if affine:
            theta0 = np.array([prior[0, 0], prior[0, 1], prior[0, 2],
                               prior[1, 0], prior[1, 1], prior[1, 2]])
            reg = np.array([1 / sl, 1 / sl, 1 / st, 1 / sl, 1 / sl, 1 / st])
        else:
            theta0 = np.array([prior[0, 0], prior[1, 0], prior[0, 2], prior[1, 2]])
            reg = np.array([1 / sl, 1 / sl, 1 / st, 1 / st])
        a = np.vstack([a, np.diag(reg)])
        b = np.concatenate([b, reg * theta0])
    theta, *_ = np.linalg.lstsq(a, b, rcond=None)
    if affine:
        return np.array([theta[:3], theta[3:]])
    ta, tb, tx, ty = theta
    return np.array([[ta, -tb, tx], [tb, ta, ty]])


def fit_shape(points: Mapping[str, Any], *, tolerance: float = 1.0,
              prior: tuple[float, float, float, float] | None = None) -> ShapeFit | None:
    """Fit :data:`MEAN_SHAPE` to the points that agree with each other.

    Parameters
    ----------
    points : mapping name -> (x, y)
    tolerance : float, optional
        Multiplies every :data:`TOLERANCE`.
    prior : (x0, y0, x1, y1), optional
        A frontal face detector's box. The fit starts from the shape the box predicts
        (:func:`prior_transform`) and is drawn towards it (:data:`PRIOR_SIGMA`): points that
        agree among themselves on a face of the wrong size or place (the mouth found in the
        beard, the eyes on the glasses' rim) cannot pull it away.

    Returns
    -------
    ShapeFit or None
        None when fewer than three trusted points are present (and no prior), or, without a
        prior, when no hypothesis is agreed with by at least half of the points (the set is
        too broken to tell which points are right). With a prior there is always a fit (the
        prior's own shape when no point agrees with it).

    Notes
    -----
    The start: the prior's shape, or without one the best of the similarities through every
    pair of trusted points at least 0.3 eye distances apart (no mirror, no rotation beyond
    60 degrees; RANSAC, [1]_: the one most points agree with, each within its tolerance,
    weighted by how well). Then iteratively reweighted least squares with Tukey's biweight
    (a point at its tolerance or beyond has no weight; standard deviation half the
    tolerance), affine when the points with weight span the face and the affine is one a
    face gives (:func:`plausible_affine`), else a similarity; with a prior, the maximum a
    posteriori map (:func:`_weighted_fit`).
    """
    names = [n for n in MEAN_SHAPE if n in points]
    trusted = [n for n in _TRUSTED if n in points]
    m_prior = prior_transform(prior) if prior is not None else None
    if m_prior is None and (len(trusted) < 3 or len(names) < 6):
        return None
    c = np.array([MEAN_SHAPE[n] for n in names], np.float64).reshape(-1, 2)
    p = np.array([points[n] for n in names], np.float64).reshape(-1, 2)
    # tolerance 0: no point is trusted (the prior's shape alone, or no fit)
    tol = np.maximum([tolerance * _tolerance(n) for n in names], 1e-9)
    if m_prior is not None:
        m = m_prior
    else:
        index = {n: i for i, n in enumerate(names)}
        m, best_score, inl = None, -1.0, None
        for i, j in itertools.combinations([index[n] for n in trusted], 2):
            if np.linalg.norm(c[i] - c[j]) < 0.3:
                continue
            h = _similarity(c[[i, j]], p[[i, j]])
            if _scale(h) < 1e-6:
                continue
            # a mirrored face cannot come out of a similarity; a rotation beyond 60 degrees
            # is not a face the later stages could have found
            if abs(np.arctan2(h[1, 0], h[0, 0])) > np.pi / 3:
                continue
            score, ok = _score(_residuals(h, c, p), tol)
            if score > best_score:
                m, best_score, inl = h, score, ok
        if m is None or inl.sum() < max(4, 0.5 * len(names)):
            return None
    r = _residuals(m, c, p)
    scale0 = _scale(m if m_prior is None else m_prior)
    for _ in range(6):
        u = r / tol
        w = np.where(u < 1.0, (1.0 - u ** 2) ** 2, 0.0)    # Tukey's biweight
        used = w > 0
        if used.sum() < 3:
            break
        spread = np.ptp(c[used, 1]) > 0.5 and np.ptp(c[used, 0]) > 0.5
        m2 = None
        if spread and used.sum() >= 6:
            m2 = _weighted_fit(c, p, w, 0.5 * tol, affine=True, prior=m_prior, scale=scale0)
            if not plausible_affine(m2):
                m2 = None
        if m2 is None:
            m2 = _weighted_fit(c, p, w, 0.5 * tol, affine=False, prior=m_prior, scale=scale0)
        if _scale(m2) < 1e-6:
            break
        m, r = m2, _residuals(m2, c, p)
    if m_prior is None and (r < tol).sum() < 4:
        return None
    return ShapeFit(names=names, inliers=[n for n, k in zip(names, r < tol, strict=True) if k],
                    matrix=m, scale=_scale(m),
                    residual={n: float(v) for n, v in zip(names, r, strict=True)})


def kept_share(residual: float, tol: float, keep: float) -> float:
    """How much of a point's own position :func:`consistent_points` keeps: 1 within
    ``keep`` x ``tol`` of the estimate, 0 at ``tol`` and beyond, linear between."""
    keep = min(max(float(keep), 0.0), 1.0)
    if residual <= keep * tol:
        return 1.0
    if residual >= tol or keep >= 1.0:
        return 0.0
    return (tol - residual) / (tol - keep * tol)


def _blend(fit: ShapeFit, name: str, xy, tolerance: float, keep: float):
    """``name``'s position drawn towards the fit's estimate by its residual
    (:func:`kept_share`): (x, y) and the share of its own position kept."""
    w = kept_share(fit.residual[name], tolerance * _tolerance(name), keep)
    est = np.array(fit.estimate(name))
    out = est + w * (np.asarray(xy, np.float64) - est)
    return (float(out[0]), float(out[1])), w


def _frontal_prior(a):
    """The face prior's box (working pixels) when a frontal cascade gave it, else None: the
    mean shape is a frontal face's."""
    return a.info.get("face_prior") if a.info.get("face_prior_cascade") == "frontal" else None


def consistent_points(points, *, tolerance: float = 1.0, fill_missing: bool = True,
                      prior: tuple[float, float, float, float] | None = None,
                      keep: float = 1.0):
    """The points with those that break the face's proportions replaced.

    Parameters
    ----------
    points : FeaturePoints
    tolerance : float, optional
        Multiplies every :data:`TOLERANCE`.
    fill_missing : bool, optional
        Also estimate the points of :data:`MEAN_SHAPE` that were not found.
    prior : (x0, y0, x1, y1), optional
        A frontal face detector's box (see :func:`fit_shape`).
    keep : float, optional
        A point within ``keep`` x its tolerance of the estimate is kept as found; between
        that and the tolerance it is drawn towards the estimate (linearly, all the way at the
        tolerance); beyond, it is the estimate. 1: only the outliers change.

    Returns
    -------
    points : FeaturePoints
        Replaced and added points carry ``source="consistency"``.
    steps : list of dict
        One per changed point: ``point``, ``xy``, ``before`` (None when it was missing),
        ``residual`` (outer-eye-corner distances), ``inliers`` (how many agreed).
    """
    fit = fit_shape(points, tolerance=tolerance, prior=prior)
    if fit is None:
        return points, []
    updates, steps = {}, []
    for n in fit.names:
        xy, w = _blend(fit, n, points[n], tolerance, keep)
        if w >= 1.0:
            continue
        updates[n] = xy
        steps.append({"point": n, "xy": xy, "before": tuple(points[n]),
                      "residual": fit.residual[n], "inliers": len(fit.inliers),
                      "kept_share": w})
    if fill_missing:
        for n in MEAN_SHAPE:
            if n not in points:
                updates[n] = fit.estimate(n)
                steps.append({"point": n, "xy": updates[n], "before": None,
                              "residual": float("nan"), "inliers": len(fit.inliers)})
    if not updates:
        return points, []
    return points.with_points(updates, source="consistency", rule="face shape"), steps


def consistency_stage(a) -> None:
    """Part of the ``corrections`` stage with ``points.consistency``: replace the located
    points that break the face's proportions (and add the missing ones) before Table 1;
    ``info["consistency"]`` lists them and the trace says why."""

    p = a.params.points
    prior = _frontal_prior(a)
    pts, steps = consistent_points(a.points, tolerance=p.tolerance, prior=prior, keep=p.keep)
    chin = _relocate_chin(a, pts, steps, prior)
    if chin is not None:
        pts, step = chin
        steps = [s for s in steps if s["point"] != "face_bottom"] + [step]
    a.points = pts
    a.info["consistency"] = steps
    for s in steps:
        note = ("not found; estimated from the face shape fitted to "
                f"{s['inliers']} points") if s["before"] is None else (
            f"{s['residual']:.2f} eye distances from the face shape fitted to "
            f"{s['inliers']} points that agree")
        if "relocated" in s:
            note = (f"searched again below the consistent mouth, found at "
                    f"({s['relocated'][0]:.0f}, {s['relocated'][1]:.0f}), "
                    f"{s['residual']:.2f} eye distances from the face shape")
        a.trace.append(TraceStep(s["point"], "consistency", "corrected", s["xy"],
                                 s["before"], note))


def _relocate_chin(a, pts, steps, prior):
    """The chin rule searched below the lower lip as found, in the mouth centre's column.
    Search again below the consistent lower lip, on the fitted face's midline (the
    ``face_bottom`` estimate's column), and judge that candidate against the face shape
    fitted to the consistent points like any other point, with ``points.keep_chin``.
    Returns (points, step) or None (no chin rule, or nothing to fit)."""

    if a.params.mouth.chin == "region" or a.face is None or "canny" not in a.maps \
            or not {"mouth_center", "mouth_bottom", "face_bottom"} <= set(pts):
        return None
    p = a.params.points
    fit = fit_shape(pts, tolerance=p.tolerance, prior=prior)
    if fit is None:
        return None
    found = locate_chin(a, fit.estimate("face_bottom")[0], float(pts["mouth_bottom"][1]),
                        points=pts)
    fit = fit_shape(pts.with_points({"face_bottom": found}), tolerance=p.tolerance,
                    prior=prior)
    if fit is None:
        return None
    res = fit.residual["face_bottom"]
    xy, w = _blend(fit, "face_bottom", found, p.tolerance, p.keep_chin)
    before = a.points.get("face_bottom")
    step = {"point": "face_bottom", "xy": xy,
            "before": tuple(before) if before is not None else None, "residual": res,
            "inliers": len(fit.inliers), "kept_share": w, "relocated": found}
    return pts.with_points({"face_bottom": xy}, source="consistency",
                           rule="chin below the consistent mouth"), step


def make_deformable(a) -> None:
    """Part of the ``corrections`` stage with ``points.consistency``, after Table 1: when the
    points (with their correction points) give a face mesh that overlaps itself, so that
    :func:`facegen.generate` would refuse them, draw every located point towards the fitted
    mean shape (3/4, 1/2, 1/4 of the way, then all of it) until the mesh holds.
    ``info["deformable"]`` is the share of each point's own position kept (1: unchanged;
    None: no shape to draw towards), and the trace says so for every point moved."""
    wp = a.params.warp
    shape = a.image.shape[:2]

    def holds(pts) -> bool:
        try:
            face_meshes(tuple(pts.items()), shape, wp)
        except MeshError:
            return False
        return True

    if holds(a.points):
        a.info["deformable"] = 1.0
        return
    prior = _frontal_prior(a)
    fit = fit_shape(a.points, tolerance=a.params.points.tolerance, prior=prior)
    if fit is None:
        a.info["deformable"] = None
        return
    base = a.points.without([n for n in CORRECTION_POINTS if n in a.points])
    for w in (0.75, 0.5, 0.25, 0.0):
        upd = {}
        for n in fit.names:
            est = np.array(fit.estimate(n))
            xy = est + w * (np.asarray(a.points[n], np.float64) - est)
            upd[n] = (float(xy[0]), float(xy[1]))
        cand = base.with_points(upd, source="consistency", rule="face mesh")
        cand = cand.with_corrections(brow_mask=a.maps.get("brow_mask"))
        if holds(cand):
            for n, xy in upd.items():
                a.trace.append(TraceStep(
                    n, "consistency", "corrected", xy, tuple(a.points[n]),
                    f"drawn {1 - w:.0%} of the way to the fitted face shape: the face mesh "
                    "of the points as found overlapped itself"))
            a.points = cand
            a.info["deformable"] = w
            return
    a.info["deformable"] = None
