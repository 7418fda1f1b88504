"""The warp of section 2.4 and the kernel of Eq. 12-13 (facegen.deformation.warp)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from facegen.deformation.mesh.transform import MeshTransform
from facegen.deformation.warp import cubic_kernel, kernel_weights, sample, triangle_ids, warp_mesh


def test_kernel_is_eq13():
    x = np.array([0, 0.5, 1, 1.5, 2, 2.5, -0.5])
    # a = -1: 1 - 2x^2 + x^3 and 4 - 8x + 5x^2 - x^3
    np.testing.assert_allclose(cubic_kernel(x), [1, 0.625, 0, -0.125, 0, 0, 0.625])
    np.testing.assert_allclose(cubic_kernel(x, a=-0.5), [1, 0.5625, 0, -0.0625, 0, 0, 0.5625])
    t = np.linspace(0, 0.999, 50)
    for a in (-1.0, -0.75, -0.5):
        w = kernel_weights(t, a=a)
        ref = np.stack([cubic_kernel(t + 1, a=a), cubic_kernel(t, a=a),
                        cubic_kernel(1 - t, a=a), cubic_kernel(2 - t, a=a)])
        np.testing.assert_allclose(w, ref, atol=1e-6)


@pytest.mark.parametrize("a", [-1.0, -0.75, -0.5])
@pytest.mark.parametrize("backend", ["numpy", "opencv"])
def test_constant_image_is_reproduced(a, backend):
    if backend == "opencv" and a != -0.75:
        pytest.skip("opencv has only a = -0.75")
    img = np.full((20, 30, 3), (7, 128, 250), np.uint8)
    rng = np.random.default_rng(1)
    x, y = rng.uniform(-3, 33, 500), rng.uniform(-3, 23, 500)
    out = sample(img, x, y, a=a, backend=backend)
    assert (out == img[0, 0]).all()


def test_linear_ramp():
    # a ramp of slope 10 grey levels per pixel along x
    img = np.repeat((np.arange(24) * 10)[None, :, None], 12, 0).astype(np.uint8)
    x = np.linspace(3, 19, 161)
    y = np.full_like(x, 5.3)
    # Keys (a = -0.5) and bilinear reproduce ramps exactly at any position
    for kw in ({"a": -0.5}, {"kernel": "bilinear"}):
        out = sample(img, x, y, backend="numpy", **kw)[:, 0].astype(float)
        assert np.abs(out - np.rint(10 * x)).max() <= 0.5 + 1e-9
    # Eq. 13 (a = -1) reproduces it at whole pixels, and between them errs by exactly
    # 10 * (first moment - t) = 10 * (a + 0.5) * 2 t (1 - t) (1 - 2 t)... measured here
    out = sample(img, x, y, a=-1.0, backend="numpy")[:, 0].astype(float)
    t = x - np.floor(x)
    w = kernel_weights(t, a=-1.0).astype(float)
    moment = -w[0] + w[2] + 2 * w[3]
    expect = 10 * (np.floor(x) + moment)
    assert np.abs(out - np.rint(expect)).max() <= 1
    whole = t < 1e-9
    assert (out[whole] == 10 * x[whole]).all()
    assert np.abs(out - 10 * x).max() > 0.5          # a = -1 is not linear-exact


def _grid(n=7, lo=100, hi=400):
    xs = np.linspace(lo, hi, n)
    g = np.array([(x, y) for y in xs for x in xs])
    tri = []
    for r in range(n - 1):
        for c in range(n - 1):
            i = r * n + c
            tri += [[i, i + 1, i + n + 1], [i, i + n + 1, i + n]]
    return g, np.array(tri)


@pytest.fixture(scope="module")
def photo():
    from facegen.data import default_face

    return default_face()


@pytest.mark.parametrize("backend", ["opencv", "numpy"])
def test_affine_mesh_matches_warpaffine(photo, backend):
    g, tri = _grid()
    fwd = np.array([[1.05, 0.08, -12.3], [-0.06, 0.97, 9.7]])
    dst = g @ fwd[:, :2].T + fwd[:, 2]
    t = MeshTransform(g, dst, tri)
    out = warp_mesh(photo, t, a=-0.75, backend=backend)
    ref = cv2.warpAffine(photo, fwd, (512, 512), flags=cv2.INTER_CUBIC,
                         borderMode=cv2.BORDER_REPLICATE)
    inside = np.zeros((512, 512), np.uint8)
    cv2.fillPoly(inside, [np.rint(dst[[0, 6, 48, 42]]).astype(np.int32)], 1)
    inside = cv2.erode(inside, np.ones((3, 3), np.uint8)).astype(bool)
    diff = np.abs(out.astype(int) - ref)[inside]
    assert diff.max() <= 1
    assert inside.sum() > 80000
    # a = -1 (Eq. 13) differs visibly from OpenCV's kernel: the test above can tell them apart
    out1 = warp_mesh(photo, t, a=-1.0)
    assert np.abs(out1.astype(int) - ref)[inside].max() > 3


def test_zero_displacement_is_bit_identical(photo):
    g, tri = _grid()
    out = warp_mesh(photo, MeshTransform(g, g, tri))
    assert out is not photo and np.array_equal(out, photo)


@pytest.mark.parametrize("kw", [{}, {"a": -0.75}, {"kernel": "bilinear"},
                                {"a": -0.75, "backend": "numpy"}])
def test_only_moved_triangles_change(photo, kw):
    g, tri = _grid()
    dst = g.copy()
    dst[24] += (6.5, -4.25)                       # the centre point
    t = MeshTransform(g, dst, tri)
    before = photo.copy()
    out = warp_mesh(photo, t, **kw)
    assert np.array_equal(photo, before)          # input untouched
    # exact inside test of the moved triangles at every pixel centre
    yy, xx = np.mgrid[0:512, 0:512]
    p = np.stack([xx.ravel(), yy.ravel()], 1).astype(float)
    inside = np.zeros(p.shape[0], bool)
    for k in np.flatnonzero(t.moved):
        a, b, c = dst[tri[k]]
        m = np.linalg.inv(np.stack([b - a, c - a], 1))
        ts = (p - a) @ m.T
        inside |= (ts >= -1e-9).all(1) & (ts.sum(1) <= 1 + 1e-9)
    inside = inside.reshape(512, 512)
    assert np.array_equal(out[~inside], photo[~inside])
    assert (out[inside] != photo[inside]).any(axis=1).mean() > 0.5


def test_rasteriser_covers_exactly_the_pixel_centres_inside():
    # a jittered grid mesh, a random subset of its triangles
    rng = np.random.default_rng(3)
    g, tri = _grid(n=8, lo=3.3, hi=96.1)
    xy = g + rng.uniform(-4, 4, g.shape)
    keep = np.flatnonzero(rng.random(len(tri)) < 0.6)
    rows, cols, ids, _ = triangle_ids((100, 100), xy, tri, keep)
    got = np.zeros((100, 100), bool)
    got[rows, cols] = True
    yy, xx = np.mgrid[0:100, 0:100]
    p = np.stack([xx.ravel(), yy.ravel()], 1).astype(float)
    loose = np.zeros(p.shape[0], bool)      # inside, or within 1e-6 of an edge
    strict = np.zeros(p.shape[0], bool)     # inside by more than 1e-6
    for k in keep:
        a, b, c = xy[tri[k]]
        ts = (p - a) @ np.linalg.inv(np.stack([b - a, c - a], 1)).T
        lam = np.concatenate([ts, 1 - ts.sum(1, keepdims=True)], 1)
        loose |= (lam >= -1e-6).all(1)
        strict |= (lam >= 1e-6).all(1)
    loose, strict = loose.reshape(100, 100), strict.reshape(100, 100)
    assert not (strict & ~got).any() and not (got & ~loose).any()
    assert strict.sum() > 3000
    # each pixel is given a triangle that contains it
    for r, c, k in zip(rows, cols, ids, strict=True):
        a, b, cc = xy[tri[k]]
        ts = np.linalg.solve(np.stack([b - a, cc - a], 1), np.array([c, r], float) - a)
        assert ts.min() >= -1e-6 and ts.sum() <= 1 + 1e-6


def _eq12_reference(img, x, y, kernel):
    """Brute-force Eq. 12 in float64: the 4 x 4 neighbours, indices clamped to the image."""
    h, w = img.shape[:2]
    x = np.clip(np.asarray(x, float), 0, w - 1)
    y = np.clip(np.asarray(y, float), 0, h - 1)
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    acc = np.zeros((x.size,) + img.shape[2:])
    for j in range(-1, 3):
        for i in range(-1, 3):
            wgt = kernel(x - (x0 + i)) * kernel(y - (y0 + j))
            px = img[np.clip(y0 + j, 0, h - 1), np.clip(x0 + i, 0, w - 1)].astype(float)
            acc += (wgt[:, None] * px) if img.ndim == 3 else wgt * px
    return acc


def _exact_backends():
    """The exact samplers: numpy always, numba when it is installed."""
    try:
        import numba  # noqa: F401
    except ImportError:
        return ["numpy", pytest.param("numba", marks=pytest.mark.skip(reason="no numba"))]
    return ["numpy", "numba"]


@pytest.mark.parametrize("backend", _exact_backends())
@pytest.mark.parametrize("kw", [{"a": -1.0}, {"a": -0.5}, {"kernel": "bilinear"}])
def test_exact_sampler_is_eq12(photo, kw, backend):
    from facegen.deformation.warp import bilinear_kernel

    rng = np.random.default_rng(7)
    # more positions than one chunk of the sampler, in raster-like order, some off the image
    n = 20000
    x = np.sort(rng.uniform(-2.5, 514, n))
    y = rng.uniform(-2.5, 514, n)
    x[:50] = np.arange(50) + 100                  # whole pixels: the pixel itself
    y[:50] = 200
    if kw.get("kernel") == "bilinear":
        def kern(d):
            return bilinear_kernel(d)
    else:
        def kern(d):
            return cubic_kernel(d, a=kw["a"])
    ref = _eq12_reference(photo, x, y, kern)
    got = sample(photo, x, y, backend=backend, **kw).astype(int)
    diff = np.abs(got - np.clip(np.rint(ref), 0, 255))
    assert diff.max() <= 1
    # off by one only where Eq. 12 lands within float32 rounding of a half grey level
    near_half = np.abs(ref - np.floor(ref) - 0.5) < 1e-3
    assert not (diff.astype(bool) & ~near_half).any()
    assert (got[:50] == photo[200, 100:150]).all()
    # a = -1 is not OpenCV's kernel: a wrong (a = -0.75) implementation differs visibly
    if kw.get("a") == -1.0:
        assert np.abs(sample(photo, x, y, a=-0.75).astype(int) - ref).max() > 3


@pytest.mark.parametrize("backend", _exact_backends())
def test_exact_sampler_grey_and_rgba(photo, backend):
    rng = np.random.default_rng(8)
    x, y = rng.uniform(0, 511, 3000), rng.uniform(0, 511, 3000)
    grey = photo[..., 1].copy()
    ref = _eq12_reference(grey, x, y, cubic_kernel)
    got = sample(grey, x, y, backend=backend)
    assert got.shape == (3000,) and np.abs(got - np.clip(np.rint(ref), 0, 255)).max() <= 1
    rgba = np.dstack([photo, photo[..., :1]])
    got4 = sample(rgba, x, y, backend=backend)
    assert got4.shape == (3000, 4)
    assert np.array_equal(got4[:, :3], sample(photo, x, y, backend=backend))


def test_warp_mesh_a1_matches_eq12_inside_moved_triangles(photo):
    g, tri = _grid()
    dst = g.copy()
    dst[24] += (6.5, -4.25)
    dst[17] += (-3.1, 2.7)
    t = MeshTransform(g, dst, tri)
    out = warp_mesh(photo, t)                                   # a = -1, Eq. 13
    rows, cols, ids, _ = triangle_ids((512, 512), dst, tri, np.flatnonzero(t.moved))
    src = np.einsum("pij,pj->pi", t.affines[ids], np.stack([cols, rows, np.ones_like(rows)], 1))
    ref = np.clip(np.rint(_eq12_reference(photo, src[:, 0], src[:, 1], cubic_kernel)), 0, 255)
    diff = np.abs(out[rows, cols].astype(int) - ref)
    assert diff.max() <= 1 and diff.any(axis=1).mean() < 1e-3
    # the same warp written into a caller's non-contiguous image (a view of a wider one)
    wide = np.zeros((512, 600, 3), np.uint8)
    wide[:, :512] = photo
    view = wide[:, :512]
    warp_mesh(photo, t, out=view)
    assert np.array_equal(view, out) and not wide[:, 512:].any()


def test_rasteriser_gives_a_pixel_on_a_shared_edge_once():
    # the grid's edges pass exactly through pixel centres (vertices on whole pixels)
    g, tri = _grid()
    rows, cols, ids, _ = triangle_ids((512, 512), g, tri, np.arange(len(tri)))
    flat = rows.astype(np.int64) * 512 + cols
    assert np.unique(flat).size == flat.size
    # and covers the whole grid square [100, 400]^2, borders included
    assert flat.size == 301 * 301
    assert rows.min() == 100 and rows.max() == 400 and cols.min() == 100 and cols.max() == 400


@pytest.mark.parametrize("kw", [{"a": -1.0}, {"a": -0.5}, {"a": -0.75}, {"a": -2.3},
                                {"kernel": "bilinear"}])
def test_numba_and_numpy_backends_give_the_same_bytes(photo, kw):
    pytest.importorskip("numba")
    rng = np.random.default_rng(11)
    n = 30000
    # scattered positions over and beyond the image (border replication), whole pixels,
    # half pixels (ties of the weights), the last row and column exactly
    x = rng.uniform(-4, 516, n).astype(np.float32)
    y = rng.uniform(-4, 516, n).astype(np.float32)
    x[:300], y[300:600] = np.rint(x[:300]), np.rint(y[300:600])
    x[600:900], y[600:900] = np.floor(x[600:900]) + 0.5, np.floor(y[600:900]) + 0.5
    x[900:950], y[950:1000] = 511, 511
    # a high-contrast image too: its Eq. 12 sums overshoot [0, 255], testing the clipping
    check = (np.indices((64, 48)).sum(0) % 2 * 255).astype(np.uint8)
    for img, xs, ys in ((photo, x, y), (photo[..., 0].copy(), x, y),
                        (np.dstack([photo, photo[..., :1]]), x, y),
                        (photo[::3, ::2], x / 2, y / 3), (check, x / 8, y / 8)):
        ref = sample(img, xs, ys, backend="numpy", **kw)
        got = sample(img, xs, ys, backend="numba", **kw)
        assert got.shape == ref.shape and got.dtype == np.uint8
        assert np.array_equal(got, ref)
    over = sample(check, x / 8, y / 8, backend="numba", a=-1.0)
    assert (over == 0).any() and (over == 255).any()
    # a single position and none
    assert np.array_equal(sample(photo, x[:1], y[:1], backend="numba", **kw),
                          sample(photo, x[:1], y[:1], backend="numpy", **kw))
    assert sample(photo, x[:0], y[:0], backend="numba", **kw).shape == (0, 3)


def test_numba_warp_is_the_numpy_warp(photo):
    pytest.importorskip("numba")
    g, tri = _grid()
    dst = g.copy()
    dst[24] += (6.5, -4.25)
    dst[10] += (-2.2, 3.9)
    t = MeshTransform(g, dst, tri)
    ref = warp_mesh(photo, t, backend="numpy")
    assert np.array_equal(warp_mesh(photo, t), ref)             # auto: numba for a = -1
    assert np.array_equal(warp_mesh(photo, t, backend="numba"), ref)
    assert (ref != photo).any()
    # grey images, other kernels, and a warp that moves pixels off the image's edge
    grey = photo[..., 2].copy()
    assert np.array_equal(warp_mesh(grey, t, backend="numba", a=-0.5),
                          warp_mesh(grey, t, backend="numpy", a=-0.5))
    assert np.array_equal(warp_mesh(photo, t, backend="numba", kernel="bilinear"),
                          warp_mesh(photo, t, backend="numpy", kernel="bilinear"))
    edge = np.array([[0, 0], [511, 0], [0, 511], [511, 511], [255.5, 255.5]], float)
    fan = np.array([[0, 1, 4], [1, 3, 4], [3, 2, 4], [2, 0, 4]])
    moved = edge.copy()
    moved[4] += (40.3, -25.7)
    et = MeshTransform(edge, moved, fan)
    assert np.array_equal(warp_mesh(photo, et, backend="numba"),
                          warp_mesh(photo, et, backend="numpy"))


def test_without_numba_auto_falls_back_to_numpy(photo, monkeypatch):
    import facegen.deformation.warp as warp
    from facegen.errors import InvalidParamsError

    rng = np.random.default_rng(12)
    x, y = rng.uniform(0, 511, 2000), rng.uniform(0, 511, 2000)
    monkeypatch.setattr(warp, "_NUMBA", False)                  # as if numba did not import
    got = sample(photo, x, y)
    assert np.array_equal(got, sample(photo, x, y, backend="numpy"))
    with pytest.raises(InvalidParamsError, match="numba"):
        sample(photo, x, y, backend="numba")


_SUBPROCESS = """
import sys
import numpy as np
import facegen
from facegen.deformation.warp import sample
assert "numba" not in sys.modules, "import facegen imported numba"
img = (np.arange(40 * 50 * 3) * 7 % 251).astype(np.uint8).reshape(40, 50, 3)
rng = np.random.default_rng(0)
x, y = rng.uniform(-2, 52, 500), rng.uniform(-2, 42, 500)
assert np.array_equal(sample(img, x, y, backend="numba"), sample(img, x, y, backend="numpy"))
assert "numba" in sys.modules
print("ok", facegen.deformation.warp.__file__)
"""


def _run(tmp_path, env):
    import os
    import subprocess
    import sys

    full = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")}
    full.update(env, PYTHONDONTWRITEBYTECODE="1")
    return subprocess.run([sys.executable, "-c", _SUBPROCESS], env=full, cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)


@pytest.mark.slow
def test_numba_disk_cache_and_read_only_install(tmp_path):
    pytest.importorskip("numba")
    import shutil
    from pathlib import Path

    import facegen

    # a copy of the package beside which nothing can be written: its __pycache__ is a file,
    # and so is the user cache directory numba would fall back to
    pkg = tmp_path / "ro" / "facegen"
    shutil.copytree(Path(facegen.__file__).parent, pkg,
                    ignore=shutil.ignore_patterns("__pycache__"))
    for d in [pkg] + [p for p in pkg.rglob("*") if p.is_dir()]:
        (d / "__pycache__").write_text("not a directory")
    blocked = tmp_path / "blocked"
    blocked.write_text("not a directory")
    env = {"PYTHONPATH": str(pkg.parent), "XDG_CACHE_HOME": str(blocked), "HOME": str(blocked)}
    r = _run(tmp_path, env)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("ok") and str(pkg) in r.stdout
    assert not [p for p in tmp_path.rglob("*.nbi")]               # nothing cached anywhere
    # with a writable cache directory the compiled sampler is kept on disk, and reused
    cache = tmp_path / "cache"
    env["NUMBA_CACHE_DIR"] = str(cache)
    for _ in range(2):
        r = _run(tmp_path, env)
        assert r.returncode == 0, r.stderr
    assert [p.name for p in cache.rglob("*.nbi")] and list(cache.rglob("*.nbc"))


# --- WarpParams.mode = "smooth" -------------------------------------------------------------

def test_clough_tocher_is_scipys_with_the_same_gradients():
    """The element of facegen.deformation.mesh is scipy's CloughTocher2DInterpolator's, given the
    same
    triangulation and vertex gradients (ours come from the mesh, scipy's from a global fit)."""
    from scipy.interpolate import CloughTocher2DInterpolator
    from scipy.spatial import Delaunay

    from facegen.deformation.mesh.smooth import clough_tocher_coefficients, clough_tocher_eval

    rng = np.random.default_rng(3)
    pts = rng.uniform(0, 50, (40, 2))
    vals = rng.normal(size=(40, 2))
    d = Delaunay(pts)
    ref = CloughTocher2DInterpolator(d, vals)
    coef = clough_tocher_coefficients(pts, d.simplices, vals, ref.grad)
    q = rng.uniform(15, 35, (500, 2))
    s = d.find_simplex(q)
    t = d.transform[s]
    b = np.einsum("pij,pj->pi", t[:, :2], q - t[:, 2])
    got = clough_tocher_eval(coef[s], np.c_[b, 1 - b.sum(1)])
    np.testing.assert_allclose(got, ref(q), atol=1e-12)


def _face_transform(expression="sad"):
    from helpers import face_image, face_points

    import facegen
    from facegen.deformation.generate import generate

    img = face_image()
    r = generate(img, face_points(), expression=expression, clamp=True,
                 params=facegen.Params().replace(warp={"fade": 0.0, "mode": "triangles"}))
    return img, r.transforms["face"]


@pytest.mark.parametrize("expression", ["paper_sad", "paper_happy", "paper_angry"])
def test_smooth_has_no_crease_and_keeps_the_control_points(expression):
    from facegen.deformation.mesh.smooth import SmoothTransform, crease

    _, tr = _face_transform(expression)
    tri = crease(tr)
    smooth = crease(tr, smooth=True)
    assert tri > 0.05                   # the paper's warp: a Jacobian jump on the edges
    assert smooth < 0.01 * tri, (tri, smooth)
    st = SmoothTransform(tr)
    # every mesh point maps back exactly where the piecewise-affine map takes it
    np.testing.assert_allclose(st.inverse(tr.dst), tr.src, atol=1e-9)
    assert np.array_equal(st.support, tr.moved) and st.min_jacobian_det() > 0
    # inside a triangle the two differ (the smooth one is not affine there)
    c = tr.dst[tr.triangles[tr.moved]].mean(axis=1)
    assert np.abs(st.inverse(c) - tr.inverse(c)).max() > 0.05


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_smooth_warp_exact_outside_and_identity(backend):
    from facegen.deformation.mesh.smooth import SmoothTransform
    from facegen.deformation.mesh.transform import MeshTransform
    from facegen.deformation.warp import warp_smooth

    if backend == "numba":
        pytest.importorskip("numba")
    img, tr = _face_transform("sad")
    st = SmoothTransform(tr)
    out = warp_smooth(img, st, backend=backend)
    rows, cols, _, _ = triangle_ids(img.shape[:2], tr.dst, tr.triangles,
                                    np.flatnonzero(tr.moved))
    inside = np.zeros(img.shape[:2], bool)
    inside[rows, cols] = True
    assert np.array_equal(out[~inside], img[~inside])
    assert (out[inside] != img[inside]).any()
    still = SmoothTransform(MeshTransform(tr.src, tr.src, tr.triangles))
    assert not still.support.any()
    assert np.array_equal(warp_smooth(img, still, backend=backend), img)


def test_smooth_numba_and_numpy_agree():
    pytest.importorskip("numba")
    from facegen.deformation.mesh.smooth import SmoothTransform
    from facegen.deformation.warp import warp_smooth

    img, tr = _face_transform("happy")
    st = SmoothTransform(tr)
    a = warp_smooth(img, st, backend="numba").astype(int)
    b = warp_smooth(img, st, backend="numpy").astype(int)
    # the same float64 positions up to summation order, rounded to float32
    assert np.abs(a - b).max() <= 1 and (a != b).any(axis=2).mean() < 1e-3
