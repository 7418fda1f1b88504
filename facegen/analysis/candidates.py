"""Face candidates and the working resolution (ours: the photos people bring).

The paper analyses one face that fills a small photo. Real photos hold several people, hands
and necks, skin-coloured walls, and are 12 MP. Before the paper's stages run, this module

1. finds the **candidate faces** (:func:`find_faces`) on a small copy of the photo (long side
   ``work.detect_size``): every skin component that the paper's face-region test accepts
   (section 2.3 and the Conclusions' skin-ratio fallback, in the paper's order of size), and,
   with ``detect.prior = "haar"``, the faces that OpenCV's bundled Haar cascades see (frontal,
   profile both ways, confirmed by the eye and eyeglasses cascades). A cascade face that lies on
   a skin component is one candidate ("skin+haar"), the best; then cascade faces, then skin
   components alone;
2. chooses the **working geometry** (:func:`working_geometry`): photos whose long side is at
   most ``work.max_size`` are analysed as they are (the paper's behaviour at its own sizes);
   larger ones are cropped around the chosen face (``work.context`` face widths on each side)
   and scaled so that the face is ``work.face_width`` pixels wide. Every pixel threshold and
   structuring element of the paper then applies at that size, and the analysis costs the
   same for a 12 MP photo as for a 640x480 one.

Coordinates: boxes are ``(x0, y0, x1, y1)`` pixel *edges* of the full image (``x1``, ``y1``
exclusive); points are ``(x, y)`` with the centre of pixel ``[row, col]`` at ``(col, row)``.
The working copy maps a full-image point to ``((x - ox + 0.5) * sx - 0.5, (y - oy + 0.5) * sy
- 0.5)`` (``cv2.resize``'s pixel-centre convention), see :class:`WorkGeometry`.

References
----------
.. [1] C.-Y. Sheu, W.-T. Hsieh, Y.-W. Shou (2014), sections 2.2-2.3 and the Conclusions.
.. [2] P. Viola, M. Jones, "Rapid object detection using a boosted cascade of simple
   features", CVPR 2001 (the cascades that OpenCV ships).
"""

from __future__ import annotations

import math
import os
import threading
from collections.abc import Sequence
from typing import Any

import cv2
import numpy as np

from facegen.analysis.cleanup import cleanup_stage, component_mask
from facegen.analysis.face_region import refusal, region_of
from facegen.analysis.records import FaceCandidate, blank_analysis
from facegen.analysis.skin import skin_stage
from facegen.analysis.working import shrink
from facegen.errors import FaceNotFoundError, InvalidParamsError
from facegen.io import load_image, require_color
from facegen.params import DetectParams, Params

__all__ = [
    "FaceCandidate",

    "box_iou",
    "faces_to_use",
    "find_faces",
    "haar_faces",
    "select_face",

    "skin_candidates",

]


def box_iou(a: Sequence[float], b: Sequence[float]) -> float:
    """Intersection over union of two ``(x0, y0, x1, y1)`` boxes (0 when either is empty)."""
    ix = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    iy = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = ix * iy
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return float(inter / union) if union > 0 else 0.0


def _overlap(a: Sequence[float], b: Sequence[float]) -> float:
    """Share of box ``a`` inside box ``b``."""
    ix = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    iy = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    area = (a[2] - a[0]) * (a[3] - a[1])
    return float(ix * iy / area) if area > 0 else 0.0


# ---------------------------------------------------------------------------------------------
# the cascades
_CASCADES = {
    "frontal": "haarcascade_frontalface_alt2.xml",
    "profile": "haarcascade_profileface.xml",
    "eye": "haarcascade_eye.xml",
    "eyeglasses": "haarcascade_eye_tree_eyeglasses.xml",
}


#: Each thread's own cascades: one cv2.CascadeClassifier used by two threads at once fails
#: (OpenCV asserts in getScaleData), and the workbench analyses every session in its thread.
_THREAD_CASCADES = threading.local()


def _cascade(name: str) -> cv2.CascadeClassifier:
    """OpenCV's bundled cascade ``name``, loaded once per thread."""
    mine = getattr(_THREAD_CASCADES, "by_name", None)
    if mine is None:
        mine = _THREAD_CASCADES.by_name = {}
    c = mine.get(name)
    if c is not None:
        return c
    path = os.path.join(cv2.data.haarcascades, _CASCADES[name])
    c = cv2.CascadeClassifier(path)
    if c.empty():  # pragma: no cover - the wheel ships them
        raise FaceNotFoundError(f"OpenCV's {name} cascade could not be loaded from {path}; "
                                "reinstall opencv-contrib-python-headless", reason="no_cascade")
    mine[name] = c
    return c


Box = tuple[float, float, float, float]


def _detect(cascade: cv2.CascadeClassifier, gray: np.ndarray, min_size: int,
            neighbours: int = 3, scale_factor: float = 1.15) -> list[tuple[Box, float]]:
    rects, _, weights = cascade.detectMultiScale3(
        gray, scaleFactor=scale_factor, minNeighbors=neighbours, minSize=(min_size, min_size),
        outputRejectLevels=True)
    out = []
    for (x, y, w, h), wt in zip(np.asarray(rects).reshape(-1, 4),
                                np.asarray(weights, np.float64).reshape(-1), strict=True):
        out.append(((float(x), float(y), float(x + w), float(y + h)), float(wt)))
    return out


def haar_faces(rgb: np.ndarray, *, min_face: float = DetectParams.min_face,
               profile: bool = DetectParams.profile, eyes: bool = DetectParams.eyes,
               roll_step: float = DetectParams.roll_step,
               scale_factor: float = DetectParams.scale_factor) -> list[dict[str, Any]]:
    """Faces found by OpenCV's bundled Haar cascades on one (small) RGB image.

    Parameters
    ----------
    rgb : ndarray of uint8, shape (H, W, 3)
        Best a copy a few hundred pixels across (the cascades' cost grows with the pixels).
    min_face : float, optional
        Smallest face looked for, as a share of the short side (at least 24 px).
    profile : bool, optional
        When the frontal cascade finds no face: the profile cascade, on the image and on its
        mirror (turned heads).
    eyes : bool, optional
        Count the eye (and eyeglasses) cascade's detections in the upper part of each face.
    roll_step : float, optional
        When the upright frontal cascade finds no face: the frontal cascade on the image
        turned by +-1 and +-2 times this angle (degrees; 0: never), a tilted head.
    scale_factor : float, optional
        The step between the face cascades' window sizes (OpenCV's ``scaleFactor``).

    Returns
    -------
    list of dict
        ``box`` (x0, y0, x1, y1; for a turned detection the face's own box, upright in the
        face's frame, centred on the face), ``weight`` (the last stage's level weight: the
        cascade's confidence), ``cascade`` ("frontal" or "profile"), ``eyes`` (0, 1 or 2),
        ``roll`` (degrees, the eye line's angle, positive when the image-right eye is lower;
        from the two eyes when the eye cascades find both, else the turn it was found at),
        after non-maximum suppression (IoU 0.3), most confident first.

    Notes
    -----
    Viola and Jones [2]_, with the cascades OpenCV ships in ``cv2.data.haarcascades``; nothing
    is downloaded. The grey image is histogram-equalised first (the cascades were trained on
    equalised windows).
    """
    gray = cv2.equalizeHist(cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2GRAY))
    h, w = gray.shape
    min_size = max(24, int(round(min_face * min(h, w))))
    if min(h, w) < min_size:
        return []
    found = [{"box": b, "weight": wt, "cascade": "frontal", "turn": 0.0}
             for b, wt in _detect(_cascade("frontal"), gray, min_size,
                                  scale_factor=scale_factor)]
    turned = _Turns(gray)        # each turned copy made once, for faces and for eyes
    if roll_step > 0 and not found:
        for k in (1, -1, 2, -2):
            found += _turned_detections(turned, k * roll_step, min_size, scale_factor)
    if profile and not found:
        found += [{"box": b, "weight": wt - 1.0, "cascade": "profile"}
                  for b, wt in _detect(_cascade("profile"), gray, min_size,
                                       scale_factor=scale_factor)]
        flipped = np.ascontiguousarray(gray[:, ::-1])
        for (x0, y0, x1, y1), wt in _detect(_cascade("profile"), flipped, min_size,
                                            scale_factor=scale_factor):
            found.append({"box": (w - x1, y0, w - x0, y1), "weight": wt - 1.0,
                          "cascade": "profile"})
    found.sort(key=lambda f: -f["weight"])
    kept: list[dict[str, Any]] = []
    for f in found:                                   # non-maximum suppression
        if all(box_iou(f["box"], k["box"]) < 0.3 and _overlap(f["box"], k["box"]) < 0.6
               for k in kept):
            kept.append(f)
    for f in kept:
        turn = f.pop("turn", 0.0)
        vbox = f.pop("turned_box", f["box"])     # the box in the turned copy it was found on
        f["roll"] = turn
        if not eyes:
            f["eyes"] = 0
            continue
        centres = _eye_centres(turned.view(turn), vbox)
        f["eyes"] = min(2, len(centres))
        eye_roll = _eye_roll(centres)
        if eye_roll is not None:
            f["roll"] = turn + eye_roll
        elif roll_step > 0 and f["cascade"] == "frontal":
            # the eye cascades (upright, like the face cascade) miss a tilted face's eyes:
            # look for them on the turned copies, keep the turn that leaves them most level
            f["roll"] = _roll_from_turned_eyes(turned, f["box"], roll_step, default=turn)
    return kept


def _eye_roll(centres: list[tuple[float, float]]) -> float | None:
    """The eye line's angle (degrees) of two eye centres, None unless two within 30 deg."""
    if len(centres) != 2:
        return None
    (xa, ya), (xb, yb) = sorted(centres)
    r = math.degrees(math.atan2(yb - ya, xb - xa))
    return r if abs(r) <= 30.0 else None


def _roll_from_turned_eyes(turned: _Turns, box: Sequence[float], step: float, *,
                           default: float) -> float:
    """A face's roll from the eye cascades on copies turned by +-1 and +-2 ``step`` (the
    face's box turned with it): the turn plus the eye line's angle there, for the turn
    where the two eyes lie most level; ``default`` when no turn shows two eyes."""
    cx, cy = (box[0] + box[2]) / 2.0, (box[1] + box[3]) / 2.0
    hw, hh = (box[2] - box[0]) / 2.0, (box[3] - box[1]) / 2.0
    best, level = default, math.inf
    for k in (1, -1, 2, -2):
        t = k * step
        tx, ty = turned.forward(t) @ np.array([cx, cy, 1.0])
        r = _eye_roll(_eye_centres(turned.view(t), (tx - hw, ty - hh, tx + hw, ty + hh)))
        if r is not None and abs(r) < level:
            best, level = t + r, abs(r)
    return best


class _Turns:
    """Copies of a grey image turned about its centre (counter-clockwise on screen by the
    angle, so that a face whose roll is that angle comes upright), each made once."""

    def __init__(self, gray: np.ndarray):
        self.gray = gray
        self._views: dict[float, np.ndarray] = {0.0: gray}

    def forward(self, angle: float) -> np.ndarray:
        """The 2x3 map from the image to its copy turned by ``angle``."""
        h, w = self.gray.shape[:2]
        return cv2.getRotationMatrix2D(((w - 1) / 2.0, (h - 1) / 2.0), float(angle), 1.0)

    def view(self, angle: float) -> np.ndarray:
        angle = float(angle)
        if angle not in self._views:
            h, w = self.gray.shape[:2]
            self._views[angle] = cv2.warpAffine(self.gray, self.forward(angle), (w, h),
                                                flags=cv2.INTER_LINEAR,
                                                borderMode=cv2.BORDER_REPLICATE)
        return self._views[angle]


def _turned_detections(turned: _Turns, angle: float, min_size: int,
                       scale_factor: float = DetectParams.scale_factor) -> list[dict[str, Any]]:
    """Frontal detections on the copy turned by ``angle``: each box centred where the face
    lies in the image, its size kept (the face's own box), ``turn`` = ``angle``."""
    back = cv2.invertAffineTransform(turned.forward(angle))
    out = []
    for (x0, y0, x1, y1), wt in _detect(_cascade("frontal"), turned.view(angle), min_size,
                                        scale_factor=scale_factor):
        cx, cy = back @ np.array([(x0 + x1) / 2.0, (y0 + y1) / 2.0, 1.0])
        hw, hh = (x1 - x0) / 2.0, (y1 - y0) / 2.0
        out.append({"box": (cx - hw, cy - hh, cx + hw, cy + hh), "weight": wt - 0.5,
                    "cascade": "frontal", "turn": float(angle),
                    "turned_box": (x0, y0, x1, y1)})
    return out


def _eye_centres(gray: np.ndarray, box: Sequence[float]) -> list[tuple[float, float]]:
    """Eye detections' centres (at most one per fifth of the box's width) in the upper 60 %
    of a face box, either eye cascade; in ``gray``'s coordinates."""
    x0, y0, x1, y1 = (int(round(v)) for v in box)
    r0, c0 = max(0, y0), max(0, x0)
    roi = gray[r0:max(0, y0 + int(0.6 * (y1 - y0))), c0:max(0, x1)]
    if roi.size == 0:
        return []
    size = max(8, int(0.12 * (x1 - x0)))
    centres: list[tuple[float, float]] = []
    for name in ("eye", "eyeglasses"):
        for (ex0, ey0, ex1, ey1), _wt in _detect(_cascade(name), roi, size, neighbours=2):
            cx, cy = c0 + (ex0 + ex1) / 2.0, r0 + (ey0 + ey1) / 2.0
            if all(abs(cx - c[0]) > 0.2 * (x1 - x0) for c in centres):
                centres.append((cx, cy))
    return centres[:2] if len(centres) <= 2 else _two_level_eyes(centres)


def _two_level_eyes(centres: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Of three or more eye detections, the pair farthest apart across and most level."""
    best, score = centres[:2], -math.inf
    for i in range(len(centres)):
        for j in range(i + 1, len(centres)):
            (xa, ya), (xb, yb) = centres[i], centres[j]
            sc = abs(xb - xa) - 2.0 * abs(yb - ya)
            if sc > score:
                best, score = [centres[i], centres[j]], sc
    return best


# ---------------------------------------------------------------------------------------------
# skin components as candidates
def skin_candidates(rgb: np.ndarray, params: Params | None = None) -> tuple[list[dict], dict]:
    """The skin components of one (small) image with the paper's face-region test.

    Runs the skin stage (Eq. 1-6, with ``skin.constancy`` when set), the noise filtering of
    section 2.2 and, for every component that is kept, the face region and its skin ratio
    (section 2.3, the Conclusions' fallback).

    Returns
    -------
    candidates : list of dict
        ``box`` (the face region's box), ``area``, ``skin_ratio``, ``width``, ``accepted``,
        ``reason`` (as :func:`facegen.analysis.face_region.find_face_region` gives them), largest
        first.
    maps : dict
        ``skin`` and ``cleaned`` masks of the image (for the skin cover of cascade faces).
    """
    p = params or Params()
    a = blank_analysis(rgb, p)
    try:
        skin_stage(a)
        cleanup_stage(a)
    except FaceNotFoundError as exc:
        part = exc.partial if exc.partial is not None else a
        return [], {"skin": part.maps.get("skin")}
    skin = a.maps["skin"]
    fp = p.face
    out = []
    for comp in a.info.get("components", [])[:max(1, p.detect.max_faces)]:
        mask = component_mask(a.maps["labels"], comp, fill=True)
        region = region_of(mask, skin, params=fp, label=comp["label"])
        reason = refusal(region, comp, skin.shape, params=fp)
        out.append({"box": tuple(float(v) for v in region.bbox), "area": int(comp["area"]),
                    "skin_ratio": float(region.skin_ratio), "width": float(region.width),
                    "accepted": not reason, "reason": reason})
    return out, {"skin": skin, "cleaned": a.maps.get("cleaned")}


def _skin_cover(skin: np.ndarray | None, box: Sequence[float]) -> float:
    """Skin share of the central half of a box (the cheeks and nose of a cascade face)."""
    if skin is None:
        return 0.0
    x0, y0, x1, y1 = box
    cx, cy, hw, hh = (x0 + x1) / 2, (y0 + y1) / 2, (x1 - x0) / 4, (y1 - y0) / 4
    r0, r1 = max(0, int(cy - hh)), min(skin.shape[0], int(math.ceil(cy + hh)))
    c0, c1 = max(0, int(cx - hw)), min(skin.shape[1], int(math.ceil(cx + hw)))
    roi = skin[r0:r1, c0:c1]
    return float(roi.mean()) if roi.size else 0.0


def find_faces(image: Any, params: Params | None = None) -> list[FaceCandidate]:
    """The candidate faces of a photo, best first.

    Parameters
    ----------
    image : ndarray or path or bytes
        An RGB uint8 image or anything :func:`facegen.load_image` reads.
    params : Params, optional
        ``work.detect_size`` (the small copy), ``detect`` (the prior and its cascades) and the
        skin, cleanup and face-region stages (the skin components).

    Returns
    -------
    list of FaceCandidate
        In full-image coordinates, sorted by ``score``; empty when nothing looks like a face.

    Notes
    -----
    Without a prior (the paper) the order is the paper's: skin components that pass the
    face-region test by size, then the others (the analysis of such a photo is the paper's).
    With ``detect.prior = "haar"``, a cascade face scores ``1 + confidence + eyes + skin
    cover`` (each term in [0, 1)) and ``+1`` when a skin component holds it; a skin component
    that holds no cascade face keeps its score below 1.
    """
    rgb = image if (isinstance(image, np.ndarray) and image.dtype == np.uint8
                    and image.ndim == 3 and image.shape[2] == 3) else load_image(image)
    require_color(rgb, stage="face detection")
    p = params or Params()
    d: DetectParams = p.detect
    if d.prior not in ("none", "haar"):
        raise InvalidParamsError(f"detect.prior must be 'none' or 'haar', got {d.prior!r}")
    h, w = rgb.shape[:2]
    s = min(1.0, p.work.detect_size / max(h, w)) if p.work.enabled else 1.0
    small = _resize(rgb, s)
    sy, sx = small.shape[0] / h, small.shape[1] / w
    comps, maps = skin_candidates(small, p)
    biggest = max((c["area"] for c in comps), default=1)
    cands: list[dict[str, Any]] = []
    for c in comps:
        share = c["area"] / biggest
        score = (0.5 + 0.49 * share) if c["accepted"] else 0.49 * share * 0.5
        cands.append({"box": c["box"], "score": score, "source": "skin",
                      "detail": {"area": c["area"], "skin_ratio": c["skin_ratio"],
                                 "accepted": c["accepted"], "reason": c["reason"]}})
    if d.prior == "haar":
        ps = min(1.0, d.prior_size / max(small.shape[:2]))
        tiny = _resize(small, ps)
        k = small.shape[1] / tiny.shape[1]
        for f in haar_faces(tiny, min_face=d.min_face, profile=d.profile, eyes=d.eyes,
                            roll_step=d.roll_step, scale_factor=d.scale_factor):
            box = tuple(v * k for v in f["box"])
            cover = _skin_cover(maps.get("skin"), box)
            conf = 1.0 - math.exp(-max(0.0, f["weight"]) / 2.0)
            score = 1.0 + 0.4 * conf + 0.3 * f["eyes"] / 2.0 + 0.3 * min(1.0, cover / 0.6)
            detail = {"cascade": f["cascade"], "weight": f["weight"], "eyes": f["eyes"],
                      "skin_cover": cover, "roll": round(float(f["roll"]), 2)}
            # the skin component that holds this face, if any
            host = max((c for c in cands if c["source"] == "skin"),
                       key=lambda c: _overlap(box, c["box"]), default=None)
            source = "haar"
            if host is not None and _overlap(box, host["box"]) >= 0.6 and cover >= 0.2:
                source = "skin+haar"
                score += 1.0
                detail.update({k: v for k, v in host["detail"].items()})
                host["held"] = True
            cands.append({"box": box, "score": score, "source": source, "detail": detail})
        # a skin component holding a cascade face is that face; the cascade box is kept
        cands = [c for c in cands if not c.get("held")]
    cands.sort(key=lambda c: -c["score"])
    out = []
    for i, c in enumerate(cands[:max(1, d.max_faces)]):
        x0, y0, x1, y1 = c["box"]
        box = (x0 / sx, y0 / sy, x1 / sx, y1 / sy)
        out.append(FaceCandidate(box=tuple(round(float(v), 2) for v in box),
                                 score=float(c["score"]), source=c["source"], index=i,
                                 detail=c["detail"]))
    return out


def faces_to_use(faces: Sequence[FaceCandidate], how: str = "best") -> list[FaceCandidate]:
    """The candidates that ``facegen batch --faces`` works on.

    ``"best"``: the first; ``"largest"``: the one with the largest box among those that are
    faces; ``"all"``: every one that is a face. A candidate is a face when a cascade saw it
    (score >= 1) or, when no cascade ran or saw any, when it passed the paper's face-region
    test (``detail["accepted"]``); boxes that overlap a better one (IoU > 0.3) are the same
    face.
    """
    if not faces:
        return []
    if how == "best":
        return [faces[0]]
    seen = [c for c in faces if c.score >= 1.0]
    real = seen or [c for c in faces if c.detail.get("accepted")] or [faces[0]]
    kept: list[FaceCandidate] = []
    for c in real:
        if all(box_iou(c.box, k.box) <= 0.3 for k in kept):
            kept.append(c)
    if how == "largest":
        return [max(kept, key=lambda c: c.width * c.height)]
    if how == "all":
        return kept
    raise InvalidParamsError(f"faces must be best, largest or all, got {how!r}")


def _resize(rgb: np.ndarray, s: float) -> np.ndarray:
    if s == 1.0:
        return rgb
    h, w = rgb.shape[:2]
    return shrink(rgb, (max(1, int(round(w * s))), max(1, int(round(h * s)))), exact=False)


def select_face(faces: Sequence[FaceCandidate], face: Any,
                shape: Sequence[int]) -> FaceCandidate | None:
    """The candidate :func:`facegen.analyze` works on: ``None`` (the best, or none when
    ``faces`` is empty), an index into ``faces``, or an ``(x0, y0, x1, y1)`` box (a "user"
    candidate). Raises FaceNotFoundError for an index past the list and InvalidParamsError
    for a box that is not four numbers inside the image with x0 < x1 and y0 < y1."""
    if face is None:
        return faces[0] if faces else None
    if isinstance(face, (int, np.integer)) and not isinstance(face, bool):
        k = int(face)
        if not 0 <= k < len(faces):
            raise FaceNotFoundError(
                f"face {k} asked for, but {len(faces)} candidate face(s) were found"
                + (f" (0..{len(faces) - 1})" if faces else "") + "; use find_faces to list "
                "them, or pass a box (x0, y0, x1, y1)", reason="no_such_face")
        return faces[k]
    try:
        box = tuple(float(v) for v in face)
    except (TypeError, ValueError):
        raise InvalidParamsError(f"face must be an index or a box (x0, y0, x1, y1), "
                                 f"got {face!r}") from None
    h, w = shape[:2]
    if len(box) != 4 or not all(math.isfinite(v) for v in box) or not (
            box[0] < box[2] and box[1] < box[3]) or box[2] <= 0 or box[3] <= 0 or \
            box[0] >= w or box[1] >= h:
        raise InvalidParamsError(f"face box must be (x0, y0, x1, y1) with x0 < x1, y0 < y1 "
                                 f"overlapping the {w}x{h} image, got {face!r}")
    box = (max(0.0, box[0]), max(0.0, box[1]), min(float(w), box[2]), min(float(h), box[3]))
    return FaceCandidate(box=box, score=float("inf"), source="user", index=-1)




def cascade_face_in_box(rgb: np.ndarray, box: Sequence[float], params: Params | None = None,
                        *, slack: float = 0.25, face_px: float = 160.0) -> dict | None:
    """The cascade face inside a given face box (ours, robust mode): the frontal (then
    profile) cascade on the box enlarged by ``slack`` of its size, scaled so that the box is
    ``face_px`` wide (at most ``detect.prior_size`` on the long side).

    Returns the detection most inside the box as a dict of :func:`haar_faces` with ``box`` in
    ``rgb``'s pixels, or None (no detection at least half inside, or ``detect.prior`` is
    not ``"haar"``). A box a person gives says where the face is, not how the mean face shape
    sits in it; the cascade's own box does (the shape was fitted to it).
    """
    p = params or Params()
    d = p.detect
    if d.prior != "haar":
        return None
    x0, y0, x1, y1 = (float(v) for v in box)
    mx, my = slack * (x1 - x0) / 2.0, slack * (y1 - y0) / 2.0
    h, w = rgb.shape[:2]
    c0, r0 = max(0, int(x0 - mx)), max(0, int(y0 - my))
    c1, r1 = min(w, int(math.ceil(x1 + mx))), min(h, int(math.ceil(y1 + my)))
    if c1 - c0 < 8 or r1 - r0 < 8:
        return None
    crop = rgb[r0:r1, c0:c1]
    s = face_px / max(1.0, x1 - x0)
    s = min(s, d.prior_size / max(crop.shape[:2]))
    size = (max(1, int(round(crop.shape[1] * s))), max(1, int(round(crop.shape[0] * s))))
    small = cv2.resize(crop, size, interpolation=cv2.INTER_AREA if s < 1 else cv2.INTER_LINEAR)
    sx, sy = small.shape[1] / crop.shape[1], small.shape[0] / crop.shape[0]
    # faces of at least a third of the box (a neighbour at the margin is not this face)
    share = 0.35 * (x1 - x0) * sx / max(1, min(small.shape[:2]))
    found = haar_faces(small, min_face=min(1.0, max(d.min_face, share)), profile=d.profile,
                       eyes=d.eyes, roll_step=d.roll_step, scale_factor=d.scale_factor)
    best, best_w = None, 0.0
    bw, bh = x1 - x0, y1 - y0
    for f in found:
        fx0, fy0, fx1, fy1 = f["box"]
        full = (c0 + fx0 / sx, r0 + fy0 / sy, c0 + fx1 / sx, r0 + fy1 / sy)
        # where a face's cascade box lies in a box around the face (on the dev and synthetic
        # faces in their points' box: as wide, centred, its centre 0.15-0.2 box heights up;
        # a looser box holds it smaller): not a part of the face, not a neighbour
        cx = ((full[0] + full[2]) / 2.0 - (x0 + x1) / 2.0) / bw
        cy = ((full[1] + full[3]) / 2.0 - (y0 + y1) / 2.0) / bh
        width = (full[2] - full[0]) / bw
        if not (0.65 <= width <= 1.4 and abs(cx) <= 0.25 and -0.45 <= cy <= 0.15
                and _overlap(full, (x0, y0, x1, y1)) >= 0.5):
            continue
        if width > best_w:                 # the largest: a face, not an eye pair in it
            best, best_w = dict(f, box=full), width
    return best


#: where a frontal cascade's box lies in a face's box (the box of its 68 points, a tenth
#: larger on every side), measured on the dev and synthetic faces: its width, and its
#: centre's offset from the box's centre in box heights (the cascade's box is square)
CASCADE_IN_BOX = {"width": 1.04, "dy": -0.18}


def cascade_box_from_box(box: Sequence[float]) -> tuple[float, float, float, float] | None:
    """The box a frontal cascade would give for a face in ``box`` (:data:`CASCADE_IN_BOX`):
    the mean shape's prior when the cascades see no face inside a given box. None for a box
    whose proportions are not a face's (height 0.9-1.35 x its width): a looser box says
    where the face is, not where its features lie."""
    x0, y0, x1, y1 = (float(v) for v in box)
    if not 0.9 <= (y1 - y0) / max(1e-9, x1 - x0) <= 1.35:
        return None
    side = CASCADE_IN_BOX["width"] * (x1 - x0)
    cx, cy = (x0 + x1) / 2.0, (y0 + y1) / 2.0 + CASCADE_IN_BOX["dy"] * (y1 - y0)
    return (cx - side / 2.0, cy - side / 2.0, cx + side / 2.0, cy + side / 2.0)
