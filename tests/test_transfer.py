"""facegen.transfer: an organ's triangles drawn at another place (the paper's Conclusions)."""

from __future__ import annotations

import numpy as np
import pytest

import facegen
from facegen.deformation.mesh.transform import signed_areas
from facegen.deformation.transfer import ORGAN_KEYS, organ_triangles, transfer, transfer_targets
from facegen.deformation.warp import sample, triangle_ids
from facegen.errors import InvalidParamsError, MeshError


@pytest.fixture(scope="module")
def easy():
    try:
        face = next(iter(facegen.synthetic.load_set("easy")))
    except (FileNotFoundError, StopIteration):
        pytest.skip("data_synthetic/easy is not in this checkout")
    return face.image, face.points.with_corrections(overwrite=False)


def test_the_organs_triangles_come_from_the_name_tables():
    assert organ_triangles("eye_r") == [("eye_r_outer", "eye_r_top", "eye_r_inner"),
                                        ("eye_r_outer", "eye_r_inner", "eye_r_bottom")]
    assert len(organ_triangles("mouth")) == 8
    assert all("mouth_center" in t for t in organ_triangles("mouth"))
    brow = organ_triangles("brow_l")
    assert len(brow) == 4 and all(n.startswith("brow_l_") for t in brow for n in t)
    assert not any(n.endswith("top_upper") for t in brow for n in t)
    with pytest.raises(InvalidParamsError, match="unknown organ"):
        organ_triangles("ear")


@pytest.mark.parametrize(("organ", "to"), [("eye_r", "forehead"), ("eye_l", "mouth"),
                                           ("mouth", "forehead"), ("brow_r", "forehead"),
                                           ("eye_r", "eye_l")])
def test_a_transfer_changes_only_the_target_triangles_and_copies_the_organ(easy, organ, to):
    img, pts = easy
    r = transfer(img, pts, organ, to)
    assert r.image.shape == img.shape and r.image.dtype == np.uint8
    h, w = img.shape[:2]
    rows, cols, tri, _ = triangle_ids((h, w), r.target_xy, r.triangles,
                                      np.arange(len(r.triangles)))
    inside = np.zeros((h, w), bool)
    inside[rows, cols] = True
    changed = (r.image != img).any(axis=2)
    # exact outside the target triangles
    assert not changed[~inside].any()
    assert changed.sum() > 0.3 * inside.sum()
    # each pixel inside is the original sampled at its (t, s) in the organ's own triangle
    tr = r.transform
    p = np.stack([cols, rows], axis=1).astype(np.float64)
    src = tr.inverse(p)
    assert np.isfinite(src).all()
    want = sample(img, src[:, 0], src[:, 1], kernel="bicubic", a=-1.0, backend="numpy")
    diff = np.abs(want.astype(int) - r.image[rows, cols].astype(int))
    assert diff.max() <= 1 and (diff == 0).mean() > 0.99
    # and the source positions lie in the organ's own triangles
    sx, sy = src.T
    assert sx.min() >= r.source_xy[:, 0].min() - 1e-3 and sx.max() <= r.source_xy[:, 0].max() + 1e-3
    assert sy.min() >= r.source_xy[:, 1].min() - 1e-3 and sy.max() <= r.source_xy[:, 1].max() + 1e-3


def test_key_points_land_on_the_target(easy):
    img, pts = easy
    names, src, dst = transfer_targets(pts, "eye_r", "mouth")
    for a, b in zip(ORGAN_KEYS["eye_r"], ORGAN_KEYS["mouth"], strict=True):
        assert np.allclose(dst[names.index(a)], pts[b])
    # the forehead: left and right key points level with each other as the brow starts are,
    # above every brow point, and the shape the organ's own (a similarity)
    names, src, dst = transfer_targets(pts, "eye_r", "forehead")
    key = [names.index(n) for n in ORGAN_KEYS["eye_r"]]
    top = min(pts["brow_r_top"][1], pts["brow_l_top"][1])
    assert dst[:, 1].max() < top
    d_src = np.linalg.norm(src[key[2]] - src[key[0]])
    d_dst = np.linalg.norm(dst[key[2]] - dst[key[0]])
    assert d_dst == pytest.approx(np.linalg.norm(np.subtract(pts["brow_l_inner"],
                                                             pts["brow_r_inner"])))
    k = d_dst / d_src
    for i in range(len(names)):
        for j in range(i):
            assert np.linalg.norm(dst[i] - dst[j]) == pytest.approx(
                k * np.linalg.norm(src[i] - src[j]), rel=1e-9)
    # a point: the key quad's centre goes there, scale about it
    names, src, dst = transfer_targets(pts, "mouth", (150.0, 120.0), scale=0.5)
    q = np.array([dst[names.index(n)] for n in ORGAN_KEYS["mouth"]])
    assert np.allclose(q.mean(axis=0), (150, 120))
    qs = np.array([src[names.index(n)] for n in ORGAN_KEYS["mouth"]])
    assert np.allclose(q - q.mean(0), 0.5 * (qs - qs.mean(0)))
    # interior points (the mouth centre) follow the quad's triangles: orientation kept
    tri = np.array([[names.index(n) for n in t] for t in organ_triangles("mouth")])
    assert (np.sign(signed_areas(src, tri)) == np.sign(signed_areas(dst, tri))).all()


def test_bad_targets_are_mesh_errors_naming_organ_and_target(easy):
    img, pts = easy
    h, w = img.shape[:2]
    with pytest.raises(MeshError, match=r"eye_r to \(5\.0, 5\.0\).*off the"):
        transfer(img, pts, "eye_r", (5.0, 5.0))
    with pytest.raises(MeshError, match=r"eye_r to 'eye_r' overlaps eye_r itself"):
        transfer(img, pts, "eye_r", "eye_r")
    c = np.mean([pts[n] for n in ORGAN_KEYS["mouth"]], axis=0)
    with pytest.raises(MeshError, match="overlaps mouth itself"):
        transfer(img, pts, "mouth", (c[0] + 4, c[1] + 2))
    with pytest.raises(MeshError, match="mouth to 'forehead'.*off the"):
        transfer(img, pts, "mouth", "forehead", scale=40)
    with pytest.raises(InvalidParamsError, match="unknown place"):
        transfer(img, pts, "eye_r", "elbow")
    with pytest.raises(InvalidParamsError, match="positive"):
        transfer(img, pts, "eye_r", "forehead", scale=0)
    assert w > 0


def test_into_draws_over_an_expression_and_the_kernel_is_params(easy):
    img, pts = easy
    happy = facegen.generate(img, pts, "happy").image
    r = transfer(img, pts, "eye_l", "forehead", into=happy)
    changed = (r.image != happy).any(axis=2)
    assert changed.any()
    assert np.array_equal(r.image[~changed], happy[~changed])
    lin = transfer(img, pts, "eye_l", "forehead",
                   params=facegen.Params().replace(warp={"kernel": "bilinear"}))
    cubic = transfer(img, pts, "eye_l", "forehead")
    assert not np.array_equal(lin.image, cubic.image)
    # both change the same target triangles only
    assert not ((lin.image != cubic.image).any(2) & ~((lin.image != img).any(2)
                                                      | (cubic.image != img).any(2))).any()
    with pytest.raises(InvalidParamsError, match="shape"):
        transfer(img, pts, "eye_l", "forehead", into=happy[:10])


def test_transfer_is_exported_from_the_package(astronaut):
    pts = facegen.analyze(astronaut).points
    r = facegen.transfer(astronaut, pts, organ="eye_r", to="forehead")
    assert (r.image != astronaut).any(axis=2).sum() > 50


# --- the command line ------------------------------------------------------------------------
def _cli(*args):
    import subprocess
    import sys
    from pathlib import Path

    return subprocess.run([sys.executable, "-m", "facegen", *map(str, args)],
                          capture_output=True, text=True, timeout=300,
                          cwd=Path(__file__).resolve().parent.parent)


def test_parse_transfer():
    from facegen.deformation.transfer import parse_transfer

    assert parse_transfer("eye_r:forehead") == ("eye_r", "forehead", 1.0)
    assert parse_transfer("mouth:250,90:0.8") == ("mouth", (250.0, 90.0), 0.8)
    for bad, why in (("eye_r", "ORGAN:PLACE"), ("ear:forehead", "unknown organ"),
                     ("eye_r:elbow", "unknown place"), ("eye_r:1,x", "two numbers"),
                     ("eye_r:forehead:big", "SCALE")):
        with pytest.raises(InvalidParamsError, match=why):
            parse_transfer(bad)


@pytest.mark.slow
def test_generate_command_with_transfer(tmp_path, easy):
    img, pts = easy
    face = tmp_path / "face.png"
    facegen.save_image(face, img)
    points = tmp_path / "face.points.json"
    pts.to_json(points)
    out = tmp_path / "third_eye.png"
    res = _cli("generate", face, "-e", "happy", "-k", "0", "--points", points,
               "--transfer", "eye_r:forehead", "-o", out)
    assert res.returncode == 0, res.stderr
    got = facegen.load_image(out)
    np.testing.assert_array_equal(got, transfer(img, pts, "eye_r", "forehead").image)
    # over an expression, twice
    both = tmp_path / "both.png"
    res = _cli("generate", face, "-e", "happy", "--points", points, "--transfer",
               "eye_r:forehead", "--transfer", "eye_l:mouth:0.8", "-o", both)
    assert res.returncode == 0, res.stderr
    happy = facegen.generate(img, pts, "happy").image
    want = transfer(img, pts, "eye_l", "mouth", 0.8,
                    into=transfer(img, pts, "eye_r", "forehead", into=happy).image).image
    np.testing.assert_array_equal(facegen.load_image(both), want)
    # a bad target: one line naming organ and target
    res = _cli("generate", face, "-e", "happy", "--points", points, "--transfer",
               "eye_r:eye_r", "-o", tmp_path / "bad.png")
    assert res.returncode == 1 and "Traceback" not in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
    assert "eye_r to 'eye_r' overlaps" in res.stderr
