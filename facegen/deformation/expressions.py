"""Expressions as data: the atomic actions of Tables 2-4 and the presets of Table 5.

A :class:`Move` displaces one point in the face frame (``out`` = away from the face's
midline, ``down`` = towards the chin; see :func:`facegen.deformation.mesh.face_frame`) by amounts
in units
of its organ's own size, or follows another point's displacement. An :class:`Expression` is
a set of moves plus weighted parts (other expressions); ``intensity`` scales the whole,
continuously, 0 being the identity. Expressions save to and load from small JSON files.

Point names use ``{s}`` for the side (``"brow_{s}_inner"`` is both ``brow_r_inner`` and
``brow_l_inner``); a name without ``{s}`` is one point.

Units (per side where the organ has two):

``brow_length``  distance from the brow start (inner) to the brow end (outer) point; Tables
                 2 and 3 call it the eyebrow width and the eyebrow length.
``lip_length``   distance between the mouth corners (Table 4).
``upper_lid``    distance of the eye upper point from the line between the eye corners.
``lower_lid``    distance of the eye lower point from that line.

Diagonal moves of Table 4 ("up and outward by 1/4 lip length") move by that length along the
45-degree diagonal, i.e. ``1/4 / sqrt(2)`` out and ``1/4 / sqrt(2)`` up.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from facegen._jsonio import dump_json, load_json
from facegen.deformation.mesh.build import mouth_fixed_points
from facegen.deformation.mesh.frame import contour_radius, face_contour, face_frame
from facegen.errors import InvalidParamsError, MeshError

__all__ = [
    "ANGRY_FROWN",
    "ANGRY_LIDS",
    "ANGRY_LOWER_LIDS",
    "ANGRY_PRESS",
    "CHEEK_KEEP",
    "CHIN_KEEP",
    "EXPRESSIONS",
    "EYE_CLOSE",
    "FROWN_KEEP_GAP",
    "LID_KEEP",
    "LIGHTLY",
    "LIP_KEEP",
    "LOWER_LID_RAISE",
    "SLIGHTLY",
    "TIRED_LIDS",
    "Expression",
    "Move",
    "get_expression",
    "organ_units",
]

#: Table 5's "slightly" (no number in the paper): this fraction of the atomic action.
SLIGHTLY = 0.4
#: Table 5's "lightly" (angry: "upper eyelid areas lightly close").
LIGHTLY = 0.5
#: Table 5, tired: "the upper eyelids move close to the lower eyelids": the whole eye_close
#: action (its EYE_CLOSE of the way down); at 0.8 the dev faces' tired could not be told
#: from the neutral photo at a glance.
TIRED_LIDS = 1.0
#: angry: "upper eyelids lightly close"
ANGRY_LIDS = LIGHTLY
#: angry, ours: the paper's frown (Table 2) at this weight, so that the brow
#: start points go down and in strongly (at 1 the dev faces' angry read as neutral); the
#: inward part stops at FROWN_KEEP_GAP, the rest goes down.
ANGRY_FROWN = 1.5
#: angry, ours: the lower lids raised this much of lower_lid_raise, narrowing the eyes from
#: below too (the lid tightening of an angry face).
ANGRY_LOWER_LIDS = 0.5
#: angry, ours: the lips pressed together (:data:`LIP_PRESS_ACTION`) at this weight; the
#: paper's "lips move downward" is its corners_down, lightly.
ANGRY_PRESS = 1.0
#: eye_close moves the upper lid this fraction of the way to the corner line (1 would shut
#: the upper eye triangle to nothing, which is a fold).
EYE_CLOSE = 0.85
#: a lid stops this fraction of its opening short of the corner line at any intensity (the
#: eye triangle would fold there): a slit stays open (not in the paper).
LID_KEEP = 0.08
#: lower_lid_raise moves the lower lid this fraction of the way up to the corner line.
LOWER_LID_RAISE = 0.6

#: frown: where 1/4 brow width inward would bring the brow start points closer than this
#: fraction of their gap (brows of real faces are often closer than half a brow width: the
#: dev faces' 68-point brow starts are 0.22-0.52 brow lengths apart, so the table's 2 x 1/4
#: would cross them), the inward part is shortened to keep it (not in the paper; 0 disables
#: the limit). At 0.4 only 0.47-0.84 of angry's brow moves were kept on the dev faces; but
#: the skin between the brows bunches, it does not shrink, and a piecewise-affine warp that
#: squeezes the strip to a tenth shows a seam from the brow start down the side of the nose
#: on every dev face (at 0.3 still a line); at half the gap the frown reads as one and the
#: seam is a soft crease.
FROWN_KEEP_GAP = 0.5

#: corners up: the lip upper and lower points move towards the mouth centre by Table 4's
#: amount but at most (1 - LIP_KEEP) of their distance to it, so a thin closed mouth does not
#: turn its lips inside out (not in the paper; 0 disables the limit).
LIP_KEEP = 0.5

#: corners down: the lip lower point moves down by Table 4's 1/6 lip length but at most
#: (1 - CHIN_KEEP) of its distance to the lower edge of the face, i.e. half way to the Table 1
#: points below the mouth, so the chin is not squashed flat (not in the paper).
CHIN_KEEP = 0.8

#: the mouth corners' Table 4 moves go out (across the face) at most until the corner is at
#: (1 - CHEEK_KEEP) of the face contour (:func:`facegen.deformation.mesh.face_contour`, radius 1 on
#: the
#: estimated jaw line) and CHEEK_KEEP of its distance short of the line between the fixed
#: cheek point and the point below the mouth (:func:`facegen.deformation.mesh.mouth_fixed_points`,
#: at
#: ``WarpParams.contour_scale - contour_band`` = 0.94 of the contour): a third of the lip
#: length down and out puts the corner on the jaw line of many faces, which then has to
#: bulge. The move keeps its direction and is shortened (not in the paper; 0 disables the
#: limit).
CHEEK_KEEP = 0.09

UNITS = ("brow_length", "lip_length", "upper_lid", "lower_lid", "px")
_D = 1 / math.sqrt(2)


@dataclass(frozen=True)
class Move:
    """One point's displacement.

    Parameters
    ----------
    point : str
        Point name, ``{s}`` for both sides.
    out, down : float
        Displacement along the face frame, in ``unit``; negative ``out`` is inward, negative
        ``down`` is up.
    unit : str
        One of ``brow_length``, ``lip_length``, ``upper_lid``, ``lower_lid``, ``px``.
    follow : str, optional
        Instead of out/down: move by ``factor`` times this point's displacement in the same
        expression (Table 2: "the upper point moves 1/3 of the start point's vector").
    factor : float
    """

    point: str
    out: float = 0.0
    down: float = 0.0
    unit: str = "px"
    follow: str | None = None
    factor: float = 1.0
    keep_gap: float | None = None   # see FROWN_KEEP_GAP
    keep_from: str | None = None    # "point", "point,point" (a line) or "contour": see
    #                                 LIP_KEEP and CHEEK_KEEP
    keep: float = 0.0               # the move stops this fraction of the way short of it

    def __post_init__(self):
        if self.unit not in UNITS:
            raise InvalidParamsError(f"unknown unit {self.unit!r}; choose from {', '.join(UNITS)}")

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"point": self.point}
        if self.follow is not None:
            d.update(follow=self.follow, factor=self.factor)
        else:
            d.update(out=self.out, down=self.down, unit=self.unit)
        if self.keep_gap is not None:
            d["keep_gap"] = self.keep_gap
        if self.keep_from is not None:
            d.update(keep_from=self.keep_from, keep=self.keep)
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Move:
        if not isinstance(d, Mapping) or "point" not in d:
            raise InvalidParamsError("a move needs at least a 'point'")
        try:
            return cls(point=str(d["point"]), out=float(d.get("out", 0.0)),
                       down=float(d.get("down", 0.0)), unit=str(d.get("unit", "px")),
                       follow=None if d.get("follow") is None else str(d["follow"]),
                       factor=float(d.get("factor", 1.0)),
                       keep_gap=None if d.get("keep_gap") is None else float(d["keep_gap"]),
                       keep_from=None if d.get("keep_from") is None else str(d["keep_from"]),
                       keep=float(d.get("keep", 0.0)))
        except (TypeError, ValueError) as exc:
            raise InvalidParamsError(f"bad move {dict(d)!r}: {exc}") from None


@dataclass(frozen=True)
class Expression:
    """A displacement recipe: moves of its own plus weighted parts.

    Parameters
    ----------
    name : str
    moves : tuple of Move
    parts : tuple of (Expression, weight)
        Sub-expressions, each scaled by its weight and added.
    description : str
        Where the numbers come from.

    Examples
    --------
    >>> e = EXPRESSIONS["happy"]
    >>> d = e.displacements(points, intensity=0.8)      # {name: (dx, dy)}
    >>> mine = EXPRESSIONS["happy"] + EXPRESSIONS["frown"].scaled(0.5)
    """

    name: str
    moves: tuple[Move, ...] = ()
    parts: tuple[tuple[Expression, float], ...] = ()
    description: str = ""

    # --- composition -------------------------------------------------------------------
    def scaled(self, weight: float, name: str | None = None) -> Expression:
        return Expression(name or f"{weight:g}*{self.name}", parts=((self, float(weight)),))

    def __add__(self, other: Expression) -> Expression:
        if not isinstance(other, Expression):
            return NotImplemented
        return Expression(f"{self.name}+{other.name}", parts=((self, 1.0), (other, 1.0)))

    @staticmethod
    def combine(items: Mapping[str | Expression, float] | Sequence[str | Expression],
                name: str = "") -> Expression:
        """An expression from names/expressions (equal weights) or a {name: weight} map."""
        if isinstance(items, Mapping):
            pairs = list(items.items())
        else:
            pairs = [(i, 1.0) for i in items]
        parts = tuple((get_expression(k), float(w)) for k, w in pairs)
        return Expression(name or "+".join(p.name for p, _ in parts), parts=parts)

    # --- evaluation --------------------------------------------------------------------
    def displacements(self, points: Mapping[str, Sequence[float]], *,
                      intensity: float = 1.0, limits: bool = True
                      ) -> dict[str, tuple[float, float]]:
        """Per-point ``(dx, dy)`` in pixels for these points, times ``intensity``.

        Parameters
        ----------
        points : mapping name -> (x, y)
            Located and correction points.
        intensity : float
            0 is the identity, 1 the paper's amounts, at most 1.5.
        limits : bool
            Apply the safety limits of the moves (:data:`FROWN_KEEP_GAP`, :data:`LIP_KEEP`,
            :data:`CHIN_KEEP`, :data:`CHEEK_KEEP`, :data:`LID_KEEP`). False gives the
            tables' displacements as printed, which :func:`facegen.generate` reports the
            applied share of.

        Returns
        -------
        dict name -> (dx, dy)
            Only points that move.

        Raises
        ------
        InvalidParamsError
            Intensity out of [0, 1.5].
        MeshError
            A point the expression needs is missing.
        """
        intensity = float(intensity)
        if not (0.0 <= intensity <= 1.5) or not math.isfinite(intensity):
            raise InvalidParamsError(f"intensity must be between 0 and 1.5, got {intensity}")
        pts = {n: np.asarray(p, dtype=np.float64) for n, p in points.items()}
        u, v = face_frame(pts)
        units = organ_units(pts)
        if intensity == 0:
            return {}
        total = self._displace(pts, u, v, units, intensity, limits=limits)
        return {n: (float(d[0]), float(d[1])) for n, d in total.items() if d[0] or d[1]}

    def _displace(self, pts, u, v, units, scale: float = 1.0, *, limits: bool = True
                  ) -> dict[str, np.ndarray]:
        """Displacements times ``scale`` (intensity x part weights); the keep limits apply to
        the scaled amounts, so they hold at any intensity."""
        total: dict[str, np.ndarray] = {}
        own: dict[str, np.ndarray] = {}
        gaps_done = False
        for mv in [*sorted(self.moves, key=lambda m: m.follow is not None), None]:
            if not gaps_done and (mv is None or mv.follow is not None):
                if limits:
                    self._keep_gaps(own, pts, u)   # before any point follows a limited one
                gaps_done = True
            if mv is None:
                break
            for s in (("r", "l") if "{s}" in mv.point else ("",)):
                name = mv.point.format(s=s)
                if mv.follow is not None:
                    src = mv.follow.format(s=s)
                    d = mv.factor * own.get(src, np.zeros(2))
                else:
                    side = s or ("r" if "_r_" in name else "l" if "_l_" in name else "")
                    unit = 1.0 if mv.unit == "px" else _unit(units, mv.unit, side, name)
                    sign = -1.0 if side == "r" else 1.0
                    d = scale * unit * (mv.out * sign * u + mv.down * v)
                if name not in pts:
                    raise MeshError(f"expression {self.name!r} moves point {name!r}, which is "
                                    "missing; add it (or the correction points)", point=name)
                own[name] = own.get(name, np.zeros(2)) + d
        for n, d in own.items():
            total[n] = total.get(n, np.zeros(2)) + d
        for part, w in self.parts:
            for n, d in part._displace(pts, u, v, units, scale * w, limits=limits).items():
                total[n] = total.get(n, np.zeros(2)) + d
        return total

    def _keep_gaps(self, own, pts, u) -> None:
        ctx: dict[str, Any] = {}            # the face contour, once for both corners
        for mv in self.moves:
            if mv.keep_from is None:
                continue
            for s in (("r", "l") if "{s}" in mv.point else ("",)):
                name = mv.point.format(s=s)
                if name not in own:
                    continue
                if mv.keep_from == "contour":
                    own[name] = _keep_inside_contour(pts, name, pts[name], own[name], u,
                                                     mv.keep, ctx)
                    continue
                ref = [pts[n.strip().format(s=s)] for n in mv.keep_from.split(",")]
                p = pts[name]
                if len(ref) == 1:           # towards a point
                    to = ref[0] - p
                else:                       # towards a line through two points
                    axis = ref[1] - ref[0]
                    axis = axis / max(float(np.hypot(*axis)), 1e-9)
                    rel = ref[0] - p
                    to = rel - np.dot(rel, axis) * axis
                dist = float(np.hypot(*to))
                if dist < 1e-9:
                    continue
                e = to / dist
                along = float(np.dot(own[name], e))
                allowed = (1 - mv.keep) * dist
                if along > allowed:
                    own[name] = own[name] - (along - allowed) * e
        for mv in self.moves:
            if mv.keep_gap is None or "{s}" not in mv.point:
                continue
            r, left = mv.point.format(s="r"), mv.point.format(s="l")
            gap = float(np.dot(pts[left] - pts[r], u))
            inward = -float(np.dot(own[r], -u)) - float(np.dot(own[left], u))
            allowed = (1 - mv.keep_gap) * max(gap, 0.0)
            if inward > allowed > 0 or (inward > 0 and allowed <= 0):
                f = allowed / inward
                for n, sign in ((r, -1.0), (left, 1.0)):
                    ui = float(np.dot(own[n], sign * u))
                    own[n] = own[n] - (1 - f) * ui * sign * u

    # --- files -------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "description": self.description,
                "moves": [m.to_dict() for m in self.moves],
                "parts": [{"weight": w, "expression": p.to_dict()} for p, w in self.parts]}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Expression:
        if not isinstance(d, Mapping):
            raise InvalidParamsError("an expression must be a JSON object")
        parts = []
        for p in d.get("parts", []):
            if not isinstance(p, Mapping) or "expression" not in p:
                raise InvalidParamsError("each part needs 'expression' and 'weight'")
            e = p["expression"]
            e = get_expression(e) if isinstance(e, str) else cls.from_dict(e)
            parts.append((e, float(p.get("weight", 1.0))))
        return cls(str(d.get("name", "custom")), tuple(Move.from_dict(m) for m in
                                                      d.get("moves", [])),
                   tuple(parts), str(d.get("description", "")))

    def to_json(self, path: str | Path | None = None, *, indent: int = 2) -> str:
        return dump_json(self.to_dict(), path, indent=indent)

    @classmethod
    def from_json(cls, text_or_path: str | Path) -> Expression:
        """From JSON text or a file path (written by :meth:`to_json`)."""
        return cls.from_dict(load_json(text_or_path, what="expression"))


def _keep_inside_contour(pts, name, p, d, u, keep: float, ctx: dict | None = None
                         ) -> np.ndarray:
    """Displacement ``d`` of the mouth corner ``name`` at ``p``, shortened (its direction
    kept, so the lips keep the table's shape: moving down without out would fold the lower
    lip's triangles) so that the target stays within ``1 - keep`` times the face contour and
    short of the line between the fixed cheek point and the point below the mouth by ``keep``
    of the corner's distance to that line. Unchanged where the contour cannot be estimated."""
    ctx = {} if ctx is None else ctx
    if "contour" not in ctx:
        try:
            ctx["contour"], ctx["fixed"] = face_contour(pts), mouth_fixed_points(pts)
        except MeshError:
            ctx["contour"] = ctx["fixed"] = None
    contour, fixed = ctx["contour"], ctx["fixed"]
    if contour is None:
        return d
    v = np.array([-u[1], u[0]])
    side = name.split("_")[1] if name.count("_") >= 2 else ""
    a, b = fixed.get(f"mouth_{side}_cheek"), fixed.get(f"mouth_{side}_below")
    if a is not None and b is not None:
        n = np.array([-(b - a)[1], (b - a)[0]])
        n = n / max(float(np.hypot(*n)), 1e-9)
        if float(np.dot(p - a, n)) < 0:
            n = -n                          # towards the corner's side of the line
        margin = keep * float(np.dot(p - a, n))
    else:
        n, margin = None, 0.0

    if contour_radius(p + d, contour, u, v)[0] <= 1 - keep and (
            n is None or float(np.dot(p + d - a, n)) >= margin):
        return d
    # the largest fraction of the move that stays inside, for all fractions at once (1/4096)
    k = np.linspace(0.0, 1.0, 4097)
    q = p + k[:, None] * d
    good = contour_radius(q, contour, u, v) <= 1 - keep
    if n is not None:
        good &= (q - a) @ n >= margin
    bad = np.flatnonzero(~good)
    return (k[bad[0] - 1] if bad.size and bad[0] > 0 else 0.0 if bad.size else 1.0) * d


def _unit(units, unit, side, name):
    key = (unit, side) if (unit, side) in units else (unit, "")
    if key not in units:
        raise MeshError(f"cannot measure {unit} for point {name!r}: its organ's points are "
                        "missing", point=name)
    return units[key]


def organ_units(points: Mapping[str, Sequence[float]]) -> dict[tuple[str, str], float]:
    """Each organ's own size, in pixels: ``{(unit, side): length}`` (see the module notes)."""
    p = {n: np.asarray(v, dtype=np.float64) for n, v in points.items()}
    out: dict[tuple[str, str], float] = {}
    if "mouth_r_corner" in p and "mouth_l_corner" in p:
        out[("lip_length", "")] = float(np.hypot(*(p["mouth_l_corner"] - p["mouth_r_corner"])))
    for s in ("r", "l"):
        bi, bo = p.get(f"brow_{s}_inner"), p.get(f"brow_{s}_outer")
        if bi is not None and bo is not None:
            out[("brow_length", s)] = float(np.hypot(*(bo - bi)))
        ei, eo = p.get(f"eye_{s}_inner"), p.get(f"eye_{s}_outer")
        if ei is None or eo is None:
            continue
        axis = eo - ei
        n = float(np.hypot(*axis))
        if n < 1e-9:
            continue
        for key, name in (("upper_lid", "top"), ("lower_lid", "bottom")):
            q = p.get(f"eye_{s}_{name}")
            if q is not None:
                out[(key, s)] = abs(float(axis[0] * (q - ei)[1] - axis[1] * (q - ei)[0])) / n
    return out


# --------------------------------------------------------------------------------------------
# The paper's actions (Tables 2-4) and presets (Table 5)

FROWN = Expression("frown", (
    Move("brow_{s}_inner", out=-1 / 4, down=1 / 7, unit="brow_length",
         keep_gap=FROWN_KEEP_GAP),
    Move("brow_{s}_top", follow="brow_{s}_inner", factor=1 / 3),
    Move("brow_{s}_center", follow="brow_{s}_top"),
), description="Table 2: brow start down 1/7 and inward 1/4 brow width; upper point 1/3 of "
               "the start's vector; centre with the upper point; the rest stay")

BROW_RAISE = Expression("brow_raise", (
    Move("brow_{s}_inner", down=-1 / 9, unit="brow_length"),
    Move("brow_{s}_outer", down=1 / 12, unit="brow_length"),
    Move("brow_{s}_top", down=1 / 12, unit="brow_length"),
    Move("brow_{s}_center", follow="brow_{s}_top"),
), description="Table 3: brow start up 1/9 brow length, end and upper point down 1/12; "
               "centre with the upper point")

CORNERS_UP = Expression("corners_up", (
    Move("mouth_{s}_corner", out=_D / 4, down=-_D / 4, unit="lip_length",
         keep_from="contour", keep=CHEEK_KEEP),
    Move("mouth_top", down=1 / 15, unit="lip_length", keep_from="mouth_center", keep=LIP_KEEP),
    Move("mouth_bottom", down=-1 / 9, unit="lip_length", keep_from="mouth_center",
         keep=LIP_KEEP),
    Move("mouth_{s}_upper", out=1 / 15, unit="lip_length"),
    Move("mouth_{s}_lower", out=_D / 15, down=-_D / 15, unit="lip_length"),
), description="Table 4, corners up: corner up and out 1/4 lip length, lip upper point "
               "down 1/15, lower point up 1/9, upper left/right out 1/15, lower left/right "
               "up and out 1/15")

CORNERS_DOWN = Expression("corners_down", (
    Move("mouth_{s}_corner", out=_D / 3, down=_D / 3, unit="lip_length",
         keep_from="contour", keep=CHEEK_KEEP),
    Move("mouth_bottom", down=1 / 6, unit="lip_length", keep_from="face_bottom",
         keep=CHIN_KEEP),
    Move("mouth_{s}_upper", down=1 / 15, unit="lip_length"),
    Move("mouth_l_lower", out=_D / 15, down=_D / 15, unit="lip_length"),
    Move("mouth_r_lower", out=_D / 11, down=_D / 11, unit="lip_length"),
), description="Table 4, corners down: corner down and out 1/3 lip length, lower point "
               "down 1/6, upper left/right down 1/15, lower left down and out 1/15, lower "
               "right 1/11 (as printed)")

EYE_CLOSE_ACTION = Expression("eye_close", (
    Move("eye_{s}_top", down=EYE_CLOSE, unit="upper_lid",
         keep_from="eye_{s}_inner,eye_{s}_outer", keep=LID_KEEP),
), description=f"upper lid {EYE_CLOSE:g} of the way down to the corner line (Figure 9/10), "
               f"never closer than {LID_KEEP:g} of the way")

LOWER_LID_RAISE_ACTION = Expression("lower_lid_raise", (
    Move("eye_{s}_bottom", down=-LOWER_LID_RAISE, unit="lower_lid",
         keep_from="eye_{s}_inner,eye_{s}_outer", keep=LID_KEEP),
), description=f"lower lid {LOWER_LID_RAISE:g} of the way up to the corner line")

LIP_PRESS_ACTION = Expression("lip_press", (
    Move("mouth_top", down=1 / 15, unit="lip_length", keep_from="mouth_center", keep=LIP_KEEP),
    Move("mouth_{s}_upper", down=1 / 20, unit="lip_length"),
    Move("mouth_{s}_lower", down=-1 / 40, unit="lip_length"),
), description="ours (not in the paper): the lips pressed together and thinner, the lip "
               "upper point down 1/15 lip length (as in Table 4's corners up), upper "
               "left/right down 1/20, lower left/right up 1/40 (more folds the lower lip "
               "under angry's corners down); the lip lower point is left to corners_down "
               "(angry's lips move down)")

HAPPY = Expression("happy", parts=((CORNERS_UP, 1.0), (LOWER_LID_RAISE_ACTION, SLIGHTLY)),
                   description="Table 5: brows unchanged, corners up, lower lids slightly up")
SAD = Expression("sad", parts=((EYE_CLOSE_ACTION, SLIGHTLY), (LOWER_LID_RAISE_ACTION, SLIGHTLY),
                               (BROW_RAISE, 1.0), (CORNERS_DOWN, 1.0)),
                 description="Table 5: lids slightly closed, brow start up with centre and end "
                             "down (Table 3), corners strongly down (Table 4)")
ANGRY = Expression("angry", parts=((FROWN, ANGRY_FROWN), (EYE_CLOSE_ACTION, ANGRY_LIDS),
                                   (LOWER_LID_RAISE_ACTION, ANGRY_LOWER_LIDS),
                                   (CORNERS_DOWN, LIGHTLY), (LIP_PRESS_ACTION, ANGRY_PRESS)),
                   description="Table 5: brow start down and inward (Table 2, strongly: "
                               "ANGRY_FROWN), upper lids lightly closed, lips down; ours: "
                               "lower lids up, lips pressed")
TIRED = Expression("tired", parts=((EYE_CLOSE_ACTION, TIRED_LIDS), (CORNERS_DOWN, SLIGHTLY)),
                   description="Table 5: brows unchanged, upper lids close towards the lower "
                               "lids, corners slightly down")
NEUTRAL = Expression("neutral", description="no movement")

#: name -> Expression: the presets of Table 5 and the atomic actions of Tables 2-4.
EXPRESSIONS: dict[str, Expression] = {e.name: e for e in (
    HAPPY, SAD, ANGRY, TIRED, FROWN, BROW_RAISE, CORNERS_UP, CORNERS_DOWN, EYE_CLOSE_ACTION,
    LOWER_LID_RAISE_ACTION, LIP_PRESS_ACTION, NEUTRAL)}


def get_expression(expression: str | Expression | Mapping | None) -> Expression:
    """An Expression from a name, an Expression, a dict (JSON form) or a JSON file path."""
    if expression is None:
        return NEUTRAL
    if isinstance(expression, Expression):
        return expression
    if isinstance(expression, Mapping):
        return Expression.from_dict(expression)
    if isinstance(expression, (str, Path)):
        key = str(expression)
        if key in EXPRESSIONS:
            return EXPRESSIONS[key]
        if key.endswith(".json") or isinstance(expression, Path):
            return Expression.from_json(Path(key))
        raise InvalidParamsError(f"unknown expression {key!r}; choose from "
                                 f"{', '.join(EXPRESSIONS)} or give a .json file")
    raise InvalidParamsError(f"an expression must be a name, an Expression or a dict, got "
                             f"{type(expression).__name__}")
