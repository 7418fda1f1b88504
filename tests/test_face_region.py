"""The face region (sections 2.3, 3.1 and the Conclusions' fallback), measured."""

from __future__ import annotations

import numpy as np
import pytest

import facegen
from facegen import FaceNotFoundError, FaceRegion, FaceRegionParams, Params
from facegen.analysis.cleanup import label_components
from facegen.analysis.face_region import (
    ellipse_mask,
    face_ellipse,
    face_width,
    find_face_region,
    neck_cut,
    neck_junction,
    paper_params,
    region_of,
    row_extents,
    skin_ratio,
)
from facegen.data import SYNTHETIC_DIR

SKIN = (205, 176, 149)      # passes Eq. 4 and Eq. 6
BACKGROUND = (40, 60, 160)  # blue: not skin


def disk(shape, cx, cy, rx, ry=None) -> np.ndarray:
    yy, xx = np.mgrid[:shape[0], :shape[1]]
    ry = rx if ry is None else ry
    return ((xx - cx) / rx) ** 2 + ((yy - cy) / ry) ** 2 <= 1


def paint(mask: np.ndarray) -> np.ndarray:
    img = np.empty(mask.shape + (3,), np.uint8)
    img[:] = BACKGROUND
    img[mask] = SKIN
    return img


def iou(a, b) -> float:
    return float((a & b).sum() / max(1, (a | b).sum()))


# --- the steps, by hand ----------------------------------------------------------------------

def test_width_from_the_widest_row():
    m = np.zeros((60, 80), bool)
    m[10:50, 20:60] = True          # 40 wide
    m[30, 15:65] = True             # "ears" on row 30: 50 wide
    left, right = row_extents(m)
    assert left[0] == -1 and right[0] == -1 and (left[10], right[10]) == (20, 59)
    assert face_width(m) == (50, 30, 15, 64)


def test_paper_ellipse_hangs_from_the_top_edge():
    m = np.zeros((80, 80), bool)
    m[10:50, 20:60] = True          # width 40, top row 10
    (cx, cy), (ax, ay) = face_ellipse(m)
    # minor axis = width (semi 20), major = 1.1 x width (semi 22), touching the top edge
    assert (cx, cy) == pytest.approx((39.5, 9.5 + 22.0))
    assert (ax, ay) == pytest.approx((20.0, 22.0))
    (_, cy13), (_, ay13) = face_ellipse(m, aspect_ratio=1.3)
    assert ay13 == pytest.approx(26.0) and cy13 == pytest.approx(35.5)
    ell = ellipse_mask(m.shape, (cx, cy), (ax, ay))
    assert ell[10, 39] and not ell[9, 39]            # top row in, the row above out
    assert ell[31, 20] and not ell[31, 19]           # widest at the centre row
    assert ell[53, 39] and not ell[54, 39]           # lowest pixel row: floor(31.5 + 22)


def test_ellipse_mask_matches_face_region_mask():
    region = FaceRegion(bbox=(0, 0, 1, 1), center=(33.3, 41.7), axes=(17.2, 25.9), top=16,
                        bottom=67, width=34.4, length=51.8)
    for shape in ((90, 70), (50, 40)):        # the second one clips the ellipse
        assert np.array_equal(ellipse_mask(shape, region.center, region.axes),
                              region.mask(shape))


def test_neck_cut_at_a_row():
    m = np.zeros((20, 10), bool)
    m[2:18, 3:7] = True
    face, neck = neck_cut(m, 11)
    assert face[2:12].all() == m[2:12].all() and not face[12:].any()
    assert not neck[:12].any() and np.array_equal(neck[12:], m[12:])
    assert np.array_equal(face | neck, m) and not (face & neck).any()


def test_neck_junction_where_the_jaw_meets_the_neck():
    shape = (160, 100)
    head = disk(shape, 50, 50, 30, 35)
    neck = np.zeros(shape, bool)
    neck[60:150, 35:65] = True      # 30 wide = half the face
    # the oval's chord is 30 at y = 50 + 35 * sqrt(1 - 0.25) = 80.3
    j = neck_junction(head | neck)
    assert j is not None and 79 <= j <= 82
    assert neck_junction(head) is None              # no neck: the component ends at the chin
    # a broad chin that narrows slowly and ends is not a neck
    chin = np.zeros(shape, bool)
    for y in range(60, 100):
        half = 22 - (y - 60) * 0.2
        chin[y, int(50 - half):int(50 + half)] = True
    assert neck_junction(head | chin) is None


def test_skin_ratio_by_hand():
    skin = np.zeros((100, 100), bool)
    skin[:, :50] = True
    assert skin_ratio(skin, (49.5, 49.5), (20, 30)) == pytest.approx(0.5, abs=0.01)
    assert skin_ratio(skin, (20, 50), (10, 10)) == 1.0
    assert skin_ratio(skin, (500, 500), (10, 10)) == 0.0      # outside the image


def test_region_of_paper_and_measured():
    shape = (200, 120)
    head = disk(shape, 60, 70, 36, 36)          # 73 wide, rows 34..106
    neck = np.zeros(shape, bool)
    neck[80:190, 45:76] = True                  # 31 wide: meets the jaw near row 102
    comp = head | neck
    paper = region_of(comp, comp, params=paper_params().face)
    assert paper.width == 73 and paper.top == 34
    assert paper.length == pytest.approx(1.1 * 73)
    assert paper.bottom == int(np.floor(paper.center[1] + paper.axes[1])) == 113  # the ellipse
    ours = region_of(comp, comp)
    j = neck_junction(comp)
    assert 100 <= j <= 104
    assert ours.bottom == int(np.floor(j + 0.1 * 73)) < paper.bottom         # the junction
    # the measured length: top edge to the chin, inside the paper's range of ratios
    assert ours.length == pytest.approx((j + 0.1 * 73 + 0.5) - (34 - 0.5))
    assert 1.05 * 73 <= ours.length <= 1.3 * 73
    short = region_of(head, head)               # no neck: the chin is the last row (106)
    assert short.length == pytest.approx(1.05 * 73)   # 73 px measured, clamped up to 1.05
    assert ours.axes[0] == pytest.approx(1.1 * 36.5)                         # margin 0.1


# --- the stage on drawn faces ------------------------------------------------------------------

def test_stage_on_a_drawn_head():
    shape = (240, 200)
    mask = disk(shape, 100, 100, 45, 55)
    mask[150:240, 75:125] = True                 # neck to the bottom edge
    eyes = disk(shape, 80, 90, 8, 4) | disk(shape, 120, 90, 8, 4)
    img = paint(mask & ~eyes)
    a = facegen.analyze(img, Params.classic(), until="face")
    f = a.face
    assert isinstance(f, FaceRegion) and f.rank == 0 and f.skin_ratio > 0.8
    fm, ell, neck = a.maps["face_mask"], a.maps["face_ellipse"], a.maps["neck"]
    assert fm.dtype == np.bool_ and fm.shape == shape
    assert np.array_equal(ell, f.mask(shape))
    assert not (fm & ~ell).any() and not (fm & neck).any()
    assert fm[eyes].all()                        # the eye holes are inside the face mask
    assert not fm[f.bottom + 1:].any() and neck[f.bottom + 1:].any()
    assert iou(fm, mask & (np.arange(shape[0])[:, None] <= 155)) > 0.9
    assert a.info["face_candidates"][0]["accepted"]
    g = a.info["face_geometry"]
    row, left, right = g["widest_row"]
    assert abs(row - 100) < 15 and 87 <= right - left <= 90
    assert 140 < g["junction"] < 160 and g["bottom"] == f.bottom
    assert g["ellipse"]["center"] == list(f.center)
    x0, y0, x1, y1 = f.bbox
    assert y0 <= f.top and y1 == f.bottom + 1 and x0 < 55 and x1 > 145


def test_fallback_takes_the_next_component():
    shape = (200, 300)
    band = np.zeros(shape, bool)
    band[0:20, 10:290] = True                    # 5600 px of "skin" shelf: the largest
    face = disk(shape, 150, 130, 30, 36)         # about 3400 px
    a = facegen.analyze(paint(band | face), Params.classic(), until="face")
    cands = a.info["face_candidates"]
    assert cands[0]["reason"] == "low_skin_ratio" and not cands[0]["accepted"]
    assert cands[0]["area"] > cands[1]["area"] and cands[1]["accepted"]
    assert a.face.rank == 1 and a.face.label == cands[1]["label"]
    assert a.face.contains([(150, 130)]).all() and not a.face.contains([(20, 10)]).any()
    # with max_candidates=1 the fallback is off and the band is refused
    with pytest.raises(FaceNotFoundError, match="looks like a face") as info:
        facegen.analyze(paint(band | face), Params.classic().replace(face={"max_candidates": 1}),
                        until="face")
    assert info.value.reason == "low_skin_ratio"
    assert info.value.partial.info["face_candidates"][0]["reason"] == "low_skin_ratio"


def test_a_skin_coloured_backdrop_is_refused():
    shape = (200, 300)
    backdrop = np.ones(shape, bool)
    backdrop[120:, 100:200] = False              # the person's (non-skin) clothes
    with pytest.raises(FaceNotFoundError, match="background") as info:
        facegen.analyze(paint(backdrop), Params.classic(), until="face")
    assert info.value.reason == "background"
    # the paper's test alone takes the backdrop for a face: its ellipse is mostly skin
    a = facegen.analyze(paint(backdrop), paper_params(), until="face")
    assert a.face.skin_ratio > 0.8 and a.face.width == 300


def test_find_face_region_reasons():
    m = np.zeros((50, 50), bool)
    m[10:16, 10:16] = True                       # 6 px wide: too small for a face
    labels, comps = label_components(m)
    with pytest.raises(FaceNotFoundError) as info:
        find_face_region(m, labels, comps)
    assert info.value.reason == "too_small"
    with pytest.raises(FaceNotFoundError) as info:
        find_face_region(m, labels, [])
    assert info.value.reason == "no_skin_region"
    region, comp, cands = find_face_region(m, labels, comps,
                                           params=FaceRegionParams(min_face_width=4))
    assert region.width == 6 and comp.sum() == 36 and cands[0]["accepted"]


def test_bad_modes_are_typed_errors():
    m = disk((60, 60), 30, 30, 15)
    with pytest.raises(facegen.InvalidParamsError, match="length_mode"):
        region_of(m, m, params=FaceRegionParams(length_mode="guess"))
    with pytest.raises(facegen.InvalidParamsError, match="neck_mode"):
        region_of(m, m, params=FaceRegionParams(neck_mode="guess"))


# --- real photos and the synthetic sets --------------------------------------------------------

def test_astronaut_ellipse_holds_all_68_points(astronaut, astronaut_ref68):
    a = facegen.analyze(astronaut, until="face")
    inside = a.face.contains(astronaut_ref68)
    assert inside.all(), np.flatnonzero(~inside).tolist()
    # and it is a face-sized region, not the whole picture
    assert 80 < a.face.width < 130 and a.face.length < 1.35 * a.face.width
    # the paper's construction alone (3x3 element, 1.1 ratio, no margin) loses the jaw: its
    # top edge is the top of the blond hair
    paper = facegen.analyze(astronaut, paper_params(), until="face")
    assert paper.face.top < 30 and paper.face.contains(astronaut_ref68).mean() < 0.7


def _dev_region_shares(dev_faces, params):
    shares = []
    for path, ref in dev_faces:
        try:
            a = facegen.analyze(facegen.load_image(path), params, until="face")
        except FaceNotFoundError as exc:
            assert exc.reason
            shares.append(0.0)
            continue
        shares.append(float(a.face.contains(ref).mean()))
    return shares


def test_dev_faces_regions(dev_faces):
    """Real photos: with the face prior (robust mode) the 68 points lie in the region on
    every dev face; the skin component alone (the classic mode) on fewer (a cold cast, a
    hand, a beard that breaks the component), the paper's construction on fewer still."""
    robust = _dev_region_shares(dev_faces, facegen.Params.robust())
    assert min(robust) >= 0.85 and sum(s >= 0.9 for s in robust) >= len(robust) - 1, robust
    default = _dev_region_shares(dev_faces, facegen.Params.classic())
    assert sum(s >= 0.85 for s in default) >= len(default) - 4, default
    assert sum(s >= 0.85 for s in robust) > sum(s >= 0.85 for s in default)


def synthetic_set(name):
    if not (SYNTHETIC_DIR / name).is_dir():
        pytest.skip(f"data_synthetic/{name} is absent")
    from facegen.tools.synthetic import load_set

    faces = list(load_set(name))
    if not faces:
        pytest.skip(f"data_synthetic/{name} is empty")
    return faces


def test_easy_set_face_mask_and_points():
    faces = synthetic_set("easy")
    worst = []
    for f in faces:
        a = facegen.analyze(f.image, until="face")
        score = iou(a.maps["face_mask"], a.at_work_size(f.mask))
        inside = a.face.contains(f.points.array())
        missing = [n for n, ok in zip(f.points, inside, strict=True) if not ok]
        worst.append((score, f.name))
        assert score >= 0.90, (f.name, score)
        assert not missing, (f.name, missing)
    assert min(worst)[0] >= 0.90


def test_hard_set_gives_a_region_or_a_reason():
    faces = synthetic_set("hard")
    found = 0
    for f in faces:
        try:
            a = facegen.analyze(f.image, until="face")
        except FaceNotFoundError as exc:
            assert exc.reason in ("no_skin", "no_skin_region", "too_small", "background",
                                  "low_skin_ratio")
            assert str(exc)
            continue
        assert isinstance(a.face, FaceRegion)
        assert a.maps["face_mask"].any()
        found += 1
    assert found > 0


def test_the_message_names_the_ratio_that_refused():
    # a small, fully skin component (too small) beside a large one mostly not skin: the
    # message quotes the large one's ratio, not the small one's 100 %
    skin = np.zeros((200, 200), bool)
    skin[5:15, 5:15] = True
    comp = np.zeros_like(skin)
    comp[60:190, 40:160] = True
    skin[60:190, 40:160] = np.random.default_rng(0).random((130, 120)) < 0.3
    labels, comps = label_components(comp | skin)
    with pytest.raises(FaceNotFoundError) as info:
        find_face_region(skin, labels, comps, params=FaceRegionParams(min_face_width=20))
    exc = info.value
    assert exc.reason == "low_skin_ratio"
    quoted = int(str(exc).split("ellipse is ")[1].split("%")[0])
    assert quoted < 55 and "too small" in str(exc)
    # one too small, one the backdrop: a FaceNotFoundError too (no ratio refused them)
    back = np.zeros((200, 200), bool)
    back[0:80, :] = True                                 # touches top, left and right
    back[150:156, 100:106] = True
    labels, comps = label_components(back)
    with pytest.raises(FaceNotFoundError):
        find_face_region(back, labels, comps, params=FaceRegionParams(min_face_width=20))


def test_robust_takes_the_detected_face_when_no_skin_region_is_one():
    # a grey, desaturated face: the paper's rules find a few skin pixels, no face
    path = SYNTHETIC_DIR / "hard" / "hard_0004.png"
    if not path.exists():
        pytest.skip("data_synthetic/hard is absent")
    img = facegen.load_image(path)
    with pytest.raises(FaceNotFoundError) as info:
        facegen.analyze(img, Params.classic())
    assert info.value.reason == "low_skin_ratio"
    # upright (the face is tilted 9 degrees; turned, its few skin pixels make no region)
    a = facegen.analyze(img, Params.robust().replace(work={"derotate": False}))
    assert a.info["face_region_from"] == "prior"
    assert a.info["face_region_refused"] == "low_skin_ratio"
    truth = facegen.FeaturePoints.from_json(path.with_suffix(".json"))
    d = np.linalg.norm(np.subtract(truth["eye_l_outer"], truth["eye_r_outer"]))
    err = np.mean([np.linalg.norm(np.subtract(a.points[n], truth[n])) for n in truth
                   if n in a.points])
    assert not a.points.missing() and err < 0.12 * d, err / d
