"""Helpers shared by the point stages: bands, components, and the rule trace."""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np

from facegen.analysis.cleanup import label_components
from facegen.analysis.face_region import ellipse_window
from facegen.errors import FeatureNotFoundError

XY = tuple[float, float]


def require_maps(a, feature: str, names: tuple[str, ...]) -> None:
    """Raise FeatureNotFoundError when a map the stage needs is missing."""
    missing = [n for n in names if n not in a.maps]
    if a.face is None:
        raise FeatureNotFoundError(feature, "no face region",
                                   "the face stage did not run or found no face")
    if missing:
        raise FeatureNotFoundError(feature, "maps missing",
                                   f"maps {', '.join(missing)} are missing: run the maps stage")


def require_points(a, feature: str, names: tuple[str, ...], rule: str) -> None:
    missing = [n for n in names if n not in a.points]
    if missing:
        raise FeatureNotFoundError(feature, rule,
                                   f"needs {', '.join(missing)}, which were not found")


def clip_box(box: tuple[float, float, float, float], shape: tuple[int, ...]
             ) -> tuple[int, int, int, int]:
    """Integer ``(x0, y0, x1, y1)`` (exclusive ends) clipped to the image; may be empty."""
    h, w = shape[:2]
    x0, y0, x1, y1 = box
    x0, y0 = max(0, int(np.floor(x0))), max(0, int(np.floor(y0)))
    x1, y1 = min(w, int(np.ceil(x1))), min(h, int(np.ceil(y1)))
    return x0, y0, max(x0, x1), max(y0, y1)


def ellipse_mask(face, box: tuple[int, int, int, int], scale: float = 1.0) -> np.ndarray:
    """Bool mask of the face ellipse (axes times ``scale``) over ``box``
    (:func:`facegen.analysis.face_region.ellipse_window`)."""
    return ellipse_window(box, face.center, (face.axes[0] * scale, face.axes[1] * scale))


def components(mask: np.ndarray, min_area: int = 1) -> list[dict[str, Any]]:
    """8-connected components of a bool mask (:func:`facegen.analysis.cleanup.label_components`)
    in label order: dicts with label, area, bbox (x0, y0, x1, y1 exclusive), centroid (x, y)
    and the label image under key ``labels`` (shared)."""
    labels, comps = label_components(mask, connectivity=8)
    return [{"label": c["label"], "area": c["area"], "bbox": c["bbox"],
             "centroid": c["centroid"], "labels": labels}
            for c in sorted(comps, key=lambda c: c["label"]) if c["area"] >= min_area]


def extreme_columns(mask: np.ndarray) -> tuple[int, int] | None:
    cols = np.flatnonzero(mask.any(axis=0))
    return (int(cols[0]), int(cols[-1])) if cols.size else None


def column_extent(mask: np.ndarray, col: int) -> tuple[int, int] | None:
    """First and last True row of column ``col`` (None if empty or outside)."""
    if not 0 <= col < mask.shape[1]:
        return None
    rows = np.flatnonzero(mask[:, col])
    return (int(rows[0]), int(rows[-1])) if rows.size else None


def band_columns_extent(mask: np.ndarray, col: int, half: int) -> tuple[int, int] | None:
    """Top and bottom True rows over the columns ``col - half .. col + half``."""
    c0, c1 = max(0, col - half), min(mask.shape[1], col + half + 1)
    if c0 >= c1:
        return None
    rows = np.flatnonzero(mask[:, c0:c1].any(axis=1))
    return (int(rows[0]), int(rows[-1])) if rows.size else None


def otsu_threshold(values: np.ndarray) -> float:
    """Otsu's threshold of a 1-D float array (0 when empty or constant)."""
    v = np.asarray(values, dtype=np.float32).ravel()
    if v.size == 0:
        return 0.0
    lo, hi = float(v.min()), float(v.max())
    if hi <= lo:
        return lo
    u8 = ((v - lo) * (255.0 / (hi - lo))).astype(np.uint8).reshape(-1, 1)
    t, _ = cv2.threshold(u8, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    return lo + float(t) * (hi - lo) / 255.0


class Tracer:
    """Collects point placements for one stage and writes them to the analysis.

    ``place`` records a candidate (the first placement of a point) or a correction (a later
    one that moved it); ``check`` records that a rule was applied and kept the point.
    """

    def __init__(self, a, source: str = "rule"):
        self.a = a
        self.source = source

    def place(self, name: str, xy: XY, rule: str, note: str = "") -> XY:
        from facegen.analysis.records import TraceStep

        xy = (float(xy[0]), float(xy[1]))
        before = self.a.points[name] if name in self.a.points else None
        action = "candidate" if before is None else "corrected"
        if before is not None and np.allclose(before, xy, atol=1e-6):
            action = "kept"
        self.a.trace.append(TraceStep(name, rule, action, xy, before, note))
        if action != "kept":
            self.a.points = self.a.points.with_points({name: xy}, source=self.source,
                                                      rule=rule)
        return xy

    def check(self, names, rule: str, note: str = "") -> None:
        from facegen.analysis.records import TraceStep

        for n in names:
            if n in self.a.points:
                self.a.trace.append(TraceStep(n, rule, "kept", self.a.points[n], None, note))

    def give_up(self, feature: str, rule: str, message: str, names=()) -> FeatureNotFoundError:
        from facegen.analysis.records import TraceStep

        for n in names or (feature,):
            self.a.trace.append(TraceStep(n, rule, "gave up", None, None, message))
        return FeatureNotFoundError(feature, rule, message)
