"""The analysis pipeline: the paper's left column, one stage at a time.

``analyze(image, params)`` runs every stage in order and returns an :class:`Analysis`. Each
stage is also callable alone through :func:`run_stage`, which returns a *new* Analysis (the
maps of earlier stages are shared, never copied or mutated), so a front end can cache each
stage on its own parameters and a late slider never recomputes an early stage::

    a0 = start(img, params)
    a1 = run_stage(a0, "skin")          # maps: skin_locus, skin_white, skin_rgb, skin_cbcr, skin
    a2 = run_stage(a1, "cleanup")       # maps: opened, closed, labels, cleaned
    ...

Stages, in order: ``skin`` (Eq. 1-6), ``cleanup`` (section 2.2), ``face`` (face region),
``maps`` (EyeMap Eq. 7, Canny, lip colour Eq. 8-9, MouthMap Eq. 10, Sobel), ``eyes``,
``brows``, ``mouth``, ``nose`` (section 3.1 rules) and ``corrections`` (Table 1).
"""

from __future__ import annotations

import dataclasses
import importlib
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .errors import FaceGenError, FaceNotFoundError, FeatureNotFoundError
from .io import load_image, require_color
from .params import Params
from .points import FeaturePoints

__all__ = ["STAGES", "Analysis", "FaceRegion", "TraceStep", "analyze", "colour_image",
           "run_stage", "start"]

#: The stage names, in the order analyze() runs them.
STAGES: tuple[str, ...] = ("skin", "cleanup", "face", "maps", "eyes", "brows", "mouth",
                           "nose", "corrections")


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
        or the jaw/neck junction when that is higher; see facegen.face_region).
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


#: stage -> (module, function); a stage's module is imported when the stage first runs, so
#: the early stages run even while a later stage's module is broken or absent
_STAGE_FUNCTIONS = {
    "skin": ("skin", "skin_stage"),
    "cleanup": ("cleanup", "cleanup_stage"),
    "face": ("face_region", "face_region_stage"),
    "maps": ("features.maps", "maps_stage"),
    "eyes": ("features.eyes", "eyes_stage"),
    "brows": ("features.brows", "brows_stage"),
    "mouth": ("features.mouth", "mouth_stage"),
    "nose": ("features.nose", "nose_stage"),
}


def _stage_function(name: str) -> Callable[[Analysis], None]:
    """The function of one stage, importing only its own module."""
    if name == "corrections":
        return _corrections_stage
    module, function = _STAGE_FUNCTIONS[name]
    return getattr(importlib.import_module(f"{__package__}.{module}"), function)


def _corrections_stage(a: Analysis) -> None:
    if a.params.points.consistency:
        from .consistency import consistency_stage
        consistency_stage(a)
    before = set(a.points)
    a.points = a.points.with_corrections(brow_mask=a.maps.get("brow_mask"))
    for name in a.points:
        if name not in before:
            a.trace.append(TraceStep(name, "Table 1", "candidate", a.points[name]))
    if a.params.points.consistency:
        from .consistency import make_deformable
        make_deformable(a)


def colour_image(a: Analysis) -> np.ndarray:
    """The RGB image the colour rules read: the colour-balanced working copy when the skin
    stage made one (``skin.constancy``), else ``a.image``."""
    return a.maps.get("balanced", a.image)


def _as_rgb(image: Any) -> np.ndarray:
    rgb = image if (isinstance(image, np.ndarray) and image.dtype == np.uint8
                    and image.ndim == 3 and image.shape[2] == 3) else load_image(image)
    require_color(rgb)
    return rgb


def _bare_start(rgb: np.ndarray, params: Params) -> Analysis:
    """An empty working Analysis of ``rgb`` as it is (no candidates, no working copy)."""
    return Analysis(image=rgb, params=params,
                    points=FeaturePoints(image={"width": rgb.shape[1], "height": rgb.shape[0]}))


def start(image: Any, params: Params | None = None, *, face: Any = None,
          faces: Any = None) -> Analysis:
    """An empty Analysis of ``image``, with its candidate faces and its working copy.

    ``image`` is loaded with :func:`load_image` unless it is an RGB uint8 array already
    (InvalidImageError for grayscale input). :func:`facegen.find_faces` lists the candidates
    (``faces``: a list it gave for this image and these parameters, not found again);
    ``face`` (None: the best; an index; an ``(x0, y0, x1, y1)`` box) chooses the one to
    analyse, and :func:`facegen.faces.working_geometry` the working copy the stages run on.
    """
    from .faces import find_faces, select_face, working_geometry

    rgb = _as_rgb(image)
    p = params or Params()
    faces = find_faces(rgb, p) if faces is None else list(faces)
    chosen = select_face(faces, face, rgb.shape)
    geometry = working_geometry(rgb.shape, chosen, p.work)
    work = _bare_start(geometry.apply(rgb), p)
    # the paper's own choice (the largest skin component that passes, on a photo analysed
    # whole) needs no target: the face stage makes it, with the fallback's trace
    if chosen is not None and (face is not None or chosen.source != "skin"
                               or not geometry.identity):
        box = geometry.box_to_work(chosen.box)
        work.info["face_target"] = tuple(float(v) for v in box)
        work.info["face_source"] = chosen.source
        if "haar" in chosen.source:          # a cascade's box: a face prior
            work.info["face_prior"] = work.info["face_target"]
            work.info["face_prior_cascade"] = chosen.detail.get("cascade", "frontal")
        elif chosen.source == "user":          # a box drawn around the face: a bound
            work.info["face_bound"] = work.info["face_target"]
    work.info["geometry"] = {"crop": list(geometry.crop), "size": list(geometry.size),
                             "scale": [geometry.sx, geometry.sy], "angle": geometry.angle}
    outer = _bare_start(rgb, p)
    outer.faces = list(faces)
    outer.face_index = None if chosen is None else chosen.index
    outer.geometry = geometry
    outer.work = work
    return _wrap(outer, work)


def _wrap(outer: Analysis, work: Analysis) -> Analysis:
    """``outer`` (the full-image analysis) showing the state of its working analysis
    ``work``: the same maps, info, timings and errors; face, points and trace in full-image
    coordinates."""
    g = outer.geometry
    out = dataclasses.replace(
        outer, params=work.params, maps=work.maps, info=work.info, timings=dict(work.timings),
        errors=list(work.errors), done=work.done, work=work)
    out.face = None if work.face is None else _face_to_full(work.face, g)
    out.points = _points_to_full(work.points, g, outer.image.shape)
    # stages only append to the trace: the steps converted for ``outer`` are reused
    prev, done = outer.work.trace if outer.work is not None else [], outer.trace
    n = len(done) if (len(done) == len(prev) <= len(work.trace)
                      and all(a is b for a, b in zip(prev, work.trace, strict=False))) else 0
    out.trace = list(done[:n]) + [_step_to_full(t, g) for t in work.trace[n:]]
    return out


def _xy_full(g, xy):
    if xy is None:
        return None
    x, y = g.to_full((float(xy[0]), float(xy[1])))
    return (float(x), float(y))


def _face_to_full(f: FaceRegion, g) -> FaceRegion:
    """The face region in full-image pixels; on a turned working copy its box holds the
    turned ellipse and top/bottom are the rows of the top and bottom of its axis."""
    if g.identity:
        return f
    x0, y0, x1, y1 = g.box_to_full(f.bbox)
    c = _xy_full(g, f.center)
    return dataclasses.replace(
        f, bbox=(int(np.floor(x0)), int(np.floor(y0)), int(np.ceil(x1)), int(np.ceil(y1))),
        center=c, axes=(f.axes[0] / g.sx, f.axes[1] / g.sy),
        top=int(round(_xy_full(g, (f.center[0], f.top))[1])),
        bottom=int(round(_xy_full(g, (f.center[0], f.bottom))[1])),
        width=f.width / g.sx, length=f.length / g.sy)


def _points_to_full(pts: FeaturePoints, g, shape) -> FeaturePoints:
    size = {"width": int(shape[1]), "height": int(shape[0])}
    if g.identity:
        return pts if pts.image == size else pts.with_image(size)
    return pts.mapped(lambda xy: _xy_full(g, xy), image=size)


def _step_to_full(t: TraceStep, g) -> TraceStep:
    if g.identity:
        return t
    return dataclasses.replace(t, xy=_xy_full(g, t.xy), before=_xy_full(g, t.before))


def run_stage(a: Analysis, name: str, params: Params | None = None) -> Analysis:
    """Run one stage on a copy of ``a`` and return the copy.

    ``params`` (optional) replaces ``a.params`` from this stage on. The stage runs on the
    working analysis (``a.work``) and the result shows it in full-image coordinates. Errors
    propagate (FaceNotFoundError, FeatureNotFoundError) with ``partial`` set to the copy as far
    as it got.
    """
    if name not in STAGES:
        raise ValueError(f"unknown stage {name!r}; stages are {', '.join(STAGES)}")
    if a.work is not None:
        try:
            w = run_stage(a.work, name, params)
        except (FaceNotFoundError, FeatureNotFoundError) as exc:
            if exc.partial is not None and exc.partial.work is None:
                exc.partial = _wrap(a, exc.partial)
            raise
        return _wrap(a, w)
    out = a.copy()
    if params is not None:
        out.params = params
    fn = _stage_function(name)
    t0 = time.perf_counter()
    try:
        fn(out)
    except (FaceNotFoundError, FeatureNotFoundError) as exc:
        out.timings[name] = time.perf_counter() - t0
        if exc.partial is None:
            exc.partial = out
        raise
    out.timings[name] = time.perf_counter() - t0
    out.done = out.done + (name,)
    return out


def analyze(image: Any, params: Params | None = None, *, face: Any = None,
            partial: bool = False, until: str | None = None, faces: Any = None) -> Analysis:
    """Run the analysis of the paper on one face photo.

    Parameters
    ----------
    image : ndarray or path or bytes
        An RGB uint8 image, or anything :func:`facegen.load_image` reads.
    params : Params, optional
        Stage parameters; today's defaults when omitted (``Params.paper()``: the paper's).
    face : int or (x0, y0, x1, y1), optional
        Which face: an index into the candidates of :func:`facegen.find_faces` (0 = the best,
        the default) or a box in full-image pixels. The analysis runs on a working copy
        around it (``a.scale``, ``a.origin``; see :mod:`facegen.faces`).
    partial : bool, optional
        When a feature stage gives up, record the error in ``Analysis.errors`` and go on
        with the stages that can still run, instead of raising. A missing face still
        raises (nothing after it can run).
    until : str, optional
        Stop after this stage.
    faces : list of FaceCandidate, optional
        The candidates :func:`facegen.find_faces` gave for this image with these
        parameters, so that analysing several faces of one photo finds them once
        (``face`` then indexes this list).

    Returns
    -------
    Analysis

    Raises
    ------
    InvalidImageError
        Not a colour image.
    FaceNotFoundError
        No skin, or no component that passes the face tests.
    FeatureNotFoundError
        A feature could not be located (unless ``partial``).
    """
    a = start(image, params, face=face, faces=faces)
    names = STAGES if until is None else STAGES[:STAGES.index(until) + 1]
    # with points.consistency a feature that gives up is estimated from the others (at the
    # corrections stage); its error is raised only when that fails too
    recover = a.params.points.consistency and "corrections" in names
    for name in names:
        try:
            a = run_stage(a, name)
        except FeatureNotFoundError as exc:
            if not (partial or recover):
                raise
            a = exc.partial
            exc.partial = None  # no reference cycle through the analysis
            w = a.work if a.work is not None else a
            w.errors.append(exc)
            w.done = w.done + (name,)
            a = _wrap(a, w) if a.work is not None else a
    if recover and a.errors:
        from .points import LOCATED_POINTS
        if not a.points.missing(LOCATED_POINTS):
            w = a.work if a.work is not None else a
            w.info["recovered_errors"] = [str(e) for e in w.errors]
            w.errors = []
            a = _wrap(a, w) if a.work is not None else a
        elif not partial:
            raise a.errors[0]
    return a
