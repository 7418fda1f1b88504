"""Noise filtering (section 2.2): opening, closing, labelling, area removal, hole filling."""

from __future__ import annotations

import numpy as np
import pytest

import facegen
from facegen import FaceNotFoundError, Params
from facegen.analysis.cleanup import (
    closing,
    component_mask,
    fill_holes,
    label_components,
    largest_component,
    open_close,
    opening,
    remove_small_components,
    scaled_kernel_size,
)


def canvas(h=20, w=20) -> np.ndarray:
    return np.zeros((h, w), bool)


def test_opening_removes_specks_and_thin_bridges():
    m = canvas()
    m[2:6, 2:6] = True          # 4x4 block: survives a 3x3 opening
    m[3, 6:12] = True           # 1-pixel bridge to the next block: broken
    m[2:6, 12:16] = True
    m[15, 15] = True            # isolated speck: removed
    m[10:12, 2:8] = True        # 2-pixel-thick bar: removed
    o = opening(m)
    assert o.dtype == np.bool_
    assert o[2:6, 2:6].all() and o[2:6, 12:16].all()
    assert not o[3, 7:11].any() and not o[15, 15] and not o[10:12].any()
    assert o.sum() == 32
    # the paper's 3x3 is the default; a 5x5 also removes the 4x4 blocks
    assert not opening(m, kernel_size=5).any()


def test_closing_fills_narrow_gaps_and_keeps_wide_ones():
    m = canvas()
    m[2:8, 2:8] = True
    m[4, 4] = False             # 1-pixel hole: filled
    m[2:8, 9:12] = True         # 1-pixel gap (column 8) between blocks: bridged
    m[12:16, 2:6] = True
    m[12:16, 9:13] = True       # 3-pixel gap (columns 6-8): stays
    c = closing(m)
    assert c[4, 4] and c[2:8, 8].all()
    assert not c[12:16, 6:9].any()


def test_open_then_close_order():
    m = canvas()
    m[2:10, 2:10] = True
    m[5, 5] = False             # hole: closing fills it
    m[15, 15] = True            # speck: the opening removes it before closing could keep it
    opened, closed = open_close(m)
    assert not opened[15, 15] and not closed[15, 15]
    assert closed[5, 5] and not opened[5, 5]
    assert np.array_equal(closed, closing(opening(m)))


def test_labelling_is_8_connected_and_sorted_by_area():
    m = canvas()
    m[1, 1] = m[2, 2] = True    # diagonal neighbours: one component with 8, two with 4
    m[5:8, 5:9] = True          # 12 pixels: the largest
    m[12:14, 12:15] = True      # 6 pixels
    labels, comps = label_components(m)
    assert labels.dtype == np.int32 and labels.shape == m.shape
    assert [c["area"] for c in comps] == [12, 6, 2]
    assert [c["rank"] for c in comps] == [0, 1, 2]
    big = comps[0]
    assert big["bbox"] == (5, 5, 9, 8)           # x0, y0, x1, y1 (exclusive)
    assert big["centroid"] == pytest.approx((6.5, 6.0))
    assert np.array_equal(labels == big["label"], largest_component(labels, comps))
    _, comps4 = label_components(m, connectivity=4)
    assert [c["area"] for c in comps4] == [12, 6, 1, 1]


def test_empty_mask_has_no_components():
    labels, comps = label_components(canvas())
    assert comps == [] and not labels.any()
    assert not largest_component(labels, comps).any()


def test_small_area_removal():
    comps = [{"label": 3, "area": 50, "rank": 0}, {"label": 1, "area": 10, "rank": 1},
             {"label": 2, "area": 9, "rank": 2}]
    kept = remove_small_components(comps, min_area=10)
    assert [(c["label"], c["rank"]) for c in kept] == [(3, 0), (1, 1)]
    assert comps[1]["rank"] == 1  # the input is not modified


def test_fill_holes_fills_enclosed_background_only():
    m = canvas()
    m[2:10, 2:10] = True
    m[4:7, 4:7] = False         # enclosed: filled
    m[12:18, 12:18] = True
    m[14:16, 14:18] = False     # notch open to the right: not a hole
    m[0:4, 14:17] = True
    m[1, 15] = False            # single-pixel hole
    f = fill_holes(m)
    assert f[4:7, 4:7].all() and f[1, 15]
    assert not f[14:16, 14:18].any()
    assert np.array_equal(f & ~m, ~m & (f != m))
    assert (f.sum() - m.sum()) == 9 + 1


def test_fill_holes_dual_connectivity():
    # a background pixel whose only way out is diagonal is enclosed by an 8-connected ring
    m = canvas(5, 5)
    m[1, 2] = m[2, 1] = m[2, 3] = m[3, 2] = True   # a diamond (8-connected ring)
    assert fill_holes(m)[2, 2]
    # a hole touching the image border is not a hole
    m = canvas(5, 5)
    m[:, 1] = m[:, 3] = True
    m[0, 2] = True
    assert not fill_holes(m)[4, 2]


def test_component_mask_fill():
    m = canvas()
    m[2:10, 2:10] = True
    m[5, 5] = False
    labels, comps = label_components(m)
    assert not component_mask(labels, comps[0])[5, 5]
    assert component_mask(labels, comps[0], fill=True)[5, 5]
    assert component_mask(labels, comps[0]["label"], fill=True)[5, 5]


def test_scaled_kernel_size():
    assert scaled_kernel_size((480, 640), reference_size=0) == 3        # the paper
    assert scaled_kernel_size((240, 320), reference_size=240) == 3
    assert scaled_kernel_size((512, 512), reference_size=240) == 7      # 6.4 -> 7
    assert scaled_kernel_size((1080, 1920), reference_size=240) == 13   # 13.5 -> 13
    assert scaled_kernel_size((100, 100), reference_size=240) == 3      # never below 3
    assert scaled_kernel_size((480, 640), reference_size=240) % 2 == 1


def test_stage_maps_and_components(astronaut):
    a = facegen.analyze(astronaut, until="cleanup")
    for name in ("opened", "closed", "cleaned"):
        assert a.maps[name].dtype == np.bool_ and a.maps[name].shape == (512, 512)
    assert a.maps["labels"].dtype == np.int32
    comps = a.info["components"]
    areas = [c["area"] for c in comps]
    assert areas == sorted(areas, reverse=True) and areas[-1] >= a.info["min_component_area"]
    assert a.info["kernel_size"] == 7
    # cleaned = the largest component with its holes filled: it covers the face, eyes included
    assert a.maps["cleaned"][100:115, 190:260].all()
    x0, y0, x1, y1 = comps[0]["bbox"]
    assert 160 < x0 < 190 and 250 < x1 < 290 and 40 < y0 < 80 and 170 < y1 < 210
    # the paper's fixed 3x3 keeps the blond hair joined to the face: the top is the hair
    paper = facegen.analyze(astronaut, Params.classic().replace(cleanup={"reference_size": 0}),
                            until="cleanup")
    assert paper.info["kernel_size"] == 3
    assert paper.info["components"][0]["bbox"][1] < 30


def test_nothing_left_after_opening():
    img = np.zeros((30, 30, 3), np.uint8)
    img[10, 10] = (205, 176, 149)      # one skin pixel: the opening removes it
    with pytest.raises(FaceNotFoundError, match="noise filtering") as info:
        facegen.analyze(img, until="cleanup")
    assert info.value.reason == "no_skin_region"
    assert not info.value.partial.maps["cleaned"].any()
