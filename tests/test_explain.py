"""facegen.deformation.explain: the organs of the face mesh, and one pixel of the warp step by
step."""

from __future__ import annotations

import numpy as np
import pytest

import facegen
from facegen.deformation import explain
from facegen.deformation.mesh.build import build_meshes
from facegen.deformation.mesh.triangles import EYE_TRIANGLES, MOUTH_TRIANGLES, NOSE_TRIANGLES
from facegen.errors import InvalidParamsError

#: explain follows the paper's triangles (WarpParams.fade = 0)
PAPER = facegen.Params().replace(warp={"fade": 0.0, "mode": "triangles"})


@pytest.fixture(scope="module")
def easy():
    """A synthetic face with its exact points (the first of the easy set)."""
    try:
        face = next(iter(facegen.synthetic.load_set("easy")))
    except (FileNotFoundError, StopIteration):
        pytest.skip("data_synthetic/easy is not in this checkout")
    return face.image, face.points


@pytest.fixture(scope="module")
def astronaut_points(astronaut):
    return facegen.analyze(astronaut).points


# --- organs ----------------------------------------------------------------------------------
def test_every_triangle_of_the_face_mesh_has_an_organ(easy, astronaut, astronaut_points):
    for img, pts in (easy, (astronaut, astronaut_points)):
        m = build_meshes(dict(pts.with_corrections(overwrite=False)), img.shape)["face"]
        organs = explain.organ_of_triangles(m)
        assert len(organs) == len(m.triangles)
        assert set(organs) <= set(explain.ORGANS) - {"other"}
        by_name = dict(zip(map(frozenset, m.triangle_names), organs, strict=True))
        # the name tables decide: every mouth triangle of Figure 4b is "mouth"
        assert [by_name[frozenset(t)] for t in MOUTH_TRIANGLES] == ["mouth"] * 19
        # the nose's five and the cheeks' six
        nose = [by_name[frozenset(t)] for t in NOSE_TRIANGLES]
        assert nose.count("nose") == 5 and nose.count("cheeks") == 6
        # a triangle with a ring anchor is the ring's; none of the paper's has one
        for names, o in zip(m.triangle_names, organs, strict=True):
            if any("_ring_" in n for n in names):
                assert o == "ring"
            if explain.ORGANS[o].paper:
                assert not any(explain.is_our_point(n) for n in names), names
        # the eye side of EYE_TRIANGLES: the eye's two triangles are "eyes", the brow's
        # four (or their flipped diagonals) "brows", and each side has both
        for s in ("r", "l"):
            assert by_name[frozenset((f"eye_{s}_outer", f"eye_{s}_top", f"eye_{s}_inner"))] \
                == "eyes"
            assert sum(1 for names, o in zip(m.triangle_names, organs, strict=True)
                       if o == "brows" and all(n.startswith(f"brow_{s}_") for n in names)) == 4
        # every EYE_TRIANGLES triangle still in the mesh is an eye, brow or above-brow one
        for t in EYE_TRIANGLES:
            if frozenset(t) in by_name:
                assert by_name[frozenset(t)] in ("eyes", "brows", "above_brows")


def test_organ_of_a_triangle_in_no_table_is_other():
    assert explain.organ_of_triangle(("eye_r_top", "mouth_top", "nose_center")) == "other"
    assert explain.organ_of_triangle(("eye_r_top", "mouth_top", "nose_center"),
                                     ("eye_r_top", "mouth_top", "nose_center")) == "ring"


def test_organ_table_counts_moved_and_folded(easy):
    img, pts = easy
    r = facegen.generate(img, pts, "happy", params=PAPER)
    m, tr = r.meshes["face"], r.transforms["face"]
    still = explain.organ_table(m)
    assert list(still.columns) == ["organ", "figure", "paper", "points", "triangles", "moved",
                                   "folded", "largest_area_change"]
    assert still["triangles"].sum() == len(m.triangles)
    assert still["moved"].sum() == 0 and (still["largest_area_change"] == 0).all()
    t = explain.organ_table(m, tr.dst).set_index("organ")
    assert t["moved"].sum() == int(tr.moved.sum())
    assert t.loc["mouth", "moved"] > 0 and t.loc["mouth", "figure"] == "Figure 4b"
    assert t["folded"].sum() == 0
    # the largest area change of the mouth is that of one of its triangles
    organs = np.array(explain.organ_of_triangles(m))
    from facegen.deformation.mesh.transform import signed_areas

    ratio = signed_areas(tr.dst, m.triangles) / signed_areas(m.xy, m.triangles) - 1
    assert t.loc["mouth", "largest_area_change"] == pytest.approx(
        ratio[organs == "mouth"][np.argmax(np.abs(ratio[organs == "mouth"]))])
    # a triangle turned inside out counts as folded
    flip = m.xy.copy()
    i, j = m.index("mouth_top"), m.index("mouth_bottom")
    flip[i], flip[j] = m.xy[j], m.xy[i]
    assert explain.organ_table(m, flip).set_index("organ").loc["mouth", "folded"] > 0


def test_draw_organs_colours_each_organ_and_paper_only_leaves_ours_out(easy):
    img, pts = easy
    m = build_meshes(dict(pts), img.shape)["face"]
    full = explain.draw_organs(img, m, legend=False)
    paper = explain.draw_organs(img, m, paper_only=True, legend=False)
    assert full.shape == img.shape and full.dtype == np.uint8
    assert not np.array_equal(full, img)

    def near(out, color):
        return (np.abs(out.astype(int) - np.array(color)).sum(axis=2) < 30).sum()

    for key, info in explain.ORGANS.items():
        assert near(full, info.color) > near(img, info.color) + 20, key
        if info.paper:
            assert near(paper, info.color) > near(img, info.color) + 20, key
    ring = explain.ORGANS["ring"].color
    assert near(paper, ring) < near(full, ring)
    # the legend names each figure's organ
    with_legend = explain.draw_organs(img, m)
    assert not np.array_equal(with_legend[:40, :200], full[:40, :200])


# --- Eq. 11 ----------------------------------------------------------------------------------
def test_eq11_areas_by_hand():
    a = explain.triangle_areas_eq11((1, 1), (0, 0), (4, 0), (0, 3))
    assert a["ABC"] == 6.0
    assert a["PAB"] == pytest.approx(2.0) and a["PCA"] == pytest.approx(1.5)
    assert a["PBC"] == pytest.approx(2.5) and a["excess"] == pytest.approx(0.0)
    out = explain.triangle_areas_eq11((5, 5), (0, 0), (4, 0), (0, 3))
    assert out["excess"] > 1


# --- one pixel -------------------------------------------------------------------------------
KERNELS = [("bicubic", -1.0), ("bicubic", -0.5), ("bicubic", -0.75), ("bilinear", -1.0)]


@pytest.mark.parametrize(("kernel", "a"), KERNELS)
def test_explained_pixel_is_generates_output(easy, astronaut, astronaut_points, kernel, a):
    """Random pixels of random moved triangles: the recomputed value is the output pixel."""
    rng = np.random.default_rng(17)
    p = PAPER.replace(warp={"fade": 0.0, "mode": "triangles", "kernel": kernel,
                                    "cubic_a": a})
    n, same = 0, 0
    for img, pts, expr in ((*easy, "happy"), (*easy, "sad"),
                           (astronaut, astronaut_points, "happy")):
        r = facegen.generate(img, pts, expr, params=p)
        rows, cols, tri = explain.moved_pixels(r)
        for k in rng.choice(np.unique(tri), 25, replace=False):
            inside = np.flatnonzero(tri == k)
            for q in rng.choice(inside, min(3, inside.size), replace=False):
                e = explain.explain_pixel(img, r, (cols[q], rows[q]), params=p)
                assert e.triangle == k and (e.x, e.y) == (cols[q], rows[q])
                assert np.array_equal(e.output, r.image[rows[q], cols[q]])
                # (t, s) reproduce P in the deformed triangle, and the source in the original
                A, B, C = e.deformed
                assert np.allclose(A + e.t * (B - A) + e.s * (C - A), (e.x, e.y), atol=1e-9)
                assert e.t >= -1e-6 and e.s >= -1e-6 and e.t + e.s <= 1 + 1e-6
                assert abs(e.areas["excess"]) < 1e-6 * max(e.areas["ABC"], 1)
                assert np.allclose(e.sample_xy, e.source_xy, atol=2e-3)
                assert e.weights.sum() == pytest.approx(1.0, abs=1e-5)
                assert np.abs(e.value.astype(int) - e.output.astype(int)).max() <= 1
                n += 1
                same += e.matches
    if kernel == "bicubic" and a != -0.75:
        assert same == n                     # the exact sampler: bit for bit
    else:
        assert same >= 0.99 * n              # cv2.remap: its own float order, rarely 1 off
    assert n > 150


def test_explained_pixel_by_hand_on_a_ramp():
    """On a linear ramp Keys' kernel (a = -0.5) and bilinear reproduce the ramp at the
    source position (Keys 1981), so the sum is known in advance: x - 50 and y - 50."""
    from helpers import face_points

    yy, xx = np.mgrid[0:400, 0:400]
    img = np.stack([np.clip(xx - 50, 0, 255), np.clip(yy - 50, 0, 255),
                    np.full_like(xx, 90)], -1).astype(np.uint8)
    pts = face_points()
    for kernel in ("bilinear", "bicubic"):
        p = PAPER.replace(warp={"fade": 0.0, "mode": "triangles", "kernel": kernel,
                                 "cubic_a": -0.5})
        r = facegen.generate(img, pts, displacements={"mouth_r_corner": (-3, -4)}, params=p)
        rows, cols, _ = explain.moved_pixels(r)
        for q in (0, len(cols) // 3, len(cols) // 2, len(cols) - 1):
            e = explain.explain_pixel(img, r, (cols[q], rows[q]), params=p)
            sx, sy = (float(v) for v in e.sample_xy)
            assert float(e.total[0]) == pytest.approx(sx - 50, abs=2e-3)
            assert float(e.total[1]) == pytest.approx(sy - 50, abs=2e-3)
            assert float(e.total[2]) == pytest.approx(90, abs=1e-3)
            assert e.matches


def test_explain_pixel_runs_generate_when_given_points(easy):
    img, pts = easy
    r = facegen.generate(img, pts, "happy", params=PAPER)
    rows, cols, _ = explain.moved_pixels(r)
    e1 = explain.explain_pixel(img, r, (cols[0], rows[0]))
    e2 = explain.explain_pixel(img, pts, (cols[0], rows[0]), expression="happy", params=PAPER)
    assert e1.triangle == e2.triangle and np.array_equal(e1.value, e2.value)
    assert "Eq. 11" in e1.summary() and len(e1.tap_table()) == 16


def test_explain_pixel_refuses_unmoved_and_off_image_pixels(easy):
    img, pts = easy
    r = facegen.generate(img, pts, "happy", params=PAPER)
    with pytest.raises(InvalidParamsError, match="in no moved triangle"):
        explain.explain_pixel(img, r, (2, 2))
    with pytest.raises(InvalidParamsError, match="off the"):
        explain.explain_pixel(img, r, (img.shape[1] + 5, 3))


@pytest.mark.parametrize(("kernel", "a"), [("bicubic", -1.0), ("bilinear", -1.0)])
def test_smooth_mode_is_explained_exactly_too(easy, kernel, a):
    """WarpParams.mode = "smooth" (not the paper): no affine map, but the source is P plus
    the Clough-Tocher displacement, and the taps sum to the output pixel."""
    import dataclasses

    img, pts = easy
    if "mode" not in {f.name for f in dataclasses.fields(facegen.Params().warp)}:
        pytest.skip("WarpParams has no mode in this build")
    p = PAPER.replace(warp={"fade": 0.0, "mode": "smooth", "kernel": kernel,
                                "cubic_a": a})
    r = facegen.generate(img, pts, "happy", params=p)
    rows, cols, tri = explain.moved_pixels(r)
    rng = np.random.default_rng(5)
    far = 0
    for q in rng.choice(len(rows), 120, replace=False):
        e = explain.explain_pixel(img, r, (cols[q], rows[q]), params=p)
        assert e.mode == "smooth" and e.displacement is not None
        assert np.allclose(e.source_xy, np.array([e.x, e.y]) + e.displacement)
        d = r.smooth["face"].displacement(np.array([[e.x, e.y]], float), np.array([e.triangle]))
        assert np.allclose(e.displacement, d[0], atol=1e-9)
        assert e.matches, e.summary()
        far += np.hypot(*(e.source_xy - e.affine_xy)) > 1e-3
    assert far > 0                    # the smooth source is not the paper's affine one
    assert "smooth mode (not the paper)" in e.summary()


