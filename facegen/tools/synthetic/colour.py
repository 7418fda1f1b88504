"""Colour: light temperature as RGB gains, lip colour from skin."""

from __future__ import annotations

import math

import numpy as np

# ------------------------------------------------------------------------------------------
# colour helpers


def kelvin_gains(kelvin: float) -> np.ndarray:
    """Per-channel RGB gains of a black-body illuminant, relative to 6500 K.

    Parameters
    ----------
    kelvin : float
        Colour temperature, 1000..40000 K.

    Returns
    -------
    ndarray, float64 (3,)
        Multipliers for R, G, B (6500 K gives about 1, 1, 1; lower is warmer).

    Notes
    -----
    The curve fit of T. Helland (2012) to Mitchell Charity's black-body table, normalised
    by its own 6500 K value.
    """
    def raw(k: float) -> np.ndarray:
        t = k / 100.0
        if t <= 66:
            r = 255.0
            g = 99.4708025861 * math.log(t) - 161.1195681661
            b = 0.0 if t <= 19 else 138.5177312231 * math.log(t - 10) - 305.0447927307
        else:
            r = 329.698727446 * (t - 60) ** -0.1332047592
            g = 288.1221695283 * (t - 60) ** -0.0755148492
            b = 255.0
        return np.clip(np.array([r, g, b]), 1.0, 255.0)

    k = float(np.clip(kelvin, 1000, 40000))
    return raw(k) / raw(6500.0)


def lip_rgb(skin: tuple[int, int, int], redness: float) -> np.ndarray:
    """A lip colour for ``skin``: chromaticity inside the lip locus of Eq. 8 (``redness`` of
    the way up the band), somewhat darker than the skin, Eq. 9 satisfied where possible."""
    s = np.asarray(skin, dtype=np.float64)
    total = max(s.sum(), 60.0) * 0.86
    r_skin = s[0] / max(s.sum(), 1.0)
    r = float(np.clip(r_skin + 0.06, 0.45, 0.53))
    g_low = -0.776 * r * r + 0.5601 * r + 0.1766
    g = g_low + (0.12 + 0.6 * redness) * (0.2123 - 0.1766)
    rgb = np.array([r, g, 1.0 - r - g]) * total
    rgb[1:] = np.maximum(rgb[1:], 24.0)
    return rgb
