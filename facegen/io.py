"""Reading and writing images at the library's boundary.

Everything inside facegen works on one dtype contract: images are RGB ``uint8`` arrays of
shape ``(H, W, 3)``, masks are ``bool`` and maps are ``float32``. :func:`load_image` is where
any other input is brought to that contract or refused with :class:`InvalidImageError`.
"""

from __future__ import annotations

import io
import os
import tempfile
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image, ImageOps, UnidentifiedImageError

from facegen.errors import InvalidImageError

__all__ = ["DEFAULT_MAX_PIXELS", "ImageInfo", "is_grayscale", "load_image", "save_image",
           "require_color"]

#: Largest image accepted by default, in pixels (checked from the header, before decoding).
DEFAULT_MAX_PIXELS = 40_000_000

_GRAY_MODES = {"1", "L", "LA", "La", "I", "I;16", "I;16B", "I;16L", "I;16N", "F"}


@dataclass(frozen=True, eq=False)
class ImageInfo:
    """What :func:`load_image` learnt about the input besides its pixels.

    Attributes
    ----------
    source : str
        A short description of where the image came from (a file name, ``"<bytes>"``...).
    format : str or None
        The container format (``"JPEG"``, ``"PNG"``...), ``None`` for arrays.
    mode : str
        The original pixel mode (Pillow's naming: ``"RGB"``, ``"CMYK"``, ``"I;16"``...).
    size : tuple of int
        ``(width, height)`` after EXIF orientation.
    grayscale : bool
        The image has no colour (one channel, or three equal channels). The colour stages
        refuse such images.
    alpha : ndarray or None
        The alpha channel (``uint8``, ``(H, W)``) when the input had one; the returned RGB is
        composited on white.
    exif_transposed : bool
        An EXIF orientation other than "normal" was applied.
    """

    source: str
    format: str | None
    mode: str
    size: tuple[int, int]
    grayscale: bool
    alpha: np.ndarray | None = None
    exif_transposed: bool = False


def is_grayscale(rgb: np.ndarray) -> bool:
    """True when the three channels of an RGB image are identical (no colour information)."""
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        return True
    # a sparse sample first: any colour in it settles it for a colour photo at once
    sample = rgb[::7, ::7]
    if not (np.array_equal(sample[..., 0], sample[..., 1])
            and np.array_equal(sample[..., 1], sample[..., 2])):
        return False
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    return bool(np.array_equal(r, g) and np.array_equal(g, b))


def require_color(rgb: np.ndarray, *, stage: str = "skin segmentation") -> None:
    """Raise :class:`InvalidImageError` unless ``rgb`` is a colour RGB uint8 image."""
    _check_array(rgb, "image")
    if is_grayscale(rgb):
        raise InvalidImageError(
            f"{stage} needs a colour photo, but this image is grayscale (all three channels "
            "equal); use a colour photo of the face")


def _check_array(arr: Any, name: str) -> None:
    if not isinstance(arr, np.ndarray):
        raise InvalidImageError(f"{name} must be a numpy array, got {type(arr).__name__}")
    if arr.dtype != np.uint8:
        raise InvalidImageError(
            f"{name} must be uint8, got {arr.dtype}; convert it first "
            "(for floats in [0, 1]: skimage.util.img_as_ubyte)")
    if arr.ndim != 3 or arr.shape[2] != 3:
        raise InvalidImageError(f"{name} must have shape (H, W, 3), got {arr.shape}")
    if arr.shape[0] < 1 or arr.shape[1] < 1:
        raise InvalidImageError(f"{name} is empty: shape {arr.shape}")


def _from_array(arr: np.ndarray, max_pixels: int) -> tuple[np.ndarray, ImageInfo]:
    if arr.size == 0:
        raise InvalidImageError(f"the array is empty: shape {arr.shape}")
    if arr.ndim == 3 and arr.shape[2] == 1:
        arr = arr[..., 0]
    if arr.ndim not in (2, 3) or (arr.ndim == 3 and arr.shape[2] not in (3, 4)):
        raise InvalidImageError(
            f"an image array must have shape (H, W), (H, W, 3) or (H, W, 4), got {arr.shape}")
    h, w = arr.shape[:2]
    if h * w > max_pixels:
        raise InvalidImageError(
            f"the image is too large: {w}x{h} = {w * h / 1e6:.1f} MP exceeds the limit of "
            f"{max_pixels / 1e6:.0f} MP; downscale it or raise max_pixels")
    if arr.dtype == np.uint16:
        arr = _scale16(arr)
    elif arr.dtype != np.uint8:
        raise InvalidImageError(
            f"an image array must be uint8 (or uint16), got {arr.dtype}; convert it first "
            "(for floats in [0, 1]: skimage.util.img_as_ubyte)")
    alpha = None
    if arr.ndim == 2:
        rgb = np.repeat(arr[..., None], 3, axis=2)
    elif arr.shape[2] == 4:
        alpha = np.ascontiguousarray(arr[..., 3])
        rgb = _composite_on_white(arr[..., :3], alpha)
    else:
        rgb = np.array(arr, copy=True, order="C")
    info = ImageInfo("<array>", None, "array", (w, h), is_grayscale(rgb), alpha, False)
    return rgb, info


def _scale16(arr: np.ndarray) -> np.ndarray:
    """16-bit to 8-bit, rounding: 65535 -> 255, 257 * k -> k."""
    return ((arr.astype(np.uint32) + 128) // 257).astype(np.uint8)


def _composite_on_white(rgb: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    a = alpha.astype(np.uint16)[..., None]
    out = (rgb.astype(np.uint16) * a + 255 * (255 - a) + 127) // 255
    return out.astype(np.uint8)


def _read_source(source: Any) -> tuple[bytes, str]:
    if isinstance(source, (str, os.PathLike)):
        path = Path(source)
        if not path.exists():
            raise InvalidImageError(f"no such file: {path}")
        if path.is_dir():
            raise InvalidImageError(f"{path} is a folder, not an image file")
        try:
            data = path.read_bytes()  # read-only: the input file is never touched
        except OSError as exc:
            raise InvalidImageError(f"cannot read {path}: {exc.strerror or exc}") from None
        return data, path.name
    if isinstance(source, (bytes, bytearray, memoryview)):
        return bytes(source), "<bytes>"
    if hasattr(source, "read"):
        try:
            data = source.read()
        except OSError as exc:
            raise InvalidImageError(f"cannot read the file object: {exc}") from None
        if isinstance(data, str):
            raise InvalidImageError("the file object is open in text mode; open it with 'rb'")
        return bytes(data), getattr(source, "name", "<file>")
    raise InvalidImageError(
        f"cannot load an image from {type(source).__name__}; give a path, bytes, a binary "
        "file object or a numpy array")


def load_image(source: Any, *, max_pixels: int = DEFAULT_MAX_PIXELS,
               return_info: bool = False):
    """Load an image as RGB ``uint8`` of shape ``(H, W, 3)``.

    Parameters
    ----------
    source : str, os.PathLike, bytes, file-like or ndarray
        A path, the encoded bytes, a binary file object, or an array of shape ``(H, W)``,
        ``(H, W, 3)`` or ``(H, W, 4)`` (uint8 or uint16). The source is never modified; an
        array is copied.
    max_pixels : int, optional
        Refuse images with more pixels than this (default 40 megapixels). For files the size
        is read from the header, before anything is decoded.
    return_info : bool, optional
        Also return an :class:`ImageInfo` (original mode, alpha channel, grayscale flag).

    Returns
    -------
    rgb : ndarray of uint8, shape (H, W, 3)
        EXIF orientation applied; RGBA composited on white; palette expanded; 16-bit scaled
        to 8-bit; CMYK converted; grayscale as three equal channels (``info.grayscale``).
    info : ImageInfo
        Only when ``return_info`` is true.

    Raises
    ------
    InvalidImageError
        Empty or unreadable input, bytes that are not an image, a truncated file, an image
        over ``max_pixels``, an array of the wrong shape or dtype.
    """
    if isinstance(source, np.ndarray):
        rgb, info = _from_array(source, max_pixels)
        return (rgb, info) if return_info else rgb

    data, name = _read_source(source)
    if len(data) == 0:
        raise InvalidImageError(f"{name} is empty (0 bytes)")
    try:
        with warnings.catch_warnings():
            # our own limit, checked below, replaces Pillow's decompression-bomb warning
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            img = Image.open(io.BytesIO(data))
    except UnidentifiedImageError:
        raise InvalidImageError(f"{name} is not an image in a format we can read") from None
    except Image.DecompressionBombError:
        raise InvalidImageError(
            f"{name} is too large (over {max_pixels / 1e6:.0f} MP by its header); downscale it"
        ) from None
    except (OSError, ValueError, SyntaxError) as exc:
        raise InvalidImageError(f"{name} is not a readable image: {exc}") from None

    w, h = img.size
    if w < 1 or h < 1:
        raise InvalidImageError(f"{name} has no pixels ({w}x{h})")
    if w * h > max_pixels:
        raise InvalidImageError(
            f"{name} is too large: {w}x{h} = {w * h / 1e6:.1f} MP exceeds the limit of "
            f"{max_pixels / 1e6:.0f} MP; downscale it or raise max_pixels")
    fmt, mode = img.format, img.mode
    try:
        orientation = img.getexif().get(0x0112, 1)
    except Exception:  # a broken EXIF block is metadata we can do without
        orientation = 1
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            img.load()
            img = ImageOps.exif_transpose(img)
    except (OSError, ValueError, SyntaxError, EOFError) as exc:
        raise InvalidImageError(f"{name} is truncated or corrupt: {exc}") from None
    exif_done = orientation not in (None, 1)

    rgb, alpha, gray = _to_rgb(img)
    info = ImageInfo(name, fmt, mode, (rgb.shape[1], rgb.shape[0]),
                     gray or is_grayscale(rgb), alpha, exif_done)
    return (rgb, info) if return_info else rgb


def _to_rgb(img: Image.Image) -> tuple[np.ndarray, np.ndarray | None, bool]:
    mode = img.mode
    if mode == "P":
        img = img.convert("RGBA" if "transparency" in img.info else "RGB")
        mode = img.mode
    if mode in ("RGBA", "LA", "La", "RGBa", "PA"):
        rgba = np.asarray(img.convert("RGBA"))
        alpha = np.ascontiguousarray(rgba[..., 3])
        gray = mode in ("LA", "La")
        return _composite_on_white(rgba[..., :3], alpha), alpha, gray
    if mode in ("I;16", "I;16B", "I;16L", "I;16N", "I"):
        arr = np.asarray(img)
        arr8 = _scale16(np.clip(arr, 0, 65535).astype(np.uint16))
        return np.repeat(arr8[..., None], 3, axis=2), None, True
    if mode == "F":
        arr = np.asarray(img, dtype=np.float64)
        top = 1.0 if arr.max(initial=0) <= 1.0 else 255.0
        arr8 = np.clip(np.rint(arr / top * 255), 0, 255).astype(np.uint8)
        return np.repeat(arr8[..., None], 3, axis=2), None, True
    if mode in ("1", "L"):
        arr = np.asarray(img.convert("L"))
        return np.repeat(arr[..., None], 3, axis=2), None, True
    if mode != "RGB":
        img = img.convert("RGB")  # CMYK, YCbCr, LAB, HSV, RGBX, 16-bit RGB variants
    return np.array(img, dtype=np.uint8, copy=True), None, False


def save_image(path: str | os.PathLike, rgb: np.ndarray, *, quality: int = 95,
               compress_level: int = 6) -> Path:
    """Write an RGB uint8 image atomically (a temporary file, then a rename).

    The format follows the extension (``.png``, ``.jpg``/``.jpeg``, ``.webp``, ``.bmp``,
    ``.tif``). No half-written file survives a crash or a kill. ``quality`` is for JPEG and
    WebP; ``compress_level`` (0-9, zlib) for PNG: lower is faster and larger, the pixels are
    the same. Returns the path written.
    """
    arr = np.asarray(rgb)
    if arr.ndim == 2:
        arr = np.repeat(arr[..., None], 3, axis=2)
    _check_array(arr, "the image to save")
    path = Path(path)
    fmt = {".png": "PNG", ".jpg": "JPEG", ".jpeg": "JPEG", ".webp": "WEBP", ".bmp": "BMP",
           ".tif": "TIFF", ".tiff": "TIFF", ".gif": "GIF"}.get(path.suffix.lower())
    if fmt is None:
        raise InvalidImageError(
            f"cannot tell the image format from {path.name!r}; use .png, .jpg, .webp or .tif")
    path.parent.mkdir(parents=True, exist_ok=True)
    kwargs: dict[str, int] = {}
    if fmt in ("JPEG", "WEBP"):
        kwargs["quality"] = quality
    elif fmt == "PNG":
        kwargs["compress_level"] = compress_level
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            Image.fromarray(arr).save(fh, format=fmt, **kwargs)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path
