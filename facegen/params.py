"""Stage parameters: one frozen dataclass per stage, bundled in :class:`Params`.

Every number of the paper is a default here, never a literal buried in code. The formula
functions take the same defaults as keyword arguments by referring to these class
attributes, so that the paper's value lives in one place.

``Params()`` is the robust mode, the default everywhere; ``Params.paper()`` and
``Params.classic()`` are the other two (:data:`MODES`).

Params are frozen and hashable (a cache key for the workbench) and round-trip through JSON::

    p = Params().replace(skin={"cb_range": (85, 125)})
    assert Params.from_json(p.to_json()) == p
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from facegen._jsonio import dump_json, load_json
from facegen.errors import InvalidParamsError

__all__ = [
    "DEFAULT_MODE",
    "MODES",
    "ROBUST_STEPS",
    "BrowParams",
    "CleanupParams",
    "DetectParams",
    "EyeParams",
    "FieldSpec",
    "FaceRegionParams",
    "MouthParams",
    "NoseParams",
    "Params",
    "PointsParams",
    "SkinParams",
    "WarpParams",
    "WorkParams",
    "field_spec",
    "field_specs",
    "params_for_mode",
]


# ------------------------------------------------------------------------------------------
# Valid ranges. Every field of every stage declares its range (or its choices) next to its
# default with one of the helpers below; Params construction (direct, replace, from_dict,
# from_json, and so the CLI's --params and the workbench's loading) checks every value
# against it, and :func:`field_spec` gives the range to the workbench's sliders. The ranges
# are generous (extreme values are allowed) but each value inside one runs: no crash, no
# hang, no allocation beyond what the image size calls for (tests/test_params_ranges.py).


@dataclass(frozen=True)
class FieldSpec:
    """The valid values of one parameter.

    Attributes
    ----------
    kind : {"float", "int", "bool", "choice", "range", "vector"}
        ``"range"`` is an ordered pair ``(low, high)`` with ``lo <= low < high <= hi``;
        ``"vector"`` a fixed-shape tuple of numbers (nested for a matrix), each in [lo, hi].
    lo, hi : float or tuple of float or None
        Inclusive bounds (numbers, ranges, vectors; per element when tuples). ``hi = inf``
        means infinity itself is allowed; NaN never is.
    choices : tuple or None
        The allowed values of a ``"choice"`` (strings, or whole numbers).
    default : object
        The field's default.
    """

    kind: str
    lo: Any = None
    hi: Any = None
    choices: tuple | None = None
    default: Any = None

    def describe(self) -> str:
        """The range in words, for messages: ``"a number in [0, 0.5]"``."""
        if self.kind == "bool":
            return "true or false"
        if self.kind == "choice":
            return "one of " + ", ".join(repr(c) for c in self.choices)
        rng = f"[{_fmt(self.lo)}, {_fmt(self.hi)}]"
        if self.kind == "int":
            return f"a whole number in {rng}"
        if self.kind == "float":
            return f"a number in {rng}"
        if self.kind == "range":
            return f"a pair (low, high) with {_fmt(self.lo)} <= low < high <= {_fmt(self.hi)}"
        return f"a list of {_shape_text(self.default)} numbers, each in {rng}"

    def check(self, value: Any, where: str) -> Any:
        """``value`` converted to the field's type (lists to tuples, 3.0 to 3 for whole
        numbers), or InvalidParamsError naming ``where``, the value and the range."""
        if self.kind == "bool":
            if isinstance(value, (bool, np.bool_)):
                return bool(value)
            raise InvalidParamsError(f"{where} must be true or false, got {value!r}")
        if self.kind == "choice":
            for c in self.choices:
                if isinstance(c, str) == isinstance(value, str) and not isinstance(
                        value, (bool, np.bool_)) and value == c:
                    return c
            raise InvalidParamsError(f"{where} = {value!r} is not allowed; use "
                                     f"{self.describe()}")
        if self.kind in ("float", "int"):
            return self._number(value, where, self.lo, self.hi, self.kind == "int")
        value = _tupleize(value)
        if self.kind == "range":
            if not isinstance(value, tuple) or len(value) != 2:
                raise InvalidParamsError(f"{where} must be a list of 2 numbers (low, high), "
                                         f"got {value!r}")
            low, high = (self._number(v, where, self.lo, self.hi, False, whole=value)
                         for v in value)
            if not low < high:
                raise InvalidParamsError(f"{where} = {_fmt(value)} is reversed or empty; "
                                         f"use {self.describe()}")
            return (low, high)
        return self._vector(value, self.default, self.lo, self.hi, where, value)

    def _number(self, v, where, lo, hi, whole_number, whole=None):
        shown = _fmt(v if whole is None else whole)
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer,
                                                                 np.floating)):
            got = shown if whole is not None else repr(v)
            raise InvalidParamsError(f"{where} must be {self.describe()}, got {got}")
        f = float(v)
        if math.isnan(f) or (math.isinf(f) and not (f > 0 and hi == math.inf)):
            raise InvalidParamsError(f"{where} = {shown} is not allowed; use {self.describe()}")
        if whole_number:
            if f != math.floor(f):
                raise InvalidParamsError(f"{where} must be {self.describe()}, got {shown}")
        if not lo <= f <= hi:
            raise InvalidParamsError(f"{where} = {shown} is out of range; use {self.describe()}")
        return int(f) if whole_number else f

    def _vector(self, value, default, lo, hi, where, whole):
        if not isinstance(value, tuple) or len(value) != len(default):
            raise InvalidParamsError(f"{where} must be a list of {_shape_text(self.default)} "
                                     f"numbers, got {whole!r}")
        out = []
        for i, (v, d) in enumerate(zip(value, default, strict=True)):
            lo_i = lo[i] if isinstance(lo, tuple) else lo
            hi_i = hi[i] if isinstance(hi, tuple) else hi
            if isinstance(d, tuple):
                out.append(self._vector(_tupleize(v), d, lo_i, hi_i, where, whole))
            else:
                out.append(self._number(v, where, lo_i, hi_i, False, whole=whole))
        return tuple(out)


def _fmt(v: Any) -> str:
    if isinstance(v, tuple):
        return "(" + ", ".join(_fmt(x) for x in v) + ")"
    if isinstance(v, float):
        return f"{v:g}"
    return repr(v) if isinstance(v, str) else str(v)


def _shape_text(default: tuple) -> str:
    if default and isinstance(default[0], tuple):
        return f"{len(default)}x{len(default[0])}"
    return str(len(default))


def _spec_field(default: Any, spec: FieldSpec):
    return field(default=default, metadata={"spec": dataclasses.replace(spec, default=default)})


def _num(default: float, lo: float, hi: float):
    """A float field: ``lo <= value <= hi`` (``hi = math.inf``: infinity allowed)."""
    return _spec_field(float(default), FieldSpec("float", float(lo), float(hi)))


def _int(default: int, lo: int, hi: int):
    """A whole-number field: ``lo <= value <= hi``."""
    return _spec_field(int(default), FieldSpec("int", lo, hi))


def _flag(default: bool):
    """A true/false field."""
    return _spec_field(bool(default), FieldSpec("bool"))


def _one_of(default: Any, *choices: Any):
    """A field whose value is one of ``choices`` (strings or whole numbers)."""
    assert default in choices
    return _spec_field(default, FieldSpec("choice", choices=tuple(choices)))


def _span(default: tuple[float, float], lo: float, hi: float):
    """An ordered pair ``(low, high)``: ``lo <= low < high <= hi``; reversed is refused."""
    return _spec_field(tuple(float(v) for v in default), FieldSpec("range", float(lo), float(hi)))


def _vec(default: tuple, lo: Any, hi: Any):
    """A fixed-shape tuple of numbers (nested: a matrix), each in [lo, hi] (per element when
    ``lo``/``hi`` are tuples)."""
    return _spec_field(default, FieldSpec("vector", lo, hi))


class _Checked:
    """Base of the stage dataclasses: every value is checked against its FieldSpec when the
    object is made (however it is made), and pairs named in ``_ordered`` must not be
    reversed."""

    _ordered: ClassVar[tuple[tuple[str, str], ...]] = ()

    def __post_init__(self) -> None:
        stage = _STAGE_NAMES.get(type(self), type(self).__name__)
        for f in dataclasses.fields(self):
            spec = f.metadata.get("spec")
            if spec is None:
                continue
            value = getattr(self, f.name)
            checked = spec.check(value, f"{stage}.{f.name}")
            if checked is not value:
                object.__setattr__(self, f.name, checked)
        for a, b in self._ordered:
            va, vb = getattr(self, a), getattr(self, b)
            if va > vb:
                raise InvalidParamsError(
                    f"{stage}.{a} = {_fmt(va)} is above {stage}.{b} = {_fmt(vb)}; "
                    f"{a} must not exceed {b}")


@dataclass(frozen=True)
class SkinParams(_Checked):
    """Skin colour segmentation (paper section 2.1, Eq. 1-6).

    ``locus_upper``/``locus_lower`` are the (a, b, c) of ``g = a r^2 + b r + c`` (Eq. 2).
    The printed upper bound (-1.376, 1.743, 1.452) lies above 1 for every r; Soriano et al.
    (2000) give (-1.3767, 1.0743, 0.1452), the default here.
    """

    locus_upper: tuple[float, float, float] = _vec((-1.3767, 1.0743, 0.1452), -10, 10)
    locus_lower: tuple[float, float, float] = _vec((-0.776, 0.5601, 0.1766), -10, 10)
    white_center: tuple[float, float] = _vec((0.33, 0.33), 0, 1)  # Eq. 3
    white_radius: float = _num(0.02, 0, 1)            # Eq. 3: W >= radius^2 = 0.0004
    min_r_minus_g: float = _num(15.0, -255, 255)       # Eq. 4: R - G > 15
    require_r_gt_g_gt_b: bool = _flag(True)            # Eq. 4: R > G > B
    cb_range: tuple[float, float] = _span((90.0, 120.0), 0, 255)  # Eq. 6, open interval
    cr_range: tuple[float, float] = _span((120.0, 173.0), 0, 255)  # Eq. 6, open interval
    use_cbcr: bool = _flag(True)                       # skin = Eq. 4 AND Eq. 6
    # Eq. 5: BT.601 studio swing. The paper prints no offsets and +0.071 in the Cr row.
    ycbcr_matrix: tuple[tuple[float, float, float], ...] = _vec((
        (0.257, 0.504, 0.098), (-0.148, -0.291, 0.439), (0.439, -0.368, -0.071)), -2, 2)
    ycbcr_offset: tuple[float, float, float] = _vec((16.0, 128.0, 128.0), -255, 255)
    # robust (not the paper): colour constancy before the rules
    # (facegen.analysis.skin.color_constancy)
    # "none" (paper), "grey_world", "shades_of_grey", "max_rgb"
    constancy: str = _one_of("none", "none", "grey_world", "shades_of_grey", "max_rgb")
    # Minkowski p of shades-of-grey (1: grey world, inf: max-RGB)
    constancy_power: float = _num(6.0, 1, 32)
    constancy_strength: float = _num(1.0, 0, 1)  # 0..1: how far to the neutral (1: full correction)
    # with a face prior, balance only when the paper's rules find less than this share of
    # skin in the prior's centre (0: always; colours the rules already accept need no change).
    # The robust 0.85 lies between the synthetic faces' 0.89-0.96 and a cast's < 0.5; the
    # dev photos spread over 0.61-0.95
    constancy_below: float = _num(0.0, 0, 1)
    # robust: a per-image skin model seeded from the centre of the face prior, fitted in r-g
    # and CbCr (facegen.analysis.skin.adaptive_skin_mask); the skin mask is the paper's OR the
    # model's
    adaptive: bool = _flag(False)
    adaptive_radius: float = _num(3.0, 0.1, 20)  # Mahalanobis radius of the fitted Gaussians
    # the seed: the prior box's centre, this share of its size
    adaptive_seed: float = _num(0.35, 0.01, 1)


@dataclass(frozen=True)
class WorkParams(_Checked):
    """The working resolution (ours: the paper's images were a few hundred pixels wide).

    The analysis runs on a copy of the photo scaled so that the face has ``face_width``
    pixels (a crop around the face with ``context`` face widths of margin, on photos larger
    than ``max_size``); before the face is known, :func:`facegen.find_faces` looks at a copy
    whose long side is ``detect_size``. Every pixel threshold and structuring element of the
    paper is meant at that size. Photos whose long side is at most ``max_size`` are analysed
    as they are (the paper's behaviour at its own image sizes). ``enabled=False``: always the
    full image, as before.
    """

    enabled: bool = _flag(True)
    max_size: int = _int(800, 64, 100_000)  # long side up to which the photo is analysed as it is
    detect_size: int = _int(480, 32, 8000)  # long side of the copy the face candidates are found on
    face_width: float = _num(240.0, 16, 2000)  # the face's width at the working size, pixels
    context: float = _num(0.7, 0, 5)  # the crop: face box + this many face widths on every side
    max_upscale: float = _num(1.0, 1, 4)  # never enlarge (1) or at most this factor for small faces
    # ours (robust): turn the working copy so that a tilted face's eyes lie level (the
    # paper's rules search rows and columns of an upright face), when the candidate's roll
    # is at least min_roll degrees
    derotate: bool = _flag(False)
    min_roll: float = _num(5.0, 0, 90)
    # ours (speed, optional): a crop that is halved on its way to the working size gets sides
    # that are multiples of 2^halvings (grown by less than that), so that each halving is
    # OpenCV's exact 2x area average and not its general path (15x slower on a 12 MP photo's
    # crop: 12 MP analyses 0.12 -> 0.08 x dlib's time). Off by default: it moves points by a
    # resampling's sub-pixel change, and on the easy synthetic set it lifts the classic mode's
    # brows past the robust mode's (1.95 against 2.05 % NME)
    even_crop: bool = _flag(False)


@dataclass(frozen=True)
class DetectParams(_Checked):
    """Face candidates (facegen.analysis.candidates.find_faces): the skin components of section
    2.2/2.3
    and, in the robust mode, a face prior from OpenCV's bundled Haar cascades."""

    # "none" (the paper: skin components only) or "haar"
    prior: str = _one_of("none", "none", "haar")
    prior_size: int = _int(320, 32, 4000)  # long side of the small copy the cascades run on
    # smallest face the cascades look for, share of the short side
    min_face: float = _num(0.06, 0.01, 1)
    profile: bool = _flag(True)  # no frontal face: the profile cascade (both ways), turned heads
    eyes: bool = _flag(True)     # confirm a candidate by the eye (and eyeglasses) cascades
    max_faces: int = _int(12, 1, 100)  # candidates kept
    # no upright frontal face: the frontal cascade on the copy turned by +-1 and +-2 times
    # this angle (degrees; a tilted head), before the profile cascade; 0: never
    roll_step: float = _num(0.0, 0, 45)
    # ours (speed, optional): the step between the face cascades' window sizes (OpenCV's
    # scaleFactor). 1.2 / 1.25 scan 15 / 40 % faster but lose faces: the hard synthetic set
    # misses 10 / 5 % of its points (0 at 1.15), the dev faces' NME 6.92 -> 6.91 / 7.29 %
    scale_factor: float = _num(1.15, 1.05, 2)
    # with a prior: skin outside the prior's box (+ margins) is not face
    bound_search: bool = _flag(True)
    # ... left and right, in prior box widths (the ears, the jaw)
    bound_margin: float = _num(0.15, 0, 5)
    bound_top: float = _num(0.6, 0, 5)  # ... above, in box heights (the forehead up to the hair)
    bound_bottom: float = _num(0.3, 0, 5)  # ... below (the chin; the neck and hands below stay out)


@dataclass(frozen=True)
class PointsParams(_Checked):
    """Geometric consistency of the located points (robust mode; facegen.analysis.consistency)."""

    consistency: bool = _flag(False)  # replace points that break face proportions by estimates
    # how far a point may be from its estimate, x the usual spread
    tolerance: float = _num(1.0, 0, 100)
    # within keep x the tolerance a point stays as found; up to the tolerance it is drawn
    # towards the estimate; 1: only the outliers change
    keep: float = _num(0.3, 0, 1)
    # the same for face_bottom, searched again below the consistent mouth: the chin rule has
    # its own prior on the lip-to-chin distance, the proportion faces differ in most
    keep_chin: float = _num(0.5, 0, 1)


@dataclass(frozen=True)
class CleanupParams(_Checked):
    """Noise filtering (paper section 2.2): opening, closing, 8-connected labelling, area
    removal and hole filling."""

    kernel_size: int = _int(3, 1, 51)  # the paper's 3x3 square structuring element
    connectivity: int = _one_of(8, 4, 8)  # 8-adjacent labelling
    # components smaller than this share of the image go
    min_area_fraction: float = _num(0.001, 0, 1)
    fill_holes: bool = _flag(True)
    # ours: scale the kernel with the image: kernel_size at min(H, W) = reference_size
    # (QVGA, the paper's era), larger above; 0 = always kernel_size (the paper)
    reference_size: int = _int(240, 0, 10_000)


@dataclass(frozen=True)
class FaceRegionParams(_Checked):
    """Face region (paper sections 2.3 and 3.1): widest row, 1.1 ellipse, neck cut and the
    skin-ratio fallback of the Conclusions."""

    _ordered: ClassVar[tuple[tuple[str, str], ...]] = (("min_aspect_ratio", "max_aspect_ratio"),)

    # face length / face width (1.3 with hair, 1.05 covered)
    aspect_ratio: float = _num(1.1, 0.5, 3)
    # skin share inside the ellipse below which we try the next
    min_skin_ratio: float = _num(0.55, 0, 1)
    max_candidates: int = _int(5, 1, 100)  # components tried in order of size
    # a face smaller than this share of the image is noise
    min_face_fraction: float = _num(0.002, 0, 1)
    # pixels; narrower "faces" are noise (ours, not the paper's)
    min_face_width: int = _int(12, 1, 10_000)
    # ours, where the paper's construction fails (see facegen.analysis.face_region's Notes):
    # top edge to chin, clamped; "ratio": aspect x width (paper)
    length_mode: str = _one_of("measured", "measured", "ratio")
    # "measured": length clamped to [min, max] x width,
    min_aspect_ratio: float = _num(1.05, 0.5, 3)
    max_aspect_ratio: float = _num(1.3, 0.5, 3)  # the paper's range (covered forehead .. with hair)
    # cut where the jaw meets the neck; "ellipse" (paper)
    neck_mode: str = _one_of("junction", "junction", "ellipse")
    # the junction is where the row is this narrow at most
    neck_width_fraction: float = _num(0.65, 0, 1)
    chin_allowance: float = _num(0.1, 0, 2)  # chin below the junction, x width
    margin: float = _num(0.1, 0, 1)  # enlarge the semi-axes by this share (paper: 0)
    reject_frame: bool = _flag(True)  # a region touching top, left and right is a backdrop
    # robust: with a face prior, a region that does not fit its box is built from the box
    prior_check: bool = _flag(False)


@dataclass(frozen=True)
class EyeParams(_Checked):
    """Eye location (section 3.1): EyeMap (Eq. 7), Canny, non-skin, rules 1-3."""

    _ordered: ClassVar[tuple[tuple[str, str], ...]] = (("min_center_offset", "max_center_offset"),)

    # paper: 0.4 (eyes and brows in the upper two fifths);
    search_fraction: float = _num(0.55, 0, 1)
    band_top: float = _num(0.15, 0, 1)  # ours: eye lines measured at 0.30-0.52 of the length
    max_fraction: float = _num(0.85, 0, 1)  # ours: the search goes on down to here ...
    outside_weight: float = _num(0.5, 0, 1)  # ... where a pair counts this much (face cut wrong)
    max_height_to_width: float = _num(0.5, 0.01, 10)  # rule 1 (paper: 2/3; true eyes are 0.18-0.39)
    max_width_to_height: float = _num(4.0, 0.1, 100)  # rule 3 (paper: 2.5, which cuts normal eyes)
    canny_low: float = _num(50.0, 0, 1000)
    canny_high: float = _num(150.0, 0, 1000)
    eyemap_threshold: float = _num(0.6, 0, 1)  # share of the EyeMap maximum in the search band
    # ours (the paper gives no number): the scale of the search, in face widths
    peak_window: float = _num(0.08, 0.005, 1)  # box filter over EyeMap x non-skin, finds the eyes
    min_center_offset: float = _num(0.08, 0, 1)  # eye centre this far from the face axis, at least
    max_center_offset: float = _num(0.42, 0, 1)  # ... and at most
    max_pair_tilt: float = _num(0.12, 0, 1)  # the two eyes' heights differ by at most this
    # the pair's midpoint is this close to the face axis
    max_pair_asymmetry: float = _num(0.2, 0, 1)
    window_width: float = _num(0.34, 0.01, 2)  # the window scanned around each eye centre
    window_height: float = _num(0.16, 0.01, 2)
    max_seed_distance: float = _num(0.06, 0, 1)  # nearest non-skin component to the EyeMap peak
    ellipse_scale: float = _num(0.95, 0.05, 2)  # search inside the face ellipse shrunk by this
    sclera_delta: float = _num(25.0, -255, 255)  # grey above the window's skin median: sclera (eye)
    search_width: float = _num(160.0, 16, 2000)  # ours: eye pair searched at this face width (px)
    holes_only: bool = _flag(True)       # ours: only non-skin holes of the face component
    outline_weight: float = _num(0.6, 0, 1)  # ... non-skin off the holes (beard, hair) counts this
    use_chroma: bool = _flag(True)       # ours, after Hsu: weight by the chroma EyeMap
    chroma_power: float = _num(2.0, 0, 10)
    skin_weight: float = _num(0.3, 0, 1)  # ours: EyeMap on skin pixels counts this much
    iris_size: float = _num(0.08, 0.01, 0.5)  # ours: iris diameter, face widths (iris_map)
    iris_floor: float = _num(-1.0, -1, 10)  # ours: response x (floor + iris map); < 0: off
                                            # (helps behind glasses, fails on light irises)
    # ours: eye distance prior (mean, sd) in
    # face widths; sd 0 = off (it broke as many as it fixed)
    separation: tuple[float, float] = _vec((0.40, 0.0), (0.05, 0), (2, 2))


@dataclass(frozen=True)
class BrowParams(_Checked):
    """Brow location (section 3.1): rules 1-5."""

    max_gap_eye_heights: float = _num(3.0, 0, 20)  # rule 4: brow top to eye top <= 3 eye heights
    min_width_to_eye: float = _num(1.2, 0, 10)  # rule 2: brow width >= this x eye width (paper: 1)
    threshold: float = _num(1.0, 0, 2)  # dark cut between the box's min (0) and Otsu (1)
    # ours (the paper gives no number): the search box above each eye, in eye distances
    search_height: float = _num(0.5, 0.01, 3)
    search_gap: float = _num(0.08, 0, 2)
    extend_outer: float = _num(0.25, 0, 2)
    extend_inner: float = _num(0.12, 0, 2)
    # start/end y: "lowest" (paper), "middle", "highest"
    end_y: str = _one_of("middle", "lowest", "middle", "highest")
    # upper point of ties: "ear" (paper) or "middle"
    top_tie: str = _one_of("middle", "ear", "middle")
    top_span: float = _num(0.7, 0.01, 1)  # ours: upper point in the middle 70% (paper: 1)
    require_nonskin: bool = _flag(False)  # a brow pixel must also be non-skin
    first_run: bool = _flag(True)        # ours: per column only the lowest dark run
    contrast: float = _num(0.2, 0, 1)    # ours: or this much darker than the box's skin
    skin_percentile: float = _num(90.0, 0, 100)  # ... the skin's grey: this percentile of the box
    max_thickness: float = _num(0.2, 0.01, 10)  # ours: a taller dark run (eye distances) is hair
    lowness: float = _num(4.0, 0, 100)  # ours: preference for the dark part nearest the eye


@dataclass(frozen=True)
class MouthParams(_Checked):
    """Mouth location: lip colour (Eq. 8-9) and MouthMap (Eq. 10)."""

    _ordered: ClassVar[tuple[tuple[str, str], ...]] = (("box_top", "box_bottom"),)

    lip_locus_upper: tuple[float, float, float] = _vec((-0.776, 0.5601, 0.2123), -10, 10)  # Eq. 8
    lip_locus_lower: tuple[float, float, float] = _vec((-0.776, 0.5601, 0.1766), -10, 10)  # Eq. 8
    min_r_minus_g: float = _num(30.0, -255, 255)  # Eq. 9
    min_r_minus_b: float = _num(30.0, -255, 255)  # Eq. 9
    min_g: float = _num(20.0, 0, 255)  # Eq. 9
    min_b: float = _num(20.0, 0, 255)  # Eq. 9
    eta_factor: float = _num(0.95, 0, 10)  # Eq. 10, Hsu et al. 2002
    mouthmap_threshold: float = _num(0.5, 0, 1)  # binarisation, share of the MouthMap maximum
    mouthmap_low_threshold: float = _num(0.25, 0, 1)  # ours: hysteresis, connected to the above
    # the "maximum": this percentile of the box (100: paper)
    mouthmap_reference: float = _num(100.0, 0, 100)
    lip_gap: float = _num(0.06, 0, 1)  # ours: the other lip within this (face widths) joins
    corner_reach: float = _num(0.12, 0, 1)  # ours: corners follow Canny/dark along the lip line
                                            # up to this many face widths beyond the mask (0: off)
    corner_contrast: float = _num(0.25, 0, 1)  # ... "dark": this much below the box's skin median
    teeth: bool = _flag(True)         # ours: bright colourless pixels near the MouthMap join
    teeth_min_value: float = _num(150.0, 0, 255)  # ... HSV value >= this
    teeth_max_saturation: float = _num(0.25, 0, 1)  # ... and saturation <= this
    # ours: the search box (lower half of the face), in face widths / lengths
    box_half_width: float = _num(0.3, 0.01, 2)  # |x - face axis| <= this * width
    box_top: float = _num(0.5, 0, 2)  # rows from top + box_top * length ...
    box_bottom: float = _num(1.0, 0, 3)  # ... to top + box_bottom * length
    use_lip_color: bool = _flag(True)  # mouth = binarised MouthMap OR lip colour (Eq. 8-9)
    lip_reach: float = _num(0.03, 0, 1)  # ... lip colour only this near the MouthMap (face widths)
    box_from_eyes: bool = _flag(True)  # ours: rows below the found eyes instead of the half
    rows_from_eyes: tuple[float, float] = _span((0.6, 1.6), 0, 5)  # ... in eye-centre distances
    maps_below: float = _num(0.35, 0, 2)  # ours: the maps reach this share of the length below
    # face_bottom: "edge" (chin contour under the mouth centre), "arc" (ours, robust: the
    # chin's curved contour across the chin) or "region" (the face ellipse's bottom)
    chin: str = _one_of("edge", "edge", "arc", "region")
    # rows below the lower lip, eye distances
    chin_search: tuple[float, float] = _span((0.25, 0.95), 0, 5)
    chin_expected: float = _num(0.5, 0, 5)  # ... the prior's centre
    # "arc": half the arc's width and its rise (rows at the ends per eye distance of half
    # width, squared), eye distances; how much a contour curved the other way counts against
    chin_arc_half_width: float = _num(0.36, 0.01, 2)
    chin_arc_rise: float = _num(0.56, 0, 5)
    chin_arc_against: float = _num(1.0, 0, 5)


@dataclass(frozen=True)
class NoseParams(_Checked):
    """Nose location: nostrils (EyeMap/grey), wings (Canny), bridge (vertical Sobel)."""

    sobel_ksize: int = _one_of(3, 1, 3, 5, 7)
    dark_percentile: float = _num(5.0, 0, 100)
    # ours: the nose box and wing/bridge search, in eye-centre distances
    box_half_width: float = _num(0.35, 0.01, 2)  # |x - eyes' mid x| <= this * eye distance
    wing_half_width: float = _num(0.33, 0.01, 2)  # wings searched within this of the nose centre
    wing_rows: float = _num(0.15, 0, 2)  # ... and this far above the nose centre
    bridge_threshold: float = _num(0.5, 0, 1)  # |Sobel| share of the row maximum for a bridge edge
    # ours: nostrils at least this far from the mouth mask
    mouth_clearance: float = _num(0.08, 0, 1)
    # ours: rows below the eye line, eye dists
    nostril_rows: tuple[float, float] = _span((0.45, 0.92), 0, 3)


@dataclass(frozen=True)
class WarpParams(_Checked):
    """The warp of section 2.4 (Eq. 11-13)."""

    # "bicubic" (Eq. 13 with cubic_a) or "bilinear"
    kernel: str = _one_of("bicubic", "bicubic", "bilinear")
    # Eq. 13 is cubic convolution with a = -1; Keys: -0.5; OpenCV -0.75
    cubic_a: float = _num(-1.0, -2, 0)
    # shorten a displacement that would fold (and say by how much in GenerateResult) instead
    # of raising MeshError (generate(strict=True) raises)
    clamp: bool = _flag(True)
    # Not in the paper (see facegen/deformation/mesh.py): a ring of fixed anchor points around each
    # organ
    # mesh, so that points on the paper's outer boundary (brow top, mouth corners) can move
    # without folding a triangle and the displacement fades to zero with no seam.
    ring_scale: float = _num(1.35, 1, 5)  # ring = ellipse this many times the organ's extent
    ring_pad: float = _num(0.15, 0, 2)  # plus this fraction of the eye distance
    ring_points: int = _int(24, 6, 256)  # anchors on the ring
    # upper brow correction points at least this x brow length above
    brow_headroom: float = _num(0.3, 0, 5)
    # fixed cheek points beside the mouth corners (facegen/deformation/mesh.py)
    cheek_reach: float = _num(1.0, 0, 5)
    # points below the mouth at least this x lip length below corners
    chin_headroom: float = _num(1.0, 0, 5)
    # beside and below the mouth the ring stays inside this x the face contour estimated from
    # the points (facegen.deformation.mesh.face_contour), the cheek points and the points below the
    # mouth
    # inside (contour_scale - contour_band): the jaw line and the background do not move
    # (inf: off, the ring of ring_scale/ring_pad alone)
    contour_scale: float = _num(0.97, 0.5, math.inf)
    contour_band: float = _num(0.03, 0, 0.4)
    # a target triangle smaller than this x its source "folds"
    min_area_fraction: float = _num(0.01, 0, 1)
    # "triangles": the paper's piecewise-affine map (a crease along every edge); "smooth"
    # (ours): a C1 Clough-Tocher deformation over the same points
    # (facegen.deformation.mesh.SmoothTransform)
    mode: str = _one_of("smooth", "triangles", "smooth")
    # Not in the paper (facegen/deformation/mesh/field.py): the displacement as a field that
    # fades to zero with zero slope, each organ's moves over a radius of ``fade`` times its
    # longest move (at least ``fade_min`` eye distances); "triangles" samples it on a fine
    # mesh, "smooth" at every pixel. 0: the paper's organ triangles with their anchor ring
    # (and, in "smooth", the C1 Clough-Tocher map over them)
    fade: float = _num(4.0, 0, 20)
    fade_min: float = _num(0.5, 0, 5)
    # the faded field is multiplied by a window falling from 1 at (contour_scale -
    # contour_band - contour_fade) times the face contour to 0 at (contour_scale -
    # contour_band) times it: the jaw line, the silhouette and the background stay
    contour_fade: float = _num(0.16, 0.01, 1)
    # the faded field holds the skin this many lip lengths straight out from each mouth
    # corner still (facegen.deformation.generate.corner_holds): a corner's move bunches the
    # cheek beside it rather than carrying the jaw line (0: off)
    corner_hold: float = _num(0.45, 0, 5)


_STAGES: dict[str, type] = {
    "work": WorkParams,
    "detect": DetectParams,
    "skin": SkinParams,
    "cleanup": CleanupParams,
    "face": FaceRegionParams,
    "eyes": EyeParams,
    "brows": BrowParams,
    "mouth": MouthParams,
    "nose": NoseParams,
    "points": PointsParams,
    "warp": WarpParams,
}


_STAGE_NAMES: dict[type, str] = {cls: name for name, cls in _STAGES.items()}

#: the robust mode (``Params()``): stage -> the values that differ from the stage's own
#: defaults (the classic mode). The chin 0.57 outer-corner distances below the lip, searched
#: from 0.15 to 1.2: real chins lie 0.43-0.64 below, the synthetic faces' 0.18-0.38.
ROBUST_STEPS: dict[str, dict[str, Any]] = {
    "work": {"derotate": True},
    "detect": {"prior": "haar", "roll_step": 15.0},
    "face": {"prior_check": True},
    "skin": {"constancy": "shades_of_grey", "constancy_strength": 0.5,
             "constancy_below": 0.85, "adaptive": True},
    "mouth": {"chin": "arc", "chin_expected": 0.57, "chin_search": (0.15, 1.2)},
    "points": {"consistency": True},
}


_DEFAULT_STAGES: dict[str, Any] = {}


def _robust_stage(name: str):
    """One stage of ``Params()``: the stage's defaults with :data:`ROBUST_STEPS` applied
    (made once: the stages are frozen, so every ``Params()`` shares them)."""
    stage = _DEFAULT_STAGES.get(name)
    if stage is None:
        stage = _DEFAULT_STAGES[name] = _STAGES[name](**ROBUST_STEPS.get(name, {}))
    return stage


def _tupleize(value: Any) -> Any:
    if isinstance(value, list):
        return tuple(_tupleize(v) for v in value)
    return value


def _over_default(stage: str, values: Any) -> Any:
    """A stage's values from a dict over the stage's values in ``Params()``."""
    if not isinstance(values, dict):
        return values
    return {**dataclasses.asdict(_robust_stage(stage)), **values}


def _build(cls: type, values: dict[str, Any], where: str):
    if not isinstance(values, dict):
        raise InvalidParamsError(f"{where} must be an object, got {type(values).__name__}")
    names = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - set(names))
    if unknown:
        raise InvalidParamsError(
            f"unknown parameter(s) {', '.join(unknown)} in {where}; known: {', '.join(names)}")
    kwargs = {}
    for key, value in values.items():
        value = _tupleize(value)
        if "spec" not in names[key].metadata:   # a field without a declared range: its type
            default = getattr(cls, key, None)
            if isinstance(default, bool) and not isinstance(value, bool):
                raise InvalidParamsError(f"{where}.{key} must be true or false, got {value!r}")
            if isinstance(default, str) and not isinstance(value, str):
                raise InvalidParamsError(f"{where}.{key} must be a string, got {value!r}")
        kwargs[key] = value        # the FieldSpec checks and converts it (_Checked)
    return cls(**kwargs)


def field_spec(stage: str, name: str) -> FieldSpec:
    """The declared range (or choices) of one parameter: ``field_spec("skin", "white_radius")``.

    Returns
    -------
    FieldSpec
        ``kind`` ("float", "int", "bool", "choice", "range", "vector"), ``lo``, ``hi``,
        ``choices``, ``default``; ``describe()`` in words.

    Raises
    ------
    InvalidParamsError
        An unknown stage or field, or a field that declares no range.
    """
    if stage not in _STAGES:
        raise InvalidParamsError(f"unknown stage {stage!r}; known: {', '.join(_STAGES)}")
    for f in dataclasses.fields(_STAGES[stage]):
        if f.name == name:
            if "spec" not in f.metadata:
                raise InvalidParamsError(f"{stage}.{name} declares no range (facegen/params.py)")
            return f.metadata["spec"]
    raise InvalidParamsError(f"unknown parameter {name!r} in {stage}; known: "
                             f"{', '.join(f.name for f in dataclasses.fields(_STAGES[stage]))}")


def field_specs() -> dict[str, dict[str, FieldSpec | None]]:
    """Every stage -> field -> its FieldSpec (None for a field that declares no range)."""
    return {stage: {f.name: f.metadata.get("spec") for f in dataclasses.fields(cls)}
            for stage, cls in _STAGES.items()}


@dataclass(frozen=True)
class Params:
    """All stage parameters. ``Params()`` is the robust mode, the default of every front end
    (the library, the CLI, the workbench, ``tune`` and ``batch``); ``Params.paper()`` is the
    paper as published (with its misprints corrected) and ``Params.classic()`` the paper's rules
    with our named departures but no face detector, colour constancy, skin model or
    consistency. Each stage class alone (``SkinParams()``...) holds the classic values, so that
    the formula functions keep the paper's numbers as their defaults.

    Hashable and comparable; ``Params.from_json(p.to_json()) == p``.
    """

    work: WorkParams = field(default_factory=lambda: _robust_stage("work"))
    detect: DetectParams = field(default_factory=lambda: _robust_stage("detect"))
    skin: SkinParams = field(default_factory=lambda: _robust_stage("skin"))
    cleanup: CleanupParams = field(default_factory=lambda: _robust_stage("cleanup"))
    face: FaceRegionParams = field(default_factory=lambda: _robust_stage("face"))
    eyes: EyeParams = field(default_factory=lambda: _robust_stage("eyes"))
    brows: BrowParams = field(default_factory=lambda: _robust_stage("brows"))
    mouth: MouthParams = field(default_factory=lambda: _robust_stage("mouth"))
    nose: NoseParams = field(default_factory=lambda: _robust_stage("nose"))
    points: PointsParams = field(default_factory=lambda: _robust_stage("points"))
    warp: WarpParams = field(default_factory=lambda: _robust_stage("warp"))

    @classmethod
    def classic(cls) -> Params:
        """The paper's rules (skin colour, the face region, the organ rules) with the
        corrections of its misprints and our named departures from it (the scaled
        structuring element, the measured face length, the neck cut at the junction, the face
        margin, the backdrop test, the eye and brow rules' thresholds), but none of the robust
        steps: no face detector, colour constancy, skin model, upright turn, curved chin or
        consistency. Every stage's own defaults (``SkinParams()``...)."""
        return cls(**{name: stage() for name, stage in _STAGES.items()})

    @classmethod
    def paper(cls) -> Params:
        """The paper as printed-and-corrected (PAPER_NOTES.md), every departure of ours off.

        :meth:`classic` without: the scaled structuring element (the fixed 3x3), the measured
        face length (the 1.1 ratio), the neck cut at the junction (the ellipse's bottom), the
        face margin, the backdrop test; the eye rules at the paper's 2/3 and 2.5, the eye/brow
        band at the upper two fifths, brow rule 2 at 1 x the eye width, the brow start/end at
        the lowest pixel and the upper point's ties towards the ear over the whole brow. Kept:
        the parameters the paper gives no number for (search windows, in face widths), the
        working resolution (the identity at the paper's image sizes, up to ``work.max_size``;
        its crops as computed, ``work.even_crop`` off)
        and the corrections of misprinted formulas (PAPER_NOTES.md).
        """
        return cls.classic().replace(
            work={"even_crop": False},
            warp={"mode": "triangles", "fade": 0.0},
            cleanup={"reference_size": 0},
            face={"length_mode": "ratio", "neck_mode": "ellipse", "margin": 0.0,
                  "reject_frame": False},
            eyes={"search_fraction": 0.4, "max_height_to_width": 2.0 / 3.0,
                  "max_width_to_height": 2.5},
            brows={"min_width_to_eye": 1.0, "end_y": "lowest", "top_tie": "ear",
                   "top_span": 1.0})

    @classmethod
    def robust(cls) -> Params:
        """The default, ``Params()``: :meth:`classic` plus the steps beyond the paper for the
        photos people bring: a face prior from OpenCV's Haar cascades that chooses the skin
        region and bounds the searches (``detect.prior``), a tilted face turned upright
        (``work.derotate``, ``detect.roll_step``), colour constancy and a per-image skin model
        before and beside the skin rules (``skin.constancy``, ``skin.adaptive``), the chin's
        curved contour (``mouth.chin="arc"``) and the geometric consistency of the points
        (``points.consistency``). Each is one parameter; :data:`ROBUST_STEPS` lists them."""
        return cls()

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """Plain nested dict (tuples become lists), for JSON."""
        return json.loads(json.dumps(dataclasses.asdict(self)))

    def to_json(self, path: str | Path | None = None, *, indent: int = 2) -> str:
        """The parameters as JSON text; also written to ``path`` when given."""
        return dump_json(self.to_dict(), path, indent=indent)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Params:
        """Build from a (possibly partial) nested dict; missing values keep the defaults of
        ``Params()`` (a stage or a field left out)."""
        if not isinstance(data, dict):
            raise InvalidParamsError(f"parameters must be a JSON object, got {type(data).__name__}")
        unknown = sorted(set(data) - set(_STAGES))
        if unknown:
            raise InvalidParamsError(
                f"unknown stage(s) {', '.join(unknown)} in parameters; known: {', '.join(_STAGES)}")
        return cls(**{k: _build(_STAGES[k], _over_default(k, v), k) for k, v in data.items()})

    @classmethod
    def from_json(cls, text_or_path: str | Path) -> Params:
        """Load from JSON text or from a ``.json`` file path."""
        return cls.from_dict(load_json(text_or_path, what="parameters"))

    def replace(self, **stages: Any) -> Params:
        """A copy with some stage values changed: ``p.replace(skin={"white_radius": 0.03})``
        or ``p.replace(skin=SkinParams(...))``."""
        changes = {}
        for name, value in stages.items():
            if name not in _STAGES:
                raise InvalidParamsError(f"unknown stage {name!r}; known: {', '.join(_STAGES)}")
            if isinstance(value, dict):
                current = dataclasses.asdict(getattr(self, name))
                current.update(value)
                value = _build(_STAGES[name], current, name)
            changes[name] = value
        return dataclasses.replace(self, **changes)


#: mode name -> the Params it starts from (the CLI's ``--mode``, the workbench's switch,
#: ``tune``'s and ``batch``'s ``--mode``); :data:`DEFAULT_MODE` is ``Params()``
MODES: dict[str, Any] = {"paper": Params.paper, "classic": Params.classic,
                         "robust": Params.robust}
DEFAULT_MODE = "robust"
#: names kept working with a DeprecationWarning: old name -> mode
DEPRECATED_MODES: dict[str, str] = {"default": "classic"}


def params_for_mode(mode: str | None = None) -> Params:
    """``Params.paper()``, ``Params.classic()`` or ``Params.robust()`` (= ``Params()``) by
    name; ``None`` is :data:`DEFAULT_MODE`. ``"default"``, the classic mode's old name, still
    works with a DeprecationWarning."""
    if mode is None:
        mode = DEFAULT_MODE
    if mode in DEPRECATED_MODES:
        import warnings

        new = DEPRECATED_MODES[mode]
        warnings.warn(f"mode {mode!r} is now called {new!r}; the default mode is "
                      f"{DEFAULT_MODE!r}", DeprecationWarning, stacklevel=2)
        mode = new
    try:
        return MODES[mode]()
    except (KeyError, TypeError):
        raise InvalidParamsError(
            f"unknown mode {mode!r}; choose from {', '.join(MODES)}") from None
