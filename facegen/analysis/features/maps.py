"""Feature maps of sections 2.3 and 3.1: EyeMap (Eq. 7), Canny, lip colour (Eq. 8-9),
MouthMap (Eq. 10) and the vertical Sobel.

Each map is a function of its own (image first, tuning options keyword-only, the paper's
numbers as defaults); :func:`maps_stage` computes them on the face region's bounding box only
and stores them into full-size arrays (zeros outside the box) so that a front end can overlay
them on the photo.

Dtype contract: images RGB uint8 ``(H, W, 3)``, masks bool, maps float32.
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np

from facegen.analysis.records import colour_image
from facegen.analysis.skin import check_rgb as _require_rgb
from facegen.analysis.skin import ycbcr
from facegen.errors import FaceNotFoundError, InvalidImageError
from facegen.params import EyeParams, MouthParams, NoseParams, SkinParams

__all__ = [
    "EYEMAP_SE",
    "canny_edges",
    "eye_map",
    "eye_map_chroma",
    "grey",
    "grey_dilate",
    "grey_erode",
    "lip_color_mask",
    "lip_locus_mask",
    "lip_rgb_mask",
    "luma",
    "maps_stage",
    "mouth_eta",
    "mouth_map",
    "sobel_vertical",
    "ycbcr",
]

#: The non-flat 7x7 structuring element of Eq. 7, as printed in the paper. It is
#: ``0.3749 * (8 - |i| - |j|)`` for offsets ``i, j`` in ``-3..3``: a sum of a row term and a
#: column term, which :func:`grey_dilate` uses to run it as two 1-D passes.
EYEMAP_SE = np.array([
    [0.7498, 1.1247, 1.4996, 1.8745, 1.4996, 1.1247, 0.7498],
    [1.1247, 1.4996, 1.8745, 2.2494, 1.8745, 1.4996, 1.1247],
    [1.4996, 1.8745, 2.2494, 2.6243, 2.2494, 1.8745, 1.4996],
    [1.8745, 2.2494, 2.6243, 2.9992, 2.6243, 2.2494, 1.8745],
    [1.4996, 1.8745, 2.2494, 2.6243, 2.2494, 1.8745, 1.4996],
    [1.1247, 1.4996, 1.8745, 2.2494, 1.8745, 1.4996, 1.1247],
    [0.7498, 1.1247, 1.4996, 1.8745, 1.4996, 1.1247, 0.7498],
], dtype=np.float32)
EYEMAP_SE.setflags(write=False)



# --- validation ---------------------------------------------------------------------------
def _require_2d(img: Any, name: str) -> np.ndarray:
    if not isinstance(img, np.ndarray) or img.ndim != 2:
        raise InvalidImageError(
            f"{name} must be a 2-D array (H, W), got shape {getattr(img, 'shape', None)}; "
            "pass one channel (e.g. luma(rgb))")
    return img


def _require_se(se: Any) -> np.ndarray:
    se = np.asarray(se, dtype=np.float32)
    if se.ndim != 2 or se.shape[0] % 2 == 0 or se.shape[1] % 2 == 0 \
            or not np.isfinite(se).all():
        raise InvalidImageError(
            f"a structuring element must be a finite 2-D array of odd sides, got shape "
            f"{se.shape}; use EYEMAP_SE")
    return se


# --- colour ---------------------------------------------------------------------------------
def luma(rgb: np.ndarray) -> np.ndarray:
    """The ``Y`` channel of :func:`ycbcr` alone.

    Parameters
    ----------
    rgb : ndarray of uint8, shape (H, W, 3)

    Returns
    -------
    ndarray of float32, shape (H, W)
        ``Y`` in [16, 235].

    Notes
    -----
    The first row of Eq. 5 (``SkinParams.ycbcr_matrix``), the brightness of Eq. 7 [1]_.

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    """
    rgb = _require_rgb(rgb)
    row = np.array([[*SkinParams.ycbcr_matrix[0], SkinParams.ycbcr_offset[0]]], np.float32)
    return cv2.transform(np.ascontiguousarray(rgb).astype(np.float32), row) \
        .reshape(rgb.shape[:2])


def grey(rgb: np.ndarray) -> np.ndarray:
    """8-bit grey image for Canny, Sobel and the nostrils.

    Parameters
    ----------
    rgb : ndarray of uint8, shape (H, W, 3)

    Returns
    -------
    ndarray of uint8, shape (H, W)

    Notes
    -----
    OpenCV's full-swing BT.601 luma: "the RGB image is converted to grayscale" (section 2.3
    of [1]_).

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    """
    return cv2.cvtColor(_require_rgb(rgb), cv2.COLOR_RGB2GRAY)


# --- grey-level morphology with a non-flat SE ----------------------------------------------
def _additive_split(se: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """``(u, v)`` with ``se[i, j] == u[i] + v[j]`` when the SE is a sum of a column and a row
    term (to float32 precision), else ``None``."""
    u = se[:, 0].astype(np.float64)
    v = se[0, :].astype(np.float64) - se[0, 0]
    if np.allclose(u[:, None] + v[None, :], se, rtol=0, atol=1e-5):
        return u.astype(np.float32), v.astype(np.float32)
    return None


def _shift_max(img: np.ndarray, offsets: np.ndarray, axis: int, sign: float) -> np.ndarray:
    """``out(x) = max_k img(x + k) + sign * offsets[k]`` along one axis (``sign = -1`` with
    a min gives the erosion through ``-max(-img)``); outside pixels are ignored."""
    k = offsets.size
    r = k // 2
    n = img.shape[axis]
    pad = [(0, 0), (0, 0)]
    pad[axis] = (r, r)
    padded = np.pad(img, pad, mode="constant", constant_values=-np.inf)
    out = None
    for t in range(k):
        sl = [slice(None), slice(None)]
        sl[axis] = slice(t, t + n)
        cand = padded[tuple(sl)] + np.float32(sign * offsets[t])
        out = cand if out is None else np.maximum(out, cand, out=out)
    return out


def _dilate_raw(img: np.ndarray, se: np.ndarray) -> np.ndarray:
    split = _additive_split(se)
    if split is not None:
        u, v = split
        return _shift_max(_shift_max(img, v, axis=1, sign=1.0), u, axis=0, sign=1.0)
    kh, kw = se.shape
    ry, rx = kh // 2, kw // 2
    h, w = img.shape
    padded = np.pad(img, ((ry, ry), (rx, rx)), mode="constant", constant_values=-np.inf)
    out = np.full((h, w), -np.inf, dtype=np.float32)
    for i in range(kh):
        for j in range(kw):
            np.maximum(out, padded[i:i + h, j:j + w] + se[i, j], out=out)
    return out


def grey_dilate(image: np.ndarray, se: np.ndarray = EYEMAP_SE) -> np.ndarray:
    """Grey-level dilation with a non-flat structuring element.

    Parameters
    ----------
    image : ndarray (H, W)
        One channel, any real dtype.
    se : ndarray (kh, kw), odd sides
        Structuring element values (heights), centred. Default: the 7x7 SE of Eq. 7.

    Returns
    -------
    ndarray of float32, shape (H, W)
        ``max over s of image(x + s) + se(s)``; pixels outside the image are ignored.

    Notes
    -----
    OpenCV's ``cv2.dilate`` is flat (it ignores the SE's values). An SE that is a sum of a row
    term and a column term (the paper's is) runs as two 1-D passes (``kh + kw`` shifted
    maxima instead of ``kh * kw``); any other SE as the maximum over its shifted copies.
    The SE is used as given (no reflection): the paper's is symmetric.

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    .. [2] R.-L. Hsu, M. Abdel-Mottaleb, A. K. Jain, "Face Detection in Color Images",
       IEEE T. Pattern Anal. Mach. Intell. 24(5), 696-706, 2002.
    """
    img = _require_2d(image, "image").astype(np.float32, copy=False)
    return _dilate_raw(img, _require_se(se))


def grey_erode(image: np.ndarray, se: np.ndarray = EYEMAP_SE) -> np.ndarray:
    """Grey-level erosion with a non-flat structuring element: ``min over s of
    image(x + s) - se(s)`` (pixels outside the image ignored); see :func:`grey_dilate`.

    Parameters
    ----------
    image : ndarray (H, W)
    se : ndarray (kh, kw), odd sides

    Returns
    -------
    ndarray of float32, shape (H, W)

    Notes
    -----
    The dual of the dilation: ``erode(f, se) = -dilate(-f, se)``.

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    .. [2] R.-L. Hsu, M. Abdel-Mottaleb, A. K. Jain, "Face Detection in Color Images",
       IEEE T. Pattern Anal. Mach. Intell. 24(5), 696-706, 2002.
    """
    img = _require_2d(image, "image").astype(np.float32, copy=False)
    return -_dilate_raw(-img, _require_se(se))


def eye_map(image: np.ndarray, *, se: np.ndarray = EYEMAP_SE) -> np.ndarray:
    """EyeMap of Eq. 7: the luma dilated by the SE over the luma eroded by it, plus one.

    Parameters
    ----------
    image : ndarray
        RGB uint8 ``(H, W, 3)`` (its BT.601 luma ``Y`` is used) or one 2-D luma channel.
    se : ndarray (kh, kw), keyword-only
        The structuring element; default the paper's non-flat 7x7 :data:`EYEMAP_SE`.

    Returns
    -------
    ndarray of float32, shape (H, W)
        ``(Y (+) SE) / (Y (-) SE + 1)``: about 1 on flat regions (``(Y + 3) / (Y - 2)`` on a
        constant image), large where a dark pupil sits next to bright sclera or skin.

    Notes
    -----
    Eq. 7 of [1]_, the luma part of Hsu's EyeMap [2]_; grey-level morphology as in
    :func:`grey_dilate` and :func:`grey_erode`.

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    .. [2] R.-L. Hsu, M. Abdel-Mottaleb, A. K. Jain, "Face Detection in Color Images",
       IEEE T. Pattern Anal. Mach. Intell. 24(5), 696-706, 2002.
    """
    y = luma(image) if (isinstance(image, np.ndarray) and image.ndim == 3) else \
        _require_2d(image, "image").astype(np.float32)
    se = _require_se(se)
    num = _dilate_raw(y, se)
    den = -_dilate_raw(-y, se) + np.float32(1.0)
    # a luma at or below (min SE - 1) would make the denominator non-positive; keep it >= 1
    np.maximum(den, np.float32(1.0), out=den)
    return (num / den).astype(np.float32, copy=False)


def eye_map_chroma(rgb: np.ndarray) -> np.ndarray:
    """Hsu's chroma EyeMap: ``(Cb^2 + (255 - Cr)^2 + Cb / Cr) / 3``, each term scaled to
    [0, 255], the result scaled to [0, 1] (float32).

    Parameters
    ----------
    rgb : ndarray of uint8, shape (H, W, 3)

    Returns
    -------
    ndarray of float32, shape (H, W)
        High around the eyes (high Cb, low Cr), low on lips and skin.

    Notes
    -----
    Not in [1]_, which uses only the luma EyeMap of Eq. 7; Hsu et al. [2]_ multiply both.
    The eye search of :mod:`facegen.analysis.features.eyes` uses it to tell eyes from teeth and lips
    (``EyeParams.use_chroma``).

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    .. [2] R.-L. Hsu, M. Abdel-Mottaleb, A. K. Jain, "Face Detection in Color Images",
       IEEE T. Pattern Anal. Mach. Intell. 24(5), 696-706, 2002.
    """
    _, cb, cr = ycbcr(rgb)
    a = _norm255(cb * cb, None)
    b = _norm255((255.0 - cr) ** 2, None)
    c = _norm255(cb / np.maximum(cr, 1.0), None)
    m = (a + b + c) / np.float32(3 * 255)
    return np.clip(m, 0.0, 1.0).astype(np.float32)


# --- edges ------------------------------------------------------------------------------------
def canny_edges(image: np.ndarray, *, low: float = EyeParams.canny_low,
                high: float = EyeParams.canny_high, l2: bool = True) -> np.ndarray:
    """Canny edge map [3]_ (bool).

    Parameters
    ----------
    image : ndarray
        RGB uint8 (converted to grey) or a 2-D uint8 grey image.
    low, high : float, keyword-only
        Hysteresis thresholds on the gradient magnitude.
    l2 : bool, keyword-only
        Use the L2 gradient norm (more accurate than OpenCV's L1 default).

    Returns
    -------
    ndarray of bool, shape (H, W)

    Notes
    -----
    Used by section 2.3 of [1]_ for the eye corners and lids, the nose wings and the chin.

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    .. [3] J. Canny, "A Computational Approach to Edge Detection", IEEE T. Pattern Anal.
       Mach. Intell. 8(6), 679-698, 1986.
    """
    g = grey(image) if (isinstance(image, np.ndarray) and image.ndim == 3) else \
        _require_2d(image, "image")
    if g.dtype != np.uint8:
        raise InvalidImageError(f"canny_edges needs uint8 grey, got {g.dtype}; pass RGB uint8")
    if not 0 <= low <= high:
        raise InvalidImageError(f"canny thresholds need 0 <= low <= high, got {low}, {high}")
    return cv2.Canny(g, float(low), float(high), L2gradient=l2) > 0


def sobel_vertical(image: np.ndarray, *, ksize: int = NoseParams.sobel_ksize) -> np.ndarray:
    """Vertical-edge Sobel: the signed horizontal derivative ``dI/dx`` (float32).

    Parameters
    ----------
    image : ndarray
        RGB uint8 (converted to grey) or a 2-D grey image.
    ksize : int, keyword-only
        Sobel aperture (1, 3, 5 or 7).

    Returns
    -------
    ndarray of float32, shape (H, W)
        Positive where the image gets brighter to the right, negative where darker. A nose
        bridge shows as a pair: the lit side and the shaded side of the nose.

    Notes
    -----
    Section 2.3 of [1]_: "the leftmost and rightmost points in the vertical Sobel operation are
    the nose bridge FPs".

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    .. [2] R.-L. Hsu, M. Abdel-Mottaleb, A. K. Jain, "Face Detection in Color Images",
       IEEE T. Pattern Anal. Mach. Intell. 24(5), 696-706, 2002.
    """
    g = grey(image) if (isinstance(image, np.ndarray) and image.ndim == 3) else \
        _require_2d(image, "image")
    if ksize not in (1, 3, 5, 7):
        raise InvalidImageError(f"sobel ksize must be 1, 3, 5 or 7, got {ksize}")
    return cv2.Sobel(g.astype(np.float32, copy=False), cv2.CV_32F, 1, 0, ksize=ksize)


# --- lips -------------------------------------------------------------------------------------
def lip_locus_mask(rgb: np.ndarray, *, upper: tuple[float, float, float] =
                   MouthParams.lip_locus_upper,
                   lower: tuple[float, float, float] = MouthParams.lip_locus_lower
                   ) -> np.ndarray:
    """Lip locus of Eq. 8 in normalised ``r, g``: ``lower(r) < g < upper(r)``.

    Parameters
    ----------
    rgb : ndarray of uint8, shape (H, W, 3)
    upper, lower : (a, b, c), keyword-only
        ``g = a r^2 + b r + c``; defaults (-0.776, 0.5601, 0.2123) and (-0.776, 0.5601,
        0.1766).

    Returns
    -------
    ndarray of bool, shape (H, W)
        Black pixels (R + G + B = 0) are not lips.

    Notes
    -----
    Eq. 8 of [1]_: the band just above the lower bound of the skin locus (Eq. 2), where the
    lips' redder pixels fall.

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    .. [2] R.-L. Hsu, M. Abdel-Mottaleb, A. K. Jain, "Face Detection in Color Images",
       IEEE T. Pattern Anal. Mach. Intell. 24(5), 696-706, 2002.
    """
    rgb = _require_rgb(rgb)
    f = rgb.astype(np.float32)
    s = f.sum(axis=2)
    ok = s > 0
    s = np.where(ok, s, 1.0)
    r = f[..., 0] / s
    g = f[..., 1] / s
    gu = upper[0] * r * r + upper[1] * r + upper[2]
    gl = lower[0] * r * r + lower[1] * r + lower[2]
    return ok & (g > gl) & (g < gu)


def lip_rgb_mask(rgb: np.ndarray, *, min_r_minus_g: float = MouthParams.min_r_minus_g,
                 min_r_minus_b: float = MouthParams.min_r_minus_b,
                 min_g: float = MouthParams.min_g,
                 min_b: float = MouthParams.min_b) -> np.ndarray:
    """Lip RGB rule of Eq. 9: ``R - G > 30 and R - B > 30 and G > 20 and B > 20``.

    Parameters
    ----------
    rgb : ndarray of uint8, shape (H, W, 3)
    min_r_minus_g, min_r_minus_b, min_g, min_b : float, keyword-only
        The four strict lower bounds.

    Returns
    -------
    ndarray of bool, shape (H, W)

    Notes
    -----
    Eq. 9 of [1]_ (after Lin's lip histograms).

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    .. [2] R.-L. Hsu, M. Abdel-Mottaleb, A. K. Jain, "Face Detection in Color Images",
       IEEE T. Pattern Anal. Mach. Intell. 24(5), 696-706, 2002.
    """
    rgb = _require_rgb(rgb)
    r = rgb[..., 0].astype(np.int16)
    g = rgb[..., 1].astype(np.int16)
    b = rgb[..., 2].astype(np.int16)
    return (r - g > min_r_minus_g) & (r - b > min_r_minus_b) & (g > min_g) & (b > min_b)


def lip_color_mask(rgb: np.ndarray, *, p: MouthParams | None = None) -> np.ndarray:
    """Lip colour: Eq. 8 AND Eq. 9 (bool), with the thresholds of ``p``.

    Parameters
    ----------
    rgb : ndarray of uint8, shape (H, W, 3)
    p : MouthParams, optional, keyword-only
        Defaults to ``MouthParams()`` (the paper's thresholds).

    Returns
    -------
    ndarray of bool, shape (H, W)

    Notes
    -----
    Section 2.3 of [1]_: the locus of Eq. 8 "strengthened" by the RGB rule of Eq. 9.

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    .. [2] R.-L. Hsu, M. Abdel-Mottaleb, A. K. Jain, "Face Detection in Color Images",
       IEEE T. Pattern Anal. Mach. Intell. 24(5), 696-706, 2002.
    """
    p = p or MouthParams()
    return lip_locus_mask(rgb, upper=p.lip_locus_upper, lower=p.lip_locus_lower) & \
        lip_rgb_mask(rgb, min_r_minus_g=p.min_r_minus_g, min_r_minus_b=p.min_r_minus_b,
                     min_g=p.min_g, min_b=p.min_b)


def _norm255(x: np.ndarray, mask: np.ndarray | None) -> np.ndarray:
    vals = x[mask] if mask is not None and mask.any() else x
    lo, hi = float(vals.min()), float(vals.max())
    if hi <= lo:
        return np.zeros_like(x, dtype=np.float32)
    return ((x - lo) * np.float32(255.0 / (hi - lo))).astype(np.float32)


def mouth_eta(cr2: np.ndarray, crcb: np.ndarray, mask: np.ndarray | None = None, *,
              factor: float = MouthParams.eta_factor) -> float:
    """Hsu's ``eta = factor * mean(Cr^2) / mean(Cr/Cb)`` over the face pixels (Eq. 10).

    Parameters
    ----------
    cr2, crcb : ndarray of float (H, W)
        ``Cr^2`` and ``Cr/Cb``, both normalised to [0, 255].
    mask : ndarray of bool (H, W), optional
        The face pixels (``fg``); all pixels when omitted or empty.
    factor : float, keyword-only
        0.95 in [1]_ and [2]_.

    Returns
    -------
    float

    Notes
    -----
    [1]_ prints the denominator as ``Cr Cb``; Hsu et al. [2]_ define it with ``Cr/Cb``,
    which we follow.

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    .. [2] R.-L. Hsu, M. Abdel-Mottaleb, A. K. Jain, "Face Detection in Color Images",
       IEEE T. Pattern Anal. Mach. Intell. 24(5), 696-706, 2002.
    """
    if mask is not None and mask.any():
        a, b = cr2[mask], crcb[mask]
    else:
        a, b = cr2, crcb
    den = float(b.mean())
    return float(factor * a.mean() / den) if den > 0 else 0.0


def mouth_map(rgb: np.ndarray, *, mask: np.ndarray | None = None,
              eta_factor: float = MouthParams.eta_factor, eta: float | None = None,
              return_eta: bool = False) -> np.ndarray | tuple[np.ndarray, float]:
    """MouthMap of Eq. 10: ``Cr^2 (Cr^2 - eta Cr/Cb)^2``, scaled to [0, 1].

    Parameters
    ----------
    rgb : ndarray of uint8, shape (H, W, 3)
    mask : ndarray of bool (H, W), optional, keyword-only
        The face pixels over which ``Cr^2`` and ``Cr/Cb`` are normalised and ``eta`` is
        averaged; the whole image when omitted.
    eta_factor : float, keyword-only
        The 0.95 of :func:`mouth_eta`.
    eta : float, optional, keyword-only
        Use this ``eta`` instead of estimating it.
    return_eta : bool, keyword-only
        Also return the ``eta`` used.

    Returns
    -------
    ndarray of float32, shape (H, W)
        The MouthMap divided by its maximum over ``mask`` (clipped to [0, 1]): high on the
        lips, whose ``Cr`` is high and ``Cb`` low.
    eta : float
        Only with ``return_eta``.

    Notes
    -----
    Eq. 10 of [1]_ after Hsu et al. [2]_, with ``Cr^2`` and ``Cr/Cb`` each normalised to
    [0, 255] over the face pixels (min-max), as Hsu specifies. The Cb/Cr are BT.601
    studio swing (:func:`ycbcr`).

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    .. [2] R.-L. Hsu, M. Abdel-Mottaleb, A. K. Jain, "Face Detection in Color Images",
       IEEE T. Pattern Anal. Mach. Intell. 24(5), 696-706, 2002.
    """
    _, cb, cr = ycbcr(rgb)
    if mask is not None and (not isinstance(mask, np.ndarray) or mask.shape != cr.shape):
        raise InvalidImageError(
            f"mask must be a bool array of shape {cr.shape}, got {getattr(mask, 'shape', None)}")
    m = mask.astype(bool) if mask is not None else None
    cr2 = _norm255(cr * cr, m)
    crcb = _norm255(cr / np.maximum(cb, 1.0), m)
    if eta is None:
        eta = mouth_eta(cr2, crcb, m, factor=eta_factor)
    d = cr2 - np.float32(eta) * crcb
    mm = cr2 * d * d
    vals = mm[m] if m is not None and m.any() else mm
    top = float(vals.max()) if vals.size else 0.0
    out = (mm / np.float32(top)) if top > 0 else np.zeros_like(mm)
    out = np.clip(out, 0.0, 1.0).astype(np.float32, copy=False)
    return (out, float(eta)) if return_eta else out


# --- the stage --------------------------------------------------------------------------------
def _region(a) -> tuple[int, int, int, int]:
    if a.face is None:
        raise FaceNotFoundError("the maps need the face region: run the face stage first",
                                reason="no_face_region")
    h, w = a.image.shape[:2]
    x0, y0, x1, y1 = (int(v) for v in a.face.bbox)
    x0, y0, x1, y1 = max(0, x0), max(0, y0), min(w, x1), min(h, y1)
    if x1 - x0 < 8 or y1 - y0 < 8:
        raise FaceNotFoundError(f"the face region {a.face.bbox} is too small for the feature "
                                "maps; use a larger face", reason="face_too_small")
    return x0, y0, x1, y1


def _paste(full_shape: tuple[int, int], dtype, part: np.ndarray,
           box: tuple[int, int, int, int], inner: tuple[int, int, int, int]) -> np.ndarray:
    """A zero full-size array with the ``inner`` box of ``part`` (computed on ``box``)."""
    out = np.zeros(full_shape, dtype=dtype)
    bx0, by0 = box[0], box[1]
    x0, y0, x1, y1 = inner
    out[y0:y1, x0:x1] = part[y0 - by0:y1 - by0, x0 - bx0:x1 - bx0]
    return out


def maps_stage(a) -> None:
    """Compute the feature maps on the face region and add them to ``a.maps``.

    Adds ``eyemap`` (float32, Eq. 7), ``canny`` (bool), ``lip_locus`` (bool, Eq. 8),
    ``lip_rgb`` (bool, Eq. 9), ``lip_color`` (bool, Eq. 8 and 9), ``mouthmap`` (float32 in
    [0, 1], Eq. 10), ``sobel`` (float32, signed dI/dx) and ``grey`` (float32, 0-255); each
    full image size, zero outside the face box. ``a.info`` gets ``mouth_eta`` and ``maps_bbox``.

    The maps are computed on the box grown by a small margin (the SE's and Sobel's reach) and
    cropped back, so the box's border pixels see their true neighbours. The box reaches
    ``MouthParams.maps_below`` face lengths below the face region (ours: the region of the
    1.1 aspect ratio ends above the mouth when hair of skin colour lifts its top edge).
    """
    x0, y0, x1, y1 = _region(a)
    h, w = a.image.shape[:2]
    # ours: reach below the face box, where the mouth and chin are when hair of skin colour
    # has moved the face region up (MouthParams.maps_below; 0 is the paper's box)
    y1 = min(h, int(round(y1 + a.params.mouth.maps_below * a.face.length)))
    m = 4
    bx0, by0, bx1, by1 = max(0, x0 - m), max(0, y0 - m), min(w, x1 + m), min(h, y1 + m)
    box = (bx0, by0, bx1, by1)
    inner = (x0, y0, x1, y1)
    crop = np.ascontiguousarray(colour_image(a)[by0:by1, bx0:bx1])
    ep, mp, npar = a.params.eyes, a.params.mouth, a.params.nose

    face_mask = a.maps.get("face_mask")
    fm = face_mask[by0:by1, bx0:bx1].astype(bool) if face_mask is not None else None
    if fm is not None:
        fm = fm.copy()
        # only the face box (not the margin) counts for eta and the normalisation
        fm[:y0 - by0, :] = False
        fm[y1 - by0:, :] = False
        fm[:, :x0 - bx0] = False
        fm[:, x1 - bx0:] = False
    if fm is None or not fm.any():
        fm = np.zeros(crop.shape[:2], dtype=bool)
        fm[y0 - by0:y1 - by0, x0 - bx0:x1 - bx0] = True

    g = grey(crop)
    em = eye_map(crop)
    edges = canny_edges(g, low=ep.canny_low, high=ep.canny_high)
    locus = lip_locus_mask(crop, upper=mp.lip_locus_upper, lower=mp.lip_locus_lower)
    rgbm = lip_rgb_mask(crop, min_r_minus_g=mp.min_r_minus_g, min_r_minus_b=mp.min_r_minus_b,
                        min_g=mp.min_g, min_b=mp.min_b)
    mm, eta = mouth_map(crop, mask=fm, eta_factor=mp.eta_factor, return_eta=True)
    sob = sobel_vertical(g, ksize=npar.sobel_ksize)

    shape = (h, w)
    a.maps["eyemap"] = _paste(shape, np.float32, em, box, inner)
    a.maps["canny"] = _paste(shape, bool, edges, box, inner)
    a.maps["lip_locus"] = _paste(shape, bool, locus, box, inner)
    a.maps["lip_rgb"] = _paste(shape, bool, rgbm, box, inner)
    a.maps["lip_color"] = _paste(shape, bool, locus & rgbm, box, inner)
    a.maps["mouthmap"] = _paste(shape, np.float32, mm, box, inner)
    a.maps["sobel"] = _paste(shape, np.float32, sob, box, inner)
    a.maps["grey"] = _paste(shape, np.float32, g.astype(np.float32), box, inner)
    a.info["mouth_eta"] = eta
    a.info["maps_bbox"] = inner
