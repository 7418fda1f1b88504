from __future__ import annotations

import numpy as np
import pytest

from facegen import (
    CORRECTION_POINTS,
    LOCATED_POINTS,
    FeaturePoints,
    InvalidParamsError,
    correction_points,
    read_points,
    write_points,
)
from facegen.points import parse_pts


def _ibug(seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(50, 400, (68, 2))


def test_names_and_mpeg4_numbers():
    assert len(LOCATED_POINTS) == 29 and len(CORRECTION_POINTS) == 10
    p = FeaturePoints({"eye_r_inner": (1, 2), "mouth_r_corner": (3, 4)})
    d = p.to_dict()
    assert d["meta"]["eye_r_inner"]["mpeg4"] == "3.12"
    assert d["meta"]["mouth_r_corner"]["mpeg4"] == "8.4"


def test_from_ibug68_mapping():
    pts68 = _ibug()
    fp = FeaturePoints.from_ibug68(pts68)
    np.testing.assert_allclose(fp["brow_r_inner"], pts68[21])
    np.testing.assert_allclose(fp["eye_r_top"], pts68[[37, 38]].mean(0))
    np.testing.assert_allclose(fp["mouth_center"], pts68[[62, 66]].mean(0))
    np.testing.assert_allclose(fp["face_bottom"], pts68[8])
    assert fp.meta["nose_r_bridge"].source == "estimated"
    assert not fp.missing(LOCATED_POINTS)
    with pytest.raises(InvalidParamsError, match="68"):
        FeaturePoints.from_ibug68(pts68[:60])


def test_json_csv_pts_roundtrip(tmp_path):
    fp = FeaturePoints.from_ibug68(_ibug(1)).with_corrections()
    back = FeaturePoints.from_json(fp.to_json())
    assert set(back) == set(fp)
    np.testing.assert_allclose(back.array(), fp.array(), atol=1e-3)
    assert back.meta["brow_r_center"].source == "correction"
    fp.to_csv(tmp_path / "p.csv")
    np.testing.assert_allclose(read_points(tmp_path / "p.csv").array(), fp.array(), atol=1e-3)
    pts68 = _ibug(2)
    (tmp_path / "f.pts").write_text(
        "version: 1\nn_points: 68\n{\n" + "\n".join(f"{x} {y}" for x, y in pts68) + "\n}\n")
    # iBUG's files are 1-based: reading subtracts 1 (as menpo does), unless told 0-based
    np.testing.assert_allclose(read_points(tmp_path / "f.pts")["brow_l_outer"], pts68[26] - 1)
    np.testing.assert_allclose(read_points(tmp_path / "f.pts", one_based=False)["brow_l_outer"],
                               pts68[26])
    (tmp_path / "l.json").write_text(str(pts68.tolist()))
    np.testing.assert_allclose(read_points(tmp_path / "l.json")["eye_l_inner"], pts68[42])


def test_bad_points_refused():
    with pytest.raises(InvalidParamsError, match="unknown point"):
        FeaturePoints({"eye_middle": (1, 2)})
    with pytest.raises(InvalidParamsError, match="finite"):
        FeaturePoints({"eye_r_inner": (float("nan"), 2)})
    with pytest.raises(InvalidParamsError, match="points"):
        FeaturePoints.from_json('{"nothing": 1}')


def test_correction_points_table1_by_hand():
    pts = {
        "brow_r_inner": (100.0, 80.0), "brow_r_outer": (40.0, 90.0), "brow_r_top": (70.0, 60.0),
        "nose_r_bridge": (110.0, 130.0), "mouth_bottom": (120.0, 220.0),
        "face_bottom": (120.0, 270.0),
    }
    c = correction_points(pts)
    # centre: x mid of start and end = 70; the line there is at y 85; 1/3 of the way up to 60
    assert c["brow_r_center"] == pytest.approx((70.0, 85 - 25 / 3))
    assert c["brow_r_inner_upper"] == (100.0, 60.0)
    assert c["brow_r_outer_upper"] == (40.0, 60.0)
    assert c["eye_r_below_outer"] == (40.0, 130.0)
    assert c["mouth_r_below"] == pytest.approx((40.0, 220 + 0.4 * 50))
    assert "brow_l_center" not in c  # its inputs are missing


def test_brow_center_follows_lowest_brow_pixel():
    pts = {"brow_r_inner": (100.0, 80.0), "brow_r_outer": (40.0, 80.0),
           "brow_r_top": (70.0, 62.0)}
    mask = np.zeros((200, 200), bool)
    mask[66:79, 60:80] = True  # brow pixels down to row 78 at x = 70
    c = correction_points(pts, brow_mask=mask)
    assert c["brow_r_center"] == (70.0, 78.0)


PTS_300W = """version: 1
n_points:  68
{
{rows}
}
"""


def test_pts_written_as_ibug_reads_back_exactly(tmp_path):
    pts68 = np.round(_ibug(3), 3)
    fp = FeaturePoints.from_ibug68(pts68)
    text = fp.to_pts()
    lines = text.splitlines()
    assert lines[:3] == ["version: 1", "n_points: 68", "{"] and lines[-1] == "}"
    assert len(lines) == 72
    # 1-based on disk: the first row is the first point plus one pixel
    x0, y0 = (float(v) for v in lines[3].split())
    assert (x0, y0) == pytest.approx((pts68[0, 0] + 1, pts68[0, 1] + 1), abs=1e-9)
    for one_based in (True, False):
        path = write_points(tmp_path / f"f{one_based}.pts", fp, one_based=one_based)
        back = read_points(path, one_based=one_based)
        np.testing.assert_allclose(back.points68, pts68, atol=1e-9)
        np.testing.assert_allclose(back.array(), fp.array(), atol=1e-9)
    # read as 0-based, a 1-based file is one pixel off on both axes
    off = read_points(tmp_path / "fTrue.pts", one_based=False).points68 - pts68
    np.testing.assert_allclose(off, 1.0, atol=1e-9)


def test_pts_header_is_checked():
    rows = "\n".join("10 20" for _ in range(68))
    assert parse_pts(PTS_300W.replace("{rows}", rows)).shape == (68, 2)
    with pytest.raises(InvalidParamsError, match="n_points: 68 but the file holds 67"):
        parse_pts(PTS_300W.replace("{rows}", "\n".join("10 20" for _ in range(67))))
    with pytest.raises(InvalidParamsError, match="version"):
        parse_pts(PTS_300W.replace("version: 1", "version: 2").replace("{rows}", rows))
    with pytest.raises(InvalidParamsError, match="'x y'"):
        parse_pts(PTS_300W.replace("{rows}", rows.replace("10 20", "10 20 30", 1)))
    with pytest.raises(InvalidParamsError, match="block"):
        parse_pts("version: 1\nn_points: 1\n10 20\n")


def test_pts_of_named_points_only_is_refused_and_json_csv_by_suffix(tmp_path):
    fp = FeaturePoints({"eye_r_inner": (1.5, 2.25), "mouth_r_corner": (3, 4)})
    with pytest.raises(InvalidParamsError, match=".json or .csv"):
        write_points(tmp_path / "a.pts", fp)
    with pytest.raises(InvalidParamsError, match="json, \\*.csv or \\*.pts"):
        write_points(tmp_path / "a.txt", fp)
    for suffix in (".json", ".csv"):
        back = read_points(write_points(tmp_path / f"a{suffix}", fp))
        assert dict(back) == dict(fp)


def test_the_68_set_travels_with_the_named_points(tmp_path):
    pts68 = np.round(_ibug(4), 3)
    fp = FeaturePoints.from_ibug68(pts68).with_corrections()
    np.testing.assert_array_equal(fp.points68, pts68)
    back = read_points(write_points(tmp_path / "p.json", fp))
    np.testing.assert_allclose(back.points68, pts68, atol=1e-9)
    assert back.meta["brow_r_center"].source == "correction"
    shifted = fp.mapped(lambda p: (p[0] + 2, p[1] - 1))
    np.testing.assert_allclose(shifted.points68, pts68 + [2, -1])
    # moving named points by hand makes the 68 stale: they are dropped, not kept wrong
    assert fp.with_points({"eye_r_inner": (1, 1)}).points68 is None
    with pytest.raises(InvalidParamsError, match="68"):
        fp.with_points68(pts68[:10])
