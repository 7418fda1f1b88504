"""facegen.analysis.candidates: every face of a photo found, ranked and chosen (``find_faces``,
``faces_to_use``, ``analyze(face=...)``)."""

from __future__ import annotations

import numpy as np
import pytest

import facegen
from facegen import FaceNotFoundError, InvalidParamsError
from facegen.analysis.candidates import faces_to_use
from facegen.analysis.consistency import MEAN_SHAPE
from facegen.params import Params


def _inside(box, points):
    p = np.asarray([points[n] for n in ("eye_r_outer", "eye_l_outer", "mouth_top")])
    x0, y0, x1, y1 = box
    return bool(((p[:, 0] >= x0) & (p[:, 0] <= x1) & (p[:, 1] >= y0) & (p[:, 1] <= y1)).all())


@pytest.mark.parametrize("mode", ["classic", "robust"])
def test_find_faces_sees_both_people(two_faces, mode):
    img, pa, pb = two_faces
    faces = facegen.find_faces(img, facegen.params_for_mode(mode))
    assert [c.index for c in faces] == list(range(len(faces)))
    assert all(faces[i].score >= faces[i + 1].score for i in range(len(faces) - 1))
    use = faces_to_use(faces, "all")
    assert len(use) == 2, [c.to_dict() for c in faces]
    assert any(_inside(c.box, pa) for c in use) and any(_inside(c.box, pb) for c in use)
    if mode == "robust":
        assert all("haar" in c.source for c in use)
        assert all(c.detail["cascade"] == "frontal" for c in use)


def test_analyze_one_face_of_several(two_faces):
    img, pa, pb = two_faces
    p = Params.robust()
    faces = facegen.find_faces(img, p)
    k = next(c.index for c in faces if _inside(c.box, pb))
    a = facegen.analyze(img, p, face=k)
    assert a.face_index == k and a.faces == faces
    d = np.linalg.norm(np.subtract(pb["eye_l_outer"], pb["eye_r_outer"]))
    err = np.mean([np.linalg.norm(np.subtract(a.points[n], pb[n])) for n in MEAN_SHAPE])
    assert err < 0.08 * d, err / d               # the right person's points, not the left's
    # a box given by hand: the same person, "user" source
    x0 = 480 + 0.2 * 480
    u = facegen.analyze(img, p, face=(x0, 100, 900, 560))
    assert u.face_index == -1
    assert np.linalg.norm(np.subtract(u.points["nose_center"], pb["nose_center"])) < 0.1 * d


def test_bad_face_choices_are_typed_errors(two_faces):
    img = two_faces[0]
    with pytest.raises(FaceNotFoundError, match="face 40 asked for") as exc:
        facegen.analyze(img, face=40)
    assert exc.value.reason == "no_such_face"
    for bad in [(10, 10, 5, 50), (0, 0, 1), "left", (np.nan, 0, 10, 10), (5000, 0, 6000, 9)]:
        with pytest.raises(InvalidParamsError, match="face"):
            facegen.analyze(img, face=bad)


def test_analysing_each_face_finds_the_faces_once(two_faces, monkeypatch):
    import facegen.analysis.candidates as faces_mod

    img, _, _ = two_faces
    p = Params.robust()
    found = facegen.find_faces(img, p)
    calls = []
    real = faces_mod.find_faces
    monkeypatch.setattr(faces_mod, "find_faces", lambda *a, **k: calls.append(1) or real(*a, **k))
    for c in faces_to_use(found, "all"):
        a = facegen.analyze(img, p, face=c.index, faces=found)
        assert a.face_index == c.index and a.faces == found
        if "haar" in c.source:                     # the candidate's own box is the prior
            assert "face_prior" in a.info
    assert calls == []



def test_scale_factor_reaches_the_face_cascades_only(monkeypatch):
    """``detect.scale_factor`` (optional, OpenCV's 1.15 step by default; issue 23: 1.2 and
    1.25 lose faces on the hard synthetic set) is the face cascades' scaleFactor; the eye
    cascades keep theirs."""
    from facegen.analysis import candidates

    faces = {id(candidates._cascade(n)) for n in ("frontal", "profile")}
    seen = []
    real = candidates._detect

    def spy(cascade, gray, min_size, neighbours=3, scale_factor=1.15):
        seen.append((id(cascade) in faces, scale_factor))
        return real(cascade, gray, min_size, neighbours, scale_factor)

    monkeypatch.setattr(candidates, "_detect", spy)
    assert Params().detect.scale_factor == 1.15
    found = facegen.find_faces(facegen.default_face(),
                               Params.robust().replace(detect={"scale_factor": 1.3}))
    assert found and "haar" in found[0].source
    assert any(face for face, _ in seen) and any(not face for face, _ in seen)
    assert all(sf == (1.3 if face else 1.15) for face, sf in seen), seen
