"""The analyze, generate and batch commands, end to end (subprocesses) and in parts."""

from __future__ import annotations

import functools
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers import FakePipeline, expected, make_inputs, manifest_rows

import facegen
from facegen import Analysis, FaceRegion, FeaturePoints, InvalidParamsError, Params
from facegen.cli import main
from facegen.commands.analyze import analysis_dict, map_to_rgb, summary_lines, write_json
from facegen.commands.generate import parse_displacements

REPO = Path(__file__).resolve().parent.parent
SYNTH = REPO / "data_synthetic"


def cli(*args: str, cwd: Path = REPO) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "facegen", *map(str, args)],
                          capture_output=True, text=True, cwd=cwd, timeout=300)


def one_line_error(out: subprocess.CompletedProcess, *needles: str) -> str:
    assert out.returncode == 1, (out.returncode, out.stderr)
    assert "Traceback" not in out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1, out.stderr
    for n in needles:
        assert n in lines[0], lines[0]
    return lines[0]


def _synthetic_faces(n: int, subset: str = "easy") -> list[Path]:
    faces = sorted(p for p in (SYNTH / subset).glob("*.png") if not p.stem.endswith("_mask"))
    if len(faces) < n:
        pytest.skip(f"data_synthetic/{subset} has fewer than {n} faces")
    return faces[:n]


# --- help and usage ----------------------------------------------------------------------

@pytest.mark.parametrize("command", ["analyze", "generate", "batch"])
def test_help_exits_0_and_shows_an_example(command):
    out = cli(command, "--help")
    assert out.returncode == 0, out.stderr
    assert "example" in out.stdout and f"facegen {command} " in out.stdout
    assert "usage: facegen " + command in out.stdout


def test_help_and_the_batch_engine_import_no_heavy_extras():
    code = ("import sys, facegen.tools.batch, facegen.commands.batch, facegen.commands.analyze, "
            "facegen.commands.generate; print(*[m in sys.modules for m in ('dask', "
            "'distributed', 'tqdm', 'pandas')])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.split() == ["False"] * 4


def test_missing_required_option_is_a_usage_error():
    out = cli("generate", "x.png")
    assert out.returncode == 2 and "-o/--output" in out.stderr


# --- one-line errors ---------------------------------------------------------------------

def test_analyze_of_a_non_image_is_one_line(tmp_path):
    bad = tmp_path / "notes.png"
    bad.write_text("hello")
    one_line_error(cli("analyze", bad), "facegen analyze: error:", "not an image")
    one_line_error(cli("analyze", tmp_path / "missing.jpg"), "no such file")


def test_generate_errors_are_one_line(tmp_path):
    img = make_inputs(tmp_path, 1)[0]
    out = tmp_path / "o.png"
    one_line_error(cli("generate", img, "-e", "happy", "--displace", "mouth_r_corner=1", "-o",
                       out), "NAME=DX,DY")
    one_line_error(cli("generate", img, "-e", "happy", "--displace", "nose_tip=1,2", "-o", out),
                   "unknown point 'nose_tip'")
    one_line_error(cli("generate", img, "-e", "happy", "-o", img), "is the input photo")
    one_line_error(cli("generate", img, "-e", "happy", "--points", tmp_path / "none.json",
                       "-o", out), "no such points file")
    assert not out.exists()


def test_batch_errors_are_one_line(tmp_path):
    make_inputs(tmp_path / "in", 1)
    one_line_error(cli("batch", tmp_path / "nope", tmp_path / "out", "-e", "happy"),
                   "does not exist")
    one_line_error(cli("batch", tmp_path / "in", tmp_path / "out", "-e", "happy",
                       "--workers", "2", "--scheduler", "tcp://127.0.0.1:1"), "not both")
    one_line_error(cli("batch", tmp_path / "in", tmp_path / "in" / "..", "-e", "happy"),
                   "outside IN_DIR")
    one_line_error(cli("batch", tmp_path / "in", tmp_path / "out", "-e", "Happy!"),
                   "expression name")
    one_line_error(cli("batch", tmp_path / "in", tmp_path / "out", "-e", "happy", "--params",
                       tmp_path / "p.json"), "no such parameter file")


# --- displacements, maps, JSON -----------------------------------------------------------

def test_parse_displacements():
    assert parse_displacements(["mouth_r_corner=-2,3.5", "brow_l_inner=0,-1e1"]) == {
        "mouth_r_corner": (-2.0, 3.5), "brow_l_inner": (0.0, -10.0)}
    assert parse_displacements([]) == {}
    for bad in (["mouth_r_corner"], ["mouth_r_corner=1"], ["mouth_r_corner=1,2,3"],
                ["mouth_r_corner=a,b"], ["mouth_r_corner=nan,1"], ["nose=1,2"],
                ["eye_r_top=1,1", "eye_r_top=2,2"]):
        with pytest.raises(InvalidParamsError):
            parse_displacements(bad)


def test_map_to_rgb_masks_floats_labels():
    m = map_to_rgb(np.array([[True, False]]))
    assert m.dtype == np.uint8 and m.shape == (1, 2, 3)
    assert m[0, :, 0].tolist() == [255, 0] and (m[..., 0] == m[..., 2]).all()
    f = map_to_rgb(np.array([[2.0, 4.0, 6.0, np.nan]], dtype=np.float32))
    assert f[0, :, 1].tolist() == [0, 128, 255, 0]       # (4-2)/(6-2)*255 = 127.5 -> 128
    assert map_to_rgb(np.full((2, 2), 7.0, np.float32)).max() == 0
    lab = map_to_rgb(np.array([[0, 1, 2, 1]], dtype=np.int32))
    assert lab[0, 0].tolist() == [0, 0, 0]
    assert (lab[0, 1] == lab[0, 3]).all() and not (lab[0, 1] == lab[0, 2]).all()
    assert lab[0, 1].max() >= 60
    assert map_to_rgb(np.zeros(5)) is None
    rgb = np.zeros((2, 2, 3), np.uint8)
    assert map_to_rgb(rgb) is rgb


def _fake_analysis() -> Analysis:
    img = np.zeros((40, 50, 3), np.uint8)
    pts = FeaturePoints({"eye_r_inner": (10.5, 12.25), "mouth_top": (20, 30)},
                        image={"width": 50, "height": 40})
    face = FaceRegion(bbox=(5, 3, 45, 38), center=(25.0, 20.0), axes=(20.0, 22.0), top=3,
                      bottom=38, width=40.0, length=44.0, skin_ratio=0.8)
    return Analysis(image=img, params=Params(), face=face, points=pts,
                    timings={"skin": 0.012, "cleanup": 0.003},
                    info={"components": [{"label": np.int32(1), "area": np.int64(900),
                                          "bbox": (1, 2, 3, 4)}], "eta": np.float32(0.5),
                          "big": np.zeros((100, 100))})


def test_analysis_json_is_readable_as_points_and_json_safe(tmp_path):
    a = _fake_analysis()
    path = write_json(a, tmp_path / "sub" / "a.json", source="face.jpg")
    data = json.loads(path.read_text())
    assert data["face"]["bbox"] == [5, 3, 45, 38]
    assert data["timings"] == {"skin": 0.012, "cleanup": 0.003}
    assert data["info"]["components"][0] == {"label": 1, "area": 900, "bbox": [1, 2, 3, 4]}
    assert data["info"]["eta"] == 0.5 and data["info"]["big"].startswith("<array float64")
    assert data["image"] == {"width": 50, "height": 40, "name": "face.jpg"}
    assert Params.from_dict(data["params"]) == Params()
    back = facegen.read_points(path)
    assert dict(back) == dict(a.points)
    assert analysis_dict(a)["errors"] == []


def test_summary_lines_name_the_face_box_points_and_timings():
    lines = summary_lines(_fake_analysis(), "face.jpg")
    assert lines[0] == "face.jpg: 50x40"
    assert lines[1].startswith("face box: x 5-45, y 3-38 (40x35 px)")
    assert lines[2].startswith("points: 2/29 located, 0/10 corrections")
    assert lines[3] == ("missing: brow_r_inner, brow_l_inner, brow_r_outer, brow_l_outer, "
                        "brow_r_top, brow_l_top, eye_l_inner, eye_r_outer and 19 more")
    assert lines[4] == "timings (ms): skin 12, cleanup 3; total 15"


# --- batch through the CLI (with the injected pipeline) ----------------------------------

def test_batch_command_prints_a_summary_and_fails_when_anything_failed(tmp_path, monkeypatch,
                                                                        capsys):
    monkeypatch.setattr("facegen.tools.batch.driver.FaceGenPipeline", lambda **kw: FakePipeline())
    in_dir, out = tmp_path / "in", tmp_path / "out"
    imgs = make_inputs(in_dir, 2)
    (in_dir / "broken.jpg").write_bytes(b"\xff\xd8\xff not really")
    code = main(["batch", str(in_dir), str(out), "-e", "happy,sad", "--no-progress"])
    o = capsys.readouterr()
    assert code == 1
    assert "4/6 outputs ok (4 made now, 0 done before), 2 failed" in o.out
    assert "manifest: " in o.out
    assert o.err.count("failed: broken.jpg") == 2
    np.testing.assert_array_equal(facegen.load_image(out / "face01__sad.png"),
                                  expected(facegen.load_image(imgs[1]), "sad"))
    (in_dir / "broken.jpg").unlink()
    code = main(["batch", str(in_dir), str(out), "-e", "happy,sad", "--no-progress"])
    o = capsys.readouterr()
    assert code == 0 and "4/4 outputs ok (0 made now, 4 done before), 0 failed" in o.out
    assert len(manifest_rows(out)) == 6   # the rows of the removed input stay, as history


def test_batch_command_shows_a_progress_bar_on_stderr(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr("facegen.tools.batch.driver.FaceGenPipeline", lambda **kw: FakePipeline())
    make_inputs(tmp_path / "in", 2)
    assert main(["batch", str(tmp_path / "in"), str(tmp_path / "out"), "-e", "happy"]) == 0
    o = capsys.readouterr()
    assert "facegen batch" in o.err and "2/2" in o.err and "facegen batch" not in o.out


# --- the real pipeline ------------------------------------------------------------------

@functools.cache
def _library_outcome(face: Path, expr: str, **kw):
    """What facegen.generate gives in this process on the truth points: an image or an error
    message (the deformation module's own tests judge whether it should fail). Cached: the
    tests only read it."""
    src = facegen.load_image(face)
    try:
        return facegen.generate(src, facegen.read_points(face.with_suffix(".json")),
                                expression=expr, **kw).image
    except facegen.FaceGenError as exc:
        return str(exc)


def _working_case() -> tuple[Path, str]:
    for face in _synthetic_faces(1) + _synthetic_faces(3)[1:]:
        for expr in ("happy", "sad", "angry", "tired"):
            if not isinstance(_library_outcome(face, expr), str):
                return face, expr
    pytest.skip("facegen.generate fails on the first synthetic faces")


def test_generate_command_writes_the_expression(tmp_path):
    face, expr = _working_case()
    points = face.with_suffix(".json")
    out = tmp_path / f"{expr}.png"
    res = cli("generate", face, "-e", expr, "--points", points, "-o", out)
    assert res.returncode == 0, res.stderr
    assert f"wrote {out}" in res.stdout
    src, got = facegen.load_image(face), facegen.load_image(out)
    assert got.shape == src.shape and not np.array_equal(got, src)
    np.testing.assert_array_equal(got, _library_outcome(face, expr))
    zero = tmp_path / "zero.png"          # -k 0: in this process (the command is the same)
    assert main(["generate", str(face), "-e", expr, "-k", "0", "--points", str(points),
                 "-o", str(zero)]) == 0
    np.testing.assert_array_equal(facegen.load_image(zero), src)


def test_generate_command_unknown_expression_is_one_line(tmp_path):
    face = _synthetic_faces(1)[0]
    one_line_error(cli("generate", face, "-e", "giggle", "--points", face.with_suffix(".json"),
                       "-o", tmp_path / "x.png"), "giggle")


def test_analyze_command_on_a_synthetic_face(tmp_path):
    face = _synthetic_faces(1)[0]
    res = cli("analyze", face, "--json", tmp_path / "a.json", "--maps-dir", tmp_path / "maps")
    if res.returncode != 0:
        pytest.fail(f"analyze failed on {face.name}: {res.stderr}")
    assert "face box: x " in res.stdout and "points: " in res.stdout
    assert "timings (ms): skin" in res.stdout
    pts = facegen.read_points(tmp_path / "a.json")
    truth = facegen.read_points(face.with_suffix(".json"))
    common = [n for n in pts if n in truth]
    assert len(common) >= 20
    err = np.linalg.norm(pts.array(common) - truth.array(common), axis=1)
    assert np.median(err) < 0.05 * facegen.load_image(face).shape[1]
    skin = facegen.load_image(tmp_path / "maps" / "skin.png")
    assert set(np.unique(skin).tolist()) <= {0, 255}


@pytest.mark.slow
def test_batch_command_on_synthetic_faces_with_points(tmp_path):
    """Two workers, truth points: every output is what the library makes in this process,
    and every failure carries the library's own message."""
    faces = _synthetic_faces(3)
    in_dir = tmp_path / "in"
    in_dir.mkdir()
    for f in faces:
        (in_dir / f.name).write_bytes(f.read_bytes())
    exprs = ["happy", "sad"]
    res = cli("batch", in_dir, tmp_path / "out", "-e", ",".join(exprs), "--points-dir",
              SYNTH / "easy", "--workers", "2", "--no-progress")
    rows = {(r["input"], r["expression"]): r for r in manifest_rows(tmp_path / "out")}
    assert len(rows) == 6
    n_failed = 0
    for f in faces:
        for e in exprs:
            want, row = _library_outcome(f, e), rows[f.name, e]
            out = tmp_path / "out" / f"{f.stem}__{e}.png"
            if isinstance(want, str):
                n_failed += 1
                assert (row["status"], row["error"]) == ("failed", want)
                assert not out.exists()
            else:
                assert row["status"] == "ok", row["error"]
                np.testing.assert_array_equal(facegen.load_image(out), want)
    assert res.returncode == (1 if n_failed else 0), res.stderr
    assert f"{6 - n_failed}/6 outputs ok" in res.stdout


def test_generate_points_out_writes_the_moved_points_in_each_format(tmp_path, astronaut,
                                                                   astronaut_ref68):
    facegen.save_image(tmp_path / "a.png", astronaut)
    pts = tmp_path / "a.pts"
    facegen.FeaturePoints.from_ibug68(astronaut_ref68).to_pts(pts)
    want = facegen.generate(astronaut, facegen.read_points(pts), "happy")
    for suffix in (".json", ".csv", ".pts"):
        out = tmp_path / f"moved{suffix}"
        assert main(["generate", str(tmp_path / "a.png"), "-e", "happy", "--points", str(pts),
                     "-o", str(tmp_path / "h.png"), "--points-out", str(out)]) == 0
        back = facegen.read_points(out)
        if suffix == ".pts":
            np.testing.assert_allclose(back.points68, want.target_points68, atol=1e-3)
        else:
            np.testing.assert_allclose(back.array(), want.target_points.array(), atol=1e-3)
    assert not np.allclose(facegen.read_points(tmp_path / "moved.json").points68,
                           astronaut_ref68, atol=0.5)
    # named points only (from an analysis or our JSON): a .pts cannot hold them
    named = tmp_path / "named.json"
    facegen.FeaturePoints(dict(want.points)).to_json(named)
    assert main(["generate", str(tmp_path / "a.png"), "-e", "happy", "--points", str(named),
                 "-o", str(tmp_path / "h.png"), "--points-out", str(tmp_path / "x.pts")]) == 1
    assert main(["generate", str(tmp_path / "a.png"), "-e", "happy", "--points", str(named),
                 "-o", str(tmp_path / "h.png"), "--points-out", str(tmp_path / "x.txt")]) == 1


def test_batch_points_out_writes_the_moved_points_beside_each_output(tmp_path, astronaut,
                                                                    astronaut_ref68):
    in_dir, pts_dir, out = tmp_path / "in", tmp_path / "pts", tmp_path / "out"
    in_dir.mkdir()
    pts_dir.mkdir()
    facegen.save_image(in_dir / "astro.png", astronaut)
    facegen.FeaturePoints.from_ibug68(astronaut_ref68).to_pts(pts_dir / "astro.pts")
    want = facegen.generate(astronaut, facegen.read_points(pts_dir / "astro.pts"), "happy")
    for fmt in ("pts", "json"):
        assert main(["batch", str(in_dir), str(out / fmt), "-e", "happy", "--points-dir",
                     str(pts_dir), "--points-out", fmt, "--quiet"]) == 0
        moved = facegen.read_points(out / fmt / f"astro__happy.{fmt}")
        np.testing.assert_allclose(moved.points68, want.target_points68, atol=1e-3)
        np.testing.assert_array_equal(facegen.load_image(out / fmt / "astro__happy.png"),
                                      want.image)
    np.testing.assert_allclose(facegen.read_points(out / "json" / "astro__happy.json").array(),
                               want.target_points.array(), atol=1e-3)


def test_animate_writes_0_to_1_and_back_as_the_workbench_encodes_it(tmp_path, astronaut,
                                                                   astronaut_ref68):
    import imageio.v3 as iio

    from facegen.tools import animate

    facegen.save_image(tmp_path / "a.png", astronaut)
    pts = tmp_path / "a.pts"
    facegen.FeaturePoints.from_ibug68(astronaut_ref68).to_pts(pts)
    gif = tmp_path / "happy.gif"
    assert main(["animate", str(tmp_path / "a.png"), "-e", "happy", "--frames", "4",
                 "--points", str(pts), "-o", str(gif), "--quiet"]) == 0
    frames = iio.imread(gif, index=None)[..., :3]
    assert frames.shape[0] == 6                      # 0, 1/3, 2/3, 1, 2/3, 1/3
    pts_in = facegen.read_points(pts)
    made = animate.expression_frames(astronaut, pts_in, "happy", 2)     # intensities 0, 1
    np.testing.assert_array_equal(made[0], astronaut)       # intensity 0: the photo itself
    assert np.abs(frames[0].astype(int) - astronaut).mean() < 3
    full = facegen.generate(astronaut, pts_in, "happy").image
    third = facegen.generate(astronaut, pts_in, "happy", intensity=1 / 3).image
    # the GIF palette quantises: the frames are the generated ones to within its error
    assert np.abs(frames[3].astype(int) - full).mean() < 3
    assert np.abs(frames[1].astype(int) - third).mean() < 3
    assert np.abs(frames[1].astype(int) - frames[5]).max() == 0   # and back
    # the workbench encodes its frames with the same function
    import sys as _sys

    _sys.path.insert(0, str(REPO / "workbench"))
    try:
        import logic
    finally:
        _sys.path.remove(str(REPO / "workbench"))
    fr = [astronaut, third, full]
    assert logic.gif_bytes(fr) == animate.encode(fr, ".gif")
    np.testing.assert_allclose(animate.intensities(9), np.linspace(0, 1, 9))


def test_animate_mp4_and_errors(tmp_path, astronaut, astronaut_ref68):
    pytest.importorskip("imageio_ffmpeg")

    facegen.save_image(tmp_path / "a.png", astronaut[:301, :401])
    pts = tmp_path / "a.pts"
    facegen.FeaturePoints.from_ibug68(astronaut_ref68).to_pts(pts)
    mp4 = tmp_path / "sad.mp4"
    assert main(["animate", str(tmp_path / "a.png"), "-e", "sad", "--frames", "3",
                 "--points", str(pts), "-o", str(mp4), "-q"]) == 0
    import cv2  # OpenCV's own FFmpeg reads it back

    cap = cv2.VideoCapture(str(mp4))
    frames = []
    while True:
        ok, f = cap.read()
        if not ok:
            break
        frames.append(f)
    cap.release()
    assert len(frames) == 4 and frames[0].shape[:2] == (300, 400)   # even sizes for H.264
    assert main(["animate", str(tmp_path / "a.png"), "-e", "sad", "--frames", "1",
                 "--points", str(pts), "-o", str(mp4)]) == 1
    assert main(["animate", str(tmp_path / "a.png"), "-e", "sad", "--points", str(pts),
                 "-o", str(tmp_path / "x.avi")]) == 1
