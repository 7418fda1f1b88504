"""Expressions: our FACS presets, the paper's Tables 2-5 (facegen.deformation.expressions)."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import face_points

from facegen.deformation.expressions import (
    EXPRESSIONS,
    FROWN_KEEP_GAP,
    SLIGHTLY,
    Expression,
    organ_units,
)
from facegen.errors import InvalidParamsError

D = 1 / np.sqrt(2)


@pytest.fixture(scope="module")
def fp():
    return face_points()


def test_every_preset_and_action_exists():
    for n in ("happy", "sad", "angry", "tired", "paper_happy", "paper_sad", "paper_angry",
              "paper_tired", "frown", "brow_raise", "corners_up", "corners_down", "eye_close",
              "lower_lid_raise", "brow_lower", "inner_brow_raise", "cheek_raise",
              "lid_tighten", "lip_corner_pull", "lip_corner_depress", "chin_raise",
              "lip_press", "neutral"):
        assert n in EXPRESSIONS
        assert EXPRESSIONS[n].name == n and EXPRESSIONS[n].description


def test_table4_corners_up_by_hand(fp):
    d = EXPRESSIONS["corners_up"].displacements(fp)
    lip = np.hypot(*(fp.xy("mouth_l_corner") - fp.xy("mouth_r_corner")))
    assert lip == pytest.approx(70.0)                       # 235 - 165 in face68()
    # right corner (image left): out is -x, up is -y, 1/4 lip length along the diagonal
    np.testing.assert_allclose(d["mouth_r_corner"], (-lip / 4 * D, -lip / 4 * D))
    np.testing.assert_allclose(d["mouth_l_corner"], (lip / 4 * D, -lip / 4 * D))
    np.testing.assert_allclose(d["mouth_top"], (0, lip / 15), atol=1e-12)
    # the lower point rises 1/9 lip length, but at most half way to the mouth centre
    to_center = fp["mouth_bottom"][1] - fp["mouth_center"][1]
    assert lip / 9 > 0.5 * to_center                      # this face hits the limit
    np.testing.assert_allclose(d["mouth_bottom"], (0, -0.5 * to_center), atol=1e-12)
    thin = dict(fp)
    thin["mouth_center"] = (200.0, fp["mouth_bottom"][1] - 30)
    d2 = EXPRESSIONS["corners_up"].displacements(thin)
    np.testing.assert_allclose(d2["mouth_bottom"], (0, -lip / 9), atol=1e-12)
    np.testing.assert_allclose(d["mouth_r_upper"], (-lip / 15, 0), atol=1e-12)
    assert "mouth_r_below" not in d and "mouth_l_below" not in d


def test_table4_corners_down_is_asymmetric_as_printed(fp):
    d = EXPRESSIONS["corners_down"].displacements(fp)
    lip = 70.0
    np.testing.assert_allclose(d["mouth_l_lower"], (lip / 15 * D, lip / 15 * D))
    np.testing.assert_allclose(d["mouth_r_lower"], (-lip / 11 * D, lip / 11 * D))
    # down 1/6 lip length, at most a fifth of the way to the lower edge of the face
    to_chin = fp.xy("face_bottom") - fp.xy("mouth_bottom")
    chin = np.hypot(*to_chin)
    assert lip / 6 > 0.2 * chin                            # this face hits the limit
    np.testing.assert_allclose(np.dot(d["mouth_bottom"], to_chin / chin), 0.2 * chin)
    assert "mouth_top" not in d


def test_table2_frown_follow_rules(fp):
    e = EXPRESSIONS["frown"]
    d = e.displacements(fp)
    w = np.hypot(*(fp.xy("brow_r_outer") - fp.xy("brow_r_inner")))
    gap = fp["brow_l_inner"][0] - fp["brow_r_inner"][0]
    # 1/4 width inward each, unless that leaves less than FROWN_KEEP_GAP of the gap between
    # the brows (0.4 until issue 13, which cut angry to half its table on real faces)
    inward = min(w / 4, (1 - FROWN_KEEP_GAP) / 2 * gap)
    np.testing.assert_allclose(d["brow_r_inner"], (inward, w / 7), rtol=1e-9)
    np.testing.assert_allclose(d["brow_l_inner"], (-inward, w / 7), rtol=1e-9)
    np.testing.assert_allclose(d["brow_r_top"], np.array(d["brow_r_inner"]) / 3)
    np.testing.assert_allclose(d["brow_r_center"], d["brow_r_top"])
    assert "brow_r_outer" not in d and "brow_r_inner_upper" not in d


def test_frown_keeps_part_of_a_narrow_gap():
    pts = dict(face_points())
    # brows almost touching: 10 px apart, brow width ~66 px
    pts["brow_r_inner"] = (195.0, pts["brow_r_inner"][1])
    pts["brow_l_inner"] = (205.0, pts["brow_l_inner"][1])
    d = EXPRESSIONS["frown"].displacements(pts)
    gap = (205 + d["brow_l_inner"][0]) - (195 + d["brow_r_inner"][0])
    assert gap == pytest.approx(FROWN_KEEP_GAP * 10)
    # the strip between the brows is squeezed to FROWN_KEEP_GAP at most: a tenth tore it
    assert 0.3 < FROWN_KEEP_GAP < 1


def test_table3_brow_raise(fp):
    d = EXPRESSIONS["brow_raise"].displacements(fp)
    w = np.hypot(*(fp.xy("brow_l_outer") - fp.xy("brow_l_inner")))
    np.testing.assert_allclose(d["brow_l_inner"], (0, -w / 9), atol=1e-12)
    np.testing.assert_allclose(d["brow_l_outer"], (0, w / 12), atol=1e-12)
    np.testing.assert_allclose(d["brow_l_center"], d["brow_l_top"])


def test_intensity_scales_and_zero_is_identity(fp):
    e = EXPRESSIONS["brow_raise"]                     # no limit binds
    d1, d2 = e.displacements(fp), e.displacements(fp, intensity=0.5)
    for n in d1:
        np.testing.assert_allclose(d2[n], np.array(d1[n]) / 2)
    e = EXPRESSIONS["happy"]
    assert e.displacements(fp, intensity=0) == {}
    with pytest.raises(InvalidParamsError):
        e.displacements(fp, intensity=1.6)


def test_paper_happy_is_corners_up_plus_slightly_lower_lids(fp):
    d = EXPRESSIONS["paper_happy"].displacements(fp)
    lower = organ_units(fp)[("lower_lid", "r")]
    assert d["eye_r_bottom"][1] == pytest.approx(-0.6 * SLIGHTLY * lower)
    assert not any(n.startswith("brow") for n in d)


def test_composition_and_json_round_trip(fp, tmp_path):
    e = EXPRESSIONS["paper_happy"] + EXPRESSIONS["frown"].scaled(0.5)
    d = e.displacements(fp)
    f = EXPRESSIONS["frown"].displacements(fp, intensity=0.5)
    np.testing.assert_allclose(d["brow_r_inner"], f["brow_r_inner"])
    c = EXPRESSIONS["corners_up"].displacements(fp)
    np.testing.assert_allclose(d["mouth_r_corner"], c["mouth_r_corner"])
    path = tmp_path / "mine.json"
    e.to_json(path)
    back = Expression.from_json(path)
    assert back == e
    assert back.displacements(fp) == d
    combo = Expression.combine({"corners_up": 1.0, "brow_raise": 0.3})
    assert set(combo.displacements(fp)) >= {"mouth_r_corner", "brow_r_inner"}
    with pytest.raises(InvalidParamsError):
        Expression.from_json('{"moves": [{"point": "x", "unit": "furlong"}]}')


def test_lids_stop_short_of_the_corner_line_at_any_intensity(fp):
    upper = organ_units(fp)[("upper_lid", "r")]
    d1 = EXPRESSIONS["eye_close"].displacements(fp)
    assert d1["eye_r_top"][1] == pytest.approx(0.85 * upper)    # EYE_CLOSE of the opening
    d15 = EXPRESSIONS["eye_close"].displacements(fp, intensity=1.5)
    # 1.5 x 0.85 would pass the line; it stops 8 % of the opening short of it
    a, b = fp.xy("eye_r_outer"), fp.xy("eye_r_inner")
    top = fp.xy("eye_r_top") + d15["eye_r_top"]
    n = np.array([-(b - a)[1], (b - a)[0]]) / np.hypot(*(b - a))
    assert abs(np.dot(top - a, n)) == pytest.approx(0.08 * upper, rel=1e-6)


# --- our presets: what FACS says each muscle moves -------------------------------------------

def _units(fp):
    from facegen.deformation.mesh.frame import face_frame

    u, v = face_frame(fp)
    return organ_units(fp), u, v


def test_organ_units_by_hand(fp):
    units = organ_units(fp)
    bi, top = fp.xy("brow_r_inner"), fp.xy("eye_r_top")
    ei, eo = fp.xy("eye_r_inner"), fp.xy("eye_r_outer")
    axis = (eo - ei) / np.hypot(*(eo - ei))
    n = np.array([-axis[1], axis[0]])
    assert units[("brow_height", "r")] == pytest.approx(abs(np.dot(bi - top, n)))
    assert units[("brow_gap", "")] == pytest.approx(
        np.hypot(*(fp.xy("brow_l_inner") - bi)))
    assert units[("eye_width", "r")] == pytest.approx(np.hypot(*(eo - ei)))


def test_angry_is_au4_au7_au23_24(fp):
    from facegen.deformation.expressions import (
        ANGRY_LIPS_DOWN,
        BROW_LOWER,
        BROW_TOGETHER,
        CORNER_DEPRESS,
        LID_TIGHTEN_LOWER,
        LID_TIGHTEN_UPPER,
    )

    d = EXPRESSIONS["angry"].displacements(fp)
    units, u, v = _units(fp)
    for s, inward in (("r", u), ("l", -u)):
        b = np.array(d[f"brow_{s}_inner"])
        # AU4: the brow heads down by BROW_LOWER of their height above the lid, together by
        # BROW_TOGETHER of their gap each
        assert b @ v == pytest.approx(BROW_LOWER * units[("brow_height", s)])
        assert b @ inward == pytest.approx(BROW_TOGETHER * units[("brow_gap", "")])
        assert np.array(d[f"brow_{s}_top"]) @ v > 0
        assert f"brow_{s}_outer" not in d
        # AU7: lower lid up, upper lid a little down: the eye narrows from both sides
        assert np.array(d[f"eye_{s}_bottom"]) @ v == pytest.approx(
            -LID_TIGHTEN_LOWER * units[("lower_lid", s)])
        assert np.array(d[f"eye_{s}_top"]) @ v == pytest.approx(
            LID_TIGHTEN_UPPER * units[("upper_lid", s)])
        # AU23/24 with Table 5's "lips down" (AU15 lightly): corners slightly in and down
        c = np.array(d[f"mouth_{s}_corner"])
        assert c @ inward > 0 and c @ v > 0
        assert c @ v == pytest.approx(ANGRY_LIPS_DOWN * CORNER_DEPRESS
                                      * units[("lip_length", "")])
    # the lips thinner: the outer lip points come towards the lip line from both sides
    assert np.array(d["mouth_top"]) @ v > 0 > np.array(d["mouth_bottom"]) @ v
    assert not {"eye_r_below_outer", "mouth_r_below", "cheek_r_center", "chin_center"} & set(d)


def test_sad_is_au1_au4_au15_au17(fp):
    from facegen.deformation.expressions import BROW_LOWER, INNER_BROW_RAISE, SAD_BROW_LOWER

    d = EXPRESSIONS["sad"].displacements(fp)
    units, u, v = _units(fp)
    for s, inward in (("r", u), ("l", -u)):
        b = np.array(d[f"brow_{s}_inner"])
        h = units[("brow_height", s)]
        # AU1 up, AU4 down at SAD_BROW_LOWER: the heads go up, and together
        assert b @ v == pytest.approx(-(INNER_BROW_RAISE - SAD_BROW_LOWER * BROW_LOWER) * h)
        assert b @ v < 0 and b @ inward > 0
        # the brow slants: its head rises, its upper point does not
        assert np.array(d[f"brow_{s}_top"]) @ v >= 0
        # AU15: the corners down (and a little out)
        c = np.array(d[f"mouth_{s}_corner"])
        assert c @ v > 0.15 * units[("lip_length", "")] and c @ inward < 0
    # AU17: the chin's boss up (a skin point a third of the way from the lower lip to the
    # chin's edge, not Table 1's points below the mouth, which lie at the jaw); the lower lip's
    # middle is not pushed up on its own (a bump in the middle of the arched mouth): it stays
    # or follows the chin
    from facegen.deformation.expressions import skin_points

    assert "mouth_r_below" not in d and "mouth_l_below" not in d
    chin = skin_points(fp)["chin_center"]
    b, e = fp.xy("mouth_bottom"), fp.xy("face_bottom")
    assert 0.2 < (chin - b) @ v / ((e - b) @ v) < 0.5
    lip = units[("lip_length", "")]
    assert np.array(d["chin_center"]) @ v == pytest.approx(-lip / 12)
    assert "mouth_bottom" not in d
    # AU15: the mouth arches down from a level middle: its sides, a third of the way out, go
    # down a little, under a quarter of the corners' drop (at 0.37 of it the lip line waved)
    for s in ("r", "l"):
        for side in ("upper", "lower"):
            down = np.array(d[f"mouth_{s}_{side}"]) @ v
            assert 0.02 * lip < down < 0.25 * np.array(d[f"mouth_{s}_corner"]) @ v


def test_happy_is_au6_au12(fp):
    from facegen.deformation.expressions import CHEEK_LID_RAISE, CHEEK_RAISE, skin_points

    d = EXPRESSIONS["happy"].displacements(fp)
    units, u, v = _units(fp)
    for s, out in (("r", -u), ("l", u)):
        # AU12: the corners up and back, towards the cheekbone
        c = np.array(d[f"mouth_{s}_corner"])
        assert c @ v < 0 and c @ out > 0 and -(c @ v) > c @ out
        # AU6: the cheek's mound below the eye up (a skin point between the eye, the nose
        # wing and the mouth corner: Table 1's point below the outer corner lies at the brow
        # end's x, on the face's outline), and the lower lid with it
        assert f"eye_{s}_below_outer" not in d
        cheek = skin_points(fp)[f"cheek_{s}_center"]
        eye = 0.5 * (fp.xy(f"eye_{s}_inner") + fp.xy(f"eye_{s}_outer"))
        assert (fp.xy(f"eye_{s}_bottom") - cheek) @ v < 0 < (fp.xy(f"nose_{s}_wing") - cheek) @ v
        assert (cheek - eye) @ out > 0 > (cheek - fp.xy(f"eye_{s}_outer")) @ out
        assert np.array(d[f"cheek_{s}_center"]) @ v == pytest.approx(
            -CHEEK_RAISE * units[("eye_width", s)])
        assert np.array(d[f"eye_{s}_bottom"]) @ v == pytest.approx(
            -CHEEK_LID_RAISE * units[("lower_lid", s)])
    assert not any(n.startswith("brow") for n in d)


def test_paper_presets_are_table5(fp):
    from facegen.deformation.expressions import LIGHTLY

    d = EXPRESSIONS["paper_angry"].displacements(fp)
    frown = EXPRESSIONS["frown"].displacements(fp)
    np.testing.assert_allclose(d["brow_r_inner"], frown["brow_r_inner"])
    cd = EXPRESSIONS["corners_down"].displacements(fp, intensity=LIGHTLY)
    np.testing.assert_allclose(d["mouth_r_corner"], cd["mouth_r_corner"])
    assert "eye_r_bottom" not in d and "mouth_top" not in d
    for n in ("happy", "sad", "angry", "tired"):
        assert EXPRESSIONS[n].displacements(fp) != EXPRESSIONS[f"paper_{n}"].displacements(fp)


def test_frown_limit_per_warp_mode():
    from facegen.deformation.expressions import FROWN_KEEP_GAP_SMOOTH

    pts = dict(face_points())
    pts["brow_r_inner"] = (195.0, pts["brow_r_inner"][1])
    pts["brow_l_inner"] = (205.0, pts["brow_l_inner"][1])
    for mode, keep in (("triangles", FROWN_KEEP_GAP), ("smooth", FROWN_KEEP_GAP_SMOOTH)):
        d = EXPRESSIONS["frown"].displacements(pts, mode=mode)
        gap = (205 + d["brow_l_inner"][0]) - (195 + d["brow_r_inner"][0])
        assert gap == pytest.approx(keep * 10)
    assert 0 < FROWN_KEEP_GAP_SMOOTH < FROWN_KEEP_GAP
    # a per-mode limit survives JSON, and a mode it does not name has no limit
    e = Expression.from_json(EXPRESSIONS["frown"].to_json())
    assert e == EXPRESSIONS["frown"]
    free = EXPRESSIONS["frown"].displacements(pts, limits=False)
    np.testing.assert_allclose(e.displacements(pts, mode="other")["brow_r_inner"],
                               free["brow_r_inner"])


def test_without_limits_is_the_table(fp):
    e = EXPRESSIONS["paper_angry"]
    free = e.displacements(fp, limits=False)
    w = np.hypot(*(fp.xy("brow_r_outer") - fp.xy("brow_r_inner")))
    np.testing.assert_allclose(free["brow_r_inner"], np.array([w / 4, w / 7]))
    lim = e.displacements(fp)
    assert set(lim) <= set(free)


def test_generate_applies_the_limits_of_its_mode(fp):
    """The paper's triangles keep FROWN_KEEP_GAP of the brow gap; the C1 mode and the faded
    field only stop short of crossing (FROWN_KEEP_GAP_SMOOTH), so their brow heads come
    closer. (With no gap kept at all the faded field's heads met, merged and moved a quarter
    of the triangles' move.)"""
    from helpers import face_image

    import facegen

    img = face_image()
    pts = dict(fp)
    pts["brow_r_inner"] = (190.0, pts["brow_r_inner"][1])
    pts["brow_l_inner"] = (210.0, pts["brow_l_inner"][1])
    moved = {}
    # the paper's piecewise-affine triangles (no fade) keep FROWN_KEEP_GAP; the C1 mode and
    # the faded field (the default in both modes) only stop short of crossing
    for key, warp in (("triangles", {"mode": "triangles", "fade": 0.0}),
                      ("smooth", {"mode": "smooth"}), ("faded", {"mode": "triangles"})):
        r = facegen.generate(img, pts, "frown", clamp=True,
                             params=facegen.Params().replace(warp=warp))
        moved[key] = r.displacements["brow_r_inner"][0]
    assert moved["faded"] > moved["triangles"]
    assert moved["smooth"] > moved["triangles"] > 0


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["triangles", "smooth"])
def test_dev_faces_presets_apply_their_tables(dev_faces, mode):
    """benchmarks/expression_share.py: the share of each preset's table applied on each
    dev face is at least 0.9 wherever the folds alone allow 0.9 (else what they allow; a
    hundredth of slack: df_img25 sad keeps 0.896 where 0.91 was possible), and the outline
    seam is at most 4 grey levels. Before the contour from the 68 jaw points and the skin
    points of AU6 and AU17 (issue 21), the window zeroed the cheek and chin moves on every
    dev face (median shares 0.85-0.87) and the seam reached 5."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parent.parent / "benchmarks" / "expression_share.py"
    spec = importlib.util.spec_from_file_location("expression_share", path)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    rows = bench.table(bench.DEV, mode=mode)
    assert len(rows) == 4 * len(dev_faces)
    bad = []
    seams = []
    for name, preset, lim, free, _cut, seam in rows:
        need = min(0.9, free) - 0.01
        if lim < need:
            bad.append((name, preset, round(lim, 2), round(free, 2)))
        if seam > 4:
            seams.append((name, preset, seam))
    assert not bad, bad
    assert not seams, seams             # the outline seam of issue 21: at most 4 grey levels


def test_a_smile_is_not_smiled_again(fp):
    """AU12 lifts the corners to CORNER_LIFT lip lengths above the mouth's centre: a mouth
    whose corners sit at its centre's height gets the whole table, one that already smiles
    (corners raised) the rest of the way only, in the same direction; the move is part of
    the expression (its table), so the share does not count it as cut. The field survives a
    JSON round trip."""
    from facegen.deformation.expressions import CORNER_LIFT, Expression, organ_units

    e = EXPRESSIONS["lip_corner_pull"]
    pts = dict(fp)
    y = pts["mouth_center"][1]
    for s in ("r", "l"):
        pts[f"mouth_{s}_corner"] = (pts[f"mouth_{s}_corner"][0], y)
    lip = organ_units(pts)[("lip_length", "")]
    flat = np.array(e.displacements(pts)["mouth_r_corner"])
    assert -flat[1] == pytest.approx(0.26 * lip)
    smiling = dict(pts)
    for s in ("r", "l"):
        smiling[f"mouth_{s}_corner"] = (pts[f"mouth_{s}_corner"][0], y - 0.15 * lip)
    lip2 = organ_units(smiling)[("lip_length", "")]
    d = np.array(e.displacements(smiling)["mouth_r_corner"])
    assert -d[1] == pytest.approx((CORNER_LIFT - 0.15) * lip2, rel=1e-6)
    assert d[0] / d[1] == pytest.approx(flat[0] / flat[1])        # the same direction
    assert np.allclose(e.displacements(smiling, limits=False)["mouth_r_corner"], d)
    high = dict(smiling)
    high["mouth_r_corner"] = (smiling["mouth_r_corner"][0], y - 0.4 * lip)
    assert "mouth_r_corner" not in e.displacements(high)
    back = Expression.from_json(e.to_json())
    assert back.moves[0].up_to == ("mouth_center", CORNER_LIFT)
    assert np.allclose(back.displacements(smiling)["mouth_r_corner"], d)
