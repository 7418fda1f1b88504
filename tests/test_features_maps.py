"""The feature maps of facegen.analysis.features.maps against hand-computed values and brute
force."""

from __future__ import annotations

import numpy as np
import pytest

from facegen import FaceNotFoundError, InvalidImageError
from facegen.analysis.features import maps as M
from facegen.analysis.pipeline import start
from facegen.analysis.records import FaceRegion


def brute_dilate(img, se, erode=False):
    """max (min) over s of img(x + s) +- se(s), outside pixels ignored: the definition."""
    h, w = img.shape
    kh, kw = se.shape
    out = np.empty((h, w), np.float64)
    for y in range(h):
        for x in range(w):
            vals = []
            for i in range(kh):
                for j in range(kw):
                    yy, xx = y + i - kh // 2, x + j - kw // 2
                    if 0 <= yy < h and 0 <= xx < w:
                        vals.append(img[yy, xx] - se[i, j] if erode else img[yy, xx] + se[i, j])
            out[y, x] = min(vals) if erode else max(vals)
    return out


def test_se_is_the_printed_matrix():
    se = M.EYEMAP_SE
    assert se.shape == (7, 7) and se.dtype == np.float32
    assert se[0, 0] == pytest.approx(0.7498) and se[3, 3] == pytest.approx(2.9992)
    assert se[0, 3] == pytest.approx(1.8745) and se[2, 3] == pytest.approx(2.6243)
    i = np.abs(np.arange(7) - 3)
    np.testing.assert_allclose(se, 0.3749 * (8 - i[:, None] - i[None, :]), atol=1e-4)
    assert not se.flags.writeable


def test_grey_dilate_and_erode_match_brute_force():
    rng = np.random.default_rng(0)
    img = rng.uniform(16, 235, (13, 17)).astype(np.float32)
    np.testing.assert_allclose(M.grey_dilate(img), brute_dilate(img, M.EYEMAP_SE), atol=1e-4)
    np.testing.assert_allclose(M.grey_erode(img), brute_dilate(img, M.EYEMAP_SE, erode=True),
                               atol=1e-4)


def test_non_separable_se_uses_every_offset():
    rng = np.random.default_rng(1)
    img = rng.uniform(0, 50, (9, 11)).astype(np.float32)
    se = rng.uniform(0, 5, (5, 3)).astype(np.float32)   # not a row + column sum
    assert M._additive_split(se) is None
    np.testing.assert_allclose(M.grey_dilate(img, se), brute_dilate(img, se), atol=1e-4)
    np.testing.assert_allclose(M.grey_erode(img, se), brute_dilate(img, se, erode=True),
                               atol=1e-4)


def test_flat_dilation_would_differ():
    # a single bright pixel: a flat SE spreads it unchanged, the paper's adds 2.9992 at the
    # centre and 0.7498 at the corners
    img = np.zeros((9, 9), np.float32)
    img[4, 4] = 100
    d = M.grey_dilate(img)
    assert d[4, 4] == pytest.approx(102.9992, abs=1e-3)
    assert d[1, 1] == pytest.approx(100.7498, abs=1e-3)
    assert d[0, 0] == pytest.approx(2.9992, abs=1e-3)   # 3+ away: the zero background + centre


def test_eyemap_of_a_constant_image():
    y = np.full((12, 12), 100.0, np.float32)
    np.testing.assert_allclose(M.eye_map(y), (100 + 2.9992) / (100 - 2.9992 + 1), rtol=1e-5)
    rgb = np.full((12, 12, 3), 128, np.uint8)
    yy = 16 + (0.257 + 0.504 + 0.098) * 128
    np.testing.assert_allclose(M.eye_map(rgb), (yy + 2.9992) / (yy - 1.9992), rtol=1e-4)


def test_eyemap_peaks_at_a_dark_pupil_on_white():
    rgb = np.full((40, 40, 3), 230, np.uint8)
    rgb[18:22, 18:22] = 10
    em = M.eye_map(rgb)
    assert em.dtype == np.float32
    peak = np.unravel_index(np.argmax(em), em.shape)
    assert 15 <= peak[0] <= 24 and 15 <= peak[1] <= 24
    assert em.max() > 5 * em[2, 2]


def test_ycbcr_studio_swing():
    rgb = np.array([[[255, 255, 255], [0, 0, 0], [255, 0, 0]]], np.uint8)
    y, cb, cr = M.ycbcr(rgb)        # facegen.analysis.skin's Eq. 5 (3-decimal BT.601 matrix)
    np.testing.assert_allclose(y[0], [235, 16, 16 + 65.481], atol=0.1)
    np.testing.assert_allclose(cb[0], [128, 128, 128 - 37.797], atol=0.1)
    np.testing.assert_allclose(cr[0], [128, 128, 240], atol=0.1)
    np.testing.assert_allclose(M.luma(rgb), y, atol=1e-3)


def test_lip_locus_bounds_eq8():
    # R + G + B = 300, r = 0.5: g_low = 0.26265, g_up = 0.29835
    rgb = np.array([[[150, 80, 70], [150, 78, 72], [150, 89, 61], [150, 90, 60], [0, 0, 0]]],
                   np.uint8)
    # g = 0.2667 (in), 0.26 (below g_low), 0.2967 (in), 0.30 (above g_up), black
    assert M.lip_locus_mask(rgb)[0].tolist() == [True, False, True, False, False]


def test_lip_rgb_rule_eq9_strict_bounds():
    rgb = np.array([[[100, 69, 69], [100, 70, 69], [100, 69, 70], [100, 60, 20],
                     [100, 60, 21], [60, 20, 21], [60, 21, 21]]], np.uint8)
    assert M.lip_rgb_mask(rgb)[0].tolist() == [True, False, False, False, True, False, True]
    both = M.lip_color_mask(rgb)
    np.testing.assert_array_equal(both, M.lip_rgb_mask(rgb) & M.lip_locus_mask(rgb))


def test_mouth_eta_is_hsu_ratio():
    cr2 = np.array([[100.0, 200.0]])
    crcb = np.array([[50.0, 150.0]])
    assert M.mouth_eta(cr2, crcb) == pytest.approx(0.95 * 150 / 100)
    assert M.mouth_eta(cr2, crcb, np.array([[True, False]])) == pytest.approx(0.95 * 100 / 50)
    assert M.mouth_eta(cr2, crcb, factor=1.0) == pytest.approx(1.5)


def test_mouthmap_is_high_on_lips_not_skin():
    rgb = np.zeros((20, 40, 3), np.uint8)
    rgb[:] = (205, 150, 125)                 # skin
    rgb[8:12, 10:30] = (170, 60, 75)         # lips: high Cr, low Cb
    mm, eta = M.mouth_map(rgb, return_eta=True)
    assert mm.dtype == np.float32 and 0 <= mm.min() and mm.max() <= 1
    assert eta > 0
    assert mm[10, 20] == pytest.approx(1.0) and mm[2, 2] < 0.2


def test_sobel_vertical_on_ramps():
    x = np.tile(np.arange(20, dtype=np.float32) * 2, (10, 1))
    s = M.sobel_vertical(x)
    np.testing.assert_allclose(s[2:-2, 2:-2], 16.0)        # [-1 0 1] x [1 2 1] on slope 2
    np.testing.assert_allclose(M.sobel_vertical(x[:, ::-1].copy())[2:-2, 2:-2], -16.0)
    np.testing.assert_allclose(M.sobel_vertical(x.T.copy())[2:-2, 2:-2], 0.0)


def test_canny_finds_a_step_not_a_flat_image():
    g = np.zeros((20, 20), np.uint8)
    g[:, 10:] = 200
    e = M.canny_edges(g)
    assert e.dtype == bool and e[:, 9:11].any(axis=1)[2:-2].all() and not e[:, :7].any()
    assert not M.canny_edges(np.full((20, 20), 90, np.uint8)).any()


def test_bad_input_is_refused():
    with pytest.raises(InvalidImageError, match="2-D"):
        M.grey_dilate(np.zeros((3, 3, 3)))
    with pytest.raises(InvalidImageError, match="odd sides"):
        M.grey_dilate(np.zeros((5, 5)), np.ones((4, 4)))
    with pytest.raises(InvalidImageError, match="RGB uint8"):
        M.lip_rgb_mask(np.zeros((4, 4, 3), np.float32))
    with pytest.raises(InvalidImageError, match="thresholds"):
        M.canny_edges(np.zeros((4, 4), np.uint8), low=10, high=5)


def _analysis_with_face(img, bbox):
    a = start(img)
    x0, y0, x1, y1 = bbox
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    a.face = FaceRegion(bbox=bbox, center=(cx, cy), axes=((x1 - x0) / 2, (y1 - y0) / 2),
                        top=y0, bottom=y1, width=x1 - x0, length=y1 - y0)
    return a


def test_maps_stage_fills_the_face_box_only():
    rng = np.random.default_rng(2)
    img = rng.integers(0, 256, (120, 100, 3), dtype=np.uint8)
    a = _analysis_with_face(img, (20, 10, 70, 60))
    a.params = a.params.replace(mouth={"maps_below": 0.0})
    M.maps_stage(a)
    for name, dtype in (("eyemap", np.float32), ("mouthmap", np.float32),
                        ("sobel", np.float32), ("canny", bool), ("lip_color", bool),
                        ("lip_locus", bool), ("lip_rgb", bool), ("grey", np.float32)):
        m = a.maps[name]
        assert m.shape == (120, 100) and m.dtype == dtype, name
        outside = np.ones((120, 100), bool)
        outside[10:60, 20:70] = False
        assert not m[outside].any(), name
    # inside: the same as the formula on the crop, away from the crop's border
    np.testing.assert_allclose(a.maps["eyemap"][20:50, 30:60],
                               M.eye_map(img)[20:50, 30:60], rtol=1e-5)
    np.testing.assert_array_equal(a.maps["lip_color"][10:60, 20:70],
                                  M.lip_color_mask(img)[10:60, 20:70])
    assert a.info["maps_bbox"] == (20, 10, 70, 60) and a.info["mouth_eta"] > 0


def test_maps_stage_reaches_below_the_face_box():
    img = np.full((200, 100, 3), (120, 90, 80), np.uint8)
    a = _analysis_with_face(img, (20, 10, 70, 110))
    M.maps_stage(a)          # default maps_below 0.35 of the length (100 px)
    assert a.info["maps_bbox"] == (20, 10, 70, 145)
    assert a.maps["eyemap"][140, 40] > 0 and a.maps["eyemap"][150, 40] == 0


def test_maps_stage_without_a_face():
    a = start(np.full((10, 10, 3), (120, 90, 80), np.uint8))
    with pytest.raises(FaceNotFoundError, match="face region"):
        M.maps_stage(a)
