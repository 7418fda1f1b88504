"""Input: choose the face (gallery, upload, camera), load saved parameters or points, and pick
one face when the photo holds several."""

import json

import cv2
import logic
import numpy as np
import state
import streamlit as st
import ui

import facegen
from facegen.data import bundled_faces
from facegen.errors import FaceGenError
from facegen.points import FeaturePoints

t0 = ui.page(
    "Input",
    "The method of Sheu, Hsieh & Shou (2014) starts from **one neutral, frontal colour photo** "
    "of a face. Every later page shows one stage of the analysis on the face chosen here, with "
    "its parameters, and the last pages deform it into a new expression. Pick a bundled face, "
    "upload your own, or use the camera; you can also load parameters or points saved from an "
    "earlier session.",
    equations=[("The pipeline, one page per arrow:",
                r"\text{photo}\xrightarrow{\text{Eq. 1-6}}\text{skin}\xrightarrow{\S2.2}"
                r"\text{cleaned}\xrightarrow{\S2.3}\text{face}\xrightarrow{\text{Eq. 7-10}}"
                r"\text{maps}\xrightarrow{\S3.1}\text{points}\xrightarrow{\text{Tab. 1-5}}"
                r"\text{meshes}\xrightarrow{\text{Eq. 11-13}}\text{expression}")],
)


def _load(path) -> np.ndarray:
    """A bundled face: the astronaut (no path) or a file of data_synthetic/."""
    return facegen.default_face() if path is None else facegen.load_image(path)


@st.cache_data(show_spinner=False, max_entries=64)
def _thumb(path: str | None) -> tuple:
    img = _load(path)
    h, w = img.shape[:2]
    tw = min(w, round(h * 0.8))           # every thumbnail 4:5, centre-cropped
    th = min(h, round(tw / 0.8))
    x0, y0 = (w - tw) // 2, (h - th) // 2
    return cv2.resize(img[y0:y0 + th, x0:x0 + tw], (160, 200),
                      interpolation=cv2.INTER_AREA), img.shape


def _truth_points(path) -> FeaturePoints | None:
    if path is None:
        return None
    js = path.with_suffix(".json")
    if not js.exists():
        return None
    try:
        return FeaturePoints.from_json(js)
    except FaceGenError:
        return None


left, right = st.columns([3, 2], gap="large")

with left:
    st.subheader("Bundled faces")
    faces = bundled_faces()
    names = list(faces)
    st.caption(f"{len(names)} face{'s' if len(names) != 1 else ''}: the astronaut "
               "(scikit-image) and the synthetic faces of data_synthetic/, whose true feature "
               "points are known.")
    per_row = 5
    shown = 10
    for start_i in range(0, min(len(names), shown), per_row):
        cols = st.columns(per_row)
        for col, name in zip(cols, names[start_i:start_i + per_row], strict=False):
            with col:
                try:
                    thumb, _ = _thumb(None if faces[name] is None else str(faces[name]))
                except FaceGenError as exc:
                    st.warning(f"{name}: {exc}")
                    continue
                st.image(thumb, caption=name, width="stretch", output_format="JPEG")
                if st.button("Use", key=f"pick.{name}", width="stretch"):
                    path = faces[name]
                    img = _load(path)
                    truth = _truth_points(path)
                    state.set_image(img, name, "gallery")
                    if truth is not None:
                        st.session_state["truth_points"] = truth
                    else:
                        st.session_state.pop("truth_points", None)
                    st.session_state["notice"] = ("success", f"Now analysing {name}.")
                    st.rerun()
    if len(names) > shown:
        c1, c2 = st.columns([3, 1], vertical_alignment="bottom")
        more = c1.selectbox(f"{len(names) - shown} more bundled faces (the hard set has "
                            "lighting, pose and clutter)", names[shown:], key="more_faces")
        if c2.button("Use this face", key="pick_more", width="stretch"):
            path = faces[more]
            state.set_image(facegen.load_image(path), more, "gallery")
            truth = _truth_points(path)
            if truth is not None:
                st.session_state["truth_points"] = truth
            st.session_state["notice"] = ("success", f"Now analysing {more}.")
            st.rerun()
    truth = st.session_state.get("truth_points")
    if truth is not None and st.session_state.get("image_source") == "gallery":
        if st.checkbox("Deform with this synthetic face's true points instead of the detected "
                       "ones", value=st.session_state.get("points_origin") == "synthetic truth",
                       key="use_truth"):
            if st.session_state.get("points_origin") != "synthetic truth":
                st.session_state["points_override"] = truth
                st.session_state["points_origin"] = "synthetic truth"
        elif st.session_state.get("points_origin") == "synthetic truth":
            st.session_state["points_override"] = None
            st.session_state["points_origin"] = ""

with right:
    st.subheader("Your own photo")
    st.caption(f"Photos of up to **{logic.MAX_UPLOAD_PIXELS / 1e6:.0f} megapixels** and "
               f"**{logic.MAX_UPLOAD_BYTES // 2**20} MB** (a phone photo is about 12 MP, "
               "3-8 MB as JPEG); larger ones are refused with a message: downscale them "
               "first. Every page stays quick at any size: the analysis works on a copy "
               "scaled to the face, the deformation on the full photo.")
    up = st.file_uploader(
        f"Upload a photo ({', '.join(logic.ALLOWED_UPLOAD_TYPES)})", key="upload",
        max_upload_size=logic.MAX_UPLOAD_BYTES // 2**20,
        help="A frontal, evenly lit colour photo works best; with several people, pick the "
             "face below once it is loaded.")
    if up is not None:
        data = up.getvalue()
        try:
            logic.check_upload(up.name, len(data))
            img = facegen.load_image(data, max_pixels=logic.MAX_UPLOAD_PIXELS)
            facegen.io.require_color(img)
        except FaceGenError as exc:
            st.error(f"This upload was refused: {exc}")
        else:
            key = logic.image_key(img)
            if st.session_state.get("upload_done") != key:   # apply each upload once
                st.session_state["upload_done"] = key
                state.set_image(img, up.name.rsplit(".", 1)[0], "upload")
                st.session_state["notice"] = ("success", f"Now analysing {up.name}.")
                st.rerun()
            if key == st.session_state["image_key"]:
                st.success(f"Using {up.name} ({img.shape[1]} x {img.shape[0]} px).")

    with st.expander("Take a photo with the camera"):
        shot = st.camera_input("Look straight at the camera, face evenly lit", key="camera")
        if shot is not None:
            try:
                img = facegen.load_image(shot.getvalue())
                facegen.io.require_color(img)
            except FaceGenError as exc:
                st.error(f"The camera picture cannot be used: {exc}")
            else:
                key = logic.image_key(img)
                if st.session_state.get("camera_done") != key:
                    st.session_state["camera_done"] = key
                    state.set_image(img, "camera", "camera")
                    st.rerun()

    st.subheader("Saved parameters or points")
    js = st.file_uploader("Load a parameters JSON (Export page) or a points JSON / 68-point "
                          "list", type=["json"], key="json_upload", max_upload_size=5)
    if js is not None:
        token = (js.name, js.size)
        if st.session_state.get("json_loaded") != token:
            try:
                kind, value = logic.parse_json_upload(js.getvalue().decode("utf-8", "replace"))
            except FaceGenError as exc:
                st.error(f"{js.name} could not be loaded: {exc}")
            else:
                st.session_state["json_loaded"] = token
                if kind == "params":
                    state.set_params(value)
                    st.session_state["notice"] = (
                        "success", f"Loaded the parameters of {js.name}; every page uses them now.")
                else:
                    st.session_state["points_override"] = value
                    st.session_state["points_origin"] = f"file {js.name}"
                    st.session_state["notice"] = (
                        "success", f"Loaded {len(value)} points from {js.name}; the Points and "
                        "Expression pages use them instead of the detected ones.")
                st.rerun()
    if st.session_state.get("points_override") is not None:
        st.info(f"Deforming with points from **{st.session_state['points_origin']}** "
                f"({len(st.session_state['points_override'])} points).")
        if st.button("Use the detected points again"):
            st.session_state["points_override"] = None
            st.session_state["points_origin"] = ""
            st.rerun()
    if st.button("Reset every parameter to the paper's defaults"):
        state.set_params(state.DEFAULT_PARAMS)
        st.session_state["notice"] = ("success", "Every parameter is back at the paper's value.")
        st.rerun()

st.divider()
st.subheader("The photo, and the faces in it")
img = state.image()
o = state.outcome("cleanup")
c1, c2 = st.columns([3, 2], gap="large")
with c1:
    ui.show(img, f"{st.session_state['image_name']} ({img.shape[1]} x {img.shape[0]} px)")
with c2:
    if o.ok("cleanup"):
        cands = logic.face_candidates(o.a.info.get("components", []), img.shape)
        if len(cands) <= 1:
            st.markdown("One skin region large enough to be a face: nothing to choose. "
                        "(The **Face region** page shows the one the method keeps.)")
        else:
            st.markdown(f"**{len(cands)} skin regions** are large enough to be a face. The "
                        "method takes the largest that passes the skin-ratio test; to analyse "
                        "another one, crop the photo to it:")
            cols = st.columns(min(3, len(cands)))
            for i, c in enumerate(cands):
                x0, y0, x1, y1 = logic.crop_box(c["bbox"], img.shape)
                with cols[i % len(cols)]:
                    ui.show(img[y0:y1, x0:x1], f"region {i + 1}: {int(c['area'])} px", side=200)
                    if st.button("Analyse this one", key=f"crop.{i}"):
                        crop = img[y0:y1, x0:x1].copy()
                        state.set_image(crop, f"{st.session_state['image_name']} (face {i + 1})",
                                        "crop")
                        st.rerun()
    else:
        ui.status(o, ["skin", "cleanup"])
        st.caption("When the photo holds several faces, the skin regions to choose from appear "
                   "here once skin segmentation and noise filtering run.")
    with st.expander("Current parameters (JSON)"):
        st.code(json.dumps(state.params().to_dict(), indent=1), language="json")

ui.timings(o, ["skin", "cleanup"], t0)
