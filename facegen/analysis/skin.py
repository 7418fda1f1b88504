"""Skin colour segmentation (paper section 2.1, Eq. 1-6).

Each equation is a function of its own, so that the workbench can show every partial mask and
a test can check each bound on hand-computed pixels::

    r, g, _ = normalized_rgb(img)                 # Eq. 1
    locus = skin_locus_mask(r, g)                 # Eq. 2 (Soriano's locus)
    white = white_filter_mask(r, g)               # Eq. 3 (True = not white, kept)
    rgb = rgb_rule_mask(img)                      # Eq. 4, the RGB part: R > G > B, R - G > 15
    y, cb, cr = ycbcr(img)                        # Eq. 5 (BT.601 studio swing)
    cbcr = cbcr_mask(cb, cr)                      # Eq. 6 (hair filter)
    skin = locus & white & rgb & cbcr             # Eq. 4 AND Eq. 6 == skin_mask(img)

Every mask is bool ``(H, W)``; every map is float32 ``(H, W)``; the image is RGB uint8.

References
----------
.. [1] C.-Y. Sheu, W.-T. Hsieh, Y.-W. Shou, "Automatic Generation of Facial Expression Using
   Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014, section 2.1.
.. [2] M. Soriano, B. Martinkauppi, S. Huovinen, M. Laaksonen, "Skin detection in video under
   changing illumination conditions", Proc. 15th ICPR, 2000 (the skin locus of Eq. 2).
.. [3] R.-L. Hsu, M. Abdel-Mottaleb, A. K. Jain, "Face detection in color images", IEEE
   T-PAMI 24(5), 2002 (YCbCr skin and hair cues).
.. [4] ITU-R BT.601, studio-swing RGB to YCbCr (the matrix of Eq. 5, with its offsets).
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np

from facegen.errors import FaceNotFoundError, InvalidImageError
from facegen.io import require_color
from facegen.params import SkinParams

__all__ = [
    "PRINTED_LOCUS_UPPER",
    "PRINTED_YCBCR_MATRIX",
    "adaptive_skin_mask",
    "box_mask",
    "cbcr_mask",
    "color_constancy",
    "fit_skin_model",
    "normalized_rgb",
    "prior_centre_share",
    "rgb_rule_mask",
    "skin_locus_mask",
    "skin_mask",
    "skin_masks",
    "skin_stage",
    "white_filter_mask",
    "ycbcr",
]

#: Eq. 2's upper bound as printed in [1]: above 1 for every r, so it rejects nothing. Pass it
#: as ``upper=PRINTED_LOCUS_UPPER`` to see what the printed formula does.
PRINTED_LOCUS_UPPER: tuple[float, float, float] = (-1.376, 1.743, 1.452)

#: Eq. 5's matrix as printed in [1]: no offsets, and +0.071 for B in the Cr row (BT.601 has
#: -0.071, so that grey has Cr = 128). Pass ``matrix=PRINTED_YCBCR_MATRIX, offset=(0, 0, 0)``
#: to reproduce the printed formula.
PRINTED_YCBCR_MATRIX: tuple[tuple[float, float, float], ...] = (
    (0.257, 0.504, 0.098), (-0.148, -0.291, 0.439), (0.439, -0.368, 0.071))


def check_rgb(rgb: Any, name: str = "rgb") -> np.ndarray:
    """``rgb`` when it is an RGB uint8 ``(H, W, 3)`` image, else InvalidImageError."""
    if not isinstance(rgb, np.ndarray):
        raise InvalidImageError(f"{name} must be a numpy array, got {type(rgb).__name__}; "
                                "load it with facegen.load_image")
    if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
        raise InvalidImageError(
            f"{name} must be an RGB uint8 array of shape (H, W, 3), got {rgb.dtype} "
            f"{rgb.shape}; load it with facegen.load_image")
    if rgb.shape[0] < 1 or rgb.shape[1] < 1:
        raise InvalidImageError(f"{name} is empty: shape {rgb.shape}")
    return rgb


_check_rgb = check_rgb


def _check_pair(a: Any, b: Any, names: str) -> tuple[np.ndarray, np.ndarray]:
    a = np.asarray(a)
    b = np.asarray(b)
    if a.shape != b.shape:
        raise InvalidImageError(f"{names} must have the same shape, got {a.shape} and {b.shape}")
    return a, b


def _channels(rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    # cv2.split gives contiguous planes (numpy slices of an interleaved image are strided).
    r, g, b = cv2.split(np.ascontiguousarray(rgb))
    return r, g, b


def _rg(rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eq. 1 as float32 planes (split in uint8 first: OpenCV splits float32 images slowly)."""
    big, gch, bch = (c.astype(np.float32) for c in _channels(rgb))
    s = big + gch
    s += bch
    # R+G+B is a whole number, so max(S, 1) changes only S = 0, where R = G = B = 0 anyway.
    np.maximum(s, np.float32(1.0), out=s)
    return cv2.divide(big, s), cv2.divide(gch, s), cv2.divide(bch, s)


def normalized_rgb(rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Normalised colour coordinates r, g, b (Eq. 1).

    Parameters
    ----------
    rgb : ndarray of uint8, shape (H, W, 3)
        The image.

    Returns
    -------
    r, g, b : ndarray of float32, shape (H, W)
        ``R / (R + G + B)`` and so on. A black pixel (``R + G + B = 0``) has no chromaticity:
        it gets ``r = g = b = 0`` (no division warning), which lies outside the skin locus, so
        black is never skin.

    Notes
    -----
    Eq. 1 of [1]_: ``r = R/(R+G+B)``, ``g = G/(R+G+B)``, ``b = B/(R+G+B)``, ``r + g + b = 1``.
    Only r and g are used by Eq. 2-4.

    References
    ----------
    .. [1] Sheu, Hsieh, Shou (2014), section 2.1, Eq. 1.
    """
    return _rg(_check_rgb(rgb))


def ycbcr(rgb: np.ndarray, *,
          matrix: tuple[tuple[float, float, float], ...] = SkinParams.ycbcr_matrix,
          offset: tuple[float, float, float] = SkinParams.ycbcr_offset,
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Y, Cb, Cr of an RGB image (Eq. 5).

    Parameters
    ----------
    rgb : ndarray of uint8, shape (H, W, 3)
        The image.
    matrix : 3 rows of 3 floats, optional
        The rows giving Y, Cb and Cr from (R, G, B). Default: BT.601 studio swing
        ``(0.257, 0.504, 0.098), (-0.148, -0.291, 0.439), (0.439, -0.368, -0.071)``.
    offset : 3 floats, optional
        Added to (Y, Cb, Cr). Default ``(16, 128, 128)``.

    Returns
    -------
    y, cb, cr : ndarray of float32, shape (H, W)
        Y in [16, 235], Cb and Cr in [16, 240] for 8-bit input (not rounded).

    Notes
    -----
    Eq. 5 of [1]_ prints the BT.601 studio-swing matrix without its offsets, and with +0.071
    for B in the Cr row. The thresholds of Eq. 6 (``90 < Cb < 120``, ``120 < Cr < 173``) only
    make sense with the offsets (without them Cb and Cr of skin are near 0), and the BT.601
    coefficient is -0.071 (each chroma row sums to 0 so that grey has Cb = Cr = 128). The
    printed values are :data:`PRINTED_YCBCR_MATRIX` with ``offset=(0, 0, 0)``.

    References
    ----------
    .. [1] Sheu, Hsieh, Shou (2014), section 2.1, Eq. 5.
    .. [2] ITU-R BT.601.
    """
    rgb = _check_rgb(rgb)
    m = np.asarray(matrix, dtype=np.float32).reshape(3, 3)
    o = np.asarray(offset, dtype=np.float32).reshape(3, 1)
    rows = np.hstack([m, o])
    f = np.ascontiguousarray(rgb).astype(np.float32)
    # one single-channel transform per output: OpenCV splits float32 images slowly
    y, cb, cr = (cv2.transform(f, rows[i:i + 1]).reshape(rgb.shape[:2]) for i in range(3))
    return y, cb, cr


def skin_locus_mask(r: np.ndarray, g: np.ndarray, *,
                    upper: tuple[float, float, float] = SkinParams.locus_upper,
                    lower: tuple[float, float, float] = SkinParams.locus_lower) -> np.ndarray:
    """The skin locus in normalised rg (Eq. 2): ``g_low(r) < g < g_up(r)``.

    Parameters
    ----------
    r, g : ndarray of float, shape (H, W)
        Normalised colour (Eq. 1, :func:`normalized_rgb`).
    upper, lower : 3 floats (a, b, c), optional
        The bounds ``g = a r^2 + b r + c``. Defaults are Soriano's locus:
        upper ``(-1.3767, 1.0743, 0.1452)``, lower ``(-0.776, 0.5601, 0.1766)``.

    Returns
    -------
    ndarray of bool, shape (H, W)
        True strictly between the two parabolas.

    Notes
    -----
    Eq. 2 of [1]_ prints the upper bound as ``-1.376 r^2 + 1.743 r + 1.452``, which is above 1
    for every r in [0, 1] and so rejects nothing; it is :data:`PRINTED_LOCUS_UPPER`. The
    paper cites Soriano et al. [2]_, whose coefficients are the default.

    References
    ----------
    .. [1] Sheu, Hsieh, Shou (2014), section 2.1, Eq. 2.
    .. [2] Soriano et al. (2000), the skin locus.
    """
    r, g = _check_pair(r, g, "r and g")
    au, bu, cu = (np.float32(v) for v in upper)
    al, bl, cl = (np.float32(v) for v in lower)
    g_up = (au * r + bu) * r + cu
    g_low = (al * r + bl) * r + cl
    return (g > g_low) & (g < g_up)


def white_filter_mask(r: np.ndarray, g: np.ndarray, *,
                      center: tuple[float, float] = SkinParams.white_center,
                      radius: float = SkinParams.white_radius) -> np.ndarray:
    """The white filter (Eq. 3): True where a pixel is NOT white, i.e. is kept.

    Parameters
    ----------
    r, g : ndarray of float, shape (H, W)
        Normalised colour (Eq. 1).
    center : (r0, g0), optional
        Centre of the white disc in rg, default ``(0.33, 0.33)``.
    radius : float, optional
        Its radius, default 0.02.

    Returns
    -------
    ndarray of bool, shape (H, W)
        ``W = (r - r0)^2 + (g - g0)^2 >= radius^2``: outside the white disc.

    Notes
    -----
    Eq. 3 of [1]_ prints ``W > 0.0004`` and Eq. 4 uses ``W >= 0.0004``; we follow Eq. 4 (a
    pixel exactly on the circle is kept). Grey and white pixels (r = g = 1/3) are removed.

    References
    ----------
    .. [1] Sheu, Hsieh, Shou (2014), section 2.1, Eq. 3 and 4.
    """
    r, g = _check_pair(r, g, "r and g")
    dr = r - np.float32(center[0])
    dg = g - np.float32(center[1])
    return dr * dr + dg * dg >= np.float32(radius) ** 2


def rgb_rule_mask(rgb: np.ndarray, *, min_r_minus_g: float = SkinParams.min_r_minus_g,
                  require_r_gt_g_gt_b: bool = SkinParams.require_r_gt_g_gt_b) -> np.ndarray:
    """The RGB part of Eq. 4: ``R > G > B`` and ``R - G > 15``.

    Parameters
    ----------
    rgb : ndarray of uint8, shape (H, W, 3)
        The image.
    min_r_minus_g : float, optional
        ``R - G`` must exceed this, default 15.
    require_r_gt_g_gt_b : bool, optional
        Also require ``R > G > B`` (default True).

    Returns
    -------
    ndarray of bool, shape (H, W)

    Notes
    -----
    Eq. 4 of [1]_ is ``S = locus (Eq. 2) & white filter (Eq. 3) & R > G > B & R - G > 15``;
    this function is its RGB part (the rules of Kovac et al. cited as [27] in the paper), so
    that each part can be shown alone. Integer arithmetic: ``R - G > t`` is evaluated as the
    saturated uint8 difference ``> floor(t)``, exact for whole-number pixels.

    References
    ----------
    .. [1] Sheu, Hsieh, Shou (2014), section 2.1, Eq. 4.
    """
    rgb = _check_rgb(rgb)
    big, gch, bch = _channels(rgb)
    return _rgb_rule(big, gch, bch, min_r_minus_g, require_r_gt_g_gt_b)


def _rgb_rule(big: np.ndarray, gch: np.ndarray, bch: np.ndarray, min_r_minus_g: float,
              require_r_gt_g_gt_b: bool) -> np.ndarray:
    t = float(np.floor(min_r_minus_g))
    if t < 0:
        out = (big.astype(np.int16) - gch.astype(np.int16)) > t
    else:
        out = cv2.subtract(big, gch) > t  # saturated: 0 where G >= R
    if require_r_gt_g_gt_b:
        out &= big > gch
        out &= gch > bch
    return out


def cbcr_mask(cb: np.ndarray, cr: np.ndarray, *,
              cb_range: tuple[float, float] = SkinParams.cb_range,
              cr_range: tuple[float, float] = SkinParams.cr_range) -> np.ndarray:
    """The CbCr hair filter (Eq. 6): ``90 < Cb < 120`` and ``120 < Cr < 173``.

    Parameters
    ----------
    cb, cr : ndarray of float, shape (H, W)
        Chroma from :func:`ycbcr` (with the BT.601 offsets).
    cb_range, cr_range : (low, high), optional
        Open intervals, defaults ``(90, 120)`` and ``(120, 173)``.

    Returns
    -------
    ndarray of bool, shape (H, W)
        True where both chroma values lie strictly inside their ranges.

    Notes
    -----
    Eq. 6 of [1]_; the paper prints the two conditions on two lines of one case, read as AND
    (Hsu et al. [2]_ use the same CbCr box for skin). It removes the yellow-brown hair that
    passes Eq. 4.

    References
    ----------
    .. [1] Sheu, Hsieh, Shou (2014), section 2.1, Eq. 6.
    .. [2] Hsu, Abdel-Mottaleb, Jain (2002).
    """
    cb, cr = _check_pair(cb, cr, "cb and cr")
    lo_b, hi_b = (np.float32(v) for v in cb_range)
    lo_r, hi_r = (np.float32(v) for v in cr_range)
    return (cb > lo_b) & (cb < hi_b) & (cr > lo_r) & (cr < hi_r)


def skin_masks(rgb: np.ndarray, params: SkinParams | None = None, *,
               model: dict[str, Any] | None = None,
               radius: float = SkinParams.adaptive_radius) -> dict[str, np.ndarray]:
    """Every mask of section 2.1 at once (sharing Eq. 1 and Eq. 5 between them).

    Parameters
    ----------
    rgb : ndarray of uint8, shape (H, W, 3)
    params : SkinParams, optional
        The paper's defaults when omitted.
    model, radius : optional
        A skin model of :func:`fit_skin_model`: also ``skin_model``, the mask of
        :func:`adaptive_skin_mask`, from the same r, g, Cb and Cr.

    Returns
    -------
    dict
        ``skin_locus`` (Eq. 2), ``skin_white`` (Eq. 3, True = not white), ``skin_rgb``
        (Eq. 4's RGB rules), ``skin_cbcr`` (Eq. 6) and ``skin`` (Eq. 4 AND Eq. 6; Eq. 4 alone
        when ``params.use_cbcr`` is False), all bool ``(H, W)``.

    Notes
    -----
    Eq. 1-6 of [1]_; see the functions of each equation.

    References
    ----------
    .. [1] Sheu, Hsieh, Shou (2014), section 2.1.
    """
    rgb = np.ascontiguousarray(_check_rgb(rgb))
    p = params or SkinParams()
    h, w = rgb.shape[:2]
    names = _MASKS + (("skin_model",) if model is not None else ())
    out = {k: np.empty((h, w), bool) for k in names}
    # Row blocks of about _BLOCK_PIXELS pixels keep every float32 temporary in cache (and
    # away from the allocator's fresh pages): same formulas, same results, 2-4x faster.
    # What every block shares is made once (the Eq. 5 rows, the model's inverse covariances).
    step = max(1, _BLOCK_PIXELS // w)
    m = np.hstack([np.asarray(p.ycbcr_matrix, np.float32).reshape(3, 3),
                   np.asarray(p.ycbcr_offset, np.float32).reshape(3, 1)])
    invs = None if model is None else (np.linalg.inv(model["cov_rg"]),
                                       np.linalg.inv(model["cov_cbcr"]))
    for y0 in range(0, h, step):
        _skin_block(rgb[y0:y0 + step], p, out, slice(y0, y0 + step), model, radius, m, invs)
    return out


_MASKS = ("skin_locus", "skin_white", "skin_rgb", "skin_cbcr", "skin")
#: 64K pixels: 256 KB float32 temporaries; smaller blocks pay Python's per-block cost (at
#: 16K, 40 % of the time on a 640x480 image), larger ones leave the caches
_BLOCK_PIXELS = 65536


def _skin_block(rgb: np.ndarray, p: SkinParams, out: dict[str, np.ndarray], rows: slice,
                model: dict[str, Any] | None = None, radius: float = 0.0,
                m: np.ndarray | None = None, invs: tuple | None = None) -> None:
    big, gch, bch = cv2.split(rgb)
    rf = big.astype(np.float32)
    gf = gch.astype(np.float32)
    s = cv2.add(rf, gf)
    s = cv2.add(s, bch, dtype=cv2.CV_32F)
    np.maximum(s, np.float32(1.0), out=s)       # Eq. 1, black -> r = g = 0
    r = cv2.divide(rf, s)
    g = cv2.divide(gf, s)
    locus = skin_locus_mask(r, g, upper=p.locus_upper, lower=p.locus_lower)
    white = white_filter_mask(r, g, center=p.white_center, radius=p.white_radius)
    rule = _rgb_rule(big, gch, bch, p.min_r_minus_g, p.require_r_gt_g_gt_b)
    if m is None:
        m = np.hstack([np.asarray(p.ycbcr_matrix, np.float32).reshape(3, 3),
                       np.asarray(p.ycbcr_offset, np.float32).reshape(3, 1)])
    f = rgb.astype(np.float32)
    cb = cv2.transform(f, m[1:2]).reshape(r.shape)
    cr = cv2.transform(f, m[2:3]).reshape(r.shape)
    cbcr = cbcr_mask(cb, cr, cb_range=p.cb_range, cr_range=p.cr_range)
    skin = locus & white
    skin &= rule
    if p.use_cbcr:
        skin &= cbcr
    for name, mask in zip(_MASKS, (locus, white, rule, cbcr, skin), strict=True):
        out[name][rows] = mask
    if model is not None:
        out["skin_model"][rows] = _model_mask(r, g, cb, cr, (big, gch, bch), white, model,
                                              radius, invs)


def _model_mask(r, g, cb, cr, channels, white, model, radius, invs=None) -> np.ndarray:
    """:func:`adaptive_skin_mask` from its planes (Eq. 1, Eq. 5, Eq. 3's white filter);
    ``invs``: the inverses of the model's two covariances, when made already."""
    r2 = float(radius) ** 2
    inv_rg, inv_cbcr = (None, None) if invs is None else invs
    m = _mahalanobis2(r, g, model["mean_rg"], model["cov_rg"], inv_rg) < r2
    m &= _mahalanobis2(cb, cr, model["mean_cbcr"], model["cov_cbcr"], inv_cbcr) < r2
    big, gch, bch = channels
    top = cv2.max(cv2.max(big, gch), bch)
    m &= (top > 0) & (top < 250)                      # neither black nor clipped
    m &= white                                        # Eq. 3
    return m


def skin_mask(rgb: np.ndarray, params: SkinParams | None = None) -> np.ndarray:
    """The skin mask: Eq. 4 AND Eq. 6 (bool ``(H, W)``). See :func:`skin_masks`.

    Notes
    -----
    Section 2.1 of [1]_.

    References
    ----------
    .. [1] Sheu, Hsieh, Shou (2014), section 2.1.
    """
    return skin_masks(rgb, params)["skin"]


# ---------------------------------------------------------------------------------------------
# beyond the paper (the robust mode): colour constancy and a per-image skin model
def color_constancy(rgb: np.ndarray, *, method: str = "shades_of_grey",
                    power: float = SkinParams.constancy_power,
                    strength: float = SkinParams.constancy_strength,
                    ) -> tuple[np.ndarray, tuple[float, float, float]]:
    """The image with its illuminant's colour removed (ours, before the skin rules).

    Parameters
    ----------
    rgb : ndarray of uint8, shape (H, W, 3)
    method : {"grey_world", "shades_of_grey", "max_rgb", "none"}
        Grey world (Buchsbaum 1980: the scene averages to grey), shades of grey (Finlayson &
        Trezzi 2004: the Minkowski ``power``-mean of each channel is grey; p = 1 is grey world,
        p -> inf is max-RGB) or max-RGB (the brightest pixel is white).
    power : float, optional
        The Minkowski p of shades of grey (6, Finlayson and Trezzi's best on their set).
    strength : float, optional
        0..1: the gains are raised to this power (1: full correction, 0: none).

    Returns
    -------
    balanced : ndarray of uint8, shape (H, W, 3)
    gains : (gR, gG, gB)
        The per-channel gains applied (their mean is 1: the brightness is kept).

    Notes
    -----
    Not in [1]_: Eq. 2-6 are fixed regions of a colour space and fail under a coloured
    illuminant (a cold or magenta cast moves every face outside them). The illuminant
    estimate ignores clipped pixels (any channel at 255) and black ones. On a photo that is
    mostly face, grey world also greys the skin; shades of grey with p = 6 weighs the bright
    (often neutral) pixels more and suffers less from that.

    References
    ----------
    .. [1] Sheu, Hsieh, Shou (2014), section 2.1.
    .. [5] G. Finlayson, E. Trezzi, "Shades of gray and colour constancy", Proc. IS&T/SID
       Color Imaging Conference, 2004.
    """
    rgb = _check_rgb(rgb)
    if method == "none" or strength == 0:
        return rgb, (1.0, 1.0, 1.0)
    f = np.ascontiguousarray(rgb).reshape(-1, 3)
    step = max(1, f.shape[0] // 50_000)           # a subsample is as good an estimate
    f = f[::step]
    # on contiguous channel planes, in integers (exact: the float32 sums of whole numbers)
    cr, cg, cb = np.ascontiguousarray(f.T)
    ok = (np.maximum(np.maximum(cr, cg), cb) < 255) & (cr.astype(np.uint16) + cg + cb > 30)
    if ok.sum() < 16:
        return rgb, (1.0, 1.0, 1.0)
    f = f[ok]
    if method == "grey_world":
        e = (f.astype(np.float64) / 255.0).mean(axis=0)
    elif method == "shades_of_grey":
        if not np.isfinite(power) or power <= 0:
            raise InvalidImageError(f"constancy power must be a positive number, got {power}")
        # (v / 255) ** power of the 256 values a channel can take, looked up: the same
        # float64 numbers as the power of every pixel (and so the same mean), 10x faster
        table = (np.arange(256, dtype=np.float64) / 255.0) ** power
        e = np.mean(table[f], axis=0) ** (1.0 / power)
    elif method == "max_rgb":
        f = f.astype(np.float64) / 255.0
        e = np.percentile(f, 99.5, axis=0)
    else:
        raise InvalidImageError(f"unknown colour constancy {method!r}; choose grey_world, "
                                "shades_of_grey, max_rgb or none")
    e = np.maximum(e, 1e-6)
    gains = (e.mean() / e) ** float(strength)
    gains = gains / gains.mean()
    lut = np.clip(np.arange(256)[None, :] * gains[:, None] + 0.5, 0, 255).astype(np.uint8)
    # one 3-channel table: each channel through its own row, in one pass
    out = cv2.LUT(np.ascontiguousarray(rgb), np.ascontiguousarray(lut.T).reshape(1, 256, 3))
    return out, tuple(float(g) for g in gains)


def box_mask(shape: tuple[int, ...], box, *, margin: float = 0.0, top: float | None = None,
             bottom: float | None = None) -> np.ndarray:
    """Bool ``(H, W)`` mask of an ``(x0, y0, x1, y1)`` box (pixel edges) widened by
    ``margin`` box widths left and right, ``top`` and ``bottom`` box heights above and below
    (both ``margin`` box widths when omitted)."""
    h, w = shape[:2]
    x0, y0, x1, y1 = (float(v) for v in box)
    m = margin * (x1 - x0)
    up = m if top is None else top * (y1 - y0)
    down = m if bottom is None else bottom * (y1 - y0)
    out = np.zeros((h, w), bool)
    r0, r1 = max(0, int(np.floor(y0 - up))), min(h, int(np.ceil(y1 + down)))
    c0, c1 = max(0, int(np.floor(x0 - m))), min(w, int(np.ceil(x1 + m)))
    out[r0:r1, c0:c1] = True
    return out


def fit_skin_model(rgb: np.ndarray, box, *, seed: float = SkinParams.adaptive_seed,
                   params: SkinParams | None = None) -> dict[str, Any] | None:
    """Fit a Gaussian skin model in r-g (Eq. 1) and in CbCr (Eq. 5) to a face's own pixels.

    Parameters
    ----------
    rgb : ndarray of uint8, shape (H, W, 3)
    box : (x0, y0, x1, y1)
        The face prior's box (a cascade face: brows to mouth, cheek to cheek).
    seed : float, optional
        The seed is the middle ``seed`` of the box's width, over the rows from 0.42 to 0.72
        of its height (nose and cheeks, under the eyes, above the mouth).

    Returns
    -------
    dict or None
        ``mean_rg``, ``cov_rg``, ``mean_cbcr``, ``cov_cbcr`` (2-vectors and 2x2 matrices),
        ``seed_box`` and ``n`` (pixels used); None when the seed holds fewer than 20 pixels.

    Notes
    -----
    Ours (the robust mode). The seed's pixels between the 10th and 90th percentile of Y
    (no nostrils, no highlights) are fitted, twice trimmed to those within 2 sigma (so that
    the remaining highlights and shadows do not stretch the model towards grey); each
    covariance gets a floor (a face of one flat colour would otherwise give a model a few
    units wide).
    """
    p = params or SkinParams()
    rgb = _check_rgb(rgb)
    x0, y0, x1, y1 = (float(v) for v in box)
    cx, bw, bh = (x0 + x1) / 2.0, x1 - x0, y1 - y0
    sx0, sx1 = int(round(cx - seed * bw / 2)), int(round(cx + seed * bw / 2))
    sy0, sy1 = int(round(y0 + 0.42 * bh)), int(round(y0 + 0.72 * bh))
    h, w = rgb.shape[:2]
    sx0, sx1, sy0, sy1 = max(0, sx0), min(w, sx1), max(0, sy0), min(h, sy1)
    patch = rgb[sy0:sy1, sx0:sx1].reshape(-1, 3)
    if patch.shape[0] < 20:
        return None
    y, cb, cr = ycbcr(patch.reshape(-1, 1, 3), matrix=p.ycbcr_matrix, offset=p.ycbcr_offset)
    y, cb, cr = y.ravel(), cb.ravel(), cr.ravel()
    lo, hi = np.percentile(y, [10, 90])
    keep = (y >= lo) & (y <= hi)
    if keep.sum() < 20:
        return None
    r, g, _ = normalized_rgb(patch[keep].reshape(-1, 1, 3))
    rg = np.stack([r.ravel(), g.ravel()], axis=1).astype(np.float64)
    cc = np.stack([cb[keep], cr[keep]], axis=1).astype(np.float64)
    inl = np.ones(len(rg), bool)
    for _ in range(2):          # trim: highlights and shadows stretch the model towards grey
        m1, c1 = rg[inl].mean(axis=0), np.cov(rg[inl].T) + np.eye(2) * 0.006 ** 2
        m2, c2 = cc[inl].mean(axis=0), np.cov(cc[inl].T) + np.eye(2) * 1.5 ** 2
        d1 = np.einsum("ij,jk,ik->i", rg - m1, np.linalg.inv(c1), rg - m1)
        d2 = np.einsum("ij,jk,ik->i", cc - m2, np.linalg.inv(c2), cc - m2)
        nxt = (d1 < 4.0) & (d2 < 4.0)
        if nxt.sum() < 20:
            break
        inl = nxt
    return {"mean_rg": rg[inl].mean(axis=0),
            "cov_rg": np.cov(rg[inl].T) + np.eye(2) * 0.01 ** 2,
            "mean_cbcr": cc[inl].mean(axis=0),
            "cov_cbcr": np.cov(cc[inl].T) + np.eye(2) * 2.5 ** 2,
            "seed_box": (sx0, sy0, sx1, sy1), "n": int(inl.sum())}


def _mahalanobis2(x: np.ndarray, y: np.ndarray, mean, cov, inv=None) -> np.ndarray:
    if inv is None:
        inv = np.linalg.inv(cov)
    dx = x - np.float32(mean[0])
    dy = y - np.float32(mean[1])
    return (np.float32(inv[0, 0]) * dx * dx + np.float32(2 * inv[0, 1]) * dx * dy
            + np.float32(inv[1, 1]) * dy * dy)


def adaptive_skin_mask(rgb: np.ndarray, model: dict[str, Any], *,
                       radius: float = SkinParams.adaptive_radius,
                       params: SkinParams | None = None) -> np.ndarray:
    """Pixels within ``radius`` (Mahalanobis) of a fitted skin model in both r-g and CbCr.

    Parameters
    ----------
    rgb : ndarray of uint8, shape (H, W, 3)
    model : dict
        From :func:`fit_skin_model`.
    radius : float, optional
        The Mahalanobis radius in each plane (3: about 99 % of a Gaussian's pixels).

    Returns
    -------
    ndarray of bool, shape (H, W)

    Notes
    -----
    Ours: the paper's locus (Eq. 2) and CbCr box (Eq. 6) are fixed; the face's own colour
    under this photo's light is the better reference when a face prior says where the face
    is. Black pixels (R + G + B = 0) and clipped ones (a channel at 250 or more: a white
    backdrop) are never skin, nor the near-grey ones that Eq. 3's white filter refuses.
    """
    p = params or SkinParams()
    rgb = _check_rgb(rgb)
    r, g, _ = normalized_rgb(rgb)
    _, cb, cr = ycbcr(rgb, matrix=p.ycbcr_matrix, offset=p.ycbcr_offset)
    white = white_filter_mask(r, g, center=p.white_center, radius=p.white_radius)
    return _model_mask(r, g, cb, cr, cv2.split(np.ascontiguousarray(rgb)), white, model,
                       radius)


def _centre_slices(shape, box, columns: tuple[float, float] = (0.25, 0.75),
                   rows: tuple[float, float] = (0.3, 0.8)) -> tuple[slice, slice] | None:
    """Rows and columns of the centre of ``box`` inside an image of ``shape`` (None: empty)."""
    h, w = shape[:2]
    x0, y0, x1, y1 = (float(v) for v in box)
    bw, bh = x1 - x0, y1 - y0
    c0, c1 = int(max(0, x0 + columns[0] * bw)), int(min(w, x0 + columns[1] * bw))
    r0, r1 = int(max(0, y0 + rows[0] * bh)), int(min(h, y0 + rows[1] * bh))
    if c1 <= c0 or r1 <= r0:
        return None
    return slice(r0, r1), slice(c0, c1)


def prior_centre_share(mask: np.ndarray, box, *, columns: tuple[float, float] = (0.25, 0.75),
                       rows: tuple[float, float] = (0.3, 0.8)) -> float:
    """The share of ``mask`` in the centre of a face detector's box (ours, robust mode).

    The centre (``columns`` and ``rows`` as fractions of the box: the cheeks, nose and
    mouth, below the brows and inside the hairline) is skin on a face; when the paper's
    rules accept most of it the colours need no balancing (``skin.constancy_below``).
    """
    sl = _centre_slices(mask.shape, box, columns, rows)
    return 0.0 if sl is None else float(mask[sl].mean())


def skin_stage(a) -> None:
    """Pipeline stage ``skin``: adds maps skin_locus, skin_white, skin_rgb, skin_cbcr, skin.

    With the robust steps (each off in ``Params.paper()`` and ``Params.classic()``, on in
    ``Params()``):
    ``skin.constancy`` first balances the colours (map ``balanced``, the image every later
    colour rule reads; ``info["constancy_gains"]``), with ``skin.constancy_below`` only
    when the paper's skin covers less than that share of the face prior's centre
    (:func:`prior_centre_share`, ``info["constancy_skin_share"]``); ``skin.adaptive`` fits a
    skin model to the face prior's centre (map ``skin_model``, ``info["skin_model"]``) and
    the skin is the paper's (map ``skin_paper``) OR the model's; with a face prior and
    ``detect.bound_search`` the skin outside the prior's box widened by
    ``detect.bound_margin`` is dropped (map ``skin_bound``), and so is the skin outside a box
    the user gave (``analyze(face=box)``).

    Raises InvalidImageError for a grayscale image and FaceNotFoundError (reason
    ``"no_skin"``) when no pixel is skin-coloured (the maps are added first, so
    ``exc.partial`` shows them).
    """
    require_color(a.image, stage="skin segmentation")
    p: SkinParams = a.params.skin
    rgb = a.image
    prior = a.info.get("face_prior")
    balance = p.constancy != "none"
    if balance and p.constancy_below > 0 and prior is not None:
        # the rules are per pixel: the centre's own skin is the whole mask's there
        sl = _centre_slices(rgb.shape, prior)
        share = 0.0 if sl is None else float(skin_masks(rgb[sl], p)["skin"].mean())
        a.info["constancy_skin_share"] = share
        balance = share < p.constancy_below          # a cast: balance, then the rules
    if balance:
        rgb, gains = color_constancy(rgb, method=p.constancy, power=p.constancy_power,
                                     strength=p.constancy_strength)
        a.maps["balanced"] = rgb
        a.info["constancy_gains"] = gains
    model = None
    if p.adaptive and prior is not None:
        model = fit_skin_model(rgb, prior, seed=p.adaptive_seed, params=p)
    # the model's mask (adaptive_skin_mask) from the same planes as the paper's masks
    masks = skin_masks(rgb, p, model=model, radius=p.adaptive_radius)
    if model is not None:
        masks["skin_paper"] = masks["skin"]
        masks["skin"] = masks["skin"] | masks["skin_model"]
        a.info["skin_model"] = {k: (v.tolist() if isinstance(v, np.ndarray) else v)
                                for k, v in model.items()}
    d = getattr(a.params, "detect", None)
    bound = None
    if prior is not None and d is not None and d.bound_search:
        bound = box_mask(rgb.shape, prior, margin=d.bound_margin, top=d.bound_top,
                         bottom=d.bound_bottom)
    elif a.info.get("face_bound") is not None:     # a box the user drew around the face
        bound = box_mask(rgb.shape, a.info["face_bound"], margin=0.05)
    if bound is not None:
        masks["skin_bound"] = bound
        masks["skin"] = masks["skin"] & bound
    a.maps.update(masks)
    n = int(np.count_nonzero(masks["skin"]))
    a.info["skin_pixels"] = n
    a.info["skin_fraction"] = n / masks["skin"].size
    if n == 0 and not _prior_region(a):
        raise FaceNotFoundError(
            "no skin-coloured pixel in the image; use a well-lit colour photo of a face "
            "(or widen the skin thresholds)", reason="no_skin")


def _prior_region(a) -> bool:
    """Whether the face stage can build the region from a face prior when the skin fails."""
    return a.info.get("face_prior") is not None and a.params.face.prior_check
