"""Measures of a generated image against its input (ours).

:func:`outline_seam` is the hard edge the paper's Figure 5 shows ("the area to be deformed has
clear boundaries from the surroundings"): where a displacement stops without fading, the
pixels just inside the changed region differ from the input by as much as the move's own
texture; a move that fades smoothly to zero changes them by a grey level or two. It is
the interior crease's companion (:func:`facegen.deformation.mesh.crease`), which only sees
edges inside the mesh.
"""

from __future__ import annotations

import cv2
import numpy as np

from facegen.errors import InvalidImageError

__all__ = ["changed_band", "outline_seam"]


def changed_band(before: np.ndarray, after: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The per-pixel change (max over channels of ``|after - before|``) and the 1-px band
    just inside the border of the changed pixels (every changed region filled, holes
    included, then its outermost pixel ring).

    Returns
    -------
    diff : int16 ndarray (H, W)
    band : bool ndarray (H, W)
    """
    b, a = np.asarray(before), np.asarray(after)
    if b.shape != a.shape or b.ndim not in (2, 3):
        raise InvalidImageError(f"before and after must be images of one shape, got "
                                f"{b.shape} and {a.shape}")
    d = np.abs(a.astype(np.int16) - b.astype(np.int16))
    if d.ndim == 3:
        d = d.max(axis=2)
    m = (d > 0).astype(np.uint8)
    if not m.any():
        return d, np.zeros(m.shape, bool)
    contours, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    filled = np.zeros_like(m)
    cv2.drawContours(filled, contours, -1, 1, -1)
    band = filled.astype(bool) & ~cv2.erode(filled, np.ones((3, 3), np.uint8)).astype(bool)
    return d, band


def outline_seam(before: np.ndarray, after: np.ndarray, *, percentile: float = 95.0
                 ) -> float:
    """The band measure: the ``percentile`` (95th) of ``|after - before|`` (max over RGB,
    grey levels) in the 1-px band just inside the border of the changed pixels
    (:func:`changed_band`).

    About 2 where a move fades smoothly to zero, 15-40 at a hard edge; 0 when nothing
    changed. The same definition as ``expression_meter.outline_seam``.

    Parameters
    ----------
    before, after : uint8 ndarray (H, W, 3) or (H, W)
    percentile : float

    Returns
    -------
    float
    """
    d, band = changed_band(before, after)
    return float(np.percentile(d[band], percentile)) if band.any() else 0.0
