"""Expressions as data: our presets from FACS action units, the paper's presets of Table 5
and its atomic actions of Tables 2-4.

A :class:`Move` displaces one point in the face frame (``out`` = away from the face's
midline, ``down`` = towards the chin; see :func:`facegen.deformation.mesh.face_frame`) by
amounts in units of its organ's own size, or follows another point's displacement. An
:class:`Expression` is a set of moves plus weighted parts (other expressions); ``intensity``
scales the whole, continuously, 0 being the identity. Expressions save to and load from
small JSON files.

Point names (FEATURE_POINTS.md) use ``{s}`` for the side (``"brow_{s}_inner"`` is both
``brow_r_inner`` and ``brow_l_inner``); a name without ``{s}`` is one point.

Units (per side where the organ has two):

``brow_length``  distance from the brow start (inner) to the brow end (outer) point; Tables
                 2 and 3 call it the eyebrow width and the eyebrow length.
``brow_height``  distance of the brow start above the eye upper point, across the line of
                 the eye corners: the skin that a lowered brow covers.
``brow_gap``     distance between the two brow starts.
``lip_length``   distance between the mouth corners (Table 4).
``upper_lid``    distance of the eye upper point from the line between the eye corners.
``lower_lid``    distance of the eye lower point from that line.
``eye_width``    distance between the eye corners.

Diagonal moves of Table 4 ("up and outward by 1/4 lip length") move by that length along the
45-degree diagonal, i.e. ``1/4 / sqrt(2)`` out and ``1/4 / sqrt(2)`` up.

Presets
-------
``happy``, ``sad``, ``angry``, ``tired`` (the defaults everywhere) are ours: each moves what
the face's muscles move, as the Facial Action Coding System (FACS, Ekman & Friesen) names
them, through the action units below. ``paper_happy``, ``paper_sad``, ``paper_angry``,
``paper_tired`` are Table 5 as printed, over the paper's actions ``frown`` (Table 2),
``brow_raise`` (Table 3), ``corners_up`` / ``corners_down`` (Table 4), ``eye_close`` and
``lower_lid_raise`` (Figures 9-10), with SLIGHTLY / LIGHTLY for the words the paper gives no
number for.

===========  ============================  =================================================
preset       action units                  what moves (at intensity 1)
===========  ============================  =================================================
happy        6 + 12                        ``lip_corner_pull`` + ``cheek_raise``
sad          1 + 4 + 15 + 17 (+ lids)      ``inner_brow_raise`` + SAD_BROW_LOWER x
                                           ``brow_lower`` + SAD_LIDS x ``eye_close`` +
                                           ``lip_corner_depress`` + ``chin_raise``
angry        4 + 7 + 23/24 (+ 15)          ``brow_lower`` + ``lid_tighten`` + ``lip_press``
                                           + ANGRY_LIPS_DOWN x AU15's corner move alone
                                           (Table 5's "lips move downward")
tired        43 + 15                       ``eye_close`` (TIRED_LIDS) + SLIGHTLY x
                                           ``lip_corner_depress``
===========  ============================  =================================================

The action units (each an expression of its own, in :data:`EXPRESSIONS`):

``brow_lower`` (AU4)       ``brow_{s}_inner`` down BROW_LOWER brow_height and in BROW_TOGETHER
                           brow_gap; ``brow_{s}_top`` down 0.45 of that; ``brow_{s}_center``
                           0.6 of the start's move; ``brow_{s}_inner_upper`` down 0.3 of it.
``inner_brow_raise`` (AU1) ``brow_{s}_inner`` up INNER_BROW_RAISE brow_height; the centre 0.3
                           and ``brow_{s}_inner_upper`` 0.7 of its move; the upper point and
                           the end stay, so the brow slants up towards the nose.
``cheek_raise`` (AU6)      ``cheek_{s}_center`` up CHEEK_RAISE eye_width, ``eye_{s}_bottom``
                           up CHEEK_LID_RAISE lower_lid.
``lid_tighten`` (AU7)      ``eye_{s}_bottom`` up LID_TIGHTEN_LOWER lower_lid, ``eye_{s}_top``
                           down LID_TIGHTEN_UPPER upper_lid.
``lip_corner_pull`` (AU12) ``mouth_{s}_corner`` up 0.26 and out 0.18 lip_length, but to at
                           most CORNER_LIFT above ``mouth_center`` (a smile is not smiled
                           again); the lips stretched thin, the lower lip curved up.
``lip_corner_depress``     ``mouth_{s}_corner`` down CORNER_DEPRESS and out CORNER_DEPRESS_OUT
(AU15)                     lip_length; the lips' sides down LIP_SIDES_DEPRESS: the mouth
                           arches down from a level middle.
``chin_raise`` (AU17)      ``chin_center`` (a skin point, :data:`SKIN_POINTS`) up 1/12
                           lip_length.
``lip_press`` (AU23/24)    the red of the lips thinner: ``mouth_top`` down and
                           ``mouth_bottom`` up 1/12 lip_length, corners in 1/10.
===========================================================================================

The safety limits (LIP_KEEP, CHEEK_KEEP, CHIN_KEEP, LID_KEEP, FROWN_KEEP_GAP) stop a move
short of folding the lips, the chin, the cheek or an eye; a limit may depend on the warp
mode (:meth:`Expression.displacements` ``mode=``): the paper's frown keeps FROWN_KEEP_GAP of
the gap between the brows in the triangles mode, FROWN_KEEP_GAP_SMOOTH in the smooth mode.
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
    "ANGRY_LIPS_DOWN",
    "BROW_LOWER",
    "BROW_TOGETHER",
    "CHEEK_ACROSS",
    "CHEEK_DOWN",
    "CHEEK_KEEP",
    "CHEEK_LID_RAISE",
    "CHEEK_RAISE",
    "CHIN_DOWN",
    "CHIN_KEEP",
    "CORNER_DEPRESS",
    "CORNER_DEPRESS_OUT",
    "CORNER_LIFT",
    "EXPRESSIONS",
    "EYE_CLOSE",
    "FROWN_KEEP_GAP",
    "FROWN_KEEP_GAP_SMOOTH",
    "INNER_BROW_RAISE",
    "LID_KEEP",
    "LID_TIGHTEN_LOWER",
    "LID_TIGHTEN_UPPER",
    "LIGHTLY",
    "LIP_KEEP",
    "LIP_SIDES_DEPRESS",
    "LOWER_LID_RAISE",
    "SAD_BROW_LOWER",
    "SAD_LIDS",
    "SKIN_POINTS",
    "SKIN_STAND_INS",
    "SLIGHTLY",
    "TIRED_LIDS",
    "Expression",
    "Move",
    "get_expression",
    "on_stand_ins",
    "organ_units",
    "skin_points",
]

#: Table 5's "slightly" (no number in the paper): this fraction of the atomic action.
SLIGHTLY = 0.4
#: Table 5's "lightly" (angry: "upper eyelid areas lightly close").
LIGHTLY = 0.5
#: Table 5, tired: "the upper eyelids move close to the lower eyelids": the whole eye_close
#: action (its EYE_CLOSE of the way down).
TIRED_LIDS = 1.0
#: angry (ours): Table 5's "lips move downward" as AU15 (the corners down) at this weight,
#: beside the lips pressed (AU23/24): 0.19 lip lengths (0.7 of AU15's 0.27 before AU15 took
#: 0.22; the classifier's P(angry) rose +0.21 instead of +0.30 at 0.7 of 0.22).
ANGRY_LIPS_DOWN = 0.86
#: sad (ours): AU4 at this weight beside AU1: the brow heads come together and the brow's
#: upper point goes a little down, so the brow slants.
SAD_BROW_LOWER = 0.7
#: sad (ours): the upper lids a little down (eye_close at this weight).
SAD_LIDS = 0.4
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
#: the limit). Issue 13 lowered it from 0.4 to 0.1 (0.4 kept only 0.47-0.84 of angry's brow
#: moves on the dev faces); but the skin between the brows bunches, it does not shrink, and
#: a piecewise-affine warp that squeezes the strip to a tenth shows a seam from the brow
#: start down the side of the nose on every dev face (at 0.3 still a line); at half the gap
#: the frown reads as one and the seam is a soft crease.
FROWN_KEEP_GAP = 0.5
#: frown in the smooth mode: the brow start points only stop short of crossing (this fraction
#: of their gap kept), since the C1 map shows no seam there.
FROWN_KEEP_GAP_SMOOTH = 0.1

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

#: Points of the skin that no feature point marks but our action units move, placed in the
#: face frame from the feature points they name (:func:`skin_points`): ``cheek_{s}_center``
#: the cheek's mound that AU6 lifts, CHEEK_ACROSS of the way from the eye's centre to its
#: outer corner across and CHEEK_DOWN of the way from the lower lid down to the nose wing
#: (Table 1's ``eye_{s}_below_outer`` lies at the brow end's x, on or past the outline of
#: real faces, where the face does not move); ``chin_center`` the chin's boss that AU17
#: pushes up, CHIN_DOWN of the way from the lower lip's edge down to the chin's (Table 1's
#: ``mouth_{s}_below`` lie at the jaw). The faded field moves them as points of its own;
#: the paper's triangles (``WarpParams.fade = 0``) have no vertex there and move the Table
#: 1 points of :data:`SKIN_STAND_INS` instead.
SKIN_POINTS: dict[str, tuple[str, ...]] = {
    "cheek_{s}_center": ("eye_{s}_inner", "eye_{s}_outer", "eye_{s}_bottom", "nose_{s}_wing"),
    "chin_center": ("mouth_bottom", "face_bottom"),
}
CHEEK_ACROSS = 0.4
CHEEK_DOWN = 0.5
#: a third of the way: on the dev faces the window of the faded field already falls over
#: the lower half of the chin (half way kept 0.25-0.42 of AU17 on the bearded ones)
CHIN_DOWN = 0.35
#: skin point -> the Table 1 points that carry its move in the paper's triangles.
SKIN_STAND_INS: dict[str, tuple[str, ...]] = {
    "cheek_{s}_center": ("eye_{s}_below_outer",),
    "chin_center": ("mouth_r_below", "mouth_l_below"),
}


def skin_points(points: Mapping[str, Sequence[float]]) -> dict[str, np.ndarray]:
    """Where the :data:`SKIN_POINTS` lie on this face (those whose feature points are all
    there), ``{name: (x, y)}``."""
    p = {n: np.asarray(xy, dtype=np.float64) for n, xy in points.items()}
    out: dict[str, np.ndarray] = {}
    try:
        u, v = face_frame(p)
    except MeshError:
        return out
    for s in ("r", "l"):
        inner, outer, bottom, wing = (p.get(n.format(s=s)) for n in SKIN_POINTS["cheek_{s}_center"])
        if all(q is not None for q in (inner, outer, bottom, wing)):
            e = 0.5 * (inner + outer)
            out[f"cheek_{s}_center"] = (e + CHEEK_ACROSS * float((outer - e) @ u) * u
                                        + float((bottom + CHEEK_DOWN * (wing - bottom) - e)
                                                @ v) * v)
    lip, chin = (p.get(n) for n in SKIN_POINTS["chin_center"])
    if lip is not None and chin is not None:
        out["chin_center"] = lip + CHIN_DOWN * (chin - lip)
    return out


def on_stand_ins(disp: Mapping[str, Sequence[float]]) -> dict[str, tuple[float, float]]:
    """``disp`` with each skin point's move (:data:`SKIN_POINTS`) given to its Table 1
    stand-ins (:data:`SKIN_STAND_INS`) instead: the moves the paper's triangles can make."""
    out = {n: (float(d[0]), float(d[1])) for n, d in disp.items()}
    for name, stand in SKIN_STAND_INS.items():
        for s in (("r", "l") if "{s}" in name else ("",)):
            d = out.pop(name.format(s=s), None)
            if d is None:
                continue
            for n in stand:
                n = n.format(s=s)
                old = out.get(n, (0.0, 0.0))
                out[n] = (old[0] + d[0], old[1] + d[1])
    return out


UNITS = ("brow_length", "lip_length", "upper_lid", "lower_lid", "eye_width", "brow_height",
         "brow_gap", "px")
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
    keep_gap: float | tuple[tuple[str, float], ...] | None = None   # see FROWN_KEEP_GAP
    keep_from: str | None = None    # "point", "point,point" (a line) or "contour": see
    #                                 LIP_KEEP and CHEEK_KEEP
    keep: float = 0.0               # the move stops this fraction of the way short of it
    # (point, amount): part of the move itself, not a limit: the point ends at most
    # ``amount`` (in ``unit``, times the intensity) above ``point`` (along the face frame), the
    # move shortened (its direction kept) by the height it already has; see CORNER_LIFT
    up_to: tuple[str, float] | None = None

    def __post_init__(self):
        if self.unit not in UNITS:
            raise InvalidParamsError(f"unknown unit {self.unit!r}; choose from {', '.join(UNITS)}")
        if self.up_to is not None:
            try:
                ref, amount = self.up_to
                object.__setattr__(self, "up_to", (str(ref), float(amount)))
            except (TypeError, ValueError):
                raise InvalidParamsError(f"up_to must be (point, amount), got {self.up_to!r}") \
                    from None
        if isinstance(self.keep_gap, Mapping):    # per warp mode: kept hashable
            object.__setattr__(self, "keep_gap", tuple(sorted(
                (str(k), float(g)) for k, g in self.keep_gap.items())))

    def gap_for(self, mode: str = "triangles") -> float | None:
        """The ``keep_gap`` limit in this warp mode (a per-mode limit names each mode; a
        mode it does not name has none)."""
        if self.keep_gap is None or isinstance(self.keep_gap, float | int):
            return self.keep_gap
        return dict(self.keep_gap).get(mode)

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"point": self.point}
        if self.follow is not None:
            d.update(follow=self.follow, factor=self.factor)
        else:
            d.update(out=self.out, down=self.down, unit=self.unit)
        if self.keep_gap is not None:
            d["keep_gap"] = (self.keep_gap if isinstance(self.keep_gap, float | int)
                             else dict(self.keep_gap))
        if self.keep_from is not None:
            d.update(keep_from=self.keep_from, keep=self.keep)
        if self.up_to is not None:
            d["up_to"] = list(self.up_to)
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
                       keep_gap=_gap_from(d.get("keep_gap")),
                       keep_from=None if d.get("keep_from") is None else str(d["keep_from"]),
                       keep=float(d.get("keep", 0.0)),
                       up_to=None if d.get("up_to") is None else tuple(d["up_to"]))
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
                      intensity: float = 1.0, limits: bool = True,
                      mode: str = "triangles") -> dict[str, tuple[float, float]]:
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
        mode : str
            The warp mode (``WarpParams.mode``) the displacements are for: a limit given per
            mode (:data:`FROWN_KEEP_GAP`) takes that mode's value.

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
        pts = {**skin_points(pts), **pts}
        u, v = face_frame(pts)
        units = organ_units(pts)
        if intensity == 0:
            return {}
        total = self._displace(pts, u, v, units, intensity, limits=limits, mode=mode)
        return {n: (float(d[0]), float(d[1])) for n, d in total.items() if d[0] or d[1]}

    def _displace(self, pts, u, v, units, scale: float = 1.0, *, limits: bool = True,
                  mode: str = "triangles") -> dict[str, np.ndarray]:
        """Displacements times ``scale`` (intensity x part weights); the keep limits apply to
        the scaled amounts, so they hold at any intensity."""
        total: dict[str, np.ndarray] = {}
        own: dict[str, np.ndarray] = {}
        gaps_done = False
        for mv in [*sorted(self.moves, key=lambda m: m.follow is not None), None]:
            if not gaps_done and (mv is None or mv.follow is not None):
                if limits:
                    self._keep_gaps(own, pts, u, mode)   # before any point follows a limited one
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
                    if mv.up_to is not None:
                        d = _up_to(d, pts, name, mv.up_to[0].format(s=s),
                                   scale * unit * mv.up_to[1], v)
                if name not in pts:
                    raise MeshError(f"expression {self.name!r} moves point {name!r}, which is "
                                    "missing; add it (or the correction points)", point=name)
                own[name] = own.get(name, np.zeros(2)) + d
        for n, d in own.items():
            total[n] = total.get(n, np.zeros(2)) + d
        for part, w in self.parts:
            for n, d in part._displace(pts, u, v, units, scale * w, limits=limits,
                                       mode=mode).items():
                total[n] = total.get(n, np.zeros(2)) + d
        return total

    def _keep_gaps(self, own, pts, u, mode: str = "triangles") -> None:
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
            keep_gap = mv.gap_for(mode)
            if keep_gap is None or "{s}" not in mv.point:
                continue
            r, left = mv.point.format(s="r"), mv.point.format(s="l")
            gap = float(np.dot(pts[left] - pts[r], u))
            inward = -float(np.dot(own[r], -u)) - float(np.dot(own[left], u))
            allowed = (1 - keep_gap) * max(gap, 0.0)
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


def _up_to(d: np.ndarray, pts, name: str, ref: str, most: float, v: np.ndarray
           ) -> np.ndarray:
    """Move ``d`` of point ``name``, shortened (its direction kept) so that the point ends at
    most ``most`` pixels above ``ref`` along the face frame's up (-``v``): a point already
    that high keeps still (:attr:`Move.up_to`)."""
    if name not in pts or ref not in pts:
        return d
    up = -float(d @ v)
    if up <= 0:
        return d
    height = float((pts[ref] - pts[name]) @ v)      # how far the point is above ref now
    room = max(most - height, 0.0)
    return d * min(1.0, room / up)


def _gap_from(g: Any) -> float | dict[str, float] | None:
    if g is None:
        return None
    if isinstance(g, Mapping):
        return {str(k): float(x) for k, x in g.items()}
    return float(g)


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
    if "brow_r_inner" in p and "brow_l_inner" in p:
        out[("brow_gap", "")] = float(np.hypot(*(p["brow_l_inner"] - p["brow_r_inner"])))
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
        out[("eye_width", s)] = n
        for key, name in (("upper_lid", "top"), ("lower_lid", "bottom")):
            q = p.get(f"eye_{s}_{name}")
            if q is not None:
                out[(key, s)] = abs(float(axis[0] * (q - ei)[1] - axis[1] * (q - ei)[0])) / n
        top = p.get(f"eye_{s}_top")
        if bi is not None and top is not None:
            # the brow start's height above the eye upper point, across the corner line
            out[("brow_height", s)] = max(
                abs(float(axis[0] * (bi - top)[1] - axis[1] * (bi - top)[0])) / n, 1e-9)
    return out


# --------------------------------------------------------------------------------------------
# The paper's actions (Tables 2-4) and presets (Table 5)

FROWN = Expression("frown", (
    Move("brow_{s}_inner", out=-1 / 4, down=1 / 7, unit="brow_length",
         keep_gap={"triangles": FROWN_KEEP_GAP, "smooth": FROWN_KEEP_GAP_SMOOTH}),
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

# --------------------------------------------------------------------------------------------
# Ours: FACS action units (Ekman & Friesen), each what that muscle moves, in organ units

#: AU4, brow lowerer (corrugator, depressor supercilii): the brow heads down by this share of
#: their height above the eye upper point (``brow_height``; the fold clamp stops them at the
#: lid on a face whose brows sit low) and towards each other by
#: :data:`BROW_TOGETHER` of the gap between them (``brow_gap``) each.
BROW_LOWER = 1.15
#: AU4 (and AU1+4): each brow head moves this share of the brow gap towards the other one.
BROW_TOGETHER = 0.2
#: AU1, inner brow raiser (frontalis, pars medialis): the brow heads up by this share of
#: ``brow_height``.
INNER_BROW_RAISE = 1.8
#: AU6, cheek raiser (orbicularis oculi, pars orbitalis): the cheek's mound below the eye
#: (``cheek_{s}_center`` of :data:`SKIN_POINTS`) up by this share of the eye width...
CHEEK_RAISE = 0.12
#: ... and the lower lid pushed up this share of its opening (``lower_lid``).
CHEEK_LID_RAISE = 0.35
#: AU7, lid tightener (orbicularis oculi, pars palpebralis): the lower lid up this share of its
#: opening...
LID_TIGHTEN_LOWER = 0.5
#: ... and the upper lid a little down, this share of its opening (more reads as tired, not
#: angry: an angry face keeps its upper lids up).
LID_TIGHTEN_UPPER = 0.1

#: AU12 on a face that already smiles: the corners end at most this share of the lip length
#: above the mouth's centre, AU12's own lift measured from the lip line rather than from
#: where the corners are (a neutral closed mouth has them 0.05 below to 0.09 above it on the
#: dev faces, a smile 0.11-0.16 above, so a smile keeps about half of the move); the move is
#: shortened, its direction kept; part of the move, not a limit (the share counts what is
#: left). A full AU12 on a smile drew a grin from ear to ear.
CORNER_LIFT = 0.26
#: AU15, lip corner depressor (depressor anguli oris): the corners down this share of the lip
#: length (with the sides of LIP_SIDES_DEPRESS: an independent classifier's P(sad) rose
#: +0.50 on the dev faces where the photo did not show it, +0.54 at 0.27, +0.46 at 0.18; at
#: 0.27 the arch was a caricature on a face that smiles with its teeth)...
CORNER_DEPRESS = 0.22
#: ... and out this share (the depressor pulls down and a little sideways).
CORNER_DEPRESS_OUT = 0.04
#: AU15: the lips' sides (``mouth_{s}_upper`` / ``_lower``, about a third of the way from the
#: middle to a corner) down this share of the lip length with the corners: about a sixth of
#: the corners' drop, near a parabola's (a third of the way out, a ninth of the drop), so
#: the mouth bends as one arch from a level middle. At 1/10 (0.37 of the corners' drop) the
#: sides fell faster than the arch near the middle and the field rounded the corners' peak
#: inside them: the lip line dipped below the corners on both sides of a hump, a cartoon's
#: wavy mouth, and a smile's teeth bent with it.
LIP_SIDES_DEPRESS = 0.035

LIP_PRESS_ACTION = Expression("lip_press", (
    Move("mouth_top", down=1 / 12, unit="lip_length", keep_from="mouth_center", keep=LIP_KEEP),
    Move("mouth_{s}_upper", down=1 / 20, unit="lip_length"),
    Move("mouth_bottom", down=-1 / 12, unit="lip_length", keep_from="mouth_center",
         keep=LIP_KEEP),
    Move("mouth_{s}_lower", down=-1 / 24, unit="lip_length"),
    Move("mouth_{s}_corner", out=-1 / 10, unit="lip_length"),
), description="AU23/24, lip tightener/presser (ours): the red of the lips thinner and pressed "
               "together: lip upper point down 1/12 lip length, lower point up 1/12 (each at "
               "most half way to the mouth centre), upper left/right down 1/20, lower "
               "left/right up 1/24, corners in 1/10")

BROW_LOWER_ACTION = Expression("brow_lower", (
    Move("brow_{s}_inner", down=BROW_LOWER, unit="brow_height"),
    Move("brow_{s}_inner", out=-BROW_TOGETHER, unit="brow_gap"),
    Move("brow_{s}_top", down=0.45 * BROW_LOWER, unit="brow_height"),
    Move("brow_{s}_center", follow="brow_{s}_inner", factor=0.6),
    Move("brow_{s}_inner_upper", down=0.3 * BROW_LOWER, unit="brow_height"),
), description=f"AU4, brow lowerer (ours): brow start down {BROW_LOWER:g} of its height above "
               f"the eye upper point and in {BROW_TOGETHER:g} of the gap between the brow "
               "starts; upper point down 0.45 of that; centre 0.6 of the start's move; the "
               "skin above the start down 0.3 of the start's lowering")

INNER_BROW_RAISE_ACTION = Expression("inner_brow_raise", (
    Move("brow_{s}_inner", down=-INNER_BROW_RAISE, unit="brow_height"),
    Move("brow_{s}_center", follow="brow_{s}_inner", factor=0.3),
    Move("brow_{s}_inner_upper", follow="brow_{s}_inner", factor=0.7),
), description=f"AU1, inner brow raiser (ours): brow start up {INNER_BROW_RAISE:g} of its "
               "height above the eye upper point, the centre 0.3 of its move, the skin above "
               "the start 0.7 of it; the upper point and the end stay, so the brow slants up "
               "towards the nose")

CHEEK_RAISE_ACTION = Expression("cheek_raise", (
    Move("cheek_{s}_center", down=-CHEEK_RAISE, unit="eye_width"),
    Move("eye_{s}_bottom", down=-CHEEK_LID_RAISE, unit="lower_lid",
         keep_from="eye_{s}_inner,eye_{s}_outer", keep=LID_KEEP),
), description=f"AU6, cheek raiser (ours): the cheek's mound below the eye's outer half up "
               f"{CHEEK_RAISE:g} eye width, the lower lid up {CHEEK_LID_RAISE:g} of its opening")

LID_TIGHTEN_ACTION = Expression("lid_tighten", (
    Move("eye_{s}_bottom", down=-LID_TIGHTEN_LOWER, unit="lower_lid",
         keep_from="eye_{s}_inner,eye_{s}_outer", keep=LID_KEEP),
    Move("eye_{s}_top", down=LID_TIGHTEN_UPPER, unit="upper_lid",
         keep_from="eye_{s}_inner,eye_{s}_outer", keep=LID_KEEP),
), description=f"AU7, lid tightener (ours): lower lid up {LID_TIGHTEN_LOWER:g} of its "
               f"opening, upper lid down {LID_TIGHTEN_UPPER:g} of its own")

LIP_CORNER_PULL_ACTION = Expression("lip_corner_pull", (
    Move("mouth_{s}_corner", out=0.18, down=-0.26, unit="lip_length",
         keep_from="contour", keep=CHEEK_KEEP, up_to=("mouth_center", CORNER_LIFT)),
    Move("mouth_top", down=1 / 20, unit="lip_length", keep_from="mouth_center", keep=LIP_KEEP),
    Move("mouth_bottom", down=-1 / 16, unit="lip_length", keep_from="mouth_center",
         keep=LIP_KEEP),
    Move("mouth_{s}_upper", out=1 / 12, down=-1 / 30, unit="lip_length"),
    Move("mouth_{s}_lower", out=1 / 10, down=-1 / 14, unit="lip_length"),
), description="AU12, lip corner puller (ours): corners up 0.26 and back (out) 0.18 lip "
               "length, towards the cheekbone; lip upper point down 1/20, lower point up 1/16 "
               "(the lips stretched thin); upper left/right out 1/12 and up 1/30, lower "
               "left/right out 1/10 and up 1/14 (the lower lip curves up with the corners)")

#: AU15's corner move (sad's and tired's with the lips' sides, angry's alone)
_CORNERS_DOWN = Move("mouth_{s}_corner", out=CORNER_DEPRESS_OUT, down=CORNER_DEPRESS,
                     unit="lip_length", keep_from="contour", keep=CHEEK_KEEP)

LIP_CORNER_DEPRESS_ACTION = Expression("lip_corner_depress", (
    _CORNERS_DOWN,
    Move("mouth_{s}_upper", down=LIP_SIDES_DEPRESS, unit="lip_length"),
    Move("mouth_{s}_lower", down=LIP_SIDES_DEPRESS, unit="lip_length"),
), description=f"AU15, lip corner depressor (ours): corners down {CORNER_DEPRESS:g} and out "
               f"{CORNER_DEPRESS_OUT:g} lip length; upper and lower left/right down "
               f"{LIP_SIDES_DEPRESS:g} (a sixth of the corners' drop: the mouth bends as one "
               "arch from a level middle; with the sides at 0.37 of the drop the lip line "
               "waved)")

#: angry's Table 5 "lips move downward": AU15's corner move alone, the pressed lips' sides
#: left where they are (with the sides arched down too the pressed mouth drew a wave, and
#: the classifier's P(angry) rose +0.14 on the dev faces against +0.28 with the corners
#: alone).
_CORNERS_DOWN_PRESSED = Expression(
    "lip_corner_depress_pressed", (_CORNERS_DOWN,),
    description=f"AU15's corners alone (ours, for angry): corners down {CORNER_DEPRESS:g} "
                f"and out {CORNER_DEPRESS_OUT:g} lip length, the lips' sides stay")

CHIN_RAISE_ACTION = Expression("chin_raise", (
    Move("chin_center", down=-1 / 12, unit="lip_length"),
), description="AU17, chin raiser (ours, mentalis): the chin's boss up 1/12 lip length; the "
               "lower lip goes up with it through the field (pushing the lip's middle up as "
               "well drew a bump in the middle of sad's arched mouth)")

# --------------------------------------------------------------------------------------------
# The presets

PAPER_HAPPY = Expression("paper_happy", parts=((CORNERS_UP, 1.0),
                                               (LOWER_LID_RAISE_ACTION, SLIGHTLY)),
                         description="Table 5: brows unchanged, corners up, lower lids "
                                     "slightly up")
PAPER_SAD = Expression("paper_sad", parts=((EYE_CLOSE_ACTION, SLIGHTLY),
                                           (LOWER_LID_RAISE_ACTION, SLIGHTLY),
                                           (BROW_RAISE, 1.0), (CORNERS_DOWN, 1.0)),
                       description="Table 5: lids slightly closed, brow start up with centre "
                                   "and end down (Table 3), corners strongly down (Table 4)")
PAPER_ANGRY = Expression("paper_angry", parts=((FROWN, 1.0), (EYE_CLOSE_ACTION, LIGHTLY),
                                               (CORNERS_DOWN, LIGHTLY)),
                         description="Table 5: brow start down and inward (Table 2), upper "
                                     "lids lightly closed, lips down (corners down lightly)")
PAPER_TIRED = Expression("paper_tired", parts=((EYE_CLOSE_ACTION, TIRED_LIDS),
                                               (CORNERS_DOWN, SLIGHTLY)),
                         description="Table 5: brows unchanged, upper lids close towards the "
                                     "lower lids, corners slightly down")

HAPPY = Expression("happy", parts=((LIP_CORNER_PULL_ACTION, 1.0), (CHEEK_RAISE_ACTION, 1.0)),
                   description="ours, FACS 6+12: corners up and back, cheeks and lower lids "
                               "raised")
SAD = Expression("sad", parts=((INNER_BROW_RAISE_ACTION, 1.0), (BROW_LOWER_ACTION, SAD_BROW_LOWER),
                               (EYE_CLOSE_ACTION, SAD_LIDS), (LIP_CORNER_DEPRESS_ACTION, 1.0),
                               (CHIN_RAISE_ACTION, 1.0)),
                 description="ours, FACS 1+4+15+17: brow heads up and together, upper lids a "
                             "little down, the mouth arched down, the chin pushed up")
ANGRY = Expression("angry", parts=((BROW_LOWER_ACTION, 1.0), (LID_TIGHTEN_ACTION, 1.0),
                                   (LIP_PRESS_ACTION, 1.0),
                                   (_CORNERS_DOWN_PRESSED, ANGRY_LIPS_DOWN)),
                   description="ours, FACS 4+7+23/24: brow heads down and together, lids "
                               "tightened, lips pressed thin")
TIRED = Expression("tired", parts=((EYE_CLOSE_ACTION, TIRED_LIDS),
                                   (LIP_CORNER_DEPRESS_ACTION, SLIGHTLY)),
                   description="ours, after Table 5: upper lids close towards the lower lids "
                               "(FACS 43), corners slightly down (15)")
NEUTRAL = Expression("neutral", description="no movement")

#: name -> Expression: our presets (FACS), the paper's presets of Table 5 (``paper_*``), the
#: atomic actions of Tables 2-4 and our action units.
EXPRESSIONS: dict[str, Expression] = {e.name: e for e in (
    HAPPY, SAD, ANGRY, TIRED, PAPER_HAPPY, PAPER_SAD, PAPER_ANGRY, PAPER_TIRED,
    FROWN, BROW_RAISE, CORNERS_UP, CORNERS_DOWN, EYE_CLOSE_ACTION, LOWER_LID_RAISE_ACTION,
    BROW_LOWER_ACTION, INNER_BROW_RAISE_ACTION, CHEEK_RAISE_ACTION, LID_TIGHTEN_ACTION,
    LIP_CORNER_PULL_ACTION, LIP_CORNER_DEPRESS_ACTION, CHIN_RAISE_ACTION, LIP_PRESS_ACTION,
    NEUTRAL)}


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
