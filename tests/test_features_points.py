"""The point rules of facegen.analysis.features on hand-made masks, and the stages on one face."""

from __future__ import annotations

import numpy as np
import pytest

import facegen
from facegen import FeatureNotFoundError
from facegen.analysis.features import brows as B
from facegen.analysis.features import eyes as E
from facegen.analysis.features import mouth as Mo
from facegen.analysis.features import nose as N
from facegen.points import LOCATED_POINTS


def ellipse(h, w, cx, cy, ax, ay):
    yy, xx = np.mgrid[:h, :w]
    return ((xx - cx) / ax) ** 2 + ((yy - cy) / ay) ** 2 <= 1


# --- eyes -------------------------------------------------------------------------------
def test_eye_points_of_an_almond():
    m = ellipse(30, 50, 25, 15, 15, 5)
    p = E.eye_points_of_mask(m, inner_is_right=True)
    assert p["inner"] == (40.0, 15.0) and p["outer"] == (10.0, 15.0)
    assert p["top"] == (25.0, 10.0) and p["bottom"] == (25.0, 20.0)
    q = E.eye_points_of_mask(m, inner_is_right=False)
    assert q["inner"] == (10.0, 15.0) and q["outer"] == (40.0, 15.0)


def test_eye_rule_1_cuts_a_brow_merged_on_top():
    m = ellipse(60, 50, 25, 40, 15, 5)        # the eye: 30 wide, 10 high, at row 40
    m[5:36, 20:31] = True                     # a brow/shadow joined above it
    p = E.eye_points_of_mask(m, inner_is_right=True)
    assert p["bottom"][1] - p["top"][1] > 2 / 3 * 30
    q, changed = E.eye_rule_1(m, p, inner_is_right=True, max_height_to_width=2 / 3)
    assert changed and q["bottom"][1] - q["top"][1] <= 2 / 3 * 30 + 1      # the paper's 2/3
    assert 29 <= q["top"][1] <= 31 and q["bottom"][1] == 45.0
    q, changed = E.eye_rule_1(m, p, inner_is_right=True)                    # default 0.5
    assert changed and q["top"][1] == 32.0 and q["bottom"][1] == 45.0
    # centred on the EyeMap's eye centre rather than on the corners' row
    q, _ = E.eye_rule_1(m, p, inner_is_right=True, center_y=42.0)
    assert q["top"][1] == 34.0                      # floor(42 - 7.5)
    same, changed = E.eye_rule_1(ellipse(30, 50, 25, 15, 15, 5),
                                 E.eye_points_of_mask(ellipse(30, 50, 25, 15, 15, 5),
                                                      inner_is_right=True),
                                 inner_is_right=True)
    assert not changed


def test_eye_rule_2_rescans_the_corners_between_the_lids():
    m = ellipse(40, 60, 25, 20, 15, 5)
    m[28:31, 38:50] = True                    # a shadow below the inner corner, reaching out
    p = E.eye_points_of_mask(m, inner_is_right=True)
    assert p["inner"][1] > p["bottom"][1] or p["inner"][0] == 49
    q, changed = E.eye_rule_2(m, p, inner_is_right=True)
    assert changed
    assert p["top"][1] <= q["inner"][1] <= p["bottom"][1]
    assert q["inner"][0] == 40.0


def test_eye_rule_3_keeps_the_inner_corner():
    m = ellipse(30, 80, 40, 15, 30, 4)        # 60 wide, 8 high: too wide for 2.5 and 4
    p = E.eye_points_of_mask(m, inner_is_right=True)
    h = p["bottom"][1] - p["top"][1]
    q, changed = E.eye_rule_3(m, p, inner_is_right=True, max_width_to_height=2.5)
    assert changed and q["inner"] == p["inner"]
    assert q["outer"][0] == pytest.approx(p["inner"][0] - 2.5 * h)
    assert q["top"][0] == pytest.approx(0.5 * (q["inner"][0] + q["outer"][0]))
    _, changed = E.eye_rule_3(m, p, inner_is_right=True, max_width_to_height=np.inf)
    assert not changed


def test_eye_centers_pick_the_level_symmetric_pair():
    class F:
        center = (50.0, 50.0)
        width = 100.0

    em = np.ones((40, 100), np.float32)
    nonskin = np.zeros((40, 100), bool)
    for x, y, v in ((30, 20, 6.0), (70, 21, 6.0), (70, 5, 9.0)):   # eyes + a hair blob
        em[y - 2:y + 3, x - 3:x + 4] = v
        nonskin[y - 2:y + 3, x - 3:x + 4] = True
    r, l = E.find_eye_centers(em, nonskin, F, (0, 0, 100, 40))
    # a seed within the 12-px averaging window of the blob, and not the brighter hair blob
    assert abs(r[0] - 30) <= 4 and abs(r[1] - 20) <= 2
    assert abs(l[0] - 70) <= 4 and abs(l[1] - 21) <= 2


# --- brows ------------------------------------------------------------------------------
def test_brow_points_of_an_arc():
    m = np.zeros((20, 40), bool)
    cols = np.arange(5, 35)
    top = (8 + ((cols - 15) / 10.0) ** 2).astype(int)
    for c, t in zip(cols, top, strict=True):
        m[t:t + 3, c] = True
    p = B.brow_points_of_mask(m, inner_is_right=True, end_y="lowest", end_columns=1,
                              top_tie="ear", top_span=1.0)     # the paper's rule
    assert p["top"] == (6.0, 8.0)                  # highest pixel; ties -> nearest the ear
    assert B.brow_points_of_mask(m, inner_is_right=False, top_tie="ear",
                                 top_span=1.0)["top"] == (24.0, 8.0)
    assert B.brow_points_of_mask(m, inner_is_right=True, top_tie="middle",
                                 top_span=1.0)["top"] == (15.0, 8.0)
    assert p["outer"] == (5.0, float(top[0] + 2))
    assert p["inner"] == (34.0, float(top[-1] + 2))
    q = B.brow_points_of_mask(m, inner_is_right=True, end_y="middle", end_columns=1)
    assert q["inner"][1] == top[-1] + 1


def test_lowest_runs_drop_hair_above_a_gap():
    m = np.zeros((10, 3), bool)
    m[0:3, :] = True       # hair
    m[6:8, 0] = True       # brow in column 0
    r = B.lowest_runs(m)
    assert r[6:8, 0].all() and not r[0:3, 0].any()
    assert r[0:3, 1].all()   # no brow in that column: its only run stays


def test_brow_rules_one_to_five():
    mask = np.zeros((60, 60), bool)
    mask[20:24, 12:48] = True
    eye = {"inner": (40.0, 45.0), "outer": (20.0, 45.0), "top": (30.0, 41.0),
           "bottom": (30.0, 49.0)}
    pts = {"inner": (36.0, 43.0), "outer": (24.0, 15.0), "top": (55.0, 2.0)}
    steps = dict(B.brow_rules(mask, pts, eye, inner_is_right=True, max_gap_eye_heights=3.0,
                              min_width_to_eye=1.0))
    assert steps["brow rule 1"] == {"inner": (36.0, 40.0)}          # below the eye top
    assert steps["brow rule 2"] == {"inner": (40.0, 40.0), "outer": (20.0, 15.0)}
    assert steps["brow rule 3"]["top"] == (pytest.approx(30.0, abs=0.6), 20.0)
    assert steps["brow rule 4"] == {}                               # 21 px <= 3 x 8
    assert steps["brow rule 5"] == {"outer": (20.0, 23.0)}          # above the top: down
    hair = dict(B.brow_rules(mask, {"inner": (40.0, 30.0), "outer": (20.0, 30.0),
                                    "top": (30.0, 1.0)}, eye, inner_is_right=True))
    assert hair["brow rule 4"]["top"][1] == 20.0                    # 40 px > 24: the brow


# --- mouth ------------------------------------------------------------------------------
def test_mouth_points_of_a_lip_ellipse():
    m = ellipse(40, 80, 40, 20, 30, 8)
    p = Mo.mouth_points_of_mask(m)
    assert p["r_corner"] == (10.0, 20.0) and p["l_corner"] == (70.0, 20.0)
    assert p["top"] == (40.0, 12.0) and p["bottom"] == (40.0, 28.0)
    assert p["center"] == (40.0, 20.0)
    assert p["r_upper"][0] == 25.0 and p["r_lower"][0] == 25.0 and p["l_upper"][0] == 55.0
    dy = 8 * np.sqrt(1 - (15 / 30) ** 2)
    assert p["r_upper"][1] == pytest.approx(20 - dy, abs=1)
    assert p["l_lower"][1] == pytest.approx(20 + dy, abs=1)


def test_mouth_mask_joins_two_lips_and_fills_the_teeth():
    mm = np.zeros((40, 80), np.float32)
    mm[10:15, 20:60] = 1.0             # upper lip
    mm[22:27, 22:58] = 0.9             # lower lip, 7 px below
    mm[30:33, 70:78] = 0.3             # weak blob elsewhere: below the low threshold? no
    one = Mo.mouth_mask(mm, lip_gap=0)
    assert one[12, 40] and not one[24, 40]
    both = Mo.mouth_mask(mm, lip_gap=8)
    assert both[12, 40] and both[24, 40] and both[18, 40]     # teeth between them filled
    assert not both[31, 74]


def test_mouth_mask_hysteresis():
    mm = np.zeros((20, 40), np.float32)
    mm[8:12, 5:20] = 1.0
    mm[8:12, 20:35] = 0.3              # the fainter half of the same lip
    assert Mo.mouth_mask(mm, low_threshold=0.25)[10, 30]
    assert not Mo.mouth_mask(mm, low_threshold=0.5)[10, 30]


# --- nose -------------------------------------------------------------------------------
def test_nostrils_midpoint_and_lowest_row():
    g = np.full((30, 60), 180, np.uint8)
    g[10:15, 18:24] = 20
    g[11:17, 36:42] = 25
    x, y = N.nostrils(g, percentile=5)
    assert x == pytest.approx(0.5 * (20.5 + 38.5)) and y == 16.0


def test_wings_are_the_outermost_edges_lowest_first():
    e = np.zeros((30, 60), bool)
    e[10:20, 15] = True                # right wing contour, lowest pixel at 19
    e[12:18, 44] = True
    e[5:20, 30] = True                 # the centre column itself is skipped
    r, l = N.wing_points(e, (30, 20), half_width=20, rows_above=15)
    assert r == (15.0, 19.0) and l == (44.0, 17.0)


def test_bridge_points_are_the_outermost_strong_edges():
    s = np.zeros((20, 60), np.float32)
    s[:, 22] = 40
    s[:, 37] = -50
    s[:, 30] = 5                       # weak ridge texture
    r, l = N.bridge_points(s, 10, (10, 50), threshold=0.5)
    assert r == (22.0, 10) and l == (37.0, 10)


# --- the stages on a synthetic face ------------------------------------------------------
@pytest.fixture(scope="module")
def easy_face():
    from facegen.tools.synthetic import render_face

    return render_face(seed=3)


def test_stages_find_every_point_with_a_trace(easy_face):
    a = facegen.analyze(easy_face.image, facegen.Params.classic())   # the rules alone
    assert a.ok and not a.missing if hasattr(a, "missing") else a.ok
    assert a.points.missing(LOCATED_POINTS) == []
    for name in LOCATED_POINTS:
        meta = a.points.meta[name]
        assert meta.source == "rule" and meta.rule, name
        steps = a.trace_of(name)
        assert steps and steps[0].action == "candidate", name
        assert steps[-1].xy is not None
    assert {"eye rule 1", "eye rule 2", "eye rule 3"} <= {t.rule for t in a.trace}
    assert {f"brow rule {k}" for k in range(1, 6)} <= {t.rule for t in a.trace}
    for key in ("eye_band", "brow_r_box", "brow_l_box", "mouth_box", "nose_box"):
        x0, y0, x1, y1 = a.info[key]
        assert x1 > x0 and y1 > y0, key
    for key in ("eye_mask", "brow_mask", "mouth_mask", "nose_band"):
        assert a.maps[key].dtype == bool and a.maps[key].any(), key
        assert a.maps[key].shape == easy_face.image.shape[:2]
    # a located point moved by a rule keeps its history: the last step is where it is
    for name in LOCATED_POINTS:
        assert a.trace_of(name)[-1].xy == pytest.approx(a.points[name])


def test_partial_result_when_the_eyes_give_up(easy_face):
    params = facegen.Params.classic().replace(eyes={"search_fraction": 0.01,
                                                      "max_fraction": 0.01})
    with pytest.raises(FeatureNotFoundError) as info:
        facegen.analyze(easy_face.image, params)
    assert info.value.feature == "eyes" and info.value.rule == "eye band"
    a = facegen.analyze(easy_face.image, params, partial=True)
    assert [e.feature for e in a.errors][:2] == ["eyes", "brows"]
    assert all(a.points.get(f"mouth_{k}") for k in ("r_corner", "top", "bottom"))
    assert "eye_r_inner" not in a.points
    assert any(t.action == "gave up" and t.rule == "eye band" for t in a.trace)


# --- the helpers that go beyond the paper -------------------------------------------------
def test_sclera_is_brighter_than_the_skin_around_it():
    g = np.full((10, 20), 120, np.uint8)
    g[4:6, 5:15] = 150            # +30: sclera
    g[7, 5:15] = 140              # +20: not enough for delta 25
    skin = g == 120
    m = E.sclera_mask(g, skin, delta=25)
    assert m[4:6, 5:15].all() and not m[7].any() and m.sum() == 20


def test_teeth_are_bright_and_colourless():
    rgb = np.array([[[240, 235, 225], [150, 150, 150], [149, 149, 149], [240, 150, 140]]],
                   np.uint8)
    assert Mo.teeth_mask(rgb)[0].tolist() == [True, True, False, False]


def test_corner_follows_a_thin_crease_not_a_beard():
    g = np.full((30, 60), 200, np.uint8)
    g[15, 30:50] = 60            # a crease running right from the corner at x = 30
    c = np.zeros_like(g, bool)
    x, y = Mo.extend_corner(g, c, (30.0, 15.0), 1, reach=40, rows=2, dark=120)
    assert (x, y) == (49.0, 15.0)
    g[5:26, 40:60] = 60          # a beard from x = 40: dark far above and below
    x, _ = Mo.extend_corner(g, c, (30.0, 15.0), 1, reach=40, rows=2, dark=120)
    assert x == 39.0


def test_chin_is_the_drop_nearest_the_expected_row():
    class F:
        center = (20.0, 50.0)
        axes = (20.0, 60.0)

    g = np.full((120, 40), 180, np.uint8)
    g[70:, :] = 140              # chin shadow 30 px below the lip (y_from = 40)
    g[100:, :] = 30              # collar: a stronger edge further down
    e = np.zeros_like(g, bool)
    x, y = Mo.chin_point(g, e, F, 20, 40, unit=60, method="edge", search=(0.25, 1.0),
                         expected=0.5)
    assert (x, y) == (20, 70.0)        # the step at 69|70, not the stronger collar at 100
    assert Mo.chin_point(g, e, F, 20, 40, unit=60, method="region")[1] == 110.0


def _arc_scene(chin_y, collar_y, w=200, h=200, x=100.0, unit=100.0, rise=0.56):
    """Grey 200 lit face above a chin curved like a U (rising ``rise`` * dx^2 / unit), a
    shaded neck (150), and from ``collar_y`` a much darker collar curved the other way."""
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
    lift = rise * (xx - x) ** 2 / unit
    g = np.full((h, w), 200.0)
    g[yy >= chin_y - lift] = 150.0                     # the chin's U
    g[yy >= collar_y + lift] = 40.0                    # the collar's arch (bulges up)
    return g.astype(np.uint8)


def test_chin_arc_prefers_the_chin_shape_to_a_stronger_collar():
    class F:
        center = (100.0, 80.0)
        axes = (60.0, 120.0)

    g = _arc_scene(chin_y=80, collar_y=110)
    e = np.zeros_like(g, bool)
    kw = dict(unit=100.0, search=(0.15, 1.2), expected=0.6)
    # lip at 40: the chin 0.4 units below, the collar 0.7: the column rule takes the collar
    _, y_edge = Mo.chin_point(g, e, F, 100.0, 40.0, method="edge", **kw)
    _, y_arc = Mo.chin_point(g, e, F, 100.0, 40.0, method="arc", **kw)
    assert abs(y_edge - 110) <= 2
    assert abs(y_arc - 80) <= 2, y_arc
    prof = Mo.chin_arc_profile(g, 100.0, np.arange(60, 170), unit=100.0)
    assert 78 <= 60 + int(np.argmax(prof)) <= 82
    # the arch counts against: with against=0 the collar's straight middle still scores
    flat = Mo.chin_arc_profile(g, 100.0, np.array([110]), unit=100.0, against=0.0)
    arch = Mo.chin_arc_profile(g, 100.0, np.array([110]), unit=100.0, against=1.0)
    assert arch[0] < flat[0]


def test_mouth_box_below_the_eyes():
    class F:
        center = (100.0, 100.0)
        width = 100.0
        top = 40.0
        length = 110.0

    box = Mo.mouth_box(F, (300, 300), eyes=((80.0, 90.0), (120.0, 90.0)),
                       rows_from_eyes=(0.5, 1.5), half_width=0.3)
    assert box == (70, 110, 130, 150)
    paper = Mo.mouth_box(F, (300, 300), half_width=0.3, top=0.5, bottom=1.0)
    assert paper == (70, 95, 130, 150)


def test_nostrils_ignore_the_mouth():
    g = np.full((30, 60), 180, np.uint8)
    g[5:8, 20:24] = 40
    g[5:8, 36:40] = 40
    g[20:26, 10:50] = 10          # the mouth, darker and lower
    mouth = np.zeros_like(g, bool)
    mouth[20:26, 10:50] = True
    x, y = N.nostrils(g, percentile=10, exclude=mouth)
    assert x == pytest.approx(29.5) and y == 7.0


def test_brow_upper_point_in_the_middle_span():
    m = np.zeros((20, 40), bool)
    m[10:13, 5:35] = True          # the brow
    m[2:13, 33:35] = True          # hair rising at the outer end (image right, left brow)
    whole = B.brow_points_of_mask(m, inner_is_right=False, top_span=1.0)
    assert whole["top"][1] == 2.0
    mid = B.brow_points_of_mask(m, inner_is_right=False, top_span=0.7)
    assert mid["top"] == (pytest.approx(19.5, abs=0.6), 10.0)


def test_iris_map_keeps_blobs_and_drops_thin_frames():
    g = np.full((60, 100), 200, np.uint8)
    g[25:35, 20:30] = 30            # an iris, 10 px (face width 125 -> 0.08)
    g[10, 40:95] = 20               # a glasses frame, 1 px thick
    g[40:43, 40:95] = 20            # a 3 px frame bar
    m = E.iris_map(g, 125.0, iris=0.08)
    assert m.dtype == np.float32 and m.max() == pytest.approx(1.0)
    assert m[30, 25] == pytest.approx(1.0)
    assert m[10, 60] == 0 and m[41, 60] == 0
