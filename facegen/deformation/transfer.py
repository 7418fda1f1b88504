"""Region transfer (the paper's Conclusions): an organ's triangles drawn at another place.

Section 4 of the paper: "the proposed image deformation algorithm can also generate the
deformation of the surroundings of the image at any position because the deformation area is
unaffected by the relative position of the original image. For example, in the forehead, the
coordinates of the upper and lower points are set by the eyebrow start points and eye aspect
ratio, and the coordinates of the upper, lower, left, and right points of the mouth are used as
the original image coordinates of the eyes to segment the four FPs of the eye into two
triangles for transformation calculation. ... The process can be realized by changing the
original image coordinates when calculating the two eye triangles."

:func:`transfer` does exactly that with the warp of section 2.4: the organ's triangles (the
eye's two of Figure 9, the brow's four of Figure 6, the lips' eight of Figure 4b) keep their
source corners A'B'C' in the original image and get target corners ABC at the new place; every
output pixel in a target triangle takes the colour at A' + t A'B' + s A'C' (Eq. 11-13, with the
kernel of ``params.warp``). Pixels outside the target triangles are the input's, bit for bit.

Where the organ goes is given by its four *key points* (left, top, right, bottom in the image:
for the right eye its outer corner, upper point, inner corner and lower point), which land on
the four key points of the target: another organ's (the paper's mouth: its corners, lip upper
and lower points), the forehead's (from the brow start points and the organ's own aspect ratio,
as the paper sets them), or the organ's own moved to a point ``(x, y)``. The organ's other
points (the mouth centre, the brow's correction points) follow the two triangles of its key
quad (left, top, right) and (left, right, bottom), each by its own affine map.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from facegen.deformation.mesh.frame import face_frame
from facegen.deformation.mesh.transform import MeshTransform
from facegen.deformation.mesh.triangles import EYE_TRIANGLES, MOUTH_TRIANGLES
from facegen.errors import InvalidParamsError, MeshError
from facegen.params import Params, WarpParams

__all__ = ["FOREHEAD_GAP", "ORGAN_KEYS", "PLACES", "TransferResult", "organ_triangles",
           "parse_transfer", "transfer", "transfer_targets"]

#: The four key points (left, top, right, bottom in the image) of each organ that can be
#: transferred. The subject's right side is on the image's left.
ORGAN_KEYS: dict[str, tuple[str, str, str, str]] = {
    "eye_r": ("eye_r_outer", "eye_r_top", "eye_r_inner", "eye_r_bottom"),
    "eye_l": ("eye_l_inner", "eye_l_top", "eye_l_outer", "eye_l_bottom"),
    "brow_r": ("brow_r_outer", "brow_r_top", "brow_r_inner", "brow_r_center"),
    "brow_l": ("brow_l_inner", "brow_l_top", "brow_l_outer", "brow_l_center"),
    "mouth": ("mouth_r_corner", "mouth_top", "mouth_l_corner", "mouth_bottom"),
}

#: Named places: ``"forehead"`` and every organ of :data:`ORGAN_KEYS` (its key points).
PLACES: tuple[str, ...] = ("forehead", *ORGAN_KEYS)

#: The forehead target: its lowest point this many brow-start distances above the highest
#: brow upper point (not in the paper, which gives no number; at 0.25 a transferred eye
#: clears the brows on the astronaut and the synthetic faces).
FOREHEAD_GAP = 0.25


def organ_triangles(organ: str) -> list[tuple[str, str, str]]:
    """The paper's triangles of one organ, by point names, from :mod:`facegen.deformation.mesh`'s
    tables.

    ``eye_r``/``eye_l``: the eye's two triangles split along the corner line (Figure 9);
    ``brow_r``/``brow_l``: the brow's four around the brow centre (Figure 6, without the
    triangles above the brow, which are ours); ``mouth``: the lips' eight, the fan from the
    mouth centre (Figure 4b).

    Raises
    ------
    InvalidParamsError
        An unknown organ.
    """
    if organ not in ORGAN_KEYS:
        raise InvalidParamsError(f"unknown organ {organ!r} to transfer; choose from "
                                 f"{', '.join(ORGAN_KEYS)}")
    if organ == "mouth":
        return [t for t in MOUTH_TRIANGLES if "mouth_center" in t]
    prefix = organ + "_"
    return [t for t in EYE_TRIANGLES if all(n.startswith(prefix) for n in t)
            and not any(n.endswith(("_top_upper", "_below_outer")) for n in t)]


def _names(organ: str) -> list[str]:
    out: list[str] = []
    for t in organ_triangles(organ):
        for n in t:
            if n not in out:
                out.append(n)
    return out


def _get(points, name: str, organ: str, target) -> np.ndarray:
    try:
        return np.asarray(points[name], dtype=np.float64)
    except KeyError:
        raise MeshError(f"transferring {organ} to {_label(target)} needs point {name!r}; "
                        "locate it (or load points) first", point=name) from None


def _label(target) -> str:
    if isinstance(target, str):
        return repr(target)
    return f"({float(target[0]):.1f}, {float(target[1]):.1f})"


def _quad_map(src_quad: np.ndarray, dst_quad: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Points mapped by the two triangles of a key quad: (left, top, right) above the
    left-right line, (left, right, bottom) below it, each by the affine map taking it onto
    the same triangle of ``dst_quad``."""
    left, top, right, bottom = src_quad
    line = right - left
    side = line[0] * (xy[:, 1] - left[1]) - line[1] * (xy[:, 0] - left[0])
    side_top = line[0] * (top[1] - left[1]) - line[1] * (top[0] - left[0])
    out = np.empty_like(xy)
    for tri, sel in (((0, 1, 2), np.sign(side) == np.sign(side_top)),
                     ((0, 2, 3), np.sign(side) != np.sign(side_top))):
        a, b = src_quad[list(tri)], dst_quad[list(tri)]
        m = np.stack([a[1] - a[0], a[2] - a[0]], axis=1)
        n = np.stack([b[1] - b[0], b[2] - b[0]], axis=1)
        ts = np.linalg.solve(m, (xy[sel] - a[0]).T)
        out[sel] = (b[0][:, None] + n @ ts).T
    return out


def transfer_targets(points: Any, organ: str, to: str | Sequence[float], *,
                     scale: float = 1.0) -> tuple[list[str], np.ndarray, np.ndarray]:
    """Where an organ's points go: ``(names, source_xy, target_xy)``.

    Parameters
    ----------
    points : FeaturePoints or mapping name -> (x, y)
        With the Table 1 correction points (the brows need them).
    organ : str
        A key of :data:`ORGAN_KEYS`.
    to : str or (x, y)
        A name of :data:`PLACES`, or the point the organ's key quad is centred on (the mean of
        its four key points), the organ keeping its shape.
    scale : float
        Size of the copy about its centre (1: the target's own size, or the organ's for a
        point).

    Returns
    -------
    names : list of str
    source_xy, target_xy : ndarray (N, 2)

    Raises
    ------
    InvalidParamsError
        An unknown organ or place, or a scale that is not a positive number.
    MeshError
        A needed point is missing.

    Notes
    -----
    Section 4 of [1]_: the forehead's key points are the two brow start points moved up,
    its upper and lower points from the organ's own aspect ratio: the organ's key quad is
    turned and scaled so that its left and right points sit above the brow starts, then
    lifted until its lowest point is :data:`FOREHEAD_GAP` brow-start distances above the
    highest brow upper point. A named organ as the place lends its key points (the paper's
    eye on the mouth: "the upper, lower, left, and right points of the mouth").

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    """
    names = _names(organ)
    try:
        scale = float(scale)
    except (TypeError, ValueError):
        raise InvalidParamsError(f"scale must be a number, got {scale!r}") from None
    if not (np.isfinite(scale) and scale > 0):
        raise InvalidParamsError(f"scale must be a positive number, got {scale!r}")
    src = np.array([_get(points, n, organ, to) for n in names])
    quad = np.array([_get(points, n, organ, to) for n in ORGAN_KEYS[organ]])
    if isinstance(to, str):
        if to == "forehead":
            dst_quad = _forehead(points, quad, organ)
        elif to in ORGAN_KEYS:
            dst_quad = np.array([_get(points, n, organ, to) for n in ORGAN_KEYS[to]])
        else:
            raise InvalidParamsError(f"unknown place {to!r}; choose from {', '.join(PLACES)} "
                                     "or give (x, y)")
    else:
        try:
            x, y = (float(v) for v in to)
        except (TypeError, ValueError):
            raise InvalidParamsError(f"the target must be a place name or (x, y), got "
                                     f"{to!r}") from None
        if not (np.isfinite(x) and np.isfinite(y)):
            raise InvalidParamsError(f"the target must be finite, got {to!r}")
        dst_quad = quad - quad.mean(axis=0) + (x, y)
    c = dst_quad.mean(axis=0)
    dst_quad = c + scale * (dst_quad - c)
    return names, src, _quad_map(quad, dst_quad, src)


def _forehead(points, quad: np.ndarray, organ: str) -> np.ndarray:
    u, v = face_frame(points)
    ri = _get(points, "brow_r_inner", organ, "forehead")
    li = _get(points, "brow_l_inner", organ, "forehead")
    tops = [_get(points, n, organ, "forehead") for n in ("brow_r_top", "brow_l_top")]
    d = float(np.hypot(*(li - ri)))
    # the similarity taking the organ's left -> right onto the brow starts
    s_vec, t_vec = quad[2] - quad[0], li - ri
    zs, zt = complex(*s_vec), complex(*t_vec)
    if abs(zs) < 1e-9:
        raise MeshError(f"{organ}'s left and right key points coincide; check its points",
                        point=ORGAN_KEYS[organ][0])
    rot = zt / zs
    q = np.array([complex(*(p - quad[0])) * rot for p in quad])
    out = np.stack([q.real, q.imag], axis=1) + ri
    # up until the lowest point is FOREHEAD_GAP * d above the highest brow upper point
    highest = min(float(p @ v) for p in tops)
    lowest = max(float(p @ v) for p in out)
    lift = lowest - (highest - FOREHEAD_GAP * d)
    return out - max(lift, 0.0) * v


@dataclass
class TransferResult:
    """What :func:`transfer` made.

    Attributes
    ----------
    image : uint8 ndarray (H, W, 3)
    organ : str
    to : str or (x, y)
    names : list of str
        The organ's points.
    source_xy, target_xy : ndarray (N, 2)
        Their places in the original image and in the result.
    triangles : int ndarray (T, 3)
        The organ's triangles (indices into ``names``).
    transform : MeshTransform
        Target -> source, as the warp uses it.
    """

    image: np.ndarray
    organ: str
    to: Any
    names: list[str]
    source_xy: np.ndarray
    target_xy: np.ndarray
    triangles: np.ndarray
    transform: MeshTransform


def _overlap_area(p: np.ndarray, q: np.ndarray) -> float:
    area, _ = cv2.intersectConvexConvex(p.astype(np.float32).reshape(-1, 1, 2),
                                        q.astype(np.float32).reshape(-1, 1, 2))
    return float(max(area, 0.0))


def transfer(image: Any, points: Any, organ: str = "eye_r",
             to: str | Sequence[float] = "forehead", scale: float = 1.0, *,
             params: Params | None = None, into: np.ndarray | None = None) -> TransferResult:
    """Draw an organ's triangles at another place (the paper's Conclusions).

    Parameters
    ----------
    image : array, path or bytes
        The original photo (what the colours are taken from).
    points : FeaturePoints, mapping, path or (68, 2) array
        Its feature points (as for :func:`facegen.generate`; the Table 1 correction points are
        added where missing).
    organ : str
        ``"eye_r"``, ``"eye_l"``, ``"brow_r"``, ``"brow_l"`` or ``"mouth"``.
    to : str or (x, y)
        ``"forehead"``, another organ's place (``"mouth"``, ``"eye_l"``, ...) or a point.
    scale : float
        Size of the copy about its centre.
    params : Params, optional
        ``params.warp`` gives the kernel (Eq. 13, ``cubic_a = -1``) and the fold threshold.
        ``warp.mode`` plays no part: a transfer is one affine map per triangle.
    into : uint8 ndarray, optional
        The picture to draw into (e.g. an expression made by ``generate`` from the same
        photo); default a copy of ``image``. The colours always come from ``image``.

    Returns
    -------
    TransferResult

    Raises
    ------
    InvalidParamsError
        An unknown organ or place, a bad scale, or ``into`` not the image's shape.
    MeshError
        A target point off the image, a target triangle that folds (the target's key points
        in the wrong order for the organ), or a target that overlaps the organ's own
        triangles; the message names the organ and the target.

    Notes
    -----
    Section 4 and section 2.4 of [1]_: every output pixel P in a target triangle ABC gives
    (t, s) with AP = t AB + s AC; its colour is sampled at A' + t A'B' + s A'C' in the
    organ's own triangle A'B'C' with Eq. 12-13 (:func:`facegen.deformation.warp.warp_mesh`). Only
    the
    pixels of the target triangles change.

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    """
    from facegen.deformation.generate import resolve_points
    from facegen.deformation.warp import warp_mesh
    from facegen.io import load_image

    params = params or Params()
    wp: WarpParams = params.warp
    img = image if isinstance(image, np.ndarray) and image.dtype == np.uint8 \
        and image.ndim == 3 else load_image(image)
    fp = resolve_points(points)
    names, src, dst = transfer_targets(fp, organ, to, scale=scale)
    h, w = img.shape[:2]
    where = _label(to)
    off = np.flatnonzero((dst[:, 0] < 0) | (dst[:, 0] > w - 1) | (dst[:, 1] < 0)
                         | (dst[:, 1] > h - 1))
    if off.size:
        n = names[off[0]]
        raise MeshError(f"transferring {organ} to {where} puts {n} at ({dst[off[0], 0]:.1f}, "
                        f"{dst[off[0], 1]:.1f}), off the {w}x{h} image; pick a target "
                        "inside the image or a smaller scale", point=n)
    index = {n: i for i, n in enumerate(names)}
    tri = np.array([[index[a], index[b], index[c]] for a, b, c in organ_triangles(organ)],
                   dtype=np.int64)
    # the copy must not lie over the organ itself: the two would be one mesh folded over
    # itself, and the organ's own pixels would be overwritten by its copy
    for t_dst in dst[tri]:
        for t_src in src[tri]:
            if _overlap_area(t_dst, t_src) > 0.5:
                raise MeshError(f"transferring {organ} to {where} overlaps {organ} itself "
                                "(the result would fold over its source); choose a target "
                                "farther away or a smaller scale", point=names[0])
    try:
        tr = MeshTransform(src, dst, tri, names=names, min_area_fraction=wp.min_area_fraction)
    except MeshError as exc:
        raise MeshError(f"transferring {organ} to {where}: {exc}", point=exc.point,
                        triangle=exc.triangle) from None
    if into is None:
        out = img.copy()
    else:
        out = np.array(into, dtype=np.uint8, copy=True, order="C")
        if out.shape != img.shape:
            raise InvalidParamsError(f"into must have the image's shape {img.shape}, got "
                                     f"{out.shape}")
    # every target vertex "moved" (a copy that lands exactly on itself was refused above)
    tr.moved = np.ones(len(tri), bool)
    warp_mesh(img, tr, kernel=wp.kernel, a=wp.cubic_a, out=out)
    return TransferResult(out, organ, to, names, src, dst, tr.triangles, tr)


def parse_transfer(item: str) -> tuple[str, str | tuple[float, float], float]:
    """``"ORGAN:PLACE[:SCALE]"`` (the CLI's ``--transfer``) -> ``(organ, to, scale)``.

    PLACE is a name of :data:`PLACES` or ``X,Y``: ``"eye_r:forehead"``, ``"eye_l:mouth"``,
    ``"mouth:250,90:0.8"``.

    Raises
    ------
    InvalidParamsError
        Not of that form, an unknown organ or place, or a bad number.
    """
    parts = str(item).split(":")
    if len(parts) not in (2, 3) or not parts[0] or not parts[1]:
        raise InvalidParamsError(f"--transfer {item!r} is not ORGAN:PLACE[:SCALE] (e.g. "
                                 "eye_r:forehead, eye_l:mouth, mouth:250,90:0.8)")
    organ, place = parts[0].strip(), parts[1].strip()
    if organ not in ORGAN_KEYS:
        raise InvalidParamsError(f"--transfer {item!r}: unknown organ {organ!r}; choose from "
                                 f"{', '.join(ORGAN_KEYS)}")
    to: str | tuple[float, float] = place
    if "," in place:
        try:
            x, y = (float(v) for v in place.split(","))
        except ValueError:
            raise InvalidParamsError(f"--transfer {item!r}: the place X,Y must be two "
                                     "numbers") from None
        to = (x, y)
    elif place not in PLACES:
        raise InvalidParamsError(f"--transfer {item!r}: unknown place {place!r}; choose from "
                                 f"{', '.join(PLACES)} or give X,Y")
    try:
        scale = float(parts[2]) if len(parts) == 3 else 1.0
    except ValueError:
        raise InvalidParamsError(f"--transfer {item!r}: SCALE must be a number") from None
    return organ, to, scale
