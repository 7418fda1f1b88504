"""facegen.analysis.candidates (candidates, working resolution), the modes and the robust steps."""

from __future__ import annotations

import numpy as np
import pytest

import facegen
from facegen import FaceNotFoundError, InvalidParamsError
from facegen.analysis.candidates import FaceCandidate, faces_to_use
from facegen.analysis.consistency import MEAN_SHAPE
from facegen.analysis.skin import color_constancy, prior_centre_share
from facegen.analysis.working import WorkGeometry, working_geometry
from facegen.params import Params, WorkParams
from facegen.tools.synthetic import render_face


@pytest.fixture(scope="module")
def two_faces():
    """Two synthetic people side by side (the right one a bit smaller), with their truth."""
    a = render_face(3, width=480, height=600)
    b = render_face(8, width=480, height=600, face_width_frac=0.36)
    img = np.hstack([a.image, b.image])
    pts_b = b.points.translated({n: (480.0, 0.0) for n in b.points})
    return img, a.points, pts_b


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
    """One synthetic face at 2400x3000 px (above work.max_size): cropped and scaled."""
    return render_face(5, width=2400, height=3000)


def _inside(box, points):
    p = np.asarray([points[n] for n in ("eye_r_outer", "eye_l_outer", "mouth_top")])
    x0, y0, x1, y1 = box
    return bool(((p[:, 0] >= x0) & (p[:, 0] <= x1) & (p[:, 1] >= y0) & (p[:, 1] <= y1)).all())


# --- modes -------------------------------------------------------------------------------------

def test_paper_mode_turns_every_departure_off():
    p = Params.paper()
    assert p.cleanup.reference_size == 0
    assert (p.face.length_mode, p.face.neck_mode, p.face.margin) == ("ratio", "ellipse", 0.0)
    assert not p.face.reject_frame and not p.face.prior_check
    assert p.eyes.search_fraction == 0.4 and p.eyes.max_width_to_height == 2.5
    assert abs(p.eyes.max_height_to_width - 2 / 3) < 1e-12
    assert p.detect.prior == "none" and p.skin.constancy == "none" and not p.skin.adaptive
    assert not p.points.consistency
    r = Params.robust()
    assert r.detect.prior == "haar" and r.points.consistency and r.skin.adaptive
    # the robust mode is today's defaults plus its own steps only
    assert r.replace(detect={"prior": "none", "roll_step": 0.0}, work={"derotate": False},
                     skin={"constancy": "none", "adaptive": False,
                                                     "constancy_strength": 1.0,
                                                     "constancy_below": 0.0},
                     points={"consistency": False}, face={"prior_check": False},
                     mouth={"chin": "edge", "chin_expected": 0.5,
                            "chin_search": (0.25, 0.95)}) == Params()
    assert facegen.params_for_mode("paper") == p
    with pytest.raises(InvalidParamsError, match="unknown mode 'fast'"):
        facegen.params_for_mode("fast")
    for mode in facegen.MODES:
        q = facegen.params_for_mode(mode)
        assert Params.from_json(q.to_json()) == q


# --- candidates --------------------------------------------------------------------------------

@pytest.mark.parametrize("mode", ["default", "robust"])
def test_find_faces_sees_both_people(two_faces, mode):
    img, pa, pb = two_faces
    faces = facegen.find_faces(img, facegen.params_for_mode(mode))
    assert [c.index for c in faces] == list(range(len(faces)))
    assert all(faces[i].score >= faces[i + 1].score for i in range(len(faces) - 1))
    use = faces_to_use(faces, "all")
    assert len(use) == 2, [c.to_dict() for c in faces]
    assert any(_inside(c.box, pa) for c in use) and any(_inside(c.box, pb) for c in use)
    if mode == "robust":
        assert all("haar" in c.source for c in use)
        assert all(c.detail["cascade"] == "frontal" for c in use)


def test_analyze_one_face_of_several(two_faces):
    img, pa, pb = two_faces
    p = Params.robust()
    faces = facegen.find_faces(img, p)
    k = next(c.index for c in faces if _inside(c.box, pb))
    a = facegen.analyze(img, p, face=k)
    assert a.face_index == k and a.faces == faces
    d = np.linalg.norm(np.subtract(pb["eye_l_outer"], pb["eye_r_outer"]))
    err = np.mean([np.linalg.norm(np.subtract(a.points[n], pb[n])) for n in MEAN_SHAPE])
    assert err < 0.08 * d, err / d               # the right person's points, not the left's
    # a box given by hand: the same person, "user" source
    x0 = 480 + 0.2 * 480
    u = facegen.analyze(img, p, face=(x0, 100, 900, 560))
    assert u.face_index == -1
    assert np.linalg.norm(np.subtract(u.points["nose_center"], pb["nose_center"])) < 0.1 * d


def test_bad_face_choices_are_typed_errors(two_faces):
    img = two_faces[0]
    with pytest.raises(FaceNotFoundError, match="face 40 asked for") as exc:
        facegen.analyze(img, face=40)
    assert exc.value.reason == "no_such_face"
    for bad in [(10, 10, 5, 50), (0, 0, 1), "left", (np.nan, 0, 10, 10), (5000, 0, 6000, 9)]:
        with pytest.raises(InvalidParamsError, match="face"):
            facegen.analyze(img, face=bad)


# --- the working resolution --------------------------------------------------------------------

def test_small_photos_are_analysed_as_they_are():
    f = render_face(2)                                     # 512x640: the paper's sizes
    a = facegen.analyze(f.image)
    assert a.scale == 1.0 and a.origin == (0, 0) and a.work_image is f.image
    b = facegen.analyze(f.image, Params().replace(work={"enabled": False}))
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


# --- robust steps ------------------------------------------------------------------------------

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


def test_analysing_each_face_finds_the_faces_once(two_faces, monkeypatch):
    import facegen.analysis.candidates as faces_mod

    img, _, _ = two_faces
    p = Params.robust()
    found = facegen.find_faces(img, p)
    calls = []
    real = faces_mod.find_faces
    monkeypatch.setattr(faces_mod, "find_faces", lambda *a, **k: calls.append(1) or real(*a, **k))
    for c in faces_to_use(found, "all"):
        a = facegen.analyze(img, p, face=c.index, faces=found)
        assert a.face_index == c.index and a.faces == found
        if "haar" in c.source:                     # the candidate's own box is the prior
            assert "face_prior" in a.info
    assert calls == []


def test_batch_faces_all_changes_every_face(two_faces, tmp_path):
    from facegen.tools.batch import run_batch

    img, pa, pb = two_faces
    src = tmp_path / "in"
    src.mkdir()
    facegen.save_image(src / "two.png", img)
    outs = {}
    # clamp: a fold of the strict warp would be a failure of the expression, not of faces=
    params = Params.robust().replace(warp={"clamp": True})
    for how in ("best", "all"):
        s = run_batch(src, tmp_path / how, "happy", params=params, faces=how, progress=False)
        assert s.failed == 0 and s.ok == 1
        outs[how] = facegen.load_image(next((tmp_path / how).rglob("two*happy*.png")))

    def changed(out, pts):
        x0, y0 = np.min([pts[n] for n in pts], axis=0)
        x1, y1 = np.max([pts[n] for n in pts], axis=0)
        box = np.s_[int(y0):int(y1), int(x0):int(x1)]
        return int(np.any(out[box] != img[box], axis=2).sum())

    assert changed(outs["all"], pa) > 100 and changed(outs["all"], pb) > 100
    # the best face only: exactly one of the two people smiles
    assert (changed(outs["best"], pa) > 100) != (changed(outs["best"], pb) > 100)
    with pytest.raises(InvalidParamsError, match="faces must be"):
        run_batch(src, tmp_path / "x", "happy", faces="some", progress=False)


@pytest.mark.parametrize("size", [(1280, 960), (4000, 3000)])
def test_robust_points_always_give_a_face_mesh(size):
    """The astronaut at sizes above work.max_size: the points found on the working copy once
    gave a face mesh that overlapped itself (so generate refused them); make_deformable draws
    them towards the fitted shape until it holds."""
    import cv2

    base = facegen.default_face()
    w, h = size
    img = cv2.resize(base, (h, h), interpolation=cv2.INTER_CUBIC)
    img = cv2.copyMakeBorder(img, 0, 0, (w - h) // 2, w - h - (w - h) // 2,
                             cv2.BORDER_REPLICATE)
    a = facegen.analyze(img, Params.robust())
    assert a.info["deformable"] is not None
    for expr in ("happy", "sad", "angry", "tired"):
        r = facegen.generate(img, a.points, expression=expr, intensity=1.0,
                             params=a.params.replace(warp={"clamp": True}))
        assert r.image.shape == img.shape and not np.array_equal(r.image, img)
