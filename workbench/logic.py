"""The workbench's page logic, free of Streamlit: widget values in, facegen calls and pictures out.

Every function here is pure (arrays and plain values in, new arrays and values out) so that it
can be unit-tested without a browser (``tests/test_workbench_logic.py``). The pages and
``workbench/state.py`` only glue these to widgets and to the cache.

Coordinates follow facegen: points are ``(x, y)`` floats; ``(row, col)`` only for indexing.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import io
import json
import zipfile
from collections.abc import Iterable, Mapping
from typing import Any

import cv2
import numpy as np

from facegen import draw
from facegen.analysis.pipeline import STAGE_PARAMS, START_PARAMS
from facegen.errors import InvalidImageError, InvalidParamsError
from facegen.io import DEFAULT_MAX_PIXELS
from facegen.params import Params, WarpParams
from facegen.points import POINT_SPECS, FeaturePoints

__all__ = [
    "ALLOWED_UPLOAD_TYPES",
    "MAX_UPLOAD_BYTES",
    "STAGE_DEPS",
    "START_DEPS",
    "apply_point_edits",
    "click_to_image",
    "check_upload",
    "crop_box",
    "Cloud",
    "diff_stats",
    "displacement_range",
    "drag_to_box",
    "draw_face_boxes",
    "draw_search_band",
    "encode_image",
    "face_at",
    "face_candidates",
    "fit_width",
    "gif_bytes",
    "image_key",
    "manual_trace",
    "maps_zip",
    "merge_manual",
    "nonzero_displacements",
    "point_edits",
    "parse_json_upload",
    "polyline_quadratic",
    "rg_cloud",
    "rg_sample",
    "white_circle",
    "zoom_view",
]

#: What the upload widget accepts, and the largest file (bytes) it takes: the
#: ``server.maxUploadSize`` of .streamlit/config.toml (100 MB), which holds any photo of up to
#: ``MAX_UPLOAD_PIXELS`` (facegen.load_image's 40 MP limit: 10-30 MB as JPEG, up to ~90 MB as
#: PNG).
ALLOWED_UPLOAD_TYPES: tuple[str, ...] = ("png", "jpg", "jpeg", "webp", "bmp", "tif", "tiff")
MAX_UPLOAD_BYTES: int = 100 * 1024 * 1024
MAX_UPLOAD_PIXELS: int = DEFAULT_MAX_PIXELS

#: Which Params fields each stage reads (its own and those it borrows). The cache key of a
#: stage is the union over it and every earlier stage, so a late slider never reruns an early
#: stage and an early slider reruns everything after it.
#: (the table is :data:`facegen.analysis.pipeline.STAGE_PARAMS`, by Params section here)
START_DEPS: tuple[str, ...] = START_PARAMS
STAGE_DEPS: dict[str, tuple[str, ...]] = {
    stage: tuple(dict.fromkeys(r.split(".")[0] for r in reads))
    for stage, reads in STAGE_PARAMS.items()}
_ORDER = tuple(STAGE_DEPS)


def _cumulative_deps(stage: str) -> tuple[str, ...]:
    if stage != "start" and stage not in STAGE_DEPS:
        raise ValueError(f"unknown stage {stage!r}; stages are start, {', '.join(_ORDER)}")
    fields: list[str] = [f for f in START_DEPS if f in Params.__dataclass_fields__]
    if stage == "start":
        return tuple(fields)
    for name in _ORDER[:_ORDER.index(stage) + 1]:
        for f in STAGE_DEPS[name]:
            if f not in fields and f in Params.__dataclass_fields__:
                fields.append(f)
    return tuple(fields)


def image_key(rgb: np.ndarray) -> str:
    """A short content hash of an image (shape and pixels)."""
    h = hashlib.sha1(str(rgb.shape).encode())
    h.update(np.ascontiguousarray(rgb).data)
    return h.hexdigest()[:16]


# --- uploads ---------------------------------------------------------------------------------
def check_upload(name: str, size: int, *, max_bytes: int = MAX_UPLOAD_BYTES,
                 allowed: Iterable[str] = ALLOWED_UPLOAD_TYPES) -> None:
    """Refuse an upload by its name and size before decoding it.

    Raises
    ------
    InvalidImageError
        With a message that says what to do (a smaller file, another format).
    """
    ext = name.rsplit(".", 1)[-1].lower() if "." in name else ""
    allowed = tuple(allowed)
    if ext not in allowed:
        raise InvalidImageError(
            f"{name!r} is not a supported image type; upload one of: {', '.join(allowed)}")
    if size <= 0:
        raise InvalidImageError(f"{name!r} is empty (0 bytes); upload the photo again")
    if size > max_bytes:
        raise InvalidImageError(
            f"{name!r} is {size / 2**20:.1f} MB, over the {max_bytes / 2**20:.0f} MB limit; "
            "save it as JPEG or downscale it (a face needs no more than a few megapixels)")


def _is_points_file(data: dict) -> bool:
    """A points file has ``points68``, or ``points`` naming feature points (a parameters file
    has a ``points`` section too: the consistency options)."""
    if "points68" in data:
        return True
    pts = data.get("points")
    if isinstance(pts, list):
        return True
    return isinstance(pts, dict) and (not pts or any(k in POINT_SPECS for k in pts))


def parse_json_upload(text: str) -> tuple[str, Any]:
    """Read an uploaded JSON file as parameters or as points.

    Returns
    -------
    ("params", Params) or ("points", FeaturePoints)

    Raises
    ------
    InvalidParamsError
        Not JSON, or neither a parameters file nor a points file.
    """
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InvalidParamsError(f"the file is not valid JSON ({exc.msg} at line {exc.lineno}); "
                                 "upload a file exported from the workbench or the CLI") from None
    if isinstance(data, list) or (isinstance(data, dict) and _is_points_file(data)):
        return "points", FeaturePoints.from_json(text)
    if isinstance(data, dict) and "params" in data and isinstance(data["params"], dict) \
            and not set(data) & {"skin", "cleanup", "face"}:
        data = data["params"]
    if isinstance(data, dict):
        return "params", Params.from_dict(data)
    raise InvalidParamsError("a JSON upload must be a parameters object or a points file")


# --- pictures --------------------------------------------------------------------------------
def fit_width(rgb: np.ndarray, max_side: int) -> np.ndarray:
    """Downscale (area averaging) so that the longer side is at most ``max_side``; never up."""
    h, w = rgb.shape[:2]
    s = max(h, w)
    if s <= max_side:
        return rgb
    f = max_side / s
    return cv2.resize(rgb, (max(1, round(w * f)), max(1, round(h * f))),
                      interpolation=cv2.INTER_AREA)


def draw_search_band(rgb: np.ndarray, face: Any, fraction: float, *, lower: bool = False,
                     color=(0, 220, 255)) -> np.ndarray:
    """Tint the band of the face box where a feature is searched: the upper ``fraction`` of
    the face (eyes and brows), or with ``lower`` the lower ``fraction`` (mouth)."""
    x0, y0, x1, y1 = (int(v) for v in face.bbox)
    top = float(face.top)
    length = float(face.bottom) - top
    if lower:
        r0, r1 = round(top + (1 - fraction) * length), round(face.bottom)
    else:
        r0, r1 = round(top), round(top + fraction * length)
    mask = np.zeros(rgb.shape[:2], bool)
    mask[max(0, r0):max(0, r1), max(0, x0):max(0, x1)] = True
    return draw.overlay(rgb, mask, color, 0.25, dim_outside=0.35)


def tint_box(rgb: np.ndarray, box: tuple[float, float, float, float],
             color=(0, 220, 255)) -> np.ndarray:
    """Tint the box ``(x0, y0, x1, y1)`` and darken the rest (a search band)."""
    x0, y0, x1, y1 = (int(round(float(v))) for v in box)
    mask = np.zeros(rgb.shape[:2], bool)
    mask[max(0, y0):max(0, y1), max(0, x0):max(0, x1)] = True
    return draw.overlay(rgb, mask, color, 0.25, dim_outside=0.35)


def abs_diff(before: np.ndarray, after: np.ndarray) -> np.ndarray:
    """The largest channel difference of two RGB uint8 images, uint8 (H, W) (OpenCV: a few
    ms on a 1280 px photo, where numpy's max over the channel axis takes tens)."""
    d = cv2.absdiff(np.ascontiguousarray(before), np.ascontiguousarray(after))
    r, g, b = cv2.split(d)
    return cv2.max(cv2.max(r, g), b)


def diff_stats(before: np.ndarray, after: np.ndarray) -> tuple[int, int, tuple | None]:
    """How two RGB uint8 images of one size differ: ``(pixels changed, largest channel
    difference, box)``, ``box`` the ``(x0, y0, x1, y1)`` around every changed pixel (None when
    identical).

    The same numbers as ``count_nonzero`` and ``max`` of :func:`abs_diff`, but the per-pixel
    maximum is taken only inside the box (a warp changes a few organs, not the photo).
    """
    box = draw.changed_box(before, after)
    if box is None:
        return 0, 0, None
    x0, y0, x1, y1 = box
    m = abs_diff(before[y0:y1, x0:x1], after[y0:y1, x0:x1])
    return int(cv2.countNonZero(m)), int(m.max()), (x0, y0, x1, y1)


def _clip_box(box, shape) -> tuple[int, int, int, int] | None:
    h, w = shape[:2]
    x0, y0, x1, y1 = max(0, int(box[0])), max(0, int(box[1])), min(w, int(box[2])), \
        min(h, int(box[3]))
    return (x0, y0, x1, y1) if x1 > x0 and y1 > y0 else None


#: Longest side of the pictures sent to the browser (the analysis keeps full size);
#: ``ui.DISPLAY_SIDE`` is this.
DISPLAY_SIDE: int = 720


def encode_for_screen(img: np.ndarray, *, side: int = DISPLAY_SIDE) -> tuple[bytes, str]:
    """A picture as the pages send it, ``(bytes, format)``: downscaled to ``side``, JPEG for
    photos, PNG for masks and flat pictures (every sampled pixel 0 or 255 in each channel),
    at the quality ``st.image`` gives an array (100)."""
    arr = np.asarray(img)
    if arr.dtype == bool:  # one grey channel: a third of the bytes of an RGB mask
        arr = arr.view(np.uint8) * np.uint8(255)
    flat = arr.ndim == 2 or (arr.ndim == 3 and bool(np.all(arr[::16, ::16] % 255 == 0)))
    fmt = "PNG" if flat else "JPEG"
    return encode_image(fit_width(arr, side), fmt), fmt


def encode_image(arr: np.ndarray, fmt: str = "JPEG", *, quality: int = 100) -> bytes:
    """An RGB (or gray) uint8 picture encoded as ``st.image`` encodes an array (quality 100),
    so that a page can cache the bytes of a picture that did not change instead of having
    Streamlit encode it again on every rerun.

    JPEG goes through OpenCV (the same libjpeg settings as Pillow's quality 100: the same
    bytes, a little faster), PNG through OpenCV at zlib level 1 (the same pixels; a mask of
    a screen-sized picture in about a millisecond, where Pillow's default level takes ten).
    """
    a = np.ascontiguousarray(arr, dtype=np.uint8)
    if fmt.upper() in ("JPEG", "JPG"):
        ok, enc = cv2.imencode(".jpg", a if a.ndim == 2 else cv2.cvtColor(a, cv2.COLOR_RGB2BGR),
                               [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
        if not ok:  # pragma: no cover - cv2 encodes any uint8 image
            raise InvalidImageError("could not encode a JPEG")
        return enc.tobytes()
    if fmt.upper() == "PNG":  # OpenCV's zlib at level 1: lossless, several times faster
        ok, enc = cv2.imencode(".png", a if a.ndim == 2 else cv2.cvtColor(a, cv2.COLOR_RGB2BGR),
                               [cv2.IMWRITE_PNG_COMPRESSION, 1])
        if not ok:  # pragma: no cover - cv2 encodes any uint8 image
            raise InvalidImageError("could not encode a PNG")
        return enc.tobytes()
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(a).save(buf, format=fmt, quality=100)
    return buf.getvalue()


# --- the r-g plane (Skin page) ---------------------------------------------------------------
def rg_sample(rgb: np.ndarray, region: np.ndarray | None = None, *, n: int = 4000,
              seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A reproducible random sample of pixels as normalised ``(r, g)`` and their colours.

    Parameters
    ----------
    rgb : uint8 (H, W, 3)
    region : bool (H, W), optional
        Sample only here (e.g. the face box); everywhere by default.
    n : int
        At most this many pixels.

    Returns
    -------
    r, g : float32 (k,)
        ``R/(R+G+B)`` and ``G/(R+G+B)`` (Eq. 1); black pixels are left out.
    colors : uint8 (k, 3)
    """
    flat = rgb.reshape(-1, 3)
    idx = np.flatnonzero(region.reshape(-1)) if region is not None else np.arange(len(flat))
    s = flat[idx].astype(np.int32).sum(axis=1)
    idx = idx[s > 0]
    if idx.size > n:
        idx = np.sort(np.random.default_rng(seed).choice(idx, size=n, replace=False))
    px = flat[idx]
    tot = px.astype(np.float32).sum(axis=1)
    return px[:, 0] / tot, px[:, 1] / tot, px


def polyline_quadratic(coeffs: tuple[float, float, float], r: np.ndarray) -> np.ndarray:
    """``g = a r^2 + b r + c`` for drawing a locus bound (Eq. 2 and Eq. 8)."""
    a, b, c = coeffs
    return (a * r + b) * r + c


def white_circle(center: tuple[float, float], radius: float,
                 n: int = 100) -> tuple[np.ndarray, np.ndarray]:
    """Points of the circle of Eq. 3 in the r-g plane."""
    t = np.linspace(0, 2 * np.pi, n)
    return center[0] + radius * np.cos(t), center[1] + radius * np.sin(t)


@dataclasses.dataclass(frozen=True)
class Cloud:
    """The r-g scatter's dots drawn as one picture (:func:`rg_cloud`): ``png`` covers
    ``x_range`` x ``y_range`` of the r-g plane (row 0 at ``y_range[1]``), transparent where
    no dot is."""

    png: bytes
    x_range: tuple[float, float]
    y_range: tuple[float, float]
    shape: tuple[int, int]            # (height, width) in pixels
    count: int                        # dots drawn

    def data_uri(self) -> str:
        import base64

        return "data:image/png;base64," + base64.b64encode(self.png).decode("ascii")


def rg_cloud(r: np.ndarray, g: np.ndarray, colors: np.ndarray, *,
             x_range: tuple[float, float] = (0.2, 0.75),
             y_range: tuple[float, float] = (0.15, 0.45),
             px_per_unit: float = 2800.0, dot: float = 10.0,
             max_pixels: int = 1_000_000) -> Cloud:
    """The dots of the r-g scatter (``rg_sample``'s ``r, g, colors``) as one RGBA PNG, for a
    plotly figure's background image (``layout.images`` in data coordinates) instead of a
    5000-point WebGL trace: the browser decodes one picture once instead of drawing 5000
    markers on every rerun (with no GPU, as on a lab machine's software WebGL, that was
    about 0.8 s of a browser's CPU per slider move on the Skin page).

    Each dot is a disc of ``dot`` pixels across (at ``px_per_unit`` pixels per unit of r and
    g) in the pixel's own colour, drawn in the sample's order (a later dot over an earlier
    one, as plotly draws them). The picture covers the dots' extent (``x_range`` x
    ``y_range`` when there are none), within [0, 1]; a picture that would pass
    ``max_pixels`` (the whole plane of a photo with black and white in it) is drawn at a
    coarser scale, the dots as large in the plane. The default scale is about twice what the
    Skin page's 520 px high figure draws: sharp on a high-density screen, smoothed by the
    browser on others.

    Raises
    ------
    InvalidParamsError
        ``r``, ``g`` and ``colors`` of different lengths, an empty or reversed range, or a
        scale or dot size that is not a positive number.
    """
    r = np.asarray(r, np.float64).reshape(-1)
    g = np.asarray(g, np.float64).reshape(-1)
    c = np.asarray(colors)
    if c.ndim != 2 or c.shape[1] != 3 or not (len(r) == len(g) == len(c)):
        raise InvalidParamsError(f"rg_cloud: r, g and colors must have one entry per dot "
                                 f"(got {len(r)}, {len(g)} and an array of {c.shape})")
    for name, (lo, hi) in (("x_range", x_range), ("y_range", y_range)):
        if not (np.isfinite(lo) and np.isfinite(hi) and 0.0 <= lo < hi <= 1.0):
            raise InvalidParamsError(f"rg_cloud: {name} must be (low, high) with "
                                     f"0 <= low < high <= 1 (got {(lo, hi)})")
    if not (np.isfinite(px_per_unit) and px_per_unit > 0 and np.isfinite(dot) and dot > 0
            and max_pixels >= 1):
        raise InvalidParamsError(f"rg_cloud: px_per_unit, dot and max_pixels must be positive "
                                 f"(got {px_per_unit}, {dot}, {max_pixels})")
    ok = np.isfinite(r) & np.isfinite(g)
    r, g, c = r[ok], g[ok], c[ok].astype(np.uint8)
    x0, x1 = float(x_range[0]), float(x_range[1])
    y0, y1 = float(y_range[0]), float(y_range[1])
    if len(r):
        pad = dot / 2 / px_per_unit
        x0, x1 = max(0.0, r.min() - pad), min(1.0, r.max() + pad)
        y0, y1 = max(0.0, g.min() - pad), min(1.0, g.max() + pad)
        area = (x1 - x0) * (y1 - y0) * px_per_unit ** 2
        if area > max_pixels:                  # coarser, the dots as large in the plane
            f = float(np.sqrt(max_pixels / area))
            px_per_unit, dot = px_per_unit * f, max(1.0, dot * f)
    w = max(1, int(np.ceil((x1 - x0) * px_per_unit)))
    h = max(1, int(np.ceil((y1 - y0) * px_per_unit)))
    # the range the picture covers exactly (whole pixels)
    x1, y0 = x0 + w / px_per_unit, y1 - h / px_per_unit
    out = np.zeros((h, w, 4), np.uint8)
    if len(r):
        cx = (r - x0) * px_per_unit            # dot centres in pixels (x right, y down)
        cy = (y1 - g) * px_per_unit
        rad = dot / 2
        k = int(np.ceil(rad))
        # every pixel of the disc's box, offset by offset; within the disc (pixel centres)
        # the pixel takes the dot's colour; the dots in order, so that a later one wins
        ix, iy = np.floor(cx).astype(np.int64), np.floor(cy).astype(np.int64)
        offs = [(dx, dy) for dy in range(-k, k + 1) for dx in range(-k, k + 1)]
        rows, cols, who = [], [], []
        for dx, dy in offs:
            px, py = ix + dx, iy + dy
            inside = ((px + 0.5 - cx) ** 2 + (py + 0.5 - cy) ** 2 <= rad * rad) & \
                (px >= 0) & (px < w) & (py >= 0) & (py < h)
            sel = np.flatnonzero(inside)
            rows.append(py[sel])
            cols.append(px[sel])
            who.append(sel)
        rows_a, cols_a, who_a = np.concatenate(rows), np.concatenate(cols), np.concatenate(who)
        # the last dot on each pixel: sort by dot index, keep the last write per pixel
        order = np.argsort(who_a, kind="stable")
        flat = (rows_a * w + cols_a)[order]
        last = order[len(order) - 1 - np.unique(flat[::-1], return_index=True)[1]]
        out[rows_a[last], cols_a[last], :3] = c[who_a[last]]
        out[rows_a[last], cols_a[last], 3] = 255
    ok_, enc = cv2.imencode(".png", cv2.cvtColor(out, cv2.COLOR_RGBA2BGRA),
                            [cv2.IMWRITE_PNG_COMPRESSION, 3])
    if not ok_:  # pragma: no cover - cv2 encodes any uint8 image
        raise InvalidImageError("could not encode a PNG")
    return Cloud(enc.tobytes(), (x0, x1), (y0, y1), (h, w), int(len(r)))


# --- choosing a face -------------------------------------------------------------------------
def face_candidates(components: Iterable[Mapping[str, Any]], image_shape: tuple[int, ...], *,
                    min_fraction: float = 0.004, limit: int = 6) -> list[dict[str, Any]]:
    """The components big enough to be a face, largest first (from ``info["components"]``)."""
    h, w = image_shape[:2]
    out = []
    for c in components:
        if float(c.get("area", 0)) >= min_fraction * h * w:
            out.append(dict(c))
    out.sort(key=lambda c: -float(c["area"]))
    return out[:limit]


def crop_box(bbox: tuple[int, int, int, int], image_shape: tuple[int, ...], *,
             margin: float = 0.35) -> tuple[int, int, int, int]:
    """A bbox ``(x0, y0, x1, y1)`` grown by ``margin`` of its size and clipped to the image."""
    h, w = image_shape[:2]
    x0, y0, x1, y1 = (float(v) for v in bbox)
    mx, my = margin * (x1 - x0), margin * (y1 - y0)
    return (max(0, int(x0 - mx)), max(0, int(y0 - my)),
            min(w, int(np.ceil(x1 + mx))), min(h, int(np.ceil(y1 + my))))


# --- points and displacements ----------------------------------------------------------------
def apply_point_edits(points: FeaturePoints, edited) -> FeaturePoints:
    """The points with the rows of an edited table (``name``, ``x``, ``y``) applied.

    Only rows whose coordinates changed are updated, and those become ``source="manual"``.

    Raises
    ------
    InvalidParamsError
        A coordinate that is not a finite number.
    """
    updates = point_edits(points, edited)
    if not updates:
        return points
    return points.with_points(updates, source="manual", rule=MANUAL_RULE)


#: The rule recorded for a point placed by hand (``PointMeta.rule``, the trace).
MANUAL_RULE = "placed by hand in the workbench"


def point_edits(points: FeaturePoints, edited) -> dict[str, tuple[float, float]]:
    """``{name: (x, y)}`` of the rows of an edited table whose coordinates changed.

    Raises
    ------
    InvalidParamsError
        A coordinate that is not a finite number.
    """
    updates = {}
    for row in edited.to_dict("records"):
        name = str(row["name"])
        if name not in points:
            continue
        try:
            x, y = float(row["x"]), float(row["y"])
        except (TypeError, ValueError):
            raise InvalidParamsError(f"{name}: x and y must be numbers") from None
        if not (np.isfinite(x) and np.isfinite(y)):
            raise InvalidParamsError(f"{name}: x and y must be finite numbers")
        ox, oy = points[name]
        if abs(x - ox) > 1e-6 or abs(y - oy) > 1e-6:
            updates[name] = (x, y)
    return updates


def merge_manual(points: FeaturePoints,
                 manual: Mapping[str, tuple[float, float]]) -> FeaturePoints:
    """``points`` (detected or loaded) with the points placed by hand on top.

    The hand-placed points get ``source="manual"`` (and :data:`MANUAL_RULE`); they are kept
    whatever the analysis finds, so that a threshold moved later does not undo them. When a
    located point was moved, the Table 1 correction points are worked out again from the
    result (except those placed by hand themselves), so the organ's surroundings follow.
    """
    if not manual:
        return points
    from facegen.points import correction_points

    fixed = {n: (float(x), float(y)) for n, (x, y) in manual.items() if n in POINT_SPECS}
    out = points.with_points(fixed, source="manual", rule=MANUAL_RULE)
    if any(not POINT_SPECS[n].correction for n in fixed):
        try:
            corr = correction_points(out)
        except Exception:
            corr = {}
        corr = {n: p for n, p in corr.items() if n not in fixed}
        if corr:
            out = out.with_points(corr, source="correction", rule="Table 1")
    return out


def manual_trace(manual: Mapping[str, tuple[float, float]],
                 before: Mapping[str, tuple[float, float]]) -> list[dict[str, Any]]:
    """Trace rows (the columns of the pages' rule-trace tables) for the points placed by
    hand: where each one is now and where the analysis had put it."""
    rows = []
    for n, (x, y) in manual.items():
        b = before.get(n)
        rows.append({"point": n, "rule": "by hand", "action": "placed",
                     "x, y": f"{x:.1f}, {y:.1f}",
                     "before": "" if b is None else f"{b[0]:.1f}, {b[1]:.1f}",
                     "note": "source manual: kept when thresholds change"})
    return rows


def click_to_image(click: Mapping[str, Any] | None, view: View) -> tuple[float, float] | None:
    """Where a click on a shown view is in the full image, ``(x, y)`` (pixel centres at
    integer coordinates, as the points are).

    ``click`` is what ``streamlit_image_coordinates`` returns: the click's ``x``, ``y`` in CSS
    pixels of the picture as drawn, and the ``width``, ``height`` it was drawn at (the column
    may scale it). A click anywhere inside CSS pixel ``u`` is taken at its centre ``u + 0.5``;
    one CSS pixel is ``(x1 - x0) / width`` image pixels, so zooming in (a smaller box) makes
    the placement finer than one image pixel.
    """
    if not click or "x" not in click or "width" not in click:
        return None
    w, h = float(click["width"]), float(click["height"])
    if w <= 0 or h <= 0:
        return None
    x0, y0, x1, y1 = view.box
    u = min(max(float(click["x"]) + 0.5, 0.0), w)
    v = min(max(float(click["y"]) + 0.5, 0.0), h)
    return (x0 + u * (x1 - x0) / w - 0.5, y0 + v * (y1 - y0) / h - 0.5)


def drag_to_box(drag: Mapping[str, Any] | None, view: View, *,
                min_side: float = 8.0) -> tuple[float, float, float, float] | None:
    """The box ``(x0, y0, x1, y1)`` (full-image pixel edges) of a drag on a shown view, as
    ``streamlit_image_coordinates(click_and_drag=True)`` reports it (``x1, y1`` where the
    button went down, ``x2, y2`` where it came up, in CSS pixels of the picture as drawn);
    None when it is smaller than ``min_side`` image pixels (a click, not a box)."""
    if not drag or "x1" not in drag or "width" not in drag:
        return None
    w, h = float(drag["width"]), float(drag["height"])
    if w <= 0 or h <= 0:
        return None
    x0, y0, x1, y1 = view.box
    fx, fy = (x1 - x0) / w, (y1 - y0) / h
    xs = sorted(min(max(float(drag[k]), 0.0), w) for k in ("x1", "x2"))
    ys = sorted(min(max(float(drag[k]), 0.0), h) for k in ("y1", "y2"))
    box = (x0 + xs[0] * fx, y0 + ys[0] * fy, x0 + xs[1] * fx, y0 + ys[1] * fy)
    if box[2] - box[0] < min_side or box[3] - box[1] < min_side:
        return None
    return box


def face_at(faces: Iterable[Any], xy: tuple[float, float]) -> int | None:
    """The index of the smallest candidate face whose box holds ``xy`` (a click on it)."""
    hits = [(float((f.box[2] - f.box[0]) * (f.box[3] - f.box[1])), i)
            for i, f in enumerate(faces)
            if f.box[0] <= xy[0] < f.box[2] and f.box[1] <= xy[1] < f.box[3]]
    return min(hits)[1] if hits else None


def draw_face_boxes(img: np.ndarray, view: View, boxes: Iterable[tuple[float, ...]], *,
                    chosen: int | None = None, extra: tuple[float, ...] | None = None,
                    indices: Iterable[int] | None = None) -> np.ndarray:
    """Numbered candidate boxes (full-image coordinates) over an already rendered ``view``:
    the chosen one yellow and thick, the others cyan; ``extra`` (a box of the user's) in
    magenta. ``indices``: each box's candidate index (its number is the index + 1; default
    its place in ``boxes``), which ``chosen`` refers to. Drawn with ``facegen.draw``."""
    out = img
    t = max(2, round(max(out.shape[:2]) / 300))
    boxes = list(boxes)
    idx = list(range(len(boxes))) if indices is None else [int(i) for i in indices]
    items = list(zip(idx, boxes, strict=True))
    if extra is not None:
        items.append((-1, extra))
    for i, b in sorted(items, key=lambda ib: ib[0] == chosen):
        p0 = view.to_view(b[:2]).round().astype(int)
        p1 = view.to_view(b[2:4]).round().astype(int)
        c = (255, 220, 0) if i == chosen else ((255, 0, 200) if i == -1 else (0, 220, 255))
        # the box's last pixel is p1 itself (draw_box's ends are exclusive)
        out = draw.draw_box(out, (*p0, p1[0] + 1, p1[1] + 1), c,
                            thickness=t if i != chosen else t + 1, outline=True)
        if i >= 0:
            out = draw.draw_text(out, (int(p0[0]) + 4, int(p0[1]) + 22), str(i + 1), c,
                                 scale=0.7, thickness=2, outline=True)
    return out if out is not img else draw.as_picture(img).copy()


def zoom_view(base: View, center: tuple[float, float] | None, zoom: float,
              image_shape: tuple[int, ...], *, side: int = DISPLAY_SIDE) -> View:
    """``base`` zoomed in ``zoom`` times around ``center`` (kept inside the image), shown at
    ``side`` px on its longer side; ``base`` itself at zoom 1 or without a centre."""
    if zoom <= 1 or center is None:
        return base
    h, w = image_shape[:2]
    x0, y0, x1, y1 = base.box
    bw = max(8, round((x1 - x0) / zoom))
    bh = max(8, round((y1 - y0) / zoom))
    bw, bh = min(bw, w), min(bh, h)
    cx, cy = float(center[0]) + 0.5, float(center[1]) + 0.5
    nx0 = int(min(max(round(cx - bw / 2), 0), w - bw))
    ny0 = int(min(max(round(cy - bh / 2), 0), h - bh))
    return View((nx0, ny0, nx0 + bw, ny0 + bh), side / max(bw, bh))


def nonzero_displacements(values: Mapping[str, tuple[float, float]]) -> dict[str, tuple]:
    """Only the points that actually move, as ``{name: (dx, dy)}`` floats."""
    return {n: (float(dx), float(dy)) for n, (dx, dy) in values.items() if dx or dy}


def displacement_range(points: FeaturePoints, *, fraction: float = 0.12) -> int:
    """The dx/dy slider range in pixels: ``fraction`` of the distance between the outer eye
    corners (or of the points' extent), at least 5 px."""
    try:
        d = float(np.hypot(*(points.xy("eye_l_outer") - points.xy("eye_r_outer"))))
    except KeyError:
        arr = points.array() if len(points) else np.zeros((1, 2))
        d = float(np.ptp(arr[:, 0])) if len(arr) > 1 else 100.0
    return max(5, round(fraction * d * 2))


# --- exports ---------------------------------------------------------------------------------
def gif_bytes(frames: list[np.ndarray], *, duration: float = 0.12, loop: int = 0) -> bytes:
    """An animated GIF of RGB uint8 frames, played forth and back (the encoder of
    ``facegen animate``)."""
    from facegen.tools.animate import encode

    return encode(frames, ".gif", duration=duration, loop=loop)


def _png(arr: np.ndarray) -> bytes:
    ok, enc = cv2.imencode(".png", arr if arr.ndim == 2 else cv2.cvtColor(arr, cv2.COLOR_RGB2BGR))
    if not ok:  # pragma: no cover - cv2 encodes any uint8 image
        raise InvalidImageError("could not encode a PNG")
    return enc.tobytes()


def map_to_png_array(m: np.ndarray) -> np.ndarray:
    """An intermediate map as an 8-bit picture: bool -> 0/255, labels -> colours, float ->
    heat map, uint8 RGB as it is."""
    a = np.asarray(m)
    if a.dtype == bool:
        return (a * np.uint8(255)).astype(np.uint8)
    if a.ndim == 3 and a.dtype == np.uint8:
        return a
    if np.issubdtype(a.dtype, np.integer):
        return draw.labels_picture(a)
    return draw.heat_picture(a)


def maps_zip(maps: Mapping[str, np.ndarray], extra: Mapping[str, bytes] | None = None) -> bytes:
    """A zip of every 2-D map as PNG plus its raw values as ``.npy``, and ``extra`` files."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        for name, m in maps.items():
            a = np.asarray(m)
            if a.ndim not in (2, 3):
                continue
            z.writestr(f"maps/{name}.png", _png(map_to_png_array(a)))
            npy = io.BytesIO()
            np.save(npy, a, allow_pickle=False)
            z.writestr(f"raw/{name}.npy", npy.getvalue())
        for name, data in (extra or {}).items():
            z.writestr(name, data)
    return buf.getvalue()


def dataclass_rows(obj: Any) -> list[dict[str, Any]]:
    """``[{"parameter": name, "value": value}]`` of a dataclass, for a small table."""
    return [{"parameter": f.name, "value": str(getattr(obj, f.name))}
            for f in dataclasses.fields(obj)]


# --- zoom and meshes -------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class View:
    """A crop ``box`` (x0, y0, x1, y1) of the image shown scaled by ``scale``: a point (x, y)
    of the image is drawn at ``((x - x0) * scale, (y - y0) * scale)``."""

    box: tuple[int, int, int, int]
    scale: float

    def to_view(self, xy) -> np.ndarray:
        p = np.asarray(xy, dtype=np.float64)
        return (p - np.array(self.box[:2], dtype=np.float64)) * self.scale


def face_view(face: Any, image_shape: tuple[int, ...], *, side: int = DISPLAY_SIDE,
              margin: float = 0.25, points_xy: np.ndarray | None = None) -> View:
    """A view around the face (its bbox, and the points if given, grown by ``margin``) whose
    longer side is ``side`` px; the whole image when no face is known."""
    h, w = image_shape[:2]
    boxes = []
    if face is not None:
        boxes.append(tuple(float(v) for v in face.bbox))
    if points_xy is not None and len(points_xy):
        p = np.asarray(points_xy, dtype=np.float64)
        boxes.append((p[:, 0].min(), p[:, 1].min(), p[:, 0].max(), p[:, 1].max()))
    if not boxes:
        box = (0, 0, w, h)
    else:
        b = np.array(boxes)
        box = crop_box((b[:, 0].min(), b[:, 1].min(), b[:, 2].max(), b[:, 3].max()),
                       image_shape, margin=margin)
    bw, bh = box[2] - box[0], box[3] - box[1]
    return View(box, side / max(bw, bh, 1))


def render_view(img: np.ndarray, view: View, *, sharp: bool = False) -> np.ndarray:
    """The crop of ``img`` (RGB, a bool mask, or a map already coloured) at the view's scale;
    ``sharp``: enlarged pixels drawn as squares (nearest neighbour) from 3x on, so that a
    point can be placed on the right pixel."""
    a = draw.as_picture(img) if img.dtype == bool else img
    x0, y0, x1, y1 = view.box
    crop = a[y0:y1, x0:x1]
    size = (max(1, round((x1 - x0) * view.scale)), max(1, round((y1 - y0) * view.scale)))
    interp = cv2.INTER_AREA if view.scale < 1 else (
        cv2.INTER_NEAREST if sharp and view.scale >= 3 else cv2.INTER_CUBIC)
    return cv2.resize(crop, size, interpolation=interp)


def draw_points_view(img: np.ndarray, view: View, points: Mapping[str, tuple[float, float]], *,
                     groups: Iterable[str] | None = None, manual: Iterable[str] = (),
                     selected: str | None = None, sharp: bool = False,
                     shown: np.ndarray | None = None) -> np.ndarray:
    """``facegen.draw.draw_points`` on the zoomed crop (crisp dots at any zoom): the points
    of ``groups`` coloured by group, correction points hollow, the ``manual`` ones (placed by
    hand) in a white square, the ``selected`` one with a crosshair and its name. A point
    (x, y) of the image (pixel centres at integers) is drawn at the centre of its enlarged
    pixel. ``shown``: the crop already rendered (e.g. cached)."""
    shown = render_view(img, view, sharp=sharp) if shown is None else shown
    x0, y0 = view.box[:2]
    moved = {n: ((p[0] - x0 + 0.5) * view.scale - 0.5, (p[1] - y0 + 0.5) * view.scale - 0.5)
             for n, p in points.items()}
    return draw.draw_points(shown, moved, groups=groups, boxed=manual, selected=selected)


def mesh_arrays(mesh: Any) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """``organ -> (xy (N, 2), triangles (T, 3))`` from what facegen gives: a dict of organ
    meshes (objects with ``.xy`` and ``.triangles``), one such mesh, or ``(T, 3, 2)`` arrays."""
    if mesh is None:
        return {}
    if isinstance(mesh, Mapping):
        out = {}
        for k, v in mesh.items():
            inner = mesh_arrays(v)
            for kk, arr in inner.items():
                out[k if len(inner) == 1 else f"{k}.{kk}"] = arr
        return out
    if hasattr(mesh, "xy") and hasattr(mesh, "triangles"):
        return {str(getattr(mesh, "organ", "mesh")): (np.asarray(mesh.xy, np.float64),
                                                      np.asarray(mesh.triangles))}
    a = np.asarray(mesh, dtype=np.float64)
    if a.ndim == 3 and a.shape[1:] == (3, 2):
        return {"mesh": (a.reshape(-1, 2), np.arange(len(a) * 3).reshape(-1, 3))}
    raise TypeError(f"cannot read a mesh from {type(mesh).__name__}")


def folded(src_xy: np.ndarray, dst_xy: np.ndarray, triangles: np.ndarray, *,
           min_area_fraction: float = WarpParams.min_area_fraction) -> np.ndarray:
    """Bool per triangle: its deformed area (with the source's orientation) is below
    ``min_area_fraction`` of the source area, i.e. it folded or collapsed: the test
    ``facegen.deformation.mesh.MeshTransform`` refuses a deformation by (pass the session's
    ``params.warp.min_area_fraction``; the areas are the library's ``signed_areas``)."""
    from facegen.deformation.mesh import signed_areas

    tri = np.asarray(triangles)
    s = signed_areas(np.asarray(src_xy, np.float64), tri)
    d = signed_areas(np.asarray(dst_xy, np.float64), tri)
    sign = np.where(s < 0, -1.0, 1.0)
    return d * sign < min_area_fraction * np.abs(s)


# --- what a later step did to a stage's points ------------------------------------------------
#: A candidate face is listed by default when its score reaches this (``FaceCandidate.score``:
#: a face the cascades saw scores 1 and above) ...
FACE_SCORE_SEEN: float = 1.0
#: ... or, when no candidate reaches it (no cascade ran, or it saw nothing), this: a skin
#: component that passed the paper's face-region test scores 0.5 and above, the others below.
FACE_SCORE_ACCEPTED: float = 0.5


def plausible_faces(faces: Iterable[Any], *, keep: int | None = None) -> tuple[list, float]:
    """The candidate faces worth offering first, and the score threshold that chose them.

    ``faces`` as ``facegen.find_faces`` gives them (best first). The threshold is
    :data:`FACE_SCORE_SEEN` when any candidate reaches it, else :data:`FACE_SCORE_ACCEPTED`;
    the best candidate is always kept (it is the one analysed by default), and so is the one
    at index ``keep`` (the face the session analyses)."""
    faces = list(faces)
    if not faces:
        return [], FACE_SCORE_ACCEPTED
    thr = FACE_SCORE_SEEN if any(f.score >= FACE_SCORE_SEEN for f in faces) else \
        FACE_SCORE_ACCEPTED
    shown = [f for i, f in enumerate(faces)
             if f.score >= thr or i == 0 or (keep is not None and i == keep)]
    return shown, thr


def eye_distance(points: Mapping[str, tuple[float, float]]) -> float | None:
    """The distance between the two eye centres (each the mean of its corners), in pixels;
    None without the four eye corners."""
    need = ("eye_r_inner", "eye_r_outer", "eye_l_inner", "eye_l_outer")
    if not all(n in points for n in need):
        return None
    r = (np.asarray(points["eye_r_inner"], float) + np.asarray(points["eye_r_outer"], float)) / 2
    left = (np.asarray(points["eye_l_inner"], float)
            + np.asarray(points["eye_l_outer"], float)) / 2
    d = float(np.hypot(*(r - left)))
    return d if d > 0 else None


def later_changes(stage_points: FeaturePoints, final_points: FeaturePoints,
                  later_trace: Iterable[Any], names: Iterable[str], *,
                  tolerance: float = 0.05) -> list[dict[str, Any]]:
    """What the steps after a stage did to the points it found: one row per point that a
    later step moved, replaced, added or dropped.

    Parameters
    ----------
    stage_points : FeaturePoints
        The points as the stage left them (``Analysis.points`` of the stage's run).
    final_points : FeaturePoints
        The points the deformation uses (the analysis to its last stage).
    later_trace : iterable of TraceStep
        The trace steps recorded after the stage (the final trace past the stage's length).
    names : iterable of str
        The points of the page.
    tolerance : float
        Moves shorter than this (px) are not changes.

    Returns
    -------
    list of dict
        ``point``, ``by`` ("<source> / <rule>" of the final point's meta, e.g. "consistency /
        face shape"), ``what`` ("moved", "added", "dropped"), ``found`` and ``final`` (x, y or
        None), ``px`` (distance), ``eye_pct`` (the distance in % of the eye distance of the
        final points; None without it), ``why`` (the note of the last later trace step of the
        point, e.g. "1.8 eye distances from the face shape fitted to 12 points that agree").
    """
    notes: dict[str, str] = {}
    for t in later_trace:
        if t.note:
            notes[t.point] = t.note
    eye = eye_distance(final_points)
    rows = []
    for n in dict.fromkeys(names):
        a = stage_points[n] if n in stage_points else None
        b = final_points[n] if n in final_points else None
        if a is None and b is None:
            continue
        if a is not None and b is not None:
            px = float(np.hypot(b[0] - a[0], b[1] - a[1]))
            if px <= tolerance:
                continue
            what = "moved"
        else:
            px = None
            what = "added" if a is None else "dropped"
        meta = final_points.meta.get(n) if b is not None else None
        by = "" if meta is None else " / ".join(v for v in (meta.source, meta.rule) if v)
        rows.append({"point": n, "by": by or "a later step", "what": what,
                     "found": None if a is None else (float(a[0]), float(a[1])),
                     "final": None if b is None else (float(b[0]), float(b[1])),
                     "px": px, "eye_pct": None if px is None or eye is None else
                     100.0 * px / eye, "why": notes.get(n, "")})
    return rows


def changes_sentence(rows: list[dict[str, Any]], stage_title: str) -> str:
    """One paragraph saying what :func:`later_changes` found, by step, largest move first."""
    if not rows:
        return ""
    by: dict[str, list[dict]] = {}
    for r in rows:
        by.setdefault(r["by"], []).append(r)
    parts = []
    for step, rs in by.items():
        rs = sorted(rs, key=lambda r: -(r["px"] or 0.0))
        items = []
        for r in rs:
            if r["what"] == "moved":
                pct = "" if r["eye_pct"] is None else f", {r['eye_pct']:.0f} % of the eye distance"
                items.append(f"{r['point']} by {r['px']:.1f} px{pct}")
            else:
                items.append(f"{r['point']} ({r['what']})")
        parts.append(f"**{step}** changed {len(rs)} point{'s' if len(rs) != 1 else ''}: "
                     + "; ".join(items))
    return (f"A later step changed what the {stage_title.lower()} stage found; the Points page, "
            "the deformation and the exports use the changed points. " + ". ".join(parts) + ".")


def draw_changes(shown: np.ndarray, view: View, rows: list[dict[str, Any]],
                 *, width: int = 1) -> np.ndarray:
    """Lines over a rendered view from where a stage found each point (a red ring) to
    where the final points have it (a yellow dot): :func:`later_changes`' rows, drawn by
    ``facegen.draw.draw_moves``."""
    def at(p):
        if p is None:
            return None
        return view.to_view([p[0] + 0.5, p[1] + 0.5]) - 0.5

    return draw.draw_moves(shown, [at(r["found"]) for r in rows],
                           [at(r["final"]) for r in rows], thickness=width,
                           radius=max(3, round(max(shown.shape[:2]) / 160)))


# --- the difference of a deformation, for a person to see its edges ------------------------------
def seam_map(before: np.ndarray, after: np.ndarray, *, gain: float = 8.0,
             changed: tuple[int, int, int, int] | None = None) -> tuple[np.ndarray, dict]:
    """``min(255, gain * |after - before|)`` in grey with the outline of the changed region
    (its support) in cyan (``facegen.draw.difference_edges``): a hard edge, where the warp
    stops abruptly, shows as a bright rim along the outline; a seamless warp fades to black
    before it.

    Returns the picture and ``{"rim": mean difference on the support's border pixels,
    "inside": mean difference inside, "rim_share": rim / inside}`` (grey levels, 0..255;
    zeros when nothing changed). A seamless warp has a rim far below its inside."""
    stats = {"rim": 0.0, "inside": 0.0, "rim_share": 0.0}
    out = draw.difference_edges(before, after, gain=gain, changed=changed)
    box = draw.changed_box(before, after) if changed is None else _clip_box(changed, out.shape)
    if box is None:
        return out, stats
    d = abs_diff(before, after)
    support = (d > 0).astype(np.uint8)
    # the support's outline: pixels of the support with a neighbour outside it
    inner = cv2.erode(support, np.ones((3, 3), np.uint8), borderType=cv2.BORDER_CONSTANT,
                      borderValue=0)
    rim = (support > 0) & (inner == 0)
    if rim.any():
        stats["rim"] = float(d[rim].mean())
    if (inner > 0).any():
        stats["inside"] = float(d[inner > 0].mean())
    stats["rim_share"] = stats["rim"] / stats["inside"] if stats["inside"] > 0 else 0.0
    return out, stats


def deformation_summary(expression: str, intensity: float, displacements: Mapping[str, Any],
                        n_changed: int, share: float | None) -> str:
    """The Expression page's one line on what was applied, never at odds with the picture:
    nothing asked (preset "none" or intensity 0, no point moved), asked but nothing changed,
    or the share of the preset's displacement applied (``GenerateResult.share``)."""
    moved = len(nonzero_displacements(displacements))
    asked = (expression != "none" and intensity > 0) or moved > 0
    name = expression.replace("_", " ")
    if not asked:
        what = "no preset" if expression == "none" else f"{name} at intensity 0"
        return (f"Nothing to apply ({what}, no point moved by hand): the result is the "
                "photo, pixel for pixel.")
    parts = []
    if expression != "none" and intensity > 0:
        pct = "" if share is None else f", {share:.0%} of its displacement applied"
        parts.append(f"{name} at intensity {intensity:.2f}{pct}")
    if moved:
        parts.append(f"{moved} point{'s' if moved != 1 else ''} moved by hand")
    text = "Applied: " + "; ".join(parts) + "."
    if not n_changed:
        text += (" No pixel changed: the displacements are below a pixel at this size, or "
                 "every moved point was limited to 0 to keep the triangles from folding.")
    return text


def params_diff(a: Params, b: Params) -> list[str]:
    """The ``stage.field`` names whose values differ between two Params (in field order)."""
    da, db = a.to_dict(), b.to_dict()
    out = []
    for stage in da:
        sa, sb = da.get(stage), db.get(stage)
        if isinstance(sa, dict) and isinstance(sb, dict):
            out += [f"{stage}.{k}" for k in sa if sa.get(k) != sb.get(k)]
        elif sa != sb:
            out.append(stage)
    return out


def stage_params(params: Params, stage: str) -> Params:
    """The Params a stage's result depends on, as a (frozen, hashable) Params: the values of
    ``stage`` and the stages before it (:data:`STAGE_DEPS`, :data:`START_DEPS`) taken from
    ``params``, ``Params()``' defaults elsewhere. Two Params that differ only in a later
    stage's values give equal (and equally hashed) results: the key of a stage in
    ``state``'s cache, and the Params the stage runs with."""
    return _stage_params(params, stage)


@functools.lru_cache(maxsize=256)
def _stage_params(params: Params, stage: str) -> Params:
    return Params().replace(**{f: getattr(params, f) for f in _cumulative_deps(stage)})


def threshold_share(m: np.ndarray, share: float, *, box: Any = None) -> np.ndarray:
    """Bool mask of the pixels of a map at or above ``share`` of its maximum, within ``box``
    ``(x0, y0, x1, y1)`` (the maximum taken there too; the whole map when None)."""
    m = np.asarray(m, dtype=np.float32)
    out = np.zeros(m.shape[:2], bool)
    h, w = m.shape[:2]
    x0, y0, x1, y1 = (0, 0, w, h) if box is None else _clip_box(box, m.shape) or (0, 0, 0, 0)
    sub = m[y0:y1, x0:x1]
    if not sub.size or not np.isfinite(sub).any():
        return out
    top = float(np.nanmax(sub))
    if top <= 0:
        return out
    out[y0:y1, x0:x1] = sub >= share * top
    return out
