"""The face's own frame and outline, estimated from the feature points (ours).

The mesh is built in the frame of the face (its eye line and midline), so that a rolled or
turned head deforms as a frontal one does; the outline (:func:`face_contour`) is where the
displacement must have faded to zero.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from facegen.errors import MeshError

# --------------------------------------------------------------------------------------------
# Geometry helpers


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


def jaw_contour(points: Mapping[str, Sequence[float]], jaw: np.ndarray, *,
                centre: np.ndarray | None = None,
                frame: tuple[np.ndarray, np.ndarray] | None = None
                ) -> tuple[np.ndarray, tuple[float, float], float]:
    """The face contour of :func:`face_contour` fitted to a jaw line that a detector or a
    person gave (the 17 jaw points of a 68-point set, subject's right ear to left ear): the
    same centre height and frame, the half height to the lowest jaw point, and each side's
    half width the median of what puts that side's jaw points on the contour (points
    within a twentieth of the half height of the chin's level say nothing about the width
    and are left out). The estimate from the brow ends lies well inside real jaws (0.8-0.9
    of the jaw's width at the mouth on the dev faces), which kept the moves of the mouth
    corners and the cheeks from the face's real extent.

    ``centre`` and ``frame``: :func:`face_contour`'s centre and :func:`face_frame`'s
    ``(u, v)`` when the caller has them already (else computed here).

    Raises
    ------
    MeshError
        As :func:`face_contour`, or the jaw points are not 17 finite points below the
        contour's centre on both sides.
    """
    centre = face_contour(points)[0] if centre is None else np.asarray(centre, np.float64)
    u, v = face_frame(points) if frame is None else frame
    q = np.asarray(jaw, dtype=np.float64)
    if q.shape != (17, 2) or not np.isfinite(q).all():
        raise MeshError("the jaw line needs 17 finite points (68-point set, 0-16)",
                        point="face_bottom")
    d = q - centre
    du, dv = d @ u, d @ v
    hh = float(dv.max())
    if hh <= 0:
        raise MeshError("the jaw points are not below the eyes; check the 68-point set",
                        point="face_bottom")
    y = np.clip(np.maximum(dv, 0.0) / hh, 0.0, 1.0)
    usable = y < 0.95
    need = np.abs(du) / np.maximum(1.0 - y ** CONTOUR_EXPONENT, 1e-9) ** (1 / CONTOUR_EXPONENT)
    widths = []
    for side in (du < 0, du > 0):
        pick = usable & side
        if not pick.any():
            raise MeshError("the jaw points do not reach both sides of the face; check the "
                            "68-point set", point="face_bottom")
        widths.append(float(np.median(need[pick])))
    return centre, (widths[0], widths[1]), hh


def contour_half_width(a, du) -> np.ndarray:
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
    x = np.abs(d @ u) / contour_half_width(a, d @ u)
    y = np.maximum(d @ v, 0.0) / b
    return (x ** CONTOUR_EXPONENT + y ** CONTOUR_EXPONENT) ** (1 / CONTOUR_EXPONENT)


