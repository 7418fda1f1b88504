"""The faded displacement field (WarpParams.fade > 0, the default): no seam, every point set
generates, one behaviour (shorten and say so; strict raises)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from turned_faces import DEV, cases, dev_turned, image_for

import facegen
from facegen.deformation.measures import outline_seam
from facegen.deformation.mesh.field import faded_field, wendland, wendland_slope
from facegen.deformation.warp import sample
from facegen.errors import MeshError

PRESETS = ("happy", "sad", "angry", "tired")


def test_wendland_is_one_at_the_centre_and_flat_at_the_edge():
    assert wendland(0.0) == 1.0
    r = np.array([0.999999, 1.0, 1.5])
    assert np.all(np.abs(wendland(r)) < 1e-20)
    assert np.all(np.abs(wendland_slope(r)) < 1e-12)
    # the slope is the derivative
    x = np.linspace(0.05, 0.95, 7)
    num = (wendland(x + 1e-6) - wendland(x - 1e-6)) / 2e-6
    np.testing.assert_allclose(wendland_slope(x), num, rtol=1e-5)


def test_field_takes_each_point_to_its_target_and_holds_the_others():
    xy = np.array([[100.0, 100.0], [130.0, 100.0], [100.0, 140.0], [60.0, 60.0]])
    disp = np.array([[6.0, -4.0], [0.0, 0.0], [0.0, 3.0], [0.0, 0.0]])
    groups = ["mouth", "mouth", "brow_r", "nose"]
    pinned = np.array([True, True, True, False])
    f = faded_field(xy, disp, groups, pinned, eye_dist=60.0)
    tgt = xy + disp
    np.testing.assert_allclose(f(tgt[:3]), -disp[:3], atol=1e-6)
    # zero (value and slope) beyond each radius: the largest is 4 x the longest move or
    # half the eye distance
    far = np.array([[100.0 + 4 * 7.3 + 31, 100.0], [500.0, 500.0]])
    b, jac = f.evaluate(far, jacobian=True)
    assert np.abs(b).max() == 0 and np.abs(jac).max() == 0


def test_outline_seam_sees_a_hard_edge_not_a_fade():
    yy, xx = np.mgrid[0:200, 0:200].astype(float)
    img = (128 + 50 * np.sin(xx / 2.3) * np.cos(yy / 3.1)).astype(np.uint8)
    img = np.dstack([img] * 3)
    # a shift of 2 px inside a disc, stopping at its edge: a seam
    inside = (xx - 100) ** 2 + (yy - 100) ** 2 < 50 ** 2
    hard = img.copy()
    hard[inside] = np.roll(img, 2, axis=1)[inside]
    # the same shift fading to zero with zero slope
    r = np.hypot(xx - 100, yy - 100) / 80
    shift = 2 * wendland(r)
    soft = sample(img, (xx - shift).ravel(), yy.ravel()).reshape(img.shape)
    assert outline_seam(img, hard) > 15
    assert outline_seam(img, soft) <= 4
    assert outline_seam(img, img) == 0.0


def _dev(names=None):
    if not DEV.exists():
        pytest.skip("../shared/dev_faces is absent")
    out = []
    for ref in sorted(DEV.glob("*.ibug68.json")):
        name = ref.name.split(".")[0]
        if names and name not in names:
            continue
        img = facegen.load_image(ref.with_name(name + ".jpg"))
        out.append((name, img, np.asarray(json.loads(ref.read_text())["points68"], float)))
    return out


def _seams(faces):
    bad = []
    for name, img, p in faces:
        for mode in ("smooth", "triangles"):
            prm = facegen.Params().replace(warp={"mode": mode})
            for e in PRESETS:
                r = facegen.generate(img, p, e, params=prm)
                s = outline_seam(img, r.image)
                if s > 4:
                    bad.append((name, mode, e, s))
    return bad


def test_no_seam_on_a_dev_face():
    """The band measure (p95 of |after - before| in the 1-px band inside the changed
    pixels) <= 4 grey levels, on one dev face (the fast set's copy of the next test)."""
    assert not _seams(_dev(("df_img13",)))


@pytest.mark.slow
def test_no_seam_on_three_dev_faces():
    """The band measure (p95 of |after - before| in the 1-px band inside the changed
    pixels) <= 4 grey levels; the paper's triangles gave 5-67 on the dev faces."""
    assert not _seams(_dev(("df_img13", "df_img14", "df_img59")))


@pytest.mark.slow
def test_no_seam_on_every_dev_face():
    assert not _seams(_dev())


def test_paper_triangles_keep_their_seam():
    """Params.paper() keeps the paper's triangles (and their Figure 5 seam)."""
    (name, img, p), = _dev(("df_img13",))
    wp = facegen.Params.paper().warp
    assert wp.mode == "triangles" and wp.fade == 0
    r = facegen.generate(img, p, "happy", params=facegen.Params.paper())
    assert r.faded is None and "face" in r.meshes
    assert outline_seam(img, r.image) > 4


def _check(case, expression, mode):
    img = image_for(case)
    prm = facegen.Params().replace(warp={"mode": mode})
    zero = facegen.generate(img, case.points, expression, intensity=0, params=prm)
    assert np.array_equal(zero.image, img), case.name
    r = facegen.generate(img, case.points, expression, params=prm)
    assert r.image.shape == img.shape and r.image.dtype == np.uint8
    assert 0.0 <= r.share <= 1.0       # a point carried past its target applied all of it,
    #                                    one carried against it none
    return r


HARD = cases() + dev_turned()


def test_the_hard_cases_are_hard():
    assert len(HARD) >= 200
    names = " ".join(c.name for c in HARD)
    assert "yaw+60" in names and "yaw-60" in names and "roll+45" in names
    assert "eyes-0.15" in names and "size15" in names
    # whole pixels, and a closed eye has a lid point on (or past) the corner line
    assert all(np.array_equal(c.points, np.round(c.points)) for c in HARD)
    closed = next(c for c in HARD if "eyes0.00" in c.name and "roll+0" in c.name)
    p = closed.points
    assert abs(p[37, 1] - p[36, 1]) <= 1 or abs(p[38, 1] - p[39, 1]) <= 1


@pytest.mark.parametrize("k", range(0, len(HARD), 7))
def test_hard_cases_generate_in_both_modes(k):
    """Every seventh case, a preset and a mode of a cycle: an image (no MeshError),
    intensity 0 bit-identical. Before the faded field, 166 of the 217 cases raised
    MeshError for every preset in both modes (degenerate eye triangles, nose wings above the
    bridge on turned heads)."""
    case = HARD[k]
    _check(case, PRESETS[k % 4], ("smooth", "triangles")[(k // 7) % 2])


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["smooth", "triangles"])
def test_every_hard_case_every_expression(mode):
    failed = []
    for case in HARD:
        for e in facegen.EXPRESSIONS:
            try:
                _check(case, e, mode)
            except MeshError as exc:        # pragma: no cover - the failure report
                failed.append((case.name, e, str(exc)))
    assert not failed, failed[:5]


def test_no_fold_hides_between_the_check_nodes():
    """The accepted field does not fold anywhere, not only at the fold test's nodes (a 12th
    of the eye distance apart): on a 1-px lattice over its support, det(I + J) > 0, for every
    third hard case and every preset. Checked at the nodes alone, 18 of the 272 fields of the
    synthetic cases folded over 1-18 px (angry's brows, sad's lips; det down to -0.11)."""
    from facegen.deformation.mesh.field import grid_determinants

    folded = []
    for case in HARD[::3]:
        img = image_for(case)
        for e in PRESETS:
            f = facegen.generate(img, case.points, e).faded
            if f is None or f.empty:
                continue
            x0, y0, x1, y1 = f.box(img.shape[:2])
            det = grid_determinants(f, np.arange(x0, x1, 1.0), np.arange(y0, y1, 1.0))
            if det.min() <= 0:
                folded.append((case.name, e, float(det.min()), int((det <= 0).sum())))
    assert not folded, folded[:5]


def test_share_on_upright_faces():
    """Upright and lightly turned faces with open eyes get >= 0.9 of happy and tired (no
    fold forces less there; angry's brow heads and sad's lips may meet on the model face)."""
    low = []
    for case in HARD:
        if not any(f"yaw{y:+d}_roll+0_" in case.name for y in (-15, 0, 15)):
            continue
        if "eyes1.00" not in case.name and "eyes1.30" not in case.name:
            continue
        for e in ("happy", "tired"):
            r = _check(case, e, "smooth")
            if r.share < 0.9:
                low.append((case.name, e, round(r.share, 2)))
    assert not low, low


def test_default_shortens_and_says_so_strict_raises():
    case = next(c for c in HARD if c.name.startswith("yaw+0_roll+0"))
    img = image_for(case)
    big = {"mouth_top": (0.0, 60.0)}
    r = facegen.generate(img, case.points, displacements=big)
    assert r.share < 1 and "mouth_top" in r.clamped and "mouth_top" in r.summary()
    with pytest.raises(MeshError):
        facegen.generate(img, case.points, displacements=big, strict=True)
    with pytest.raises(MeshError):
        facegen.generate(img, case.points, displacements=big, clamp=False)
    assert facegen.Params().warp.clamp and facegen.Params().warp.mode == "smooth"


def _map_error(field, shape):
    """Largest |source position - p - B(p)| over the image between the warp's pixel map
    (the field on a grid, Keys' cubic, exact where that would miss) and the field summed
    exactly at every pixel."""
    from facegen.deformation.mesh.field import pixel_map

    h, w = shape[:2]
    got = np.tile(np.arange(h * w, dtype=np.float64)[:, None], 2)
    ref = got.copy()
    for out, kw in ((got, {}), (ref, {"exact": True})):
        flat, sx, sy = pixel_map(field, shape, **kw)
        out[:, 0], out[:, 1] = np.arange(h * w) % w, np.arange(h * w) // w
        out[flat, 0], out[flat, 1] = sx, sy
    return float(np.abs(got - ref).max())


def test_warp_map_is_the_field_within_five_hundredths():
    """The smooth mode's pixel map is the faded field to < 0.05 px everywhere (a bilinear
    map of nodes an eighth of the smallest radius apart, before: up to 3 px at 1280x1600
    where the outline window and close pinned points make the field steep)."""
    import cv2

    from facegen.tools.synthetic import render_face

    f0 = render_face(0)
    faces = [("synthetic", f0.image, f0.points)]
    if DEV.exists():
        faces += _dev(("df_img16", "df_img17", "df_img59"))
    worst = []
    for name, img, pts in faces:
        for scale in (1.0, 2.0):
            im = cv2.resize(img, None, fx=scale, fy=scale, interpolation=cv2.INTER_LINEAR)
            p = pts * scale if isinstance(pts, np.ndarray) else \
                {n: (x * scale, y * scale) for n, (x, y) in pts.items()}
            for e in PRESETS:
                r = facegen.generate(im, p, e)
                if r.faded is not None and not r.faded.empty:
                    worst.append((_map_error(r.faded, im.shape), name, scale, e))
    assert worst and max(worst)[0] < 0.05, max(worst)


def test_grid_triangles_cover_the_grid_once_with_every_point():
    """The field's mesh: a conforming triangulation of the grid box (areas add up to the
    box, every inner edge shared by exactly two triangles, no edge on three), every point a
    vertex, nothing degenerate; the mesh generate warps the triangles mode by."""
    from facegen.deformation.mesh.grid import grid_triangles
    from facegen.deformation.mesh.transform import signed_areas

    rng = np.random.default_rng(3)
    xs = np.r_[np.arange(0.0, 200.0, 7.0), 203.0]
    ys = np.arange(0.0, 150.0, 7.0)
    gx, gy = np.meshgrid(xs, ys)
    grid = np.stack([gx.ravel(), gy.ravel()], axis=1)
    pts = np.vstack([rng.uniform([5, 5], [198, 140], (40, 2)), [[100.2, 70.1], [101.0, 70.3]]])
    dropped = np.hypot(*(grid[:, None] - pts[None]).transpose(2, 0, 1)).min(axis=1) < 7 / 3
    tri = grid_triangles(pts, xs, ys, dropped)
    xy = np.vstack([pts, grid[~dropped]])
    area = np.abs(signed_areas(xy, tri))
    assert area.min() > 1e-6
    np.testing.assert_allclose(area.sum(), (xs[-1] - xs[0]) * (ys[-1] - ys[0]), rtol=1e-9)
    edges = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    _, count = np.unique(edges, axis=0, return_counts=True)
    assert count.max() == 2
    assert set(range(len(pts))) <= set(tri.ravel().tolist())


def test_rectangles_split_the_same_whatever_the_last_bits():
    """A rectangle's square cells are co-circular, so Delaunay's split of them depends on
    the last bits of its input: grid_cells gives it the points to a millionth of a pixel,
    and points moved by 1e-11 px (another BLAS's rounding of the field) get the same
    triangles."""
    from facegen.deformation.mesh.grid import grid_cells

    rng = np.random.default_rng(5)
    xs = np.arange(0.0, 141.0, 7.0)
    ys = np.arange(0.0, 120.0, 7.0)
    # crowded points (several per cell): rectangles, not fans
    pts = np.vstack([rng.uniform([30, 30], [60, 60], (12, 2)),
                     rng.uniform([80, 50], [110, 80], (12, 2))])
    gx, gy = np.meshgrid(xs, ys)
    grid = np.stack([gx.ravel(), gy.ravel()], axis=1)
    dropped = np.hypot(*(grid[:, None] - pts[None]).transpose(2, 0, 1)).min(axis=1) < 7 / 3
    base = grid_cells(pts, xs, ys, dropped)
    assert len(base.box_triangles) > 100
    for seed in range(8):
        jiggle = np.random.default_rng(seed).uniform(-1e-11, 1e-11, pts.shape)
        got = grid_cells(pts + jiggle, xs, ys, dropped)
        assert np.array_equal(got.box_triangles, base.box_triangles), seed


def _check_conforming(pts, xs, ys, dropped, tri):
    """Areas add up to the grid box, no edge on three triangles, an inner edge on two, every
    point a vertex, nothing degenerate."""
    from facegen.deformation.mesh.transform import signed_areas

    gx, gy = np.meshgrid(xs, ys)
    grid = np.stack([gx.ravel(), gy.ravel()], axis=1)
    xy = np.vstack([pts, grid[~dropped]])
    area = np.abs(signed_areas(xy, tri))
    assert area.min() > 1e-6
    np.testing.assert_allclose(area.sum(), (xs[-1] - xs[0]) * (ys[-1] - ys[0]), rtol=1e-9)
    edges = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    uniq, count = np.unique(edges, axis=0, return_counts=True)
    assert count.max() == 2
    # an edge on one triangle only lies on the box's boundary
    a, b = xy[uniq[count == 1, 0]], xy[uniq[count == 1, 1]]
    on = lambda v, lo, hi: (np.abs(v - lo) < 1e-9) | (np.abs(v - hi) < 1e-9)  # noqa: E731
    assert ((on(a[:, 0], xs[0], xs[-1]) & (a[:, 0] == b[:, 0]))
            | (on(a[:, 1], ys[0], ys[-1]) & (a[:, 1] == b[:, 1]))).all()
    assert set(range(len(pts))) <= set(tri.ravel().tolist())


def test_grid_cells_fan_lone_points_and_triangulate_crowds_conformingly():
    """Points alone in their cells are fanned (no Delaunay), crowded ones (sharing cells, on
    the grid's edge, on grid lines, whole-pixel coordinates) fall back to the rectangles; the
    mesh is conforming in every configuration, with field_grid's rule (the node nearest each
    point dropped) and with the old one (nodes within a third of a step)."""
    from facegen.deformation.mesh.grid import _nearest, _patches, grid_cells

    fanned = fell_back = 0
    for seed in range(40):
        rng = np.random.default_rng(seed)
        step = float(rng.integers(3, 9))
        xs = np.unique(np.r_[np.arange(0.0, 120.0, step), 121.0])
        ys = np.unique(np.r_[np.arange(0.0, 90.0, step), 92.0])
        n = int(rng.integers(1, 30))
        pts = rng.uniform([0.5, 0.5], [120.5, 91.5], (n, 2))
        if seed % 2:
            pts = np.round(pts)             # whole pixels: many on grid lines
        pts = pts[(pts[:, 0] > 0) & (pts[:, 0] < 121) & (pts[:, 1] > 0) & (pts[:, 1] < 92)]
        keep = [k for k in range(len(pts))
                if not (np.hypot(*(pts[:k] - pts[k]).T) < 0.5).any()]
        pts = pts[keep]
        gx, gy = np.meshgrid(xs, ys)
        grid = np.stack([gx.ravel(), gy.ravel()], axis=1)
        if seed % 4 < 2:
            dropped = np.zeros(len(grid), bool)
            dropped[_nearest(ys, pts[:, 1]) * len(xs) + _nearest(xs, pts[:, 0])] = True
        else:
            dropped = (np.hypot(*(grid[:, None] - pts[None]).transpose(2, 0, 1)).min(axis=1)
                       < step / 3)
        edge = ((grid[:, 0] == xs[0]) | (grid[:, 0] == xs[-1]) | (grid[:, 1] == ys[0])
                | (grid[:, 1] == ys[-1]))
        dropped &= ~edge
        # a kept node on a point would be a degenerate vertex: such a case is not a mesh
        d = np.hypot(*(grid[~dropped][:, None] - pts[None]).transpose(2, 0, 1))
        if d.size and d.min() < 0.05:
            continue
        cells = grid_cells(pts, xs, ys, dropped)
        _check_conforming(pts, xs, ys, dropped, cells.triangles())
        ci = np.clip(np.searchsorted(xs, pts[:, 0], side="right") - 1, 0, len(xs) - 2)
        cj = np.clip(np.searchsorted(ys, pts[:, 1], side="right") - 1, 0, len(ys) - 2)
        fans = _patches(pts, xs, ys, dropped.reshape(len(ys), len(xs)), ci, cj)
        fanned += len(fans)
        fell_back += len(pts) - len(fans)
    assert fanned > 100 and fell_back > 20, (fanned, fell_back)


def test_triangles_mode_warps_the_grid_as_its_listed_mesh():
    """The faded triangles mode warps by the grid (regular cells in closed form, the fans
    and rectangles scan-converted): the image is the listed mesh's warp_mesh within one grey
    level at a few pixels, the numpy path is the compiled one, and the mesh is made when
    first read (every moved point a vertex at its target); the result pickles."""
    import pickle

    from facegen.deformation.warp import warp_grid, warp_mesh
    from facegen.tools.synthetic import render_face

    f0 = render_face(0)
    prm = facegen.Params().replace(warp={"mode": "triangles"})
    for e in ("happy", "sad", "angry"):
        r = facegen.generate(f0.image, f0.points, e, params=prm)
        assert "face" not in r.__dict__.get("_mesh_parts", {})
        back = pickle.loads(pickle.dumps(r))
        tr = r.transforms["face"]
        listed = warp_mesh(f0.image, tr)
        diff = np.abs(listed.astype(int) - r.image).max(axis=2)
        assert diff.max() <= 1 and (diff > 0).mean() < 1e-3, (e, diff.max(), (diff > 0).sum())
        moved_listed = (listed != f0.image).any(axis=2)
        moved = (r.image != f0.image).any(axis=2)
        assert moved.sum() > 1000 and (moved != moved_listed).sum() <= 0.002 * moved.sum()
        assert np.array_equal(warp_grid(f0.image, back._mesh_args, backend="numpy"),
                              r.image)
        names = r.meshes["face"].names
        for n in ("mouth_r_corner", "mouth_top"):
            np.testing.assert_allclose(tr.dst[names.index(n)], r.target_points[n], atol=1e-6)
        assert np.array_equal(back.target_mesh, r.target_mesh)


def test_smooth_mode_makes_its_mesh_when_asked():
    """The smooth mode does not build the field's mesh (only drawn) until it is read; then
    it is the mesh the triangles mode would draw at that step, and the result pickles."""
    import pickle

    from facegen.tools.synthetic import render_face

    f0 = render_face(0)
    r = facegen.generate(f0.image, f0.points, "happy")
    assert r.timings["field_mesh"] < r.timings["total"]
    tr = r.transforms["face"]
    assert tr.moved.any() and r.source_mesh.shape == (len(tr.triangles), 3, 2)
    names = r.meshes["face"].names
    assert "mouth_top" in names
    # a moved point's vertex sits at its achieved target
    i = names.index("mouth_top")
    np.testing.assert_allclose(tr.dst[i], np.asarray(r.target_points["mouth_top"]), atol=1e-6)
    back = pickle.loads(pickle.dumps(r))
    assert np.array_equal(back.target_mesh, r.target_mesh)
    assert np.array_equal(back.image, r.image)


def test_smooth_paper_mesh_shortens_instead_of_raising():
    """WarpParams(fade=0, mode="smooth") on df_img13 at 1280x1600, sad: shortening only the
    blamed points folded a triangle they share with an unshortened one, and generate raised
    MeshError despite clamp (it shortens every moved point of that mesh then)."""
    import cv2

    (name, img, p), = _dev(("df_img13",))
    sy, sx = 1600 / img.shape[0], 1280 / img.shape[1]
    big = cv2.resize(img, (1280, 1600), interpolation=cv2.INTER_AREA)
    prm = facegen.Params().replace(warp={"mode": "smooth", "fade": 0.0})
    r = facegen.generate(big, p * [sx, sy], "sad", params=prm)
    assert 0.5 < r.share < 1 and r.clamped
    with pytest.raises(MeshError):
        facegen.generate(big, p * [sx, sy], "sad", params=prm, strict=True)


def _brow_lower_arrays(p68):
    """safe_field's arrays (names, xy, disp, pinned) of AU4 on a 68-point face."""
    from facegen.deformation.expressions import get_expression
    from facegen.deformation.mesh.field import point_arrays

    fp = facegen.FeaturePoints.from_ibug68(p68).with_corrections()
    disp = get_expression("brow_lower").displacements(fp)
    pts = {n: np.asarray(p, float) for n, p in fp.items()}
    located = [n for n in pts if fp.meta[n].source != "correction"]
    return point_arrays(pts, disp, located)


def test_symmetric_preset_is_shortened_on_both_sides():
    """A fold near one brow shortens its mirror image too (``safe_field(symmetric=True)``,
    the default): one brow lowered and the other not reads as a sneer. Without it, only the
    folding side is shortened. Both brow heads move down alike; an eye point sits close below
    the right one only (the gap and the move vary: the fold test samples a grid)."""
    from facegen.deformation.mesh.field import safe_field

    names = ["brow_r_inner", "brow_l_inner", "eye_r_top", "eye_l_top", "nose_tip", "face_top"]
    one_sided = 0
    for gap in (22.0, 25.0, 28.0, 32.0):
        for move in (14.0, 18.0, 22.0):
            xy = np.array([[100., 100.], [200., 100.], [100., 100. + gap], [200., 170.],
                           [150., 250.], [150., 30.]])
            d = np.zeros_like(xy)
            d[0] = d[1] = [0.0, move]
            pinned = np.ones(len(xy), bool)
            both = safe_field(xy, d, names, pinned, (300, 300), 100.0)[1]
            free = safe_field(xy, d, names, pinned, (300, 300), 100.0, symmetric=False)[1]
            assert both[0] == both[1] == min(free[0], free[1])
            assert (both[2:] == 1).all() and (free[2:] == 1).all()
            if free[0] < 1 == free[1]:
                one_sided += 1
    assert one_sided >= 2


def test_jaw_contour_puts_the_jaw_on_the_outline():
    """The contour fitted to the 17 jaw points has them at radius ~1 on both sides and the
    chin at 1; a wider jaw gives a wider contour (the estimate from the brow ends does not
    move), and a jaw that is not 17 points is refused."""
    from helpers import face68

    from facegen.deformation.mesh import face_contour, face_frame, jaw_contour
    from facegen.deformation.mesh.frame import contour_radius
    from facegen.points import FeaturePoints

    p68 = face68()
    fp = FeaturePoints.from_ibug68(p68).with_corrections()
    u, v = face_frame(fp)
    fitted = jaw_contour(fp, p68[:17])
    r = contour_radius(p68[:17], fitted, u, v)
    for side in (slice(0, 8), slice(9, 17)):
        assert np.median(r[side]) == pytest.approx(1.0, abs=0.03)
    assert r[8] == pytest.approx(1.0)                   # the chin: the half height
    wide = p68[:17].copy()
    wide[:, 0] = 200 + 1.2 * (wide[:, 0] - 200)
    # the estimate cannot see the jaw; the fit widens with it
    assert face_contour(fp)[1] == pytest.approx(face_contour(FeaturePoints.from_ibug68(
        np.vstack([wide, p68[17:]])).with_corrections())[1], rel=1e-3)
    assert all(w > 1.15 * f for w, f in zip(jaw_contour(fp, wide)[1], fitted[1], strict=True))
    with pytest.raises(MeshError):
        jaw_contour(fp, p68[:10])


def test_window_follows_the_jaw_so_the_cheeks_move():
    """With a 68-point set the faded field's window is fitted to its jaw: a jaw wider than
    the brow ends lets AU6's cheek point (a skin point, not Table 1's point at the brow
    end's x) move in full, and the points beyond the jaw stay where they are."""
    from helpers import face68, face_image

    from facegen.deformation.expressions import skin_points
    from facegen.deformation.generate import outline_window

    p68 = face68()
    p68[:17, 0] = 200 + 1.25 * (p68[:17, 0] - 200)      # a broad face
    img = face_image()
    r = facegen.generate(img, p68, "cheek_raise")
    assert r.applied["cheek_r_center"] > 0.95 and r.applied["cheek_l_center"] > 0.95
    assert "eye_r_below_outer" not in r.table
    # every moved name is placed: a feature point or a skin point
    assert set(r.displacements) <= set(r.points) | set(r.skin_points)
    np.testing.assert_allclose(r.skin_points["cheek_r_center"],
                               skin_points(r.points)["cheek_r_center"])
    wide = outline_window(r.points, jaw=p68[:17])
    narrow = outline_window(r.points)
    beside = skin_points(r.points)["cheek_r_center"] + [-30.0, 0.0]
    assert wide.value(beside[None])[0] > narrow.value(beside[None])[0]
    far = p68[:17] + (p68[:17] - p68[:17].mean(axis=0)) * 0.1
    np.testing.assert_allclose(r.faded(far), 0.0, atol=1e-9)


def test_paper_triangles_move_the_skin_points_stand_ins():
    """Params.paper() has no vertex at a skin point: AU6 and AU17 move Table 1's points
    instead (as before the skin points), and the share counts them."""
    from helpers import face68, face_image

    r = facegen.generate(face_image(), face68(), "sad", params=facegen.Params.paper())
    assert "chin_center" not in r.table
    assert r.table["mouth_r_below"][1] < 0 and r.table["mouth_l_below"][1] < 0
    assert r.applied["mouth_r_below"] > 0.5


def test_corner_holds_keep_the_cheek_beside_a_moving_corner():
    """WarpParams.corner_hold: the skin corner_hold lip lengths straight out from each mouth
    corner stays where it is while the corner is pulled up and back (AU12), so the cheek
    between them bunches; without the holds the field carries that skin along with the
    corner. The corner still gets its move."""
    from helpers import face68, face_image

    from facegen.deformation.generate import corner_holds

    img, p68 = face_image(), face68()
    p68[:17, 0] = 200 + 1.3 * (p68[:17, 0] - 200)      # a broad face: the holds inside it
    on = facegen.generate(img, p68, "lip_corner_pull")
    off = facegen.generate(img, p68, "lip_corner_pull",
                           params=facegen.Params().replace(warp={"corner_hold": 0.0}))
    holds = corner_holds(on.points, facegen.Params().warp.corner_hold)
    lip = np.hypot(*(on.points.xy("mouth_l_corner") - on.points.xy("mouth_r_corner")))
    r = on.points.xy("mouth_r_corner")
    assert np.linalg.norm(holds["cheek_r_hold"] - r) == pytest.approx(0.45 * lip)
    assert holds["cheek_r_hold"][0] < r[0]              # out across the face, image left
    here = np.vstack([holds["cheek_r_hold"], holds["cheek_l_hold"]])
    np.testing.assert_allclose(on.faded(here), 0.0, atol=1e-6)
    assert np.hypot(*off.faded(here).T).min() > 1.0
    assert on.applied["mouth_r_corner"] > 0.9 and on.applied["mouth_l_corner"] > 0.9
    assert corner_holds(on.points, 0.0) == {}


def test_a_brow_that_would_keep_under_half_is_shortened_whole():
    """When less than half of the blamed points' moves is safe, every moved point of their
    organ is shortened together: before, a low brow kept 0.40 of its head's move and 0.96
    of its middle's, and the brow kinked (seen on the astronaut's angry; here both brow heads
    are blamed, so both brows are shortened whole)."""
    from helpers import face68

    from facegen.deformation.mesh.field import safe_field

    p68 = face68()
    p68[23:26, 1] += 12
    p68[43:45, 1] -= 4
    names, xy, d, pinned = _brow_lower_arrays(p68)
    _, k = safe_field(xy, d, names, pinned, (400, 400), 80.0, symmetric=False)
    keep = dict(zip(names, k, strict=True))
    brow = [keep[f"brow_l_{s}"] for s in ("inner", "top", "center", "inner_upper")]
    assert max(brow) == min(brow) and 0 < brow[0] < 0.5


def test_safe_field_stops_at_the_fold_not_short_of_it():
    """Two brow heads moved towards each other fold the skin between them past about 0.8 of
    their moves: safe_field shortens both alike to the largest share its fold test allows,
    which leaves the map turned over nowhere on a grid ten times finer, and 4 % more of the
    move does fold it (a search that stopped short, or a check grid that missed the fold,
    fails one of the two)."""
    from facegen.deformation.mesh.field import faded_field, organ_group, safe_field

    xy = np.array([[130., 150.], [170., 150.], [100., 150.], [200., 150.], [150., 200.],
                   [150., 100.]])
    names = ["brow_r_inner", "brow_l_inner", "brow_r_outer", "brow_l_outer", "nose_tip",
             "face_top"]
    disp = np.zeros_like(xy)
    disp[0], disp[1] = [18.0, 0.0], [-18.0, 0.0]
    pinned = np.ones(len(xy), bool)
    _, keep = safe_field(xy, disp, names, pinned, (300, 300), 60.0)
    assert 0.5 < keep[0] < 1 and keep[0] == keep[1] and (keep[2:] == 1).all()

    def min_det(k):
        f = faded_field(xy, disp * k[:, None], [organ_group(n) for n in names], pinned, 60.0)
        g = np.stack(np.meshgrid(np.arange(80, 220, 0.5), np.arange(100, 200, 0.5)),
                     -1).reshape(-1, 2)
        _, j = f.evaluate(g, jacobian=True)
        return ((1 + j[:, 0, 0]) * (1 + j[:, 1, 1]) - j[:, 0, 1] * j[:, 1, 0]).min()

    assert min_det(keep) > 0
    assert min_det(np.minimum(keep * 1.04, 1.0)) < facegen.Params().warp.min_area_fraction


def _band_case():
    """A field of three organs (two of whose points nearly coincide, so that the fit merges
    them) under an outline window whose band crosses the moved region."""
    from facegen.deformation.mesh.field import OutlineWindow

    xy = np.array([[120.0, 140.0], [160.0, 140.0], [140.0, 190.0], [140.0, 190.2],
                   [100.0, 100.0], [180.0, 100.0], [140.0, 60.0]])
    disp = np.array([[-9.0, 5.0], [9.0, 5.0], [0.0, 8.0], [0.0, 8.0], [0.0, -6.0],
                     [0.0, -6.0], [0.0, 0.0]])
    groups = ["mouth", "mouth", "chin", "chin", "brow_r", "brow_l", "face"]
    pinned = np.ones(len(xy), bool)
    window = OutlineWindow(np.array([140.0, 120.0]), (70.0, 62.0), 80.0, np.array([1.0, 0.0]),
                           np.array([0.0, 1.0]), 2.5, 0.8, 1.0)
    return xy, disp, groups, pinned, window


def _numba_or_skip():
    pytest.importorskip("numba")


def test_compiled_fit_is_the_numpy_fit():
    """faded_field's compiled levels (merging included) give the numpy loop's field: the same
    centres, and coefficients within rounding; each point then reaches its target."""
    from facegen.deformation.mesh import field as F

    _numba_or_skip()
    xy, disp, groups, pinned, window = _band_case()
    fast = F.faded_field(xy, disp, groups, pinned, 60.0, window=None)
    saved = F._JITTED.get(F._fit_kernel, "absent")
    F._JITTED[F._fit_kernel] = None
    try:
        slow = F.faded_field(xy, disp, groups, pinned, 60.0, window=None)
    finally:
        if saved == "absent":
            F._JITTED.pop(F._fit_kernel)
        else:
            F._JITTED[F._fit_kernel] = saved
    # the coinciding chin points are one centre (7 points, 3 organs' levels)
    assert len(fast.centres) == len(slow.centres) < 3 * len(xy)
    assert np.array_equal(fast.centres, slow.centres)
    assert np.array_equal(fast.radii, slow.radii)
    np.testing.assert_allclose(fast.coef, slow.coef, rtol=1e-9, atol=1e-9)
    tgt = xy + disp
    np.testing.assert_allclose(fast(tgt[[0, 1, 4, 5]]), -disp[[0, 1, 4, 5]], atol=1e-6)
    # the merged pair's centre is the first one's target
    np.testing.assert_allclose(fast(tgt[2:3]), -disp[2:3], atol=1e-6)


def test_window_gradient_kernel_is_the_stencils_everywhere():
    """The compiled window gradient skips the stencils only where they are flat: the same
    numbers as the five-stencil central differences, inside, in the band and beyond, and a
    gradient that is not zero across the band."""

    _numba_or_skip()
    window = _band_case()[4]
    g = np.stack(np.meshgrid(np.arange(40, 240, 0.7), np.arange(20, 260, 0.7)),
                 -1).reshape(-1, 2)
    val, grad = window.evaluate(g)
    h = 0.01
    stencils = window.value(np.vstack([g, g + [h, 0], g - [h, 0], g + [0, h], g - [0, h]]))
    v = stencils.reshape(5, -1)
    assert np.array_equal(val, v[0])
    assert np.array_equal(grad[:, 0], (v[1] - v[2]) / (2 * h))
    assert np.array_equal(grad[:, 1], (v[3] - v[4]) / (2 * h))
    band = (val > 0) & (val < 1)
    assert band.sum() > 100 and (np.abs(grad[band]).max(axis=1) > 0).mean() > 0.9
    assert (val == 1).sum() > 100 and (val == 0).sum() > 100


def test_grid_sums_are_the_pointwise_field():
    """grid_values and grid_determinants (each radial function visiting its own support's
    nodes) give the point-by-point field's numbers bit for bit, window included, on axes
    whose last step is shorter; the determinant is not 1 where the field moves."""
    from facegen.deformation.mesh.field import faded_field, grid_determinants, grid_values

    xy, disp, groups, pinned, window = _band_case()
    f = faded_field(xy, disp, groups, pinned, 60.0, window=window)
    xs = np.r_[np.arange(30.0, 250.0, 7.0), 251.0]
    ys = np.r_[np.arange(10.0, 270.0, 7.0), 271.0]
    nodes = np.stack(np.meshgrid(xs, ys), -1).reshape(-1, 2)
    assert np.array_equal(grid_values(f, xs, ys), f(nodes))
    b, jac = f.evaluate(nodes, jacobian=True)
    det = (1 + jac[:, 0, 0]) * (1 + jac[:, 1, 1]) - jac[:, 0, 1] * jac[:, 1, 0]
    got = grid_determinants(f, xs, ys)
    assert np.array_equal(got, det)
    assert np.array_equal(grid_determinants(f, xs, ys, window.evaluate(nodes)), det)
    assert np.abs(det - 1).max() > 0.05 and (np.abs(b).max(axis=1) == 0).any()


@pytest.mark.slow
def test_sad_mouth_is_one_arch_not_a_wave():
    """Sad's lip line (mouth_center to each corner) goes down steadily towards the corner on
    every dev face, in both modes: nowhere does it dip below a point further out by more than
    0.04 lip lengths. With the lips' sides down 1/10 (0.37 of the corners' drop) it dipped
    0.06-0.08 inside the corners on three faces: a cartoon's wavy mouth."""
    from facegen.deformation.mesh.field import achieved
    from facegen.deformation.mesh.frame import face_frame

    worst = []
    for name, img, p in _dev():
        for mode in ("smooth", "triangles"):
            r = facegen.generate(img, p, "sad",
                                 params=facegen.Params().replace(warp={"mode": mode}))
            pts = r.points
            _, v = face_frame(pts)
            c = np.asarray(pts["mouth_center"], float)
            lip = float(np.hypot(*(np.subtract(pts["mouth_l_corner"], pts["mouth_r_corner"]))))
            for s in ("r", "l"):
                k = np.asarray(pts[f"mouth_{s}_corner"], float)
                xy = c + np.linspace(0, 1, 41)[:, None] * (k - c)
                down = (achieved(r.faded, xy, xy - r.faded(xy)) - xy) @ v
                assert down[-1] > 0.05 * lip, (name, mode, s)       # the corner goes down
                dip = max(down[:i + 1].max() - down[i] for i in range(len(down)))
                worst.append((dip / lip, name, mode, s))
    assert max(worst)[0] < 0.04, max(worst)
