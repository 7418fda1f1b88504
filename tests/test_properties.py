"""Property-based tests (hypothesis) of the public stages: load_image, analyze, generate,
Params JSON round trips and the warp.

On random inputs (images from 1x1 to a few megapixels: constant, noise, saturated, one
channel dominant, real and synthetic faces cropped, scaled, recoloured and noised; every
dtype and channel count load_image accepts; random Params inside their declared ranges;
random displacements including NaN, inf and huge values) the only outcomes allowed are a
result of the input's size or a FaceGenError subclass with a message, and no warning.

The profiles are registered in tests/conftest.py: ``ci`` (the default: a few examples per
property, derandomised) and ``long``::

    .venv/bin/python -m pytest tests/test_properties.py --hypothesis-profile=long
"""

from __future__ import annotations

import io
import math
import warnings
from functools import lru_cache

import cv2
import numpy as np
import pytest
from hypothesis import HealthCheck, given, note, settings
from hypothesis import strategies as st
from PIL import Image

import facegen
from facegen.errors import FaceGenError, InvalidImageError, InvalidParamsError, MeshError
from facegen.params import _STAGES, Params, field_specs

N = settings.default.max_examples          # the loaded profile's example count


def _fewer(k: int) -> settings:
    """The profile's settings with k times fewer examples (for the expensive properties)."""
    return settings(max_examples=max(3, N // k))


# ---------------------------------------------------------------- outcomes


def _outcome(fn, *args, **kw):
    """Run fn; return its result, or the FaceGenError it raised. Anything else, and any
    warning, fails the test (warnings are errors in this suite; caught here to say so)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            out = fn(*args, **kw)
        except FaceGenError as exc:
            msg = str(exc)
            assert msg.strip() and "\n" not in msg.strip(), f"{type(exc).__name__}: {msg!r}"
            note(f"{type(exc).__name__}: {msg}")
            out = exc
    assert not caught, [f"{w.category.__name__}: {w.message} ({w.filename}:{w.lineno})"
                        for w in caught]
    return out


# ---------------------------------------------------------------- images


PATTERNS = ("constant", "noise", "saturated", "dominant", "gradient", "blocks")


def _pattern(kind: str, h: int, w: int, c: int, rng: np.random.Generator, top: int):
    if kind == "constant":
        return np.broadcast_to(rng.integers(0, top + 1, c), (h, w, c)).copy()
    if kind == "noise":
        return rng.integers(0, top + 1, (h, w, c))
    if kind == "saturated":
        return rng.choice([0, top], size=(h, w, c))
    if kind == "dominant":
        img = rng.integers(0, max(1, top // 8), (h, w, c))
        img[..., int(rng.integers(0, c))] = top
        return img
    if kind == "gradient":
        ramp = np.linspace(0, top, max(h, w))
        g = ramp[:h, None] * 0.5 + ramp[None, :w] * 0.5
        return np.repeat(g[..., None], c, axis=2)
    cell = int(rng.integers(1, 9))
    small = rng.integers(0, top + 1, (-(-h // cell), -(-w // cell), c))
    return np.repeat(np.repeat(small, cell, 0), cell, 1)[:h, :w]


@st.composite
def raw_arrays(draw, max_side: int = 64, big: bool = True):
    """An array load_image accepts: (H, W), (H, W, 1), (H, W, 3) or (H, W, 4), uint8 or
    uint16, any of the PATTERNS; sides 1..max_side, now and then up to 2000 (a few MP)."""
    side = st.integers(1, max_side)
    if big:
        side = st.one_of(side, side, side, st.integers(max_side, 2000))
    h, w = draw(side), draw(side)
    channels = draw(st.sampled_from([None, 1, 3, 4]))
    dtype = draw(st.sampled_from([np.uint8, np.uint16]))
    kind = draw(st.sampled_from(PATTERNS))
    rng = np.random.default_rng(draw(st.integers(0, 2 ** 32 - 1)))
    top = 255 if dtype == np.uint8 else 65535
    arr = _pattern(kind, h, w, channels or 1, rng, top).astype(dtype)
    if channels is None:
        arr = arr[..., 0]
    note(f"array {arr.shape} {arr.dtype} {kind}")
    return arr


@lru_cache(maxsize=1)
def _faces() -> tuple[np.ndarray, ...]:
    from facegen.tools.synthetic import render_face

    return (facegen.default_face(), render_face(3, width=240).image,
            render_face(5, preset="hard", width=240).image)


@st.composite
def face_images(draw, max_side: int = 1200):
    """A real or synthetic face, cropped, resized (1 px up to max_side), recoloured (gain per
    channel, gamma, greyscale), noised or saturated: images that reach the later stages."""
    src = _faces()[draw(st.integers(0, len(_faces()) - 1))]
    h, w = src.shape[:2]
    x0 = draw(st.integers(0, w // 3))
    y0 = draw(st.integers(0, h // 3))
    x1 = draw(st.integers(x0 + 1, w))
    y1 = draw(st.integers(y0 + 1, h))
    img = src[y0:y1, x0:x1]
    scale = draw(st.floats(0.005, max_side / max(img.shape[:2])))
    size = (max(1, round(img.shape[1] * scale)), max(1, round(img.shape[0] * scale)))
    img = cv2.resize(img, size, interpolation=cv2.INTER_AREA if scale < 1 else cv2.INTER_LINEAR)
    img = img.reshape(size[1], size[0], 3).astype(np.float32)
    gains = np.array([draw(st.floats(0.2, 2.5)) for _ in range(3)], np.float32)
    img = img * gains
    gamma = draw(st.floats(0.3, 3.0))
    img = 255.0 * (np.clip(img, 0, 255) / 255.0) ** gamma
    noise = draw(st.sampled_from([0.0, 0.0, 5.0, 40.0]))
    if noise:
        rng = np.random.default_rng(draw(st.integers(0, 2 ** 32 - 1)))
        img = img + rng.normal(0, noise, img.shape).astype(np.float32)
    out = np.clip(np.rint(img), 0, 255).astype(np.uint8)
    if draw(st.booleans()) and draw(st.booleans()):
        out = np.repeat(cv2.cvtColor(out, cv2.COLOR_RGB2GRAY)[..., None], 3, axis=2)
    note(f"face {out.shape} gains {gains} gamma {gamma:.2f} noise {noise}")
    return np.ascontiguousarray(out)


def _encode(arr: np.ndarray, fmt: str) -> bytes:
    buf = io.BytesIO()
    if arr.ndim == 3 and arr.shape[2] == 1:
        arr = arr[..., 0]
    if arr.dtype == np.uint16:
        img = Image.fromarray(arr if arr.ndim == 2 else arr[..., 0])  # I;16 (grey only)
    elif arr.ndim == 2:
        img = Image.fromarray(arr, "L")
    else:
        img = Image.fromarray(arr)
        if fmt == "JPEG" and img.mode == "RGBA":
            img = img.convert("RGB")
    if fmt == "GIF":
        img = img.convert("P")
    img.save(buf, format=fmt)
    return buf.getvalue()


# ---------------------------------------------------------------- load_image


@given(raw_arrays())
def test_load_image_array(arr):
    out = _outcome(facegen.load_image, arr)
    assert not isinstance(out, FaceGenError), out      # every array here is accepted
    assert out.dtype == np.uint8 and out.shape == arr.shape[:2] + (3,)
    if arr.ndim == 2 or arr.shape[2] == 1:
        assert (out[..., 0] == out[..., 1]).all() and (out[..., 1] == out[..., 2]).all()


@given(raw_arrays(max_side=48, big=False), st.sampled_from(["PNG", "JPEG", "BMP", "TIFF", "GIF"]))
def test_load_image_encoded(arr, fmt):
    if fmt in ("JPEG", "BMP", "GIF") and arr.dtype == np.uint16:
        arr = (arr // 257).astype(np.uint8)
    if arr.ndim == 3 and arr.shape[2] == 1:
        arr = arr[..., 0]
    out = _outcome(facegen.load_image, _encode(arr, fmt))
    assert not isinstance(out, FaceGenError), out
    assert out.dtype == np.uint8 and out.shape == arr.shape[:2] + (3,)


@given(st.one_of(
    st.binary(max_size=256),
    st.builds(lambda a, n: _encode(a, "PNG")[:n], raw_arrays(max_side=16, big=False),
              st.integers(0, 60)),
    st.sampled_from([np.float32, np.float64, np.int16, np.int32, np.bool_, np.int8]).map(
        lambda t: np.zeros((4, 5, 3), t)),
    st.tuples(st.integers(0, 3), st.integers(0, 3), st.sampled_from([0, 2, 5])).map(
        lambda s: np.zeros(s, np.uint8)),
))
def test_load_image_rejects_what_it_cannot_read(source):
    out = _outcome(facegen.load_image, source)
    if isinstance(out, np.ndarray):          # a few random bytes may still be a tiny image
        assert out.dtype == np.uint8 and out.ndim == 3 and out.shape[2] == 3
    else:
        assert isinstance(out, InvalidImageError)


# ---------------------------------------------------------------- analyze


def _check_analysis(a, img):
    if isinstance(a, FaceGenError):
        return
    assert a.image.shape == img.shape
    work = getattr(a, "work_image", a.image)
    for name, m in a.maps.items():
        assert m.shape[:2] == work.shape[:2], name
    h, w = img.shape[:2]
    for name in a.points:
        x, y = a.points[name]
        assert math.isfinite(x) and math.isfinite(y), name


@_fewer(2)
@given(raw_arrays(max_side=96))
def test_analyze_random_images(arr):
    img = facegen.load_image(arr)
    _check_analysis(_outcome(facegen.analyze, img), img)


@_fewer(2)
@given(face_images(), st.sampled_from(sorted(facegen.MODES)), st.booleans())
def test_analyze_faces(img, mode, partial):
    a = _outcome(facegen.analyze, img, facegen.params_for_mode(mode), partial=partial)
    _check_analysis(a, img)


# ---------------------------------------------------------------- Params


def _value(spec, draw):
    k = spec.kind
    if k == "bool":
        return draw(st.booleans())
    if k == "choice":
        return draw(st.sampled_from(spec.choices))
    if k == "int":
        return draw(st.integers(spec.lo, spec.hi))
    if k == "float":
        hi = 1e6 if spec.hi == math.inf else spec.hi
        finite = st.floats(spec.lo, hi, allow_nan=False)
        return draw(st.one_of(finite, st.just(math.inf)) if spec.hi == math.inf else finite)
    if k == "range":
        a, b = sorted(draw(st.lists(st.floats(spec.lo, spec.hi, allow_nan=False), min_size=2,
                                    max_size=2, unique=True)))
        return (a, b)

    def fill(d, lo, hi):
        return tuple(fill(x, lo[i] if isinstance(lo, tuple) else lo,
                          hi[i] if isinstance(hi, tuple) else hi) if isinstance(x, tuple) else
                     draw(st.floats(lo[i] if isinstance(lo, tuple) else lo,
                                    hi[i] if isinstance(hi, tuple) else hi, allow_nan=False))
                     for i, x in enumerate(d))
    return fill(spec.default, spec.lo, spec.hi)


@st.composite
def random_params(draw, base=Params, share: float = 1.0):
    """Params with (each with probability ``share``) fields drawn inside their ranges."""
    data = {}
    for stage, fields in field_specs().items():
        values = {}
        for name, spec in fields.items():
            if share >= 1.0 or draw(st.floats(0, 1)) < share:
                values[name] = _value(spec, draw)
        for lo_name, hi_name in _STAGES[stage]._ordered:
            if lo_name in values or hi_name in values:
                cur = getattr(getattr(base(), stage), lo_name), getattr(getattr(base(), stage),
                                                                        hi_name)
                pair = sorted([values.get(lo_name, cur[0]), values.get(hi_name, cur[1])])
                values[lo_name], values[hi_name] = pair
        if values:
            data[stage] = values
    p = base().replace(**data)
    note(f"params {data}")
    return p


@given(random_params())
def test_params_json_round_trip(p):
    text = p.to_json()
    q = Params.from_json(text)
    assert q == p and hash(q) == hash(p)
    assert Params.from_dict(p.to_dict()) == p
    for stage in _STAGES:
        assert getattr(Params().replace(**{stage: getattr(p, stage)}), stage) == getattr(p, stage)


@_fewer(2)
@given(random_params(share=0.15), st.sampled_from(sorted(facegen.MODES)))
def test_analyze_and_generate_with_random_params(p, mode):
    """A few fields at a time moved anywhere inside their ranges, from each mode."""
    base = facegen.params_for_mode(mode)
    p = base.replace(**{s: {f: getattr(getattr(p, s), f) for f in field_specs()[s]
                            if getattr(getattr(p, s), f) != getattr(getattr(Params(), s), f)}
                        for s in _STAGES})
    img = _faces()[0]
    a = _outcome(facegen.analyze, img, p)
    _check_analysis(a, img)
    if not isinstance(a, FaceGenError):
        r = _outcome(facegen.generate, img, a.points, expression="happy", params=p)
        if not isinstance(r, FaceGenError):
            assert r.image.shape == img.shape and r.image.dtype == np.uint8


# ---------------------------------------------------------------- generate and the warp


@lru_cache(maxsize=1)
def _astronaut_points():
    return facegen.analyze(facegen.default_face()).points


NUMBERS = st.one_of(st.floats(-30, 30), st.floats(allow_nan=True, allow_infinity=True),
                    st.sampled_from([math.nan, math.inf, -math.inf, 1e300, -1e12, 0.0]))


@st.composite
def displacements(draw):
    names = sorted(_astronaut_points())
    chosen = draw(st.lists(st.sampled_from(names), max_size=6, unique=True))
    return {n: (draw(NUMBERS), draw(NUMBERS)) for n in chosen}


@_fewer(2)
@given(displacements(), st.sampled_from([None, *sorted(facegen.EXPRESSIONS)]),
       st.one_of(st.floats(-2, 2), NUMBERS), st.booleans(),
       st.sampled_from(["triangles", "smooth"]), st.floats(0.02, 3.0))
def test_generate_random_displacements(disp, expression, intensity, clamp, mode, scale):
    """The astronaut's points on the astronaut rescaled (0.02x-3x), any expression, any
    intensity, any displacement: the image of the input's size, or a FaceGenError."""
    src = facegen.default_face()
    h, w = max(1, round(512 * scale)), max(1, round(512 * scale))
    img = cv2.resize(src, (w, h), interpolation=cv2.INTER_AREA if scale < 1 else
                     cv2.INTER_LINEAR).reshape(h, w, 3)
    pts = {n: (x * w / 512, y * h / 512) for n, (x, y) in _astronaut_points().items()}
    disp = {n: (dx * w / 512, dy * h / 512) for n, (dx, dy) in disp.items()}
    p = Params().replace(warp={"clamp": clamp, "mode": mode})
    r = _outcome(facegen.generate, img, pts, expression=expression, intensity=intensity,
                 displacements=disp, params=p)
    if not isinstance(r, FaceGenError):
        assert r.image.shape == img.shape and r.image.dtype == np.uint8
    elif not all(math.isfinite(v) for d in disp.values() for v in d) or not (
            math.isfinite(intensity)):
        assert isinstance(r, FaceGenError)


@given(st.integers(1, 40), st.integers(1, 40), st.sampled_from([None, 1, 3, 4]),
       st.lists(st.tuples(NUMBERS, NUMBERS), min_size=0, max_size=64),
       st.sampled_from(["bicubic", "bilinear"]), st.floats(-2, 0),
       st.sampled_from(["auto", "numpy", "numba"]))
def test_sample_any_positions(h, w, c, xy, kernel, a, backend):
    """Eq. 12 at any positions (NaN, inf and huge included: the border is replicated)."""
    rng = np.random.default_rng(h * 41 + w)
    img = rng.integers(0, 256, (h, w) if c is None else (h, w, c), dtype=np.uint8)
    x = np.array([p[0] for p in xy], np.float64)
    y = np.array([p[1] for p in xy], np.float64)
    out = _outcome(facegen.deformation.warp.sample, img, x, y, kernel=kernel, a=a, backend=backend)
    if np.isnan(x).any() or np.isnan(y).any():
        assert isinstance(out, InvalidParamsError)      # a NaN position has no pixel
        return
    assert not isinstance(out, FaceGenError), out
    assert out.dtype == np.uint8 and out.shape == (len(xy),) + img.shape[2:]
    if backend in ("numpy", "numba"):                    # the two exact samplers agree
        other = "numba" if backend == "numpy" else "numpy"
        assert np.array_equal(out, facegen.deformation.warp.sample(img, x, y, kernel=kernel, a=a,
                                                       backend=other))


@given(st.lists(st.tuples(NUMBERS, NUMBERS), min_size=3, max_size=12),
       st.sampled_from(["triangles", "smooth"]))
def test_mesh_warp_any_targets(moves, mode):
    """A small mesh moved anywhere: the warped image (same size) or a MeshError."""
    from facegen.deformation.mesh.transform import MeshTransform
    from facegen.deformation.warp import warp_mesh

    img = facegen.default_face()[200:300, 200:300].copy()
    src = np.array([[10, 10], [90, 10], [90, 90], [10, 90], [50, 50]], np.float64)
    tri = np.array([[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]])
    dst = src.copy()
    dst[4] += np.array(moves[0], np.float64)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            t = MeshTransform(src, dst, tri)
            if mode == "smooth":
                from facegen.deformation.mesh.smooth import SmoothTransform
                from facegen.deformation.warp import warp_smooth
                out = warp_smooth(img, SmoothTransform(t))
            else:
                out = warp_mesh(img, t)
        except FaceGenError as exc:
            assert str(exc).strip()
            out, refused = None, exc
    assert not caught, [str(w.message) for w in caught]
    if out is not None:
        assert out.shape == img.shape and out.dtype == np.uint8
    if not np.isfinite(dst).all():      # a NaN or infinite target is refused, with its reason
        assert out is None and isinstance(refused, MeshError), "a non-finite mesh was warped"
        assert "finite" in str(refused)


def test_profiles_are_registered():
    """The ci profile is small enough for the suite; the long one is registered."""
    assert settings.get_profile("ci").max_examples <= 20
    assert settings.get_profile("long").max_examples >= 200
    assert HealthCheck.too_slow in settings.get_profile("ci").suppress_health_check
    with pytest.raises(AssertionError):        # _outcome refuses a non-FaceGenError
        _outcome(lambda: (_ for _ in ()).throw(MeshError("")))
