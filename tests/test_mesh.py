"""Organ meshes and the mesh transform (facegen.deformation.mesh)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from helpers import face68, face_points

from facegen.deformation.mesh.build import build_meshes
from facegen.deformation.mesh.frame import contour_radius, face_contour, face_frame
from facegen.deformation.mesh.transform import MeshTransform, signed_areas
from facegen.deformation.mesh.triangles import EYE_TRIANGLES, MOUTH_TRIANGLES
from facegen.errors import MeshError
from facegen.params import WarpParams
from facegen.points import FeaturePoints


def test_named_triangles_refer_to_named_points():
    fp = face_points()
    for tri in EYE_TRIANGLES + MOUTH_TRIANGLES:
        for n in tri:
            assert n in fp or n.endswith("top_upper"), n


@pytest.mark.parametrize(("organs", "tilt"), [(("face",), 0.0), (("face",), 12.0),
                                             (("eyes", "mouth"), 0.0)])
def test_meshes_tile_their_region_without_overlap(organs, tilt):
    fp = face_points(tilt_deg=tilt)
    meshes = build_meshes(fp, (400, 400, 3), organs=organs)
    cover = np.zeros((800, 800), np.int32)
    for m in meshes.values():
        area = signed_areas(m.xy, m.triangles)
        assert (area > 0).all()
        ring = m.xy[[m.index(a) for a in m.anchors]].astype(np.float32)
        assert area.sum() == pytest.approx(cv2.contourArea(ring), rel=1e-5)
        for t in m.triangles:
            z = np.zeros_like(cover, np.uint8)
            cv2.fillPoly(z, [np.rint(m.xy[t] * 2).astype(np.int32)], 1)
            cover += z
    # two separate organ meshes never overlap (eroded to ignore shared edges)
    inner = cv2.erode((cover > 1).astype(np.uint8), np.ones((5, 5), np.uint8))
    assert inner.sum() == 0


def test_mesh_has_the_paper_eyelid_triangles_and_a_ring():
    m = build_meshes(face_points(), (400, 400, 3))["face"]
    names = {frozenset(t) for t in m.triangle_names}
    # Figure 9: brow start, eye corner, eye upper point
    assert frozenset(("brow_r_inner", "eye_r_top", "eye_r_inner")) in names
    # the eye split along the corner line
    assert frozenset(("eye_r_outer", "eye_r_top", "eye_r_inner")) in names
    assert frozenset(("eye_r_outer", "eye_r_inner", "eye_r_bottom")) in names
    assert len(m.anchors) == 24
    # the boundary points of the paper's mesh are strictly inside the ring
    ring = m.xy[[m.index(a) for a in m.anchors]].astype(np.float32)
    for n in m.boundary:
        assert cv2.pointPolygonTest(ring, tuple(map(float, m.xy[m.index(n)])), True) > 1


def test_brow_headroom_lifts_upper_points():
    fp = face_points()
    m = build_meshes(fp, (400, 400, 3), brow_headroom=0.3)["face"]
    length = np.hypot(*(fp.xy("brow_r_outer") - fp.xy("brow_r_inner")))
    up = m.xy[m.index("brow_r_inner_upper")]
    assert fp.xy("brow_r_inner")[1] - up[1] >= 0.3 * length - 1e-9
    m0 = build_meshes(fp, (400, 400, 3), brow_headroom=0.02)["face"]
    assert m0.xy[m0.index("brow_r_inner_upper")][1] == pytest.approx(fp["brow_r_inner_upper"][1])


def test_missing_point_is_named():
    fp = face_points().without(["mouth_r_below"])
    with pytest.raises(MeshError, match="mouth_r_below") as e:
        build_meshes(fp, (400, 400, 3))
    assert e.value.point == "mouth_r_below"


def test_transform_affines_map_vertices_and_inverse():
    src = np.array([[0, 0], [10, 0], [0, 10], [10, 10]], float)
    dst = src + [[0, 0], [2, 1], [0, 0], [1, -1]]
    tri = np.array([[0, 1, 2], [1, 3, 2]])
    t = MeshTransform(src, dst, tri)
    assert t.affines.shape == (2, 2, 3)
    np.testing.assert_allclose(t(src), dst, atol=1e-9)
    np.testing.assert_allclose(t.inverse(dst), src, atol=1e-9)
    # the (t, s) construction of section 2.4 by hand, in triangle 0
    p = np.array([3.0, 2.0])
    a, b, c = dst[tri[0]]
    ts = np.linalg.solve(np.stack([b - a, c - a], 1), p - a)
    a2, b2, c2 = src[tri[0]]
    np.testing.assert_allclose(t.inverse(p[None])[0], a2 + ts[0] * (b2 - a2) + ts[1] * (c2 - a2))
    assert np.isnan(t(np.array([[50.0, 50.0]]))).all()


def test_transform_refuses_folds_and_degenerate_triangles():
    src = np.array([[0, 0], [10, 0], [0, 10]], float)
    with pytest.raises(MeshError) as e:
        MeshTransform(src, src + [[0, 0], [0, 0], [0, -20]], [[0, 1, 2]],
                      names=["a", "b", "c"])
    assert e.value.point == "c" and "folds" in str(e.value)
    with pytest.raises(MeshError, match="degenerate"):
        MeshTransform(np.array([[0, 0], [5, 5], [10, 10]], float), src, [[0, 1, 2]])
    ok = MeshTransform(src, src + [[0, 0], [0, 0], [0, -5]], [[0, 1, 2]])
    assert ok.moved.tolist() == [True]


def test_face_contour_passes_the_brow_ends_and_the_chin():
    fp = dict(face_points().items())
    u, v = face_frame(fp)
    c, a, b = face_contour(fp)
    # brow ends 110 and 290, the chin (face_bottom: the mean of jaw points 7-9) at x
    # 199.8 -> half widths 89.8 and 90.2 either side of it; eye corners at y 150 and 151
    # -> eye line 150.5, chin y 300: the centre 0.2 x 149.5 above the eye line, the half
    # height 1.2 x 149.5
    cx = fp["face_bottom"][0]
    assert cx == pytest.approx(199.8)
    assert a == pytest.approx((cx - 110, 290 - cx))
    assert c == pytest.approx([cx, 150.5 - 0.2 * 149.5])
    assert b == pytest.approx(1.2 * 149.5)
    assert contour_radius(np.array([[cx, 300.0]]), (c, a, b), u, v)[0] == pytest.approx(1)
    # across at the centre's height, and on each side of the chin
    assert contour_radius(np.array([[110.0, c[1]], [295.0, c[1]]]), (c, a, b), u, v) == \
        pytest.approx([1.0, (295 - cx) / (290 - cx)])
    assert contour_radius(np.array([[cx, 299.0], [cx, 301.0]]), (c, a, b), u, v)[0] < 1
    # a point 60 px out at 3/4 of the height: (60/90.2)^2.5 + 0.75^2.5
    r = contour_radius(c + 60 * u + 0.75 * b * v, (c, a, b), u, v)[0]
    assert r == pytest.approx(((60 / (290 - cx)) ** 2.5 + 0.75 ** 2.5) ** 0.4)
    # a turned face: the chin nearer one brow end, the outline follows it
    fp["face_bottom"] = (150.0, 300.0)
    c, a, b = face_contour(fp)
    assert a == pytest.approx((40.0, 140.0))
    assert contour_radius(np.array([[110.0, c[1]], [290.0, c[1]], [150.0, 300.0]]),
                          (c, a, b), u, v) == pytest.approx([1.0, 1.0, 1.0])


@pytest.mark.parametrize("tilt", [0.0, 12.0])
def test_fixed_points_beside_and_below_the_mouth_stay_inside_the_face(tilt):
    """The ring, the cheek points and Table 1's points below the mouth lie inside the jaw, so
    the displacement does not reach the face outline or the background."""
    fp = dict(face_points(tilt_deg=tilt).items())
    u, v = face_frame(fp)
    contour = face_contour(fp)
    m = build_meshes(fp, (400, 400, 3))["face"]
    # from the mouth corners down (higher up, beside the points below the eyes at the brow
    # ends, the ring must clear those)
    corner = min(np.dot(fp[f"mouth_{s}_corner"], v) for s in "rl")
    fixed = list(m.anchors) + ["mouth_r_cheek", "mouth_l_cheek", "mouth_r_below",
                               "mouth_l_below"]
    xy = m.xy[[m.index(n) for n in fixed]]
    low = xy @ v >= corner - 1e-6
    assert low.sum() >= 10
    r = contour_radius(xy, contour, u, v)
    assert (r[low] <= WarpParams.contour_scale + 1e-6).all()
    assert (r[len(m.anchors):] <= WarpParams.contour_scale - WarpParams.contour_band
            + 1e-6).all()
    # without the bound the same anchors lie beyond the face contour
    free = build_meshes(fp, (400, 400, 3), contour_scale=np.inf)["face"]
    r_free = contour_radius(free.xy[[free.index(n) for n in free.anchors]], contour, u, v)
    assert r_free.max() > 1.2


def _slanted_brow_centre():
    """The brief's easy_0001 right brow: the centre well out from under the upper point."""
    pts = dict(face_points().items())
    (xo, yo), (xi, yi) = pts["brow_r_outer"], pts["brow_r_inner"]
    y, length = 0.5 * (yo + yi), xi - xo
    assert length > 0
    # easy_0001 (46 px brow): top 30.1 px from the end, 7.2 px up; centre 23 px, 2.4 px up
    top = (xo + 0.654 * length, y - 0.157 * length)
    pts.update({"brow_r_inner": (xi, y), "brow_r_outer": (xo, y), "brow_r_top": top,
                "brow_r_inner_upper": (xi, top[1]), "brow_r_outer_upper": (xo, top[1]),
                "brow_r_center": (xo + 0.5 * length, y - 0.052 * length)})
    return pts


def test_brow_diagonal_avoids_the_sliver_that_folds_when_frowning():
    pts = _slanted_brow_centre()
    names = {frozenset(t) for t in build_meshes(pts, (400, 400, 3))["face"].triangle_names}
    # the sliver between the brow upper point, the centre and the inner upper point is gone:
    # the quad top - inner_upper - inner - centre is split along top - inner instead
    assert frozenset(("brow_r_top", "brow_r_inner_upper", "brow_r_center")) not in names
    assert frozenset(("brow_r_top", "brow_r_inner_upper", "brow_r_inner")) in names
    assert frozenset(("brow_r_top", "brow_r_inner", "brow_r_center")) in names
    # a flip keeps the number of triangles (and build_meshes checks that they tile)
    m = build_meshes(pts, (400, 400, 3))["face"]
    assert len(m.triangles) == len(build_meshes(face_points(), (400, 400, 3))["face"].triangles)


def test_frown_moves_on_the_slanted_brow_without_folding():
    from facegen.deformation.expressions import EXPRESSIONS
    from facegen.deformation.mesh.build import _brow_diagonals

    pts = _slanted_brow_centre()
    # angry's frown weight (1.5): the brow starts stop at FROWN_KEEP_GAP, the rest goes down
    disp = EXPRESSIONS["frown"].displacements(pts, intensity=1.5)
    m = build_meshes(pts, (400, 400, 3))["face"]
    dst = m.target(disp)
    MeshTransform.from_mesh(m, dst)                      # no MeshError
    # the fixed split folds: the top and the centre move by one vector across the line
    # from the centre through the top to the (fixed) inner upper point
    tri = [(m.index(a), m.index(b), m.index(c)) for a, b, c in
           [("brow_r_top", "brow_r_inner_upper", "brow_r_center")]]
    before, after = signed_areas(m.xy, np.array(tri)), signed_areas(dst, np.array(tri))
    assert np.sign(before[0]) != np.sign(after[0]) or abs(after[0]) < 0.01 * abs(before[0])
    assert len(_brow_diagonals(EYE_TRIANGLES, {})) == len(EYE_TRIANGLES)


# --- rolled, turned and cropped faces ------------------------------------------------------

def _rotate(xy, deg, c=(200.0, 200.0)):
    a = np.deg2rad(deg)
    rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    return (np.asarray(xy, float) - c) @ rot.T + c


@pytest.mark.parametrize("deg", [25.0, 45.0, -45.0])
def test_correction_points_turn_with_a_rolled_face(deg):
    """Table 1 in image axes put a 45-degree face's brow upper points beside the eyes (the
    mesh overlapped itself); in the face frame they turn with the face."""
    from facegen.deformation.mesh.build import frame_corrections
    from facegen.points import CORRECTION_POINTS

    fp0 = face_points()
    upright = frame_corrections(dict(fp0.items()))
    located = {n: tuple(_rotate(p, deg)) for n, p in fp0.items() if n not in CORRECTION_POINTS}
    rolled = frame_corrections(dict(FeaturePoints(located).with_corrections().items()))
    for n in ("brow_r_inner_upper", "brow_l_outer_upper", "brow_r_center", "eye_l_below_outer",
              "mouth_r_below"):
        np.testing.assert_allclose(rolled[n], _rotate(upright[n], deg), atol=1e-6)
    # a correction point moved by hand is kept
    fp = dict(face_points(tilt_deg=deg).items())
    fp["brow_r_center"] = (fp["brow_r_center"][0] + 3, fp["brow_r_center"][1])
    assert np.allclose(frame_corrections(fp)["brow_r_center"], fp["brow_r_center"])
    m = build_meshes(FeaturePoints.from_ibug68(face68(tilt_deg=deg)).with_corrections(),
                     (400, 400, 3))["face"]
    assert (signed_areas(m.xy, m.triangles) > 0).all()


@pytest.mark.parametrize("side", ["r", "l"])
def test_a_turned_face_keeps_its_triangles_the_right_way_round(side):
    """One side foreshortened about the nose tip to 1:4: the near bridge point (the 68-point
    estimate lands beyond the eye corner) and the cheek point (pulled in past the corner by
    a symmetric outline) turned triangles over."""
    from face_cases import FaceFrame, turn

    p68 = face68()
    turned = turn(FaceFrame("hand", p68), p68, 4, side)
    up = build_meshes(face_points(), (400, 400, 3))["face"]
    m = build_meshes(FeaturePoints.from_ibug68(turned).with_corrections(), (400, 400, 3))["face"]
    inner = [t for t in up.triangle_names if not any("_ring_" in n for n in t)]
    for t in inner:
        a = [m.xy[m.index(n)] for n in t]
        b = [up.xy[up.index(n)] for n in t]
        sa = signed_areas(np.array(a), np.array([[0, 1, 2]]))[0]
        sb = signed_areas(np.array(b), np.array([[0, 1, 2]]))[0]
        assert np.sign(sa) == np.sign(sb), t


def test_anchors_may_lie_beyond_a_tight_crop():
    """The ring was clipped to the image, which collapsed anchors onto the border of a tight
    crop (a degenerate triangle); off the image they are harmless (they never move)."""
    p68 = face68()
    lo = p68.min(axis=0)
    crop = p68 - lo + 2                       # jaw and brows 2 px from the left and top
    hi = crop.max(axis=0)
    shape = (int(hi[1]) + 3, int(hi[0]) + 3, 3)
    m = build_meshes(FeaturePoints.from_ibug68(crop).with_corrections(), shape)["face"]
    ring = m.xy[[m.index(a) for a in m.anchors]]
    assert (ring < 0).any()                    # beyond the border ...
    assert (signed_areas(m.xy, m.triangles) > 0).all()   # ... and a valid mesh


def test_a_bridge_point_beyond_the_eye_corner_is_moved_inside():
    from facegen.deformation.mesh.build import _bridge_inside

    fp = {n: np.asarray(p, float) for n, p in face_points().items()}
    u, _ = face_frame(fp)
    # a near side foreshortened: the right bridge point estimated beyond the eye's corner
    fp["nose_r_bridge"] = fp["eye_r_inner"] + np.array([-4.0, 20.0])
    out = _bridge_inside(fp, u)
    ridge = 0.5 * (fp["nose_r_bridge"] + fp["nose_l_bridge"]) @ u
    corner = fp["eye_r_inner"] @ u
    assert corner < out["nose_r_bridge"] @ u < ridge
    assert out["nose_r_bridge"][1] == pytest.approx(fp["nose_r_bridge"][1])   # across only
    assert np.array_equal(out["nose_l_bridge"], fp["nose_l_bridge"])
    # where it is inside already, nothing moves
    fine = {n: np.asarray(p, float) for n, p in face_points().items()}
    assert all(np.array_equal(_bridge_inside(fine, u)[n], fine[n]) for n in fine)
