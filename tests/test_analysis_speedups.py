"""The analysis's speed-ups (issue 23 item 2) give the same numbers as the plain formulas.

Each faster form is checked against the straightforward computation it replaced, on images
where a wrong form would differ (every channel its own gain, clipped and black pixels, odd
sizes). The whole-pipeline identity is tests/test_golden.py's.
"""

from __future__ import annotations

import numpy as np
import pytest

from facegen.analysis.skin import color_constancy


def _constancy_reference(rgb, method, power, strength):
    """color_constancy as first written: float pixels, per-pixel powers, a LUT per channel."""
    f = rgb.reshape(-1, 3)
    step = max(1, f.shape[0] // 50_000)
    f = f[::step].astype(np.float32)
    ok = (np.maximum(np.maximum(f[:, 0], f[:, 1]), f[:, 2]) < 255) & \
        (f[:, 0] + f[:, 1] + f[:, 2] > 30)
    f = f[ok].astype(np.float64) / 255.0
    if method == "grey_world":
        e = f.mean(axis=0)
    elif method == "shades_of_grey":
        e = np.mean(f ** power, axis=0) ** (1.0 / power)
    else:
        e = np.percentile(f, 99.5, axis=0)
    e = np.maximum(e, 1e-6)
    gains = (e.mean() / e) ** float(strength)
    gains = gains / gains.mean()
    lut = np.clip(np.arange(256)[None, :] * gains[:, None] + 0.5, 0, 255).astype(np.uint8)
    out = np.empty_like(rgb)
    for c in range(3):
        out[..., c] = lut[c][rgb[..., c]]
    return out, tuple(float(g) for g in gains)


def _cast_image(seed: int, shape=(211, 157)) -> np.ndarray:
    rng = np.random.default_rng(seed)
    img = rng.integers(0, 256, (*shape, 3)).astype(np.float64)
    img *= np.array([1.0, 0.8, 0.55])             # a warm cast: three different gains
    img = img.astype(np.uint8)
    img[:9] = 255                                  # clipped rows (left out of the estimate)
    img[-7:, :20] = 0                              # black (left out too)
    return img


@pytest.mark.parametrize("method", ["grey_world", "shades_of_grey", "max_rgb"])
@pytest.mark.parametrize("seed", [0, 1])
def test_color_constancy_equals_the_plain_formula(method, seed):
    img = _cast_image(seed)
    want, want_gains = _constancy_reference(img, method, 6.0, 0.5)
    got, gains = color_constancy(img, method=method, power=6.0, strength=0.5)
    assert gains == want_gains                     # bit-identical floats
    assert np.array_equal(got, want)
    assert len(set(np.round(gains, 6))) == 3       # the case tells the channels apart


def test_color_constancy_on_a_large_strided_crop():
    """A crop (rows with a stride) of an image large enough to be subsampled."""
    big = _cast_image(3, (700, 500))
    crop = big[11:650, 7:433]
    want, want_gains = _constancy_reference(np.ascontiguousarray(crop), "shades_of_grey", 6.0,
                                            0.5)
    got, gains = color_constancy(crop, method="shades_of_grey", power=6.0, strength=0.5)
    assert gains == want_gains
    assert np.array_equal(got, want)


def _face_like(seed: int, shape=(173, 259)) -> np.ndarray:
    """Skin tones, hair browns and greys mixed, so that every mask has both values."""
    rng = np.random.default_rng(seed)
    tones = np.array([[224, 172, 140], [198, 134, 66], [141, 85, 36], [90, 60, 40],
                      [200, 200, 200], [250, 250, 250], [30, 30, 30]], np.float64)
    img = tones[rng.integers(0, len(tones), shape)] + rng.normal(0, 12, (*shape, 3))
    return np.clip(img, 0, 255).astype(np.uint8)


@pytest.mark.parametrize("block", [1, 700, 65536, 10 ** 7])
def test_skin_masks_do_not_depend_on_the_block_size(monkeypatch, block):
    """The row blocks (and the Eq. 5 rows and inverse covariances made once for all blocks)
    give every mask of the one-block computation, the model's as adaptive_skin_mask's."""
    from facegen.analysis import skin
    from facegen.params import SkinParams

    img = _face_like(4)
    p = SkinParams()
    model = skin.fit_skin_model(img, (40, 20, 220, 160), params=p)
    assert model is not None
    monkeypatch.setattr(skin, "_BLOCK_PIXELS", 10 ** 8)
    want = skin.skin_masks(img, p, model=model, radius=3.0)
    monkeypatch.setattr(skin, "_BLOCK_PIXELS", block)
    got = skin.skin_masks(img, p, model=model, radius=3.0)
    assert set(got) == set(want)
    for k in want:
        assert np.array_equal(got[k], want[k]), k
        assert 0 < got[k].sum() < got[k].size, k          # the case has both values
    alone = skin.adaptive_skin_mask(img, model, radius=3.0, params=p)
    assert np.array_equal(got["skin_model"], alone)


def _geometries(seed: int, n: int = 60):
    """Random photos (some 12 MP) and face boxes: the working geometry with and without
    ``work.even_crop``."""
    from facegen.analysis.records import FaceCandidate
    from facegen.analysis.working import working_geometry
    from facegen.params import WorkParams

    rng = np.random.default_rng(seed)
    on, off = WorkParams(even_crop=True), WorkParams(even_crop=False)
    for _ in range(n):
        h, w = int(rng.integers(801, 4200)), int(rng.integers(801, 4200))
        fw = float(rng.uniform(40, 0.8 * min(h, w)))
        x0, y0 = float(rng.uniform(-0.2 * fw, w - 0.8 * fw)), float(rng.uniform(0, h - fw))
        face = FaceCandidate((x0, y0, x0 + fw, y0 + 1.2 * fw), 1.0, "haar")
        yield (h, w), working_geometry((h, w), face, on), working_geometry((h, w), face, off)
    for h, w in ((3000, 4000), (3001, 4003), (4003, 3001)):       # no face: the whole photo
        yield (h, w), working_geometry((h, w), None, on), working_geometry((h, w), None, off)


def test_even_crops_are_halved_exactly_and_barely_move():
    from facegen.analysis.working import halvings

    halved = 0
    for (h, w), g, old in _geometries(5):
        x0, y0, x1, y1 = g.crop
        assert 0 <= x0 < x1 <= w and 0 <= y0 < y1 <= h
        k = halvings((x1 - x0, y1 - y0), g.size)
        m = 2 ** k
        assert (x1 - x0) % m == 0 and (y1 - y0) % m == 0, (g, k)
        halved += k > 0
        # the crop moved by less than 2^k pixels per edge and the scale by less than 2^k
        # pixels over the crop
        assert all(abs(a - b) < m for a, b in zip(g.crop, old.crop, strict=True)), (g, old)
        assert abs(g.sx - old.sx) * (x1 - x0) < m and abs(g.sy - old.sy) * (y1 - y0) < m
        # without halvings nothing changes
        if halvings((old.crop[2] - old.crop[0], old.crop[3] - old.crop[1]), old.size) == 0:
            assert g == old
    assert halved > 20                  # the cases include many halved crops


def test_an_even_crop_s_first_halving_is_the_plain_2x2_mean():
    """What makes the even crop fast is OpenCV's exact 2x area average: the rounded mean of
    each 2x2 block, which an odd side (a scale of 2.0009) would not give."""
    from facegen.analysis.working import shrink

    rng = np.random.default_rng(7)
    img = rng.integers(0, 256, (1200, 1604, 3), dtype=np.uint8)
    crop = img[100:1100, 2:1602]                      # 1000 x 1600, a strided view
    got = shrink(crop, (800, 500))                   # one halving, nothing left to do
    blocks = crop.reshape(500, 2, 800, 2, 3).astype(np.int32).sum(axis=(1, 3))
    assert np.array_equal(got, ((blocks + 2) // 4).astype(np.uint8))
