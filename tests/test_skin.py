"""Skin colour segmentation (Eq. 1-6): hand-computed pixels on each side of each bound."""

from __future__ import annotations

import numpy as np
import pytest

import facegen
from facegen import FaceNotFoundError, InvalidImageError, Params, SkinParams
from facegen.analysis.consistency import MEAN_SHAPE
from facegen.analysis.skin import (
    PRINTED_LOCUS_UPPER,
    PRINTED_YCBCR_MATRIX,
    cbcr_mask,
    color_constancy,
    normalized_rgb,
    prior_centre_share,
    rgb_rule_mask,
    skin_locus_mask,
    skin_mask,
    skin_masks,
    white_filter_mask,
    ycbcr,
)
from facegen.tools.synthetic import render_face


def px(*pixels) -> np.ndarray:
    """A 1 x N RGB uint8 image of the given pixels."""
    return np.array([pixels], dtype=np.uint8)


# --- Eq. 1 -------------------------------------------------------------------------------

def test_eq1_normalized_rgb_by_hand():
    r, g, b = normalized_rgb(px((100, 50, 50), (255, 255, 255), (0, 0, 0), (0, 0, 7)))
    assert r.dtype == np.float32 and r.shape == (1, 4)
    np.testing.assert_allclose(r[0], [0.5, 1 / 3, 0.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(g[0], [0.25, 1 / 3, 0.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(b[0], [0.25, 1 / 3, 0.0, 1.0], atol=1e-6)


def test_eq1_black_is_not_skin_and_gives_no_warning():
    black = np.zeros((4, 5, 3), np.uint8)
    r, g, _ = normalized_rgb(black)          # warnings are errors under pytest
    assert np.isfinite(r).all() and np.isfinite(g).all()
    assert not skin_locus_mask(r, g).any()
    assert not skin_mask(black).any()


# --- Eq. 2 -------------------------------------------------------------------------------

def test_eq2_locus_bounds_at_r_04():
    # Soriano at r = 0.4: g_up = -1.3767*0.16 + 1.0743*0.4 + 0.1452 = 0.354648
    #                     g_low = -0.776*0.16 + 0.5601*0.4 + 0.1766 = 0.27648
    r = np.full(6, 0.4, np.float32)
    g = np.array([0.2762, 0.2767, 0.3100, 0.3544, 0.3549, 0.2], np.float32)
    assert skin_locus_mask(r, g).tolist() == [False, True, True, True, False, False]


def test_eq2_locus_on_pixels():
    # S = 250, R = 100 (r = 0.4): G = 69 -> g = 0.276 (below g_low), G = 70 -> 0.280 (inside),
    # G = 88 -> 0.352 (inside), G = 89 -> 0.356 (above g_up)
    img = px((100, 69, 81), (100, 70, 80), (100, 88, 62), (100, 89, 61))
    r, g, _ = normalized_rgb(img)
    assert skin_locus_mask(r, g)[0].tolist() == [False, True, True, False]


def test_eq2_printed_upper_bound_rejects_nothing_above():
    # the printed upper parabola is > 1 on [0, 1]: only the lower bound acts
    r = np.linspace(0, 1, 101, dtype=np.float32)
    a, b, c = PRINTED_LOCUS_UPPER
    assert ((a * r + b) * r + c > 1).all()
    img = px((100, 89, 61), (100, 69, 81))
    rr, gg, _ = normalized_rgb(img)
    assert skin_locus_mask(rr, gg, upper=PRINTED_LOCUS_UPPER)[0].tolist() == [True, False]
    assert SkinParams().locus_upper != PRINTED_LOCUS_UPPER  # Soriano is the default


# --- Eq. 3 -------------------------------------------------------------------------------

def test_eq3_white_filter_by_hand():
    # centre (0.33, 0.33), radius 0.02: W = 0.000625 (kept), 0.000225 (white, removed)
    r = np.array([0.355, 0.345, 1 / 3, 0.33, 0.33], np.float32)
    g = np.array([0.33, 0.33, 1 / 3, 0.3515, 0.3485], np.float32)
    assert white_filter_mask(r, g).tolist() == [True, False, False, True, False]


def test_eq3_white_filter_on_pixels():
    # S = 200: (71, 66, 63) -> r = 0.355 (kept); (69, 66, 65) -> r = 0.345 (white)
    img = px((71, 66, 63), (69, 66, 65), (255, 255, 255), (128, 128, 128))
    r, g, _ = normalized_rgb(img)
    assert white_filter_mask(r, g)[0].tolist() == [True, False, False, False]
    assert white_filter_mask(r, g, radius=0.01)[0].tolist() == [True, True, False, False]


# --- Eq. 4 (RGB rules) ----------------------------------------------------------------------

def test_eq4_rgb_rules_each_bound():
    img = px((200, 184, 100),   # R - G = 16 > 15
             (200, 185, 100),   # R - G = 15: not > 15
             (200, 150, 149),   # G > B
             (200, 150, 150),   # G = B: not G > B
             (200, 150, 160),   # G < B
             (150, 200, 100))   # R < G
    assert rgb_rule_mask(img)[0].tolist() == [True, False, True, False, False, False]
    # without the order rule only R - G > 15 is left
    assert rgb_rule_mask(img, require_r_gt_g_gt_b=False)[0].tolist() == \
        [True, False, True, True, True, False]


def test_eq4_fractional_and_negative_thresholds():
    img = px((200, 184, 100), (200, 185, 100), (100, 102, 0), (100, 103, 0))
    assert rgb_rule_mask(img, min_r_minus_g=15.5)[0].tolist() == [True, False, False, False]
    assert rgb_rule_mask(img, min_r_minus_g=14.5)[0].tolist() == [True, True, False, False]
    got = rgb_rule_mask(img, min_r_minus_g=-2.5, require_r_gt_g_gt_b=False)[0].tolist()
    assert got == [True, True, True, False]   # R - G = -2 > -2.5, -3 is not


# --- Eq. 5 -------------------------------------------------------------------------------

def test_eq5_ycbcr_by_hand():
    y, cb, cr = ycbcr(px((255, 255, 255), (0, 0, 0), (255, 0, 0), (205, 176, 149)))
    assert y.dtype == np.float32
    # white: Y = 16 + (0.257+0.504+0.098)*255 = 235.045, grey has Cb = Cr = 128
    np.testing.assert_allclose(y[0, :3], [235.045, 16.0, 16 + 0.257 * 255], atol=1e-3)
    np.testing.assert_allclose(cb[0, :3], [128.0, 128.0, 128 - 0.148 * 255], atol=1e-3)
    np.testing.assert_allclose(cr[0, :3], [128.0, 128.0, 128 + 0.439 * 255], atol=1e-3)
    # a skin pixel: Cb = 128 - 0.148*205 - 0.291*176 + 0.439*149 = 111.855
    assert cb[0, 3] == pytest.approx(111.855, abs=1e-3)
    assert cr[0, 3] == pytest.approx(128 + 0.439 * 205 - 0.368 * 176 - 0.071 * 149, abs=1e-3)


def test_eq5_printed_matrix_is_reachable():
    _, cb, cr = ycbcr(px((100, 100, 100)), matrix=PRINTED_YCBCR_MATRIX, offset=(0, 0, 0))
    assert cb[0, 0] == pytest.approx(0.0, abs=1e-3)
    assert cr[0, 0] == pytest.approx(14.2, abs=1e-3)   # +0.071 B: grey is not neutral


# --- Eq. 6 -------------------------------------------------------------------------------

def test_eq6_cbcr_each_bound():
    cb = np.array([89.9, 90.0, 90.1, 119.9, 120.0, 100, 100, 100, 100], np.float32)
    cr = np.array([150, 150, 150, 150, 150, 120.0, 120.1, 172.9, 173.0], np.float32)
    assert cbcr_mask(cb, cr).tolist() == [False, False, True, True, False,
                                          False, True, True, False]
    assert cbcr_mask(cb, cr, cb_range=(85, 125))[:5].tolist() == [True] * 5


# --- combined ------------------------------------------------------------------------------

def test_skin_is_eq4_and_eq6():
    img = px((205, 176, 149),   # skin: passes every test
             (150, 110, 108),   # Eq. 4 passes, Cb = 121.2 fails Eq. 6
             (120, 90, 40),     # Eq. 6 passes, outside the locus
             (128, 128, 128))   # grey
    m = skin_masks(img)
    assert m["skin_locus"][0].tolist() == [True, True, False, True]  # grey is in the locus...
    assert m["skin_white"][0].tolist() == [True, True, True, False]  # ...the white filter
    assert m["skin_rgb"][0].tolist() == [True, True, True, False]
    assert m["skin_cbcr"][0].tolist() == [True, False, True, False]
    assert m["skin"][0].tolist() == [True, False, False, False]
    off = skin_masks(img, SkinParams(use_cbcr=False))["skin"][0].tolist()
    assert off == [True, True, False, False]


def test_combined_mask_on_a_photo(astronaut):
    m = skin_masks(astronaut)
    for name, mask in m.items():
        assert mask.dtype == np.bool_ and mask.shape == astronaut.shape[:2], name
    both = m["skin_locus"] & m["skin_white"] & m["skin_rgb"] & m["skin_cbcr"]
    assert np.array_equal(m["skin"], both)
    # the face is skin, the white background and the dark suit collar are not
    assert m["skin"][95:115, 205:245].mean() > 0.8      # cheeks/nose
    assert m["skin"][200:250, 150:200].mean() < 0.1     # collar (black)
    assert m["skin"][150:200, 300:340].mean() < 0.01    # light grey background
    assert 0.03 < m["skin"].mean() < 0.2


# --- the stage and bad input -----------------------------------------------------------------

def test_stage_adds_every_map(astronaut):
    a = facegen.run_stage(facegen.start(astronaut), "skin")
    for name in ("skin_locus", "skin_white", "skin_rgb", "skin_cbcr", "skin"):
        assert a.maps[name].dtype == np.bool_ and a.maps[name].shape == (512, 512)
    assert a.timings["skin"] > 0 and 0 < a.info["skin_fraction"] < 1


def test_grayscale_needs_colour():
    gray = np.repeat(np.arange(64, dtype=np.uint8).reshape(8, 8, 1), 3, axis=2)
    with pytest.raises(InvalidImageError, match="colour"):
        facegen.analyze(gray, until="skin")


def test_no_skin_says_so():
    blue = np.zeros((40, 40, 3), np.uint8)
    blue[..., 2] = 200
    blue[..., 1] = 30
    with pytest.raises(FaceNotFoundError, match="no skin") as info:
        facegen.analyze(blue, until="face")
    assert info.value.reason == "no_skin"
    assert "skin" in info.value.partial.maps  # the maps are there to look at


@pytest.mark.parametrize("value", [0, 255])
def test_black_and_white_images_no_warnings(value):
    img = np.full((16, 16, 3), value, np.uint8)
    assert not skin_mask(img).any()              # no division warning for black
    with pytest.raises(InvalidImageError, match="colour"):   # grey: no colour information
        facegen.analyze(img, until="face")


def test_one_pixel_images():
    assert skin_mask(px((205, 176, 149))).tolist() == [[True]]
    with pytest.raises(FaceNotFoundError):
        facegen.analyze(px((205, 176, 149)), until="face")
    with pytest.raises(FaceNotFoundError, match="no skin"):
        facegen.analyze(px((10, 20, 200)), until="face")


def test_bad_arrays_get_typed_errors():
    with pytest.raises(InvalidImageError, match="uint8"):
        skin_mask(np.zeros((4, 4, 3), np.float32))
    with pytest.raises(InvalidImageError, match="shape"):
        skin_mask(np.zeros((4, 4), np.uint8))
    with pytest.raises(InvalidImageError, match="same shape"):
        skin_locus_mask(np.zeros(3), np.zeros(4))


def test_params_flow_through_the_stage(astronaut):
    with pytest.raises(FaceNotFoundError, match="no skin"):
        facegen.analyze(astronaut, Params.classic().replace(skin={"cb_range": (0.0, 1.0)}),
                        until="skin")
    wide = facegen.analyze(astronaut, Params.classic().replace(skin={"use_cbcr": False}),
                           until="skin")
    base = facegen.analyze(astronaut, Params.classic(), until="skin")
    assert wide.maps["skin"].sum() > base.maps["skin"].sum()


# --- the robust mode's colour constancy ------------------------------------------------------

def test_colour_constancy_removes_a_cast():
    f = render_face(4)
    cast = np.clip(f.image * np.array([0.75, 0.95, 1.3]), 0, 255).astype(np.uint8)
    out, gains = color_constancy(cast, method="shades_of_grey")
    assert gains[2] < 1.0 < gains[0]                      # blue down, red up
    before = np.abs(cast.reshape(-1, 3).mean(0) - f.image.reshape(-1, 3).mean(0)).sum()
    after = np.abs(out.reshape(-1, 3).mean(0) - f.image.reshape(-1, 3).mean(0)).sum()
    assert after < 0.5 * before
    same, g1 = color_constancy(cast, method="none")
    assert same is cast and g1 == (1.0, 1.0, 1.0)


def test_robust_finds_a_face_under_a_cold_cast():
    f = render_face(6)
    cold = np.clip(f.image * np.array([0.6, 0.9, 1.45]), 0, 255).astype(np.uint8)
    with pytest.raises(FaceNotFoundError):
        facegen.analyze(cold, Params.paper())
    a = facegen.analyze(cold, Params.robust())
    d = np.linalg.norm(np.subtract(f.points["eye_l_outer"], f.points["eye_r_outer"]))
    err = np.mean([np.linalg.norm(np.subtract(a.points[n], f.points[n])) for n in MEAN_SHAPE])
    assert not a.points.missing() and err < 0.15 * d, err / d
    assert "balanced" in a.maps and "skin_bound" in a.maps


def test_robust_balances_only_a_cast():
    f = render_face(6)
    a = facegen.analyze(f.image, Params.robust())
    # the paper's rules already accept the face's centre: its colours are left as they are
    assert a.info["constancy_skin_share"] >= Params.robust().skin.constancy_below
    assert "balanced" not in a.maps
    cold = np.clip(f.image * np.array([0.6, 0.9, 1.45]), 0, 255).astype(np.uint8)
    b = facegen.analyze(cold, Params.robust())
    assert b.info["constancy_skin_share"] < 0.5 and "balanced" in b.maps
    always = facegen.analyze(f.image, Params.robust().replace(skin={"constancy_below": 0.0}))
    assert "balanced" in always.maps and "constancy_skin_share" not in always.info
    # skin in rows and columns 5-14 of a 20 px box; its centre: columns 5-14, rows 6-15
    share = prior_centre_share(np.pad(np.ones((10, 10), bool), 5), (0, 0, 20, 20))
    assert share == pytest.approx(0.9)

