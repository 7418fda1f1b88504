"""Stage parameters: one frozen dataclass per stage, bundled in :class:`Params`.

Every number of the paper is a default here, never a literal buried in code. The formula
functions take the same defaults as keyword arguments by referring to these class
attributes, so that the paper's value lives in one place.

Params are frozen and hashable (a cache key for the workbench) and round-trip through JSON::

    p = Params().replace(skin={"cb_range": (85, 125)})
    assert Params.from_json(p.to_json()) == p
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ._jsonio import dump_json, load_json
from .errors import InvalidParamsError

__all__ = [
    "MODES",
    "BrowParams",
    "CleanupParams",
    "DetectParams",
    "EyeParams",
    "FaceRegionParams",
    "MouthParams",
    "NoseParams",
    "Params",
    "PointsParams",
    "SkinParams",
    "WarpParams",
    "WorkParams",
    "params_for_mode",
]


@dataclass(frozen=True)
class SkinParams:
    """Skin colour segmentation (paper section 2.1, Eq. 1-6).

    ``locus_upper``/``locus_lower`` are the (a, b, c) of ``g = a r^2 + b r + c`` (Eq. 2).
    The printed upper bound (-1.376, 1.743, 1.452) lies above 1 for every r; Soriano et al.
    (2000) give (-1.3767, 1.0743, 0.1452), the default here.
    """

    locus_upper: tuple[float, float, float] = (-1.3767, 1.0743, 0.1452)
    locus_lower: tuple[float, float, float] = (-0.776, 0.5601, 0.1766)
    white_center: tuple[float, float] = (0.33, 0.33)   # Eq. 3
    white_radius: float = 0.02                        # Eq. 3: W >= radius^2 = 0.0004
    min_r_minus_g: float = 15.0                        # Eq. 4: R - G > 15
    require_r_gt_g_gt_b: bool = True                   # Eq. 4: R > G > B
    cb_range: tuple[float, float] = (90.0, 120.0)      # Eq. 6, open interval
    cr_range: tuple[float, float] = (120.0, 173.0)     # Eq. 6, open interval
    use_cbcr: bool = True                              # skin = Eq. 4 AND Eq. 6
    # Eq. 5: BT.601 studio swing. The paper prints no offsets and +0.071 in the Cr row.
    ycbcr_matrix: tuple[tuple[float, float, float], ...] = (
        (0.257, 0.504, 0.098), (-0.148, -0.291, 0.439), (0.439, -0.368, -0.071))
    ycbcr_offset: tuple[float, float, float] = (16.0, 128.0, 128.0)
    # robust (not the paper): colour constancy before the rules (facegen.skin.color_constancy)
    constancy: str = "none"      # "none" (paper), "grey_world", "shades_of_grey", "max_rgb"
    constancy_power: float = 6.0   # Minkowski p of shades-of-grey (1: grey world, inf: max-RGB)
    constancy_strength: float = 1.0  # 0..1: how far to the neutral (1: full correction)
    # robust: a per-image skin model seeded from the centre of the face prior, fitted in r-g
    # and CbCr (facegen.skin.adaptive_skin_mask); the skin mask is the paper's OR the model's
    adaptive: bool = False
    adaptive_radius: float = 3.0   # Mahalanobis radius of the fitted Gaussians
    adaptive_seed: float = 0.35    # the seed: the prior box's centre, this share of its size


@dataclass(frozen=True)
class WorkParams:
    """The working resolution (ours: the paper's images were a few hundred pixels wide).

    The analysis runs on a copy of the photo scaled so that the face has ``face_width``
    pixels (a crop around the face with ``context`` face widths of margin, on photos larger
    than ``max_size``); before the face is known, :func:`facegen.find_faces` looks at a copy
    whose long side is ``detect_size``. Every pixel threshold and structuring element of the
    paper is meant at that size. Photos whose long side is at most ``max_size`` are analysed
    as they are (the paper's behaviour at its own image sizes). ``enabled=False``: always the
    full image, as before.
    """

    enabled: bool = True
    max_size: int = 800          # long side up to which the photo is analysed as it is
    detect_size: int = 480       # long side of the copy the face candidates are found on
    face_width: float = 240.0    # the face's width at the working size, pixels
    context: float = 0.7         # the crop: face box + this many face widths on every side
    max_upscale: float = 1.0     # never enlarge (1) or at most this factor for small faces


@dataclass(frozen=True)
class DetectParams:
    """Face candidates (facegen.faces.find_faces): the skin components of section 2.2/2.3
    and, in the robust mode, a face prior from OpenCV's bundled Haar cascades."""

    prior: str = "none"          # "none" (the paper: skin components only) or "haar"
    prior_size: int = 480        # long side of the small copy the cascades run on
    min_face: float = 0.06       # smallest face the cascades look for, share of the short side
    profile: bool = True         # also the profile cascade (both directions) for turned heads
    eyes: bool = True            # confirm a candidate by the eye (and eyeglasses) cascades
    max_faces: int = 12          # candidates kept
    bound_search: bool = True    # with a prior: skin outside the prior's box (+ margin) is not face
    bound_margin: float = 0.35   # ... margin, in prior box widths


@dataclass(frozen=True)
class PointsParams:
    """Geometric consistency of the located points (robust mode; facegen.consistency)."""

    consistency: bool = False    # replace points that break face proportions by estimates
    tolerance: float = 1.0       # how far a point may be from its estimate, x the usual spread


@dataclass(frozen=True)
class CleanupParams:
    """Noise filtering (paper section 2.2): opening, closing, 8-connected labelling, area
    removal and hole filling."""

    kernel_size: int = 3            # the paper's 3x3 square structuring element
    connectivity: int = 8           # 8-adjacent labelling
    min_area_fraction: float = 0.001  # components smaller than this share of the image go
    fill_holes: bool = True
    # ours: scale the kernel with the image: kernel_size at min(H, W) = reference_size
    # (QVGA, the paper's era), larger above; 0 = always kernel_size (the paper)
    reference_size: int = 240


@dataclass(frozen=True)
class FaceRegionParams:
    """Face region (paper sections 2.3 and 3.1): widest row, 1.1 ellipse, neck cut and the
    skin-ratio fallback of the Conclusions."""

    aspect_ratio: float = 1.1       # face length / face width (1.3 with hair, 1.05 covered)
    min_skin_ratio: float = 0.55    # skin share inside the ellipse below which we try the next
    max_candidates: int = 5         # components tried in order of size
    min_face_fraction: float = 0.002  # a face smaller than this share of the image is noise
    min_face_width: int = 12        # pixels; narrower "faces" are noise (ours, not the paper's)
    # ours, where the paper's construction fails (see facegen.face_region's Notes):
    length_mode: str = "measured"   # top edge to chin, clamped; "ratio": aspect x width (paper)
    min_aspect_ratio: float = 1.05  # "measured": length clamped to [min, max] x width,
    max_aspect_ratio: float = 1.3   # the paper's range (covered forehead .. with hair)
    neck_mode: str = "junction"     # cut where the jaw meets the neck; "ellipse" (paper)
    neck_width_fraction: float = 0.65  # the junction is where the row is this narrow at most
    chin_allowance: float = 0.1     # chin below the junction, x width
    margin: float = 0.1             # enlarge the semi-axes by this share (paper: 0)
    reject_frame: bool = True       # a region touching top, left and right is a backdrop


@dataclass(frozen=True)
class EyeParams:
    """Eye location (section 3.1): EyeMap (Eq. 7), Canny, non-skin, rules 1-3."""

    search_fraction: float = 0.55        # paper: 0.4 (eyes and brows in the upper two fifths);
    band_top: float = 0.15               # ours: eye lines measured at 0.30-0.52 of the length
    max_fraction: float = 0.85           # ours: the search goes on down to here ...
    outside_weight: float = 0.5          # ... where a pair counts this much (face cut wrong)
    max_height_to_width: float = 0.5     # rule 1 (paper: 2/3; true eyes are 0.18-0.39)
    max_width_to_height: float = 4.0     # rule 3 (paper: 2.5, which cuts normal eyes)
    canny_low: float = 50.0
    canny_high: float = 150.0
    eyemap_threshold: float = 0.6        # share of the EyeMap maximum in the search band
    # ours (the paper gives no number): the scale of the search, in face widths
    peak_window: float = 0.08            # box filter over EyeMap x non-skin, finds the eyes
    min_center_offset: float = 0.08      # eye centre this far from the face axis, at least
    max_center_offset: float = 0.42      # ... and at most
    max_pair_tilt: float = 0.12          # the two eyes' heights differ by at most this
    max_pair_asymmetry: float = 0.2      # the pair's midpoint is this close to the face axis
    window_width: float = 0.34           # the window scanned around each eye centre
    window_height: float = 0.16
    max_seed_distance: float = 0.06      # nearest non-skin component to the EyeMap peak
    ellipse_scale: float = 0.95          # search inside the face ellipse shrunk by this
    sclera_delta: float = 25.0           # grey above the window's skin median: sclera (eye)
    search_width: float = 160.0          # ours: eye pair searched at this face width (px)
    holes_only: bool = True              # ours: only non-skin holes of the face component
    outline_weight: float = 0.6          # ... non-skin off the holes (beard, hair) counts this
    use_chroma: bool = True              # ours, after Hsu: weight by the chroma EyeMap
    chroma_power: float = 2.0
    skin_weight: float = 0.3             # ours: EyeMap on skin pixels counts this much
    iris_size: float = 0.08              # ours: iris diameter, face widths (iris_map)
    iris_floor: float = -1.0             # ours: response x (floor + iris map); < 0: off
                                         # (helps behind glasses, fails on light irises)
    separation: tuple[float, float] = (0.40, 0.0)  # ours: eye distance prior (mean, sd) in
                                         # face widths; sd 0 = off (it broke as many as it fixed)


@dataclass(frozen=True)
class BrowParams:
    """Brow location (section 3.1): rules 1-5."""

    max_gap_eye_heights: float = 3.0     # rule 4: brow top to eye top <= 3 eye heights
    min_width_to_eye: float = 1.2        # rule 2: brow width >= this x eye width (paper: 1)
    threshold: float = 1.0               # dark cut between the box's min (0) and Otsu (1)
    # ours (the paper gives no number): the search box above each eye, in eye distances
    search_height: float = 0.5
    search_gap: float = 0.08
    extend_outer: float = 0.25
    extend_inner: float = 0.12
    end_y: str = "middle"                # start/end y: "lowest" (paper), "middle", "highest"
    top_tie: str = "middle"              # upper point of ties: "ear" (paper) or "middle"
    top_span: float = 0.7                # ours: upper point in the middle 70% (paper: 1)
    require_nonskin: bool = False        # a brow pixel must also be non-skin
    first_run: bool = True               # ours: per column only the lowest dark run
    contrast: float = 0.2                # ours: or this much darker than the box's skin
    skin_percentile: float = 90.0        # ... the skin's grey: this percentile of the box
    max_thickness: float = 0.2           # ours: a taller dark run (eye distances) is hair
    lowness: float = 4.0                 # ours: preference for the dark part nearest the eye


@dataclass(frozen=True)
class MouthParams:
    """Mouth location: lip colour (Eq. 8-9) and MouthMap (Eq. 10)."""

    lip_locus_upper: tuple[float, float, float] = (-0.776, 0.5601, 0.2123)  # Eq. 8
    lip_locus_lower: tuple[float, float, float] = (-0.776, 0.5601, 0.1766)  # Eq. 8
    min_r_minus_g: float = 30.0       # Eq. 9
    min_r_minus_b: float = 30.0       # Eq. 9
    min_g: float = 20.0               # Eq. 9
    min_b: float = 20.0               # Eq. 9
    eta_factor: float = 0.95          # Eq. 10, Hsu et al. 2002
    mouthmap_threshold: float = 0.5   # binarisation, share of the MouthMap maximum
    mouthmap_low_threshold: float = 0.25  # ours: hysteresis, connected to the above
    mouthmap_reference: float = 100.0  # the "maximum": this percentile of the box (100: paper)
    lip_gap: float = 0.06             # ours: the other lip within this (face widths) joins
    corner_reach: float = 0.12        # ours: corners follow Canny/dark along the lip line
                                      # up to this many face widths beyond the mask (0: off)
    corner_contrast: float = 0.25     # ... "dark": this much below the box's skin median
    teeth: bool = True                # ours: bright colourless pixels near the MouthMap join
    teeth_min_value: float = 150.0    # ... HSV value >= this
    teeth_max_saturation: float = 0.25  # ... and saturation <= this
    # ours: the search box (lower half of the face), in face widths / lengths
    box_half_width: float = 0.3       # |x - face axis| <= this * width
    box_top: float = 0.5              # rows from top + box_top * length ...
    box_bottom: float = 1.0           # ... to top + box_bottom * length
    use_lip_color: bool = True        # mouth = binarised MouthMap OR lip colour (Eq. 8-9)
    lip_reach: float = 0.03           # ... lip colour only this near the MouthMap (face widths)
    box_from_eyes: bool = True        # ours: rows below the found eyes instead of the half
    rows_from_eyes: tuple[float, float] = (0.6, 1.6)  # ... in eye-centre distances
    maps_below: float = 0.35          # ours: the maps reach this share of the length below
    chin: str = "edge"                # face_bottom: "edge" (chin contour) or "region"
    chin_search: tuple[float, float] = (0.25, 0.95)  # rows below the lower lip, eye distances
    chin_expected: float = 0.5        # ... the prior's centre


@dataclass(frozen=True)
class NoseParams:
    """Nose location: nostrils (EyeMap/grey), wings (Canny), bridge (vertical Sobel)."""

    sobel_ksize: int = 3
    dark_percentile: float = 5.0
    # ours: the nose box and wing/bridge search, in eye-centre distances
    box_half_width: float = 0.35      # |x - eyes' mid x| <= this * eye distance
    wing_half_width: float = 0.33     # wings searched within this of the nose centre
    wing_rows: float = 0.15           # ... and this far above the nose centre
    bridge_threshold: float = 0.5     # |Sobel| share of the row maximum for a bridge edge
    mouth_clearance: float = 0.08     # ours: nostrils at least this far from the mouth mask
    nostril_rows: tuple[float, float] = (0.45, 0.92)  # ours: rows below the eye line, eye dists


@dataclass(frozen=True)
class WarpParams:
    """The warp of section 2.4 (Eq. 11-13)."""

    kernel: str = "bicubic"      # "bicubic" (Eq. 13 with cubic_a) or "bilinear"
    cubic_a: float = -1.0        # Eq. 13 is cubic convolution with a = -1; Keys: -0.5; OpenCV -0.75
    clamp: bool = False          # limit unsafe displacements instead of raising MeshError
    # Not in the paper (see facegen/mesh.py): a ring of fixed anchor points around each organ
    # mesh, so that points on the paper's outer boundary (brow top, mouth corners) can move
    # without folding a triangle and the displacement fades to zero with no seam.
    ring_scale: float = 1.35     # ring = ellipse this many times the organ's extent
    ring_pad: float = 0.15       # plus this fraction of the eye distance
    ring_points: int = 24        # anchors on the ring
    brow_headroom: float = 0.3   # upper brow correction points at least this x brow length above
    cheek_reach: float = 1.0     # fixed cheek points beside the mouth corners (facegen/mesh.py)
    chin_headroom: float = 1.0   # points below the mouth at least this x lip length below corners
    # beside and below the mouth the ring stays inside this x the face contour estimated from
    # the points (facegen.mesh.face_contour), the cheek points and the points below the mouth
    # inside (contour_scale - contour_band): the jaw line and the background do not move
    # (inf: off, the ring of ring_scale/ring_pad alone)
    contour_scale: float = 0.97
    contour_band: float = 0.03
    min_area_fraction: float = 0.01  # a target triangle smaller than this x its source "folds"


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


def _tupleize(value: Any) -> Any:
    if isinstance(value, list):
        return tuple(_tupleize(v) for v in value)
    return value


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
        default = getattr(cls, key, None)
        if isinstance(default, tuple) and (not isinstance(value, tuple)
                                           or len(value) != len(default)):
            raise InvalidParamsError(
                f"{where}.{key} must be a list of {len(default)} numbers, got {value!r}")
        if isinstance(default, bool) and not isinstance(value, bool):
            raise InvalidParamsError(f"{where}.{key} must be true or false, got {value!r}")
        if isinstance(default, (int, float)) and not isinstance(default, bool):
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise InvalidParamsError(f"{where}.{key} must be a number, got {value!r}")
            if isinstance(default, int) and not isinstance(default, bool) and \
                    float(value) != int(value):
                raise InvalidParamsError(f"{where}.{key} must be a whole number, got {value!r}")
            value = type(default)(value)
        if isinstance(default, str) and not isinstance(value, str):
            raise InvalidParamsError(f"{where}.{key} must be a string, got {value!r}")
        kwargs[key] = value
    return cls(**kwargs)


@dataclass(frozen=True)
class Params:
    """All stage parameters, with the paper's defaults.

    Hashable and comparable; ``Params.from_json(p.to_json()) == p``.
    """

    work: WorkParams = field(default_factory=WorkParams)
    detect: DetectParams = field(default_factory=DetectParams)
    skin: SkinParams = field(default_factory=SkinParams)
    cleanup: CleanupParams = field(default_factory=CleanupParams)
    face: FaceRegionParams = field(default_factory=FaceRegionParams)
    eyes: EyeParams = field(default_factory=EyeParams)
    brows: BrowParams = field(default_factory=BrowParams)
    mouth: MouthParams = field(default_factory=MouthParams)
    nose: NoseParams = field(default_factory=NoseParams)
    points: PointsParams = field(default_factory=PointsParams)
    warp: WarpParams = field(default_factory=WarpParams)

    @classmethod
    def paper(cls) -> Params:
        """The paper as printed-and-corrected (PAPER_NOTES.md), every departure of ours off.

        Off: the scaled structuring element (the fixed 3x3), the measured face length (the
        1.1 ratio), the neck cut at the junction (the ellipse's bottom), the face margin, the
        backdrop test; the eye rules at the paper's 2/3 and 2.5, the eye/brow band at the
        upper two fifths, brow rule 2 at 1 x the eye width, the brow start/end at the lowest
        pixel and the upper point's ties towards the ear over the whole brow. Kept: the
        parameters the paper gives no number for (search windows, in face widths), the
        working resolution (the identity at the paper's image sizes, up to ``work.max_size``)
        and the corrections of misprinted formulas (PAPER_NOTES.md).
        """
        return cls().replace(
            cleanup={"reference_size": 0},
            face={"length_mode": "ratio", "neck_mode": "ellipse", "margin": 0.0,
                  "reject_frame": False},
            eyes={"search_fraction": 0.4, "max_height_to_width": 2.0 / 3.0,
                  "max_width_to_height": 2.5},
            brows={"min_width_to_eye": 1.0, "end_y": "lowest", "top_tie": "ear",
                   "top_span": 1.0})

    @classmethod
    def robust(cls) -> Params:
        """Today's defaults plus the steps beyond the paper for the photos people bring: a
        face prior from OpenCV's Haar cascades that chooses the skin region and bounds the
        searches (``detect.prior``), colour constancy and a per-image skin model before and
        beside the skin rules (``skin.constancy``, ``skin.adaptive``) and the geometric
        consistency of the points (``points.consistency``)."""
        return cls().replace(
            detect={"prior": "haar"},
            skin={"constancy": "shades_of_grey", "adaptive": True},
            points={"consistency": True})

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """Plain nested dict (tuples become lists), for JSON."""
        return json.loads(json.dumps(dataclasses.asdict(self)))

    def to_json(self, path: str | Path | None = None, *, indent: int = 2) -> str:
        """The parameters as JSON text; also written to ``path`` when given."""
        return dump_json(self.to_dict(), path, indent=indent)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Params:
        """Build from a (possibly partial) nested dict; missing values keep the defaults."""
        if not isinstance(data, dict):
            raise InvalidParamsError(f"parameters must be a JSON object, got {type(data).__name__}")
        unknown = sorted(set(data) - set(_STAGES))
        if unknown:
            raise InvalidParamsError(
                f"unknown stage(s) {', '.join(unknown)} in parameters; known: {', '.join(_STAGES)}")
        return cls(**{k: _build(_STAGES[k], v, k) for k, v in data.items()})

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


#: mode name -> the Params it starts from (the CLI's ``--mode``, the workbench's switch)
MODES: dict[str, Any] = {"paper": Params.paper, "default": Params, "robust": Params.robust}


def params_for_mode(mode: str) -> Params:
    """``Params.paper()``, ``Params()`` or ``Params.robust()`` by name."""
    try:
        return MODES[mode]()
    except KeyError:
        raise InvalidParamsError(
            f"unknown mode {mode!r}; choose from {', '.join(MODES)}") from None
