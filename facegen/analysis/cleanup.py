"""Noise filtering of the skin mask (paper section 2.2, and the order of section 3.1).

Each step is a function of its own::

    opened = opening(skin)                     # 3x3 square: breaks hair/sideburn bridges
    closed = closing(opened)                   # 3x3 square: reconnects the ears, fills gaps
    labels, comps = label_components(closed)   # 8-connected, comps sorted by area (largest first)
    comps = remove_small_components(comps, min_area=...)
    face = fill_holes(component_mask(labels, comps[0]))

Masks are bool ``(H, W)``; labels are int32 ``(H, W)`` (0 = background); a component is a
small dict ``{"label", "area", "bbox": (x0, y0, x1, y1) with x1/y1 exclusive,
"centroid": (x, y), "rank"}``.

References
----------
.. [1] C.-Y. Sheu, W.-T. Hsieh, Y.-W. Shou, "Automatic Generation of Facial Expression Using
   Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014, sections 2.2, 3.1.
.. [2] R. C. Gonzalez, R. E. Woods, "Digital Image Processing", morphological opening,
   closing and region filling.
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np

from facegen.errors import FaceNotFoundError, InvalidImageError
from facegen.params import CleanupParams

__all__ = [
    "closing",
    "cleanup_stage",
    "component_mask",
    "fill_holes",
    "label_components",
    "largest_component",
    "open_close",
    "opening",
    "remove_small_components",
    "scaled_kernel_size",
]


def check_mask(mask: Any, name: str = "mask") -> np.ndarray:
    mask = np.asarray(mask)
    if mask.ndim != 2 or mask.shape[0] < 1 or mask.shape[1] < 1:
        raise InvalidImageError(f"{name} must be a 2-D (H, W) mask, got shape {mask.shape}")
    if mask.dtype != np.bool_:
        mask = mask != 0
    return mask


def _u8(mask: np.ndarray) -> np.ndarray:
    """A bool mask as a uint8 0/1 array (a view: no copy)."""
    return np.ascontiguousarray(mask).view(np.uint8)


def _kernel(kernel_size: int) -> np.ndarray:
    k = int(kernel_size)
    if k < 1:
        raise InvalidImageError(f"kernel_size must be >= 1, got {kernel_size}")
    return np.ones((k, k), np.uint8)


def scaled_kernel_size(shape: tuple[int, ...], *,
                       kernel_size: int = CleanupParams.kernel_size,
                       reference_size: int = CleanupParams.reference_size) -> int:
    """The side of the structuring element for an image of this shape.

    Parameters
    ----------
    shape : tuple
        ``(H, W)`` of the mask.
    kernel_size : int, optional
        The paper's side, 3.
    reference_size : int, optional
        ``min(H, W)`` at which ``kernel_size`` applies; 0 for the paper's fixed element.
        Default 240 (QVGA, the size of the paper's era).

    Returns
    -------
    int
        ``kernel_size`` when ``reference_size`` is 0; otherwise ``kernel_size * min(H, W) /
        reference_size`` rounded to the nearest odd integer, at most a quarter of ``min(H, W)``
        and never below ``kernel_size``: the same element relative to the face at any
        resolution (7 at 512 px, 13 at 1080 px).

    Notes
    -----
    Ours: section 2.2 of [1]_ uses a 3x3 square at every size. At 512 px a 3x3 opening leaves
    the speckled blond hair of skimage's astronaut (whose colour passes Eq. 4 and Eq. 6)
    joined to her face, and the face's top edge becomes the top of the hair.

    References
    ----------
    .. [1] Sheu, Hsieh, Shou (2014), section 2.2.
    """
    k = int(kernel_size)
    if reference_size and reference_size > 0:
        scaled = k * min(shape[:2]) / float(reference_size)
        # scaled, at most a quarter of the short side: a larger element removes any face
        # region anyway and costs time linear in its side (and its k x k array: 51 at
        # reference_size 1 on a 2000 px mask asked for 10 GB)
        cap = 2 * (min(shape[:2]) // 8) + 1
        k = max(k, min(2 * int(round((scaled - 1) / 2)) + 1, cap))
    return k


def opening(mask: np.ndarray, *, kernel_size: int = CleanupParams.kernel_size) -> np.ndarray:
    """Binary opening (erosion then dilation) with a square structuring element.

    Parameters
    ----------
    mask : ndarray of bool, shape (H, W)
    kernel_size : int, optional
        Side of the square structuring element, default 3 (the paper's 3x3 square).

    Returns
    -------
    ndarray of bool, shape (H, W)
        Specks and bridges thinner than the element are removed.

    Notes
    -----
    Section 2.2 of [1]_; section 3.1 puts the opening first "because hair and sideburns can
    easily result in cracking". Pixels beyond the image border count as foreground for the
    erosion (OpenCV's default), so a region touching the border is not eaten from there.

    References
    ----------
    .. [1] Sheu, Hsieh, Shou (2014), sections 2.2 and 3.1.
    """
    m = check_mask(mask)
    return cv2.morphologyEx(_u8(m), cv2.MORPH_OPEN, _kernel(kernel_size)).view(np.bool_)


def closing(mask: np.ndarray, *, kernel_size: int = CleanupParams.kernel_size) -> np.ndarray:
    """Binary closing (dilation then erosion) with a square structuring element.

    Parameters
    ----------
    mask : ndarray of bool, shape (H, W)
    kernel_size : int, optional
        Side of the square structuring element, default 3.

    Returns
    -------
    ndarray of bool, shape (H, W)
        Gaps and cracks narrower than the element are filled.

    Notes
    -----
    Section 3.1 of [1]_: "a closing operation is executed after the opening computation to
    connect the ears with the face and to fill up small blanks".

    References
    ----------
    .. [1] Sheu, Hsieh, Shou (2014), sections 2.2 and 3.1.
    """
    m = check_mask(mask)
    return cv2.morphologyEx(_u8(m), cv2.MORPH_CLOSE, _kernel(kernel_size)).view(np.bool_)


def open_close(mask: np.ndarray, *, kernel_size: int = CleanupParams.kernel_size,
               ) -> tuple[np.ndarray, np.ndarray]:
    """Opening, then closing of the opened mask: returns ``(opened, closed)``.

    Notes
    -----
    The order of section 3.1 of [1]_.

    References
    ----------
    .. [1] Sheu, Hsieh, Shou (2014), section 3.1.
    """
    opened = opening(mask, kernel_size=kernel_size)
    return opened, closing(opened, kernel_size=kernel_size)


def label_components(mask: np.ndarray, *, connectivity: int = CleanupParams.connectivity,
                     ) -> tuple[np.ndarray, list[dict[str, Any]]]:
    """Connected-component labelling, largest component first.

    Parameters
    ----------
    mask : ndarray of bool, shape (H, W)
    connectivity : {8, 4}, optional
        Pixel adjacency, default 8 (the paper's "eight-adjacent method").

    Returns
    -------
    labels : ndarray of int32, shape (H, W)
        0 for the background, 1..n for the components (OpenCV's numbering).
    components : list of dict
        One per component, sorted by area, largest first (ties: lower label first):
        ``label``, ``area`` (pixels), ``bbox`` ``(x0, y0, x1, y1)`` with ``x1``/``y1``
        exclusive, ``centroid`` ``(x, y)`` and ``rank`` (0 = largest).

    Notes
    -----
    Section 2.2 of [1]_ (Connected-Component Labeling, label assigning and merging), done by
    ``cv2.connectedComponentsWithStats``.

    References
    ----------
    .. [1] Sheu, Hsieh, Shou (2014), section 2.2.
    """
    m = check_mask(mask)
    if connectivity not in (4, 8):
        raise InvalidImageError(f"connectivity must be 4 or 8, got {connectivity}")
    n, labels, stats, cents = cv2.connectedComponentsWithStats(
        _u8(m), connectivity=connectivity, ltype=cv2.CV_32S)
    if n <= 1:
        return labels, []
    areas = stats[1:, cv2.CC_STAT_AREA]
    order = np.lexsort((np.arange(1, n), -areas))  # area descending, then label ascending
    comps = []
    for rank, i in enumerate(order):
        lab = int(i) + 1
        x, y, w, h, area = (int(v) for v in stats[lab])
        comps.append({"label": lab, "area": area, "bbox": (x, y, x + w, y + h),
                      "centroid": (float(cents[lab, 0]), float(cents[lab, 1])), "rank": rank})
    return labels, comps


def remove_small_components(components: list[dict[str, Any]], *, min_area: float,
                            ) -> list[dict[str, Any]]:
    """The components of at least ``min_area`` pixels, in the same order (re-ranked).

    Parameters
    ----------
    components : list of dict
        From :func:`label_components`.
    min_area : float
        Smallest area kept, in pixels.

    Returns
    -------
    list of dict
        Copies of the kept components, ``rank`` renumbered from 0.

    Notes
    -----
    The "area removal" of section 3.1 of [1]_ ("to remove some noise blocks"). The pipeline
    uses ``min_area = CleanupParams.min_area_fraction * H * W``.

    References
    ----------
    .. [1] Sheu, Hsieh, Shou (2014), section 3.1.
    """
    kept = [dict(c) for c in components if c["area"] >= min_area]
    for rank, c in enumerate(kept):
        c["rank"] = rank
    return kept


def component_mask(labels: np.ndarray, component: dict[str, Any] | int, *,
                   fill: bool = False) -> np.ndarray:
    """Bool ``(H, W)`` mask of one component (optionally with its holes filled).

    Parameters
    ----------
    labels : ndarray of int32, shape (H, W)
        From :func:`label_components`.
    component : dict or int
        A component dict (its ``bbox`` limits the work to that box) or a label.
    fill : bool, optional
        Fill the holes of the component (:func:`fill_holes`).

    Returns
    -------
    ndarray of bool, shape (H, W)
    """
    labels = np.asarray(labels)
    if isinstance(component, dict):
        lab = int(component["label"])
        x0, y0, x1, y1 = component["bbox"]
    else:
        lab = int(component)
        ys, xs = np.nonzero(labels == lab)
        if ys.size == 0:
            return np.zeros(labels.shape, bool)
        x0, y0, x1, y1 = int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1
    out = np.zeros(labels.shape, bool)
    crop = labels[y0:y1, x0:x1] == lab
    out[y0:y1, x0:x1] = fill_holes(crop) if fill else crop
    return out


def largest_component(labels: np.ndarray, components: list[dict[str, Any]], *,
                      fill: bool = False) -> np.ndarray:
    """Bool mask of the first (largest) component; all False when there is none.

    Notes
    -----
    Section 3.1 of [1]_: "Connected-component labeling is used to find the maximum continuous
    skin color area".

    References
    ----------
    .. [1] Sheu, Hsieh, Shou (2014), section 3.1.
    """
    if not components:
        return np.zeros(np.shape(labels), bool)
    return component_mask(labels, components[0], fill=fill)


def fill_holes(mask: np.ndarray) -> np.ndarray:
    """Fill the holes of a mask: background not reachable from the image border.

    Parameters
    ----------
    mask : ndarray of bool, shape (H, W)

    Returns
    -------
    ndarray of bool, shape (H, W)
        ``mask`` plus every background pixel enclosed by it.

    Notes
    -----
    The "area filling" of section 3.1 of [1]_. One flood fill of the background from outside
    the image (the mask is padded by one background pixel, so every border pixel is reached),
    with 4-connectivity, the dual of the 8-connected foreground: a hole is background that is
    not 4-connected to the outside.

    References
    ----------
    .. [1] Sheu, Hsieh, Shou (2014), section 3.1.
    .. [2] Gonzalez & Woods, region filling.
    """
    m = check_mask(mask)
    h, w = m.shape
    pad = np.zeros((h + 2, w + 2), np.uint8)
    pad[1:-1, 1:-1] = _u8(m)
    cv2.floodFill(pad, None, (0, 0), 1, flags=4)
    # after the fill, 0 is left only in the holes
    return m | (pad[1:-1, 1:-1] == 0)


def cleanup_stage(a) -> None:
    """Pipeline stage ``cleanup``: maps opened, closed, labels, cleaned; info components.

    ``cleaned`` is the largest component with its holes filled (the face candidate of the
    paper); ``info["components"]`` lists every component of at least
    ``min_area_fraction * H * W`` pixels, largest first, for the fallback of the face stage.
    Raises FaceNotFoundError (reason ``"no_skin_region"``) when no component is left.
    """
    p: CleanupParams = a.params.cleanup
    skin = a.maps["skin"]
    k = scaled_kernel_size(skin.shape, kernel_size=p.kernel_size,
                           reference_size=p.reference_size)
    a.info["kernel_size"] = k
    opened, closed = open_close(skin, kernel_size=k)
    labels, comps = label_components(closed, connectivity=p.connectivity)
    min_area = max(1.0, p.min_area_fraction * skin.size)
    kept = remove_small_components(comps, min_area=min_area)
    a.maps.update(opened=opened, closed=closed, labels=labels)
    a.info["components"] = kept
    a.info["components_removed"] = len(comps) - len(kept)
    a.info["min_component_area"] = min_area
    if not kept:
        a.maps["cleaned"] = np.zeros(skin.shape, bool)
        why = (f"every skin region is smaller than {min_area:.0f} pixels" if comps else
               "the 3x3 opening removed every skin pixel")
        if a.info.get("face_prior") is not None and a.params.face.prior_check:
            return      # the face stage builds the region from the prior
        raise FaceNotFoundError(
            f"no skin region large enough for a face after noise filtering ({why}); use a "
            "photo where the face is larger and well lit",
            reason="no_skin_region")
    a.maps["cleaned"] = component_mask(labels, kept[0], fill=p.fill_holes)
