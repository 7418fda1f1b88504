"""facegen.analysis.consistency: the points against a mean face shape (the robust mode): a
stray point put back, a missing one estimated, a fit that stays a face's shape."""

from __future__ import annotations

import numpy as np
import pytest

import facegen
from facegen.analysis.consistency import (
    BOX_EYE_DISTANCE,
    BOX_EYE_LINE,
    consistent_points,
    fit_shape,
    plausible_affine,
)
from facegen.params import Params
from facegen.tools.synthetic import render_face


def test_consistency_puts_a_stray_point_back():
    f = render_face(1)
    truth = f.points
    d = np.linalg.norm(np.subtract(truth["eye_l_outer"], truth["eye_r_outer"]))
    fixed, steps = consistent_points(truth)
    assert steps == [] and dict(fixed) == dict(truth)     # a consistent face is left alone
    x, y = truth["mouth_l_corner"]
    broken = truth.with_points({"mouth_l_corner": (x, y - 1.2 * d)}, source="rule")
    fixed, steps = consistent_points(broken)
    assert [s["point"] for s in steps] == ["mouth_l_corner"]
    assert np.linalg.norm(np.subtract(fixed["mouth_l_corner"], (x, y))) < 0.2 * d
    assert fixed.meta["mouth_l_corner"].source == "consistency"
    # a missing point is estimated
    filled, steps = consistent_points(truth.without(["nose_center"]))
    assert "nose_center" in filled and steps[0]["before"] is None
    # too few points: nothing to fit
    assert fit_shape(truth.group("mouth")) is None


def test_plausible_affine_refuses_what_no_face_gives():
    d = 100.0
    assert plausible_affine(np.array([[d, 0, 5], [0, d, 7]]))               # a similarity
    assert plausible_affine(np.array([[0.7 * d, 0, 0], [0, d, 0]]))         # a turned head
    assert not plausible_affine(np.array([[d, 0, 0], [0, 0.5 * d, 0]]))     # flattened
    assert not plausible_affine(np.array([[-d, 0, 0], [0, d, 0]]))          # mirrored
    shear = np.tan(np.radians(30))
    assert not plausible_affine(np.array([[d, shear * d, 0], [0, d, 0]]))   # sheared 30 deg


def _box_of(points):
    """The frontal box whose prior_transform puts the mean shape's eyes on ``points``'."""
    (xr, yr), (xl, yl) = points["eye_r_outer"], points["eye_l_outer"]
    w = np.hypot(xl - xr, yl - yr) / BOX_EYE_DISTANCE
    cx, cy = (xr + xl) / 2, (yr + yl) / 2
    return (cx - w / 2, cy - BOX_EYE_LINE * w, cx + w / 2, cy + (1 - BOX_EYE_LINE) * w)


def test_a_cluster_of_wrong_points_cannot_flatten_the_fit():
    # the eyes and brows found on the glasses' lower rim and the mouth under the nose agree
    # with a flattened face; the fit stays a face's shape and puts them back
    truth = render_face(2).points
    d = np.linalg.norm(np.subtract(truth["eye_l_outer"], truth["eye_r_outer"]))
    moved = {n: (truth[n][0], truth[n][1] + 0.22 * d) for n in truth
             if n.startswith(("eye_", "brow_"))}
    moved.update({n: (truth[n][0], truth[n][1] - 0.25 * d) for n in truth
                  if n.startswith("mouth_") or n == "face_bottom"})
    broken = truth.with_points(moved, source="rule")
    def eyes_to_mouth(pts):
        return pts["mouth_center"][1] - (pts["eye_r_outer"][1] + pts["eye_l_outer"][1]) / 2

    fit = fit_shape(broken, prior=_box_of(truth))
    assert plausible_affine(fit.matrix)
    est = {n: fit.estimate(n) for n in ("mouth_center", "eye_r_outer", "eye_l_outer")}
    assert eyes_to_mouth(broken) < 0.6 * eyes_to_mouth(truth)
    assert abs(eyes_to_mouth(est) / eyes_to_mouth(truth) - 1) < 0.2
    fixed, _ = consistent_points(broken, prior=_box_of(truth))
    err = [np.linalg.norm(np.subtract(fixed[n], truth[n])) / d for n in moved]
    before = [np.linalg.norm(np.subtract(broken[n], truth[n])) / d for n in moved]
    assert np.mean(err) < 0.8 * np.mean(before), (np.mean(err), np.mean(before))


def test_the_fit_is_drawn_towards_the_prior_not_to_a_wrong_face():
    # every point found on a face 30 % too small and 0.3 eye distances too low (another,
    # smaller face; the mouth in the beard): the prior's fit does not follow them
    truth = render_face(5).points
    d = np.linalg.norm(np.subtract(truth["eye_l_outer"], truth["eye_r_outer"]))
    cx, cy = np.mean([truth[n] for n in truth], axis=0)
    wrong = truth.with_points({n: (cx + 0.7 * (x - cx), cy + 0.7 * (y - cy) + 0.3 * d)
                               for n, (x, y) in truth.items()}, source="rule")
    fit = fit_shape(wrong, prior=_box_of(truth))
    free = fit_shape(wrong)
    assert abs(free.scale / d - 0.7) < 0.1                # without a prior: the points' face
    assert abs(fit.scale / d - 1.0) < 0.2                   # with one: near the box's face


def test_robust_chin_is_searched_again_below_the_consistent_mouth():
    f = render_face(11)
    a = facegen.analyze(f.image, Params.robust())
    d = np.linalg.norm(np.subtract(f.points["eye_l_outer"], f.points["eye_r_outer"]))
    step = [s for s in a.info["consistency"] if s["point"] == "face_bottom"]
    assert len(step) == 1 and "relocated" in step[0]
    assert np.linalg.norm(np.subtract(a.points["face_bottom"], f.points["face_bottom"])) < 0.06 * d
    assert any(t.point == "face_bottom" and "searched again" in t.note for t in a.trace)
    # the paper's chin rule is not touched
    p = facegen.analyze(f.image, Params.paper())
    assert not p.info.get("consistency")


def test_robust_analysis_traces_its_corrections():
    f = render_face(7)
    a = facegen.analyze(f.image, Params.robust())
    assert a.faces and a.faces[0].source in ("skin+haar", "haar")
    assert "face_prior" in a.info and a.info["face_region_from"] in ("skin", "prior")
    for s in a.info.get("consistency", []):
        assert any(t.rule == "consistency" and t.point == s["point"] for t in a.trace)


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

