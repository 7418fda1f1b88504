"""Small faces in group scenes, analysed with their box given (``analyze(img, face=box)``):
no point outside the box enlarged by a quarter of its size (a point found outside is missing,
with a FeatureNotFoundError that says so), and from 30 px between the outer eye corners every
point found with a median error <= 10 %."""

from __future__ import annotations

import numpy as np
import pytest
from small_face_cases import cases, dev_sources, face_box, inside, synthetic_sources

import facegen
from facegen import FeatureNotFoundError
from facegen.points import LOCATED_POINTS
from facegen.tools import evaluate


def _run(case):
    a = facegen.analyze(case.image, face=case.box, partial=True)
    return a, evaluate.score(a.points, case.ref)["all"]["nme"]


@pytest.fixture(scope="module")
def synthetic():
    src = synthetic_sources("easy", 8)
    if len(src) < 3:
        pytest.skip("data_synthetic/easy is absent")
    return src


@pytest.mark.parametrize("eye_px", [30, 45])
def test_synthetic_faces_from_30_px_beside_others(synthetic, eye_px):
    """Measured: every point on 6 of 6 at 30 and 45 px, 3.2-4.6 % at 30 px."""
    errors = []
    for case in cases(synthetic, [eye_px], per_size=6):
        a, nme = _run(case)
        assert not inside(a.points, case.box), (case.name, inside(a.points, case.box))
        assert a.points.missing(LOCATED_POINTS) == [], (case.name, a.errors)
        errors.append(nme)
    assert np.median(errors) <= 10.0 and max(errors) <= 10.0, errors


@pytest.mark.parametrize("eye_px", [30, 60])
def test_dev_faces_from_30_px_beside_others(eye_px):
    """Real photos between two others: every point, no point outside the box, the median
    error <= 10 % (measured on the first six at 30 px: 5.5-9.4 %, median 7.0 %)."""
    src = dev_sources()
    if len(src) < 3:
        pytest.skip("../shared/dev_faces is absent")
    errors = []
    for case in cases(src, [eye_px], per_size=6):
        a, nme = _run(case)
        assert not inside(a.points, case.box), (case.name, inside(a.points, case.box))
        assert a.points.missing(LOCATED_POINTS) == [], (case.name, a.errors)
        errors.append(nme)
    assert np.median(errors) <= 10.0, errors


def test_a_point_outside_the_given_box_is_missing_with_its_reason(synthetic):
    """A box over the upper half of a face only: the mouth and chin found below it are not
    kept; the error names them, and without ``partial`` it is raised."""
    case = cases(synthetic, [60], per_size=1)[0]
    x0, y0, x1, y1 = case.box
    top = (x0, y0, x1, y0 + 0.45 * (y1 - y0))
    a = facegen.analyze(case.image, face=top, partial=True)
    assert not inside(a.points, top)
    err = [e for e in a.errors if e.rule == "outside the face box"]
    assert err and a.info["outside_box"], a.errors
    assert all(n not in a.points for n in a.info["outside_box"])
    assert "face_bottom" in a.info["outside_box"] or "face_bottom" not in a.points
    with pytest.raises(FeatureNotFoundError, match="outside the given face box") as info:
        facegen.analyze(case.image, face=top)
    assert dict(info.value.partial.points) == dict(a.points)   # the box's points only
    # the whole box: nothing is removed
    full = facegen.analyze(case.image, face=case.box, partial=True)
    assert "outside_box" not in full.info


def test_the_face_box_of_the_cases_holds_the_reference(synthetic):
    case = cases(synthetic, [30], per_size=1)[0]
    assert not inside(case.ref, case.box, slack=0.0)
    assert case.box == face_box(case.ref)
    d = evaluate.normalizer(case.ref)
    assert d == pytest.approx(30.0, rel=0.05)
    for nb in case.neighbours:                      # the other faces lie beside it
        assert nb[2] <= case.box[0] or nb[0] >= case.box[2]
