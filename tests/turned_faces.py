"""Hard point sets for the deformation: turned, rolled, small faces with narrow and closed eyes,
as a 68-point detector gives them.

A 3D 68-point face (iBUG order; our own anatomical estimate in millimetres: x to the image's
right, y down, z towards the camera, origin between the eyes) is rotated by yaw and roll
(and a little pitch), projected with a weak perspective (camera 600 mm away), and scaled so
that the outer eye corners lie ``size`` px apart; coordinates are rounded to whole pixels.
The jaw points are replaced by the silhouette the turned head shows: at each jaw point's
height, the extreme (across the image) of a horizontal arc through that jaw point and the
face's front, rotated like the face (on the far side the outline moves in front of the
jaw, and the nose tip and the far eye's outer corner come close to it). The eyes are
scaled from wide open (1.3) to closed (0: the lid points on the corner line) and past it
(-0.15).

``cases()`` yields :class:`Case` (name, image shape, (68, 2) points); ``dev_turned()`` adds
the dev faces' own turned head (``../shared/dev_faces/df_img59``) when present, rolled and
shrunk the same way.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

DEV = Path(__file__).resolve().parent.parent.parent / "shared" / "dev_faces"

# fmt: off
#: The 3D face, iBUG-68 order, millimetres (x right in the image, y down, z to the camera).
FACE3D = np.array([
    # jaw 0-16 (image left = the subject's right, round the chin)
    (-72, 5, -85), (-71, 22, -80), (-68, 38, -72), (-63, 54, -60), (-55, 68, -45),
    (-45, 80, -30), (-33, 90, -15), (-18, 96, -5), (0, 98, 0), (18, 96, -5), (33, 90, -15),
    (45, 80, -30), (55, 68, -45), (63, 54, -60), (68, 38, -72), (71, 22, -80), (72, 5, -85),
    # brows 17-26
    (-58, -22, -22), (-48, -31, -10), (-36, -34, -3), (-24, -33, 2), (-12, -29, 5),
    (12, -29, 5), (24, -33, 2), (36, -34, -3), (48, -31, -10), (58, -22, -22),
    # nose ridge 27-30, nostrils 31-35
    (0, -15, 8), (0, -3, 14), (0, 9, 20), (0, 21, 27),
    (-13, 31, 8), (-7, 33, 12), (0, 35, 15), (7, 33, 12), (13, 31, 8),
    # eyes 36-41 (image left), 42-47
    (-45, 0, -12), (-37, -6, -6), (-27, -6, -4), (-17, 0, -4), (-27, 4, -5), (-37, 4, -7),
    (17, 0, -4), (27, -6, -4), (37, -6, -6), (45, 0, -12), (37, 4, -7), (27, 4, -5),
    # outer lip 48-59
    (-25, 58, -5), (-16, 53, 5), (-7, 50, 10), (0, 51, 11), (7, 50, 10), (16, 53, 5),
    (25, 58, -5), (16, 65, 4), (7, 68, 8), (0, 69, 9), (-7, 68, 8), (-16, 65, 4),
    # inner lip 60-67
    (-21, 58, -2), (-7, 56, 8), (0, 56, 9), (7, 56, 8), (21, 58, -2), (7, 59, 8),
    (0, 60, 9), (-7, 59, 8),
], dtype=np.float64)
# fmt: on

#: The lid points and the corners they are measured from.
LIDS = {37: (36, 39), 38: (36, 39), 40: (36, 39), 41: (36, 39),
        43: (42, 45), 44: (42, 45), 46: (42, 45), 47: (42, 45)}
FRONT_Z = 5.0          # the face's front (cheeks, chin) at the jaw points' heights
CAMERA = 600.0         # mm from the eyes' plane


@dataclass(frozen=True)
class Case:
    name: str
    shape: tuple[int, int, int]
    points: np.ndarray          # (68, 2), whole pixels


def _rotation(yaw: float, roll: float, pitch: float) -> np.ndarray:
    a, b, c = np.radians([yaw, roll, pitch])
    ry = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    rx = np.array([[1, 0, 0], [0, np.cos(c), -np.sin(c)], [0, np.sin(c), np.cos(c)]])
    rz = np.array([[np.cos(b), -np.sin(b), 0], [np.sin(b), np.cos(b), 0], [0, 0, 1]])
    return rz @ rx @ ry


def _project(p3: np.ndarray) -> np.ndarray:
    s = CAMERA / (CAMERA - p3[:, 2])
    return p3[:, :2] * s[:, None]


def with_eyes(face: np.ndarray, openness: float) -> np.ndarray:
    """The face with each lid point's height above/below its corner line times
    ``openness`` (1: as modelled, 0: on the line, negative: past it)."""
    f = face.copy()
    for i, (a, b) in LIDS.items():
        t = (f[i, 0] - f[a, 0]) / (f[b, 0] - f[a, 0])
        on_line = f[a] + t * (f[b] - f[a])
        f[i, 1:] = on_line[1:] + openness * (f[i, 1:] - on_line[1:])
    return f


def silhouette_jaw(face: np.ndarray, rot: np.ndarray) -> np.ndarray:
    """The 2D jaw the turned head shows: for each jaw point, the extreme across the view of
    the arc at its height from the face's front round to it (and a little beyond), rotated
    by ``rot`` and projected; the 2D chin stays the chin's projection."""
    out = np.empty((17, 2))
    phi = np.linspace(0.0, np.pi / 2 + 0.35, 64)
    for k in range(17):
        x, y, z = face[k]
        if k == 8:
            out[k] = _project((rot @ face[k])[None])[0]
            continue
        side = np.sign(x)
        a, c = abs(x), FRONT_Z - z
        arc = np.stack([side * a * np.sin(phi), np.full_like(phi, y), z + c * np.cos(phi)],
                       axis=1)
        # the chin's neighbours: the arc from the front only as far as the point
        p2 = _project(arc @ rot.T)
        # the silhouette is the point farthest out across the face's own horizontal axis
        across = rot[:2, 0] / np.hypot(*rot[:2, 0])
        j = int(np.argmax(side * (p2 @ across)))
        out[k] = p2[j]
    return out


def project_face(yaw: float, roll: float, *, pitch: float = 0.0, openness: float = 1.0,
                 size: float = 60.0, margin: float = 1.6) -> Case:
    """One case: the face turned, projected, scaled to ``size`` px between the outer eye
    corners, rounded, on an image with ``margin`` face sizes of room."""
    face = with_eyes(FACE3D, openness)
    rot = _rotation(yaw, roll, pitch)
    p2 = _project(face @ rot.T)
    p2[:17] = silhouette_jaw(face, rot)
    frontal = _project(FACE3D @ _rotation(0, 0, 0).T)
    scale = size / float(np.hypot(*(frontal[45] - frontal[36])))
    p2 = p2 * scale
    lo, hi = p2.min(axis=0), p2.max(axis=0)
    pad = margin * 0.5 * float((hi - lo).max())
    p2 = p2 - lo + pad
    w = int(np.ceil(p2[:, 0].max() + pad)) + 1
    h = int(np.ceil(p2[:, 1].max() + pad)) + 1
    name = f"yaw{yaw:+.0f}_roll{roll:+.0f}_pitch{pitch:+.0f}_eyes{openness:.2f}_size{size:.0f}"
    return Case(name, (h, w, 3), np.round(p2))


def cases(*, sizes=(15, 24, 40, 90), yaws=(-60, -45, -30, -15, 0, 15, 30, 45, 60),
          rolls=(-45, -20, 0, 20, 45), eyes=(1.3, 1.0, 0.5, 0.2, 0.0, -0.15)) -> list[Case]:
    """A few hundred hard cases: every yaw with every roll (eyes open, at a size of the
    cycle), and every eye openness with a cycle of yaws, rolls and sizes, and a pitch of
    +-10 degrees on every third."""
    out = []
    n = 0
    for yaw in yaws:
        for roll in rolls:
            for size in sizes:
                eye = eyes[n % len(eyes)]
                pitch = (-10.0, 0.0, 10.0)[n % 3]
                out.append(project_face(yaw, roll, pitch=pitch, openness=eye, size=size))
                n += 1
    for eye in eyes:
        for yaw in (-60, -30, 0, 45):
            size = sizes[n % len(sizes)]
            roll = rolls[n % len(rolls)]
            out.append(project_face(yaw, roll, openness=eye, size=size))
            n += 1
    return out


def dev_turned() -> list[Case]:
    """The dev faces' turned head (df_img59's 68 points), as found, rolled by +-30 and +-45
    degrees and shrunk to 15-40 px between the eye corners (rounded); [] when absent."""
    ref = DEV / "df_img59.ibug68.json"
    if not ref.exists():
        return []
    p = np.asarray(json.loads(ref.read_text())["points68"], dtype=np.float64)
    out = [Case("df_img59", (int(p[:, 1].max() * 1.3) + 50, int(p[:, 0].max() * 1.3) + 50, 3),
                p)]
    for roll in (-45, -30, 30, 45):
        for size in (15, 24, 40):
            c = p.mean(axis=0)
            a = np.radians(roll)
            r = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
            q = (p - c) @ r.T
            q *= size / float(np.hypot(*(q[45] - q[36])))
            lo, hi = q.min(axis=0), q.max(axis=0)
            pad = 0.8 * float((hi - lo).max())
            q = np.round(q - lo + pad)
            shape = (int(q[:, 1].max() + pad) + 1, int(q[:, 0].max() + pad) + 1, 3)
            out.append(Case(f"df_img59_roll{roll:+d}_size{size}", shape, q))
    return out


def image_for(case: Case, seed: int = 0) -> np.ndarray:
    """A textured image of the case's size (smooth noise and a face-coloured disc), so that
    a warp changes pixels."""
    h, w = case.shape[:2]
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:h, 0:w]
    base = 128 + 60 * np.sin(xx / 3.1) * np.cos(yy / 4.3)
    img = np.stack([base, 0.8 * base + 20, 0.6 * base + 30], axis=2)
    img += rng.normal(0, 8, img.shape)
    return np.clip(img, 0, 255).astype(np.uint8)
