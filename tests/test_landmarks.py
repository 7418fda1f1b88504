"""GenerateResult.target_points: where every feature point (and each of a 68-point set) went."""

from __future__ import annotations

import numpy as np
import pytest

import facegen
from facegen.deformation.landmarks import moved_points
from facegen.params import Params


def _params(mode):
    return Params().replace(warp={"mode": mode})


@pytest.mark.parametrize("mode", ["triangles", "smooth"])
@pytest.mark.parametrize("fade", [None, 0.0], ids=["faded", "paper-mesh"])
def test_named_and_68_targets_are_where_the_backward_warp_comes_from(astronaut, astronaut_ref68,
                                                                    mode, fade):
    p = _params(mode) if fade is None else _params(mode).replace(warp={"fade": fade})
    r = facegen.generate(astronaut, astronaut_ref68, "happy", params=p)
    tp = r.target_points
    assert set(tp) == set(r.points)
    # a named point: the input point plus what was applied
    for n, (dx, dy) in r.displacements.items():
        if n in tp:
            assert tp[n] == pytest.approx((r.points[n][0] + dx, r.points[n][1] + dy))
    t68 = r.target_points68
    assert t68.shape == (68, 2) and tp.points68 is not None
    moved = np.hypot(*(t68 - astronaut_ref68).T) > 0.5
    assert moved[48:68].sum() >= 10, "happy moves the mouth's points"
    assert not moved[0:17].any(), "the jaw line does not move"
    if r.faded is not None:
        # the faded field is backward: output pixel t samples the input at t + B(t), so each
        # target must be taken back exactly onto its input point
        back = t68 + r.faded(t68)
        np.testing.assert_allclose(back, astronaut_ref68, atol=1e-3)
    else:
        # the organ meshes: each target is mapped back onto its input point by the organ's
        # backward map (the one the warp samples through)
        q, res = moved_points(astronaut_ref68, r.transforms, r.smooth)
        np.testing.assert_array_equal(q, t68)
        assert res.max() < 1e-6
        for organ, tr in r.transforms.items():
            back = r.smooth[organ].inverse if organ in r.smooth else tr.inverse
            b = back(t68[moved])
            ok = np.isfinite(b).all(axis=1)
            close = np.hypot(*(b[ok] - astronaut_ref68[moved][ok]).T) < 1e-3
            np.testing.assert_allclose(b[ok][close], astronaut_ref68[moved][ok][close])
    # the 68 mouth corners are the named corners: they move as those do
    np.testing.assert_allclose(t68[48], tp["mouth_r_corner"], atol=1e-3)
    np.testing.assert_allclose(t68[54], tp["mouth_l_corner"], atol=1e-3)


def test_the_moved_68_land_on_the_moved_image(astronaut, astronaut_ref68):
    """The output's colour at a moved 68 point's target is the input's at that point (and
    not what the output shows where the point was)."""
    import cv2

    r = facegen.generate(astronaut, astronaut_ref68, "happy")
    t68 = r.target_points68
    far = np.flatnonzero(np.hypot(*(t68 - astronaut_ref68).T) > 2)
    assert far.size >= 6

    def at(img, xy):
        f = cv2.GaussianBlur(img.astype(np.float32), (0, 0), 1.0)
        m = xy.astype(np.float32)[:, None, :]
        return cv2.remap(f, m[..., 0], m[..., 1], cv2.INTER_LINEAR)[:, 0]

    want = at(astronaut, astronaut_ref68[far])
    there = np.abs(at(r.image, t68[far]) - want).mean()
    left = np.abs(at(r.image, astronaut_ref68[far]) - want).mean()
    assert there < 0.5 * left, (there, left)


def test_no_68_in_no_68_out(astronaut, astronaut_ref68):
    pts = facegen.FeaturePoints.from_ibug68(astronaut_ref68).with_points68(None)
    r = facegen.generate(astronaut, pts, "sad")
    assert r.target_points68 is None and r.target_points.points68 is None
    r0 = facegen.generate(astronaut, astronaut_ref68, "happy", intensity=0.0)
    np.testing.assert_array_equal(r0.target_points68, astronaut_ref68)


def test_rich_display_of_points_analysis_and_result(astronaut, astronaut_ref68):
    import cv2

    from facegen.display import MAX_SIDE

    def decode(png):
        assert png[:8] == b"\x89PNG\r\n\x1a\n"
        return cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)

    pts = facegen.FeaturePoints.from_ibug68(astronaut_ref68)
    img = decode(pts._repr_png_())
    assert max(img.shape[:2]) <= MAX_SIDE and (img != 255).any()
    assert "68-point set" in pts._repr_html_() and "<img" in pts._repr_html_()
    big = cv2.resize(astronaut, (2048, 2048))
    a = facegen.analyze(big, partial=True)
    pic = decode(a._repr_png_())
    assert max(pic.shape[:2]) == MAX_SIDE             # a 2048 px photo is shown at 640
    assert "face region" in a._repr_html_()
    r = facegen.generate(astronaut, astronaut_ref68, "happy")
    both = decode(r._repr_png_())
    half = (both.shape[1] - 6) // 2                   # before | 6 px | after
    left, right = both[:, :half], both[:, -half:]
    assert (both[:, half:half + 6] == 255).all()
    assert np.abs(left.astype(int) - right.astype(int)).max() > 20   # they differ
    assert "before | after" in r._repr_html_()
