"""Small faces in group scenes: a face scaled down so that its outer eye corners lie ``eye_px``
apart, pasted between two other faces (scaled the same way) on a plain backdrop, with its
reference points mapped into the scene and the face box a detector would give (the box of its
reference points, a tenth larger on every side).

Used by tests/test_small_faces.py and benchmarks/bench_small_faces.py.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

import facegen
from facegen.points import FeaturePoints
from facegen.tools.evaluate import normalizer as eye_distance

REPO = Path(__file__).resolve().parent.parent
DEV_FACES = REPO.parent / "shared" / "dev_faces"


@dataclass(frozen=True)
class Source:
    name: str
    image: np.ndarray
    ref: FeaturePoints


@dataclass(frozen=True)
class Case:
    name: str
    eye_px: float
    image: np.ndarray
    ref: FeaturePoints
    box: tuple[float, float, float, float]
    neighbours: tuple[tuple[float, float, float, float], ...]   # the other faces' boxes


def synthetic_sources(level: str = "easy", count: int = 20) -> list[Source]:
    from facegen.tools.synthetic import load_set

    if not (REPO / "data_synthetic" / level).is_dir():
        return []
    return [Source(f"{level}/{f.name}", f.image, f.points)
            for f in list(load_set(level))[:count]]


def dev_sources() -> list[Source]:
    out = []
    if not DEV_FACES.is_dir():
        return out
    for ref in sorted(DEV_FACES.glob("*.ibug68.json")):
        img = ref.with_name(ref.name.replace(".ibug68.json", ".jpg"))
        p68 = np.asarray(json.loads(ref.read_text())["points68"], dtype=float)
        out.append(Source(f"dev/{img.stem}", facegen.load_image(img),
                          FeaturePoints.from_ibug68(p68)))
    return out


def face_box(ref: FeaturePoints, grow: float = 0.1) -> tuple[float, float, float, float]:
    """The box of the reference points, ``grow`` of its size larger on every side."""
    xy = ref.array()
    x0, y0 = xy.min(axis=0)
    x1, y1 = xy.max(axis=0)
    gx, gy = grow * (x1 - x0), grow * (y1 - y0)
    return (float(x0 - gx), float(y0 - gy), float(x1 + gx), float(y1 + gy))


def _scaled_crop(src: Source, eye_px: float):
    """The source around its face (half a box of margin), scaled to ``eye_px``; the crop, the
    scale and the crop's origin in the source."""
    s = eye_px / eye_distance(src.ref)
    x0, y0, x1, y1 = face_box(src.ref)
    mw, mh = 0.5 * (x1 - x0), 0.5 * (y1 - y0)
    h, w = src.image.shape[:2]
    c0, r0 = max(0, int(x0 - mw)), max(0, int(y0 - mh))
    c1, r1 = min(w, int(np.ceil(x1 + mw))), min(h, int(np.ceil(y1 + mh)))
    crop = src.image[r0:r1, c0:c1]
    size = (max(1, round(crop.shape[1] * s)), max(1, round(crop.shape[0] * s)))
    small = cv2.resize(crop, size, interpolation=cv2.INTER_AREA)
    return small, s, (c0, r0)


def _mapped(ref: FeaturePoints, s: float, origin, offset, shape) -> FeaturePoints:
    c0, r0 = origin
    ox, oy = offset
    return ref.mapped(lambda xy: ((xy[0] - c0) * s + ox, (xy[1] - r0) * s + oy),
                      image={"width": int(shape[1]), "height": int(shape[0])})


def group_scene(target: Source, neighbours: list[Source], eye_px: float,
                seed: int = 0) -> Case:
    """``target`` between ``neighbours`` (left, right), every face at ``eye_px``."""
    rng = np.random.default_rng(seed)
    parts = [_scaled_crop(s, eye_px) for s in [neighbours[0], target, *neighbours[1:]]]
    pad = max(8, int(eye_px))
    height = max(p[0].shape[0] for p in parts) + 2 * pad
    width = sum(p[0].shape[1] for p in parts) + pad * (len(parts) + 1)
    backdrop = rng.integers(60, 110, size=3)                 # a plain, not skin-coloured wall
    img = np.empty((height, width, 3), np.uint8)
    img[:] = backdrop.astype(np.uint8)
    img = np.clip(img.astype(np.int16) + rng.integers(-6, 7, img.shape), 0, 255).astype(np.uint8)
    x = pad
    boxes, refs = [], []
    for (crop, s, origin), src in zip(parts, [neighbours[0], target, *neighbours[1:]],
                                      strict=True):
        y = (height - crop.shape[0]) // 2
        img[y:y + crop.shape[0], x:x + crop.shape[1]] = crop
        ref = _mapped(src.ref, s, origin, (x, y), img.shape)
        refs.append(ref)
        boxes.append(face_box(ref))
        x += crop.shape[1] + pad
    return Case(f"{target.name}@{eye_px:g}px", float(eye_px), img, refs[1], boxes[1],
                (boxes[0], *boxes[2:]))


def cases(sources: list[Source], sizes, per_size: int | None = None) -> list[Case]:
    """Every source (or the first ``per_size``) at every size, its neighbours the next two
    sources."""
    out = []
    n = len(sources)
    if n < 3:
        return out
    for eye_px in sizes:
        for i, src in enumerate(sources[:per_size] if per_size else sources):
            nb = [sources[(i + 1) % n], sources[(i + 2) % n]]
            out.append(group_scene(src, nb, eye_px, seed=i))
    return out


def inside(points: FeaturePoints, box, slack: float = 0.25) -> list[str]:
    """The names of the points outside ``box`` enlarged by ``slack`` of its size."""
    x0, y0, x1, y1 = box
    mx, my = slack * (x1 - x0) / 2.0, slack * (y1 - y0) / 2.0
    return [n for n in points if not (x0 - mx <= points[n][0] <= x1 + mx
                                      and y0 - my <= points[n][1] <= y1 + my)]
