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
    # on two rows: on one the chain is ~850 px wide, more than the page's column at 1280 px
    equations=[("The pipeline, one page per arrow:",
                r"\begin{aligned}&\text{photo}\xrightarrow{\text{Eq. 1-6}}\text{skin}"
                r"\xrightarrow{\S2.2}\text{cleaned}\xrightarrow{\S2.3}\text{face}"
                r"\xrightarrow{\text{Eq. 7-10}}\text{maps}\\&\xrightarrow{\S3.1}\text{points}"
                r"\xrightarrow{\text{Tab. 1-5}}\text{meshes}\xrightarrow{\text{Eq. 11-13}}"
                r"\text{expression}\end{aligned}")],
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


def _sources() -> None:
    """The bundled faces, an upload or the camera, and saved parameters or points."""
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
                    # a break after the set's slash, never inside "easy_0003"
                    st.image(thumb, caption=name.replace("/", "/\u200b"), width="stretch",
                             output_format="JPEG")
                    if st.button("Use", key=f"pick.{name}", width="stretch"):
                        path = faces[name]
                        img = _load(path)
                        truth = _truth_points(path)
                        ui.new_photo(img, name, "gallery")
                        if truth is not None:
                            st.session_state["truth_points"] = truth
                        else:
                            st.session_state.pop("truth_points", None)
                        st.rerun()
        if len(names) > shown:
            c1, c2 = st.columns([3, 1], vertical_alignment="bottom")
            more = c1.selectbox(f"{len(names) - shown} more bundled faces (the hard set has "
                                "lighting, pose and clutter)", names[shown:], key="more_faces")
            if c2.button("Use this face", key="pick_more", width="stretch"):
                path = faces[more]
                ui.new_photo(facegen.load_image(path), more, "gallery")
                truth = _truth_points(path)
                if truth is not None:
                    st.session_state["truth_points"] = truth
                else:
                    st.session_state.pop("truth_points", None)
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
            max_upload_size=logic.MAX_UPLOAD_BYTES // 2**20, on_change=ui.stash_upload,
            help="A frontal, evenly lit colour photo works best; with several people, pick the "
                 "face once it is loaded (the chooser then comes first on this page). You can "
                 "go to another page at once: the photo is applied there.")
        ss = st.session_state
        refused = ss.get("upload_error")
        if up is not None and refused and refused[0] == up.name:
            st.error(f"This upload was refused: {refused[1]}")
        elif ss.get("image_source") == "upload" and ss.get("upload_done") == ss["image_key"]:
            h, w = state.image().shape[:2]    # said even when the widget forgot the file
            st.success(f"Using your upload {ss['image_name']} ({w} x {h} px).")
        ss.setdefault("new_photo_params", "keep")
        ss["w_new_photo_params"] = ss["new_photo_params"]
        st.radio("A new photo", list(ui.KEEP_PARAMS), key="w_new_photo_params",
                 format_func=ui.KEEP_PARAMS.get, horizontal=True,
                 on_change=lambda: ss.update(new_photo_params=ss["w_new_photo_params"]),
                 help="What happens to the thresholds you tuned when the next photo comes (a "
                      "bundled face, an upload or the camera): kept, or back to the current "
                      "mode's values. The message after the switch says which was done.")
        kept = ss.get("params_kept")
        if kept:
            st.info(f"The thresholds tuned on the last photo were kept for this one "
                    f"({len(kept)} value{'s' if len(kept) != 1 else ''}: {ui._few(kept)}).")
            if st.button(f"Reset them to the {state.MODES[ss['mode']]} mode's values",
                         key="reset_kept"):
                state.set_params(state.mode_params(ss["mode"]))
                ss["params_kept"] = None
                ss["notice"] = ("success", "The tuned thresholds are back at the "
                                           f"{state.MODES[ss['mode']]} mode's values.")
                st.rerun()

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
                        ui.new_photo(img, "camera", "camera")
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
                            "success",
                            f"Loaded the parameters of {js.name}; every page uses them now.")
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
        mode = st.session_state["mode"]
        if st.button(f"Reset every parameter to the {state.MODES[mode]} mode's values",
                     key="reset_all"):
            state.set_params(state.mode_params(mode))
            st.session_state["notice"] = (
                "success", f"Every parameter is back at the {state.MODES[mode]} mode's value.")
            st.rerun()



def _faces(o) -> None:
    """The photo with its candidate faces: click or drag to choose; the plausible ones
    listed, the rest behind *show every candidate*."""
    st.subheader("The photo, and the faces in it")
    img = state.image()
    ss = st.session_state
    faces = list(getattr(o.a, "faces", []) or [])
    choice = ss.get("face_choice")
    chosen = getattr(o.a, "face_index", None)
    user_box = tuple(choice) if isinstance(choice, tuple) else None
    keep = chosen if isinstance(chosen, int) and chosen >= 0 else None
    plausible, thr = logic.plausible_faces(faces, keep=keep)
    show_all = len(plausible) < len(faces) and st.toggle(
        f"Show every candidate ({len(faces)}, {len(faces) - len(plausible)} more)",
        key="all_faces",
        help="Every region the face search considered: skin-coloured hands, arms, "
             "furniture... Only those scoring at least the threshold are listed otherwise.")
    listed = faces if show_all else plausible
    c1, c2 = st.columns([3, 2], gap="large")
    with c1:
        from streamlit_image_coordinates import streamlit_image_coordinates

        small, whole = state.screen_copy(900)
        shown = logic.draw_face_boxes(small, whole, [f.box for f in listed], chosen=keep,
                                      extra=user_box, indices=[f.index for f in listed])
        drag = streamlit_image_coordinates(ui._Encoded(logic.encode_image(shown, quality=92)),
                                           key="face_drag", width="stretch", click_and_drag=True,
                                           image_format="JPEG", cursor="crosshair")
        st.caption(f"{ss['image_name']} ({img.shape[1]} x {img.shape[0]} px). Numbered boxes: the "
                   "candidate faces, best first (yellow: the one analysed). **Click a box** to "
                   "analyse that face, or **drag a box** around a face the method missed.")
        if drag and drag.get("unix_time") != ss.get("face_drag_done"):
            ss["face_drag_done"] = drag.get("unix_time")
            box = logic.drag_to_box(drag, whole)
            if box is not None:
                state.set_face(box)
                ss["notice"] = ("success", "Analysing the face in the box you drew.")
                st.rerun()
            at = logic.click_to_image({"x": drag["x1"], "y": drag["y1"], "width": drag["width"],
                                       "height": drag["height"]}, whole)
            hit = logic.face_at(listed, at) if at is not None else None
            k = None if hit is None else listed[hit].index
            if k is not None and k != chosen:
                state.set_face(k)
                ss["notice"] = ("success", f"Analysing face {k + 1}.")
                st.rerun()
    with c2:
        if not faces:
            ui.status(o, ["skin", "cleanup"])
            st.markdown("No candidate face was found. Drag a box around the face on the photo, "
                        "or type one below; the **Robust** mode (sidebar) also looks for faces "
                        "with OpenCV's face detector.")
        elif len(listed) == 1 and user_box is None:
            st.markdown("**One plausible face**: nothing to choose. If it is not the face, drag "
                        "a box around the right one on the photo, or type it below.")
        else:
            st.markdown(f"**{len(listed)} {'candidate' if show_all else 'plausible'} faces**, "
                        "best first. Every page analyses the one you pick:")
        if faces:
            seen = thr >= logic.FACE_SCORE_SEEN
            st.caption(
                f"Listed by default: candidates scoring at least **{thr:g}** "
                + ("(a face OpenCV's detector saw; on a skin region as well: 2 and above)"
                   if seen else "(a skin region that passed the paper's face-region test)")
                + f"; {len(faces) - len(plausible)} weaker one"
                + ("s" if len(faces) - len(plausible) != 1 else "")
                + " (hands, clothes, background) behind *Show every candidate*.")
        per_row = 3
        shown_faces = listed[:12] if len(listed) > 1 or user_box is not None else []
        for r0 in range(0, len(shown_faces), per_row):
            cols = st.columns(per_row)
            for col, f in zip(cols, shown_faces[r0:r0 + per_row], strict=False):
                i = f.index
                with col:
                    # a square around the candidate (one height for every thumbnail of a row)
                    cx, cy = (f.box[0] + f.box[2]) / 2, (f.box[1] + f.box[3]) / 2
                    half = 0.65 * max(f.box[2] - f.box[0], f.box[3] - f.box[1], 8)
                    x0, y0, x1, y1 = logic.crop_box((cx - half, cy - half, cx + half, cy + half),
                                                    img.shape, margin=0.0)
                    thumb = cv2.resize(img[y0:y1, x0:x1], (200, 200), interpolation=cv2.INTER_AREA
                                       if max(x1 - x0, y1 - y0) > 200 else cv2.INTER_CUBIC)
                    roll = float(f.detail.get("roll") or 0.0)
                    ui.show(thumb, f"{i + 1}: {f.source} {f.score:.2f}"
                            + (f", tilted {roll:+.0f}°" if abs(roll) >= 1 else ""), side=200)
                    now = chosen == i and user_box is None
                    if st.button("Analysed" if now else "Analyse", key=f"face.{i}",
                                 disabled=now, width="stretch",
                                 type="primary" if now else "secondary"):
                        state.set_face(i)
                        ss["notice"] = ("success", f"Analysing face {i + 1}.")
                        st.rerun()
        turned = float(getattr(getattr(o, "a", None), "angle", 0.0) or 0.0)
        if turned:
            st.caption(f"The face is tilted {turned:+.0f}°: the analysis turns its working copy "
                       "so that the eyes lie level (Robust mode, `work.derotate`); the map pages "
                       "show the turned copy, the points come back on the photo.")
        if user_box is not None:
            st.info(f"Analysing the box you gave: x {user_box[0]:.0f}-{user_box[2]:.0f}, "
                    f"y {user_box[1]:.0f}-{user_box[3]:.0f}.")
            if st.button("Back to the best candidate", key="face_best"):
                state.set_face(None)
                st.rerun()
        with st.expander("Type a face box (full-image pixels)", expanded=False):
            h, w = img.shape[:2]
            d = user_box or (faces[chosen].box if faces and chosen is not None and chosen >= 0
                             else (0.25 * w, 0.2 * h, 0.75 * w, 0.8 * h))
            b = st.columns(4)
            vals = [b[k].number_input(lab, 0.0, float(w if k % 2 == 0 else h),
                                      min(max(0.0, float(d[k])), float(w if k % 2 == 0 else h)),
                                      step=1.0, key=f"face_box.{lab}")
                    for k, lab in enumerate(("x0", "y0", "x1", "y1"))]
            if st.button("Analyse this box", key="face_box_use"):
                if vals[2] - vals[0] < 8 or vals[3] - vals[1] < 8:
                    st.error("The box needs x1 > x0 and y1 > y0 (at least 8 px each way).")
                else:
                    state.set_face(tuple(vals))
                    ss["notice"] = ("success", "Analysing the face in the box you typed.")
                    st.rerun()
        with st.expander("Current parameters (JSON)"):
            st.code(json.dumps(state.params().to_dict(), indent=1), language="json")



o = state.outcome("cleanup")
_plausible, _ = logic.plausible_faces(getattr(o.a, "faces", []) or [])
if len(_plausible) > 1:  # several people: choosing the face comes first
    _faces(o)
    st.divider()
    _sources()
else:
    _sources()
    st.divider()
    _faces(o)

ui.mark_uploads_seen()   # whatever was sent so far, its widget has handed over
ui.timings(o, ["skin", "cleanup"], t0)
