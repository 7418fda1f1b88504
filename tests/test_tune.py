"""facegen.tune: a sweep gives evaluate's numbers per value, reuses the early stages, picks the
lowest criterion, refuses bad names and ranges in one line; the CLI end to end."""

from __future__ import annotations

import dataclasses
import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

import facegen
from facegen.errors import InvalidParamsError
from facegen.params import Params
from facegen.tools import evaluate as ev
from facegen.tools.tune import CRITERIA, TUNE_GROUPS, first_stage, parse_name, sweep_values, tune

SYN = Path(__file__).resolve().parent.parent / "data_synthetic"
# two faces that analyse, one whose face is not found (hard_0004), one easy
FACES = [("hard", "hard_0000"), ("hard", "hard_0001"), ("hard", "hard_0004"), ("easy", "easy_0003")]


@pytest.fixture(scope="module")
def faces_dir(tmp_path_factory) -> Path:
    if not (SYN / "hard").is_dir():
        pytest.skip("data_synthetic/ is absent")
    d = tmp_path_factory.mktemp("faces")
    for sub, stem in FACES:
        for suffix in (".png", ".json"):
            shutil.copy(SYN / sub / f"{stem}{suffix}", d / f"{stem}{suffix}")
    return d


#: the white-radius sweep the best-value and the criterion tests share (run once per criterion)
WHITE_RADII = [0.005, 0.01, 0.02, 0.04, 0.08]


@pytest.fixture(scope="module")
def white_radius_sweeps(faces_dir):
    """``tune`` over :data:`WHITE_RADII` with each criterion, run once for the module."""
    return {c: tune(faces_dir, faces_dir, "skin.white_radius", values=WHITE_RADII, criterion=c)
            for c in CRITERIA}


def _evaluate(folder: Path, params: Params):
    table = ev.evaluate_dirs(refs=folder, images=folder, params=params)
    return ev.summarize(table), ev.by_image(table)


def _same(a, b) -> bool:
    """Equal, NaN equal to NaN (a group with no point found has no NME, in both)."""
    return (math.isnan(a) and math.isnan(b)) if isinstance(a, float) and math.isnan(a) else a == b


def _assert_row_is_evaluate(row, summary, wide, per_face):
    for g in TUNE_GROUPS:
        if g in summary.index:
            assert _same(row[f"nme_{g}"], summary.loc[g, "nme"]), g
            assert row[f"miss_{g}"] == summary.loc[g, "missing_rate"]
    assert _same(row["nme"], summary.loc["all", "nme"])
    assert _same(row["median"], summary.loc["all", "median"])
    assert row["missing_rate"] == summary.loc["all", "missing_rate"]
    assert row["points_found"] == summary.loc["all", "n_found"]
    pf = per_face.set_index("image").loc[wide.index]
    np.testing.assert_allclose(pf["nme_all"].to_numpy(float), wide["nme_all"].to_numpy(float),
                               rtol=1e-12, equal_nan=True)
    np.testing.assert_array_equal(pf["miss_all"].to_numpy(float), wide["miss_all"].to_numpy(float))
    assert list(pf["status"]) == list(wide["status"])


@pytest.mark.parametrize("name, values", [
    ("eyes.canny_low", [20.0, 110.0]),            # read by the maps stage
    ("eyes.max_height_to_width", [0.3, 0.6]),     # the eye rules
    ("mouth.mouthmap_threshold", [0.3, 0.7]),     # the mouth stage
    ("skin.white_radius", [0.005, 0.04]),         # from the start (face candidates)
])
def test_sweep_gives_the_numbers_of_evaluate_run_once_per_value(faces_dir, name, values):
    r = tune(faces_dir, faces_dir, name, values=values)
    assert list(r.table[name]) == values
    stage, fld = name.split(".")
    for i, v in enumerate(values):
        summary, wide = _evaluate(faces_dir, Params().replace(**{stage: {fld: v}}))
        _assert_row_is_evaluate(r.table.iloc[i], summary, wide, r.per_face[r.per_face[name] == v])
        assert r.table["faces_found"][i] == (wide["status"] == "ok").sum()
    assert (r.table["faces"] == len(FACES)).all()
    assert (r.table["seconds"] > 0).all()


def test_a_grid_gives_the_numbers_of_evaluate_per_cell(faces_dir):
    grid = {"eyes.canny_low": [30.0, 90.0], "brows.threshold": [0.6, 1.0]}
    r = tune(faces_dir, faces_dir, grid)
    assert len(r.table) == 4
    for i in range(4):
        row = r.table.iloc[i]
        p = Params().replace(eyes={"canny_low": row["eyes.canny_low"]},
                             brows={"threshold": row["brows.threshold"]})
        summary, wide = _evaluate(faces_dir, p)
        sel = r.per_face[(r.per_face["eyes.canny_low"] == row["eyes.canny_low"])
                         & (r.per_face["brows.threshold"] == row["brows.threshold"])]
        _assert_row_is_evaluate(row, summary, wide, sel)
    assert isinstance(r.best, tuple) and len(r.best) == 2
    assert r.best_params == Params().replace(eyes={"canny_low": r.best[0]},
                                             brows={"threshold": r.best[1]})


@pytest.mark.slow   # the fast set: test_the_stages_before_the_parameter_run_once_per_face
def test_without_reuse_the_same_numbers(faces_dir):
    a = tune(faces_dir, faces_dir, "eyes.max_width_to_height", values=[2.5, 4.0])
    b = tune(faces_dir, faces_dir, "eyes.max_width_to_height", values=[2.5, 4.0], reuse=False)
    cols = [c for c in a.table.columns if c != "seconds"]
    assert a.table[cols].equals(b.table[cols])


def test_the_stages_before_the_parameter_run_once_per_face(faces_dir, monkeypatch):
    import facegen.tools.tune.work as tmod

    calls: dict[str, int] = {}
    real_stage, real_start = tmod.run_stage, tmod.start

    def counting_stage(a, name, params=None):
        calls[name] = calls.get(name, 0) + 1
        return real_stage(a, name, params)

    def counting_start(image, params=None):
        calls["start"] = calls.get("start", 0) + 1
        return real_start(image, params)

    monkeypatch.setattr(tmod, "run_stage", counting_stage)
    monkeypatch.setattr(tmod, "start", counting_start)
    a = tune(faces_dir, faces_dir, "eyes.sclera_delta", values=[15.0, 25.0, 35.0])
    reused = dict(calls)
    calls.clear()
    b = tune(faces_dir, faces_dir, "eyes.sclera_delta", values=[15.0, 25.0, 35.0], reuse=False)
    cols = [c for c in a.table.columns if c != "seconds"]
    assert a.table[cols].equals(b.table[cols])          # reusing the stages: the same numbers
    assert reused["start"] == len(FACES) and calls["start"] == 3 * len(FACES)
    for s in ("skin", "cleanup", "face", "maps"):       # once per face that reaches them
        assert 0 < reused[s] <= len(FACES) and calls[s] == 3 * reused[s], s
    for s in ("eyes", "brows", "mouth", "nose", "corrections"):   # once per value
        assert reused[s] == calls[s] == 3 * reused["maps"], s


@pytest.mark.parametrize("criterion", list(CRITERIA))
def test_the_best_value_has_the_lowest_criterion(white_radius_sweeps, criterion):
    values = WHITE_RADII
    r = white_radius_sweeps[criterion]
    t = r.table

    def key(i):
        nme = t["nme"][i] if math.isfinite(t["nme"][i]) else math.inf
        fail = t["missing_rate"][i] if math.isfinite(t["missing_rate"][i]) else math.inf
        return (nme,) if criterion == "mean_nme" else (fail, nme)

    keys = [key(i) for i in range(len(t))]
    assert keys[r.best_index] == min(keys)
    ties = [i for i, k in enumerate(keys) if k == min(keys)]
    start = values.index(Params().skin.white_radius)
    assert r.best_index == (start if start in ties else ties[0])   # no move without evidence
    assert r.best == values[r.best_index]
    assert r.best_params == Params().replace(skin={"white_radius": r.best})
    assert r.best_params.to_dict()["eyes"] == Params().to_dict()["eyes"]


def test_a_callable_criterion_and_the_start_params(faces_dir):
    start = Params.paper()
    r = tune(faces_dir, faces_dir, "eyes.max_height_to_width", values=[0.3, 2 / 3, 0.9],
             params="paper", criterion=lambda row: -row["nme"])
    assert r.params == start
    assert r.best_index == int(np.nanargmax(r.table["nme"].to_numpy(float)))
    assert r.current == pytest.approx(2 / 3)
    assert r.best_params.face == start.face       # everything else kept from the paper mode


@pytest.mark.parametrize("kwargs, names", [
    ({"param": "eyes.canny_lo", "values": [1]}, ["eyes.canny_lo", "canny_low"]),
    ({"param": "eye.canny_low", "values": [1]}, ["eye.canny_low", "eyes"]),
    ({"param": "canny_low", "values": [1]}, ["canny_low", "STAGE.FIELD"]),
    ({"param": "warp.cubic_a", "values": [1]}, ["warp.cubic_a"]),
    ({"param": "skin.cb_range[2]", "values": [1]}, ["skin.cb_range[2]"]),
    ({"param": "eyes.canny_low", "range": (120, 20), "count": 5}, ["eyes.canny_low", "LO < HI"]),
    ({"param": "eyes.canny_low", "range": (20, 120), "count": 1}, ["eyes.canny_low", "count"]),
    ({"param": "eyes.canny_low", "range": (20, math.inf), "count": 4}, ["eyes.canny_low"]),
    ({"param": "eyes.canny_low", "values": []}, ["eyes.canny_low"]),
    ({"param": "eyes.canny_low", "values": ["high"]}, ["eyes.canny_low", "number"]),
    ({"param": "eyes.canny_low", "values": [30, 30.0]}, ["eyes.canny_low", "twice"]),
    ({"param": "eyes.canny_low", "values": [math.nan]}, ["eyes.canny_low", "finite"]),
    ({"param": "eyes.use_chroma", "range": (0, 1), "count": 2}, ["eyes.use_chroma", "values"]),
    ({"param": "cleanup.kernel_size", "values": [3.5]}, ["cleanup.kernel_size", "whole"]),
    ({"param": "eyes.canny_low"}, ["eyes.canny_low", "range"]),
    ({"param": "eyes.canny_low", "values": [1], "criterion": "best"}, ["best", "mean_nme"]),
])
def test_a_bad_name_or_range_is_one_line_naming_it(faces_dir, kwargs, names):
    with pytest.raises(InvalidParamsError) as info:
        tune(faces_dir, faces_dir, **kwargs)
    msg = str(info.value)
    assert "\n" not in msg
    for n in names:
        assert n in msg


def test_names_ranges_and_first_stages():
    assert parse_name("skin.cb_range[0]") == ("skin", "cb_range", 0)
    assert sweep_values("eyes.canny_low", 10, 50, 5) == [10.0, 20.0, 30.0, 40.0, 50.0]
    assert sweep_values("cleanup.kernel_size", 3, 5, 5) == [3, 4, 5]     # whole, no repeats
    assert first_stage("eyes.canny_low") == "maps"
    assert first_stage("eyes.max_height_to_width") == "eyes"
    assert first_stage("mouth.eta_factor") == "maps"
    assert first_stage("nose.sobel_ksize") == "maps"
    assert first_stage("brows.threshold") == "brows"
    assert first_stage("skin.white_radius") is None
    assert first_stage("work.face_width") is None


def test_one_bound_of_a_range_parameter(faces_dir):
    r = tune(faces_dir, faces_dir, "skin.cb_range[0]", values=[85.0, 95.0])
    assert r.best_params.skin.cb_range[1] == Params().skin.cb_range[1]
    assert r.best_params.skin.cb_range[0] == r.best


def test_first_stage_is_never_later_than_a_read_of_the_parameter(faces_dir, monkeypatch):
    """Record which fields of which parameter stage each analysis step reads (on a face that
    analyses and on one whose face is not found): the step first_stage names may not come
    after any step that reads the field."""
    from facegen.analysis.pipeline import run_stage, start
    from facegen.analysis.records import STAGES

    reads: set[tuple[str, str, str]] = set()
    step = {"now": None}
    for f in dataclasses.fields(Params):
        cls = type(getattr(Params(), f.name))

        def spy(self, attr, _stage=f.name):
            if step["now"] is not None and not attr.startswith("_"):
                reads.add((step["now"], _stage, attr))
            return object.__getattribute__(self, attr)

        monkeypatch.setattr(cls, "__getattribute__", spy, raising=False)
    for stem in ("hard_0000", "easy_0003", "hard_0004"):
        p = Params()
        step["now"] = "start"
        a = start(facegen.load_image(faces_dir / f"{stem}.png"), p)
        for name in STAGES:
            step["now"] = name
            try:
                a = run_stage(a, name, p)
            except facegen.FeatureNotFoundError as exc:
                a = exc.partial
            except facegen.FaceNotFoundError:
                break
        step["now"] = None
    order = ("start", *STAGES)
    assert reads, "the spy saw nothing"
    for at, stage, fld in reads:
        if stage == "warp" or not hasattr(getattr(Params(), stage), fld):
            continue
        s = first_stage(f"{stage}.{fld}")
        first = 0 if s is None else order.index(s)
        assert first <= order.index(at), f"{stage}.{fld} is read by {at}, first_stage says {s}"


@pytest.mark.slow
def test_pictures_of_a_sweep_and_a_grid(faces_dir, artifacts):
    """The PNGs are the plotly figures rendered by kaleido (Chromium: slow to start)."""
    pytest.importorskip("kaleido")
    r = tune(faces_dir, faces_dir, "eyes.canny_low", range=(20, 120), count=3)
    img = r.plot(artifacts / "tune_curve.png")
    assert img.dtype == np.uint8 and img.ndim == 3 and (img != 255).any()
    # the best value's ring is red, the start value's dashed line grey
    assert ((img[..., 0] > 200) & (img[..., 1] < 60) & (img[..., 2] < 60)).any()
    html = r.to_html(artifacts / "tune_curve.html")
    assert "plotly" in html and "eyes.canny_low" in html
    g = tune(faces_dir, faces_dir, {"eyes.canny_low": [30.0, 90.0],
                                    "eyes.canny_high": [120.0, 200.0]})
    gi = g.plot(artifacts / "tune_grid.png")
    assert gi.shape[0] > 100 and (gi != 255).any()
    assert "heatmap" in g.to_html()


def test_images_in_memory_and_missing_images(faces_dir):
    imgs = {"hard_0000": facegen.load_image(faces_dir / "hard_0000.png")}
    refs = {k: faces_dir / f"{k}.json" for k in ("hard_0000", "hard_0001")}
    r = tune(imgs, refs, "eyes.canny_low", values=[50.0])
    status = r.per_face.set_index("image")["status"]
    assert status["hard_0000"] == "ok" and status["hard_0001"] == "no prediction"
    assert r.table["faces"][0] == 2 and r.table["faces_found"][0] == 1


@pytest.mark.slow
def test_workers_give_the_same_table(faces_dir):
    a = tune(faces_dir, faces_dir, "brows.threshold", values=[0.7, 1.0])
    b = tune(faces_dir, faces_dir, "brows.threshold", values=[0.7, 1.0], workers=2)
    cols = [c for c in a.table.columns if c != "seconds"]
    assert a.table[cols].equals(b.table[cols])


def test_cli_end_to_end_on_three_faces(faces_dir, tmp_path, capsys):
    from facegen.cli import main

    three = tmp_path / "three"
    three.mkdir()
    for stem in ("hard_0000", "hard_0001", "easy_0003"):
        for suffix in (".png", ".json"):
            shutil.copy(faces_dir / f"{stem}{suffix}", three)
    out = tmp_path / "out"
    rc = main(["tune", "--images", str(three), "--refs", str(three), "--param", "eyes.canny_low",
               "--range", "20", "120", "--count", "3", "--mode", "paper",
               "--criterion", "missing_first", "--csv", str(out / "t.csv"),
               "--faces-csv", str(out / "f.csv"), "--html", str(out / "t.html"),
               "--save-params", str(out / "best.json"), "--no-progress"])
    assert rc == 0
    text = capsys.readouterr().out
    assert "best" in text and "eyes.canny_low" in text
    import pandas as pd

    t = pd.read_csv(out / "t.csv")
    assert list(t["eyes.canny_low"]) == [20.0, 70.0, 120.0]
    assert len(pd.read_csv(out / "f.csv")) == 9
    best = Params.from_json(out / "best.json")
    r = tune(three, three, "eyes.canny_low", values=[20.0, 70.0, 120.0], params="paper",
             criterion="missing_first")
    assert best == r.best_params
    assert best.eyes.search_fraction == Params.paper().eyes.search_fraction
    assert (out / "t.html").stat().st_size > 1000     # --plot PNG: test_cli_plot_writes_a_png
    # a grid from the command line, values parsed by type
    rc = main(["tune", "--images", str(three), "--param", "eyes.canny_low", "--values", "30",
               "90", "--param2", "brows.end_y", "--values2", "lowest", "middle",
               "--no-progress", "--csv", str(out / "g.csv")])
    assert rc == 0
    g = pd.read_csv(out / "g.csv")
    assert len(g) == 4 and set(g["brows.end_y"]) == {"lowest", "middle"}


@pytest.mark.slow
def test_cli_plot_writes_a_png(faces_dir, tmp_path):
    """``--plot x.png``: the curves rendered by kaleido (Chromium: slow to start, so apart from
    the end-to-end test above)."""
    pytest.importorskip("kaleido")
    from facegen.cli import main

    out = tmp_path / "t.png"
    rc = main(["tune", "--images", str(faces_dir), "--refs", str(faces_dir), "--param",
               "eyes.canny_low", "--values", "20", "120", "--plot", str(out), "--no-progress"])
    assert rc == 0
    assert out.stat().st_size > 1000
    img = facegen.load_image(out)
    assert img.ndim == 3 and (img != 255).any()


def test_cli_errors_are_one_line(faces_dir, capsys):
    from facegen.cli import main

    rc = main(["tune", "--images", str(faces_dir), "--param", "eyes.canny_lo", "--values", "3"])
    err = capsys.readouterr().err.strip()
    assert rc == 1 and len(err.splitlines()) == 1 and "eyes.canny_lo" in err
    rc = main(["tune", "--images", str(faces_dir), "--param", "eyes.canny_low",
               "--range", "50", "10", "--count", "4"])
    err = capsys.readouterr().err.strip()
    assert rc == 1 and len(err.splitlines()) == 1 and "eyes.canny_low" in err
    rc = main(["tune", "--images", str(faces_dir), "--param", "eyes.canny_low",
               "--values", "30", "--range", "1", "2", "--count", "2"])
    assert rc == 1 and "not both" in capsys.readouterr().err
    assert json.loads(Params().to_json())  # the defaults still serialise


def test_a_zip_of_faces_unpacks_flat_and_tunes(faces_dir, tmp_path):
    import io
    import zipfile

    from facegen.tools.tune import extract_zip

    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for stem in ("hard_0000", "easy_0003"):
            for suffix in (".png", ".json"):
                zf.write(faces_dir / f"{stem}{suffix}", f"set/sub/{stem}{suffix}")
        zf.writestr("../../escape.json", b"{}")
        zf.writestr("__MACOSX/set/._hard_0000.png", b"x")
        zf.writestr("set/.DS_Store", b"x")
    out = tmp_path / "z"
    left = extract_zip(buf.getvalue(), out)
    assert sorted(p.name for p in out.iterdir()) == ["easy_0003.json", "easy_0003.png",
                                                      "escape.json", "hard_0000.json",
                                                      "hard_0000.png"]
    assert len(left) == 2 and not (tmp_path.parent / "escape.json").exists()
    r = tune(out, out, "eyes.canny_low", values=[50.0])
    assert r.table["faces"][0] == 2      # escape.json ({}) is not a usable reference
    assert r.skipped and r.skipped[0][0] == "escape"
    with pytest.raises(InvalidParamsError, match="not a zip"):
        extract_zip(b"PK no zip", tmp_path / "y")


def test_another_criterion_on_the_same_sweep(white_radius_sweeps):
    a = white_radius_sweeps["mean_nme"]
    b = a.with_criterion("missing_first")
    c = white_radius_sweeps["missing_first"]
    assert b.best_index == c.best_index and b.criterion == "missing_first"
    assert list(b.table["score"]) == list(c.table["score"])
    assert a.best_index == a.with_criterion("mean_nme").best_index
    with pytest.raises(InvalidParamsError, match="criterion"):
        a.with_criterion("lowest")


def test_ties_keep_the_start_value():
    from facegen.tools.tune.result import pick_best

    assert pick_best([(2.0,), (1.0,), (1.0,), (3.0,)], [2]) == 2
    assert pick_best([(2.0,), (1.0,), (1.0,), (3.0,)], [0]) == 1
    assert pick_best([(2.0,), (1.0,), (1.0,), (3.0,)], []) == 1
    assert pick_best([(1.0, 5.0), (1.0, 4.0)], [0]) == 1


@pytest.mark.slow
def test_the_same_table_on_a_dask_cluster(faces_dir):
    distributed = pytest.importorskip("distributed")
    a = tune(faces_dir, faces_dir, "brows.threshold", values=[0.7, 1.0])
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  protocol="tcp://", host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        b = tune(faces_dir, faces_dir, "brows.threshold", values=[0.7, 1.0],
                 scheduler=cluster.scheduler_address)
    cols = [c for c in a.table.columns if c != "seconds"]
    assert a.table[cols].equals(b.table[cols])
