"""The workbench under Streamlit's AppTest: every page opens on the default face without an
exception, and on each page moving a widget changes what the page shows."""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

pytest.importorskip("streamlit")
from streamlit.testing.v1 import AppTest

APP = Path(__file__).resolve().parent.parent / "workbench" / "app.py"
PAGES = ["input", "skin", "cleanup", "face", "eyes", "mouth", "points", "triangles",
         "expression", "export"]
TITLES = {"input": "Input", "skin": "Skin colour segmentation", "cleanup": "Noise filtering",
          "face": "Face region", "eyes": "Eyes and brows", "mouth": "Mouth and nose",
          "points": "Feature points", "triangles": "Triangles", "expression": "Expression",
          "export": "Export"}




def open_page(name: str, **session) -> AppTest:
    at = AppTest.from_file(str(APP), default_timeout=120)
    for k, v in session.items():
        at.session_state[k] = v
    at.switch_page(f"app_pages/{name}.py")
    at.run()
    assert not at.exception, [e.value for e in at.exception]
    return at


def images(at: AppTest) -> list[str]:
    """The media URLs of every image on the page (they change when the pixels change)."""
    return [u for im in at.get("imgs") for u in im.value] + \
        [u for im in at.get("image") for u in im.value]


def captions(at: AppTest) -> list[str]:
    return [c for im in at.get("imgs") for c in im.captions] + \
        [c for im in at.get("image") for c in im.captions]


def side_images(at: AppTest) -> list[str]:
    return [u for im in at.sidebar.get("imgs") for u in im.value] + \
        [u for im in at.sidebar.get("image") for u in im.value]


def main_images(at: AppTest) -> list[str]:
    """Image URLs outside the sidebar."""
    side = set(side_images(at))
    return [u for u in images(at) if u not in side]


@pytest.mark.parametrize("name", PAGES)
def test_every_page_opens_on_the_default_face(name):
    at = open_page(name)
    assert [t.value for t in at.title] == [TITLES[name]]
    # the stage explanation and its timings are on every page
    assert at.markdown, "no explanation"
    assert any("timings" in e.label for e in at.expander)
    # a failed stage is a message, never a traceback
    assert not at.exception
    # the current face is in the sidebar
    assert side_images(at)


def test_session_keys_are_documented_in_state():
    doc = (APP.parent / "state.py").read_text()
    at = open_page("input")
    from facegen.params import Params

    stages = tuple(f"w.{s}." for s in Params().to_dict())
    keys = list(at.session_state.keys())
    at.switch_page("app_pages/expression.py").run()
    keys += list(at.session_state.keys())
    assert {"params", "intensity"} <= {str(k) for k in keys}, keys   # the walk saw the session
    for key in keys:
        k = str(key)
        if k.startswith(stages):       # documented as w.<stage>.<field>
            continue
        if k.startswith(("pick.", "reset.", "crop.", "w.d.", "fix.", "face.", "face_box.",
                         "compare.", "later.")):
            k = k.split(".")[0] + "." if not k.startswith("w.d.") else "w.d."
            assert f"``{k}" in doc, f"session key pattern {k!r} is not documented"
            continue
        assert f"``{k}``" in doc, f"session key {k!r} is not documented in state.py"


# --- Input ------------------------------------------------------------------------------------
def _png_bytes(rgb: np.ndarray) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(rgb).save(buf, format="PNG")
    return buf.getvalue()


def test_input_upload_replaces_the_face(astronaut):
    at = open_page("input")
    before = side_images(at)
    crop = np.ascontiguousarray(astronaut[0:300, 100:400])
    at.file_uploader(key="upload").upload("crop.png", _png_bytes(crop), "image/png").run()
    at.run()
    assert not at.exception
    assert at.session_state["image_name"] == "crop"
    assert side_images(at) != before
    assert any("300 x 300" in c.value for c in at.sidebar.caption) or \
        any("300 x 300" in c for c in captions(at))


def test_input_refuses_a_bad_upload_with_a_message():
    at = open_page("input")
    key = at.session_state["image_key"]
    at.file_uploader(key="upload").upload("notes.txt", b"not an image", "text/plain").run()
    assert not at.exception
    assert any("refused" in e.value and "upload one of" in e.value for e in at.error)
    assert at.session_state["image_key"] == key
    at.file_uploader(key="upload").upload("broken.png", b"\x89PNG\r\n\x1a\nxx", "image/png").run()
    assert not at.exception
    assert any("refused" in e.value for e in at.error)
    assert at.session_state["image_key"] == key


def test_input_loads_a_params_json():
    at = open_page("input")
    text = json.dumps({"skin": {"white_radius": 0.05}, "face": {"aspect_ratio": 1.3}})
    at.file_uploader(key="json_upload").upload("p.json", text.encode(), "application/json").run()
    at.run()
    assert not at.exception
    p = at.session_state["params"]
    assert p.skin.white_radius == 0.05 and p.face.aspect_ratio == 1.3


def test_input_refuses_a_bad_params_json():
    at = open_page("input")
    text = json.dumps({"skin": {"no_such_threshold": 1}})
    at.file_uploader(key="json_upload").upload("p.json", text.encode(), "application/json").run()
    assert not at.exception
    assert any("could not be loaded" in e.value and "no_such_threshold" in e.value
               for e in at.error)


def test_input_loads_a_points_json(astronaut_ref68):
    at = open_page("input")
    text = json.dumps({"points68": astronaut_ref68.tolist()})
    at.file_uploader(key="json_upload").upload("ref.json", text.encode(),
                                               "application/json").run()
    at.run()
    assert not at.exception
    pts = at.session_state["points_override"]
    assert pts is not None and "mouth_r_corner" in pts
    assert at.session_state["points_origin"] == "file ref.json"


# --- the analysis pages -------------------------------------------------------------------------
def _moved(page: str, key: str, value) -> tuple[AppTest, list[str], list[str]]:
    at = open_page(page)
    before = main_images(at)
    at.slider(key=key).set_value(value).run()
    assert not at.exception, [e.value for e in at.exception]
    return at, before, main_images(at)


def _white_share(at: AppTest) -> float:
    """The share of pixels the Skin page's Eq. 3 caption reports ("Eq. 3: not white: 97.1 %
    of pixels")."""
    caps = [c for c in captions(at) if c.startswith("Eq. 3")]
    assert len(caps) == 1, caps
    return float(caps[0].rsplit(": ", 1)[1].split(" %")[0])


def test_skin_white_radius_changes_the_masks():
    at = open_page("skin")
    before, share = main_images(at), _white_share(at)
    at.slider(key="w.skin.white_radius").set_value(0.08).run()
    assert not at.exception, [e.value for e in at.exception]
    after = main_images(at)
    assert at.session_state["params"].skin.white_radius == 0.08
    assert before and after != before
    # the white-filter mask caption reports a smaller share of pixels
    assert _white_share(at) < share


def _rg_figure(at: AppTest) -> dict:
    figs = [json.loads(c.proto.spec) for c in at.get("plotly_chart")]
    figs = [f for f in figs
            if f["layout"].get("xaxis", {}).get("title", {}).get("text") == "r = R / (R+G+B)"]
    assert len(figs) == 1, "no r-g figure on the Skin page"
    return figs[0]


def test_skin_r_g_dots_are_one_picture_sent_again_only_when_the_sample_changes():
    """The r-g plane's 5000 dots are a PNG behind the curves (logic.rg_cloud), not a
    WebGL trace the browser redraws on every rerun; the picture is drawn from the face's own
    pixels (their colours, where their r-g is), and a move of a curve alone (the white
    circle) leaves it as it was, byte for byte."""
    import base64

    import cv2

    at = open_page("skin")
    fig = _rg_figure(at)
    assert not [t for t in fig["data"] if t.get("type") == "scattergl"]
    (img,) = fig["layout"]["images"]
    assert img["source"].startswith("data:image/png;base64,")
    assert img["xref"] == "x" and img["yref"] == "y" and img["layer"] == "below"
    png = base64.b64decode(img["source"].split(",", 1)[1])
    rgba = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_UNCHANGED)
    assert rgba.shape[2] == 4
    drawn = rgba[..., 3] == 255
    assert drawn.sum() > 5000 and (rgba[..., 3] == 0).sum() > drawn.sum() // 4
    # skin colours: red above green above blue for most dots (BGRA here)
    b, g, r = (rgba[..., i][drawn].astype(int) for i in range(3))
    assert np.mean((r > g) & (g > b)) > 0.8
    # the picture spans the dots' r-g: its placement is inside the plane
    assert 0 <= img["x"] < img["x"] + img["sizex"] <= 1.01
    assert 0 <= img["y"] - img["sizey"] < img["y"] <= 1.01
    # a rerun with nothing changed sends the same picture
    at.run()
    assert _rg_figure(at)["layout"]["images"][0]["source"] == img["source"]
    # the picture is drawn once per sample, whoever asks: the same sample (other arrays of
    # the same values) is the same picture, another sample another
    import state

    rng = np.random.default_rng(1)
    r, g = rng.uniform(0.3, 0.5, 50), rng.uniform(0.25, 0.35, 50)
    c = rng.integers(0, 256, (50, 3)).astype(np.uint8)
    first = state.rg_cloud(r, g, c)
    assert state.rg_cloud(r.copy(), g.copy(), c.copy()) is first
    g2 = g.copy()
    g2[7] += 0.01
    assert state.rg_cloud(r, g2, c).png != first.png


@pytest.mark.parametrize("mode", ["paper", "robust"])
def test_skin_cb_range_changes_the_cbcr_mask_and_the_papers_combined_mask(mode):
    at = open_page("skin")
    at.sidebar.button_group(key="w_mode").set_value(mode).run()
    # the robust mode's skin is the paper's rules OR a model fitted to the photo: the Eq. 6
    # mask and the paper's own conjunction follow the slider
    which = ("Skin =", "Eq. 6") if mode == "paper" else ("Eq. 6", "the paper's rules alone")
    share0 = [c for c in captions(at) if c.startswith(which)]
    at.slider(key="w.skin.cb_range").set_value((70.0, 140.0)).run()
    assert not at.exception
    share1 = [c for c in captions(at) if c.startswith(which)]
    assert len(share0) == 2 and len(share1) == 2
    assert share0[0] != share1[0] and share0[1] != share1[1]


def test_cleanup_kernel_changes_the_morphology():
    at, before, after = _moved("cleanup", "w.cleanup.kernel_size", 9)
    assert before and after != before


def test_face_aspect_ratio_sets_the_length_in_the_papers_mode():
    at = open_page("face")
    if not at.metric:
        pytest.skip("the face stage found no face in this build")
    at.radio(key="w.face.length_mode").set_value("ratio").run()
    assert not at.exception

    def metric(label):
        return float([m.value for m in at.metric if m.label == label][0].split()[0])

    w, length0 = metric("Face width w"), metric("Face length L")
    assert length0 == pytest.approx(1.1 * w, abs=1.0)    # L = 1.1 w, the paper's ellipse
    before = main_images(at)
    at.slider(key="w.face.aspect_ratio").set_value(1.4).run()
    assert not at.exception
    assert metric("Face length L") == pytest.approx(1.4 * w, abs=1.0)
    assert main_images(at) != before


def test_eyes_canny_threshold_changes_the_edges():
    at, before, after = _moved("eyes", "w.eyes.canny_low", 5.0)
    assert before and after != before
    at.slider(key="w.eyes.canny_high").set_value(390.0).run()
    assert not at.exception
    assert main_images(at) != after


def test_eyemap_threshold_changes_its_own_picture_and_no_point():
    """Issue 26: the slider the eye search does not read says so, and changes the one picture
    its help names (the EyeMap at or above the threshold), not the maps or the points."""
    import re

    def shown(at):  # caption (numbers blanked) -> image URL
        return {re.sub(r"\d+(\.\d+)?%?", "#", c): u
                for im in at.get("imgs") + at.get("image")
                for c, u in zip(im.captions, im.value, strict=True)}

    at = open_page("eyes")
    def points(at):  # the tables of points (not the timings)
        return [d.value.to_json() for d in at.dataframe if "point" in d.value.columns]

    before, tables = shown(at), points(at)
    assert tables
    assert "EyeMap at or above the threshold" in at.slider(key="w.eyes.eyemap_threshold").help
    at.slider(key="w.eyes.eyemap_threshold").set_value(0.73).run()
    assert not at.exception, [e.value for e in at.exception]
    after = shown(at)
    assert len(before) >= 4 and set(after) == set(before)
    changed = [k for k in before if after[k] != before[k]]
    assert len(changed) == 1 and changed[0].startswith("EyeMap at or above"), changed
    assert any(c.startswith("EyeMap at or above 0.73") for im in at.get("imgs") + at.get("image")
               for c in im.captions)
    assert points(at) == tables                                       # no point moved


def test_mouth_sobel_kernel_changes_the_sobel_map():
    at = open_page("mouth")
    before = main_images(at)
    at.select_slider(key="w.nose.sobel_ksize").set_value(7).run()
    assert not at.exception
    assert at.session_state["params"].nose.sobel_ksize == 7
    assert before and main_images(at) != before


def test_a_late_slider_keeps_early_parameters():
    at = open_page("eyes")
    at.slider(key="w.eyes.canny_low").set_value(20.0).run()
    at.switch_page("app_pages/skin.py").run()
    assert not at.exception
    # the eye value survived the page switch, and the skin page re-primed its own widgets
    assert at.session_state["params"].eyes.canny_low == 20.0
    assert at.slider(key="w.skin.white_radius").value == 0.02
    at.switch_page("app_pages/eyes.py").run()
    assert at.slider(key="w.eyes.canny_low").value == 20.0


def test_reset_button_restores_the_paper_defaults():
    at = open_page("face")
    at.slider(key="w.face.aspect_ratio").set_value(1.4).run()
    at.button(key="reset.face").click().run()
    assert not at.exception
    assert at.session_state["params"].face.aspect_ratio == 1.1
    assert at.slider(key="w.face.aspect_ratio").value == 1.1


def _points_spec(at: AppTest) -> str:
    charts = at.get("plotly_chart")
    assert charts, "no plotly figure on the Points page"
    return charts[0].proto.spec


def test_points_reset_returns_to_the_detected_points(astronaut):
    at = open_page("points")
    pts = at.session_state["points_override"]
    assert pts is None
    from facegen.points import FeaturePoints

    if not at.get("plotly_chart"):
        pytest.skip("no points detected in this build")
    detected_spec = _points_spec(at)
    moved = FeaturePoints({"mouth_r_corner": (100.0, 200.0), "mouth_l_corner": (300.0, 210.0)},
                          default_source="manual")
    at.session_state["points_override"] = moved
    at.session_state["points_origin"] = "edited by hand"
    at.run()
    assert not at.exception
    assert _points_spec(at) != detected_spec
    at.button(key="fix.points.reset").click().run()
    at.run()
    assert not at.exception
    assert at.session_state["points_override"] is None
    assert _points_spec(at) == detected_spec
    at.button(key="fix.points.undo").click().run()   # the reset itself can be undone
    assert at.session_state["points_origin"] == "edited by hand"


def test_triangles_zoom_toggle_changes_the_view():
    at = open_with_truth("triangles")
    before = main_images(at)
    at.toggle(key="tri_zoom").set_value(False).run()
    assert not at.exception
    assert before and main_images(at) != before


# --- Expression and Export -------------------------------------------------------------------
SYNTHETIC = "easy/easy_0003"


def open_with_truth(page: str) -> AppTest:
    """Choose a synthetic face on the Input page and deform with its true points."""
    at = open_page("input")
    try:
        at.button(key=f"pick.{SYNTHETIC}").click().run()
    except KeyError:
        pytest.skip(f"data_synthetic/{SYNTHETIC} is not in this checkout")
    at.checkbox(key="use_truth").check().run()
    assert at.session_state["points_origin"] == "synthetic truth"
    at.switch_page(f"app_pages/{page}.py").run()
    assert not at.exception, [e.value for e in at.exception]
    return at


def changed_pixels(at: AppTest) -> list[str]:
    return [m.value for m in at.metric if m.label == "Pixels changed"]


def test_expression_intensity_changes_the_result_and_reset_restores_it():
    at = open_with_truth("expression")
    assert at.selectbox(key="w.expression").value == "happy"
    # the page opens on the preset at intensity 1: a visible change, said so in one line
    assert at.slider(key="w.intensity").value == 1.0
    assert changed_pixels(at) not in (["0"], [])
    one = main_images(at)
    assert any(c.value.startswith("Applied: happy at intensity 1.00") for c in at.caption)
    assert not any("identical to the original" in s.value for s in at.success)
    at.slider(key="w.intensity").set_value(0.0).run()
    assert not at.exception
    assert changed_pixels(at) == ["0"]          # intensity 0: the photo itself
    zero = main_images(at)
    assert zero != one
    # the summary agrees with what was applied: nothing, never "applied 100 %" beside it
    assert any(c.value.startswith("Nothing to apply") for c in at.caption)
    assert not any("applied 100" in c.value for c in at.caption)
    at.slider(key="w.intensity").set_value(1.0).run()
    assert main_images(at) != zero
    at.selectbox(key="w.expression").set_value("sad").run()
    sad = main_images(at)
    assert sad != zero
    at.button(key="expr_reset").click().run()
    assert not at.exception
    assert at.session_state["intensity"] == 0.0
    assert at.slider(key="w.intensity").value == 0.0
    assert changed_pixels(at) == ["0"]
    assert any("identical to the original" in s.value for s in at.success)


def test_a_new_photo_keeps_the_chosen_expression():
    at = open_with_truth("expression")
    at.selectbox(key="w.expression").set_value("sad").run()
    at.slider(key="w.intensity").set_value(0.7).run()
    at.switch_page("app_pages/input.py").run()
    at.button(key="pick.astronaut").click().run()
    assert not at.exception
    assert at.session_state["image_name"] == "astronaut"
    at.switch_page("app_pages/expression.py").run()
    assert not at.exception
    assert at.selectbox(key="w.expression").value == "sad"
    assert at.slider(key="w.intensity").value == 0.7
    assert changed_pixels(at) not in (["0"], [])


def test_expression_point_slider_moves_the_mouth():
    at = open_with_truth("expression")
    at.slider(key="w.d.mouth_r_corner.y").set_value(-4).run()
    assert not at.exception
    assert at.session_state["displacements"] == {"mouth_r_corner": (0, -4)}
    assert changed_pixels(at) not in (["0"], [])
    at.button(key="expr_reset").click().run()
    assert at.session_state["displacements"] == {}
    assert at.slider(key="w.d.mouth_r_corner.y").value == 0
    assert changed_pixels(at) == ["0"]


def test_expression_gif_is_an_animation():
    import imageio.v3 as iio

    at = open_with_truth("expression")
    at.button(key="make_gif").click().run()
    assert not at.exception
    gif = at.session_state["gif"]
    frames = iio.imread(gif, index=None, extension=".gif")
    assert frames.shape[0] == 16  # 9 frames forth, 7 back
    assert not np.array_equal(frames[0], frames[8])


def test_triangles_follow_the_expression():
    at = open_with_truth("triangles")
    moved = main_images(at)          # the session starts at intensity 1: triangles moved
    assert at.dataframe
    assert at.dataframe[0].value["moved"].sum() > 0
    at.session_state["intensity"] = 0.0
    at.run()
    assert not at.exception
    assert main_images(at) != moved
    assert at.dataframe[0].value["moved"].sum() == 0


def _slider_exists(at: AppTest, key: str) -> bool:
    try:
        at.slider(key=key)
    except KeyError:
        return False
    return True


def test_export_offers_every_file():
    at = open_page("export")
    labels = [b.label for b in at.get("download_button")]
    assert any("Parameters" in s for s in labels)
    assert any("Expression" in s for s in labels)
    at.toggle(key="export_zip").set_value(True).run()
    assert not at.exception
    labels2 = [b.label for b in at.get("download_button")]
    assert any(s.startswith("Every map") for s in labels2)
    assert len(labels2) == len(labels) + 1


# --- failures are messages, and later pages show what they can ----------------------------------
def test_a_photo_without_skin_gives_messages_on_every_page():
    at = open_page("input")
    blue = np.zeros((120, 160, 3), np.uint8)
    blue[..., 2] = 200
    blue[..., 1] = 40
    at.file_uploader(key="upload").upload("sky.png", _png_bytes(blue), "image/png").run()
    at.run()
    assert at.session_state["image_name"] == "sky"
    for page in PAGES[1:]:
        at.switch_page(f"app_pages/{page}.py").run()
        assert not at.exception, (page, [e.value for e in at.exception])
        shown = [w.value for w in at.warning] + [i.value for i in at.info] + \
            [e.value for e in at.error]
        if page in ("skin", "export"):
            continue  # the skin masks are simply empty; export offers the parameters
        assert shown, f"{page}: no message about the missing face"


def test_a_grayscale_image_from_the_environment_falls_back_to_the_astronaut(tmp_path,
                                                                            monkeypatch):
    gray = np.repeat(np.arange(64, dtype=np.uint8).reshape(8, 8)[..., None], 3, axis=2)
    path = tmp_path / "gray.png"
    Image.fromarray(gray).save(path)
    monkeypatch.setenv("FACEGEN_IMAGE", str(path))
    at = open_page("skin")
    assert at.session_state["image_name"] == "astronaut"
    assert any("FACEGEN_IMAGE" in e.value and "grayscale" in e.value for e in at.error)


def _pair() -> np.ndarray:
    from facegen.data import bundled_faces

    faces = bundled_faces()
    if SYNTHETIC not in faces:
        pytest.skip("no synthetic faces in this checkout")
    import facegen

    one = facegen.load_image(faces[SYNTHETIC])
    return np.concatenate([one, one[:, ::-1]], axis=1)


def _table_x(at: AppTest, name: str) -> float:
    for df in at.dataframe:
        t = df.value
        if "name" in t and "x" in t:
            return float(t.loc[t["name"] == name, "x"].iloc[0])
    raise AssertionError("no points table")


@pytest.mark.slow
def test_picking_the_second_of_two_faces_moves_every_page_to_it():
    two = _pair()
    w = two.shape[1]
    at = open_page("input")
    at.file_uploader(key="upload").upload("pair.png", _png_bytes(two), "image/png").run()
    at.run()
    assert not at.exception
    picks = [b for b in at.button if b.key and b.key.startswith("face.")]
    if len(picks) < 2:
        pytest.skip("find_faces of this build does not separate the two faces")
    at.switch_page("app_pages/points.py").run()
    x_best = _table_x(at, "mouth_r_corner")
    at.switch_page("app_pages/input.py").run()
    other = 1 if x_best < w / 2 else 0
    at.button(key=f"face.{other}").click().run()
    at.run()
    assert not at.exception
    assert at.session_state["face_choice"] == other
    assert any(f"face {other + 1}" in c.value for c in at.sidebar.caption)
    for page in ("skin", "face", "eyes", "points"):
        at.switch_page(f"app_pages/{page}.py").run()
        assert not at.exception, (page, [e.value for e in at.exception])
    x_other = _table_x(at, "mouth_r_corner")
    assert (x_other < w / 2) != (x_best < w / 2)   # the points are on the other face now
    # a drawn box (a drag on the photo) analyses that box; a typed one too
    at.switch_page("app_pages/input.py").run()
    at.session_state["face_drag"] = {"x1": 0, "y1": 0, "x2": 450, "y2": 280, "width": 900,
                                     "height": 562, "unix_time": 5}
    at.run()
    assert not at.exception
    box = at.session_state["face_choice"]
    assert isinstance(box, tuple) and len(box) == 4 and box[0] == 0 and box[2] > 500
    at.button(key="face_best").click().run()
    assert at.session_state["face_choice"] is None


def test_clicking_a_candidate_box_on_the_photo_picks_it():
    two = _pair()
    at = open_page("input")
    at.file_uploader(key="upload").upload("pair.png", _png_bytes(two), "image/png").run()
    at.run()
    if len([b for b in at.button if b.key and b.key.startswith("face.")]) < 2:
        pytest.skip("find_faces of this build does not separate the two faces")
    import facegen

    faces = facegen.find_faces(two, at.session_state["params"])
    k = len(faces) - 1 if len(faces) > 1 else 0
    x0, y0, x1, y1 = faces[k].box
    h, w = two.shape[:2]
    cx, cy = (x0 + x1) / 2 * 900 / w, (y0 + y1) / 2 * 900 / w   # the photo drawn 900 wide
    at.session_state["face_drag"] = {"x1": cx, "y1": cy, "x2": cx, "y2": cy, "width": 900,
                                     "height": round(h * 900 / w), "unix_time": 9}
    at.run()
    assert not at.exception
    assert at.session_state["face_choice"] == k


def test_the_mode_switch_sets_every_parameter_and_the_reset_follows_it():
    import facegen

    at = open_page("face")
    at.slider(key="w.face.margin").set_value(0.3).run()
    for mode in ("paper", "robust", "classic"):
        at.sidebar.button_group(key="w_mode").set_value(mode).run()
        assert not at.exception, (mode, [e.value for e in at.exception])
        want = facegen.params_for_mode(mode)
        p = at.session_state["params"]
        assert at.session_state["mode"] == mode
        assert p.replace(warp=want.warp) == want          # every parameter but the warp's
        assert at.radio(key="w.face.length_mode").value == want.face.length_mode
    at.sidebar.button_group(key="w_mode").set_value("paper").run()
    at.slider(key="w.face.margin").set_value(0.3).run()
    at.button(key="reset.face").click().run()
    assert at.session_state["params"].face == facegen.Params.paper().face


@pytest.mark.parametrize("page", ["skin", "cleanup", "face", "eyes", "mouth", "points"])
def test_compare_with_the_paper_shows_the_same_map_twice(page):
    at = open_page(page)
    before = main_images(at)
    at.toggle(key=f"compare.{page}").set_value(True).run()
    assert not at.exception, [e.value for e in at.exception]
    caps = captions(at)
    assert any(c.startswith("Yours (") for c in caps) or any(
        "nothing to show" in i.value for i in at.info)
    assert any(c.startswith("Paper mode:") for c in caps) or any(
        "Paper mode" in i.value for i in at.info)
    assert len(main_images(at)) > len(before) or at.info


# --- configuration and sessions --------------------------------------------------------------
def test_streamlit_settings_are_the_same_for_every_way_of_starting_the_workbench(monkeypatch):
    """.streamlit/config.toml (read by `make workbench` and workbench/browser.py, which run
    from the repository root) and the flags of `facegen workbench` (which may run anywhere)
    say the same: no Deploy button, an upload limit that holds a 40 MP photo, no usage
    statistics."""
    import argparse
    import sys
    import tomllib

    sys.path.insert(0, str(APP.parent))
    import logic

    from facegen.commands import workbench as command
    from facegen.io import DEFAULT_MAX_PIXELS

    cfg = tomllib.loads((APP.parent.parent / ".streamlit" / "config.toml").read_text())
    assert cfg["client"]["toolbarMode"] == "minimal"
    assert cfg["browser"]["gatherUsageStats"] is False
    assert cfg["server"]["maxUploadSize"] * 2**20 == logic.MAX_UPLOAD_BYTES
    assert logic.MAX_UPLOAD_PIXELS == DEFAULT_MAX_PIXELS
    # a 40 MP photo as a high-quality JPEG (about 0.5-0.75 bytes per pixel) fits
    assert logic.MAX_UPLOAD_BYTES > 0.75 * DEFAULT_MAX_PIXELS

    seen = {}

    def serve(cmd, env=None):
        seen["cmd"] = cmd
        return 0

    monkeypatch.setattr(command, "serve", serve)
    assert command.run(argparse.Namespace(image=None, port=8599, host=None, cache_mb=None)) == 0
    cmd = seen["cmd"]
    flags = {a: cmd[i + 1] for i, a in enumerate(cmd[:-1]) if a.startswith("--")}
    for section, values in cfg.items():
        for key, value in values.items():
            want = str(value).lower() if isinstance(value, bool) else str(value)
            assert flags.get(f"--{section}.{key}") == want, (section, key, flags)
    # the browser harness leaves these settings to the config file
    harness = (APP.parent / "browser.py").read_text()
    assert "toolbarMode" not in harness and "maxUploadSize" not in harness


@pytest.mark.slow
def test_two_sessions_never_see_each_others_photo_points_or_parameters(astronaut):
    a = open_page("input")
    b = open_page("input")
    crop = np.ascontiguousarray(astronaut[0:300, 100:400])
    a.file_uploader(key="upload").upload("mine.png", _png_bytes(crop), "image/png").run()
    a.run()
    assert a.session_state["image_name"] == "mine"
    a.switch_page("app_pages/skin.py").run()
    a.slider(key="w.skin.white_radius").set_value(0.08).run()
    from facegen.points import FeaturePoints

    a.session_state["points_override"] = FeaturePoints({"mouth_r_corner": (10.0, 20.0)})
    a.session_state["points_origin"] = "file mine.json"
    a.run()
    b.switch_page("app_pages/skin.py").run()
    assert not b.exception
    assert b.session_state["image_name"] == "astronaut"
    assert b.session_state["image_key"] != a.session_state["image_key"]
    assert b.session_state["params"].skin.white_radius != 0.08
    assert b.slider(key="w.skin.white_radius").value != 0.08
    assert b.session_state["points_override"] is None
    h, w = astronaut.shape[:2]
    assert any(f"{w} x {h}" in c.value for c in b.sidebar.caption)
    assert any("300 x 300" in c.value for c in a.sidebar.caption)
    # many photos in other sessions push a's out of the shared store: a keeps its own
    other = open_page("input")
    rng = np.random.default_rng(0)
    for i in range(14):
        noise = rng.integers(0, 255, (40, 40, 3), dtype=np.uint8)
        other.file_uploader(key="upload").upload(f"n{i}.png", _png_bytes(noise),
                                                 "image/png").run()
    a.run()
    assert not a.exception
    assert a.session_state["image_name"] == "mine"
    assert any("300 x 300" in c.value for c in a.sidebar.caption)


# --- placing points by hand --------------------------------------------------------------------
def _click(at: AppTest, page: str, x: float, y: float, stamp: int) -> None:
    """What streamlit_image_coordinates sends for a click at CSS pixel (x, y) of the picture
    drawn 900 px wide (AppTest cannot click a component; it can set its value)."""
    at.session_state[f"fix.{page}.click"] = {"x": x, "y": y, "width": 900, "height": 900,
                                             "unix_time": stamp}
    at.run()
    assert not at.exception, [e.value for e in at.exception]


def test_a_click_places_the_chosen_point_and_it_stays_when_a_threshold_moves():
    at = open_page("points")
    at.selectbox(key="fix.points.point").set_value("mouth_r_corner").run()
    at.button_group(key="fix.points.zoom").set_value("4x").run()
    assert not at.exception
    import facegen

    detected = facegen.analyze(facegen.default_face(), at.session_state["params"],
                               partial=True).points["mouth_r_corner"]
    _click(at, "points", 450, 450, 1)
    manual = at.session_state["manual_points"]
    assert list(manual) == ["mouth_r_corner"]
    x, y = manual["mouth_r_corner"]
    # clicked at the centre of a 4x zoom around the point: it stays within a pixel
    assert abs(x - detected[0]) < 1.0 and abs(y - detected[1]) < 1.0
    assert any("placed by hand" in c.value for c in at.caption)
    # a threshold moved on another page: the hand-placed point stays where it was put
    at.switch_page("app_pages/eyes.py").run()
    at.slider(key="w.eyes.canny_low").set_value(30.0).run()
    assert not at.exception
    at.switch_page("app_pages/points.py").run()
    assert at.session_state["manual_points"] == {"mouth_r_corner": (x, y)}
    # a second click elsewhere, then undo brings the first back; the repeated value of the
    # component (the same time stamp) is not applied twice
    _click(at, "points", 0, 0, 2)
    second = at.session_state["manual_points"]["mouth_r_corner"]
    # the top-left corner of the 4x view: up and left of the point by an eighth of the
    # face view's box
    assert second[0] < x - 5 and second[1] < y - 5
    at.run()
    assert len(at.session_state["manual_undo"]) == 2
    at.button(key="fix.points.undo").click().run()
    assert at.session_state["manual_points"] == {"mouth_r_corner": (x, y)}
    at.button(key="fix.points.reset").click().run()
    assert at.session_state["manual_points"] == {}
    assert not at.exception


def test_hand_placed_points_are_marked_manual_in_the_table_the_trace_and_the_export():
    at = open_page("points")
    at.selectbox(key="fix.points.point").set_value("mouth_l_corner").run()
    _click(at, "points", 300, 600, 7)
    (name, xy), = at.session_state["manual_points"].items()
    assert name == "mouth_l_corner"
    rows = [r for df in at.dataframe for r in df.value.to_dict("records")
            if r.get("point") == name]
    assert any(r.get("rule") == "by hand" and r.get("x, y") == f"{xy[0]:.1f}, {xy[1]:.1f}"
               for r in rows), rows
    at.switch_page("app_pages/eyes.py").run()   # the trace of another page says so too
    at.switch_page("app_pages/mouth.py").run()
    assert not at.exception
    rows = [r for df in at.dataframe for r in df.value.to_dict("records")
            if r.get("point") == name]
    assert any(r.get("source") == "manual" for r in rows)
    assert any(r.get("rule") == "by hand" for r in rows)
    at.switch_page("app_pages/export.py").run()
    assert not at.exception
    assert any(c.value.endswith("1 placed by hand (source *manual* in the files).")
               for c in at.caption)


def test_a_click_on_the_eyes_page_places_an_eye_point_and_the_choice_survives_pages():
    at = open_page("eyes")
    at.selectbox(key="fix.eyes.point").set_value("eye_r_outer").run()
    _click(at, "eyes", 10, 10, 3)
    assert "eye_r_outer" in at.session_state["manual_points"]
    at.switch_page("app_pages/points.py").run()
    assert not at.exception
    at.switch_page("app_pages/eyes.py").run()
    assert at.selectbox(key="fix.eyes.point").value == "eye_r_outer"


@pytest.mark.slow
def test_a_tilted_face_is_turned_upright_and_every_page_runs():
    import cv2

    from facegen.tools.synthetic import render_face

    f = render_face(9, width=600, height=600)
    m = cv2.getRotationMatrix2D((299.5, 299.5), -20.0, 1.0)
    tilted = cv2.warpAffine(f.image, m, (600, 600), borderMode=cv2.BORDER_REPLICATE)
    at = open_page("input")
    at.file_uploader(key="upload").upload("tilted.png", _png_bytes(tilted), "image/png").run()
    at.run()
    assert not at.exception
    # one plausible face: no chooser, but the caption says how far it is turned (about +20)
    assert any("tilted +2" in c.value and "turns its working copy" in c.value
               for c in at.caption), [c.value for c in at.caption]
    for page in ("skin", "face", "eyes", "mouth", "points", "expression"):
        at.switch_page(f"app_pages/{page}.py").run()
        assert not at.exception, (page, [e.value for e in at.exception])


# --- a slider move reruns its page's fragment, not the whole app -------------------------------
_FRAGMENT_APP = """
import sys
sys.path.insert(0, {folder!r})
import streamlit as st
import ui

ss = st.session_state
ss["outside_runs"] = ss.get("outside_runs", 0) + 1
ui.header("A page", "Its explanation.")


@ui.fragment
def body():
    ss["body_runs"] = ss.get("body_runs", 0) + 1
    v = st.slider("v", 0, 10, key="v")
    st.markdown(f"value {{v}}")
    if st.button("Say", key="say"):
        ss["notice"] = ("info", "said by the fragment")


body()
"""


_PLAIN_FRAGMENT = """
import streamlit as st

st.session_state["outside"] = st.session_state.get("outside", 0) + 1


@st.fragment
def body():
    st.slider("v", 0, 10, key="v")


body()
"""


def _require_fragment_reruns() -> None:
    """Skip when this Streamlit's AppTest reruns the whole script on a widget inside a plain
    ``st.fragment`` (a browser reruns the fragment alone; AppTest 1.69 does too, older ones
    may not): then the checks below of what a fragment's run leaves out cannot be made."""
    at = AppTest.from_string(_PLAIN_FRAGMENT, default_timeout=30)
    at.run()
    at.slider(key="v").set_value(2).run()
    if at.session_state["outside"] != 1:
        pytest.skip("this Streamlit's AppTest reruns the whole script for a widget in a "
                    "fragment")


def test_a_fragment_reruns_alone_and_the_whole_page_when_it_changes_the_header():
    """``ui.fragment``: a widget inside it reruns the body alone (the header, the sidebar and
    the navigation are not run again); a body that changes what the header shows (here a
    notice) reruns the whole page, which shows it at once."""
    _require_fragment_reruns()
    at = AppTest.from_string(_FRAGMENT_APP.format(folder=str(APP.parent)), default_timeout=60)
    at.run()
    assert not at.exception, [e.value for e in at.exception]
    assert (at.session_state["outside_runs"], at.session_state["body_runs"]) == (1, 1)
    at.slider(key="v").set_value(3).run()
    assert not at.exception, [e.value for e in at.exception]
    assert (at.session_state["outside_runs"], at.session_state["body_runs"]) == (1, 2)
    assert any(m.value == "value 3" for m in at.markdown)
    assert at.title[0].value == "A page"            # kept from the whole run
    at.button(key="say").click().run()
    assert not at.exception, [e.value for e in at.exception]
    assert at.session_state["outside_runs"] == 2    # the notice made the whole page run
    assert any(i.value == "said by the fragment" for i in at.info)
    assert at.session_state["notice"] is None       # shown, and so forgotten


@pytest.mark.parametrize(("page", "key", "value"), [
    ("skin", "w.skin.white_radius", 0.08), ("cleanup", "w.cleanup.min_area_fraction", 0.01),
    ("face", "w.face.min_skin_ratio", 0.2), ("eyes", "w.eyes.canny_low", 20.0),
    ("mouth", "w.mouth.eta_factor", 0.9), ("expression", "w.intensity", 0.5)])
def test_a_stage_slider_reruns_its_page_alone_and_the_session_is_kept(page, key, value,
                                                                      monkeypatch):
    """The stage pages and the Expression page are fragments below their header: a slider
    move runs the page's body only (not the header: the sidebar, the title), its equations
    are drawn again with the new value, and the session kept for a reload has the new value
    (app.py keeps it at the end of a whole run; a fragment's run keeps it itself)."""
    import sys

    _require_fragment_reruns()
    sys.path.insert(0, str(APP.parent))
    import state
    import ui

    at = open_page(page)
    headers = []
    real = ui.header
    monkeypatch.setattr(ui, "header", lambda *a, **k: headers.append(a) or real(*a, **k))
    assert at.slider(key=key).value != value
    at.slider(key=key).set_value(value).run()
    assert not at.exception, [e.value for e in at.exception]
    assert at.slider(key=key).value == value
    assert not headers, "the whole page ran again"
    ss = at.session_state
    kept = state.pictures().get(("session", ss["session_key"]))
    if page == "expression":
        assert ss["intensity"] == value and kept["intensity"] == value
    else:
        stage, name = key.split(".")[1:]
        assert getattr(getattr(ss["params"], stage), name) == value
        assert kept["params"] == ss["params"]
    if page == "skin":   # Eq. 3 shows the new radius
        assert any("0.08^2" in e.value for e in at.latex)
    # a page switch is a whole run again
    at.switch_page("app_pages/input.py").run()
    assert headers
