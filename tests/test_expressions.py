"""Expressions of Tables 2-5 (facegen.deformation.expressions)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import face_points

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
    for n in ("happy", "sad", "angry", "tired", "frown", "brow_raise", "corners_up",
              "corners_down", "eye_close", "lower_lid_raise"):
        assert n in EXPRESSIONS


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
    # the brows (at 0.4 angry kept only half its table on real faces)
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


def test_happy_is_corners_up_plus_slightly_lower_lids(fp):
    d = EXPRESSIONS["happy"].displacements(fp)
    lower = organ_units(fp)[("lower_lid", "r")]
    assert d["eye_r_bottom"][1] == pytest.approx(-0.6 * SLIGHTLY * lower)
    assert not any(n.startswith("brow") for n in d)


def test_composition_and_json_round_trip(fp, tmp_path):
    e = EXPRESSIONS["happy"] + EXPRESSIONS["frown"].scaled(0.5)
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


# --- presets that read as their names -------------------------------------------------------

def test_angry_brows_down_and_in_lids_narrowed_lips_pressed(fp):
    from facegen.deformation.expressions import ANGRY_FROWN, ANGRY_LOWER_LIDS

    d = EXPRESSIONS["angry"].displacements(fp)
    frown = EXPRESSIONS["frown"].displacements(fp, intensity=1.0)
    w = np.hypot(*(fp.xy("brow_r_outer") - fp.xy("brow_r_inner")))
    # the brow starts go down ANGRY_FROWN x Table 2's 1/7 and in as far as the gap allows
    assert d["brow_r_inner"][1] == pytest.approx(ANGRY_FROWN * w / 7)
    assert d["brow_r_inner"][0] >= frown["brow_r_inner"][0] > 0
    # upper lids down, lower lids up: the eye narrows from both sides
    assert d["eye_r_top"][1] > 0 and d["eye_r_bottom"][1] < 0
    lower = organ_units(fp)[("lower_lid", "r")]
    assert d["eye_r_bottom"][1] == pytest.approx(-0.6 * ANGRY_LOWER_LIDS * lower)
    # lips pressed: the upper lip comes down towards the lip line, the lower sides up (so
    # the lips thin), while the lip line goes down as the paper says (corners_down lightly)
    top_gap = fp.xy("mouth_center")[1] - fp.xy("mouth_top")[1]
    assert 0 < d["mouth_top"][1] < top_gap
    assert d["mouth_r_upper"][1] > 0
    cd = EXPRESSIONS["corners_down"].displacements(fp, intensity=0.5)
    assert d["mouth_r_lower"][1] < cd["mouth_r_lower"][1]
    assert d["mouth_r_corner"] == pytest.approx(cd["mouth_r_corner"])


def test_without_limits_is_the_table(fp):
    e = EXPRESSIONS["angry"]
    free = e.displacements(fp, limits=False)
    w = np.hypot(*(fp.xy("brow_r_outer") - fp.xy("brow_r_inner")))
    from facegen.deformation.expressions import ANGRY_FROWN

    np.testing.assert_allclose(free["brow_r_inner"], ANGRY_FROWN * np.array([w / 4, w / 7]))
    lim = e.displacements(fp)
    assert set(lim) <= set(free)


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["triangles", "smooth"])
def test_dev_faces_presets_apply_their_tables(dev_faces, mode):
    """benchmarks/expression_share.py: the share of each preset's table applied on each
    dev face; happy, sad, tired: at least 0.9 wherever the folds alone allow 0.9 (else
    within 0.1 of what they allow); angry, whose brow starts stop at FROWN_KEEP_GAP of
    their gap (squeezed further, the strip between them shows a seam long before it
    folds): within 0.2 of what the folds allow and at least 0.55 (measured 0.60-0.76
    against 0.72-0.95)."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parent.parent / "benchmarks" / "expression_share.py"
    spec = importlib.util.spec_from_file_location("expression_share", path)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    rows = bench.table(bench.DEV, mode=mode)
    assert len(rows) == 4 * len(dev_faces)
    bad = []
    for name, preset, lim, free, _ in rows:
        need = max(0.55, free - 0.2) if preset == "angry" else min(0.9, free - 0.1)
        if lim < need:
            bad.append((name, preset, round(lim, 2), round(free, 2)))
    assert not bad, bad
