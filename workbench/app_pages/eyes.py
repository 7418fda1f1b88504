"""Eyes and brows: EyeMap (Eq. 7), Canny, the search band, the points and their rule trace."""

import logic
import state
import streamlit as st
import ui

from facegen import draw
from facegen.points import POINT_SPECS

page = ui.StagePage(
    "eyes", "Eyes and brows",
    "Eyes are dark surrounded by bright: in the luminance Y a grey-level **dilation** (the "
    "brightest neighbour) divided by an **erosion** (the darkest) is large exactly there, which "
    "is the **EyeMap** of Hsu et al. (Eq. 7). The search is limited to the **upper two fifths** "
    "of the face region, where eyes and brows lie; **Canny** edges and the non-skin pixels give "
    "the eye corners and lids. Three rules check the eye's shape, five the brow's; the trace "
    "below says which rule placed or moved each point.",
)


@ui.fragment
def eyes_page():
    ep = state.params().eyes
    bp = state.params().brows
    page.begin(
        equations=[
            ("**Eq. 7**, EyeMap with the non-flat 7 x 7 structuring element g (values 0.75 "
             "to 3.0):",
             r"\begin{gathered}\mathrm{EyeMap}=\frac{Y\oplus g}{Y\ominus g+1}\\(Y\oplus g)(x)="
             r"\max_s\,Y(x+s)+g(s),\quad (Y\ominus g)(x)=\min_s\,Y(x+s)-g(s)\end{gathered}"),
            ("Eye rules 1 and 3, on the eye's height h and width w:",
             rf"h\le {ep.max_height_to_width:.3g}\,w,\qquad w\le {ep.max_width_to_height:g}\,h"),
            ("Brow rule 4, the brow's top is not in the hair:",
             rf"y_{{\text{{eye top}}}}-y_{{\text{{brow top}}}}\le {bp.max_gap_eye_heights:g}\,h"),
        ],
    )

    with page.controls:
        st.markdown("**Eyes**")
        ui.param("slider", "Search band: upper share of the face", "eyes", "search_fraction",
                 0.2, 0.7, step=0.01)
        ui.param("slider", "Canny low threshold", "eyes", "canny_low", 0.0, 255.0, step=1.0)
        ui.param("slider", "Canny high threshold", "eyes", "canny_high", 0.0, 400.0, step=1.0)
        ui.param("slider", "EyeMap threshold (share of its maximum)", "eyes", "eyemap_threshold",
                 0.05, 1.0, step=0.01,
                 help="Shown on this page: the picture *EyeMap at or above the threshold* "
                      "marks the band's pixels whose EyeMap reaches this share of its maximum. "
                      "The eye search itself looks for EyeMap's peaks (weighted by the non-skin "
                      "pixels) and does not read this value, so no point moves with it.")
        ui.param("slider", "Rule 1: eye height / width at most", "eyes", "max_height_to_width",
                 0.2, 1.5, step=0.01)
        ui.param("slider", "Rule 3: eye width / height at most", "eyes", "max_width_to_height",
                 1.0, 6.0, step=0.1)
        st.markdown("**Brows**")
        ui.param("slider", "Rule 4: brow gap, in eye heights", "brows", "max_gap_eye_heights",
                 0.5, 6.0, step=0.1)
        ui.param("slider", "Dark-pixel threshold in the brow band", "brows", "threshold",
                 0.05, 1.0, step=0.01)
        ui.other_params("eyes", [
            "search_fraction", "canny_low", "canny_high", "eyemap_threshold", "max_height_to_width",
            "max_width_to_height"
        ], title="More eyes parameters (the project's additions)")
        ui.other_params("brows", [
            "max_gap_eye_heights", "threshold"
        ], title="More brows parameters (the project's additions)")
        ui.reset_stage_button(["eyes", "brows"])

    o = state.outcome("brows")
    w = state.work(o)
    img = w.image  # the working copy: the maps have its size
    full = state.image()
    names = [n for n, s in POINT_SPECS.items() if s.group in ("eyes", "brows")]
    with page.view:
        ui.status(o, ["face", "maps", "eyes", "brows"])
        m = o.a.maps
        face = w.face  # in the maps' coordinates
        zoom = None if face is None else \
            logic.face_view(face, img.shape, side=ui.DISPLAY_SIDE, margin=0.12)

        def z(a):
            return logic.render_view(a, zoom) if zoom is not None else a

        c1, c2 = st.columns(2)
        with c1:
            if "eyemap" in m:
                ui.show(z(draw.heat_picture(m["eyemap"])), "EyeMap (Eq. 7): bright = eye-like")
        with c2:
            if "canny" in m:
                ui.show(z(m["canny"].astype(bool)),
                        f"Canny edges (thresholds {ep.canny_low:g} / {ep.canny_high:g})")
        c3, c4 = st.columns(2)
        with c3:
            if face is not None:
                band = o.a.info.get("eye_band")
                shown = logic.tint_box(img, band) if band is not None else \
                    logic.draw_search_band(img, face, ep.search_fraction)
                ui.show(z(shown), f"Search band (the upper {ep.search_fraction:.0%} of the face)")
        with c4:
            if face is not None:  # the points in full-image coordinates, over the photo
                pts = logic.merge_manual(o.a.points, st.session_state["manual_points"])
                found = {n: pts[n] for n in pts if n in names}
                ui.point_picker("eyes", full, found, [n for n in names
                                                     if not POINT_SPECS[n].correction],
                                logic.face_view(o.a.face, full.shape, side=ui.DISPLAY_SIDE,
                                                margin=0.12),
                                compact=True, caption=f"{len(found)} eye and brow points.")
        if "eyemap" in m and face is not None:
            searched = o.a.info.get("eye_search_band") or o.a.info.get("eye_band")
            above = logic.threshold_share(m["eyemap"], ep.eyemap_threshold, box=searched)
            c5, _ = st.columns(2)
            with c5:
                ui.show(z(draw.overlay(img, above, (255, 220, 0), 0.6, dim_outside=0.5)),
                        f"EyeMap at or above {ep.eyemap_threshold:.2f} x its maximum where the "
                        f"eyes were searched (down to {ep.max_fraction:.0%} of the face): "
                        f"{ui.share(above)}")
        other = [k for k in m if (k.startswith("eye") or k.startswith("brow")) and k != "eyemap"]
        ui.other_maps(m, other, z)
        ui.compare_modes("eyes", "brows", ui.points_render(names), what="points")

    page.finish(o, ["maps", "eyes", "brows"], names=names)


eyes_page()
