"""Hard but plausible faces, built by transforming real 68-point sets and synthetic truth.

Real photos make a mesh fail where the face is rolled by 25-35 degrees, turned
(the nose tip three or more times closer to one jaw side than to the other) or cropped tight.
The dev faces are frontal and roomy, so these cases are built from their 68 points (and,
where ../shared is absent, from the committed synthetic faces' true points):

``roll``       rotated about the face centre by +-25 and +-45 degrees;
``turn``       one side foreshortened about the nose tip (across the face frame) until the
               nose-to-jaw distances are 1:2 or 1:4, as a turned head shows them;
``scale``      0.25x and 4x;
``crop``       shifted until the jaw (or the brows) lie 2 px from the image border, on each
               side, and all four at once (a tight face crop);
``open``       the lower lip, the chin and the lower jaw moved down by 0.35 lip lengths;
combinations   rolled 30 degrees and cropped tight; turned 1:3 and rolled 25 degrees.

Every case is a ``Case(name, points, shape)``: FeaturePoints (the located points; generate
adds the Table 1 correction points) and an image shape that holds them.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from facegen.points import CORRECTION_POINTS, FeaturePoints

REPO = Path(__file__).resolve().parent.parent
DEV_FACES = REPO.parent / "shared" / "dev_faces"
SYNTHETIC = REPO / "data_synthetic"

# iBUG 68 indices
JAW = list(range(0, 17))
BROWS = list(range(17, 27))
NOSE_TIP = 30
LOWER_LIP = [54, 55, 56, 57, 58, 59, 60, 64, 65, 66, 67]
LOWER_LIP_INNER = [65, 66, 67]


@dataclass
class Case:
    name: str
    points: FeaturePoints
    shape: tuple[int, int, int]


def dev_faces68() -> list[tuple[str, np.ndarray]]:
    """(name, (68, 2)) of the dev faces; empty when ../shared is absent."""
    if not DEV_FACES.exists():
        return []
    return [(p.name.split(".")[0], np.asarray(json.loads(p.read_text())["points68"], float))
            for p in sorted(DEV_FACES.glob("*.ibug68.json"))]


def synthetic_faces(names=("easy_0000", "easy_0005", "easy_0011")) -> list[tuple[str, dict]]:
    """(name, {point: (x, y)}) of committed synthetic faces' true located points."""
    out = []
    for n in names:
        d = json.loads((SYNTHETIC / n.split("_")[0] / f"{n}.json").read_text())
        pts = {k: tuple(v) for k, v in d["points"].items() if k not in CORRECTION_POINTS}
        out.append((n, pts))
    return out


def _frame(eye_r: np.ndarray, eye_l: np.ndarray):
    u = eye_l - eye_r
    u = u / np.hypot(*u)
    return u, np.array([-u[1], u[0]])


class FaceFrame:
    """A point set with the indices a transform needs: 68 points or named points."""

    def __init__(self, name, pts):
        self.name = name
        if isinstance(pts, np.ndarray):
            self.xy = pts.astype(float).copy()
            self.names = None
        else:
            self.names = list(pts)
            self.xy = np.array([pts[n] for n in self.names], float)

    def idx(self, which):
        if self.names is None:
            return {"jaw": JAW, "brows": BROWS, "nose": [NOSE_TIP], "eye_r": list(range(36, 42)),
                    "eye_l": list(range(42, 48)), "lower": LOWER_LIP + list(range(5, 12)),
                    "chin": [8], "lip": [48, 54], "top_lip": [51]}[which]
        n = self.names
        sel = {"jaw": [k for k in n if k.startswith(("brow_r_outer", "brow_l_outer",
                                                       "face_bottom"))],
               "brows": [k for k in n if k.startswith("brow_")],
               "nose": ["nose_center"],
               "eye_r": ["eye_r_inner", "eye_r_outer"], "eye_l": ["eye_l_inner", "eye_l_outer"],
               "lower": [k for k in n if k in ("mouth_bottom", "mouth_r_lower", "mouth_l_lower",
                                               "face_bottom")],
               "chin": ["face_bottom"], "lip": ["mouth_r_corner", "mouth_l_corner"],
               "top_lip": ["mouth_top"]}[which]
        return [n.index(k) for k in sel]

    def points(self, xy) -> FeaturePoints:
        if self.names is None:
            return FeaturePoints.from_ibug68(xy)
        return FeaturePoints({k: tuple(p) for k, p in zip(self.names, xy, strict=True)},
                             default_source="manual")

    def frame(self, xy):
        return _frame(xy[self.idx("eye_r")].mean(0), xy[self.idx("eye_l")].mean(0))


def _place(face: FaceFrame, xy: np.ndarray, margin=(0.6, 0.6, 0.6, 0.6)):
    """Shift points onto an image with margins (left, top, right, bottom) in face widths."""
    lo, hi = xy.min(0), xy.max(0)
    fw = float((hi - lo).max())
    ml, mt, mr, mb = (m * fw for m in margin)
    xy = xy - lo + np.array([ml, mt])
    w = int(np.ceil(hi[0] - lo[0] + ml + mr)) + 1
    h = int(np.ceil(hi[1] - lo[1] + mt + mb)) + 1
    return xy, (h, w, 3)


def _roll(face, xy, deg):
    c = xy.mean(0)
    a = np.deg2rad(deg)
    rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    return (xy - c) @ rot.T + c


def turn(face, xy, ratio, side):
    """Foreshorten the ``side`` ("r": image left) half about the nose tip, across the face,
    so that nose-to-jaw distances become ``1 : ratio``."""
    u, _v = face.frame(xy)
    nose = xy[face.idx("nose")].mean(0)
    along = (xy - nose) @ u
    jaw = xy[face.idx("jaw")]
    ja = (jaw - nose) @ u
    near, far = (ja.min(), ja.max()) if side == "r" else (ja.max(), ja.min())
    f = abs(far) / ratio / max(abs(near), 1e-9)
    on = along < 0 if side == "r" else along > 0
    return xy - ((1 - f) * np.where(on, along, 0.0))[:, None] * u


def _open_mouth(face, xy, amount=0.35):
    _u, v = face.frame(xy)
    lip = np.hypot(*(xy[face.idx("lip")][1] - xy[face.idx("lip")][0]))
    out = xy.copy()
    idx = face.idx("lower")
    out[idx] += amount * lip * v
    if face.names is None:                    # the jaw opens less towards the ears
        for k, w in zip(range(2, 15), (0.1, 0.25, 0.45, 0.7, 0.9, 1, 1, 1, 0.9, 0.7, 0.45,
                                       0.25, 0.1), strict=True):
            if k not in idx:
                out[k] += w * amount * lip * v
    return out


def _crop(face, xy, sides, gap=2.0):
    """Place the face with its jaw (left/right/bottom) or brows (top) ``gap`` px from the
    border on ``sides`` (a string of l, t, r, b), with room on the others."""
    xy, shape = _place(face, xy)
    h, w = shape[:2]
    jaw, brows = xy[face.idx("jaw")], xy[face.idx("brows")]
    dx = dy = 0.0
    if "l" in sides:
        dx = gap - jaw[:, 0].min()
    if "t" in sides:
        dy = gap - brows[:, 1].min()
    xy = xy + [dx, dy]
    jaw, brows = xy[face.idx("jaw")], xy[face.idx("brows")]
    if "r" in sides:
        w = int(np.floor(jaw[:, 0].max() + gap)) + 1
        if "l" not in sides:
            xy[:, 0] += w - 1 - gap - jaw[:, 0].max()
    if "b" in sides:
        h = int(np.floor(jaw[:, 1].max() + gap)) + 1
    # points beyond the image (other parts of the 68: none; brows above a tight top) stay on
    xy[:, 0] = np.clip(xy[:, 0], 0, w - 1)
    xy[:, 1] = np.clip(xy[:, 1], 0, h - 1)
    return xy, (h, w, 3)


def cases_for(name: str, pts, *, quick: bool = False) -> list[Case]:
    """Every transformed case of one face (``quick``: one of each kind)."""
    face = FaceFrame(name, pts)
    xy0 = face.xy
    out: list[Case] = []

    def add(tag, xy, shape=None):
        if shape is None:
            xy, shape = _place(face, xy)
        out.append(Case(f"{name}:{tag}", face.points(xy), shape))

    rolls = (45, -45) if quick else (25, -25, 45, -45)
    for d in rolls:
        add(f"roll{d:+d}", _roll(face, xy0, d))
    for ratio in ((4,) if quick else (2, 4)):
        for side in ("r", "l"):
            add(f"turn{side}1:{ratio}", turn(face, xy0, ratio, side))
    for s in (0.25, 4.0):
        c = xy0.mean(0)
        add(f"scale{s:g}", (xy0 - c) * s + c)
    for sides in (("lt", "rb", "ltrb") if quick else ("l", "r", "t", "b", "ltrb")):
        xy, shape = _crop(face, xy0, sides)
        add(f"crop_{sides}", xy, shape)
    add("open", _open_mouth(face, xy0))
    if not quick:
        xy, shape = _crop(face, _roll(face, xy0, 30), "ltrb")
        add("roll+30_crop", xy, shape)
        add("turnr1:3_roll+25", _roll(face, turn(face, xy0, 3, "r"), 25))
    return out


def all_cases(*, quick: bool = False, dev: bool = True) -> list[Case]:
    faces = list(synthetic_faces())
    if dev:
        faces += dev_faces68()
    return [c for n, p in faces for c in cases_for(n, p, quick=quick)]


def texture(shape, seed=0) -> np.ndarray:
    """A smooth random RGB texture (every pixel distinct enough that a move shows)."""
    import cv2

    h, w = shape[:2]
    rng = np.random.default_rng(seed)
    small = rng.integers(0, 256, (max(h // 8, 2), max(w // 8, 2), 3), dtype=np.uint8)
    img = cv2.resize(small, (w, h), interpolation=cv2.INTER_CUBIC)
    noise = rng.integers(-20, 21, (h, w, 3))
    return np.clip(img.astype(int) + noise, 0, 255).astype(np.uint8)
