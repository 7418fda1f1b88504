"""facegen.generate: end to end, safety, and where the table points land."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import face68, face_image, face_points

import facegen
from facegen.deformation.generate import generate
from facegen.errors import MeshError

#: The paper's triangles with their anchor ring (WarpParams.fade = 0), raising MeshError on a
#: fold: what these tests of the mesh were written for (the faded field: tests/test_field.py)
PAPER = facegen.Params().replace(warp={"fade": 0.0, "mode": "triangles", "clamp": False})

def test_callable_from_the_package_and_identity():
    img = face_image()
    r = facegen.generate(img, face68(), expression="happy", intensity=0)
    assert np.array_equal(r.image, img)
    assert r.source_mesh.shape == r.target_mesh.shape and r.source_mesh.shape[1:] == (3, 2)


def test_happy_changes_only_inside_moved_triangles():
    img = face_image()
    r = generate(img, face_points(), expression="happy", params=PAPER)
    changed = (r.image != img).any(axis=2)
    assert changed.sum() > 2000
    tr = r.transforms["face"]
    yy, xx = np.nonzero(changed)
    p = np.stack([xx, yy], 1).astype(float)
    inside = np.zeros(len(p), bool)
    for k in np.flatnonzero(tr.moved):
        a, b, c = tr.dst[tr.triangles[k]]
        ts = (p - a) @ np.linalg.inv(np.stack([b - a, c - a], 1)).T
        inside |= (ts >= -1e-6).all(1) & (ts.sum(1) <= 1 + 1e-6)
    assert inside.all()


@pytest.mark.parametrize(("expression", "points"), [
    ("corners_up", ("mouth_r_corner", "mouth_l_corner", "mouth_top", "mouth_bottom")),
    ("corners_down", ("mouth_r_corner", "mouth_bottom", "mouth_r_lower")),
    ("frown", ("brow_r_inner", "brow_l_inner", "brow_r_top")),
    ("brow_raise", ("brow_r_inner", "brow_l_outer")),
])
def test_table_points_land_where_the_tables_say(expression, points):
    """A dot drawn at each source point is found, after the warp, at the table's target."""
    fp = face_points()
    img = np.full((400, 400, 3), 128, np.uint8)
    yy, xx = np.mgrid[0:400, 0:400].astype(float)
    for n in points:
        x, y = fp[n]
        blob = 100 * np.exp(-((xx - x) ** 2 + (yy - y) ** 2) / (2 * 1.2 ** 2))
        img[..., 0] = np.clip(img[..., 0] + blob, 0, 255).astype(np.uint8)
    r = generate(img, fp, expression=expression, params=facegen.Params().replace(
        warp={"cubic_a": -0.5}))
    # the dot lands where generate says the point went (the table's move, or what the
    # fold test kept of it)
    for n in points:
        tx, ty = np.array(fp[n]) + r.displacements[n]
        win = (slice(int(ty) - 5, int(ty) + 6), slice(int(tx) - 5, int(tx) + 6))
        wgt = r.image[..., 0][win].astype(float) - 128
        wgt[wgt < 5] = 0
        cy = (wgt * yy[win]).sum() / wgt.sum()
        cx = (wgt * xx[win]).sum() / wgt.sum()
        # the warp maps the table's target exactly back onto the source point
        back = r.transforms["face"].inverse(np.array([[tx, ty]]))[0]
        assert np.hypot(*(back - fp[n])) < 0.5
        # and the dot moved with it: its centroid is nearer the target than the source
        assert np.hypot(cx - tx, cy - ty) < 0.5 * np.hypot(*r.displacements[n]), n


def test_fold_names_the_point_and_clamp_limits():
    img = face_image()
    fp = face_points()
    # the lip upper point pushed far below the lower lip folds the lip triangles
    big = {"mouth_top": (0.0, 40.0)}
    with pytest.raises(MeshError) as e:
        generate(img, fp, displacements=big, params=PAPER)
    assert e.value.point == "mouth_top"
    r = generate(img, fp, displacements=big, clamp=True, params=PAPER)
    k = r.clamped["mouth_top"]
    assert 0 < k < 1
    # the largest safe step: a little more folds
    generate(img, fp, displacements={"mouth_top": (0.0, 40.0 * (k - 0.01))}, params=PAPER)
    with pytest.raises(MeshError):
        generate(img, fp, displacements={"mouth_top": (0.0, 40.0 * (k + 0.01))},
                 params=PAPER)
    tr = r.transforms["face"]
    from facegen.deformation.mesh.transform import signed_areas
    assert (signed_areas(tr.dst, tr.triangles) > 0).all()      # never torn
    # a point off the image
    with pytest.raises(MeshError, match="off the") as e:
        generate(img, fp, displacements={"brow_r_outer": (-500.0, 0.0)}, params=PAPER)
    assert e.value.point == "brow_r_outer"


def test_points_from_a_file_and_68(tmp_path):
    img = face_image()
    path = tmp_path / "p.json"
    face_points().to_json(path)
    a = generate(img, str(path), expression="sad").image
    b = generate(img, face68(), expression="sad").image
    # the file rounds points to 1/1000 px
    assert np.abs(a.astype(int) - b).max() <= 2 and not np.array_equal(a, img)
    # an expression from its JSON file does what the preset does
    recipe = tmp_path / "sad.json"
    facegen.EXPRESSIONS["sad"].to_json(recipe)
    assert np.array_equal(generate(img, face68(), expression=str(recipe)).image, b)
    with pytest.raises(facegen.InvalidParamsError):
        generate(img, face68(), expression="grumpy")


def test_dev_faces_presets(dev_faces, artifacts):
    import cv2

    for path, p68 in dev_faces[:2]:
        img = facegen.load_image(path)
        for e in ("happy", "tired"):
            r = generate(img, p68, expression=e, clamp=True)
            assert r.image.shape == img.shape
            cv2.imwrite(str(artifacts / f"{path.stem}_{e}.png"), r.image[..., ::-1])


# Tables 2-4 by hand: point -> (out, down) in units of the organ (brow width/length, lip
# length); diagonal moves are along 45 degrees. Limits that do not bind on this face.
_D = 1 / np.sqrt(2)
TABLES = {
    "frown": {"brow_{s}_inner": (-1 / 4, 1 / 7)},
    "brow_raise": {"brow_{s}_inner": (0, -1 / 9), "brow_{s}_outer": (0, 1 / 12),
                   "brow_{s}_top": (0, 1 / 12)},
    "corners_up": {"mouth_{s}_corner": (_D / 4, -_D / 4), "mouth_{s}_upper": (1 / 15, 0),
                   "mouth_{s}_lower": (_D / 15, -_D / 15), "mouth_top": (0, 1 / 15)},
    "corners_down": {"mouth_{s}_corner": (_D / 3, _D / 3), "mouth_{s}_upper": (0, 1 / 15),
                     "mouth_l_lower": (_D / 15, _D / 15), "mouth_r_lower": (_D / 11, _D / 11)},
}


@pytest.mark.parametrize("expression", sorted(TABLES))
def test_synthetic_face_points_land_where_the_tables_say(expression):
    synthetic = pytest.importorskip("facegen.tools.synthetic")
    face = synthetic.render_face(0)
    fp = face.points
    eye_r = (fp.xy("eye_r_inner") + fp.xy("eye_r_outer")) / 2
    eye_l = (fp.xy("eye_l_inner") + fp.xy("eye_l_outer")) / 2
    u = (eye_l - eye_r) / np.hypot(*(eye_l - eye_r))
    v = np.array([-u[1], u[0]])
    lip = np.hypot(*(fp.xy("mouth_l_corner") - fp.xy("mouth_r_corner")))
    h, w = face.image.shape[:2]
    r = generate(face.image, fp, expression=expression, params=PAPER)
    tr = r.transforms["face"]
    for pattern, (out, down) in TABLES[expression].items():
        for s in ("r", "l") if "{s}" in pattern else ("",):
            name = pattern.format(s=s)
            side = "r" if "_r_" in name else "l"
            unit = lip if name.startswith("mouth") else \
                np.hypot(*(fp.xy(f"brow_{side}_outer") - fp.xy(f"brow_{side}_inner")))
            sign = -1 if side == "r" else 1
            src = fp.xy(name)
            if expression == "frown":
                # the documented limit: the brow start points keep FROWN_KEEP_GAP of their
                # gap
                from facegen.deformation.expressions import FROWN_KEEP_GAP

                gap = np.dot(fp.xy("brow_l_inner") - fp.xy("brow_r_inner"), u)
                out = -min(-out, (1 - FROWN_KEEP_GAP) / 2 * gap / unit)
            want = src + unit * (out * sign * u + down * v)
            if name == "mouth_top":
                # the documented limit: at most half way to the mouth centre
                to = fp.xy("mouth_center") - src
                e = to / np.hypot(*to)
                along = np.dot(want - src, e)
                want = want - max(0.0, along - 0.5 * np.hypot(*to)) * e
            got = tr.dst[r.meshes["face"].index(name)]
            if expression == "corners_down" and name.endswith("_corner"):
                # the documented limit binds on this face (a third of the lip length down
                # and out reaches the jaw line): the move keeps the table's direction and
                # is shortened to keep the corner inside the face contour
                from facegen.deformation.expressions import CHEEK_KEEP
                from facegen.deformation.mesh.frame import contour_radius, face_contour

                move, table = got - src, want - src
                k = np.dot(move, table) / np.dot(table, table)
                assert 0.2 < k < 0.8, (name, k)
                assert np.hypot(*(move - k * table)) < 0.5, name
                rad = contour_radius(got, face_contour(dict(fp.items())), u, v)[0]
                assert rad == pytest.approx(1 - CHEEK_KEEP, abs=1e-3)
                want = got
            assert np.hypot(*(got - want)) < 0.5, (name, got - want)
            # the warp takes the content at the source point to the table's target: decode
            # a ramp image (bilinear reproduces ramps) around the point
            yy, xx = np.mgrid[0:h, 0:w].astype(float)
            ramp = np.stack([128 + 8 * (xx - src[0]), 128 + 8 * (yy - src[1]),
                             np.zeros_like(xx)], -1)
            img = np.clip(np.rint(ramp), 0, 255).astype(np.uint8)
            out_img = generate(img, fp, expression=expression,
                               params=PAPER.replace(warp={"kernel": "bilinear", "fade": 0.0,
                                                          "mode": "triangles"})).image
            p = np.rint(want).astype(int)
            decoded = (out_img[p[1], p[0], :2].astype(float) - 128) / 8 + src
            expect = tr.inverse(p[None].astype(float))[0]
            # grey levels round to 1/16 px, OpenCV's bilinear positions to 1/32 px
            assert np.hypot(*(decoded - expect)) < 0.15
            # and the source point maps exactly onto the target
            assert np.hypot(*(tr.inverse(want[None])[0] - src)) < 0.5


def _outside_change(face, expression):
    """Largest grey-level change outside the true face mask (dilated by 3 px) below the
    eyes (the jaw line and the background beside the cheeks and chin; above the brows the
    mask ends at the hairline, and a brow raise lifts the forehead with it) and the number
    of pixels changed inside the mask."""
    import cv2

    r = generate(face.image, face.points, expression=expression)
    diff = np.abs(r.image.astype(int) - face.image.astype(int)).max(axis=2)
    near = cv2.dilate(face.mask.astype(np.uint8), np.ones((7, 7), np.uint8)) > 0
    below = np.arange(diff.shape[0])[:, None] > max(face.points["eye_r_bottom"][1],
                                                     face.points["eye_l_bottom"][1])
    return int(diff[~near & below].max()), int((diff[face.mask] > 8).sum())


@pytest.mark.parametrize("expression", ["sad", "corners_down", "happy", "brow_raise"])
def test_face_outline_and_background_do_not_move(expression):
    """The mouth's displacement stays inside the cheek: the jaw does not bulge and the
    background beside it does not move."""
    synthetic = pytest.importorskip("facegen.tools.synthetic")
    for seed in (0, 1, 2):
        face = synthetic.render_face(seed)
        outside, inside = _outside_change(face, expression)
        assert outside <= 3, (seed, outside)
        assert inside > 300, seed                       # and the face did change


@pytest.mark.parametrize("expression", ["sad", "corners_down", "happy", "angry", "tired"])
def test_dev_faces_jaw_contour_does_not_move(dev_faces, expression):
    """On the real photos, the backward map at the lower jaw points of the 68-point
    reference (which generate never sees) is the identity: no bulge, no kink."""
    for path, p68 in dev_faces:
        img = facegen.load_image(path)
        r = generate(img, p68, expression=expression)
        jaw = p68[2:15]
        # the faded field is exact where it is; its mesh is only drawn in the smooth mode
        back = jaw + r.faded(jaw) if r.faded is not None else \
            r.transforms["face"].inverse(jaw)
        moved = np.hypot(*np.nan_to_num(back - jaw).T)
        assert moved.max() < 0.5, (path.name, moved.round(1))


def test_every_expression_on_every_easy_face_with_its_true_points():
    """With the plain Table 1 brow centre (well out from under the brow upper point) the
    frown folded triangle (top, inner_upper, centre) on 7 of the 20 committed easy faces,
    brow raise on 3 (the brow-diagonal choice of facegen.deformation.mesh fixes it)."""
    synthetic = pytest.importorskip("facegen.tools.synthetic")
    faces = list(synthetic.load_set("easy"))
    assert len(faces) >= 20
    failed = []
    # the paper's own expressions (Tables 2-5) on the paper's triangles; ours (the FACS
    # presets) are made for the faded field, the default
    paper_names = ["paper_happy", "paper_sad", "paper_angry", "paper_tired", "frown",
                   "brow_raise", "corners_up", "corners_down", "eye_close", "lower_lid_raise"]
    assert set(paper_names) <= set(facegen.EXPRESSIONS)
    for face in faces:
        for name in paper_names:
            try:
                r = generate(face.image, face.points, expression=name, params=PAPER)
            except MeshError as exc:
                failed.append((face.name, name, str(exc)))
                continue
            assert not r.clamped, (face.name, name)
    assert not failed, failed


# --- every plausible face (tests/face_cases.py) -------------------------------------------

def _check_case(case, expressions, intensities, *, clamp=True, params=None):
    """generate on one transformed face: an image, no fold, outside the moved triangles
    and at intensity 0 bit-identical; returns {(expression, intensity): share applied}."""
    from face_cases import texture

    from facegen.deformation.mesh.transform import signed_areas
    from facegen.deformation.warp import triangle_ids

    img = texture(case.shape, seed=len(case.name))
    params = params or PAPER
    zero = generate(img, case.points, expression="happy", intensity=0, params=params)
    assert np.array_equal(zero.image, img), case.name
    shares = {}
    for e in expressions:
        for k in intensities:
            try:
                r = generate(img, case.points, expression=e, intensity=k, clamp=clamp,
                             params=params)
            except MeshError as exc:            # pragma: no cover - the failure report
                pytest.fail(f"{case.name} {e} {k}: {exc}")
            assert r.image.shape == img.shape
            changed = np.zeros(img.shape[:2], bool)
            for organ, tr in r.transforms.items():
                assert (signed_areas(tr.dst, tr.triangles) > 0).all(), (case.name, e, k)
                which = tr.moved
                if organ in r.smooth:
                    st = r.smooth[organ]
                    assert np.array_equal(st.support, tr.moved)
                    assert st.min_jacobian_det() > 0, (case.name, e, k)
                    which = st.support
                rows, cols, _, _ = triangle_ids(img.shape[:2], tr.dst, tr.triangles,
                                                np.flatnonzero(which))
                changed[rows, cols] = True
            assert np.array_equal(r.image[~changed], img[~changed]), (case.name, e, k)
            shares[(e, k)] = r.share
    return shares


def _quick_synthetic_cases():
    from face_cases import cases_for, synthetic_faces

    name, pts = synthetic_faces(("easy_0000",))[0]
    return cases_for(name, pts, quick=True)


_SMOOTH = facegen.Params().replace(warp={"mode": "smooth", "fade": 0.0})
#: the paper's expressions (Tables 2-5): what its triangles (fade = 0) are held to; ours, the
#: FACS presets, are made for the faded field (tests/test_field.py)
PAPER_EXPRESSIONS = ("paper_happy", "paper_sad", "paper_angry", "paper_tired", "frown",
                     "brow_raise", "corners_up", "corners_down", "eye_close", "lower_lid_raise")


@pytest.mark.slow
@pytest.mark.parametrize("case", _quick_synthetic_cases(), ids=lambda c: c.name)
def test_every_expression_on_hard_faces_from_committed_points(case):
    """Rolled 45 degrees, turned 1:4, scaled 0.25x/4x, cropped 2 px from the jaw/brows,
    open mouth (built from a committed synthetic face's true points): every expression gives
    an image, none a MeshError."""
    shares = _check_case(case, PAPER_EXPRESSIONS, (1.0, 1.5))
    # the paper's amounts hold without shortening by a fold here (limits aside); but on a
    # face turned 1:4 the brow starts of angry (Table 2's frown at ANGRY_FROWN) fold the
    # strip between them, foreshortened across the face, and only clamp takes them
    presets = ("paper_happy", "paper_sad", "paper_tired") if ":turn" in case.name else \
        ("paper_happy", "paper_sad", "paper_angry", "paper_tired")
    strict = _check_case(case, presets, (1.0,), clamp=False)
    assert min(strict.values()) > 0.5, strict
    assert min(shares.values()) > 0.3, shares
    # the smooth mode on the same case: same checks, no fold of the C1 map either
    _check_case(case, ("paper_happy", "paper_sad", "paper_angry", "paper_tired", "brow_raise"),
                (1.5,), params=_SMOOTH)


def _dev_names():
    from face_cases import dev_faces68

    return [n for n, _ in dev_faces68()] or ["(no dev faces)"]


@pytest.mark.slow
@pytest.mark.parametrize("name", _dev_names())
def test_every_expression_on_hard_dev_faces(dev_faces, name):
    """The transformed cases of each dev face's 68 points: every expression at 1.5, the
    presets at 1 in both modes."""
    from face_cases import cases_for, dev_faces68

    p68 = dict(dev_faces68())[name]
    low = []
    for case in cases_for(name, p68, quick=True):
        shares = _check_case(case, PAPER_EXPRESSIONS, (1.5,))
        shares.update(_check_case(case, PAPER_EXPRESSIONS[:4], (1.0,)))
        low += [(case.name, e, k, round(s, 2)) for (e, k), s in shares.items() if s < 0.3]
        _check_case(case, PAPER_EXPRESSIONS[:4], (1.0,), params=_SMOOTH)
    assert not low, low


def test_applied_share_is_reported_and_strict_still_raises():
    img = face_image()
    fp = face_points()
    r = generate(img, fp, expression="neutral", displacements={"mouth_top": (0.0, 40.0)},
                 clamp=True, params=PAPER)
    k = r.clamped["mouth_top"]
    assert r.applied["mouth_top"] == pytest.approx(k)
    assert r.share == pytest.approx(k)
    assert "mouth_top" in r.summary() and f"{k:.0%}" in r.summary()
    with pytest.raises(MeshError):
        generate(img, fp, displacements={"mouth_top": (0.0, 40.0)}, params=PAPER)
    with pytest.raises(MeshError):
        generate(img, fp, displacements={"mouth_top": (0.0, 40.0)}, strict=True)
    full = generate(img, fp, expression="corners_up", intensity=0.5, params=PAPER)
    assert full.share == pytest.approx(1.0) and full.summary().startswith("applied 100%")
    # the safety limits count as shortening too: happy's lip points stop short of the centre
    from facegen.deformation.generate import applied_share
    per, share = applied_share({"a": (3.0, 4.0), "b": (0.0, 1.0)},
                               {"a": (1.5, 2.0), "b": (0.0, 0.0)})
    assert per == pytest.approx({"a": 0.5, "b": 0.0}) and share == pytest.approx(2.5 / 6)
