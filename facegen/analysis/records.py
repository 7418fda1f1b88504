"""The analysis's records: the face region, one step of the trace, and the Analysis itself.

Data only: this module imports no stage, so that every stage (and every front end) can use
these types without reaching the pipeline (:mod:`facegen.analysis.pipeline`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from facegen.errors import FaceGenError
from facegen.params import Params
from facegen.points import FeaturePoints

#: The stage names, in the order analyze() runs them.
STAGES: tuple[str, ...] = ("skin", "cleanup", "face", "maps", "eyes", "brows", "mouth",
                           "nose", "corrections")


@dataclass(frozen=True)
class FaceCandidate:
    """One candidate face.

    Attributes
    ----------
    box : (x0, y0, x1, y1)
        Pixel edges in the full image (floats; ``x1``/``y1`` exclusive).
    score : float
        Higher is better; the list from :func:`find_faces` is sorted by it. Skin components
        alone score below 1 (in the paper's order: accepted ones by size, then refused ones),
        cascade faces 1 and above, cascade faces on a skin component 2 and above.
    source : str
        ``"skin"`` (a skin component), ``"haar"`` (the cascades), ``"skin+haar"`` (both agree)
        or ``"user"`` (a box given to :func:`facegen.analyze`).
    index : int
        Position in the list (0 = best).
    detail : dict
        How it was found: ``skin_ratio``, ``area``, ``accepted``/``reason`` of the face-region
        test, ``cascade`` (frontal / profile), ``weight`` (the cascade's level weight),
        ``eyes`` (eye detections inside), ``skin_cover`` (skin share of the box).
    """

    box: tuple[float, float, float, float]
    score: float
    source: str
    index: int = 0
    detail: dict[str, Any] = field(default_factory=dict, compare=False, hash=False)

    @property
    def width(self) -> float:
        return float(self.box[2] - self.box[0])

    @property
    def height(self) -> float:
        return float(self.box[3] - self.box[1])

    @property
    def center(self) -> tuple[float, float]:
        return ((self.box[0] + self.box[2]) / 2.0, (self.box[1] + self.box[3]) / 2.0)

    def to_dict(self) -> dict[str, Any]:
        return {"box": [round(float(v), 2) for v in self.box], "score": round(self.score, 4),
                "source": self.source, "index": self.index,
                "detail": {k: (round(v, 4) if isinstance(v, float) else v)
                           for k, v in self.detail.items()}}


@dataclass(frozen=True)
class FaceRegion:
    """The face region of sections 2.3 and 3.1.

    Attributes
    ----------
    bbox : (x0, y0, x1, y1)
        Integer pixel box of the face, ``x1``/``y1`` exclusive (the ellipse cut at the neck).
    center : (cx, cy)
        Ellipse centre, pixels.
    axes : (ax, ay)
        Ellipse semi-axes: half the face width (horizontal) and half the face length, both
        enlarged by ``FaceRegionParams.margin``.
    top, bottom : int
        Top edge row of the face component and the neck-cut row (the ellipse's lowest row,
        or the jaw/neck junction when that is higher; see facegen.analysis.face_region).
    width, length : float
        Face width (the widest row) and length (``aspect_ratio * width``, or measured to the
        chin with ``length_mode="measured"``), without the margin.
    label : int
        Label of the connected component chosen (in ``maps["labels"]``).
    skin_ratio : float
        Share of skin pixels inside the ellipse.
    rank : int
        0 for the largest component; k when the fallback of the Conclusions took the k-th.
    """

    bbox: tuple[int, int, int, int]
    center: tuple[float, float]
    axes: tuple[float, float]
    top: int
    bottom: int
    width: float
    length: float
    label: int = 0
    skin_ratio: float = 1.0
    rank: int = 0

    @property
    def ellipse(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """``(center, axes)``, as API.md names it."""
        return self.center, self.axes

    def contains(self, points_xy: Any) -> np.ndarray:
        """Bool array: which ``(x, y)`` points lie inside (or on) the ellipse."""
        p = np.asarray(points_xy, dtype=np.float64).reshape(-1, 2)
        dx = (p[:, 0] - self.center[0]) / self.axes[0]
        dy = (p[:, 1] - self.center[1]) / self.axes[1]
        return dx * dx + dy * dy <= 1.0 + 1e-9

    def mask(self, shape: tuple[int, ...]) -> np.ndarray:
        """Bool ``(H, W)`` mask of the ellipse."""
        h, w = shape[:2]
        yy, xx = np.ogrid[:h, :w]
        dx = (xx - self.center[0]) / self.axes[0]
        dy = (yy - self.center[1]) / self.axes[1]
        return dx * dx + dy * dy <= 1.0

    def to_dict(self) -> dict[str, Any]:
        return {k: (list(v) if isinstance(v, tuple) else v)
                for k, v in dataclasses.asdict(self).items()}


@dataclass(frozen=True)
class TraceStep:
    """One step of a point's history: the candidate a rule found, or a correction."""

    point: str
    rule: str             # e.g. "eye rule 1", "brow rule 4", "Table 1"
    action: str           # "candidate", "corrected", "kept", "gave up"
    xy: tuple[float, float] | None = None
    before: tuple[float, float] | None = None
    note: str = ""


@dataclass
class Analysis:
    """Everything :func:`analyze` found, stage by stage.

    Attributes
    ----------
    image : ndarray of uint8 (H, W, 3)
    params : Params
    maps : dict str -> ndarray
        Every intermediate map: bool masks (``skin_locus``, ``skin_white``, ``skin_rgb``,
        ``skin_cbcr``, ``skin``, ``cleaned``, ``face_mask``, ``lip_color``...) and float32
        maps (``eyemap``, ``mouthmap``, ``sobel``...). At the working size (``work_image``;
        the photo itself up to ``work.max_size``).
    face : FaceRegion or None
    points : FeaturePoints
    timings : dict str -> float
        Seconds per stage.
    trace : list of TraceStep
        Why each point is where it is.
    info : dict
        Small per-stage facts (component areas, eta of Eq. 10, candidate list...).
    errors : list of FaceGenError
        With ``partial=True``, the stages that gave up.
    faces : list of FaceCandidate
        The candidate faces of the photo (:func:`facegen.find_faces`), best first.
    face_index : int or None
        Which of them this analysis is of (-1: a box the caller gave; None: none found).
    scale : float
        Working size / full size (``maps`` are at working size; ``points``, ``face`` and
        ``trace`` in full-image coordinates; ``info`` in working coordinates, like the maps).
    origin : (x0, y0)
        Full-image pixel of the working copy's top-left corner (a crop on large photos).
    work : Analysis or None
        The analysis of the working copy itself (its stages' own view); None when this *is*
        the working analysis.

    Notes
    -----
    On a photo no larger than ``work.max_size`` the working copy is the photo itself (scale 1,
    origin (0, 0)): the paper's behaviour at its own image sizes.
    """

    image: np.ndarray
    params: Params
    maps: dict[str, np.ndarray] = field(default_factory=dict)
    face: FaceRegion | None = None
    points: FeaturePoints = field(default_factory=FeaturePoints)
    timings: dict[str, float] = field(default_factory=dict)
    trace: list[TraceStep] = field(default_factory=list)
    info: dict[str, Any] = field(default_factory=dict)
    errors: list[FaceGenError] = field(default_factory=list)
    done: tuple[str, ...] = ()
    faces: list[Any] = field(default_factory=list)
    face_index: int | None = None
    geometry: Any = None
    work: Analysis | None = None

    @property
    def scale(self) -> float:
        """Working size / full size (x axis; the y axis differs by rounding only)."""
        return 1.0 if self.geometry is None else float(self.geometry.sx)

    @property
    def scale_xy(self) -> tuple[float, float]:
        g = self.geometry
        return (1.0, 1.0) if g is None else (float(g.sx), float(g.sy))

    @property
    def origin(self) -> tuple[int, int]:
        return (0, 0) if self.geometry is None else self.geometry.origin

    @property
    def angle(self) -> float:
        """Degrees the working copy is turned (counter-clockwise on screen) to stand a tilted
        face upright (``work.derotate``; 0: not turned)."""
        return 0.0 if self.geometry is None else float(self.geometry.angle)

    @property
    def work_image(self) -> np.ndarray:
        """The RGB working copy the maps align with (``image`` itself at scale 1)."""
        return self.image if self.work is None else self.work.image

    def to_work(self, xy: Any) -> np.ndarray:
        """Full-image ``(x, y)`` points -> the maps' (working) coordinates."""
        return np.asarray(xy, np.float64) if self.geometry is None else \
            self.geometry.to_work(xy)

    def at_work_size(self, array: np.ndarray) -> np.ndarray:
        """A full-image array (a mask, a map, an image) cropped and scaled like the working
        copy, so that it lines up with ``maps`` (bool arrays stay bool)."""
        if self.geometry is None:
            return array
        if array.dtype == bool:
            return self.geometry.apply(array.astype(np.uint8) * 255) >= 128
        return self.geometry.apply(array)

    def to_full(self, xy: Any) -> np.ndarray:
        """Working ``(x, y)`` points (the maps') -> full-image coordinates."""
        return np.asarray(xy, np.float64) if self.geometry is None else \
            self.geometry.to_full(xy)

    def picture(self) -> np.ndarray:
        """The photo (shrunk for display) with the face region's ellipse and the feature
        points (:mod:`facegen.display`): what Jupyter shows."""
        import cv2

        from facegen.display import draw_points, shrink

        img, s = shrink(self.image)
        if self.face is not None:
            (cx, cy), (ax, ay) = self.face.center, self.face.axes
            cv2.ellipse(img, (round(cx * s), round(cy * s)), (round(ax * s), round(ay * s)), 0,
                        0, 360, (255, 215, 0), max(1, round(max(img.shape) / 320)), cv2.LINE_AA)
        from facegen.points import POINT_SPECS

        return draw_points(img, dict(self.points),
                           {n: POINT_SPECS[n].group for n in self.points}, scale=s)

    def _repr_png_(self) -> bytes:
        from facegen.display import png_bytes

        return png_bytes(self.picture())

    def _repr_html_(self) -> str:
        from facegen.display import html_figure

        h, w = self.image.shape[:2]
        found = "no face region" if self.face is None else "face region (yellow)"
        return html_figure(self.picture(), f"{w}x{h}: {found}, {len(self.points)} points"
                           + (f", {len(self.errors)} stage(s) gave up" if self.errors else ""))

    def copy(self) -> Analysis:
        """A shallow copy: new containers, the same arrays (stages never write in place)."""
        return dataclasses.replace(
            self, maps=dict(self.maps), timings=dict(self.timings), trace=list(self.trace),
            info=dict(self.info), errors=list(self.errors))

    def trace_of(self, point: str) -> list[TraceStep]:
        return [t for t in self.trace if t.point == point]

    @property
    def ok(self) -> bool:
        return not self.errors


def colour_image(a: Analysis) -> np.ndarray:
    """The RGB image the colour rules read: the colour-balanced working copy when the skin
    stage made one (``skin.constancy``), else ``a.image``."""
    return a.maps.get("balanced", a.image)




def blank_analysis(rgb: np.ndarray, params: Params) -> Analysis:
    """An empty Analysis of ``rgb`` as it is (no candidates, no working copy): what a stage
    function runs on when it is called without the pipeline."""
    return Analysis(image=rgb, params=params,
                    points=FeaturePoints(image={"width": rgb.shape[1], "height": rgb.shape[0]}))
