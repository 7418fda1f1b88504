"""facegen.evaluate and `facegen evaluate`: exact numbers on hand-made point sets."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest
from PIL import Image

from facegen.cli import main
from facegen.errors import FaceNotFoundError, InvalidParamsError
from facegen.points import LOCATED_POINTS, FeaturePoints
from facegen.tools import evaluate as ev
from facegen.tools.synthetic import render_face, write_face


@pytest.fixture(scope="module")
def truth() -> FeaturePoints:
    return render_face(1, width=360).points


def _shift(points: FeaturePoints, names, dx, dy) -> FeaturePoints:
    return points.with_points({n: (points[n][0] + dx, points[n][1] + dy) for n in names},
                              source="rule")


def test_identical_sets_score_zero(truth):
    s = ev.score(truth, truth)
    for g in ("brows", "eyes", "nose", "mouth", "face"):
        assert s["groups"][g]["nme"] == 0.0
        assert s["groups"][g]["missing_rate"] == 0.0
    assert s["all"]["n_ref"] == len(LOCATED_POINTS)


def test_hand_made_shift(truth):
    eyes = [n for n in LOCATED_POINTS if n.startswith("eye_")]
    pred = _shift(truth, eyes, 3.0, 4.0)                  # 5 px for every eye point
    pred = pred.without(["brow_r_inner", "brow_l_top"])    # two of the six brow points lost
    d = math.dist(truth["eye_r_outer"], truth["eye_l_outer"])
    s = ev.score(pred, truth)
    assert s["normalizer"] == pytest.approx(d)
    assert s["groups"]["eyes"]["nme"] == pytest.approx(500.0 / d)
    assert s["groups"]["eyes"]["max"] == pytest.approx(500.0 / d)
    assert s["groups"]["brows"]["nme"] == 0.0
    assert s["groups"]["brows"]["missing_rate"] == pytest.approx(100 * 2 / 6)
    assert (s["groups"]["brows"]["n_ref"], s["groups"]["brows"]["n_found"]) == (6, 4)
    assert s["groups"]["mouth"]["nme"] == 0.0
    # overall: 8 eye points at 5 px among the 27 found
    assert s["all"]["nme"] == pytest.approx(8 * 500.0 / d / 27)
    assert s["all"]["missing_rate"] == pytest.approx(100 * 2 / 29)


def test_normalised_by_the_reference_not_the_prediction(truth):
    pred = _shift(truth, ["eye_r_outer"], -10.0, 0.0)
    d = math.dist(truth["eye_r_outer"], truth["eye_l_outer"])
    t = ev.point_table(pred, truth)
    row = t.set_index("name").loc["eye_r_outer"]
    assert row["error_px"] == pytest.approx(10.0)
    assert row["error_pct"] == pytest.approx(1000.0 / d)


def test_corrections_only_when_asked(truth):
    assert set(ev.point_table(truth, truth)["name"]) == set(LOCATED_POINTS)
    with_corr = ev.point_table(truth, truth, include_corrections=True)
    assert len(with_corr) == len(truth)


def test_68_point_reference_skips_estimated_bridge(astronaut_ref68, tmp_path):
    ref = FeaturePoints.from_ibug68(astronaut_ref68)
    assert ref.meta["nose_r_bridge"].source == "estimated"
    # a prediction whose bridge points are far off, the rest exact: the bridge does not count
    pred = _shift(ref, ["nose_r_bridge", "nose_l_bridge"], 40, 0)
    s = ev.score(pred, ref)
    assert s["groups"]["nose"]["n_ref"] == 3 and s["groups"]["nose"]["nme"] == 0.0
    # and missing bridge points are not failures either
    assert ev.score(pred.without(["nose_r_bridge"]), ref)["all"]["missing_rate"] == 0.0
    # the same reference through an iBUG .pts (1-based), a JSON list and {"points68": ...}
    pts = tmp_path / "astro.pts"
    pts.write_text("version: 1\nn_points: 68\n{\n"
                   + "\n".join(f"{x + 1} {y + 1}" for x, y in astronaut_ref68) + "\n}\n")
    lst = tmp_path / "astro_list.json"
    lst.write_text(json.dumps(astronaut_ref68.tolist()))
    obj = tmp_path / "astro_obj.json"
    obj.write_text(json.dumps({"points68": astronaut_ref68.tolist()}))
    for f in (pts, lst, obj):
        assert ev.score(ref, f)["all"]["nme"] == pytest.approx(0.0, abs=1e-9)


def test_reference_without_outer_corners_is_refused(truth):
    with pytest.raises(InvalidParamsError, match="outer eye corner"):
        ev.score(truth, truth.without(["eye_l_outer"]))
    with pytest.raises(InvalidParamsError, match="prediction"):
        ev.score(object(), truth)


def test_empty_prediction_fails_everything(truth):
    s = ev.score(FeaturePoints(), truth)
    assert s["all"]["missing_rate"] == 100.0
    assert math.isnan(s["all"]["nme"])


def test_match_files(tmp_path):
    for name in ("a.png", "a_mask.png", "a.json", "a_params.json", "b.ibug68.json", "b.jpg",
                 "c.points.json", "c.pts", "notes.txt"):
        (tmp_path / name).write_text("x")
    imgs = ev.match_files(tmp_path, "images")
    pts = ev.match_files(tmp_path, "points")
    assert {k: v.name for k, v in imgs.items()} == {"a": "a.png", "b": "b.jpg"}
    assert {k: v.name for k, v in pts.items()} == {"a": "a.json", "b": "b.ibug68.json",
                                                   "c": "c.points.json"}


@pytest.fixture(scope="module")
def small_set(tmp_path_factory):
    d = tmp_path_factory.mktemp("synth")
    faces = [render_face(s, width=300) for s in (0, 1, 2)]
    for f in faces:
        write_face(f, d)
    return d, faces


def test_evaluate_dirs_with_images_records_failures(small_set):
    d, faces = small_set
    calls = []

    def fake_analyze(path, params, partial=False):
        calls.append((path.name, partial))
        name = path.stem
        if name.endswith("0001"):
            raise FaceNotFoundError("no skin", reason="no_skin")
        truth = FeaturePoints.from_json(path.with_suffix(".json"))
        return _shift(truth, ["mouth_top"], 0.0, 6.0)

    table = ev.evaluate_dirs(images=d, refs=d, analyze=fake_analyze)
    assert sorted(calls) == [(f.name + ".png", True) for f in faces]
    assert list(table.columns) == ev.POINT_COLUMNS
    per = table.groupby("image")["found"].mean()
    assert per.loc[faces[1].name] == 0.0 and per.loc[faces[0].name] == 1.0
    assert table[table["image"] == faces[1].name]["status"].iloc[0].startswith(
        "analysis failed: FaceNotFoundError")
    summary = ev.summarize(table)
    assert summary.loc["all", "n_images"] == 3
    assert summary.loc["all", "missing_rate"] == pytest.approx(100 / 3)
    refs = [FeaturePoints.from_json(d / f"{f.name}.json") for f in faces[::2]]   # as written
    ds = [math.dist(r["eye_r_outer"], r["eye_l_outer"]) for r in refs]
    mouth = table[(table["name"] == "mouth_top") & table["found"]]["error_pct"]
    assert sorted(mouth) == pytest.approx(sorted(600.0 / x for x in ds))
    wide = ev.by_image(table)
    assert list(wide.index) == sorted(f.name for f in faces)
    assert wide.loc[faces[1].name, "miss_all"] == 100.0
    assert wide.loc[faces[0].name, "nme_mouth"] == pytest.approx(600.0 / ds[0] / 9)
    assert wide.loc[faces[0].name, "nme_eyes"] == 0.0


def test_evaluate_dirs_with_predictions(small_set, tmp_path):
    d, faces = small_set
    pred = tmp_path / "pred"
    pred.mkdir()
    faces[0].points.to_json(pred / f"{faces[0].name}.points.json")
    (pred / f"{faces[1].name}.json").write_text("{not json")
    table = ev.evaluate_dirs(pred_dir=pred, refs=d)
    status = table.groupby("image")["status"].first()
    assert status.loc[faces[0].name] == "ok"
    assert status.loc[faces[1].name].startswith("unreadable")
    assert status.loc[faces[2].name] == "no prediction"
    with pytest.raises(InvalidParamsError, match="exactly one"):
        ev.evaluate_dirs(refs=d)


def test_real_analyze_on_synthetic_images(small_set):
    """The real pipeline, end to end: it may miss points, but the table is complete."""
    d, faces = small_set
    table = ev.evaluate_dirs(images=d, refs=d)
    assert set(table["image"]) == {f.name for f in faces}
    assert table.groupby("image").size().eq(len(LOCATED_POINTS)).all()
    ok = table[table["found"]]
    assert np.isfinite(ok["error_pct"]).all()


def test_summary_figure_has_the_groups_bars(truth):
    pytest.importorskip("plotly")
    pred = _shift(truth, [n for n in LOCATED_POINTS if n.startswith("mouth")], 2.0, 0.0)
    summary = ev.summarize(ev.point_table(pred, truth))
    fig = ev.summary_figure(summary, title="test")
    nme, missing = fig.data
    assert list(nme.x) == list(summary.index)
    np.testing.assert_allclose(nme.y, summary["nme"].to_numpy())
    assert nme.y[list(nme.x).index("mouth")] > 0 and nme.y[list(nme.x).index("eyes")] == 0
    assert list(missing.y) == [0.0] * len(summary)


@pytest.mark.slow
def test_plot_summary_png_is_the_figure_rendered(truth, tmp_path):
    pytest.importorskip("kaleido")
    pred = _shift(truth, [n for n in LOCATED_POINTS if n.startswith("mouth")], 2.0, 0.0)
    summary = ev.summarize(ev.point_table(pred, truth))
    img = ev.plot_summary(summary, tmp_path / "chart.png", title="test")
    assert img.dtype == np.uint8 and img.ndim == 3
    with Image.open(tmp_path / "chart.png") as im:
        saved = np.asarray(im.convert("RGB"))
    assert np.array_equal(saved, img)
    # plotly's blue bars are drawn (the mouth's NME)
    blue = (np.abs(img.astype(int) - (31, 119, 180)).sum(axis=2) < 30)
    assert blue.sum() > 100


def test_cli_pair_and_dirs(small_set, tmp_path, capsys):
    d, faces = small_set
    ref = d / f"{faces[0].name}.json"
    pred = tmp_path / "pred.json"
    _shift(faces[0].points, ["nose_center"], 0.0, -3.0).to_json(pred)
    assert main(["evaluate", str(pred), str(ref)]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[0].split()[:3] == ["group", "NME", "%"]
    nose = next(line for line in out.splitlines() if line.startswith("nose"))
    dd = math.dist(faces[0].points["eye_r_outer"], faces[0].points["eye_l_outer"])
    assert float(nose.split()[1]) == pytest.approx(300.0 / dd / 5, abs=0.006)

    csv, html, ced = tmp_path / "t.csv", tmp_path / "c.html", tmp_path / "ced.csv"
    assert main(["evaluate", "--pred-dir", str(tmp_path), "--refs", str(d), "--csv", str(csv),
                 "--plot", str(html), "--ced", str(ced), "--quiet"]) == 0
    out = capsys.readouterr()
    t = pd.read_csv(csv)
    assert len(t) == 3 * len(LOCATED_POINTS)
    assert set(t["status"]) == {"no prediction"}       # pred.json matches no face id
    assert "plotly" in html.read_text()
    # no face has a prediction: every face fails, the CED is flat at 0
    assert "FR@10% 100.0 %" in out.out and "AUC@10% 0.000" in out.out
    assert pd.read_csv(ced)["fraction"].max() == 0.0
    assert out.err == ""                                # --quiet: no bar, no per-image lines

    assert main(["evaluate", str(pred)]) == 1
    assert "both" in capsys.readouterr().err
    assert main(["evaluate", "--images", str(d)]) == 1
    assert main(["evaluate"]) == 1


# ---------------------------------------------------------------- FR, AUC, CED per face


def _faces_with_errors(truth, shifts_px):
    """A table of faces, each the truth with every located point shifted by ``shifts_px[i]``
    pixels to the right (None: nothing found)."""
    pairs = []
    for i, dx in enumerate(shifts_px):
        pred = FeaturePoints() if dx is None else _shift(truth, LOCATED_POINTS, dx, 0.0)
        pairs.append((f"f{i}", pred, truth))
    return ev.evaluate_pairs(pairs)


def test_face_errors_fr_and_auc_exact(truth):
    d = math.dist(truth["eye_r_outer"], truth["eye_l_outer"])
    # NMEs of 2 %, 5 %, 12 % and a face that was not found at all
    shifts = [0.02 * d, 0.05 * d, 0.12 * d, None]
    table = _faces_with_errors(truth, shifts)
    e = ev.face_errors(table)
    assert list(e.index) == ["f0", "f1", "f2", "f3"]
    np.testing.assert_allclose(e.iloc[:3], [2.0, 5.0, 12.0])
    assert math.isinf(e.iloc[3])
    # two of four faces over 10 %
    assert ev.failure_rate(e) == pytest.approx(50.0)
    assert ev.failure_rate(e, 4.0) == pytest.approx(75.0)
    # exact step-function area: (10-2) + (10-5) over 4 faces x 10
    assert ev.auc(e) == pytest.approx(13 / 40)
    m = ev.face_metrics(table)
    assert m["faces"] == 4 and m["fr"] == pytest.approx(50.0)
    assert m["auc"] == pytest.approx(0.325)


def test_auc_matches_a_fine_numerical_integral_of_the_ced():
    rng = np.random.default_rng(0)
    e = rng.uniform(0, 14, 37)
    c = ev.ced(e, 10.0, steps=200001)
    # the CED is a right-continuous step function: a fine Riemann sum converges to the AUC
    num = float(np.mean(c["fraction"].to_numpy()))
    assert ev.auc(e) == pytest.approx(num, abs=1e-4)
    assert ev.auc(np.zeros(5)) == 1.0 and ev.auc(np.full(3, 10.0)) == 0.0


def test_ced_values_and_long_table():
    c = ev.ced([1.0, 3.0, np.inf, 3.0], 4.0, steps=5)
    assert c["error_pct"].tolist() == [0, 1, 2, 3, 4]
    assert c["fraction"].tolist() == [0.0, 0.25, 0.25, 0.75, 0.75]
    t = ev.ced_table({"paper": [1.0], "robust": [0.0, 5.0]}, 4.0, steps=5)
    assert set(t["label"]) == {"paper", "robust"} and len(t) == 10
    assert t[t.label == "robust"]["fraction"].tolist() == [0.5] * 5
    with pytest.raises(InvalidParamsError, match="NaN"):
        ev.failure_rate([np.nan])


def test_ced_figure_has_one_curve_per_label():
    pytest.importorskip("plotly")
    fig = ev.ced_figure({"paper": [1.0, 12.0], "robust": [0.5, 2.0]})
    assert [t.name.split(":")[0] for t in fig.data] == ["paper", "robust"]
    assert "AUC@10% 0.450" in fig.data[0].name and "FR@10% 50.0%" in fig.data[0].name


def test_cli_reports_fr_auc_and_writes_the_ced(tmp_path, capsys, truth):
    """Three faces with NMEs of 2, 5 and 20 %: FR@10% 33.3 %, AUC@10% (8 + 5) / 30."""
    d = math.dist(truth["eye_r_outer"], truth["eye_l_outer"])
    refs, preds = tmp_path / "refs", tmp_path / "preds"
    refs.mkdir()
    preds.mkdir()
    for i, nme in enumerate((2.0, 5.0, 20.0)):
        truth.to_json(refs / f"f{i}.json")
        _shift(truth, LOCATED_POINTS, nme / 100 * d, 0.0).to_json(preds / f"f{i}.json")
    ced = tmp_path / "ced.csv"
    assert main(["evaluate", "--pred-dir", str(preds), "--refs", str(refs), "--ced", str(ced),
                 "--ced", str(tmp_path / "ced.html")]) == 0
    out = capsys.readouterr()
    line = next(ln for ln in out.out.splitlines() if ln.startswith("faces 3"))
    assert "FR@10% 33.3 %" in line and f"AUC@10% {13 / 30:.3f}" in line
    assert "median face NME 5.0 %" in line
    c = pd.read_csv(ced)
    assert set(c["label"]) == {"preds"}
    at = c.set_index("error_pct")["fraction"]
    assert at.loc[0.0] == 0.0 and at.loc[10.0] == pytest.approx(2 / 3)
    assert at[at.index >= 5.0].min() == pytest.approx(2 / 3)
    assert "plotly" in (tmp_path / "ced.html").read_text()
    # the per-image lines went to stderr, not among the results
    assert "f0:" in out.err and "f0:" not in out.out
    assert main(["evaluate", "--pred-dir", str(preds), "--refs", str(refs), "--modes",
                 "paper"]) == 1
    assert "--modes needs --images" in capsys.readouterr().err
