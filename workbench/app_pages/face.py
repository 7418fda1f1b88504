"""Face region: widest row, the 1.1 ellipse, the neck cut and the skin-ratio fallback."""

import json

import logic
import state
import streamlit as st
import ui

from facegen import draw

page = ui.StagePage(
    "face", "Face region",
    "The kept skin component is wider at the ears than anywhere else: that **widest row** is "
    "the face width w. Measured on many faces, the face (without hair) is about 1.1 times as "
    "long as it is wide, so an **ellipse** with axes w and 1.1 w hung from the top of the "
    "component bounds the face, and whatever skin lies below it is **neck** and is cut off. "
    "When the largest component does not look like a face (too little skin inside its ellipse), "
    "the next largest is tried (the paper's Conclusions). On real photos the widest row often "
    "falls on the hair, so this build *measures* the length down to the chin by default (kept "
    "between 1.05 w and 1.3 w, the range the paper reports) and cuts where the jaw meets the "
    "neck; pick the paper's construction on the left to compare.",
)


@ui.fragment
def face_page():
    fp = state.params().face
    page.begin(
        equations=[
            ("Face length from the width (1.3 with hair, 1.05 with a covered forehead):",
             rf"L = {fp.aspect_ratio:g}\cdot w"),
            ("The ellipse, centred at x_c and hung from the top row y_t:",
             r"\frac{(x-x_c)^2}{(w/2)^2}+\frac{(y-y_t-L/2)^2}{(L/2)^2}\le 1"),
            ("A component is accepted when skin fills enough of its ellipse:",
             rf"\frac{{|\text{{skin}}\cap E|}}{{|E|}}\;\ge\;{fp.min_skin_ratio:g}"),
        ],
    )

    with page.controls:
        st.markdown("**Parameters**")
        ui.param("radio", "Face length", "face", "length_mode", ["measured", "ratio"],
                 format_func=lambda m: {"ratio": "L = ratio x w (the paper)",
                                        "measured": "measured to the chin"}.get(m, m),
                 help="The paper's L = 1.1 w, or the length measured from the top edge to the "
                      "chin, kept between the two ratios below.")
        ui.param("slider", "Aspect ratio L / w", "face", "aspect_ratio", 0.8, 1.6, step=0.01)
        ui.param("slider", "Measured length: at least x w", "face", "min_aspect_ratio", 0.8, 1.6,
                 step=0.01)
        ui.param("slider", "Measured length: at most x w", "face", "max_aspect_ratio", 0.8, 1.8,
                 step=0.01)
        ui.param("radio", "Neck cut", "face", "neck_mode", ["junction", "ellipse"],
                 format_func=lambda m: {"ellipse": "the ellipse's lowest row (the paper)",
                                        "junction": "where the jaw meets the neck"}.get(m, m))
        ui.param("slider", "Ellipse margin", "face", "margin", 0.0, 0.5, step=0.01)
        ui.param("slider", "Least skin ratio in the ellipse", "face", "min_skin_ratio", 0.0, 1.0,
                 step=0.01)
        ui.param("slider", "Components to try", "face", "max_candidates", 1, 10, step=1)
        ui.other_params("face", ["length_mode", "aspect_ratio", "min_aspect_ratio",
                                 "max_aspect_ratio", "neck_mode", "margin", "min_skin_ratio",
                                 "max_candidates"])
        ui.reset_stage_button(["face"])

    o = state.outcome("face")
    w = state.work(o)
    img = w.image  # the working copy: the maps have its size

    def region_view(oc, zoomed: bool = True):
        wk = state.work(oc)
        if not oc.ok("face") or wk.face is None:
            return None
        v = logic.face_view(wk.face, wk.image.shape, side=ui.DISPLAY_SIDE, margin=0.6) \
            if zoomed else logic.face_view(None, wk.image.shape, side=ui.DISPLAY_SIDE)
        f = wk.face
        return (draw.draw_face_region(logic.render_view(wk.image, v), _in_view(f, v)),
                f"w = {f.width:.0f}, L = {f.length:.0f} px (working copy)")

    def _in_view(f, v):
        """The face region drawn in a view's pixels (the ellipse and lines stay crisp)."""
        import dataclasses

        x0, y0 = v.box[:2]
        sc = v.scale

        def x(a):
            return (a - x0) * sc

        def y(a):
            return (a - y0) * sc

        bx0, by0, bx1, by1 = f.bbox
        return dataclasses.replace(
            f, center=(x(f.center[0]), y(f.center[1])), axes=(f.axes[0] * sc, f.axes[1] * sc),
            bbox=(round(x(bx0)), round(y(by0)), round(x(bx1)), round(y(by1))),
            top=round(y(f.top)), bottom=round(y(f.bottom)))

    with page.view:
        ui.status(o, ["skin", "cleanup", "face"])
        face = w.face
        if o.ok("face") and face is not None:
            zoom_on = st.toggle("Zoom to the face", value=True, key="face_zoom")
            zoom = logic.face_view(face, img.shape, side=ui.DISPLAY_SIDE, margin=0.6) \
                if zoom_on else logic.face_view(None, img.shape, side=ui.DISPLAY_SIDE)

            def z(a):
                return logic.render_view(a, zoom)

            c1, c2 = st.columns(2)
            with c1:
                ui.show(region_view(o, zoom_on)[0],
                        "Ellipse (yellow), top row (green), neck cut (red), box (cyan)")
            with c2:
                if "face_mask" in o.a.maps:
                    ui.show(z(draw.overlay(img, o.a.maps["face_mask"], (255, 220, 0), 0.35,
                                                 dim_outside=0.7)), "The face region (face_mask)")
            k = st.columns(5)
            k[0].metric("Face width w", f"{face.width:.0f} px",
                        help="In pixels of the working copy (the paper's thresholds are meant "
                             f"at that size); {o.a.face.width:.0f} px in the photo.")
            k[1].metric("Face length L", f"{face.length:.0f} px")
            k[2].metric("Neck cut at row", f"{face.bottom}",
                        help=f"Row {o.a.face.bottom} of the photo.")
            k[3].metric("Skin ratio", f"{face.skin_ratio:.2f}")
            k[4].metric("Component tried", f"#{face.rank + 1}",
                        help="1 = the largest; more when the fallback took a smaller one")
            ui.compare_modes("face", "face", lambda oc: region_view(oc, zoom_on),
                             what="face region")
            with st.expander("Everything the stage found"):
                st.json(face.to_dict())
                facts = {k: v for k, v in o.a.info.items() if k != "components"}
                if facts:
                    st.json(json.loads(json.dumps(facts, default=str)))

    page.finish(o, ["face"])


face_page()
