"""Mouth and nose: lip colour (Eq. 8-9), MouthMap (Eq. 10), Sobel, the points."""

import logic
import numpy as np
import state
import streamlit as st
import ui

from facegen import draw
from facegen.points import POINT_SPECS

page = ui.StagePage(
    "mouth", "Mouth and nose",
    "Lips are redder than skin: in the r-g plane they lie along the **bottom of the skin "
    "locus** (Eq. 8), and in RGB red clearly exceeds green and blue (Eq. 9). The largest lip "
    "component in the lower half of the face is the mouth; Hsu's **MouthMap** (Eq. 10), "
    "strong where Cr is high and Cr/Cb is low, sharpens it, and binarising it gives the "
    "corners and the lip points. The nostrils are the dark blobs between the eyes and the "
    "mouth; Canny gives the nose wings and a vertical **Sobel** filter the bridge.",
)


@ui.fragment
def mouth_page():
    mp = state.params().mouth
    npar = state.params().nose
    page.begin(
        equations=[
            ("**Eq. 8**, the lip band in the r-g plane:",
             rf"{mp.lip_locus_lower[0]:+.5g}r^2{mp.lip_locus_lower[1]:+.5g}r"
             rf"{mp.lip_locus_lower[2]:+.5g}\;<\;g\;<\;{mp.lip_locus_upper[0]:+.5g}r^2"
             rf"{mp.lip_locus_upper[1]:+.5g}r{mp.lip_locus_upper[2]:+.5g}"),
            ("**Eq. 9**, lip colour in RGB:",
             rf"R-G>{mp.min_r_minus_g:g},\; R-B>{mp.min_r_minus_b:g},\; G>{mp.min_g:g},\; "
             rf"B>{mp.min_b:g}"),
            ("**Eq. 10**, MouthMap (Cr, Cb scaled to [0, 255]; the mean over the face pixels F):",
             r"\mathrm{MouthMap}=C_r^2\left(C_r^2-\eta\,\frac{C_r}{C_b}\right)^2,\qquad "
             rf"\eta={mp.eta_factor:g}\cdot\frac{{\tfrac1{{|F|}}\sum_F C_r^2}}"
             r"{\tfrac1{|F|}\sum_F C_r/C_b}"),
        ],
    )

    with page.controls:
        st.markdown("**Mouth**")
        ui.param("slider", "eta factor (Eq. 10)", "mouth", "eta_factor", 0.5, 1.5, step=0.01)
        ui.param("slider", "MouthMap threshold (share of its maximum)", "mouth",
                 "mouthmap_threshold", 0.05, 1.0, step=0.01)
        ui.param("slider", "R - G at least (Eq. 9)", "mouth", "min_r_minus_g", 0.0, 100.0, step=1.0)
        ui.param("slider", "R - B at least (Eq. 9)", "mouth", "min_r_minus_b", 0.0, 100.0, step=1.0)
        ui.param("slider", "G at least (Eq. 9)", "mouth", "min_g", 0.0, 100.0, step=1.0)
        ui.param("slider", "B at least (Eq. 9)", "mouth", "min_b", 0.0, 100.0, step=1.0)
        st.markdown("**Nose**")
        ui.param("select_slider", "Sobel kernel size", "nose", "sobel_ksize", [1, 3, 5, 7])
        ui.param("slider", "Nostril darkness percentile", "nose", "dark_percentile", 0.5, 30.0,
                 step=0.5)
        ui.other_params("mouth", [
            "eta_factor", "mouthmap_threshold", "min_r_minus_g", "min_r_minus_b", "min_g", "min_b"
        ], title="More mouth parameters (the project's additions)")
        ui.other_params("nose", [
            "sobel_ksize", "dark_percentile"
        ], title="More nose parameters (the project's additions)")
        ui.reset_stage_button(["mouth", "nose"])

    o = state.outcome("nose")
    w = state.work(o)
    img = w.image  # the working copy: the maps have its size
    full = state.image()
    names = [n for n, s in POINT_SPECS.items() if s.group in ("mouth", "nose", "face")]
    with page.view:
        ui.status(o, ["face", "maps", "mouth", "nose"])
        m = o.a.maps
        face = w.face  # in the maps' coordinates
        zoom = None if face is None else \
            logic.face_view(face, img.shape, side=ui.DISPLAY_SIDE, margin=0.12)

        def z(a):
            return logic.render_view(a, zoom) if zoom is not None else a

        c1, c2, c3 = st.columns(3)
        with c1:
            if "lip_color" in m:
                ui.show(z(draw.overlay(img, m["lip_color"], (255, 0, 90), 0.7,
                                             dim_outside=0.6)),
                        f"Lip colour (Eq. 8 and 9): {ui.share(m['lip_color'])}", side=480)
        with c2:
            if "mouthmap" in m:
                ui.show(z(draw.heat_picture(m["mouthmap"])), "MouthMap (Eq. 10)", side=480)
        with c3:
            if "mouthmap" in m:
                binary = m.get("mouth_mask")
                cap = "The mouth mask of the stage"
                if binary is None:
                    mm = m["mouthmap"]
                    binary = mm >= mp.mouthmap_threshold * float(np.nanmax(mm))
                    cap = f"MouthMap >= {mp.mouthmap_threshold:g} x its maximum"
                ui.show(z(binary), cap, side=480)
        c4, c5 = st.columns(2)
        with c4:
            if "sobel" in m:
                ui.show(z(draw.heat_picture(np.abs(m["sobel"]))),
                        f"|vertical Sobel| (kernel {npar.sobel_ksize}): the nose bridge")
        with c5:
            if face is not None:  # the points in full-image coordinates, over the photo
                pts = logic.merge_manual(o.a.points, st.session_state["manual_points"])
                found = {n: pts[n] for n in pts if n in names}
                ui.point_picker("mouth", full, found, [n for n in names
                                                     if not POINT_SPECS[n].correction],
                                logic.face_view(o.a.face, full.shape, side=ui.DISPLAY_SIDE,
                                                margin=0.12),
                                compact=True, caption=f"{len(found)} mouth and nose points.")
        eta = {k: v for k, v in o.a.info.items() if "eta" in str(k).lower()}
        if eta:
            st.caption("  ·  ".join(f"{k} = {v:.4g}" if isinstance(v, float) else f"{k} = {v}"
                                   for k, v in eta.items()))
        other = [k for k in m if k.startswith(("mouth", "lip", "nose", "nostril"))
                 and k not in ("mouthmap", "lip_color", "mouth_mask")]
        ui.other_maps(m, other, z)
        ui.compare_modes("mouth", "nose", ui.points_render(names), what="points")

    page.finish(o, ["maps", "mouth", "nose"], names=names)


mouth_page()
