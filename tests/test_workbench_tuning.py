"""The Tuning page under Streamlit's AppTest: a sweep on a few synthetic faces shows the curves,
the per-face table and the missing rate with facegen.tune's numbers; the best value goes into
the session; a face opens on its stage page; a zip of faces works; the slider ranges are the
stage pages' own."""

from __future__ import annotations

from pathlib import Path

import pytest

pytest.importorskip("streamlit")
from streamlit.testing.v1 import AppTest

import facegen
from facegen.params import Params

ROOT = Path(__file__).resolve().parent.parent
APP = ROOT / "workbench" / "app.py"
SYN = ROOT / "data_synthetic"

pytestmark = pytest.mark.skipif(not (SYN / "hard").is_dir(), reason="data_synthetic/ is absent")


def open_tuning(**session) -> AppTest:
    at = AppTest.from_file(str(APP), default_timeout=180)
    for k, v in session.items():
        at.session_state[k] = v
    at.switch_page("app_pages/tuning.py")
    at.run()
    assert not at.exception, [e.value for e in at.exception]
    return at


def _sweep(at: AppTest, *, set_name="synthetic hard", n=3, stage="eyes",
           param="eyes.max_height_to_width", count=3) -> AppTest:
    at.radio(key="tune.set").set_value(set_name).run()
    at.number_input(key="tune.n").set_value(n).run()
    at.selectbox(key="tune.stage").set_value(stage).run()
    at.selectbox(key="tune.param").set_value(param).run()
    if count is not None:
        at.slider(key="tune.count").set_value(count).run()
    at.button(key="tune.run").click().run()
    assert not at.exception, [e.value for e in at.exception]
    return at


def test_the_page_opens_and_explains_itself():
    at = open_tuning()
    assert [t.value for t in at.title] == ["Tuning"]
    assert any("NME" in e.label or "equations" in e.label for e in at.expander)
    assert at.info, "no hint before the first sweep"
    # the parameter's range is the one of its slider on the Eyes and brows page (0 .. 255)
    at.selectbox(key="tune.param").set_value("eyes.canny_low").run()
    sl = at.slider(key="tune.range.eyes.canny_low")
    assert (sl.min, sl.max) == (0.0, 255.0)


@pytest.mark.slow
def test_a_sweep_shows_the_curves_table_and_missing_rate_of_tune():
    at = _sweep(open_tuning())
    res = at.session_state["tune.result"]
    r = res["result"]
    assert r.names == ("eyes.max_height_to_width",) and len(r.table) >= 3
    assert Params().eyes.max_height_to_width in list(r.table["eyes.max_height_to_width"])
    faces = {k: v for k, v in res["faces"].items()}
    assert list(faces) == ["hard_0000", "hard_0001", "hard_0002"]
    again = facegen.tune({k: str(v[0]) for k, v in faces.items()},
                         {k: str(v[1]) for k, v in faces.items()}, "eyes.max_height_to_width",
                         values=list(r.table["eyes.max_height_to_width"]),
                         params=at.session_state["params"])
    cols = [c for c in r.table.columns if c != "seconds"]
    assert r.table[cols].equals(again.table[cols])
    assert at.get("plotly_chart"), "no curves"
    metrics = {m.label: m.value for m in at.metric}
    assert metrics["missing rate"] == f"{r.best_row['missing_rate']:.1f} %"
    assert metrics["NME (every point)"] == f"{r.best_row['nme']:.2f} %"
    per_face = [d for d in at.dataframe if "image" in d.value.columns]
    assert per_face and sorted(per_face[0].value["image"]) == list(faces)


@pytest.mark.slow
def test_apply_the_best_value_to_the_session():
    at = _sweep(open_tuning(), param="eyes.max_height_to_width", count=5)
    r = at.session_state["tune.result"]["result"]
    if r.best == Params().eyes.max_height_to_width:
        pytest.skip("the default is already the best on these faces")
    at.button(key="tune.apply").click().run()
    assert not at.exception
    assert at.session_state["params"].eyes.max_height_to_width == r.best
    # the Eyes page's slider shows it (its widget was re-primed from the params)
    at.switch_page("app_pages/eyes.py").run()
    assert not at.exception
    assert at.slider(key="w.eyes.max_height_to_width").value == pytest.approx(r.best)
    assert at.session_state["params"].eyes.max_height_to_width == r.best


def test_a_face_of_the_table_opens_on_the_stage_page():
    at = _sweep(open_tuning(), param="brows.threshold", stage="brows")
    at.selectbox(key="tune.face").set_value("hard_0001").run()
    at.button(key="tune.open").click().run()
    assert not at.exception, [e.value for e in at.exception]
    assert at.session_state["image_name"] == "hard/hard_0001"
    assert [t.value for t in at.title] == ["Eyes and brows"]
    import sys

    sys.path.insert(0, str(ROOT / "workbench"))
    import logic

    shown = facegen.load_image(SYN / "hard" / "hard_0001.png")
    assert at.session_state["image_key"] == logic.image_key(shown)
    truth = at.session_state["truth_points"]
    ref = facegen.read_points(SYN / "hard" / "hard_0001.json")
    assert truth["eye_r_outer"] == ref["eye_r_outer"]


def test_every_stage_offers_its_parameters_with_ranges():
    at = open_tuning()
    for stage in ("skin", "cleanup", "face", "mouth", "nose"):
        at.selectbox(key="tune.stage").set_value(stage).run()
        assert not at.exception, (stage, [e.value for e in at.exception])
        names = at.selectbox(key="tune.param").options
        assert names and all(n.split(" (")[-1].startswith(stage + ".") for n in names), names
    at.selectbox(key="tune.stage").set_value("skin").run()
    at.selectbox(key="tune.param").set_value("skin.cb_range[0]").run()
    sl = at.slider(key="tune.range.skin.cb_range[0]")
    low, high = Params().skin.cb_range
    assert (sl.min, sl.max) == (0.0, high - 1.0)     # the Cb slider's range, below the high end
    at.selectbox(key="tune.param").set_value("skin.cb_range[1]").run()
    sl = at.slider(key="tune.range.skin.cb_range[1]")
    assert (sl.min, sl.max) == (low + 1.0, 255.0)
    at.selectbox(key="tune.param").set_value("skin.use_cbcr").run()
    assert not at.exception
    assert at.button(key="tune.run").disabled is False
