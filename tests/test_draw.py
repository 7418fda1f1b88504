"""facegen.draw: each picture shows what it says, where it says, and leaves its input alone."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from facegen import draw
from facegen.analysis.records import FaceRegion


def grey(h=60, w=80, v=100):
    return np.full((h, w, 3), v, np.uint8)


def near(pixel, colour, tol=40) -> bool:
    """Within ``tol`` per channel (anti-aliased edges blend with the background)."""
    return bool(np.all(np.abs(np.asarray(pixel, int) - np.asarray(colour, int)) <= tol))


def test_as_picture_masks_labels_floats_and_rgb():
    m = draw.as_picture(np.array([[True, False]]))
    assert m.shape == (1, 2, 3) and m[0, 0].tolist() == [255] * 3 and m[0, 1].tolist() == [0] * 3
    f = draw.as_picture(np.array([[2.0, 4.0, 6.0, np.nan]], np.float32))
    assert f[0, :, 0].tolist() == [0, 128, 255, 0]
    lab = draw.as_picture(np.array([[0, 1, 2, 1]], np.int32))
    assert lab[0, 0].tolist() == [0, 0, 0]
    assert lab[0, 1].tolist() == lab[0, 3].tolist() != lab[0, 2].tolist()
    rgb = grey()
    assert draw.as_picture(rgb) is rgb
    with pytest.raises(ValueError):
        draw.as_picture(np.zeros(5))


def test_labels_picture_marks_the_kept_label():
    lab = np.array([[0, 1, 2]])
    out = draw.labels_picture(lab, keep=2)
    assert out[0, 2].tolist() == [40, 230, 90] and out[0, 1].tolist() != [40, 230, 90]
    many = draw.labels_picture(np.arange(200).reshape(10, 20), keep=7)
    others = np.delete(many.reshape(-1, 3), [0, 7], axis=0)
    assert others.max() <= 170 and others.min() >= 60        # muted beside the kept one
    assert draw.labels_picture(np.arange(200).reshape(10, 20)).max() > 170


def test_overlay_tints_only_the_mask_and_dims_the_rest():
    img, mask = grey(), np.zeros((60, 80), bool)
    mask[10:20, 10:20] = True
    out = draw.overlay(img, mask, (255, 0, 0), 0.5)
    assert out[15, 15, 0] > 150 and out[15, 15, 1] < 60
    assert (out[~mask] == 100).all() and (img == 100).all()
    dim = draw.overlay(img, mask, (255, 0, 0), 0.5, dim_outside=0.5)
    assert dim[40, 40, 0] == 50
    with pytest.raises(ValueError):
        draw.overlay(img, np.zeros((3, 3), bool))


def test_draw_points_dots_in_the_group_colour_at_the_point():
    img = grey()
    out = draw.draw_points(img, {"eye_l_inner": (30.0, 20.0), "mouth_center": (50.0, 40.0)},
                           radius=4)
    assert out[20, 30].tolist() == list(draw.GROUP_COLORS["eyes"])
    assert out[40, 50].tolist() == list(draw.GROUP_COLORS["mouth"])
    assert out[5, 5].tolist() == [100] * 3 and (img == 100).all()
    only = draw.draw_points(img, {"eye_l_inner": (30.0, 20.0), "mouth_center": (50.0, 40.0)},
                            names=["mouth_center"], color=(0, 255, 0), radius=4)
    assert only[20, 30].tolist() == [100] * 3 and only[40, 50].tolist() == [0, 255, 0]


def test_draw_face_region_draws_the_ellipse_box_and_rows():
    face = FaceRegion(bbox=(20, 10, 60, 50), center=(40.0, 30.0), axes=(20.0, 20.0), top=10,
                      bottom=50, width=40, length=40)
    out = draw.draw_face_region(grey(), face)
    assert near(out[50, 2], (255, 40, 40))          # the bottom row, red, across
    assert near(out[10, 2], (120, 255, 120))        # the top row
    assert (out[30, 19:22] != 100).any()                 # the ellipse's left side
    assert out[30, 40].tolist() == [100] * 3             # inside is left alone


def test_draw_triangles_and_arrows_touch_their_outline_only():
    tri = np.array([[[10, 10], [50, 10], [10, 50]]], float)
    out = draw.draw_triangles(grey(), tri, color=(0, 255, 255))
    assert near(out[10, 30], (0, 255, 255)) and out[20, 20].tolist() == [100] * 3
    arr = draw.draw_arrows(grey(), np.array([[10.0, 30.0], [5.0, 5.0]]),
                           np.array([[60.0, 30.0], [5.0, 5.0]]))
    assert near(arr[30, 35], (255, 40, 40)) and arr[5, 5].tolist() == [100] * 3


def test_mask_and_image_differences():
    a, b = np.zeros((4, 4), bool), np.zeros((4, 4), bool)
    a[0, 0] = b[0, 0] = True
    a[1, 1] = True
    b[2, 2] = True
    d = draw.mask_difference(a, b)
    assert d[0, 0].tolist() == [200] * 3 and d[3, 3].tolist() == [40] * 3
    assert d[2, 2].tolist() == [40, 220, 40] and d[1, 1].tolist() == [230, 40, 40]
    img = grey()
    other = img.copy()
    other[5, 7] = 200
    diff = draw.image_difference(img, other)
    assert diff[5, 7].any() and np.count_nonzero(diff.any(axis=2)) == 1
    assert not draw.image_difference(img, img).any()


def test_heat_picture_orders_low_to_high_and_nan_is_low():
    rgb = draw.heat_picture(np.array([[0.0, 0.5, 1.0]], np.float32), lo=0.0, hi=1.0)
    lum = rgb.astype(int).sum(axis=2)[0]
    assert lum[0] < lum[1] < lum[2] and rgb.dtype == np.uint8 and rgb.shape == (1, 3, 3)
    assert draw.heat_picture(np.full((2, 2), np.nan, np.float32)).max() == 0


def test_image_difference_is_brightest_at_the_98th_percentile_and_a_box_hint_changes_nothing():
    a = np.zeros((10, 10, 3), np.uint8)
    b = a.copy()
    b[2, 3, 0] = 40                      # below the 98th percentile of the changes: dimmer
    b[2:4, 5:9, 1] = 255                 # 8 pixels at 255: the 98th percentile is 255
    out = draw.image_difference(a, b)
    assert out[0, 0].tolist() == [0, 0, 0] and out[9, 9].tolist() == [0, 0, 0]
    assert out[2, 5].sum() > out[2, 3].sum() > 0
    box = draw.changed_box(a, b)
    assert box == (3, 2, 9, 4)
    assert np.array_equal(draw.image_difference(a, b, changed=box), out)
    assert not draw.image_difference(a, b, changed=(0, 0, 0, 0)).any()  # "identical"
    assert draw.changed_box(a, a.copy()) is None


def test_image_difference_is_the_heat_map_of_the_largest_channel_difference():
    """The table-driven picture is the plain one: heat_picture of max |a - b| from 0 to the
    98th percentile of the changed pixels (at least 16), black where nothing changed."""
    rng = np.random.default_rng(5)
    for _ in range(40):
        h, w = (int(v) for v in rng.integers(1, 30, 2))
        a = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
        b = a.copy()
        k = int(rng.integers(0, a.size + 1))
        b.reshape(-1)[rng.choice(a.size, k, replace=False)] = rng.integers(0, 256, k)
        d = np.abs(a.astype(int) - b.astype(int)).max(axis=2)
        changed = d[d > 0]
        hi = max(16.0, float(np.percentile(changed, 98.0))) if changed.size else 16.0
        want = draw.heat_picture(d.astype(np.float32), colormap=cv2.COLORMAP_MAGMA, lo=0.0,
                                 hi=hi)
        want[d == 0] = 0
        assert np.array_equal(draw.image_difference(a, b), want)


def test_difference_edges_amplifies_in_grey_and_outlines_the_changed_region():
    a = grey(40, 40)
    hard, soft = a.copy(), a.copy()
    hard[10:30, 10:30] = 110                          # a step: the largest change at the edge
    soft[10:30, 10:30] = 101                          # one level, 8x: grey 8
    out = draw.difference_edges(a, hard, gain=8)
    assert out[20, 20].tolist() == [80] * 3           # 8 x 10, grey
    assert out[0, 0].tolist() == [0] * 3              # unchanged: black
    assert near(out[10, 20], (0, 200, 255), 60)       # the outline, cyan
    assert draw.difference_edges(a, soft)[20, 20].tolist() == [8] * 3
    assert not draw.difference_edges(a, a.copy()).any()
    assert not draw.difference_edges(a, hard, changed=(0, 0, 0, 0)).any()


def test_draw_points_boxes_the_hand_placed_ones_and_marks_the_selected_one():
    img = np.zeros((100, 100, 3), np.uint8)
    pts = {"mouth_r_corner": (30.0, 50.0), "mouth_l_corner": (70.0, 50.0)}
    plain = draw.draw_points(img, pts)
    boxed = draw.draw_points(img, pts, boxed=["mouth_l_corner"])
    ys, xs = np.nonzero(np.any(plain != boxed, axis=2))
    assert xs.size and xs.min() > 55              # only around the hand-placed point
    square = draw.draw_points(img, pts, boxed=["mouth_l_corner"], radius=4)
    assert near(square[50, 77], (255, 255, 255)) and square[50, 79].tolist() == [0, 0, 0]
    sel = draw.draw_points(img, pts, selected="mouth_r_corner")
    ys, xs = np.nonzero(np.any(sel != plain, axis=2))
    assert xs.min() < 30 < xs.max()               # the crosshair around the selected one
    assert ys.min() < 50 - 6                      # and its name on a label above it
    # near the right edge the name goes to the left of the point
    edge = draw.draw_points(img, {"mouth_r_corner": (95.0, 50.0)}, selected="mouth_r_corner")
    ys, xs = np.nonzero(np.any(edge != draw.draw_points(img, {"mouth_r_corner": (95.0, 50.0)}),
                               axis=2))
    assert xs.min() < 60 and xs.max() <= 99


def test_draw_points_keeps_the_chosen_groups_and_the_selected_point():
    img = grey()
    pts = {"eye_l_inner": (30.0, 20.0), "mouth_center": (50.0, 40.0)}
    eyes = draw.draw_points(img, pts, groups=["eyes"], radius=4)
    assert eyes[20, 30].tolist() == list(draw.GROUP_COLORS["eyes"])
    assert eyes[40, 50].tolist() == [100] * 3
    both = draw.draw_points(img, pts, groups=["eyes"], radius=4, selected="mouth_center")
    assert both[40, 50].tolist() == list(draw.GROUP_COLORS["mouth"])


def test_draw_text_writes_at_its_place_with_an_outline_or_a_background():
    img = grey()
    out = draw.draw_text(img, (10, 30), "12", (255, 220, 0), scale=0.7, thickness=2)
    ys, xs = np.nonzero(np.any(out != 100, axis=2))
    assert 8 <= xs.min() and xs.max() < 40 and ys.max() <= 31 and ys.min() > 10
    assert (img == 100).all()
    rim = draw.draw_text(img, (10, 30), "12", (255, 220, 0), scale=0.7, thickness=2,
                         outline=True)
    assert rim.sum(axis=2).min() < out.sum(axis=2).min() - 100  # a dark rim
    boxd = draw.draw_text(img, (10, 30), "x", background=(20, 20, 20))
    assert boxd[30, 9].tolist() == [20, 20, 20]


def test_draw_box_with_an_outline_has_a_black_rim_beside_the_colour():
    img = grey()
    out = draw.draw_box(img, (10, 10, 40, 40), (0, 220, 255), thickness=2, outline=True)
    assert near(out[10, 25], (0, 220, 255), 0) and out[25, 25].tolist() == [100] * 3
    assert out[7, 25].tolist() == [100] * 3 and (out[8:13, 25] == 0).all(axis=1).any()


def test_draw_moves_rings_the_start_dots_the_end_and_joins_them():
    img = grey()
    out = draw.draw_moves(img, [(15.0, 30.0), None], [(60.0, 30.0), (40.0, 10.0)], radius=6)
    assert out[30, 60].tolist() == [255, 255, 0]            # the end: a filled dot
    assert near(out[27, 15], (100, 100, 100), 15)           # the start: a ring, hollow ...
    assert near(out[30, 8], (255, 60, 60), 60)              # ... in red
    assert near(out[30, 38], (255, 255, 0), 40)             # the line between them
    assert out[10, 40].tolist() == [255, 255, 0]            # an end alone is drawn
    with pytest.raises(ValueError):
        draw.draw_moves(img, [(1.0, 1.0)], [])


def test_strip_and_before_after_lay_out_titled_panels():
    s = draw.strip([grey(60, 80), np.zeros((30, 20), bool)], titles=("a", "two\nlines"),
                   height=60, gap=6)
    assert s.shape[1] == 80 + 6 + 40 and s.shape[0] > 60
    assert (s[-60:, :80] == 100).all()                    # the first panel, unchanged, below
    assert (s[:, 80:86] == 255).all()                     # the white gap
    ba = draw.before_after(grey(), grey(v=90))
    assert ba.shape[1] == 3 * 80 + 2 * 6
    with pytest.raises(ValueError):
        draw.strip([])


def test_grid_places_each_cell_and_its_label():
    cells = [grey(v=10 * k) for k in range(5)]
    g = draw.grid(cells, cols=2, cell=(40, 30), gap=4, header="set")
    assert g.shape == (28 + 3 * 34, 2 * 44, 3)
    assert (g[28 + 34 + 2 + 5, 2 + 5] == 20).all()       # cell 2 at row 1, column 0
    assert (g[-10, 60] == 255).all()                       # the empty sixth place
    lab = draw.grid([grey(40, 40)], cols=1, titles=["0001"], gap=4)
    assert (lab[2 + 40 - 2, 2:42] < 40).all() and (lab[2 + 5, 2:42] == 100).all()  # dark band


def test_crop_clips_to_the_array_and_text_is_ascii():
    a = np.arange(100).reshape(10, 10)
    assert draw.crop(a, (2, 3, 5, 6)).shape == (3, 3)
    assert draw.crop(a, (-5, -5, 3, 3), pad=2).shape == (5, 5)
    assert draw._text("3 \u00d7 4 \u2013 Eq. 1\u20136 \u00e9") == "3 x 4 - Eq. 1-6 e"


def test_draw_mesh_colours_the_organs():
    import facegen
    from facegen.deformation.explain import ORGANS
    from facegen.deformation.mesh.build import build_meshes

    try:
        face = next(iter(facegen.synthetic.load_set("easy")))
    except (FileNotFoundError, StopIteration):
        pytest.skip("data_synthetic/easy is not in this checkout")
    mesh = build_meshes(face.points.with_corrections(overwrite=False), face.image.shape)["face"]
    out = draw.draw_mesh(face.image, mesh, legend=False)
    changed = (out != face.image).any(axis=2)
    assert changed.any() and not (out == face.image).all()
    eye = np.array(ORGANS["eyes"].color)
    assert (np.abs(out.astype(int) - eye).sum(axis=2) < 30).sum() > 50


def test_show_saves_the_strip_when_asked(tmp_path):
    draw.show(grey(), grey(v=50), titles=("a", "b"), height=30, save="pair", save_dir=tmp_path)
    import facegen

    saved = facegen.load_image(tmp_path / "pair.png")
    assert saved.shape == draw.strip([grey(), grey(v=50)], titles=("a", "b"), height=30).shape
    draw.show(grey(), save=None, save_dir=tmp_path)          # nothing saved without a name
    assert [p.name for p in tmp_path.iterdir()] == ["pair.png"]
