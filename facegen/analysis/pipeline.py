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
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from facegen.analysis.candidates import (
    cascade_box_from_box,
    cascade_face_in_box,
    find_faces,
    select_face,
)
from facegen.analysis.cleanup import cleanup_stage
from facegen.analysis.consistency import consistency_stage, make_deformable
from facegen.analysis.face_region import face_region_stage
from facegen.analysis.features.brows import brows_stage
from facegen.analysis.features.eyes import eyes_stage
from facegen.analysis.features.maps import maps_stage
from facegen.analysis.features.mouth import mouth_stage
from facegen.analysis.features.nose import nose_stage
from facegen.analysis.records import STAGES, Analysis, FaceRegion, TraceStep, blank_analysis
from facegen.analysis.skin import skin_stage
from facegen.analysis.working import working_geometry
from facegen.errors import FaceNotFoundError, FeatureNotFoundError
from facegen.io import load_image, require_color
from facegen.params import Params
from facegen.points import LOCATED_POINTS, FeaturePoints

#: stage -> the function that runs it on an Analysis (in place)
STAGE_FUNCTIONS: dict[str, Callable[[Analysis], None]] = {
    "skin": skin_stage,
    "cleanup": cleanup_stage,
    "face": face_region_stage,
    "maps": maps_stage,
    "eyes": eyes_stage,
    "brows": brows_stage,
    "mouth": mouth_stage,
    "nose": nose_stage,
}

#: What :func:`start` reads: the face candidates (``find_faces``: the small copy, the face
#: prior, the skin, cleanup and face-region stages on it) and the working copy around the
#: chosen face. A change to any of these sections reruns every stage.
START_PARAMS: tuple[str, ...] = ("work", "detect", "skin", "cleanup", "face")

#: Stage -> the parameters it reads: a whole ``Params`` section (``"eyes"``) or one field of
#: a section (``"eyes.canny_low"``), its own and those it borrows. The maps stage computes
#: Canny (eyes), the lip colour masks and MouthMap (mouth) and the vertical Sobel (nose).
STAGE_PARAMS: dict[str, tuple[str, ...]] = {
    "skin": ("skin",),
    "cleanup": ("cleanup",),
    "face": ("face",),
    "maps": ("eyes.canny_low", "eyes.canny_high",
             "mouth.lip_locus_upper", "mouth.lip_locus_lower", "mouth.min_r_minus_g",
             "mouth.min_r_minus_b", "mouth.min_g", "mouth.min_b", "mouth.eta_factor",
             "mouth.maps_below", "nose.sobel_ksize"),
    "eyes": ("eyes",),
    "brows": ("brows", "eyes"),
    "mouth": ("mouth",),
    "nose": ("nose",),
    "corrections": ("points",),
}

#: Sections that :func:`analyze` itself reads besides its stages (``points.consistency``
#: decides which failures are recovered at the corrections stage).
DRIVER_PARAMS: tuple[str, ...] = ("points",)


def _corrections_stage(a: Analysis) -> None:
    if a.params.points.consistency:
        consistency_stage(a)
    before = set(a.points)
    a.points = a.points.with_corrections(brow_mask=a.maps.get("brow_mask"))
    for name in a.points:
        if name not in before:
            a.trace.append(TraceStep(name, "Table 1", "candidate", a.points[name]))
    if a.params.points.consistency:
        make_deformable(a)


def _as_rgb(image: Any) -> np.ndarray:
    rgb = image if (isinstance(image, np.ndarray) and image.dtype == np.uint8
                    and image.ndim == 3 and image.shape[2] == 3) else load_image(image)
    require_color(rgb)
    return rgb


def start(image: Any, params: Params | None = None, *, face: Any = None,
          faces: Any = None) -> Analysis:
    """An empty Analysis of ``image``, with its candidate faces and its working copy.

    ``image`` is loaded with :func:`load_image` unless it is an RGB uint8 array already
    (InvalidImageError for grayscale input). :func:`facegen.find_faces` lists the candidates
    (``faces``: a list it gave for this image and these parameters, not found again);
    ``face`` (None: the best; an index; an ``(x0, y0, x1, y1)`` box) chooses the one to
    analyse, and :func:`facegen.analysis.working.working_geometry` the working copy the stages run
    on.
    """
    rgb = _as_rgb(image)
    p = params or Params()
    faces = find_faces(rgb, p) if faces is None else list(faces)
    chosen = select_face(faces, face, rgb.shape)
    geometry = working_geometry(rgb.shape, chosen, p.work)
    work = blank_analysis(geometry.apply(rgb), p)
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
            work.info["face_box"] = tuple(float(v) for v in chosen.box)   # full image
            # and a face prior (the centre the colours are read from, the skin's bound, the
            # region when the skin makes none, the mean shape's place): the cascade's face
            # inside the box when it sees one, else the box a cascade would give there
            # (a box of other proportions: itself, for the skin steps only)
            if p.detect.prior == "haar":
                seen = cascade_face_in_box(rgb, chosen.box, p)
                prior = seen["box"] if seen is not None else cascade_box_from_box(chosen.box)
                if prior is None:
                    work.info["face_prior"] = work.info["face_target"]
                    work.info["face_prior_cascade"] = "user"
                else:
                    work.info["face_prior"] = tuple(float(v)
                                                    for v in geometry.box_to_work(prior))
                    work.info["face_prior_cascade"] = ("frontal" if seen is None
                                                       else seen["cascade"])
                work.info["face_prior_from"] = "cascade" if seen is not None else "box"
    work.info["geometry"] = {"crop": list(geometry.crop), "size": list(geometry.size),
                             "scale": [geometry.sx, geometry.sy], "angle": geometry.angle}
    outer = blank_analysis(rgb, p)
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
    if g.angle == 0:     # g.to_full's arithmetic on two floats, without numpy's per-call cost
        ox, oy = g.origin
        return (float((float(xy[0]) + 0.5) / g.sx - 0.5 + ox),
                float((float(xy[1]) + 0.5) / g.sy - 0.5 + oy))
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
    fn = _corrections_stage if name == "corrections" else STAGE_FUNCTIONS[name]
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
        Stage parameters; ``Params()`` (the robust mode) when omitted (``Params.paper()``:
        the paper's, ``Params.classic()``: its rules with our departures, no detector).
    face : int or (x0, y0, x1, y1), optional
        Which face: an index into the candidates of :func:`facegen.find_faces` (0 = the best,
        the default) or a box in full-image pixels. The analysis runs on a working copy
        around it (``a.scale``, ``a.origin``; see :mod:`facegen.analysis.candidates`).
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
        if not a.points.missing(LOCATED_POINTS):
            w = a.work if a.work is not None else a
            w.info["recovered_errors"] = [str(e) for e in w.errors]
            w.errors = []
            a = _wrap(a, w) if a.work is not None else a
        elif not partial:
            raise a.errors[0]
    return keep_inside_box(a, partial=partial)


#: how far past a given face box a point may lie: the box enlarged by this share of its size
#: (half of it on each side)
BOX_SLACK = 0.25


def keep_inside_box(a: Analysis, *, partial: bool = True, slack: float = BOX_SLACK) -> Analysis:
    """With a face box given (``analyze(img, face=(x0, y0, x1, y1))``), no point outside the
    box enlarged by ``slack`` of its size: such a point was found on something else (another
    face, a collar), so it is removed and a FeatureNotFoundError (rule ``"outside the face
    box"``) says which; raised unless ``partial``. Without a given box, ``a`` unchanged."""
    w = a.work if a.work is not None else a
    box = w.info.get("face_box")
    if box is None or not len(a.points):
        return a
    x0, y0, x1, y1 = box
    mx, my = slack * (x1 - x0) / 2.0, slack * (y1 - y0) / 2.0
    out = [n for n in a.points
           if not (x0 - mx <= a.points[n][0] <= x1 + mx and y0 - my <= a.points[n][1] <= y1 + my)]
    if not out:
        return a
    w.points = w.points.without(out)
    w.info["outside_box"] = sorted(out)
    err = FeatureNotFoundError(
        ", ".join(sorted(out)), "outside the face box",
        f"{len(out)} point(s) lay outside the given face box enlarged by {slack:.0%}")
    w.errors.append(err)
    a = _wrap(a, w) if a.work is not None else a
    if not partial:
        err.partial = a
        raise err
    return a
