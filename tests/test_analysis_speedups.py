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
