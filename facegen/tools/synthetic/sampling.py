"""Drawing a face's parameters from a seed and a preset, and checking overrides."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from facegen.errors import InvalidParamsError
from facegen.tools.synthetic.params import (
    CLOTHES,
    HAIR_COLORS,
    HARD_CASES,
    IRIS_COLORS,
    MONK_TONES,
    PLAIN_BACKGROUNDS,
    PRESETS,
    SynthParams,
)

# ------------------------------------------------------------------------------------------
# parameters


def _choice(rng: np.random.Generator, seq):
    return seq[int(rng.integers(len(seq)))]


def sample_params(seed: int = 0, *, preset: str = "easy", **overrides: Any) -> SynthParams:
    """Draw the parameters of one face from ``seed``.

    Parameters
    ----------
    seed : int
        Any non-negative integer; the same seed (and overrides) gives the same face.
    preset : {"easy", "hard", "all"}
        Which distribution to draw from (see the module docstring).
    **overrides
        Any :class:`SynthParams` field, set after drawing (the other draws do not change).
        ``monk`` also sets ``skin_rgb``, ``hair_color`` sets ``hair_rgb`` and ``width`` the
        ``height`` (5:4 portrait) unless those are given too.

    Returns
    -------
    SynthParams

    Raises
    ------
    InvalidParamsError
        Unknown preset, unknown override, or a value out of range.
    """
    if preset not in PRESETS:
        raise InvalidParamsError(f"unknown preset {preset!r}; use one of {', '.join(PRESETS)}")
    try:
        seed = int(seed)
    except (TypeError, ValueError):
        raise InvalidParamsError(f"seed must be an integer, got {seed!r}") from None
    if seed < 0:
        raise InvalidParamsError(f"seed must be >= 0, got {seed}")
    names = {f.name for f in dataclasses.fields(SynthParams)}
    unknown = sorted(set(overrides) - names)
    if unknown:
        raise InvalidParamsError(f"unknown synthetic parameter(s) {', '.join(unknown)}; "
                                 f"known: {', '.join(sorted(names))}")
    salt = {"easy": 11, "hard": 23, "all": 37}[preset]
    rng = np.random.default_rng([seed, salt])
    u = rng.uniform
    # every draw happens in a fixed order whatever the preset, so overrides change nothing else
    draws = {k: u() for k in ("size", "fw", "cx", "cy", "roll", "aspect", "monk", "jit",
                              "bright", "amb", "lang", "ltilt", "temp", "hair", "long",
                              "bg", "bgc", "clothes", "iris", "lip")}
    geo = rng.uniform(-1, 1, 14)
    skin_jit = rng.integers(-4, 5, 3)
    nc = int(rng.integers(1, 3))
    case_perm = rng.permutation(len(HARD_CASES))

    if preset == "easy":
        cases: tuple[str, ...] = ()
        width = 400 + 20 * int(draws["size"] * 16)                 # 400..700
        if draws["size"] > 0.93:
            width = 900
    elif preset == "hard":
        cases = tuple(sorted(HARD_CASES[i] for i in case_perm[:nc]))
        width = int(round((200 + draws["size"] * 600) / 20)) * 20  # 200..800
        if draws["size"] > 0.85:
            width = 1000 + int(draws["jit"] * 3) * 200             # a few big ones
    else:
        cases = tuple(sorted(HARD_CASES[i] for i in case_perm[:int(draws["jit"] * 4)]))
        width = int(round((200 + draws["size"] * 1800) / 4)) * 4   # 200..2000
    hard = preset != "easy"
    c = set(cases)
    all_ = preset == "all"

    if all_:
        monk = 1 + int(draws["monk"] * 10)
    elif "very_dark" in c:
        monk = 8 + int(draws["monk"] * 3)
    elif "very_light" in c:
        monk = 1 + int(draws["monk"] * 4)
    else:
        monk = 5 + int(draws["monk"] * 3)
    monk = min(monk, 10)
    skin = tuple(int(np.clip(v + j, 0, 255)) for v, j in zip(MONK_TONES[monk], skin_jit,
                                                              strict=True))
    if "weak_light" in c:
        brightness = 0.42 + 0.2 * draws["bright"]
    elif hard:
        brightness = 0.8 + 0.45 * draws["bright"]
    else:
        brightness = 0.97 + 0.08 * draws["bright"]
    side = "side_light" in c
    ambient = (0.3 + 0.15 * draws["amb"]) if side else (0.62 + 0.06 * draws["amb"])
    light_angle = (-1 if draws["lang"] < 0.5 else 1) * (
        (60 + 40 * draws["ltilt"]) if side else 40 * draws["ltilt"])
    light_tilt = (0.7 + 0.2 * draws["ltilt"]) if side else 0.15 + 0.25 * draws["ltilt"]
    temp = (3200 + 5300 * draws["temp"]) if hard else (5200 + 1300 * draws["temp"])
    if c & {"very_light", "very_dark"} and not all_:
        temp = 5600 + 1200 * draws["temp"]    # the tone itself is the difficulty
    if "light_hair" in c:
        hair_color = "brown" if draws["hair"] < 0.5 else "blond"
    elif all_:
        hair_color = _choice(rng, list(HAIR_COLORS))
    else:
        hair_color = ("black", "dark_brown", "grey")[min(2, int(draws["hair"] * 3))]
    if "skin_background" in c:
        background = "skin"
    elif "textured_background" in c:
        background = "textured"
    else:
        background = "plain"
    if background == "skin":
        base = MONK_TONES[min(8, max(5, monk + (1 if draws["bgc"] < 0.5 else -1)))]
        bg_rgb = tuple(int(v) for v in base)
    else:
        bg_rgb = PLAIN_BACKGROUNDS[int(draws["bgc"] * len(PLAIN_BACKGROUNDS))]
    roll_max = 10.0 if hard else 4.0
    params = SynthParams(
        seed=seed, preset=preset, cases=cases, width=width, height=int(round(width * 1.25)),
        face_width_frac=(0.34 + 0.2 * draws["fw"]) if hard else (0.38 + 0.12 * draws["fw"]),
        center_x_frac=0.5 + (0.12 if hard else 0.05) * (draws["cx"] - 0.5),
        center_y_frac=0.46 + (0.06 if hard else 0.03) * (draws["cy"] - 0.5),
        roll_deg=round(roll_max * (2 * draws["roll"] - 1), 3),
        aspect=1.26 + 0.12 * draws["aspect"],
        monk=monk, skin_rgb=skin, lip_redness=0.3 + 0.4 * draws["lip"],
        brightness=round(brightness, 4), ambient=round(ambient, 4),
        light_angle_deg=round(light_angle, 3), light_tilt=round(light_tilt, 4),
        color_temp_k=round(temp, 1),
        hair_color=hair_color, hair_rgb=HAIR_COLORS[hair_color],
        hair_forehead="hair_forehead" in c, hair_long=draws["long"] < (0.4 if hard else 0.3),
        beard="beard" in c, glasses="glasses" in c,
        background=background, background_rgb=bg_rgb,
        clothes_rgb=CLOTHES[int(draws["clothes"] * len(CLOTHES))],
        iris=("brown", "dark", "hazel", "blue", "green")[int(draws["iris"] * (5 if hard else 3))],
        eye_y=-0.02 + 0.03 * geo[0], eye_inner_x=0.2 + 0.02 * geo[1],
        eye_width=0.4 + 0.03 * geo[2], eye_up=0.075 + 0.01 * geo[3],
        eye_down=0.05 + 0.008 * geo[4], eye_tilt=0.02 + 0.015 * geo[5],
        brow_gap=0.2 + 0.025 * geo[6], brow_arch=0.065 + 0.02 * geo[7],
        brow_thick=0.075 + 0.015 * geo[8], brow_extra=0.1 + 0.03 * geo[9],
        nose_y=0.5 + 0.03 * geo[10], nose_width=0.2 + 0.02 * geo[11],
        ridge=0.075 + 0.01 * geo[12], mouth_y=0.84 + 0.03 * geo[13],
        mouth_width=0.36 + 0.03 * geo[2], lip_up=0.075 + 0.01 * geo[5],
        lip_down=0.095 + 0.012 * geo[7],
        grain=(1.5 if "weak_light" in c else 0.0) if not all_ else round(2 * draws["jit"], 3),
        pores=0.018, blotch=0.02,
    )
    return _apply_overrides(params, overrides)


_RANGES = {"brightness": (0.05, 3.0), "face_width_frac": (0.1, 0.8), "aspect": (1.0, 2.0),
           "grain": (0.0, 50.0), "light_tilt": (0.0, 0.99), "color_temp_k": (1000.0, 40000.0),
           "ambient": (0.0, 1.5), "center_x_frac": (0.0, 1.0), "center_y_frac": (0.0, 1.0),
           "pores": (0.0, 0.5), "blotch": (0.0, 0.5), "lip_redness": (0.0, 1.0)}


def _apply_overrides(p: SynthParams, overrides: dict[str, Any]) -> SynthParams:
    o = dict(overrides)
    if "monk" in o:
        m = o["monk"]
        if not isinstance(m, (int, np.integer)) or not 1 <= int(m) <= 10:
            raise InvalidParamsError(f"monk must be a whole number 1..10, got {m!r}")
        o["monk"] = int(m)
        o.setdefault("skin_rgb", MONK_TONES[int(m)])
    if "hair_color" in o:
        if o["hair_color"] not in HAIR_COLORS:
            raise InvalidParamsError(f"unknown hair_color {o['hair_color']!r}; use one of "
                                     f"{', '.join(HAIR_COLORS)}")
        o.setdefault("hair_rgb", HAIR_COLORS[o["hair_color"]])
    if "background" in o and o["background"] not in ("plain", "textured", "skin"):
        raise InvalidParamsError(f"background must be plain, textured or skin, got "
                                 f"{o['background']!r}")
    if o.get("background") == "skin" and "background_rgb" not in o:
        o["background_rgb"] = MONK_TONES[min(8, max(5, (o.get("monk") or p.monk) + 1))]
    if "width" in o:
        w = o["width"]
        if not isinstance(w, (int, np.integer)) or not 64 <= int(w) <= 4000:
            raise InvalidParamsError(f"width must be a whole number of pixels 64..4000, got {w!r}")
        o.setdefault("height", int(round(int(w) * 1.25)))
    if "height" in o and (not isinstance(o["height"], (int, np.integer))
                          or not 64 <= int(o["height"]) <= 5000):
        raise InvalidParamsError(f"height must be a whole number of pixels 64..5000, "
                                 f"got {o['height']!r}")
    if "roll_deg" in o and abs(float(o["roll_deg"])) > 30:
        raise InvalidParamsError("roll_deg must lie within +-30 degrees (a small roll)")
    for key in ("skin_rgb", "hair_rgb", "background_rgb", "clothes_rgb"):
        if key in o:
            try:
                o[key] = tuple(int(v) for v in o[key])
            except (TypeError, ValueError):
                raise InvalidParamsError(f"{key} must be three integers 0..255") from None
            if len(o[key]) != 3 or not all(0 <= v <= 255 for v in o[key]):
                raise InvalidParamsError(f"{key} must be three integers 0..255, got {o[key]}")
    for key, value in list(o.items()):
        default = getattr(SynthParams, key, None)
        if isinstance(default, bool):
            if not isinstance(value, (bool, np.bool_)):
                raise InvalidParamsError(f"{key} must be true or false, got {value!r}")
            o[key] = bool(value)
        elif isinstance(default, (int, float)):
            if isinstance(value, (bool, np.bool_)) or not isinstance(
                    value, (int, float, np.integer, np.floating)) or not math.isfinite(value):
                raise InvalidParamsError(f"{key} must be a number, got {value!r}")
            if isinstance(default, int) and float(value) != int(value):
                raise InvalidParamsError(f"{key} must be a whole number, got {value!r}")
            o[key] = type(default)(value)
        elif isinstance(default, str) and not isinstance(value, str):
            raise InvalidParamsError(f"{key} must be a string, got {value!r}")
        elif key == "cases":
            if isinstance(value, str) or not all(v in HARD_CASES for v in value):
                raise InvalidParamsError(f"cases must be a list of {', '.join(HARD_CASES)}")
            o[key] = tuple(value)
    for key, (lo, hi) in _RANGES.items():
        if key in o and not lo <= o[key] <= hi:
            raise InvalidParamsError(f"{key} must lie within [{lo}, {hi}], got {o[key]!r}")
    if o.get("iris", p.iris) not in IRIS_COLORS:
        raise InvalidParamsError(f"iris must be one of {', '.join(IRIS_COLORS)}")
    if "hair_rgb" in o and "hair_color" not in o:
        o["hair_color"] = p.hair_color
    return dataclasses.replace(p, **o)
