"""The workbench's page logic (workbench/logic.py), without Streamlit."""

from __future__ import annotations

import io
import json
import sys
import zipfile
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "workbench"))
import logic

from facegen.errors import InvalidImageError, InvalidParamsError
from facegen.params import Params
from facegen.points import FeaturePoints


# --- cache keys: a late slider never reruns an early stage --------------------------------------
def test_stage_params_ignore_later_stages():
    p0 = Params()
    p1 = p0.replace(eyes={"canny_low": 10.0}, mouth={"eta_factor": 0.8}, warp={"clamp": True})
    for stage in ("skin", "cleanup", "face"):
        assert logic.stage_params(p1, stage) == logic.stage_params(p0, stage)
    assert logic.stage_params(p1, "maps") != logic.stage_params(p0, "maps")
    assert logic.stage_params(p1, "eyes") != logic.stage_params(p0, "eyes")


def test_stage_params_follow_earlier_stages():
    p0 = Params()
    p1 = p0.replace(skin={"white_radius": 0.05})
    for stage in ("start", "skin", "cleanup", "face", "maps", "eyes", "brows", "mouth", "nose",
                  "corrections"):
        assert logic.stage_params(p1, stage) != logic.stage_params(p0, stage)


def test_stage_params_keep_the_stage_values_and_default_the_rest():
    p = Params().replace(skin={"cb_range": (80.0, 130.0)}, cleanup={"kernel_size": 5},
                         face={"aspect_ratio": 1.3}, eyes={"canny_low": 30.0})
    q = logic.stage_params(p, "face")
    assert q.skin == p.skin and q.cleanup == p.cleanup and q.face == p.face
    assert q.eyes == Params().eyes  # not a dependency of "face": the default


def test_stage_params_are_hashed_by_value_not_identity():
    """The cache key of a stage is the Params' value: the same Params rebuilt (a new object,
    e.g. from its JSON or a slider set back) finds the same entry; a changed value does not."""
    p = Params.robust().replace(eyes={"canny_low": 31.0})
    q = Params.from_json(p.to_json())
    assert q is not p
    for stage in ("start", "skin", "maps", "corrections"):
        a, b = logic.stage_params(p, stage), logic.stage_params(q, stage)
        assert a == b and hash(a) == hash(b)
        assert {a: 1}[b] == 1
    back = p.replace(eyes={"canny_low": 30.0}).replace(eyes={"canny_low": 31.0})
    assert hash(logic.stage_params(back, "eyes")) == hash(logic.stage_params(p, "eyes"))
    other = p.replace(eyes={"canny_low": 32.0})
    assert {logic.stage_params(p, "eyes"): 1}.get(logic.stage_params(other, "eyes")) is None


def test_every_stage_has_deps():
    from facegen.analysis.records import STAGES

    assert tuple(logic.STAGE_DEPS) == STAGES
    with pytest.raises(ValueError, match="unknown stage"):
        logic.stage_params(Params(), "warp")


def test_image_key_tells_images_apart():
    a = np.zeros((4, 5, 3), np.uint8)
    b = a.copy()
    b[2, 3, 1] = 1
    assert logic.image_key(a) == logic.image_key(a.copy())
    assert logic.image_key(a) != logic.image_key(b)
    assert logic.image_key(a) != logic.image_key(np.zeros((5, 4, 3), np.uint8))


# --- uploads ------------------------------------------------------------------------------------
def test_check_upload_refuses_type_size_and_empty():
    logic.check_upload("face.JPG", 1000)
    with pytest.raises(InvalidImageError, match="not a supported image type"):
        logic.check_upload("notes.txt", 10)
    with pytest.raises(InvalidImageError, match="not a supported image type"):
        logic.check_upload("noextension", 10)
    with pytest.raises(InvalidImageError, match="empty"):
        logic.check_upload("face.png", 0)
    with pytest.raises(InvalidImageError, match="over the 1 MB limit"):
        logic.check_upload("face.png", 2**20 + 1, max_bytes=2**20)
    logic.check_upload("face.png", 2**20, max_bytes=2**20)


def test_parse_json_upload_tells_params_from_points():
    kind, p = logic.parse_json_upload(Params().replace(face={"aspect_ratio": 1.2}).to_json())
    assert kind == "params" and p.face.aspect_ratio == 1.2
    pts = FeaturePoints({"mouth_r_corner": (10.0, 20.0)})
    kind, q = logic.parse_json_upload(pts.to_json())
    assert kind == "points" and q["mouth_r_corner"] == (10.0, 20.0)
    kind, q = logic.parse_json_upload(json.dumps([[float(i), float(i)] for i in range(68)]))
    assert kind == "points" and "face_bottom" in q
    with pytest.raises(InvalidParamsError, match="not valid JSON"):
        logic.parse_json_upload("{nope")
    with pytest.raises(InvalidParamsError, match="unknown stage"):
        logic.parse_json_upload('{"colour": {}}')
    with pytest.raises(InvalidParamsError):
        logic.parse_json_upload('"a string"')


# --- pictures ------------------------------------------------------------------------------------
def test_fit_width_downscales_only():
    img = np.zeros((100, 400, 3), np.uint8)
    assert logic.fit_width(img, 200).shape == (50, 200, 3)
    assert logic.fit_width(img, 1000) is img


def test_abs_diff_is_the_largest_channel_difference():
    a = np.zeros((2, 2, 3), np.uint8)
    b = a.copy()
    b[0, 1] = (3, 250, 7)
    b[1, 0] = (0, 0, 1)
    d = logic.abs_diff(a, b)
    assert d.tolist() == [[0, 250], [1, 0]]
    assert logic.abs_diff(b, a).tolist() == d.tolist()


def test_rg_sample_is_eq1_and_skips_black():
    img = np.array([[[100, 50, 50], [0, 0, 0]], [[30, 60, 10], [10, 10, 10]]], np.uint8)
    r, g, colors = logic.rg_sample(img, n=10)
    assert len(r) == 3                               # the black pixel is left out
    assert r[0] == pytest.approx(0.5) and g[0] == pytest.approx(0.25)
    assert r[1] == pytest.approx(0.3) and g[1] == pytest.approx(0.6)
    region = np.array([[True, True], [False, False]])
    r, g, _ = logic.rg_sample(img, region, n=10)
    assert len(r) == 1
    big = np.random.default_rng(0).integers(1, 255, (50, 50, 3), dtype=np.uint8)
    r1, _, _ = logic.rg_sample(big, n=100, seed=3)
    r2, _, _ = logic.rg_sample(big, n=100, seed=3)
    assert len(r1) == 100 and np.array_equal(r1, r2)


def test_polyline_quadratic_and_white_circle():
    r = np.array([0.0, 0.5, 1.0])
    assert logic.polyline_quadratic((2.0, -1.0, 0.5), r).tolist() == [0.5, 0.5, 1.5]
    x, y = logic.white_circle((0.33, 0.33), 0.02)
    assert np.allclose(np.hypot(x - 0.33, y - 0.33), 0.02)


# --- choosing a face -----------------------------------------------------------------------------
def test_face_candidates_keeps_big_components_largest_first():
    comps = [{"label": 1, "area": 50, "bbox": (0, 0, 5, 10)},
             {"label": 2, "area": 5000, "bbox": (0, 0, 50, 100)},
             {"label": 3, "area": 800, "bbox": (0, 0, 20, 40)}]
    out = logic.face_candidates(comps, (100, 100), min_fraction=0.05)
    assert [c["label"] for c in out] == [2, 3]


def test_crop_box_grows_and_clips():
    assert logic.crop_box((10, 10, 20, 30), (100, 100), margin=0.5) == (5, 0, 25, 40)
    assert logic.crop_box((90, 90, 100, 100), (100, 100), margin=0.5) == (85, 85, 100, 100)


# --- points and displacements --------------------------------------------------------------------
def test_apply_point_edits_moves_only_edited_points():
    pts = FeaturePoints({"mouth_r_corner": (10.0, 20.0), "mouth_l_corner": (30.0, 20.0)},
                        default_source="rule")
    frame = pts.to_frame()
    assert logic.apply_point_edits(pts, frame) is pts
    frame.loc[frame["name"] == "mouth_l_corner", "x"] = 33.5
    new = logic.apply_point_edits(pts, frame)
    assert new["mouth_l_corner"] == (33.5, 20.0)
    assert new.meta["mouth_l_corner"].source == "manual"
    assert new["mouth_r_corner"] == (10.0, 20.0)
    assert new.meta["mouth_r_corner"].source == "rule"
    bad = pts.to_frame()
    bad.loc[0, "y"] = float("nan")
    with pytest.raises(InvalidParamsError, match="finite"):
        logic.apply_point_edits(pts, bad)
    bad = pd.DataFrame([{"name": "mouth_r_corner", "x": "left", "y": 1}])
    with pytest.raises(InvalidParamsError, match="numbers"):
        logic.apply_point_edits(pts, bad)


def test_nonzero_displacements_and_range():
    assert logic.nonzero_displacements({"a": (0, 0), "b": (1, 0), "c": (0, -2)}) == \
        {"b": (1.0, 0.0), "c": (0.0, -2.0)}
    pts = FeaturePoints({"eye_r_outer": (100.0, 50.0), "eye_l_outer": (200.0, 50.0)})
    assert logic.displacement_range(pts, fraction=0.1) == 20
    assert logic.displacement_range(FeaturePoints()) >= 5


# --- views and meshes ---------------------------------------------------------------------------
def test_face_view_maps_points_into_the_crop():
    pts = np.array([[100.0, 100.0], [200.0, 150.0]])
    v = logic.face_view(None, (400, 400), side=300, margin=0.0, points_xy=pts)
    assert v.box == (100, 100, 200, 150)
    assert v.scale == pytest.approx(3.0)
    assert v.to_view([150.0, 125.0]).tolist() == pytest.approx([150.0, 75.0])
    shown = logic.render_view(np.zeros((400, 400, 3), np.uint8), v)
    assert shown.shape == (150, 300, 3)
    whole = logic.face_view(None, (400, 200), side=200)
    assert whole.box == (0, 0, 200, 400) and whole.scale == pytest.approx(0.5)


def test_folded_detects_a_flipped_triangle():
    src = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0], [10.0, 10.0]])
    tri = np.array([[0, 1, 2], [1, 3, 2]])
    assert not logic.folded(src, src, tri).any()
    dst = src.copy()
    dst[2] = (12.0, -5.0)          # C crosses AB: the first triangle turns inside out
    assert logic.folded(src, dst, tri).tolist()[0]


def test_mesh_arrays_reads_every_shape():
    class M:
        organ = "mouth"
        xy = np.zeros((3, 2))
        triangles = np.array([[0, 1, 2]])

    assert list(logic.mesh_arrays({"mouth": M()})) == ["mouth"]
    xy, tri = logic.mesh_arrays(np.zeros((2, 3, 2)))["mesh"]
    assert xy.shape == (6, 2) and tri.tolist() == [[0, 1, 2], [3, 4, 5]]
    assert logic.mesh_arrays(None) == {}
    with pytest.raises(TypeError):
        logic.mesh_arrays(np.zeros((2, 2)))


# --- exports ------------------------------------------------------------------------------------
def test_gif_bytes_plays_forth_and_back():
    import imageio.v3 as iio

    frames = [np.full((8, 8, 3), v, np.uint8) for v in (0, 120, 240)]
    data = logic.gif_bytes(frames)
    back = iio.imread(data, index=None, extension=".gif")
    assert back.shape[0] == 4          # 0, 120, 240, 120
    assert back[0].mean() < back[1].mean() < back[2].mean()
    assert back[3].mean() == pytest.approx(back[1].mean(), abs=3)


def test_maps_zip_holds_pictures_and_raw_values():
    maps = {"skin": np.array([[True, False]]), "eyemap": np.array([[0.0, 2.5]], np.float32),
            "labels": np.array([[0, 1]], np.int32), "vector": np.zeros(3)}
    data = logic.maps_zip(maps, {"params.json": b"{}"})
    z = zipfile.ZipFile(io.BytesIO(data))
    names = set(z.namelist())
    assert {"maps/skin.png", "maps/eyemap.png", "maps/labels.png", "raw/skin.npy",
            "raw/eyemap.npy", "params.json"} <= names
    assert "maps/vector.png" not in names
    raw = np.load(io.BytesIO(z.read("raw/eyemap.npy")))
    assert raw.dtype == np.float32 and raw.tolist() == [[0.0, 2.5]]


def test_diff_stats_counts_pixels_and_boxes_the_changes():
    a = np.zeros((6, 7, 3), np.uint8)
    b = a.copy()
    b[1, 2] = (0, 0, 9)                  # a blue-only change still counts
    b[4, 5] = (200, 3, 0)
    assert logic.diff_stats(a, b) == (2, 200, (2, 1, 6, 5))
    assert logic.diff_stats(b, a) == (2, 200, (2, 1, 6, 5))
    assert logic.diff_stats(a, a.copy()) == (0, 0, None)
    c = a.copy()
    c[5, 6] = (0, 1, 0)                  # the last pixel: the box ends at the image edge
    assert logic.diff_stats(a, c) == (1, 1, (6, 5, 7, 6))


def test_diff_stats_agree_with_abs_diff_on_random_images():
    rng = np.random.default_rng(3)
    for _ in range(30):
        a = rng.integers(0, 256, (rng.integers(1, 12), rng.integers(1, 12), 3), dtype=np.uint8)
        b = a.copy()
        k = int(rng.integers(0, a.size + 1))
        b.reshape(-1)[rng.choice(a.size, k, replace=False)] = rng.integers(0, 256, k)
        d = logic.abs_diff(a, b)
        n, largest, box = logic.diff_stats(a, b)
        assert (n, largest) == (np.count_nonzero(d), int(d.max()))
        if box is not None:
            x0, y0, x1, y1 = box
            assert np.count_nonzero(d[y0:y1, x0:x1]) == n


def test_encode_image_jpeg_and_png_decode_to_the_picture():
    from PIL import Image

    rng = np.random.default_rng(0)
    img = cv2.GaussianBlur(rng.integers(0, 256, (40, 60, 3), dtype=np.uint8), (7, 7), 2)
    jpg = logic.encode_image(img, "JPEG")
    back = np.asarray(Image.open(io.BytesIO(jpg)))
    assert jpg[:2] == b"\xff\xd8" and back.shape == img.shape
    assert np.abs(back.astype(int) - img).mean() < 2.0     # quality 100, RGB order kept
    swapped = np.abs(back.astype(int) - img[..., ::-1]).mean()
    assert swapped > 5 * np.abs(back.astype(int) - img).mean() + 1
    png = logic.encode_image(img, "PNG")
    assert np.array_equal(np.asarray(Image.open(io.BytesIO(png))), img)


# --- placing points by hand --------------------------------------------------------------------
def test_click_to_image_maps_css_pixels_to_image_pixel_centres():
    v = logic.View((100, 50, 200, 150), 9.0)          # 100 x 100 image px shown 900 px wide
    # the first CSS pixel's centre is 1/18 image px into the box: x = 100 + 0.5/9 - 0.5
    assert logic.click_to_image({"x": 0, "y": 0, "width": 900, "height": 900}, v) == \
        pytest.approx((100 + 0.5 / 9 - 0.5, 50 + 0.5 / 9 - 0.5))
    # drawn at half size by the column: the same click is twice as far in the image
    assert logic.click_to_image({"x": 225, "y": 449, "width": 450, "height": 450}, v) == \
        pytest.approx((100 + 225.5 * 100 / 450 - 0.5, 50 + 449.5 * 100 / 450 - 0.5))
    # the click on the centre of image pixel (130, 70) gives exactly (130, 70)
    u = (130 - 100 + 0.5) * 9 - 0.5
    w = (70 - 50 + 0.5) * 9 - 0.5
    assert logic.click_to_image({"x": u, "y": w, "width": 900, "height": 900}, v) == \
        pytest.approx((130.0, 70.0))
    assert logic.click_to_image(None, v) is None
    assert logic.click_to_image({"x": 1, "y": 1, "width": 0, "height": 0}, v) is None


def test_zoom_view_centres_on_the_point_and_stays_inside_the_image():
    base = logic.View((0, 0, 400, 400), 900 / 400)
    z = logic.zoom_view(base, (200.0, 100.0), 4, (400, 600), side=900)
    assert z.box == (150, 50, 250, 150) and z.scale == pytest.approx(9.0)
    edge = logic.zoom_view(base, (2.0, 398.0), 4, (400, 600), side=900)
    assert edge.box == (0, 300, 100, 400)
    assert logic.zoom_view(base, (5.0, 5.0), 1, (400, 600)) is base
    assert logic.zoom_view(base, None, 8, (400, 600)) is base


def test_merge_manual_marks_the_points_and_moves_their_correction_points():
    from facegen.points import correction_points

    truth = FeaturePoints.from_json(Path(__file__).resolve().parent.parent / "data_synthetic"
                                    / "easy" / "easy_0003.json")
    located = FeaturePoints({n: truth[n] for n in truth if not truth.meta[n].source ==
                             "correction"}, default_source="rule").with_corrections()
    assert logic.merge_manual(located, {}) is located
    x, y = located["brow_r_outer"]
    merged = logic.merge_manual(located, {"brow_r_outer": (x - 6, y + 2)})
    assert merged["brow_r_outer"] == (x - 6, y + 2)
    assert merged.meta["brow_r_outer"].source == "manual"
    assert merged.meta["brow_r_outer"].rule == logic.MANUAL_RULE
    assert merged.meta["brow_l_outer"].source == "rule"
    # Table 1 worked out again from the moved corner, as the analysis would
    want = correction_points(merged)
    moved = [n for n in want if want[n] != located[n]]
    assert moved and all(merged[n] == pytest.approx(want[n]) for n in want)
    # a correction point placed by hand stays where it was put
    c = moved[0]
    both = logic.merge_manual(located, {"brow_r_outer": (x - 6, y + 2), c: (1.0, 2.0)})
    assert both[c] == (1.0, 2.0) and both.meta[c].source == "manual"
    rows = logic.manual_trace({"brow_r_outer": (x - 6, y + 2)}, located)
    assert rows[0]["rule"] == "by hand" and rows[0]["before"] == f"{x:.1f}, {y:.1f}"


def _decode_rgba(png: bytes) -> np.ndarray:
    bgra = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_UNCHANGED)
    assert bgra.ndim == 3 and bgra.shape[2] == 4, "the cloud must be an RGBA PNG"
    return cv2.cvtColor(bgra, cv2.COLOR_BGRA2RGBA)


def test_rg_cloud_draws_each_dot_in_its_colour_where_its_r_g_is():
    r = np.array([0.30, 0.50, 0.40])
    g = np.array([0.20, 0.30, 0.35])
    colors = np.array([[200, 10, 20], [10, 200, 30], [40, 50, 220]], np.uint8)
    cl = logic.rg_cloud(r, g, colors, px_per_unit=1000, dot=6)
    img = _decode_rgba(cl.png)
    assert img.shape[:2] == cl.shape and cl.count == 3
    # the picture covers the dots (and no more than a dot's radius around them)
    assert cl.x_range[0] <= 0.30 - 0.003 + 1e-9 and cl.x_range[1] >= 0.50 + 0.003 - 1e-9
    assert cl.y_range[0] <= 0.20 - 0.003 + 1e-9 and cl.y_range[1] >= 0.35 + 0.003 - 1e-9
    assert cl.x_range[1] - cl.x_range[0] < 0.2 + 0.008
    for (rv, gv), c in zip(zip(r, g, strict=True), colors, strict=True):
        col = int((rv - cl.x_range[0]) * 1000)
        row = int((cl.y_range[1] - gv) * 1000)     # row 0 is the top: g grows upwards
        assert tuple(img[row, col]) == (*c, 255)
        # a disc 6 px across: 2 px away is inside, 4 px away is not
        assert tuple(img[row, col + 2]) == (*c, 255)
        for dr, dc in ((0, 4), (0, -4), (4, 0), (-4, 0)):
            if 0 <= row + dr < img.shape[0] and 0 <= col + dc < img.shape[1]:
                assert img[row + dr, col + dc, 3] == 0
    # 3 discs of ~28 px each, nothing else drawn
    assert 60 <= int(np.count_nonzero(img[..., 3])) <= 3 * 40
    assert set(np.unique(img[..., 3])) == {0, 255}


def test_rg_cloud_draws_a_later_dot_over_an_earlier_one():
    r, g = np.array([0.4, 0.4]), np.array([0.3, 0.3])
    red_then_blue = np.array([[255, 0, 0], [0, 0, 255]], np.uint8)
    img = _decode_rgba(logic.rg_cloud(r, g, red_then_blue, px_per_unit=500, dot=5).png)
    drawn = img[img[..., 3] == 255, :3]
    assert len(drawn) and (drawn == (0, 0, 255)).all()
    img = _decode_rgba(logic.rg_cloud(r, g, red_then_blue[::-1], px_per_unit=500, dot=5).png)
    assert (img[img[..., 3] == 255, :3] == (255, 0, 0)).all()


def test_rg_cloud_of_a_whole_plane_stays_within_its_pixel_budget():
    rng = np.random.default_rng(0)
    r, g = rng.uniform(0, 1, 5000), rng.uniform(0, 1, 5000)
    colors = rng.integers(0, 256, (5000, 3)).astype(np.uint8)
    cl = logic.rg_cloud(r, g, colors, px_per_unit=2800, dot=8, max_pixels=400_000)
    assert cl.shape[0] * cl.shape[1] <= 400_000 * 1.01
    assert cl.x_range[0] <= r.min() and cl.x_range[1] >= r.max()
    img = _decode_rgba(cl.png)
    # the dots are as large in the plane: a coarser picture draws them fewer pixels across,
    # but every one is still drawn (at least a pixel each, up to overlaps)
    assert int(np.count_nonzero(img[..., 3])) > 5000


def test_rg_cloud_of_no_dots_is_an_empty_picture_of_the_range():
    cl = logic.rg_cloud(np.zeros(0), np.zeros(0), np.zeros((0, 3), np.uint8),
                        px_per_unit=100, dot=4)
    assert cl.count == 0 and cl.x_range[0] == 0.2 and cl.y_range[1] == 0.45
    assert not _decode_rgba(cl.png)[..., 3].any()


@pytest.mark.parametrize("kw", [
    {"r": np.zeros(3), "g": np.zeros(2), "colors": np.zeros((3, 3), np.uint8)},
    {"colors": np.zeros((3, 4), np.uint8)},
    {"x_range": (0.5, 0.5)}, {"y_range": (0.2, 1.5)}, {"px_per_unit": 0},
    {"dot": float("nan")}, {"max_pixels": 0},
])
def test_rg_cloud_refuses_bad_input_with_a_typed_error(kw):
    args = {"r": np.full(3, 0.4), "g": np.full(3, 0.3), "colors": np.zeros((3, 3), np.uint8)}
    args.update(kw)
    with pytest.raises(InvalidParamsError):
        logic.rg_cloud(args.pop("r"), args.pop("g"), args.pop("colors"), **args)


# --- issue 26: what a newcomer is told ---------------------------------------------------------
def test_folded_is_the_test_the_warp_refuses_by():
    """A triangle squeezed to 3 % of its area: folded at the warp's 1 % limit? No, and the
    MeshTransform accepts it; at a 5 % limit (the number the page used to have) it would be
    flagged although generate warps it."""
    from facegen.deformation.mesh import MeshTransform
    from facegen.params import WarpParams

    src = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]])
    tri = np.array([[0, 1, 2]])
    dst = src.copy()
    dst[2] = (0.0, 0.3)            # 3 % of the area left
    assert not logic.folded(src, dst, tri).any()
    MeshTransform(src, dst, tri, min_area_fraction=WarpParams.min_area_fraction)  # accepted
    assert logic.folded(src, dst, tri, min_area_fraction=0.05).all()
    dst[2] = (0.0, 0.05)           # 0.5 %: refused by both
    assert logic.folded(src, dst, tri).all()
    from facegen.errors import MeshError

    with pytest.raises(MeshError):
        MeshTransform(src, dst, tri)


class _Face:
    def __init__(self, index, score, box=(0, 0, 10, 10)):
        self.index, self.score, self.box = index, score, box


def test_plausible_faces_keeps_the_detected_ones_and_the_chosen_one():
    faces = [_Face(0, 2.7), _Face(1, 2.6), _Face(2, 0.65), _Face(3, 0.04)]
    shown, thr = logic.plausible_faces(faces)
    assert thr == logic.FACE_SCORE_SEEN and [f.index for f in shown] == [0, 1]
    shown, _ = logic.plausible_faces(faces, keep=3)       # the face analysed stays listed
    assert [f.index for f in shown] == [0, 1, 3]
    skin_only = [_Face(0, 0.99), _Face(1, 0.6), _Face(2, 0.2)]   # no cascade: the paper's test
    shown, thr = logic.plausible_faces(skin_only)
    assert thr == logic.FACE_SCORE_ACCEPTED and [f.index for f in shown] == [0, 1]
    weak = [_Face(0, 0.1), _Face(1, 0.05)]                # nothing plausible: the best stays
    assert [f.index for f in logic.plausible_faces(weak)[0]] == [0]
    assert logic.plausible_faces([]) == ([], logic.FACE_SCORE_ACCEPTED)


def test_draw_face_boxes_numbers_the_listed_candidates_by_their_index():
    img = np.zeros((100, 200, 3), np.uint8)
    view = logic.View((0, 0, 200, 100), 1.0)
    out = logic.draw_face_boxes(img, view, [(10, 10, 60, 60), (110, 10, 160, 60)],
                                chosen=5, indices=[2, 5])
    # the chosen one (index 5, the second box) is yellow, the other cyan
    assert tuple(out[10, 135]) == (255, 220, 0)
    assert tuple(out[10, 35]) == (0, 220, 255)


def test_later_changes_says_which_points_moved_by_which_step_and_how_far():
    from facegen.analysis.records import TraceStep

    eyes = {"eye_r_inner": (40.0, 50.0), "eye_r_outer": (20.0, 50.0),
            "eye_l_inner": (60.0, 50.0), "eye_l_outer": (80.0, 50.0)}   # eye distance 40
    found = FeaturePoints({}).with_points(
        {**eyes, "mouth_r_corner": (30.0, 100.0), "mouth_l_corner": (70.0, 100.0),
         "mouth_top": (50.0, 95.0)}, source="rule", rule="mouth rule")
    final = found.with_points({"mouth_r_corner": (30.0, 110.0)}, source="consistency",
                              rule="face shape") \
        .with_points({"nose_center": (50.0, 80.0)}, source="consistency", rule="face shape") \
        .without(["mouth_top"])
    trace = [TraceStep("mouth_r_corner", "consistency", "corrected", (30.0, 110.0),
                       (30.0, 100.0), "1.8 eye distances from the face shape")]
    rows = logic.later_changes(found, final, trace,
                               ["mouth_r_corner", "mouth_l_corner", "mouth_top", "nose_center"])
    by = {r["point"]: r for r in rows}
    assert set(by) == {"mouth_r_corner", "mouth_top", "nose_center"}   # l_corner unchanged
    r = by["mouth_r_corner"]
    assert r["what"] == "moved" and r["by"] == "consistency / face shape"
    assert r["px"] == pytest.approx(10.0) and r["eye_pct"] == pytest.approx(25.0)
    assert r["why"] == "1.8 eye distances from the face shape"
    assert by["nose_center"]["what"] == "added" and by["nose_center"]["px"] is None
    assert by["mouth_top"]["what"] == "dropped"
    text = logic.changes_sentence(rows, "Mouth and nose")
    assert "**consistency / face shape**" in text
    assert "mouth_r_corner by 10.0 px, 25 % of the eye distance" in text
    assert logic.changes_sentence([], "Mouth") == ""
    assert logic.later_changes(found, found, [], list(found)) == []


def test_seam_map_tells_a_hard_edge_from_a_smooth_one():
    before = np.full((80, 80, 3), 100, np.uint8)
    hard = before.copy()
    hard[20:60, 20:60] = 140                       # a patch pasted with a hard border
    yy, xx = np.mgrid[0:80, 0:80]
    bump = 40 * np.clip(1 - np.hypot(yy - 40, xx - 40) / 25, 0, 1) ** 2
    smooth = (before + bump[..., None]).astype(np.uint8)   # fades to 0 at its border
    pic, h = logic.seam_map(before, hard, gain=4)
    _, s = logic.seam_map(before, smooth, gain=4)
    assert h["rim_share"] == pytest.approx(1.0) and h["rim"] == pytest.approx(40.0)
    assert s["rim_share"] < 0.2 and s["rim"] < 3
    assert tuple(pic[40, 40]) == (160, 160, 160)            # 4 x 40, grey
    assert tuple(pic[20, 40]) != (160, 160, 160)             # the outline is drawn on the rim
    same, z = logic.seam_map(before, before)
    assert not same.any() and z == {"rim": 0.0, "inside": 0.0, "rim_share": 0.0}


def test_deformation_summary_never_says_applied_when_nothing_was_asked():
    nothing = logic.deformation_summary("happy", 0.0, {}, 0, 1.0)
    assert nothing.startswith("Nothing to apply (happy at intensity 0")
    assert "100" not in nothing
    assert logic.deformation_summary("none", 0.7, {}, 0, 1.0).startswith(
        "Nothing to apply (no preset")
    full = logic.deformation_summary("happy", 1.0, {}, 5000, 0.85)
    assert full == "Applied: happy at intensity 1.00, 85% of its displacement applied."
    hand = logic.deformation_summary("none", 0.0, {"mouth_top": (0, -3)}, 40, None)
    assert hand == "Applied: 1 point moved by hand."
    tiny = logic.deformation_summary("happy", 0.05, {}, 0, 1.0)
    assert "No pixel changed" in tiny


def test_stage_params_is_a_hashable_key_blind_to_later_stages():
    p0 = Params()
    p1 = p0.replace(eyes={"canny_low": 10.0}, warp={"clamp": True})
    for stage in ("start", "skin", "cleanup", "face"):
        k0, k1 = logic.stage_params(p0, stage), logic.stage_params(p1, stage)
        assert k0 == k1 and hash(k0) == hash(k1)
    assert logic.stage_params(p1, "eyes") != logic.stage_params(p0, "eyes")
    assert logic.stage_params(p1, "eyes").eyes.canny_low == 10.0
    # what the stage reads keeps the session's values, the rest is the paper's
    robust = Params.robust()
    for stage in ("skin", "maps", "corrections"):
        k = logic.stage_params(robust, stage)
        for f in logic.STAGE_DEPS[stage]:
            assert getattr(k, f) == getattr(robust, f), (stage, f)
    assert logic.stage_params(robust, "skin").eyes == Params().eyes


def test_params_diff_names_the_tuned_values():
    p = Params()
    assert logic.params_diff(p, p) == []
    q = p.replace(eyes={"canny_low": 10.0}, skin={"white_radius": 0.05})
    assert logic.params_diff(q, p) == ["skin.white_radius", "eyes.canny_low"]


def test_threshold_share_marks_the_map_above_a_share_of_its_maximum_in_a_box():
    m = np.zeros((10, 10), np.float32)
    m[2, 2], m[2, 3], m[8, 8] = 10.0, 5.0, 100.0
    inside = logic.threshold_share(m, 0.5, box=(0, 0, 5, 5))   # the maximum of the box: 10
    assert inside.sum() == 2 and inside[2, 2] and inside[2, 3] and not inside[8, 8]
    assert logic.threshold_share(m, 0.5).sum() == 1            # the whole map's: 100
    assert not logic.threshold_share(np.zeros((4, 4)), 0.5).any()


def test_encode_for_screen_sends_masks_as_png_and_photos_as_jpeg():
    mask = np.zeros((50, 80), bool)
    mask[10:20, 10:20] = True
    data, fmt = logic.encode_for_screen(mask, side=40)
    assert fmt == "PNG"
    from PIL import Image

    assert Image.open(io.BytesIO(data)).size == (40, 25)
    photo = (np.random.default_rng(0).random((60, 60, 3)) * 255).astype(np.uint8)
    assert logic.encode_for_screen(photo)[1] == "JPEG"
