"""facegen.analysis.working: the working resolution (a large photo cropped and scaled about
its face, a tilted face turned upright) and the mapping back to the photo's pixels."""

from __future__ import annotations

import numpy as np
import pytest

import facegen
from facegen.analysis.candidates import FaceCandidate
from facegen.analysis.consistency import MEAN_SHAPE
from facegen.analysis.working import WorkGeometry, working_geometry
from facegen.params import Params, WorkParams
from facegen.tools.synthetic import render_face


@pytest.fixture(scope="module", params=[20.0, -35.0])
def tilted(request):
    """A synthetic face tilted by 20 degrees (its eye line falls to the image's right) or
    -35 (rising): the upright cascades find neither, the turned copies both."""
    import cv2

    roll = request.param
    f = render_face(9, width=600, height=600)
    m = cv2.getRotationMatrix2D((299.5, 299.5), -roll, 1.0)
    img = cv2.warpAffine(f.image, m, (600, 600), flags=cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_REPLICATE)
    pts = f.points.mapped(lambda xy: tuple(m @ np.array([xy[0], xy[1], 1.0])))
    return img, pts, roll


@pytest.fixture(scope="module")
def big_face():
    """One synthetic face at 2400x3000 px (above work.max_size): cropped and scaled. Drawn at
    1200x1500 and enlarged 2x (drawing it at full size takes ten times as long; the working
    copy is a fifth of that size either way), its truth mapped with the pixels."""
    import types

    import cv2

    f = render_face(5, width=1200, height=1500)
    image = cv2.resize(f.image, (2400, 3000), interpolation=cv2.INTER_CUBIC)
    mask = cv2.resize(f.mask.astype(np.uint8), (2400, 3000),
                      interpolation=cv2.INTER_NEAREST).astype(f.mask.dtype)
    # the renderer's pixel i has its centre at i; cv2.resize's centres: 2 i + 0.5
    points = f.points.mapped(lambda xy: (2 * xy[0] + 0.5, 2 * xy[1] + 0.5),
                             image={"width": 2400, "height": 3000})
    return types.SimpleNamespace(image=image, points=points, mask=mask)


def test_small_photos_are_analysed_as_they_are():
    f = render_face(2)                                     # 512x640: the paper's sizes
    a = facegen.analyze(f.image, Params.classic())
    assert a.scale == 1.0 and a.origin == (0, 0) and a.work_image is f.image
    b = facegen.analyze(f.image, Params.classic().replace(work={"enabled": False}))
    assert dict(a.points) == dict(b.points)
    assert all(np.array_equal(a.maps[k], b.maps[k]) for k in ("skin", "cleaned", "eyemap"))


def test_large_photo_runs_at_working_size(big_face):
    f = big_face
    a = facegen.analyze(f.image)
    wh, ww = a.work_image.shape[:2]
    assert a.scale < 0.5 and max(ww, wh) < 1000
    assert a.maps["skin"].shape == (wh, ww) and a.maps["eyemap"].shape == (wh, ww)
    # points, face region and trace in the photo's own pixels
    d = np.linalg.norm(np.subtract(f.points["eye_l_outer"], f.points["eye_r_outer"]))
    err = np.mean([np.linalg.norm(np.subtract(a.points[n], f.points[n])) for n in MEAN_SHAPE])
    assert err < 0.04 * d, err / d
    assert a.face.contains(f.points.array()).mean() > 0.95
    assert a.points.image["width"] == 2400
    moved = [t for t in a.trace if t.xy is not None]
    assert moved and all(0 <= t.xy[0] < 2400 and 0 <= t.xy[1] < 3000 for t in moved)
    # the working face is about work.face_width wide
    face_w = a.face.width * a.scale
    assert 0.6 * WorkParams.face_width < face_w < 1.5 * WorkParams.face_width
    # coordinates round-trip
    p = np.array([[10.0, 20.0], [1234.5, 2100.25]])
    assert np.allclose(a.to_full(a.to_work(p)), p)
    # a mask of the photo lines up with the maps
    assert a.at_work_size(f.mask).shape == (wh, ww)


def test_working_geometry_rules():
    g = working_geometry((480, 640), FaceCandidate((100, 100, 300, 300), 1.0, "skin"))
    assert g.identity and g.size == (640, 480)
    c = FaceCandidate((1000, 800, 1600, 1400), 1.0, "haar")
    g = working_geometry((3000, 4000), c)
    assert g.crop[0] == int(1000 - 0.7 * 600) and g.crop[2] == int(np.ceil(1600 + 0.7 * 600))
    assert abs(g.sx - 240 / 600) < 0.01
    whole = working_geometry((3000, 4000), None)
    assert whole.crop == (0, 0, 4000, 3000) and max(whole.size) == WorkParams.max_size
    off = working_geometry((3000, 4000), c, WorkParams(enabled=False))
    assert off.identity
    # pixel centres: the full image's pixel centre maps to the working pixel's centre
    g = WorkGeometry((10, 20, 110, 220), (50, 100))
    assert np.allclose(g.to_work([[11.5, 21.5]]), [[0.5, 0.5]])


def test_a_turned_working_copy_maps_both_ways():
    g = WorkGeometry((100, 50, 500, 450), (200, 200), 20.0)
    pts = np.array([[150.0, 80.0], [420.0, 300.0], [300.0, 250.0]])
    assert np.allclose(g.to_full(g.to_work(pts)), pts)
    assert not g.identity
    # the crop's centre stays put; a level line turns counter-clockwise on screen by 20 deg
    assert np.allclose(g.to_work([[299.5, 249.5]]), [[99.5, 99.5]], atol=1e-9)
    a, b = g.to_work([[200.0, 250.0], [400.0, 250.0]])
    assert np.degrees(np.arctan2(b[1] - a[1], b[0] - a[0])) == pytest.approx(-20.0)
    # a face's box keeps its size and follows its centre
    x0, y0, x1, y1 = g.box_to_work((250, 200, 350, 300))
    assert (x1 - x0, y1 - y0) == pytest.approx((50.0, 50.0))
    assert ((x0 + x1) / 2, (y0 + y1) / 2) == pytest.approx((100.0, 100.0), abs=0.5)
    x0, y0, x1, y1 = g.box_to_work((400, 200, 500, 300))   # off centre: it moves with the turn
    cx, cy = g.to_work([449.5, 249.5])
    assert ((x0 + x1) / 2, (y0 + y1) / 2) == pytest.approx((cx, cy), abs=1.0)
    img = np.zeros((500, 600, 3), np.uint8)
    img[240:260, 290:310] = 255                       # a bright square at the crop's centre
    work = g.apply(img)
    assert work.shape == (200, 200, 3) and work[100, 100].max() == 255


def test_turning_keeps_room_around_a_face_in_a_corner():
    import cv2

    # a face tilted 35 degrees in the bottom-left corner of a 790x600 photo: turned about the
    # photo's centre its chin would leave the copy; it is turned about its own centre
    f = render_face(4, width=360, height=360)
    m = cv2.getRotationMatrix2D((179.5, 179.5), -35.0, 1.0)
    face = cv2.warpAffine(f.image, m, (360, 360), borderMode=cv2.BORDER_REPLICATE)
    img = np.full((600, 790, 3), 90, np.uint8)
    img[600 - 360:, :360] = face
    pts = f.points.mapped(lambda xy: tuple(m @ np.array([xy[0], xy[1], 1.0]) + (0, 240)))
    a = facegen.analyze(img, Params.robust())
    assert abs(a.angle - 35) < 8
    d = np.linalg.norm(np.subtract(pts["eye_l_outer"], pts["eye_r_outer"]))
    q = a.to_work(np.array([pts[n] for n in MEAN_SHAPE]))
    h, w = a.work_image.shape[:2]
    margin = min(q[:, 0].min(), q[:, 1].min(), w - 1 - q[:, 0].max(), h - 1 - q[:, 1].max())
    assert margin > 0.3 * d * a.scale, margin          # room below the chin, beside the ears
    err = np.mean([np.linalg.norm(np.subtract(a.points[n], pts[n])) for n in MEAN_SHAPE])
    assert err < 0.1 * d, err / d


def test_a_tilted_face_is_analysed_upright(tilted):
    img, truth, roll = tilted
    c = facegen.find_faces(img, Params.robust())[0]
    assert abs(c.detail["roll"] - roll) < 6, c.detail
    a = facegen.analyze(img, Params.robust())
    assert abs(a.angle - roll) < 6
    d = np.linalg.norm(np.subtract(truth["eye_l_outer"], truth["eye_r_outer"]))
    err = np.mean([np.linalg.norm(np.subtract(a.points[n], truth[n])) for n in MEAN_SHAPE])
    up = facegen.analyze(img, Params.robust().replace(work={"derotate": False}), partial=True)
    err_up = np.mean([np.linalg.norm(np.subtract(up.points[n], truth[n]))
                      for n in MEAN_SHAPE if n in up.points])
    assert err < 0.08 * d and err < 0.7 * err_up, (err / d, err_up / d)
    # the paper's mode is not turned
    assert facegen.analyze(img, Params.paper(), partial=True).angle == 0.0

