"""facegen.analysis.pipeline: start, run_stage and analyze, and the stage -> parameters table."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import facegen
from facegen.analysis.pipeline import (
    DRIVER_PARAMS,
    STAGE_FUNCTIONS,
    STAGE_PARAMS,
    START_PARAMS,
    analyze,
    run_stage,
    start,
)
from facegen.analysis.records import STAGES
from facegen.errors import InvalidImageError
from facegen.params import Params


@pytest.fixture(scope="module")
def face():
    from facegen.tools.synthetic import render_face

    return render_face(seed=3)


def test_the_table_names_every_stage_and_only_real_parameters():
    assert tuple(STAGE_PARAMS) == STAGES
    assert set(STAGE_FUNCTIONS) == set(STAGES) - {"corrections"}
    sections = {f.name: f for f in dataclasses.fields(Params)}
    for stage, reads in STAGE_PARAMS.items():
        for r in reads:
            section, _, fld = r.partition(".")
            assert section in sections, (stage, r)
            if fld:
                assert fld in {f.name for f in dataclasses.fields(getattr(Params(), section))}, r
    read = {r.split(".")[0] for reads in STAGE_PARAMS.values() for r in reads}
    # every section of Params is read by a stage, by start, or is the deformation's
    assert set(sections) - read - set(START_PARAMS) - set(DRIVER_PARAMS) == {"warp"}


def test_stage_by_stage_equals_analyze(face):
    a = start(face.image)
    for name in STAGES:
        a = run_stage(a, name)
    b = analyze(face.image)
    assert a.done == b.done == STAGES
    assert dict(a.points) == dict(b.points)
    for k in ("skin", "cleaned", "eye_mask", "mouth_mask"):
        assert np.array_equal(a.maps[k], b.maps[k]), k


def test_run_stage_works_on_a_copy_and_takes_new_parameters(face):
    a = run_stage(run_stage(start(face.image), "skin"), "cleanup")
    done = a.done
    looser = a.params.replace(cleanup={"kernel_size": 9})
    b = run_stage(a, "cleanup", looser)
    assert a.done == done and a.params.cleanup.kernel_size != 9       # a is left as it was
    assert b.params.cleanup.kernel_size == 9
    assert not np.array_equal(a.maps["opened"], b.maps["opened"])
    with pytest.raises(ValueError, match="unknown stage"):
        run_stage(a, "ears")


def test_until_stops_after_that_stage(face):
    a = analyze(face.image, until="face")
    assert a.done == ("skin", "cleanup", "face") and a.face is not None and len(a.points) == 0


def test_start_refuses_a_grey_image():
    with pytest.raises(InvalidImageError):
        start(np.zeros((40, 40), np.uint8))
    assert facegen.analyze is analyze
