"""The Transfer section of the Expression page: an organ's triangles drawn at another place,
as the paper's Conclusions describe (``facegen.transfer``); the target is picked by a click.

Called with one line from ``app_pages/expression.py``; draws nothing and computes nothing
until its toggle is on, so that the Expression page's sliders stay fast.
"""

from __future__ import annotations

import logic
import numpy as np
import state
import streamlit as st
import ui

from facegen import draw
from facegen.errors import FaceGenError

_PLACES = {"click": "where I click", "forehead": "the forehead", "mouth": "the mouth",
           "eye_r": "the right eye", "eye_l": "the left eye", "brow_r": "the right brow",
           "brow_l": "the left brow"}
_ORGANS = {"eye_r": "right eye", "eye_l": "left eye", "brow_r": "right brow",
           "brow_l": "left brow", "mouth": "mouth"}


def _outline(rgb: np.ndarray, view: logic.View, xy: np.ndarray, tri: np.ndarray,
             color: tuple[int, int, int]) -> np.ndarray:
    """The triangles ``tri`` of the points ``xy`` (full-image coordinates) over a view."""
    return draw.draw_triangles(rgb, view.to_view(xy)[np.asarray(tri)], color)


def section(img: np.ndarray, pts, result) -> None:
    """Draw the Transfer section: organ, place (a named one or a click), scale, the result.

    Parameters
    ----------
    img : the photo; pts : its FeaturePoints; result : the page's GenerateResult or None
        (the transfer is drawn over it when "over the expression" is ticked).
    """
    ss = st.session_state
    st.markdown("**Transfer an organ to another place** (the paper's Conclusions)")
    if not st.toggle("Transfer an organ", value=False, key="tr_on",
                     help="The paper's section 4: an eye drawn on the forehead or on the "
                          "mouth, by changing the original image coordinates of the eye's "
                          "two triangles."):
        return
    import facegen
    from facegen.deformation.transfer import ORGAN_KEYS

    st.caption("Each target triangle ABC takes its colours from the organ's own triangle "
               "A'B'C' in the photo: P = A + t AB + s AC is sampled at A' + t A'B' + s A'C' "
               "with the same kernel (Eq. 12-13), no displacement to compute. Pixels outside "
               "the target triangles keep their value.")
    c1, c2, c3, c4 = st.columns([1, 1.3, 1, 1])
    organ = c1.selectbox("Organ", list(_ORGANS), key="tr_organ",
                         format_func=lambda k: _ORGANS[k])
    place = c2.selectbox("To", list(_PLACES), index=1, key="tr_place",
                         format_func=lambda k: _PLACES[k])
    scale = c3.slider("Scale", 0.3, 2.0, 1.0, step=0.05, key="tr_scale")
    over = c4.checkbox("Over the expression", value=True, key="tr_over",
                       disabled=result is None,
                       help="Draw into the expression's result (else into the photo); the "
                            "colours always come from the photo.")
    base = result.image if (over and result is not None) else img
    if place == "click":
        key_pts = np.array([pts[n] for n in ORGAN_KEYS[organ] if n in pts])
        if "tr_xy" not in ss:
            c = key_pts.mean(axis=0) if len(key_pts) else np.array(img.shape[1::-1]) / 2
            ss["tr_xy"] = (float(c[0]), float(c[1]) - 0.15 * img.shape[0])
        to = tuple(ss["tr_xy"])
    else:
        to = place
    try:
        r = facegen.transfer(img, pts, organ, to, scale, params=state.params(), into=base)
        error = ""
    except FaceGenError as exc:
        r, error = None, str(exc)
    if place == "click":        # anywhere on the photo (the view does not follow the target,
        # (so a click maps back exactly)
        view = logic.face_view(None, img.shape, side=ui.DISPLAY_SIDE)
    else:                       # the face and the copy
        both = pts.array() if r is None else np.vstack([pts.array(), r.target_xy])
        view = logic.face_view(None, img.shape, side=ui.DISPLAY_SIDE, margin=0.15, points_xy=both)
    shown = logic.render_view(r.image if r is not None else base, view)
    if r is not None:
        shown = _outline(shown, view, r.source_xy, r.transform.triangles, (0, 220, 255))
        shown = _outline(shown, view, r.target_xy, r.transform.triangles, (255, 200, 0))
    left, right = st.columns([3, 2])
    with left:
        if place == "click":
            st.caption("Click where the organ should go (its centre).")
            try:
                from streamlit_image_coordinates import streamlit_image_coordinates

                clicked = streamlit_image_coordinates(shown, key="tr_click", width="stretch",
                                                      image_format="JPEG", jpeg_quality=90,
                                                      cursor="crosshair")
            except ImportError:
                clicked = None
                ui.show(shown, "pip install streamlit-image-coordinates to click")
            if clicked and clicked.get("unix_time") != ss.get("tr_click_seen"):
                ss["tr_click_seen"] = clicked.get("unix_time")
                k = shown.shape[1] / float(clicked.get("width") or shown.shape[1])
                ss["tr_xy"] = (view.box[0] + clicked["x"] * k / view.scale,
                               view.box[1] + clicked["y"] * k / view.scale)
                st.rerun()
        else:
            ui.show(shown, f"The {_ORGANS[organ]} on {_PLACES[place]} (yellow: its triangles "
                           "there; blue: where they take the colours from)")
    with right:
        if error:
            st.warning(f"{error}.")
        else:
            changed = int((r.image != base).any(axis=2).sum())
            where = _PLACES[place] if place != "click" else f"({to[0]:.0f}, {to[1]:.0f})"
            st.metric("Pixels drawn", f"{changed:,}")
            st.caption(f"{_ORGANS[organ]} -> {where}, scale {scale:.2f}: "
                       f"{len(r.transform.triangles)} triangles over {len(r.names)} points.")
            st.dataframe(
                {"point": r.names,
                 "from (x, y)": [f"({x:.1f}, {y:.1f})" for x, y in r.source_xy],
                 "to (x, y)": [f"({x:.1f}, {y:.1f})" for x, y in r.target_xy]},
                hide_index=True)
            name = ss.get("image_name", "face")
            st.download_button("Download the picture (PNG)", logic.encode_image(r.image, "PNG"),
                               file_name=f"{name}_{organ}_transfer.png", mime="image/png",
                               key="tr_download", on_click="ignore")
