"""What a synthetic face is made from (:class:`SynthParams`) and what it is (:class:`SynthFace`)."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from facegen.errors import InvalidParamsError
from facegen.points import FeaturePoints

#: The ten Monk Skin Tone Scale swatches (1 = lightest, 10 = darkest), sRGB.
MONK_TONES: dict[int, tuple[int, int, int]] = {
    1: (246, 237, 228), 2: (243, 231, 219), 3: (247, 234, 208), 4: (234, 218, 186),
    5: (215, 189, 150), 6: (160, 126, 86), 7: (130, 92, 67), 8: (96, 65, 52),
    9: (58, 49, 42), 10: (41, 36, 32),
}

#: Hair colours, sRGB. Black, dark brown and grey fail the paper's skin rule; brown and blond
#: fall inside it (the paper's hair problem) and are used by the hard preset only.
HAIR_COLORS: dict[str, tuple[int, int, int]] = {
    "black": (24, 20, 19), "dark_brown": (46, 34, 28), "brown": (96, 64, 40),
    "blond": (196, 164, 108), "grey": (150, 148, 146),
}

PLAIN_BACKGROUNDS = [(168, 184, 200), (172, 200, 178), (140, 142, 148), (186, 204, 226),
                      (70, 96, 108), (214, 216, 222), (120, 140, 170)]
CLOTHES = [(40, 52, 92), (44, 84, 64), (108, 110, 118), (222, 224, 228), (32, 32, 38),
            (36, 96, 110)]
IRIS_COLORS = {"brown": (62, 40, 26), "dark": (34, 24, 18), "hazel": (84, 66, 36),
         "blue": (66, 94, 122), "green": (62, 88, 60)}

PRESETS = ("easy", "hard", "all")
HARD_CASES = ("very_dark", "very_light", "weak_light", "skin_background", "hair_forehead",
               "beard", "glasses", "side_light", "textured_background", "light_hair")


@dataclass(frozen=True)
class SynthParams:
    """Everything :func:`render` needs; drawn by :func:`sample_params` from a seed.

    Lengths in face units (half the face oval width) unless said otherwise; fractions are of
    the image width/height.
    """

    seed: int = 0
    preset: str = "easy"
    cases: tuple[str, ...] = ()          # the hard cases this face was drawn for
    width: int = 512                    # image width, px
    height: int = 640                   # image height, px
    face_width_frac: float = 0.42       # face oval width / image width
    center_x_frac: float = 0.5          # face oval centre / image size
    center_y_frac: float = 0.47
    roll_deg: float = 0.0               # clockwise on screen, degrees
    aspect: float = 1.32                # face oval height / width
    monk: int = 6                       # Monk tone 1..10
    skin_rgb: tuple[int, int, int] = MONK_TONES[6]
    lip_redness: float = 0.45           # where the lip's g sits in the Eq. 8 band (0 = low)
    brightness: float = 1.0             # global exposure factor
    ambient: float = 0.62               # share of light that does not depend on the normal
    light_angle_deg: float = -30.0      # where light comes from: 0 = top, 90 = image right
    light_tilt: float = 0.3             # sine of the light's angle off the view axis
    color_temp_k: float = 6000.0        # illuminant colour temperature (6500 = neutral)
    hair_color: str = "black"
    hair_rgb: tuple[int, int, int] = HAIR_COLORS["black"]
    hair_forehead: bool = False         # bangs cover the forehead down to near the brows
    hair_long: bool = False
    beard: bool = False
    glasses: bool = False
    background: str = "plain"           # "plain", "textured" or "skin"
    background_rgb: tuple[int, int, int] = PLAIN_BACKGROUNDS[0]
    clothes_rgb: tuple[int, int, int] = CLOTHES[0]
    iris: str = "brown"
    eye_y: float = -0.02                # eye line (inner corners)
    eye_inner_x: float = 0.2
    eye_width: float = 0.4
    eye_up: float = 0.075               # upper lid height above the corner line at mid eye
    eye_down: float = 0.05              # lower lid depth below it
    eye_tilt: float = 0.02              # outer corner this much higher than the inner one
    brow_gap: float = 0.2               # brow inner end above the inner eye corner
    brow_arch: float = 0.07
    brow_thick: float = 0.075
    brow_extra: float = 0.1             # brow longer than the eye on the outer side
    nose_y: float = 0.5                 # nostril centre
    nose_width: float = 0.2             # wing x (half the nose width)
    ridge: float = 0.075                # half width of the nose ridge
    mouth_y: float = 0.84
    mouth_width: float = 0.36           # corner x
    lip_up: float = 0.075
    lip_down: float = 0.095
    grain: float = 0.0                  # per-pixel sensor noise, grey levels (sigma)
    pores: float = 0.018                # fine skin texture (a few px), relative
    blotch: float = 0.02                # low-frequency skin texture, relative

    def to_dict(self) -> dict[str, Any]:
        return json.loads(json.dumps(dataclasses.asdict(self)))

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> SynthParams:
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise InvalidParamsError(f"unknown synthetic parameter(s) {', '.join(unknown)}; "
                                     f"known: {', '.join(sorted(names))}")
        vals = {k: tuple(v) if isinstance(v, list) else v for k, v in data.items()}
        return cls(**vals)


@dataclass(frozen=True, eq=False)
class SynthFace:
    """A rendered synthetic face and its truth.

    Attributes
    ----------
    image : ndarray, uint8 (H, W, 3)
    points : FeaturePoints
        Every located point and the Table 1 correction points, source ``"truth"``.
    mask : ndarray, bool (H, W)
        The true face: pixels of the face oval not covered by hair (ears and neck excluded).
    ellipse : dict
        ``{"center": [cx, cy], "axes": [ax, ay], "angle": deg}``: the face oval; ``axes`` are
        semi-axes (horizontal, vertical before the roll), ``angle`` is the roll (clockwise).
    params : SynthParams
    layers : dict of str -> bool ndarray
        Pixels of drawn parts (``"brows"``, ``"lips"``, ``"sclera"``, ``"iris"``, ``"pupils"``,
        ``"nostrils"``, ``"hair"``, ``"beard"``, ``"glasses"``) -- empty when loaded from disk.
    extras : dict
        Further exact facts: pupil centres ``"pupils"`` ([x, y] right, left) and the iris radius.
    name : str
    """

    image: np.ndarray
    points: FeaturePoints
    mask: np.ndarray
    ellipse: dict[str, Any]
    params: SynthParams
    layers: dict[str, np.ndarray] = field(default_factory=dict)
    extras: dict[str, Any] = field(default_factory=dict)
    name: str = ""
