"""facegen.analysis.records: the data types of an analysis (they import no stage)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from facegen.analysis.face_region import ellipse_mask
from facegen.analysis.records import (
    STAGES,
    Analysis,
    FaceCandidate,
    FaceRegion,
    TraceStep,
    blank_analysis,
    colour_image,
)
from facegen.params import Params


def region(**kw) -> FaceRegion:
    base = dict(bbox=(20, 10, 61, 71), center=(40.3, 40.7), axes=(20.2, 30.5), top=10,
                bottom=71, width=40, length=61)
    return FaceRegion(**{**base, **kw})


def test_the_stages_are_the_papers_order():
    assert STAGES == ("skin", "cleanup", "face", "maps", "eyes", "brows", "mouth", "nose",
                      "corrections")


def test_face_region_mask_and_contains_agree_with_the_ellipse():
    f = region()
    m = f.mask((90, 100))
    assert m.shape == (90, 100) and m.dtype == bool
    assert np.array_equal(m, ellipse_mask((90, 100, 3), f.center, f.axes))
    inside = f.contains(np.array([[40.3, 40.7], [40.3 + 20.1, 40.7], [5.0, 5.0]]))
    assert inside.tolist() == [True, True, False]
    assert f.ellipse == (f.center, f.axes)


def test_to_dict_gives_json_types():
    d = region().to_dict()
    assert d["bbox"] == [20, 10, 61, 71] and d["center"] == [40.3, 40.7]
    c = FaceCandidate(index=1, box=(10.0, 20.0, 50.0, 80.0), source="haar", score=0.5)
    assert (c.width, c.height, c.center) == (40.0, 60.0, (30.0, 50.0))
    assert c.to_dict()["box"] == [10.0, 20.0, 50.0, 80.0]


def test_records_are_frozen_or_copied():
    with pytest.raises(dataclasses.FrozenInstanceError):
        TraceStep("eye_r_inner", "eye rule 1", "candidate").point = "x"
    rgb = np.zeros((8, 6, 3), np.uint8)
    a = blank_analysis(rgb, Params())
    assert isinstance(a, Analysis) and a.ok and len(a.points) == 0
    assert a.points.image == {"width": 6, "height": 8}
    b = a.copy()
    b.maps["skin"] = np.ones((8, 6), bool)
    b.trace.append(TraceStep("eye_r_inner", "eye rule 1", "candidate", (1.0, 2.0)))
    assert "skin" not in a.maps and a.trace == []          # the copy does not share them
    assert b.trace_of("eye_r_inner")[0].xy == (1.0, 2.0)


def test_colour_image_is_the_balanced_copy_when_there_is_one():
    rgb = np.zeros((4, 4, 3), np.uint8)
    a = blank_analysis(rgb, Params())
    assert colour_image(a) is rgb
    a.maps["balanced"] = rgb + 1
    assert colour_image(a) is a.maps["balanced"]
