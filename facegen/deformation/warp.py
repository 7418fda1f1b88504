"""The warp of section 2.4: backward (t, s) mapping per triangle, sampled with Eq. 12-13.

Coordinates: maps and points are (x, y) floats; pixel (row, col) = (y, x) with pixel centres
on integers. Images are RGB uint8 (H, W, 3) (any channel count works); the output is a new
array, the input is never modified. Pixels outside every moved triangle are copied bit for
bit; only the moved triangles are rasterised and resampled.
"""

from __future__ import annotations

import time

import cv2
import numpy as np

from facegen.deformation.mesh.field import FadedField, pixel_map
from facegen.deformation.mesh.grid import FieldGrid
from facegen.deformation.mesh.smooth import (
    SmoothTransform,
    barycentric_table,
    clough_tocher_eval,
)
from facegen.deformation.mesh.transform import MeshTransform
from facegen.errors import InvalidParamsError
from facegen.params import WarpParams

__all__ = ["MODES", "bilinear_kernel", "cubic_kernel", "field_positions", "kernel_weights",
           "sample", "triangle_ids", "warp_field", "warp_grid", "warp_mesh", "warp_smooth"]

KERNELS = ("bicubic", "bilinear")
#: WarpParams.mode: "triangles" (the paper's piecewise-affine map) or "smooth" (C1).
MODES = ("triangles", "smooth")


def cubic_kernel(x: np.ndarray, *, a: float = WarpParams.cubic_a) -> np.ndarray:
    """Cubic convolution kernel h_c (Eq. 13).

    Parameters
    ----------
    x : array_like
        Distances in pixels.
    a : float
        The kernel's parameter. The paper's Eq. 13 is ``a = -1``; Keys' kernel is ``-0.5``;
        OpenCV's INTER_CUBIC is ``-0.75``.

    Returns
    -------
    ndarray
        ``(a+2)|x|^3 - (a+3)|x|^2 + 1`` for ``|x| < 1``, ``a|x|^3 - 5a|x|^2 + 8a|x| - 4a`` for
        ``1 <= |x| < 2``, 0 beyond; with ``a = -1``: ``1 - 2|x|^2 + |x|^3`` and
        ``4 - 8|x| + 5|x|^2 - |x|^3`` as printed.

    Notes
    -----
    Eq. 13 of [1]_ (the last term is printed ``|x| 3``: it is ``|x|^3``). Every ``a`` gives an
    interpolating kernel (``h(0) = 1``, ``h(1) = h(2) = 0``) whose taps sum to one, so
    constant images are reproduced exactly; only ``a = -0.5`` also reproduces linear ramps
    at fractional positions (Keys 1981 [2]_).

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    .. [2] R. Keys, "Cubic convolution interpolation for digital image processing", IEEE
       Trans. ASSP 29(6), 1981.
    """
    x = np.abs(np.asarray(x, dtype=np.float64))
    near = ((a + 2) * x - (a + 3)) * x * x + 1
    far = ((a * x - 5 * a) * x + 8 * a) * x - 4 * a
    return np.where(x < 1, near, np.where(x < 2, far, 0.0))


def bilinear_kernel(x: np.ndarray) -> np.ndarray:
    """The triangle (bilinear) kernel ``max(0, 1 - |x|)``."""
    return np.maximum(0.0, 1.0 - np.abs(np.asarray(x, dtype=np.float64)))


def kernel_weights(frac: np.ndarray, *, kernel: str = WarpParams.kernel,
                   a: float = WarpParams.cubic_a) -> np.ndarray:
    """The four tap weights for offsets -1, 0, 1, 2 at fractional positions ``frac``.

    Parameters
    ----------
    frac : ndarray (N,)
        Fractional part of the source coordinate, in [0, 1).
    kernel : {"bicubic", "bilinear"}
    a : float
        Cubic parameter (Eq. 13: -1).

    Returns
    -------
    float32 ndarray (4, N)

    Notes
    -----
    Eq. 12 of [1]_: the pixel is the sum over the 4 x 4 neighbours of X h(dx) h(dy).
    The polynomials are written out per tap (Horner form) so that no branch is needed.

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    """
    t = np.asarray(frac, dtype=np.float32)
    if kernel == "bilinear":
        z = np.zeros_like(t)
        return np.stack([z, 1 - t, t, z])
    if kernel != "bicubic":
        raise InvalidParamsError(f"unknown kernel {kernel!r}; choose from {', '.join(KERNELS)}")
    a = np.float32(a)
    out = np.empty((4,) + t.shape, np.float32)
    u = t - 1
    t2 = t * t
    # h(1 + t) = a(1+t)^3 - 5a(1+t)^2 + 8a(1+t) - 4a = a t (t - 1)^2
    np.multiply(u, u, out=out[0])
    out[0] *= t
    out[0] *= a
    # h(2 - t) = a (1 - t) t^2
    np.multiply(u, t2, out=out[3])
    out[3] *= -a
    # h(t) = (a+2) t^3 - (a+3) t^2 + 1 and h(1 - t), in Horner form
    np.multiply(t, a + 2, out=out[1])
    out[1] -= a + 3
    out[1] *= t2
    out[1] += 1
    u *= -1                                          # 1 - t
    np.multiply(u, u, out=t2)
    np.multiply(u, a + 2, out=out[2])
    out[2] -= a + 3
    out[2] *= t2
    out[2] += 1
    return out


def sample(image: np.ndarray, x: np.ndarray, y: np.ndarray, *,
           kernel: str = WarpParams.kernel, a: float = WarpParams.cubic_a,
           backend: str = "auto") -> np.ndarray:
    """Sample an image at float positions with Eq. 12 (or bilinear), borders replicated.

    Parameters
    ----------
    image : uint8 ndarray (H, W, C) or (H, W)
    x, y : ndarray (N,)
        Source positions (x = column, y = row), pixel centres on integers.
    kernel : {"bicubic", "bilinear"}
    a : float
        Cubic parameter of Eq. 13 (paper: -1).
    backend : {"auto", "numba", "numpy", "opencv"}
        ``"opencv"`` (cv2.remap INTER_CUBIC / INTER_LINEAR) is only exact for ``a = -0.75``
        or bilinear, and quantises positions to 1/32 pixel; ``"auto"`` uses it there and the
        exact 16-tap sum otherwise: ``"numba"`` (one compiled loop over the positions, one
        thread; numba is imported and the loop compiled, or loaded from numba's disk cache,
        on first use) when numba is installed, else ``"numpy"`` (the row sums are a
        scipy.sparse CSR product). Both compute the same float32 operations in the same
        order, with no quantisation of the positions, and give the same bytes.

    Returns
    -------
    uint8 ndarray (N, C) or (N,)
        Rounded to nearest and clipped to [0, 255].

    Notes
    -----
    Eq. 12-13 of [1]_, evaluated separably: four horizontal 4-tap sums, then one vertical;
    positions are taken in chunks of 8192 in the given order (nearby positions together keep
    each chunk's source window small).

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    """
    img = np.asarray(image)
    if img.dtype != np.uint8 or img.ndim not in (2, 3):
        raise InvalidParamsError("sample needs a uint8 image (H, W) or (H, W, C)")
    x = np.asarray(x, dtype=np.float64).ravel()
    y = np.asarray(y, dtype=np.float64).ravel()
    if x.shape != y.shape:
        raise InvalidParamsError(f"sample needs as many x as y positions, got {x.size} and "
                                 f"{y.size}")
    if np.isnan(x).any() or np.isnan(y).any():
        raise InvalidParamsError("sample positions must be numbers, got NaN; drop or replace "
                                 "those positions")
    # off the image every tap takes the border value, so far positions (inf, 1e300) are
    # clipped to just outside it first: same pixels, and no float32 overflow
    h, w = img.shape[:2]
    x = np.clip(x, -4.0, w + 3.0).astype(np.float32)
    y = np.clip(y, -4.0, h + 3.0).astype(np.float32)
    if x.size == 0:
        return np.zeros((0,) + img.shape[2:], np.uint8)
    backend = resolve_backend(backend, kernel, a)
    if backend == "numba":
        return _sample_numba(img, x, y, kernel=kernel, a=a)
    if backend == "opencv":
        flag = cv2.INTER_LINEAR if kernel == "bilinear" else cv2.INTER_CUBIC
        if kernel == "bicubic" and abs(a + 0.75) > 1e-12:
            raise InvalidParamsError("the opencv backend has only a = -0.75; use backend='numpy'")
        # remap wants a 2-D map narrower than 32767: lay the positions out in rows of 1024
        n = x.size
        cols = 1024 if n > 1024 else max(n, 1)
        rows = -(-n // cols)
        mx = np.zeros(rows * cols, np.float32)
        my = np.zeros(rows * cols, np.float32)
        mx[:n] = x
        my[:n] = y
        out = cv2.remap(img, mx.reshape(rows, cols), my.reshape(rows, cols), flag,
                        borderMode=cv2.BORDER_REPLICATE)
        return out.reshape((rows * cols,) + img.shape[2:])[:n]
    if backend != "numpy":
        raise InvalidParamsError(f"unknown backend {backend!r}; choose auto, numba, numpy or "
                                 "opencv")
    if x.size <= _CHUNK:
        return _sample_numpy(img, x, y, kernel=kernel, a=a)
    # in chunks of nearby positions (the caller's order): each chunk's source window and
    # temporaries stay small, so they are reused from the allocator rather than mapped afresh
    out = np.empty((x.size,) + img.shape[2:], np.uint8)
    for i in range(0, x.size, _CHUNK):
        out[i:i + _CHUNK] = _sample_numpy(img, x[i:i + _CHUNK], y[i:i + _CHUNK], kernel=kernel,
                                          a=a)
    return out


def resolve_backend(backend: str, kernel: str, a: float) -> str:
    """The backend ``"auto"`` stands for (see :func:`sample`); ``"numba"`` checked."""
    if backend == "auto":
        if kernel == "bilinear" or abs(a + 0.75) < 1e-12:
            return "opencv"
        return "numba" if _numba_sampler() is not None else "numpy"
    if backend == "numba" and _numba_sampler() is None:
        raise InvalidParamsError("backend='numba' needs numba (pip install numba); "
                                 "use backend='numpy'")
    return backend


def _sample_numpy(img: np.ndarray, x: np.ndarray, y: np.ndarray, *, kernel: str,
                  a: float) -> np.ndarray:
    """The exact 16-tap (bilinear: 4-tap) sum of Eq. 12 in float32, separably.

    The row sums ``H_jc = sum_i h(dx_i) X[y0 - 1 + j, x0 - 1 + i, c]`` of every position, all
    four rows j and channels c at once, are one sparse product: a matrix with a row per
    position holding the four horizontal weights at the columns of its taps (in the
    flattened window), times the window laid out with the four vertically adjacent pixels'
    channels side by side (scipy's CSR product: a compiled gather-multiply-add). Then
    ``sum_j h(dy_j) H_jc``.
    """
    from scipy.sparse import csr_matrix

    h, w = img.shape[:2]
    n = x.size
    if n == 0:
        return np.zeros((0,) + img.shape[2:], np.uint8)
    # positions off the image take the border value (as cv2.BORDER_REPLICATE does there)
    xy = np.empty((2, n), np.float32)
    np.clip(x, 0, w - 1, out=xy[0])
    np.clip(y, 0, h - 1, out=xy[1])
    f0 = np.floor(xy)
    frac = xy - f0
    # the source window the taps touch, padded by replication so that no tap needs clipping
    lo_x, hi_x = int(f0[0].min()) - 1, int(f0[0].max()) + 3
    lo_y, hi_y = int(f0[1].min()) - 1, int(f0[1].max()) + 3
    win = img[max(lo_y, 0):min(hi_y, h), max(lo_x, 0):min(hi_x, w)]
    win = cv2.copyMakeBorder(win, max(0, -lo_y), max(0, hi_y - h), max(0, -lo_x),
                             max(0, hi_x - w), cv2.BORDER_REPLICATE).astype(np.float32)
    c = win.shape[2] if win.ndim == 3 else 1
    taps = (1, 2) if kernel == "bilinear" else (0, 1, 2, 3)
    k = len(taps)
    # column (y, x) of `rows` holds the pixels (y + j, x) for the taps j, channels innermost
    hh, ww = win.shape[0] - 3, win.shape[1]
    rows = cv2.merge([win[j:j + hh] for j in taps]).reshape(hh * ww, k * c)
    # flat window index of tap (0, 0), i.e. column x0 - 1 and row y0 - 1
    base = (f0[1].astype(np.int32) - (lo_y + 1)) * ww + (f0[0].astype(np.int32) - (lo_x + 1))
    wts = kernel_weights(frac.reshape(-1), kernel=kernel, a=a).reshape(4, 2, n)
    horiz = csr_matrix((cv2.merge([wts[i, 0] for i in taps]).reshape(-1),
                        cv2.merge([base + i for i in taps]).reshape(-1),
                        np.arange(0, k * n + 1, k, dtype=np.int32)), shape=(n, hh * ww))
    sums = cv2.transpose(horiz @ rows).reshape(k, c, n)               # H_jc per position
    acc = np.einsum("jn,jcn->cn", wts[list(taps), 1], sums)
    # round half to even and saturate, as np.clip(np.rint(acc), 0, 255) (which it is for up
    # to 4 positions: cv2 would take an array that short for a scalar)
    if n <= 4:
        out = np.clip(np.rint(acc), 0, 255).astype(np.uint8).T
    else:
        out = cv2.merge([cv2.add(p, 0.0, dtype=cv2.CV_8U).reshape(-1) for p in acc])
        out = out.reshape(n, c)
    return out if img.ndim == 3 else out[:, 0]


def _sample_kernel(win, ox, oy, h, w, x, y, a, bilinear, out, dest):  # pragma: no cover
    """The exact Eq. 12 sum, one position at a time (compiled by numba, see _numba_sampler).

    The same float32 operations in the same order as :func:`kernel_weights` and
    :func:`_sample_numpy` (row sums over the taps left to right, then the rows top to
    bottom), so the result is the numpy backend's bit for bit. The bilinear kernel is the
    4 x 4 sum with zero outer weights (adding ``0 * pixel`` changes no bit). ``win`` is the
    float32 (C-contiguous) window of the (h, w) image that the taps touch, its pixel (0, 0)
    being the image's (oy, ox); ``out`` is (M, C) uint8, position p written to its row
    ``dest[p]`` (to row p when ``dest`` is empty).
    """
    nc = win.shape[2]
    flat = win.reshape(-1)
    rstride = win.shape[1] * nc
    one = np.float32(1.0)
    zero = np.float32(0.0)
    a32 = np.float32(a)
    ap2 = np.float32(a32 + np.float32(2.0))
    ap3 = np.float32(a32 + np.float32(3.0))
    na = np.float32(-a32)
    xmax = np.float32(w - 1)
    ymax = np.float32(h - 1)
    for p in range(x.shape[0]):
        q = dest[p] if dest.shape[0] else p
        # positions off the image take the border value (np.clip; a NaN keeps tap 0, below)
        vx = x[p]
        vx = zero if vx < zero else (xmax if vx > xmax else vx)
        vy = y[p]
        vy = zero if vy < zero else (ymax if vy > ymax else vy)
        fx = np.floor(vx)
        fy = np.floor(vy)
        tx = np.float32(vx - fx)
        ty = np.float32(vy - fy)
        if bilinear:
            wx = (zero, np.float32(one - tx), tx, zero)
            wy = (zero, np.float32(one - ty), ty, zero)
        else:
            # kernel_weights, operation for operation
            u = np.float32(tx - one)
            t2 = np.float32(tx * tx)
            v = -u
            wx = (np.float32(np.float32(u * u) * tx) * a32,
                  np.float32(np.float32(np.float32(tx * ap2) - ap3) * t2) + one,
                  np.float32(np.float32(np.float32(v * ap2) - ap3) * np.float32(v * v)) + one,
                  np.float32(u * t2) * na)
            u = np.float32(ty - one)
            t2 = np.float32(ty * ty)
            v = -u
            wy = (np.float32(np.float32(u * u) * ty) * a32,
                  np.float32(np.float32(np.float32(ty * ap2) - ap3) * t2) + one,
                  np.float32(np.float32(np.float32(v * ap2) - ap3) * np.float32(v * v)) + one,
                  np.float32(u * t2) * na)
        # the taps' columns and rows, replicated at the borders
        x0 = int(fx) - 1 if fx == fx else -1
        y0 = int(fy) - 1 if fy == fy else -1
        # (flat offsets in the window: non-negative, so unsigned, which spares the indexing
        # its negative-index wraparound)
        ix = (np.uint64((min(max(x0, 0), w - 1) - ox) * nc),
              np.uint64((min(max(x0 + 1, 0), w - 1) - ox) * nc),
              np.uint64((min(max(x0 + 2, 0), w - 1) - ox) * nc),
              np.uint64((min(max(x0 + 3, 0), w - 1) - ox) * nc))
        iy = (np.uint64((min(max(y0, 0), h - 1) - oy) * rstride),
              np.uint64((min(max(y0 + 1, 0), h - 1) - oy) * rstride),
              np.uint64((min(max(y0 + 2, 0), h - 1) - oy) * rstride),
              np.uint64((min(max(y0 + 3, 0), h - 1) - oy) * rstride))
        if nc == 3:
            a0 = zero
            a1 = zero
            a2 = zero
            for j in range(4):
                r = iy[j]
                s0 = zero
                s1 = zero
                s2 = zero
                for i in range(4):
                    c = r + ix[i]
                    wi = wx[i]
                    s0 += wi * flat[c]
                    s1 += wi * flat[c + np.uint64(1)]
                    s2 += wi * flat[c + np.uint64(2)]
                a0 += wy[j] * s0
                a1 += wy[j] * s1
                a2 += wy[j] * s2
            # round half to even and saturate, as np.clip(np.rint(acc), 0, 255)
            a0 = np.rint(a0)
            a1 = np.rint(a1)
            a2 = np.rint(a2)
            out[q, 0] = 0 if a0 < zero else (255 if a0 > np.float32(255.0) else np.uint8(a0))
            out[q, 1] = 0 if a1 < zero else (255 if a1 > np.float32(255.0) else np.uint8(a1))
            out[q, 2] = 0 if a2 < zero else (255 if a2 > np.float32(255.0) else np.uint8(a2))
        else:
            for ch in range(nc):
                acc = zero
                for j in range(4):
                    r = iy[j]
                    s0 = zero
                    for i in range(4):
                        s0 += wx[i] * flat[r + ix[i] + np.uint64(ch)]
                    acc += wy[j] * s0
                acc = np.rint(acc)
                out[q, ch] = 0 if acc < zero else (255 if acc > np.float32(255.0)
                                                   else np.uint8(acc))


def _span_positions(sy, sxl, sxr, aff, w, x, y, flat):  # pragma: no cover (numba)
    """Each pixel of each span: its source position ``a00 x + (a01 y + a02)`` in float32, as
    warp_mesh's numpy map, into ``x``, ``y``, and its flat index ``y w + x`` into ``flat``
    (pixels in span order).

    Returns (min x, max x, min y, max y, all finite) of the positions."""
    lo_x = lo_y = np.inf
    hi_x = hi_y = -np.inf
    finite = True
    p = 0
    for s in range(sy.shape[0]):
        yf = np.float32(sy[s])
        bx = np.float32(aff[s, 0, 1] * yf) + aff[s, 0, 2]
        by = np.float32(aff[s, 1, 1] * yf) + aff[s, 1, 2]
        row = sy[s] * w
        for col in range(sxl[s], sxr[s] + 1):
            xf = np.float32(col)
            vx = np.float32(aff[s, 0, 0] * xf) + bx
            vy = np.float32(aff[s, 1, 0] * xf) + by
            x[p] = vx
            y[p] = vy
            flat[p] = row + col
            p += 1
            if not (abs(vx) < np.inf and abs(vy) < np.inf):
                finite = False
            lo_x = min(lo_x, vx)
            hi_x = max(hi_x, vx)
            lo_y = min(lo_y, vy)
            hi_y = max(hi_y, vy)
    return lo_x, hi_x, lo_y, hi_y, finite


def _span_positions_smooth(sy, sxl, sxr, sk, bary, coef, w, x, y,
                           flat):  # pragma: no cover (numba)
    """Each pixel of each span: its source position, the pixel plus the Clough-Tocher
    displacement of its triangle ``sk[s]`` (:func:`facegen.deformation.mesh.clough_tocher_eval`, in
    float64, stored as float32), into ``x``, ``y``, and its flat index into ``flat``.

    Returns (min x, max x, min y, max y, all finite) of the positions."""
    lo_x = lo_y = np.inf
    hi_x = hi_y = -np.inf
    finite = True
    p = 0
    for s in range(sy.shape[0]):
        k = sk[s]
        yf = float(sy[s])
        row = sy[s] * w
        c = coef[k]
        for col in range(sxl[s], sxr[s] + 1):
            xf = float(col)
            l0 = bary[k, 0, 0] * xf + bary[k, 0, 1] * yf + bary[k, 0, 2]
            l1 = bary[k, 1, 0] * xf + bary[k, 1, 1] * yf + bary[k, 1, 2]
            l2 = bary[k, 2, 0] * xf + bary[k, 2, 1] * yf + bary[k, 2, 2]
            m = min(l0, min(l1, l2))
            b1 = l0 - m
            b2 = l1 - m
            b3 = l2 - m
            b4 = 3.0 * m
            # mesh.smooth.clough_tocher_basis, written out (numba compiles it in this loop)
            t = (b1 * b1 * b1, b2 * b2 * b2, b3 * b3 * b3,
                 3 * b1 * b1 * b2, 3 * b1 * b1 * b3, 3 * b1 * b2 * b2,
                 3 * b2 * b2 * b3, 3 * b1 * b3 * b3, 3 * b2 * b3 * b3,
                 3 * b1 * b1 * b4, 3 * b2 * b2 * b4, 3 * b3 * b3 * b4,
                 6 * b1 * b2 * b4, 6 * b1 * b3 * b4, 6 * b2 * b3 * b4,
                 3 * b1 * b4 * b4, 3 * b2 * b4 * b4, 3 * b3 * b4 * b4, b4 * b4 * b4)
            dx = 0.0
            dy = 0.0
            for i in range(19):
                dx += t[i] * c[i, 0]
                dy += t[i] * c[i, 1]
            vx = np.float32(xf + dx)
            vy = np.float32(yf + dy)
            x[p] = vx
            y[p] = vy
            flat[p] = row + col
            p += 1
            if not (abs(vx) < np.inf and abs(vy) < np.inf):
                finite = False
            lo_x = min(lo_x, vx)
            hi_x = max(hi_x, vx)
            lo_y = min(lo_y, vy)
            hi_y = max(hi_y, vy)
    return lo_x, hi_x, lo_y, hi_y, finite


def _grid_positions(xs, ys, nsrc, moved, free, w, x, y, flat):  # pragma: no cover (numba)
    """Each pixel centre of the grid's free cells whose triangle is warped (a vertex moves
    and its source is not degenerate, as
    :meth:`facegen.deformation.mesh.grid.FieldGrid.live_cells` says): its source, the
    barycentric combination of its triangle's three node sources (the triangle's affine map
    in closed form: a cell's upper-left triangle holds ``u + v <= 1``), into ``x``, ``y``
    (float32) and its flat index into ``flat``, cell by cell. A cell holds the pixels from
    its left and top nodes up to, not including, the next ones (the last cell of a row or
    column includes them).

    Returns the number of pixels written."""
    nx = xs.shape[0]
    ny = ys.shape[0]
    p = 0
    for j in range(ny - 1):
        r0 = int(ys[j])
        r1 = int(ys[j + 1]) + (1 if j == ny - 2 else 0)
        hy = ys[j + 1] - ys[j]
        for i in range(nx - 1):
            if not free[j, i]:
                continue
            m0 = moved[j, i] or moved[j, i + 1] or moved[j + 1, i]
            m1 = moved[j, i + 1] or moved[j + 1, i + 1] or moved[j + 1, i]
            if not (m0 or m1):
                continue
            ax, ay = nsrc[j, i, 0], nsrc[j, i, 1]
            bx, by = nsrc[j, i + 1, 0], nsrc[j, i + 1, 1]
            cx, cy = nsrc[j + 1, i, 0], nsrc[j + 1, i, 1]
            dx, dy = nsrc[j + 1, i + 1, 0], nsrc[j + 1, i + 1, 1]
            # a collapsed source triangle is left out, as the listed mesh leaves it
            if m0 and abs(0.5 * ((bx - ax) * (cy - ay) - (by - ay) * (cx - ax))) <= 1e-9:
                m0 = False
            if m1 and abs(0.5 * ((dx - bx) * (cy - by) - (dy - by) * (cx - bx))) <= 1e-9:
                m1 = False
            if not (m0 or m1):
                continue
            c0 = int(xs[i])
            c1 = int(xs[i + 1]) + (1 if i == nx - 2 else 0)
            hx = xs[i + 1] - xs[i]
            for row in range(r0, r1):
                v = (row - ys[j]) / hy
                base = row * w
                for col in range(c0, c1):
                    u = (col - xs[i]) / hx
                    if u + v <= 1.0:
                        if not m0:
                            continue
                        vx = ax + u * (bx - ax) + v * (cx - ax)
                        vy = ay + u * (by - ay) + v * (cy - ay)
                    else:
                        if not m1:
                            continue
                        vx = dx + (1.0 - u) * (cx - dx) + (1.0 - v) * (bx - dx)
                        vy = dy + (1.0 - u) * (cy - dy) + (1.0 - v) * (by - dy)
                    x[p] = np.float32(vx)
                    y[p] = np.float32(vy)
                    flat[p] = base + col
                    p += 1
    return p


def _grid_positions_numpy(xs, ys, step, nsrc, live, free, w):
    """:func:`_grid_positions` in numpy (without numba): (flat, x, y), one row of cells at a
    time (the memory of one band, not of the whole box)."""
    cols = np.arange(int(xs[0]), int(xs[-1]) + 1)
    i = np.minimum((cols - xs[0]) // step, len(xs) - 2).astype(np.int64)
    u = (cols - xs[i]) / (xs[i + 1] - xs[i])
    parts: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
    for j in range(len(ys) - 1):
        if not (free[j] & live[j].any(axis=1)).any():
            continue
        rows = np.arange(int(ys[j]), int(ys[j + 1]) + (1 if j == len(ys) - 2 else 0))
        v = (rows - ys[j]) / (ys[j + 1] - ys[j])
        uu, vv = np.meshgrid(u, v)
        ii = np.broadcast_to(i, uu.shape)
        upper = uu + vv <= 1.0
        ok = free[j, ii] & np.where(upper, live[j, ii, 0], live[j, ii, 1])
        ii, uu, vv, upper = ii[ok], uu[ok], vv[ok], upper[ok]
        a, b = nsrc[j, ii], nsrc[j, ii + 1]
        c, d = nsrc[j + 1, ii], nsrc[j + 1, ii + 1]
        up = upper[:, None]
        src = np.where(up, a + uu[:, None] * (b - a) + vv[:, None] * (c - a),
                       d + (1.0 - uu)[:, None] * (c - d) + (1.0 - vv)[:, None] * (b - d))
        flat = (rows[:, None] * w + cols[None, :])[ok]
        parts.append((flat.astype(np.int64), src[:, 0].astype(np.float32),
                      src[:, 1].astype(np.float32)))
    if not parts:
        e = np.zeros(0, np.float32)
        return np.zeros(0, np.int64), e, e.copy()
    return tuple(np.concatenate(p) for p in zip(*parts, strict=True))


_NUMBA = None        # the compiled (_sample_kernel, _span_positions, _span_positions_smooth,
#                      _grid_positions),
#                      or False without numba


def _numba_sampler():
    """The numba-compiled exact sampler, built on first use (None without numba).

    Returns the compiled (:func:`_sample_kernel`, :func:`_span_positions`,
    :func:`_span_positions_smooth`, :func:`_grid_positions`).

    Compiled with ``cache=True`` (kept on disk beside this module, or in numba's user cache
    directory), falling back to an in-memory compile when no cache directory is writable
    (a read-only install).
    """
    global _NUMBA
    if _NUMBA is None:
        try:
            import numba
        except ImportError:
            _NUMBA = False
            return None
        fns = (_sample_kernel, _span_positions, _span_positions_smooth, _grid_positions)
        try:
            _NUMBA = tuple(numba.njit(cache=True, nogil=True)(f) for f in fns)
        except RuntimeError:          # "cannot cache function ...: no locator available"
            _NUMBA = tuple(numba.njit(cache=False, nogil=True)(f) for f in fns)
    return _NUMBA or None


def _sample_numba(img: np.ndarray, x: np.ndarray, y: np.ndarray, *, kernel: str,
                  a: float) -> np.ndarray:
    """The exact sampler compiled by numba: the same numbers as :func:`_sample_numpy`."""
    if kernel not in KERNELS:
        raise InvalidParamsError(f"unknown kernel {kernel!r}; choose from {', '.join(KERNELS)}")
    src = img if img.ndim == 3 else img[..., None]
    out = np.empty((x.size, src.shape[2]), np.uint8)
    if x.size:
        fin = bool(np.isfinite(x).all() and np.isfinite(y).all())
        box = (x.min(), x.max(), y.min(), y.max(), fin) if fin else (0, 0, 0, 0, False)
        _sample_numba_into(src, x, y, box, out, np.zeros(0, np.int64), kernel=kernel, a=a)
    return out if img.ndim == 3 else out[:, 0]


def _sample_numba_into(src: np.ndarray, x: np.ndarray, y: np.ndarray, box, out: np.ndarray,
                       dest: np.ndarray, *, kernel: str, a: float) -> None:
    """Sample ``src`` (H, W, C) at (x, y) into the rows ``dest`` of ``out`` (M, C) (rows
    0..N-1 when ``dest`` is empty); ``box`` = (min x, max x, min y, max y, all finite)."""
    h, w, c = src.shape
    if not c:
        return
    # the window the (replicated) taps touch, in float32: converted once per pixel rather
    # than once per tap (with a NaN or infinite position: the whole image)
    ox, oy, ex, ey = 0, 0, w, h
    if box[4]:
        ox = max(int(np.clip(box[0], 0, w - 1)) - 1, 0)
        ex = min(int(np.clip(box[1], 0, w - 1)) + 3, w)
        oy = max(int(np.clip(box[2], 0, h - 1)) - 1, 0)
        ey = min(int(np.clip(box[3], 0, h - 1)) + 3, h)
    win = np.ascontiguousarray(src[oy:ey, ox:ex], dtype=np.float32)
    _numba_sampler()[0](win, ox, oy, h, w, np.ascontiguousarray(x), np.ascontiguousarray(y),
                        float(a), kernel == "bilinear", out, dest)


_CHUNK = 8192        # positions per call of the exact sampler
_TOL = -1e-7         # barycentric tolerance of the inside test (Eq. 11)


def _bary_table(dst_xy: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """(K, 3, 3): row v holds (ax, ay, c), the barycentric coordinate of vertex v being
    ``ax x + ay y + c`` (:func:`facegen.deformation.mesh.smooth.barycentric_table`)."""
    return barycentric_table(dst_xy, tri)


def _spans(shape: tuple[int, int], dst_xy: np.ndarray, triangles: np.ndarray,
           which: np.ndarray):
    """Scan conversion of the listed triangles into row spans, exact at the pixel centres.

    Returns ``(y, xl, xr, k)`` int arrays, one entry per (triangle, row) span of covered
    pixel centres ``xl <= x <= xr`` sorted by row then column, with no pixel twice (a centre
    on an edge shared by two listed triangles goes to the first one in the row); ``k`` indexes
    ``triangles``.

    For a row y, each barycentric coordinate ``lam_v = ax_v x + (ay_v y + c_v)`` is linear in x,
    so ``lam_v >= tol`` bounds x from one side (or holds for the whole row, or for none):
    the span is the intersection, rounded inwards to pixel centres.
    """
    h, w = shape
    which = np.asarray(which, dtype=np.int64)
    e = np.zeros(0, np.int64)
    if which.size == 0:
        return e, e, e, e
    tri = triangles[which]
    pts = dst_xy[tri]                                            # (K, 3, 2)
    bary = _bary_table(dst_xy, tri)
    ylo = np.maximum(np.ceil(pts[..., 1].min(axis=1) - 1e-6), 0).astype(np.int64)
    yhi = np.minimum(np.floor(pts[..., 1].max(axis=1) + 1e-6), h - 1).astype(np.int64)
    nrow = np.maximum(yhi - ylo + 1, 0)
    kk = np.repeat(np.arange(len(which)), nrow)
    first = np.cumsum(nrow) - nrow
    y = (np.arange(kk.size) - np.repeat(first, nrow) + ylo[kk]).astype(np.float64)
    b = bary[kk]                                                 # (S, 3, 3)
    lo = np.full(y.size, -np.inf)
    hi = np.full(y.size, np.inf)
    flat_ok = np.ones(y.size, bool)
    with np.errstate(divide="ignore", invalid="ignore"):
        for v in range(3):
            ax = b[:, v, 0]
            q = b[:, v, 1] * y
            q += b[:, v, 2]                                      # lam_v = ax x + q
            bound = (_TOL - q) / ax
            np.maximum(lo, np.where(ax > 0, bound, -np.inf), out=lo)
            np.minimum(hi, np.where(ax < 0, bound, np.inf), out=hi)
            flat_ok &= (ax != 0) | (q >= _TOL)
    xl = np.maximum(np.ceil(lo), 0)
    xr = np.minimum(np.floor(hi), w - 1)
    keep = flat_ok & (xr >= xl)
    y, xl, xr, kk = y[keep].astype(np.int64), xl[keep].astype(np.int64), \
        xr[keep].astype(np.int64), kk[keep]
    order = np.lexsort((xl, y))
    y, xl, xr, kk = y[order], xl[order], xr[order], kk[order]
    if y.size > 1:
        # a pixel centre on a shared edge is in two spans of its row: start each span after
        # the furthest end of the earlier spans of that row
        key = y * (w + 1) + xr
        prev = np.maximum.accumulate(key)[:-1]
        same = (prev // (w + 1)) == y[1:]
        xl[1:] = np.where(same, np.maximum(xl[1:], prev % (w + 1) + 1), xl[1:])
        keep = xr >= xl
        y, xl, xr, kk = y[keep], xl[keep], xr[keep], kk[keep]
    return y, xl, xr, which[kk]


def _span_pixels(y, xl, xr):
    """Per covered pixel: its span index and column, from spans (pixels in span order)."""
    n = xr - xl + 1
    span = np.repeat(np.arange(n.size), n)
    start = np.cumsum(n) - n
    col = np.arange(span.size) - (start - xl)[span]
    return span, col


def triangle_ids(shape: tuple[int, int], dst_xy: np.ndarray, triangles: np.ndarray,
                 which: np.ndarray, *, as_image: bool = False):
    """Rasterise target triangles: for each covered pixel, the triangle whose P is inside.

    Parameters
    ----------
    shape : (H, W)
    dst_xy : ndarray (N, 2)
        Target points (x, y).
    triangles : int ndarray (T, 3)
    which : int ndarray (K,)
        The triangles to rasterise (the moved ones).
    as_image : bool
        Return ``(ids, bbox)`` instead: an int32 image over the box holding the triangle
        index + 1 of each pixel, 0 where no listed triangle holds it.

    Returns
    -------
    rows, cols : int32 ndarray (P,)
        Covered pixels, in raster order.
    tri : int32 ndarray (P,)
        Index (into ``triangles``) of the triangle each pixel is in.
    bbox : (x0, y0, x1, y1)
        The box of the listed triangles, clipped to the image.

    Notes
    -----
    Eq. 11 of [1]_ (P inside ABC when the three sub-areas add up to ABC's area) is evaluated
    as barycentric coordinates >= 0 (tolerance 1e-7) at every pixel centre, row by row: on a
    row each coordinate is linear in x, so the inside pixels of a triangle are one span whose
    ends are computed directly. A pixel centre on an edge shared by two listed triangles is
    given to one of them; one outside every listed triangle is left out.

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    """
    h, w = shape
    which = np.asarray(which, dtype=np.int64)
    empty = np.zeros(0, np.int32)
    if which.size == 0:
        if as_image:
            return np.zeros((0, 0), np.int32), (0, 0, 0, 0)
        return empty, empty, empty, (0, 0, 0, 0)
    pts = dst_xy[triangles[which]]                       # (K, 3, 2)
    x0 = max(int(np.floor(pts[..., 0].min())), 0)
    y0 = max(int(np.floor(pts[..., 1].min())), 0)
    x1 = min(int(np.ceil(pts[..., 0].max())) + 1, w)
    y1 = min(int(np.ceil(pts[..., 1].max())) + 1, h)
    if x1 <= x0 or y1 <= y0:
        if as_image:
            return np.zeros((0, 0), np.int32), (x0, y0, x0, y0)
        return empty, empty, empty, (x0, y0, x0, y0)
    sy, sxl, sxr, sk = _spans(shape, dst_xy, triangles, which)
    span, cols = _span_pixels(sy, sxl, sxr)
    rows = sy[span]
    tri = sk[span]
    if as_image:
        ids = np.zeros((y1 - y0, x1 - x0), np.int32)
        ids[rows - y0, cols - x0] = tri + 1
        return ids, (x0, y0, x1, y1)
    return rows.astype(np.int32), cols.astype(np.int32), tri.astype(np.int32), \
        (x0, y0, x1, y1)


def warp_mesh(image: np.ndarray, transform: MeshTransform, *,
              kernel: str = WarpParams.kernel, a: float = WarpParams.cubic_a,
              backend: str = "auto", out: np.ndarray | None = None,
              timings: dict | None = None) -> np.ndarray:
    """Warp an image by a mesh transform (section 2.4), backward, moved triangles only.

    Parameters
    ----------
    image : uint8 ndarray (H, W, C)
        The source image (never modified).
    transform : MeshTransform
        Source and target triangles.
    kernel : {"bicubic", "bilinear"}
    a : float
        Cubic parameter of Eq. 13 (paper: -1).
    backend : {"auto", "numba", "numpy", "opencv"}
        See :func:`sample`.
    out : uint8 ndarray, optional
        Write into this image (a copy of ``image`` by default); used to apply several organ
        meshes one after the other, each sampling the original ``image``.
    timings : dict, optional
        Filled with ``raster``, ``map`` and ``sample`` seconds.

    Returns
    -------
    uint8 ndarray (H, W, C)
        Pixels outside every moved target triangle are the input's, bit for bit.

    Notes
    -----
    For each pixel P of a target triangle ABC, (t, s) solve AP = t AB + s AC and the source
    is A' + t A'B' + s A'C' (section 2.4 of [1]_), i.e. the triangle's target->source affine
    applied to P; the source is sampled with Eq. 12-13. Only pixels of moved triangles are
    computed; unmoved triangles map every pixel onto itself, which the interpolating kernel
    reproduces exactly.

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    """
    img = np.asarray(image)
    if out is None:
        out = img.copy()
    t0 = time.perf_counter()
    moved = np.flatnonzero(transform.moved)
    sy, sxl, sxr, sk = _spans(img.shape[:2], transform.dst, transform.triangles, moved)
    t1 = time.perf_counter()
    compiled = _compiled_write(img, out, kernel, a, backend)
    flat, sx, sy_, box = _span_map(sy, sxl, sxr, transform.affines[sk], img.shape[1], compiled)
    t2 = time.perf_counter()
    _write(img, out, flat, sx, sy_, box, kernel=kernel, a=a, backend=backend,
           compiled=compiled)
    t3 = time.perf_counter()
    _add_times(timings, t1 - t0, t2 - t1, t3 - t2)
    return out


def _add_times(timings: dict | None, raster: float, map_: float, sample_: float) -> None:
    """Add a warp's seconds to ``timings`` (``raster``, ``map``, ``sample``) when given."""
    if timings is not None:
        for key, v in (("raster", raster), ("map", map_), ("sample", sample_)):
            timings[key] = timings.get(key, 0.0) + v


def _compiled_write(img: np.ndarray, out: np.ndarray, kernel: str, a: float,
                    backend: str) -> bool:
    """Whether :func:`_write` samples with the compiled kernel straight into ``out``."""
    if kernel not in KERNELS:
        raise InvalidParamsError(f"unknown kernel {kernel!r}; choose from {', '.join(KERNELS)}")
    return bool(out.flags.c_contiguous and out.dtype == np.uint8 and out.shape == img.shape
                and img.dtype == np.uint8 and resolve_backend(backend, kernel, a) == "numba")


def _span_map(sy, sxl, sxr, aff, w: int, compiled: bool):
    """The pixels of row spans (:func:`_spans`) and their sources by each span's
    target -> source affine ``aff`` (S, 2, 3), in float32 as ``a00 x + (a01 y + a02)``:
    (flat indices, x, y, box), pixels in span order; ``box`` = (min x, max x, min y, max y,
    all finite) when compiled, else None."""
    if not sy.size:
        e = np.zeros(0, np.float32)
        return np.zeros(0, np.int64), e, e.copy(), None
    if compiled:
        # the source positions and flat indices of the pixels (the same float32 numbers as
        # below)
        n = int((sxr - sxl + 1).sum())
        sx, sy_, flat = np.empty(n, np.float32), np.empty(n, np.float32), np.empty(n, np.int64)
        af = np.ascontiguousarray(aff.astype(np.float32))
        box = _numba_sampler()[1](sy, sxl, sxr, af, w, sx, sy_, flat)
        return flat, sx, sy_, box
    # the backward affine of each pixel's triangle in float32, a00 x + (a01 y + a02), the
    # row term once per span; pixels in span order
    n = sxr - sxl + 1
    start = np.cumsum(n) - n
    flat = np.arange(int(n[-1] + start[-1])) + np.repeat(sy * w + sxl - start, n)
    xf = (np.arange(flat.size) - np.repeat(start - sxl, n)).astype(np.float32)
    af = aff.astype(np.float32)                                      # (S, 2, 3)
    yf = sy.astype(np.float32)
    sx = np.repeat(af[:, 0, 0], n) * xf
    sx += np.repeat(af[:, 0, 1] * yf + af[:, 0, 2], n)
    sy_ = np.repeat(af[:, 1, 0], n) * xf
    sy_ += np.repeat(af[:, 1, 1] * yf + af[:, 1, 2], n)
    return flat, sx, sy_, None


def _write(img: np.ndarray, out: np.ndarray, flat: np.ndarray, sx: np.ndarray,
           sy: np.ndarray, box, *, kernel: str, a: float, backend: str,
           compiled: bool) -> None:
    """Sample ``img`` at (sx, sy) (Eq. 12-13) into the pixels ``flat`` of ``out``."""
    if not flat.size:
        return
    if compiled:
        if box is None:
            fin = bool(np.isfinite(sx).all() and np.isfinite(sy).all())
            box = (sx.min(), sx.max(), sy.min(), sy.max(), fin) if fin else (0, 0, 0, 0, False)
        src = img if img.ndim == 3 else img[..., None]
        _sample_numba_into(src, sx, sy, box, out.reshape(img.shape[0] * img.shape[1], -1), flat,
                           kernel=kernel, a=a)
        return
    vals = sample(img, sx, sy, kernel=kernel, a=a, backend=backend)
    if out.flags.c_contiguous and out.dtype == np.uint8:
        # one item per pixel: its channels as a single void of that many bytes
        cn = out.shape[2] if out.ndim == 3 else 1
        vals = np.ascontiguousarray(vals, dtype=np.uint8).reshape(-1)
        out.reshape(-1).view(f"V{cn}")[flat] = vals.view(f"V{cn}")
    else:
        out[flat // img.shape[1], flat % img.shape[1]] = vals


def warp_grid(image: np.ndarray, grid: FieldGrid, *,
              kernel: str = WarpParams.kernel, a: float = WarpParams.cubic_a,
              backend: str = "auto", out: np.ndarray | None = None,
              timings: dict | None = None) -> np.ndarray:
    """Warp an image by a faded field's grid mesh (``WarpParams.fade > 0``,
    ``mode="triangles"``; not in the paper): the same backward warp as :func:`warp_mesh`
    over :meth:`FieldGrid.mesh` (one affine map per triangle, moved triangles only), with
    the regular cells' pixels mapped in closed form (:func:`_grid_positions`) and only the
    fans and rectangles around the points scan-converted.

    Parameters
    ----------
    image : uint8 ndarray (H, W, C)
    grid : facegen.deformation.mesh.grid.FieldGrid
    kernel, a, backend, out, timings
        As in :func:`warp_mesh`.

    Returns
    -------
    uint8 ndarray (H, W, C)
        Pixels of no moved triangle are the input's, bit for bit.
    """
    img = np.asarray(image)
    if out is None:
        out = img.copy()
    t0 = time.perf_counter()
    h, w = img.shape[:2]
    compiled = _compiled_write(img, out, kernel, a, backend)
    tri, aff = grid.box_transform()
    moved = np.hypot(*(grid.src - grid.dst).T) > 0
    which = np.flatnonzero(moved[tri].any(axis=1)) if len(tri) else np.zeros(0, np.int64)
    sy, sxl, sxr, sk = _spans((h, w), grid.dst, tri, which)
    t1 = time.perf_counter()
    fb, xb, yb, _ = _span_map(sy, sxl, sxr, aff[sk], w, compiled)
    # a rectangle's edge pixels on the side of a free cell are that cell's
    xs, ys, step, free = grid.xs, grid.ys, grid.step, grid.cells.free
    ci = np.minimum((fb % w - xs[0]) // step, len(xs) - 2).astype(np.int64)
    cj = np.minimum((fb // w - ys[0]) // step, len(ys) - 2).astype(np.int64)
    mine = ~free[cj, ci]
    fb, xb, yb = fb[mine], xb[mine], yb[mine]
    nsrc = np.ascontiguousarray(grid.node_sources())
    if compiled:
        node = grid.cells.node
        moved_node = np.zeros(node.shape, bool)
        moved_node[node >= 0] = moved[node[node >= 0]]
        # room for the pixels of the free cells with a moving corner (not the whole box: at
        # 40 MP that would be hundreds of MB)
        go = free & (moved_node[:-1, :-1] | moved_node[:-1, 1:] | moved_node[1:, :-1]
                     | moved_node[1:, 1:])
        wx, hy = np.diff(xs).astype(np.int64), np.diff(ys).astype(np.int64)
        wx[-1] += 1
        hy[-1] += 1
        n = int((hy[:, None] * wx[None, :])[go].sum())
        ff, xf, yf = np.empty(n, np.int64), np.empty(n, np.float32), np.empty(n, np.float32)
        n = _numba_sampler()[3](xs, ys, nsrc, moved_node, np.ascontiguousarray(free), w,
                                xf, yf, ff)
        ff, xf, yf = ff[:n], xf[:n], yf[:n]
    else:
        ff, xf, yf = _grid_positions_numpy(xs, ys, step, nsrc, grid.live_cells(), free, w)
    flat, sx, sy_ = np.concatenate([ff, fb]), np.concatenate([xf, xb]), \
        np.concatenate([yf, yb])
    t2 = time.perf_counter()
    _write(img, out, flat, sx, sy_, None, kernel=kernel, a=a, backend=backend,
           compiled=compiled)
    t3 = time.perf_counter()
    _add_times(timings, t1 - t0, t2 - t1, t3 - t2)
    return out


def warp_smooth(image: np.ndarray, smooth: SmoothTransform, *,
                kernel: str = WarpParams.kernel, a: float = WarpParams.cubic_a,
                backend: str = "auto", out: np.ndarray | None = None,
                timings: dict | None = None) -> np.ndarray:
    """Warp an image by the C1 deformation of a :class:`facegen.deformation.mesh.SmoothTransform`.

    The same backward warp as :func:`warp_mesh`, sampled with the same Eq. 12-13 kernel,
    but each pixel's source position is the pixel plus the Clough-Tocher interpolated
    displacement of its target triangle instead of the triangle's affine map (not in the
    paper: ``WarpParams.mode = "smooth"``).

    Parameters
    ----------
    image : uint8 ndarray (H, W, C)
    smooth : SmoothTransform
    kernel, a, backend, out, timings
        As in :func:`warp_mesh`.

    Returns
    -------
    uint8 ndarray (H, W, C)
        Pixels outside ``smooth.support``'s target triangles are the input's, bit for bit;
        with no displacement the support is empty and the image is the input.
    """
    img = np.asarray(image)
    if out is None:
        out = img.copy()
    if kernel not in KERNELS:
        raise InvalidParamsError(f"unknown kernel {kernel!r}; choose from {', '.join(KERNELS)}")
    t0 = time.perf_counter()
    which = np.flatnonzero(smooth.support)
    sy, sxl, sxr, sk = _spans(img.shape[:2], smooth.dst, smooth.triangles, which)
    t1 = time.perf_counter()
    h, w = img.shape[:2]
    if sy.size and out.flags.c_contiguous and out.dtype == np.uint8 \
            and out.shape == img.shape and img.dtype == np.uint8 \
            and resolve_backend(backend, kernel, a) == "numba":
        n = int((sxr - sxl + 1).sum())
        sx, sy_, flat = np.empty(n, np.float32), np.empty(n, np.float32), np.empty(n, np.int64)
        box = _numba_sampler()[2](sy, sxl, sxr, sk, np.ascontiguousarray(smooth.bary),
                                  np.ascontiguousarray(smooth.coef), w, sx, sy_, flat)
        t2 = time.perf_counter()
        src = img if img.ndim == 3 else img[..., None]
        _sample_numba_into(src, sx, sy_, box, out.reshape(h * w, -1), flat, kernel=kernel, a=a)
    elif sy.size:
        span, cols = _span_pixels(sy, sxl, sxr)
        rows, k = sy[span], sk[span]
        xy = np.stack([cols, rows], axis=1).astype(np.float64)
        b = np.einsum("pvj,pj->pv", smooth.bary[k],
                      np.concatenate([xy, np.ones((len(xy), 1))], axis=1))
        d = np.empty_like(xy)
        for i in range(0, len(xy), 65536):        # in chunks: the basis is (P, 19)
            d[i:i + 65536] = clough_tocher_eval(smooth.coef[k[i:i + 65536]], b[i:i + 65536])
        src_xy = (xy + d).astype(np.float32)
        t2 = time.perf_counter()
        vals = sample(img, src_xy[:, 0], src_xy[:, 1], kernel=kernel, a=a, backend=backend)
        out[rows, cols] = vals
    else:
        t2 = t1
    t3 = time.perf_counter()
    _add_times(timings, t1 - t0, t2 - t1, t3 - t2)
    return out


def field_positions(field: FadedField, shape: tuple[int, int], *, step: int | None = None,
                    eps: float = 1e-3, tol: float = 0.04
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The pixels a :class:`facegen.deformation.mesh.field.FadedField` moves and where each
    samples the input: :func:`facegen.deformation.mesh.field.pixel_map` (the radial sum on
    nodes ``step`` pixels apart, Keys' cubic between them, summed exactly where that would
    miss by more than about ``tol`` pixels; the outline window's radius interpolated the
    same way across its band). Pixels moved by less than ``eps`` pixels keep their value.

    Returns
    -------
    flat : int64 ndarray (P,)
        Row-major pixel indices.
    sx, sy : float32 ndarray (P,)
        Source positions.
    """
    return pixel_map(field, shape, step=step, tol=tol, eps=eps)


def warp_field(image: np.ndarray, field: FadedField, *,
               kernel: str = WarpParams.kernel, a: float = WarpParams.cubic_a,
               backend: str = "auto", out: np.ndarray | None = None,
               timings: dict | None = None) -> np.ndarray:
    """Warp an image backward by a faded displacement field (``WarpParams.fade > 0``,
    ``mode="smooth"``; not in the paper): each pixel ``p`` of the field's support takes the
    input at ``p + B(p)``, sampled with the Eq. 12-13 kernel.

    Parameters
    ----------
    image : uint8 ndarray (H, W, C)
    field : FadedField
    kernel, a, backend, out, timings
        As in :func:`warp_mesh`.

    Returns
    -------
    uint8 ndarray (H, W, C)
        Pixels the field moves by less than a thousandth of a pixel are the input's, bit
        for bit; with no displacement the image is the input.
    """
    img = np.asarray(image)
    if out is None:
        out = img.copy()
    if kernel not in KERNELS:
        raise InvalidParamsError(f"unknown kernel {kernel!r}; choose from {', '.join(KERNELS)}")
    t0 = time.perf_counter()
    h, w = img.shape[:2]
    flat, sx, sy = field_positions(field, (h, w))
    t1 = time.perf_counter()
    if flat.size and out.flags.c_contiguous and out.dtype == np.uint8 \
            and out.shape == img.shape and img.dtype == np.uint8 \
            and resolve_backend(backend, kernel, a) == "numba":
        src = img if img.ndim == 3 else img[..., None]
        fin = bool(np.isfinite(sx).all() and np.isfinite(sy).all())
        box = (sx.min(), sx.max(), sy.min(), sy.max(), fin)
        _sample_numba_into(src, sx, sy, box, out.reshape(h * w, -1), flat, kernel=kernel, a=a)
    elif flat.size:
        vals = sample(img, sx, sy, kernel=kernel, a=a, backend=backend)
        out[flat // w, flat % w] = vals
    t2 = time.perf_counter()
    _add_times(timings, 0.0, t1 - t0, t2 - t1)
    return out
