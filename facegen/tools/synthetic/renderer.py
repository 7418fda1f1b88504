"""The renderer: every shape an implicit function of face coordinates, seen through one
similarity transform, with the exact feature points."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from facegen.points import FeaturePoints, PointMeta, correction_points
from facegen.tools.synthetic.colour import kelvin_gains, lip_rgb
from facegen.tools.synthetic.params import IRIS_COLORS, SynthFace, SynthParams
from facegen.tools.synthetic.sampling import sample_params

# ------------------------------------------------------------------------------------------
# rendering


class _Canvas:
    """An RGB float image plus the face coordinates of each pixel centre."""

    def __init__(self, p: SynthParams):
        self.h, self.w = p.height, p.width
        self.scale = p.face_width_frac * p.width / 2.0          # px per face unit
        th = math.radians(p.roll_deg)
        c, s = math.cos(th), math.sin(th)
        self.A = self.scale * np.array([[c, -s], [s, c]])
        self.t = np.array([p.center_x_frac * p.width, p.center_y_frac * p.height])
        inv = np.linalg.inv(self.A)
        yy, xx = np.mgrid[0:self.h, 0:self.w].astype(np.float32)
        dx, dy = xx - np.float32(self.t[0]), yy - np.float32(self.t[1])
        self.X = (np.float32(inv[0, 0]) * dx + np.float32(inv[0, 1]) * dy).astype(np.float32)
        self.Y = (np.float32(inv[1, 0]) * dx + np.float32(inv[1, 1]) * dy).astype(np.float32)
        self.px = np.float32(1.0 / self.scale)                   # face units per pixel
        self.img = np.zeros((self.h, self.w, 3), np.float32)

    def to_image(self, pts) -> np.ndarray:
        """Face units (N, 2) -> image (x, y) (N, 2)."""
        p = np.asarray(pts, dtype=np.float64).reshape(-1, 2)
        return p @ self.A.T + self.t

    def roi(self, x0, y0, x1, y1):
        """Row/col slices of the image covering the face-unit box (with a margin)."""
        corners = self.to_image([[x0, y0], [x1, y0], [x0, y1], [x1, y1]])
        c0, r0 = np.floor(corners.min(axis=0)).astype(int) - 2
        c1, r1 = np.ceil(corners.max(axis=0)).astype(int) + 3
        return (slice(max(0, r0), max(0, min(self.h, r1))),
                slice(max(0, c0), max(0, min(self.w, c1))))

    def cov(self, d) -> np.ndarray:
        """Anti-aliased coverage from a signed distance in face units (inside > 0)."""
        return np.clip(d / self.px + 0.5, 0.0, 1.0).astype(np.float32)

    def paint(self, sl, alpha, color) -> None:
        a = alpha[..., None]
        col = np.asarray(color, np.float32)
        self.img[sl] = self.img[sl] * (1 - a) + col * a

    def multiply(self, sl, factor) -> None:
        f = np.asarray(factor, np.float32)
        self.img[sl] = self.img[sl] * (f[..., None] if f.ndim == 2 else f)

    def lines(self, polylines_face, thickness_px: float, shape_sl=None) -> np.ndarray:
        """Rasterise face-unit polylines (list of (N, 2) arrays) into a float coverage layer."""
        import cv2

        layer = np.zeros((self.h, self.w), np.uint8)
        shift = 4
        th = max(1, int(round(thickness_px)))
        pts = [np.round(self.to_image(pl) * (1 << shift)).astype(np.int32).reshape(-1, 1, 2)
               for pl in polylines_face]
        cv2.polylines(layer, pts, False, 255, th, cv2.LINE_AA, shift)
        return layer.astype(np.float32) / 255.0


def _ellipse_d(X, Y, cx, cy, ax, ay):
    """Approximate signed distance (face units, inside > 0) to an axis-aligned ellipse."""
    r = np.sqrt(((X - cx) / ax) ** 2 + ((Y - cy) / ay) ** 2)
    return (1.0 - r) * min(ax, ay)


def _rot_ellipse_d(X, Y, cx, cy, ax, ay, ang):
    c, s = math.cos(ang), math.sin(ang)
    u = (X - cx) * c + (Y - cy) * s
    v = -(X - cx) * s + (Y - cy) * c
    return _ellipse_d(u, v, 0.0, 0.0, ax, ay)


def _smooth(noise_rng, shape, cell, amp) -> np.ndarray:
    """Low-frequency noise: a coarse normal grid, bicubically enlarged."""
    import cv2

    h, w = shape
    gh, gw = max(2, h // cell + 2), max(2, w // cell + 2)
    coarse = noise_rng.standard_normal((gh, gw)).astype(np.float32)
    big = cv2.resize(coarse, (gw * cell, gh * cell), interpolation=cv2.INTER_CUBIC)
    return big[:h, :w] * np.float32(amp)


def _bump(t, p=1.0):
    return np.clip(4.0 * t * (1.0 - t), 0.0, None) ** p


class _Geometry:
    """Face-unit geometry of one face (both sides), and its exact points."""

    def __init__(self, p: SynthParams):
        self.p = p
        self.a = p.aspect
        # eyes: corners and lid curves, for s = -1 (subject's right, image left) and +1
        self.eye = {}
        for s in (-1, 1):
            xin, yin = s * p.eye_inner_x, p.eye_y
            xout, yout = s * (p.eye_inner_x + p.eye_width), p.eye_y - p.eye_tilt
            self.eye[s] = (xin, yin, xout, yout)
        self.brow = {}
        for s in (-1, 1):
            xin, yin, xout, yout = self.eye[s]
            bx0 = xin - s * 0.02
            by0 = yin - p.brow_gap
            bx1 = xout + s * p.brow_extra
            by1 = yout - p.brow_gap + 0.035
            self.brow[s] = (bx0, by0, bx1, by1)
        self.ncy = p.nose_y
        self.nostril = (0.07, 0.04, 0.021, math.radians(22))   # x, rx, ry, tilt
        self.ala_c = (p.nose_width - 0.062, p.nose_y - 0.025)
        self.ala_ax = (0.062, 0.058)

    # --- eyes
    def eye_t(self, s, X):
        xin, _, xout, _ = self.eye[s]
        return (X - xin) / (xout - xin)

    def lids(self, s, t):
        xin, yin, xout, yout = self.eye[s]
        line = yin + t * (yout - yin)
        up = line - self.p.eye_up * _bump(t, 0.75)
        lo = line + self.p.eye_down * _bump(t, 0.9)
        return up, lo

    def eye_points(self, s):
        xin, yin, xout, yout = self.eye[s]
        up, lo = self.lids(s, np.float64(0.5))
        xm = 0.5 * (xin + xout)
        return {"inner": (xin, yin), "outer": (xout, yout), "top": (xm, float(up)),
                "bottom": (xm, float(lo)), "iris": (xm, float(0.5 * (up + lo)) + 0.004)}

    # --- brows
    def brow_t(self, s, X):
        bx0, _, bx1, _ = self.brow[s]
        return (X - bx0) / (bx1 - bx0)

    def brow_edges(self, s, t):
        bx0, by0, bx1, by1 = self.brow[s]
        center = by0 + t * (by1 - by0) - self.p.brow_arch * np.clip(
            np.sin(np.pi * np.clip(t, 0, 1) ** 0.8), 0, None)
        tc = np.clip(t, 0.0, 1.0)
        thick = self.p.brow_thick * np.clip(tc / 0.07, 0, 1) ** 0.5 * (1 - tc) ** 0.55
        return center - 0.55 * thick, center + 0.45 * thick

    def brow_points(self, s):
        bx0, by0, bx1, by1 = self.brow[s]
        t = np.linspace(0.0, 1.0, 20001)
        up, _ = self.brow_edges(s, t)
        k = int(np.argmin(up))
        return {"inner": (bx0, by0), "outer": (bx1, by1),
                "top": (float(bx0 + t[k] * (bx1 - bx0)), float(up[k]))}

    # --- nose
    def nostrils(self):
        nx, rx, ry, tilt = self.nostril
        out = []
        for s in (-1, 1):
            out.append((s * nx, self.ncy, rx, ry, s * tilt))
        return out

    def nose_points(self):
        lows = []
        for _cx, cy, rx, ry, ang in self.nostrils():
            lows.append(cy + math.sqrt((rx * math.sin(ang)) ** 2 + (ry * math.cos(ang)) ** 2))
        nc = (0.0, max(lows))
        eye_line = np.mean([self.eye_points(s)[k][1] for s in (-1, 1)
                            for k in ("inner", "outer")])
        by = 0.5 * (eye_line + nc[1])
        ax = self.ala_c[0] + self.ala_ax[0]
        return {"center": nc, "r_wing": (-ax, self.ala_c[1]), "l_wing": (ax, self.ala_c[1]),
                "r_bridge": (-float(self.ridge_at(by)), by),
                "l_bridge": (float(self.ridge_at(by)), by)}

    def ridge_at(self, y):
        """Half width of the nose ridge at height y: narrow between the eyes, wider down."""
        eye_line = 0.5 * (self.eye[1][1] + self.eye[1][3])
        u = np.clip((y - eye_line) / (self.p.nose_y - eye_line), 0.0, 1.0)
        return self.p.ridge * (0.7 + 0.5 * u)

    # --- mouth
    def lip_curves(self, X):
        p = self.p
        u = np.clip(X / p.mouth_width, -1.0, 1.0)
        base = np.clip(1.0 - u * u, 0.0, None)
        bow = 0.3
        up = p.mouth_y - p.lip_up * base ** 0.8 * (1.0 - bow * np.exp(-(u / 0.16) ** 2))
        line = p.mouth_y + 0.006 * base
        lo = p.mouth_y + p.lip_down * base ** 0.6
        return up, line, lo

    def mouth_points(self):
        p = self.p
        w = p.mouth_width
        xs = np.array([-w, -w / 2, 0.0, w / 2, w])
        up, _, lo = self.lip_curves(xs)
        top, bottom = (0.0, float(up[2])), (0.0, float(lo[2]))
        return {"r_corner": (-w, p.mouth_y), "l_corner": (w, p.mouth_y), "top": top,
                "bottom": bottom, "center": (0.0, 0.5 * (top[1] + bottom[1])),
                "r_upper": (-w / 2, float(up[1])), "l_upper": (w / 2, float(up[3])),
                "r_lower": (-w / 2, float(lo[1])), "l_lower": (w / 2, float(lo[3]))}

    def located(self) -> dict[str, tuple[float, float]]:
        pts: dict[str, tuple[float, float]] = {}
        for s, side in ((-1, "r"), (1, "l")):
            e = self.eye_points(s)
            for k in ("inner", "outer", "top", "bottom"):
                pts[f"eye_{side}_{k}"] = e[k]
            b = self.brow_points(s)
            for k in ("inner", "outer", "top"):
                pts[f"brow_{side}_{k}"] = b[k]
        n = self.nose_points()
        pts["nose_center"] = n["center"]
        for k in ("r_wing", "l_wing", "r_bridge", "l_bridge"):
            pts[f"nose_{k}"] = n[k]
        for k, v in self.mouth_points().items():
            pts[f"mouth_{k}"] = v
        pts["face_bottom"] = (0.0, self.a)
        return pts


class _Scene:
    """What the parts of :func:`render` share while they draw one face, in drawing order.

    Attributes
    ----------
    cv, g, p : _Canvas, _Geometry, SynthParams
        The canvas, the face-unit geometry and the description of the face.
    rng : numpy.random.Generator
        The one random stream of the face; every part draws from it in a fixed order (so the
        parts must run in :func:`render`'s order for the same seed to give the same pixels).
    skin, hair : ndarray
        The skin and hair colours (float32 RGB).
    head : ndarray
        Coverage of everything of the person (float32), for the lighting.
    over : ndarray
        Coverage of what lies over the back hair (neck, shoulders, ears, face).
    hair_layer, hair_tex, beard_layer : ndarray
        Hair coverage, its low-frequency texture, beard coverage (float32).
    face_sl, face_cov : tuple of slice, ndarray
        The face oval's region and coverage (the true face mask comes from it).
    layers : dict
        The truth layers of :class:`SynthFace` as the parts make them.
    pupils, iris_r : list, float
        Pupil centres (image px) and the iris radius (face units), from the eyes.
    """

    def __init__(self, p: SynthParams):
        self.p = p
        self.cv = _Canvas(p)
        self.g = _Geometry(p)
        self.rng = np.random.default_rng([p.seed, 7919, p.width])
        self.skin = np.asarray(p.skin_rgb, np.float32)
        self.hair = np.asarray(p.hair_rgb, np.float32)
        shape = (self.cv.h, self.cv.w)
        self.head = np.zeros(shape, np.float32)
        self.over = np.zeros(shape, np.float32)
        self.hair_layer: np.ndarray | None = None    # set by _draw_back_hair
        self.hair_tex: np.ndarray | None = None
        self.beard_layer = np.zeros(shape, np.float32)
        self.face_sl: tuple[slice, slice] = (slice(0, 0), slice(0, 0))
        self.face_cov = np.zeros((0, 0), np.float32)
        self.layers: dict[str, np.ndarray] = {}
        self.pupils: list[list[float]] = []
        self.iris_r = 0.0


_FULL = (slice(None), slice(None))


def render(p: SynthParams) -> SynthFace:
    """Draw the face described by ``p``.

    The parts are drawn back to front, each by its own function: background, back hair,
    neck and shoulders, ears, head (the face oval's skin), nose, beard, eyes, brows, mouth,
    front hair, glasses; then the light on the person and the camera (exposure, white
    balance, grain); then the truth (points, mask, ellipse) from the geometry.

    Parameters
    ----------
    p : SynthParams
        From :func:`sample_params` (or built by hand).

    Returns
    -------
    SynthFace
        See :func:`render_face`.
    """
    sc = _Scene(p)
    _draw_background(sc)
    _draw_back_hair(sc)
    _draw_neck_and_shoulders(sc)
    _draw_ears(sc)
    _draw_head(sc)
    _draw_nose(sc)
    _draw_beard(sc)       # before the lips, so it never covers them
    _draw_eyes(sc)
    _draw_brows(sc)
    _draw_mouth(sc)
    _draw_front_hair(sc)
    _draw_glasses(sc)
    sc.layers["beard"] = sc.beard_layer > 0.5
    _apply_light(sc)
    image = _apply_camera(sc)
    return _truth(sc, image)


def _draw_background(sc: _Scene) -> None:
    """Background: a plain colour with a slight vertical gradient, a textured backdrop
    (stripes, checks and noise) or a skin-coloured one."""
    cv, p, rng = sc.cv, sc.p, sc.rng
    bg = np.asarray(p.background_rgb, np.float32)
    cv.img[:] = bg
    grad = 1.0 + 0.06 * (np.arange(cv.h, dtype=np.float32)[:, None] / cv.h - 0.5)
    cv.multiply(_FULL, grad * np.ones((1, cv.w), np.float32))
    if p.background == "textured":
        n1 = _smooth(rng, (cv.h, cv.w), max(4, cv.w // 40), 1.0)
        yy, xx = np.mgrid[0:cv.h, 0:cv.w].astype(np.float32)
        stripes = np.sin(xx * (2 * np.pi / max(6, cv.w / 24)) + 2.0 * n1)
        checks = np.sign(np.sin(yy * (2 * np.pi / max(8, cv.w / 10)))) * 0.5
        tex = 0.16 * stripes + 0.08 * checks + 0.06 * n1
        cv.img[:] = cv.img * (1.0 + tex[..., None])
        cv.img[..., 1] *= 1.0 + 0.08 * np.float32(stripes)
    elif p.background == "skin":
        cv.multiply(_FULL, 1.0 + _smooth(rng, (cv.h, cv.w), max(4, cv.w // 8), 0.04))
    else:
        _ = _smooth(rng, (cv.h, cv.w), max(4, cv.w // 8), 0.0)  # keep the stream aligned


def _draw_back_hair(sc: _Scene) -> None:
    """The hair behind the head (an ellipse, draped down to the shoulders when long) and the
    hair texture the front hair uses later."""
    cv, p = sc.cv, sc.p
    sc.hair_tex = _smooth(sc.rng, (cv.h, cv.w), max(3, int(cv.scale / 12)), 0.08)
    sl = cv.roi(-1.5, -1.8, 1.5, 2.0)
    Xs, Ys = cv.X[sl], cv.Y[sl]
    back = _ellipse_d(Xs, Ys, 0.0, -0.42, 1.13, 1.12)
    if p.hair_long:
        drape = np.minimum(np.minimum(1.16 - np.abs(Xs), Ys + 0.3),
                           1.75 + 0.1 * np.abs(Xs) - Ys)
        back = np.maximum(back, drape)
    back_cov = cv.cov(back)
    cv.paint(sl, back_cov, sc.hair * 0.94)
    sc.head[sl] = np.maximum(sc.head[sl], back_cov)
    sc.hair_layer = _full(cv, sl, back_cov)


def _draw_neck_and_shoulders(sc: _Scene) -> None:
    """The neck (shaded under the chin), then clothes over it and over the hair's ends."""
    cv, p = sc.cv, sc.p
    sl_n = cv.roi(-0.8, 0.6, 0.8, 2.4)
    Xs, Ys = cv.X[sl_n], cv.Y[sl_n]
    neck_hw = 0.5 + 0.1 * np.clip(Ys - 1.3, 0, None) ** 2
    neck = cv.cov(np.minimum(neck_hw - np.abs(Xs), Ys - 0.6))
    neck_shade = 0.64 + 0.24 * np.clip((Ys - p.aspect) / 0.4, 0, 1) ** 0.7   # chin shadow
    cv.paint(sl_n, neck, sc.skin * neck_shade[..., None])
    sc.head[sl_n] = np.maximum(sc.head[sl_n], neck)
    sc.over[sl_n] = np.maximum(sc.over[sl_n], neck)

    sl = cv.roi(-4, 1.6, 4, 4.5)
    Xs, Ys = cv.X[sl], cv.Y[sl]
    axs = np.abs(Xs)
    yb = 1.66 + 0.2 * np.minimum(axs, 1.2) ** 2 + 0.6 * np.clip(axs - 1.2, 0, None) ** 1.5
    shirt = cv.cov(Ys - yb)
    cv.paint(sl, shirt, p.clothes_rgb)
    sc.head[sl] = np.maximum(sc.head[sl], shirt)
    sc.over[sl] = np.maximum(sc.over[sl], shirt)


def _draw_ears(sc: _Scene) -> None:
    """Two ears: outline, the rim's shadow and the concha."""
    cv, skin = sc.cv, sc.skin
    for s in (-1, 1):
        sl = cv.roi(s * 1.0 - 0.25, -0.3, s * 1.0 + 0.25, 0.6)
        Xs, Ys = cv.X[sl], cv.Y[sl]
        ecx, ecy = s * 0.97, 0.15
        ear = cv.cov(_ellipse_d(Xs, Ys, ecx, ecy, 0.15, 0.29))
        cv.paint(sl, ear, skin * np.float32(0.93))
        inner = np.clip(1.0 - np.abs(_ellipse_d(Xs, Ys, ecx + s * 0.01, ecy + 0.01, 0.095, 0.2))
                        / 0.025, 0, 1) * ear
        cv.paint(sl, inner * 0.5, skin * np.float32(0.62))
        concha = cv.cov(_ellipse_d(Xs, Ys, ecx - s * 0.02, ecy + 0.04, 0.04, 0.08)) * ear
        cv.paint(sl, concha * 0.6, skin * np.float32(0.6))
        sc.head[sl] = np.maximum(sc.head[sl], ear)
        sc.over[sl] = np.maximum(sc.over[sl], ear)


def _draw_head(sc: _Scene) -> None:
    """The face oval's skin: blotches and pores, warm cheeks, a darker jaw; then everything
    over the back hair is taken out of the hair layer."""
    cv, p, rng = sc.cv, sc.p, sc.rng
    sl_f = cv.roi(-1.05, -p.aspect - 0.05, 1.05, p.aspect + 0.05)
    Xf, Yf = cv.X[sl_f], cv.Y[sl_f]
    face_d = _ellipse_d(Xf, Yf, 0.0, 0.0, 1.0, p.aspect)
    face_cov = cv.cov(face_d)
    blot = _smooth(rng, face_cov.shape, max(3, int(cv.scale / 3)), p.blotch)
    blot = blot + _smooth(rng, face_cov.shape, max(2, int(cv.scale / 40)), p.pores)
    tone = sc.skin[None, None, :] * (1.0 + blot[..., None])
    cheek = np.exp(-(((np.abs(Xf) - 0.52) / 0.22) ** 2 + ((Yf - 0.38) / 0.2) ** 2))
    tone = tone * (1.0 + cheek[..., None] * np.array([0.035, -0.01, -0.02], np.float32))
    jaw = np.clip((Yf - 0.9) / 0.4, 0, 1) * np.clip((np.abs(Xf) - 0.3) / 0.5, 0, 1)
    tone = tone * (1.0 - 0.05 * jaw[..., None])
    cv.paint(sl_f, face_cov, tone)
    sc.head[sl_f] = np.maximum(sc.head[sl_f], face_cov)
    sc.over[sl_f] = np.maximum(sc.over[sl_f], face_cov)
    sc.hair_layer = sc.hair_layer * (1.0 - sc.over)
    sc.face_sl, sc.face_cov = sl_f, face_cov


def _draw_nose(sc: _Scene) -> None:
    """The nose: ridge side shadows, tip highlight, alae with their creases, the shadow under
    the nose and the nostrils."""
    cv, g, p, skin = sc.cv, sc.g, sc.p, sc.skin
    eye_line = float(np.mean([g.eye[s][1] for s in (-1, 1)]))
    sl = cv.roi(-0.45, eye_line - 0.1, 0.45, p.nose_y + 0.2)
    Xs, Ys = cv.X[sl], cv.Y[sl]
    ax_ = np.abs(Xs)
    rw = g.ridge_at(Ys).astype(np.float32)
    vert = np.clip((Ys - (eye_line - 0.05)) / 0.15, 0, 1) * np.clip(
        (p.nose_y - 0.03 - Ys) / 0.06, 0, 1)
    edge = cv.cov(ax_ - rw)
    side_shadow = 0.26 * edge * np.exp(-np.clip(ax_ - rw, 0, None) / 0.045) * vert
    cv.multiply(sl, 1.0 - side_shadow)
    tip = np.exp(-((Xs / 0.06) ** 2 + ((Ys - (p.nose_y - 0.07)) / 0.05) ** 2))
    cv.multiply(sl, 1.0 + 0.06 * tip)
    under = np.exp(-((Xs / 0.14) ** 2 + ((Ys - (p.nose_y + 0.06)) / 0.035) ** 2))
    cv.multiply(sl, 1.0 - 0.12 * under)
    for s in (-1, 1):
        acx, acy = s * g.ala_c[0], g.ala_c[1]
        axx, axy = g.ala_ax
        d = _ellipse_d(Xs, Ys, acx, acy, axx, axy)
        ala_in = cv.cov(d)
        cv.multiply(sl, 1.0 - 0.1 * ala_in)
        outer = np.clip(((Xs - acx) * s / axx + 0.1) / 0.3, 0, 1) * np.clip(
            (Ys - (acy - 0.75 * axy)) / (0.3 * axy), 0, 1)
        crease = np.clip(1.0 - np.abs(d) / np.float32(0.009 + 0.7 * cv.px), 0, 1) * outer
        cv.multiply(sl, 1.0 - 0.55 * crease)
    nostrils = np.zeros(Xs.shape, np.float32)
    for cx, cy, rx, ry, ang in g.nostrils():
        nostrils = np.maximum(nostrils, cv.cov(_rot_ellipse_d(Xs, Ys, cx, cy, rx, ry, ang)))
    cv.paint(sl, nostrils, skin * np.float32(0.22))
    sc.layers["nostrils"] = _full_mask(cv, sl, nostrils)


def _draw_beard(sc: _Scene) -> None:
    """A stubble beard (when ``p.beard``): a shadow of varying density plus short hairs
    growing downwards and outwards."""
    cv, p, rng, hair = sc.cv, sc.p, sc.rng, sc.hair
    if not p.beard:
        return
    sl = cv.roi(-1.1, 0.2, 1.1, p.aspect + 0.3)
    Xs, Ys = cv.X[sl], cv.Y[sl]
    top0 = p.mouth_y - p.lip_up - 0.05
    beard_top = top0 + (0.3 - top0) * np.clip(np.abs(Xs) / 0.95, 0, 1) ** 1.5
    region = np.minimum(Ys - beard_top, _ellipse_d(Xs, Ys, 0, 0, 1.0, p.aspect) + 0.01)
    bcov = cv.cov(region)
    dens = 0.8 + 0.1 * _smooth(rng, bcov.shape, max(2, int(cv.scale / 8)), 1.0).clip(-1, 1)
    fade = np.clip((Ys - beard_top) / 0.08, 0, 1)
    beard_a = np.clip(bcov * fade * dens, 0, 1)
    cv.paint(sl, beard_a * 0.5, hair * 0.9)          # the shadow of the stubble
    n = int(2600 + 400 * rng.random())
    hx = rng.uniform(-1.0, 1.0, n)
    hy = rng.uniform(0.3, p.aspect + 0.02, n)
    ha = rng.uniform(-0.5, 0.5, n) + 0.6 * hx
    hl = rng.uniform(0.015, 0.035, n)
    hairs = [np.array([[hx[k], hy[k]], [hx[k] + math.sin(ha[k]) * hl[k],
                                         hy[k] + math.cos(ha[k]) * hl[k]]])
             for k in range(n)]
    st = cv.lines(hairs, max(1.0, cv.scale / 300))[sl]
    cv.paint(sl, np.clip(st * beard_a * 0.9, 0, 1), hair * 0.7)
    sc.beard_layer[sl] = np.maximum(beard_a * 0.5, st * beard_a)
    sc.head[sl] = np.maximum(sc.head[sl], bcov)


def _draw_eyes(sc: _Scene) -> None:
    """Both eyes: socket shading and lid crease, sclera (pink at the inner corner), iris with
    radial texture and a limbal ring, pupil, highlight, lid shadow, lash line, lower lid and
    a few lashes; the sclera, iris and pupil truth layers."""
    cv, g, p, skin, hair = sc.cv, sc.g, sc.p, sc.skin, sc.hair
    X, Y = cv.X, cv.Y
    sclera_all = np.zeros((cv.h, cv.w), bool)
    iris_all = np.zeros((cv.h, cv.w), bool)
    pupil_all = np.zeros((cv.h, cv.w), bool)
    iris_r = 0.41 * p.eye_width / 2.0 * 1.05
    pupils = []
    for s in (-1, 1):
        xin, yin, xout, yout = g.eye[s]
        sl = cv.roi(min(xin, xout) - 0.08, yout - 0.2, max(xin, xout) + 0.08, yin + 0.12)
        Xs, Ys = X[sl], Y[sl]
        t = g.eye_t(s, Xs)
        up, lo = g.lids(s, t)
        inside_t = np.minimum(t, 1 - t) * p.eye_width
        opening = cv.cov(np.minimum(np.minimum(Ys - up, lo - Ys), inside_t))
        # socket shading above the upper lid and the lid crease
        socket = np.exp(-(((Xs - 0.5 * (xin + xout)) / 0.26) ** 2 + ((Ys - up) / 0.1) ** 2))
        cv.multiply(sl, 1.0 - 0.08 * socket * (Ys < up))
        crease_y = up - 0.045 * _bump(np.clip(t, 0, 1), 0.6) - 0.012
        crease = np.clip(1.0 - np.abs(Ys - crease_y) / (0.008 + cv.px), 0, 1) * (
            (t > 0.05) & (t < 0.97))
        cv.multiply(sl, 1.0 - 0.22 * crease)
        # sclera, slightly shaded towards the corners, pink at the inner corner
        e = g.eye_points(s)
        icx, icy = e["iris"]
        sclera_col = np.array([238, 234, 228], np.float32) * (
            1.0 - 0.12 * np.clip(np.abs(t - 0.5) * 2, 0, 1) ** 2)[..., None]
        cv.paint(sl, opening, sclera_col)
        car = np.exp(-(((Xs - xin) / 0.03) ** 2 + ((Ys - yin) / 0.02) ** 2))
        cv.paint(sl, opening * car * 0.7, np.array([196, 120, 118], np.float32))
        # iris and pupil, clipped to the opening
        rr = np.sqrt((Xs - icx) ** 2 + (Ys - icy) ** 2)
        iris_c = cv.cov(iris_r - rr) * opening
        ang = np.arctan2(Ys - icy, Xs - icx)
        radial = 1.0 + 0.18 * np.sin(ang * 23 + s) * np.clip(rr / iris_r, 0.3, 1)
        icol = np.asarray(IRIS_COLORS[p.iris], np.float32)
        limbal = np.clip((rr / iris_r - 0.8) / 0.2, 0, 1)
        iris_col = icol * (radial * (1 - 0.5 * limbal))[..., None]
        cv.paint(sl, iris_c, iris_col)
        pupil_c = cv.cov(0.42 * iris_r - rr) * opening
        cv.paint(sl, pupil_c, np.array([10, 8, 8], np.float32))
        hl = cv.cov(0.16 * iris_r - np.sqrt((Xs - icx - 0.35 * iris_r) ** 2
                                            + (Ys - icy + 0.4 * iris_r) ** 2)) * opening
        cv.paint(sl, hl * 0.85, np.array([250, 250, 250], np.float32))
        # upper lid shadow on the eye, lash line above, lower lid line below
        lid_sh = np.clip(1.0 - (Ys - up) / 0.03, 0, 1) * opening
        cv.multiply(sl, 1.0 - 0.35 * lid_sh)
        lash_th = 0.016 + 0.006 * np.clip(t, 0, 1)
        lash = np.clip(np.minimum(up - Ys, Ys - (up - lash_th)) / cv.px + 0.5, 0, 1) * (
            np.clip(inside_t / cv.px + 0.5, 0, 1))
        cv.paint(sl, lash, np.minimum(hair, 40) * 0.5 + 6)
        lower = np.clip(np.minimum(Ys - lo, lo + 0.008 - Ys) / cv.px + 0.5, 0, 1) * (
            np.clip(inside_t / cv.px + 0.5, 0, 1))
        cv.paint(sl, lower * 0.6, skin * np.float32(0.5))
        # a few lashes at the outer half
        lashes = []
        for k in range(14):
            tt = 0.4 + 0.04 * k
            x0 = xin + tt * (xout - xin)
            y0 = float(g.lids(s, np.float64(tt))[0]) - 0.01
            lashes.append(np.array([[x0, y0], [x0 + s * 0.02 * (0.4 + tt), y0 - 0.03]]))
        lash_l = cv.lines(lashes, max(1.0, cv.scale / 260))[sl]
        cv.paint(sl, lash_l * 0.8, np.array([20, 16, 15], np.float32))
        sclera_all[sl] |= (opening > 0.5) & (iris_c < 0.5)
        iris_all[sl] |= (iris_c > 0.5) & (pupil_c < 0.5)
        pupil_all[sl] |= pupil_c > 0.5
        pupils.append(cv.to_image([[icx, icy]])[0].tolist())
    sc.layers.update(sclera=sclera_all, iris=iris_all, pupils=pupil_all)
    sc.pupils, sc.iris_r = pupils, iris_r


def _draw_brows(sc: _Scene) -> None:
    """Both brows: a dark fill plus hair-like strokes, both inside the brow band."""
    cv, g, p, rng, hair = sc.cv, sc.g, sc.p, sc.rng, sc.hair
    brows_all = np.zeros((cv.h, cv.w), bool)
    brow_col = np.minimum(hair, np.array([70, 56, 46], np.float32)) * 0.9
    if p.hair_color in ("blond", "grey"):
        brow_col = hair * 0.55
    for s in (-1, 1):
        bx0, by0, bx1, by1 = g.brow[s]
        sl = cv.roi(min(bx0, bx1) - 0.05, min(by0, by1) - p.brow_arch - 0.1,
                    max(bx0, bx1) + 0.05, max(by0, by1) + 0.08)
        Xs, Ys = cv.X[sl], cv.Y[sl]
        t = g.brow_t(s, Xs)
        bu, bl = g.brow_edges(s, t)
        band = cv.cov(np.minimum(np.minimum(Ys - bu, bl - Ys),
                                 np.minimum(t, 1 - t) * abs(bx1 - bx0)))
        cv.paint(sl, band * 0.72, brow_col)
        strokes = []
        n = int(140 + 40 * rng.random())
        ts = rng.random(n)
        fr = rng.random(n)
        lens = 0.05 + 0.04 * rng.random(n)
        tilt = 0.35 + 0.4 * rng.random(n)
        for k in range(n):
            tt = ts[k]
            x0 = bx0 + tt * (bx1 - bx0)
            u0, l0 = g.brow_edges(s, np.float64(tt))
            y0 = float(l0 - fr[k] * (l0 - u0))
            ang = tilt[k] * (1.0 - tt) + 0.15 * tt      # inner hairs rise, outer ones lie flat
            dx, dy = s * math.cos(ang) * lens[k], -math.sin(ang) * lens[k]
            strokes.append(np.array([[x0, y0], [x0 + 0.5 * dx, y0 + 0.6 * dy],
                                     [x0 + dx, y0 + dy * 0.9]]))
        st = cv.lines(strokes, max(1.0, cv.scale / 220))[sl]
        inside = cv.cov(np.minimum(np.minimum(Ys - bu, bl - Ys) + 0.008,
                                   np.minimum(t, 1 - t) * abs(bx1 - bx0) + 0.004))
        cv.paint(sl, st * inside * 0.9, brow_col * 0.55)
        brows_all[sl] |= band > 0.5
    sc.layers["brows"] = brows_all


def _draw_mouth(sc: _Scene) -> None:
    """The lips in lip colour (Eq. 8-9 holds on them), a highlight on the lower lip, the
    dark lip line and the corners."""
    cv, g, p = sc.cv, sc.g, sc.p
    lip = lip_rgb(p.skin_rgb, p.lip_redness).astype(np.float32)
    sl = cv.roi(-p.mouth_width - 0.05, p.mouth_y - p.lip_up - 0.05, p.mouth_width + 0.05,
                p.mouth_y + p.lip_down + 0.05)
    Xs, Ys = cv.X[sl], cv.Y[sl]
    up, line, lo = g.lip_curves(Xs)
    inside_x = p.mouth_width - np.abs(Xs)
    upper = cv.cov(np.minimum(np.minimum(Ys - up, line - Ys), inside_x))
    lower = cv.cov(np.minimum(np.minimum(Ys - line, lo - Ys), inside_x))
    cv.paint(sl, upper, lip * np.float32(0.9))
    lower_hl = np.exp(-((Xs / 0.14) ** 2 + ((Ys - (p.mouth_y + 0.55 * p.lip_down)) / 0.03) ** 2))
    cv.paint(sl, lower, lip * (1.0 + 0.08 * lower_hl)[..., None])
    lipline = np.clip(1.0 - np.abs(Ys - line) / (0.006 + 0.6 * cv.px), 0, 1) * np.clip(
        inside_x / cv.px + 0.5, 0, 1)
    cv.paint(sl, lipline * 0.85, lip * np.float32(0.4))
    for s in (-1, 1):
        cdot = np.exp(-(((Xs - s * p.mouth_width) / 0.02) ** 2 + ((Ys - p.mouth_y) / 0.012) ** 2))
        cv.multiply(sl, 1.0 - 0.35 * cdot)
    sc.layers["lips"] = _full_mask(cv, sl, np.maximum(upper, lower))


def _draw_front_hair(sc: _Scene) -> None:
    """The front hair: the hairline (or bangs over the forehead when ``p.hair_forehead``),
    then light and dark strands over all hair (arcs combed from a side parting, straight
    down the sides for long hair) and the hair texture; the hair truth layer."""
    cv, g, p, rng, hair = sc.cv, sc.g, sc.p, sc.rng, sc.hair
    sl = cv.roi(-1.3, -1.7, 1.3, 0.5)
    Xs, Ys = cv.X[sl], cv.Y[sl]
    ahx = np.abs(Xs)
    hairline = -0.76 + 0.3 * Xs ** 2 + 0.9 * np.clip((ahx - 0.74) / 0.24, 0, 1) ** 1.5
    if p.hair_forehead:
        brow_top = min(g.brow_points(s)["top"][1] for s in (-1, 1))
        edge_y = brow_top - 0.06 + 0.025 * np.sin(Xs * 31.0) + 0.015 * np.sin(Xs * 57.0 + 1.0)
        hairline = np.minimum(np.where(ahx < 0.8, edge_y + 0.06 * Xs ** 2, hairline),
                              np.maximum(hairline, edge_y + 0.06 * Xs ** 2))
    front = cv.cov(np.minimum(hairline - Ys, _ellipse_d(Xs, Ys, 0.0, -0.28, 1.16, 1.26)))
    cv.paint(sl, front, hair)
    sc.hair_layer = np.maximum(sc.hair_layer, _full(cv, sl, front))
    sc.head[sl] = np.maximum(sc.head[sl], front)
    strands, dark_strands = [], []
    ns = int(300 + 60 * rng.random())
    part = 0.18 * (1 if rng.random() < 0.5 else -1)
    radius = rng.uniform(0.2, 1.22, ns)
    spread = rng.uniform(0.55, 1.0, ns)
    side = np.where(rng.random(ns) < 0.5, -1.0, 1.0)
    wob = rng.uniform(-0.04, 0.04, ns)
    tone = rng.random(ns)
    for k in range(ns):
        t = np.linspace(0.0, 1.0, 16)
        phi = side[k] * (0.08 + spread[k] * 1.55 * t)          # angle from the top
        r = radius[k] * (1.0 + wob[k] * np.sin(7 * t))
        x = part * (1 - t) + r * np.sin(phi) * 1.0
        y = -0.36 - r * np.cos(phi) * 1.02
        pts_ = np.stack([x, y], axis=1)
        if p.hair_long and abs(pts_[-1, 0]) > 0.75:
            tail = np.stack([pts_[-1, 0] + side[k] * np.linspace(0, 0.08, 8),
                             pts_[-1, 1] + np.linspace(0, 1.9, 8)], axis=1)
            pts_ = np.concatenate([pts_, tail])
        (strands if tone[k] < 0.55 else dark_strands).append(pts_)
    if p.hair_forehead:
        for k in range(int(90 + 20 * rng.random())):
            x1 = rng.uniform(-0.95, 0.95)
            x0 = part + 0.35 * (x1 - part)
            pts_ = np.stack([np.linspace(x0, x1, 10),
                             np.linspace(-1.3, -0.2, 10) + 0.1 * np.sin(np.linspace(0, 2, 10))],
                            axis=1)
            (strands if k % 2 else dark_strands).append(pts_)
    lw = max(1.0, cv.scale / 160)
    light_col = hair * 1.35 + 22 if p.hair_color not in ("grey", "blond") else hair * 1.18
    hair_layer = sc.hair_layer
    cv.paint(_FULL, cv.lines(strands, lw) * hair_layer * 0.4, np.clip(light_col, 0, 255))
    cv.paint(_FULL, cv.lines(dark_strands, lw) * hair_layer * 0.45, hair * 0.55)
    cv.multiply(_FULL, 1.0 + 0.6 * sc.hair_tex * hair_layer)
    sc.layers["hair"] = hair_layer > 0.5


def _draw_glasses(sc: _Scene) -> None:
    """Glasses (when ``p.glasses``): two rounded-square lenses with a tint and a reflection,
    dark rims, arms to the ears and a bridge; the glasses truth layer."""
    cv, g, p = sc.cv, sc.g, sc.p
    X, Y = cv.X, cv.Y
    glasses_layer = np.zeros((cv.h, cv.w), bool)
    if p.glasses:
        frame_th = 0.028
        for s in (-1, 1):
            xin, yin, xout, yout = g.eye[s]
            gcx, gcy = 0.5 * (xin + xout), 0.5 * (yin + yout) - 0.005
            ghx, ghy = p.eye_width / 2 + 0.09, 0.155
            sl = cv.roi(gcx - ghx - 0.1, gcy - ghy - 0.1, gcx + ghx + 0.1, gcy + ghy + 0.1)
            Xs, Ys = X[sl], Y[sl]
            qx = np.abs(Xs - gcx) / ghx
            qy = np.abs(Ys - gcy) / ghy
            r4 = (qx ** 4 + qy ** 4) ** 0.25
            d = (1.0 - r4) * min(ghx, ghy)
            lens_ = cv.cov(d)
            cv.paint(sl, lens_ * 0.06, np.array([200, 215, 235], np.float32))
            refl = np.clip(1 - np.abs((Xs - gcx) + 0.7 * (Ys - gcy) - 0.04) / 0.03, 0, 1) * lens_
            cv.paint(sl, refl * 0.25, np.array([255, 255, 255], np.float32))
            rim = np.clip(1.0 - np.abs(d) / (frame_th / 2), 0, 1)
            cv.paint(sl, rim, np.array([28, 26, 30], np.float32))
            glasses_layer[sl] |= rim > 0.5
            arm = [np.array([[s * (p.eye_inner_x + p.eye_width + 0.09), gcy - 0.06],
                             [s * 0.97, gcy - 0.02]])]
            cv.paint(_FULL, cv.lines(arm, max(1.0, frame_th * cv.scale)), (28, 26, 30))
        bridge = [np.array([[-p.eye_inner_x + 0.09 - 0.005, g.eye[-1][1] - 0.06],
                            [0.0, g.eye[-1][1] - 0.085],
                            [p.eye_inner_x - 0.09 + 0.005, g.eye[1][1] - 0.06]])]
        br = cv.lines(bridge, max(1.0, frame_th * cv.scale))
        cv.paint(_FULL, br, (28, 26, 30))
        glasses_layer |= br > 0.5
    sc.layers["glasses"] = glasses_layer


def _apply_light(sc: _Scene) -> None:
    """Light on the person (``sc.head``): the normals of a head-sized ellipsoid, Lambert
    with wrap-around, between ``p.ambient`` and full light from ``p.light_angle_deg``."""
    cv, p = sc.cv, sc.p
    X, Y = cv.X, cv.Y
    L = _light_vector(p)
    r_clip = 0.985
    nx, ny = X.copy(), Y / np.float32(p.aspect)
    rad = np.sqrt(nx * nx + ny * ny)
    k = np.where(rad > r_clip, r_clip / np.maximum(rad, 1e-6), 1.0).astype(np.float32)
    nx, ny = nx * k, ny * k
    nz = np.sqrt(np.clip(1.0 - nx * nx - ny * ny, 0, None)) / 0.8
    nn = np.sqrt(nx * nx + ny * ny + nz * nz)
    ndl = (nx * L[0] + ny * L[1] + nz * L[2]) / nn
    wrap = 0.8
    diffuse = np.clip((ndl + wrap) / (1 + wrap), 0, 1)
    shade = p.ambient + (1.08 - p.ambient) * diffuse
    shade = 1.0 + sc.head * (shade.astype(np.float32) - 1.0)
    cv.multiply(_FULL, shade)


def _apply_camera(sc: _Scene) -> np.ndarray:
    """The camera: exposure, white balance (``p.color_temp_k``) and grain; the uint8 image."""
    cv, p = sc.cv, sc.p
    gains = kelvin_gains(p.color_temp_k).astype(np.float32) * np.float32(p.brightness)
    cv.img *= gains
    if p.grain > 0:
        cv.img += sc.rng.standard_normal(cv.img.shape, dtype=np.float32) * np.float32(p.grain)
    return np.clip(np.rint(cv.img), 0, 255).astype(np.uint8)


def _truth(sc: _Scene, image: np.ndarray) -> SynthFace:
    """The exact truth of the drawn face: the points (located, and Table 1's correction
    points on them), the face mask (the oval minus the hair), the ellipse; the SynthFace."""
    cv, g, p = sc.cv, sc.g, sc.p
    face_mask = np.zeros((cv.h, cv.w), bool)
    face_mask[sc.face_sl] = sc.face_cov >= 0.5
    mask = face_mask & ~(sc.hair_layer >= 0.5)
    face_pts = g.located()
    names = list(face_pts)
    img_pts = cv.to_image([face_pts[n] for n in names])
    located = {n: (float(x), float(y)) for n, (x, y) in zip(names, img_pts, strict=True)}
    corr = correction_points(located)
    center = cv.to_image([[0.0, 0.0]])[0]
    ellipse = {"center": [float(center[0]), float(center[1])],
               "axes": [float(cv.scale), float(cv.scale * p.aspect)],
               "angle": float(p.roll_deg)}
    meta = {n: PointMeta("truth", "synthetic geometry") for n in located}
    meta.update({n: PointMeta("truth", "Table 1 on the true points") for n in corr})
    name = f"{p.preset}_{p.seed:04d}"
    image_info = {"name": name, "width": p.width, "height": p.height, "face_ellipse": ellipse,
                  "params": p.to_dict()}
    points = FeaturePoints({**located, **corr}, meta, image=image_info)
    extras = {"pupils": sc.pupils, "iris_radius": float(sc.iris_r * cv.scale),
              "eye_line_y": float(np.mean([located[f"eye_{s}_{k}"][1] for s in "rl"
                                           for k in ("inner", "outer")]))}
    return SynthFace(image=image, points=points, mask=mask, ellipse=ellipse, params=p,
                     layers=sc.layers, extras=extras, name=name)


def _full(cv: _Canvas, sl, arr) -> np.ndarray:
    out = np.zeros((cv.h, cv.w), np.float32)
    out[sl] = arr
    return out


def _full_mask(cv: _Canvas, sl, cov) -> np.ndarray:
    out = np.zeros((cv.h, cv.w), bool)
    out[sl] = cov >= 0.5
    return out


def _light_vector(p: SynthParams) -> np.ndarray:
    a = math.radians(p.light_angle_deg)
    t = float(np.clip(p.light_tilt, 0.0, 0.99))
    return np.array([t * math.sin(a), -t * math.cos(a), math.sqrt(1 - t * t)])


def render_face(seed: int = 0, *, preset: str = "easy", **overrides: Any) -> SynthFace:
    """A synthetic frontal face with exact ground truth.

    Parameters
    ----------
    seed : int
        The same seed (and overrides) always gives the same pixels.
    preset : {"easy", "hard", "all"}
        Distribution of the parameters (see the module docstring).
    **overrides
        Any :class:`SynthParams` field, e.g. ``monk=9, beard=True, width=1600, roll_deg=5``.

    Returns
    -------
    SynthFace
        ``.image`` (RGB uint8), ``.points`` (FeaturePoints, source ``"truth"``), ``.mask``
        (bool), ``.ellipse`` (dict), ``.params`` (SynthParams), ``.layers`` (drawn parts).

    Raises
    ------
    InvalidParamsError
        Unknown preset or parameter, or a value out of range.

    Notes
    -----
    The points follow the rules of section 3.1 of [1]_ applied to the drawn shapes; the
    correction points are Table 1 of [1]_ applied to them (:func:`facegen.correction_points`).

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    """
    return render(sample_params(seed, preset=preset, **overrides))
