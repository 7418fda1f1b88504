"""Skin: the partial masks of Eq. 2-6, the combined mask, and the r-g plane."""

import logic
import numpy as np
import plotly.graph_objects as go
import state
import streamlit as st
import ui

from facegen import draw

page = ui.StagePage(
    "skin", "Skin colour segmentation",
    "A pixel is **skin** when its normalised colour falls inside the *skin locus* of Soriano "
    "et al. (Eq. 2), it is not near-white (Eq. 3), it is reddish with red above green above "
    "blue (Eq. 4), and its chroma lies in the skin box of YCbCr, which removes brown hair "
    "(Eq. 6). Each condition is a mask of its own; the skin mask is their conjunction. Move a "
    "slider and watch the masks and the curves in the r-g plane follow.",
)


@ui.fragment
def skin_page():
    p = state.params().skin
    page.begin(
        equations=[
            ("**Eq. 1**, normalised colour (brightness drops out):",
             r"r=\frac{R}{R+G+B},\qquad g=\frac{G}{R+G+B}"),
            ("**Eq. 2**, the skin locus (the printed upper bound is above 1 everywhere; we use "
             "Soriano's coefficients):",
             rf"\begin{{aligned}}g_{{low}}(r)&={p.locus_lower[0]:.5g}\,r^2{p.locus_lower[1]:+.5g}\,r"
             rf"{p.locus_lower[2]:+.5g}\\g_{{up}}(r)&={p.locus_upper[0]:.5g}\,r^2"
             rf"{p.locus_upper[1]:+.5g}\,r{p.locus_upper[2]:+.5g}\\&g_{{low}}(r)<g<g_{{up}}(r)"
             r"\end{aligned}"),
            ("**Eq. 3**, the white filter (white lies at r = g = 1/3):",
             rf"W=(r-{p.white_center[0]:g})^2+(g-{p.white_center[1]:g})^2\;\ge\;"
             rf"{p.white_radius:g}^2"),
            ("**Eq. 4**, skin in RGB:",
             rf"S=\text{{Eq. 2}}\wedge\text{{Eq. 3}}\wedge(R>G>B)\wedge(R-G>{p.min_r_minus_g:g})"),
            ("**Eq. 5**, YCbCr (BT.601, 8-bit with offsets):",
             r"\begin{bmatrix}Y\\C_b\\C_r\end{bmatrix}=\begin{bmatrix}16\\128\\128\end{bmatrix}+"
             r"\begin{bmatrix}0.257&0.504&0.098\\-0.148&-0.291&0.439\\0.439&-0.368&-0.071"
             r"\end{bmatrix}\begin{bmatrix}R\\G\\B\end{bmatrix}"),
            ("**Eq. 6**, the hair filter:",
             rf"{p.cb_range[0]:g}<C_b<{p.cb_range[1]:g},\qquad {p.cr_range[0]:g}<C_r<"
             rf"{p.cr_range[1]:g}"),
        ],
    )

    with page.controls:
        st.markdown("**Thresholds**")
        ui.param("slider", "White radius (Eq. 3)", "skin", "white_radius", 0.0, 0.1, step=0.0025,
                 format="%.4f", help="Pixels closer than this to (1/3, 1/3) in r-g are white.")
        ui.param("slider", "R - G at least (Eq. 4)", "skin", "min_r_minus_g", 0.0, 80.0, step=1.0)
        ui.param("checkbox", "Require R > G > B (Eq. 4)", "skin", "require_r_gt_g_gt_b")
        ui.param("slider", "Cb range (Eq. 6)", "skin", "cb_range", 0.0, 255.0, step=1.0)
        ui.param("slider", "Cr range (Eq. 6)", "skin", "cr_range", 0.0, 255.0, step=1.0)
        ui.param("checkbox", "Apply the hair filter (Eq. 6)", "skin", "use_cbcr")
        with st.expander("Locus coefficients (Eq. 2)"):
            ui.param("slider", "White centre (r, g)", "skin", "white_center", 0.2, 0.45, step=0.005)
            for key, label in (("locus_upper", "upper"), ("locus_lower", "lower")):
                cur = getattr(state.params().skin, key)
                cols = st.columns(3)
                vals = []
                for i, (c, name) in enumerate(zip(cols, ("a", "b", "c"), strict=True)):
                    wkey = f"w.skin.{key}.{i}"
                    if wkey not in st.session_state:
                        st.session_state[wkey] = float(cur[i])
                    with c:
                        vals.append(st.number_input(f"{label} {name}", step=0.01, format="%.4f",
                                                    key=wkey))
                if tuple(vals) != tuple(cur):
                    state.set_param("skin", key, tuple(float(v) for v in vals))
        ui.other_params("skin", [
            "white_radius", "min_r_minus_g", "require_r_gt_g_gt_b", "cb_range", "cr_range",
            "use_cbcr", "white_center", "locus_upper", "locus_lower"
        ])
        ui.reset_stage_button(["skin"])

    o = state.outcome("skin")
    w = state.work(o)
    img = w.image  # the working copy: the maps have its size
    full = state.image()

    def skin_view(oc):
        if not oc.ok("skin"):
            return None
        wk = state.work(oc)
        return (draw.overlay(logic.fit_width(wk.image, ui.DISPLAY_SIDE),
                                   ui.fit_mask(wk.maps["skin"]), (0, 255, 120), 0.55,
                                   dim_outside=0.6), f"skin {ui.share(wk.maps['skin'])}")

    with page.view:
        if ui.status(o, ["skin"]):
            m = o.a.maps
            c1, c2 = st.columns(2)
            with c1:
                what = "The photo" if img.shape == full.shape else (
                    f"The working copy ({img.shape[1]} x {img.shape[0]} px of the "
                    f"{full.shape[1]} x {full.shape[0]} photo, scaled to the face)")
                if "balanced" in m:
                    ui.show(m["balanced"], what + ", colour-balanced (robust mode)")
                else:
                    ui.show(img, what)
            with c2:
                ui.show(skin_view(o)[0], f"Skin = Eq. 4 AND Eq. 6: {ui.share(m['skin'])}")
            cols = st.columns(4)
            parts = [("skin_locus", "Eq. 2: inside the locus"),
                     ("skin_white", "Eq. 3: not white"),
                     ("skin_rgb", "Eq. 4: skin in RGB"),
                     ("skin_cbcr", "Eq. 6: skin in CbCr")]
            for col, (name, cap) in zip(cols, parts, strict=True):
                with col:
                    if name in m:
                        ui.show(m[name], f"{cap}: {ui.share(m[name])}", side=360)
                    else:
                        st.caption(f"{cap}: not produced by this build")
            extra = [k for k in ("skin_paper", "skin_model", "skin_bound") if k in m]
            if extra:
                cols = st.columns(4)
                caps = {"skin_paper": "the paper's rules alone",
                        "skin_model": "the skin model fitted to this photo (robust)",
                        "skin_bound": "inside the face detector's box (robust)"}
                for col, name in zip(cols, extra, strict=False):
                    with col:
                        ui.show(m[name], f"{caps[name]}: {ui.share(m[name])}", side=360)
        ui.compare_modes("skin", "skin", skin_view, what="skin mask")

    st.subheader("The face's pixels in the r-g plane")
    st.markdown("Each dot is a pixel of the face region (a random sample), drawn in its own "
                "colour. Skin sits in the band between the two **locus** curves, outside the "
                "**white circle**; lips sit along the bottom of that band, in the **lip band** "
                "of Eq. 8.")
    face_o = state.outcome("face")
    region = None
    if face_o.ok("face") and "face_mask" in face_o.a.maps and \
            face_o.a.maps["face_mask"].shape == img.shape[:2]:
        region = face_o.a.maps["face_mask"]
        where = "inside the face ellipse"
    else:
        where = "of the whole photo (no face region yet)"
    r, g, colors = logic.rg_sample(o.a.maps.get("balanced", img), region, n=5000)
    sp = state.params().skin
    mp = state.params().mouth
    rr = np.linspace(0.2, 0.75, 200)
    fig = go.Figure()
    # the dots are one picture behind the curves (drawn once per sample, state.rg_cloud): a
    # 5000-marker WebGL trace was redrawn by the browser on every slider move
    cloud = state.rg_cloud(r, g, colors)
    fig.add_layout_image(source=cloud.data_uri(), xref="x", yref="y", x=cloud.x_range[0],
                         y=cloud.y_range[1], sizex=cloud.x_range[1] - cloud.x_range[0],
                         sizey=cloud.y_range[1] - cloud.y_range[0], sizing="stretch",
                         xanchor="left", yanchor="top", layer="below")
    mid = np.median(colors, axis=0).astype(int) if len(colors) else (200, 150, 130)
    fig.add_trace(go.Scatter(x=[None], y=[None], mode="markers", name=f"pixels {where}",
                             marker={"size": 8, "color": "rgb({},{},{})".format(*mid)},
                             hoverinfo="skip"))
    fig.add_trace(go.Scatter(x=rr, y=logic.polyline_quadratic(sp.locus_upper, rr),
                             name="locus upper", line={"color": "#1f77b4", "width": 2}))
    fig.add_trace(go.Scatter(x=rr, y=logic.polyline_quadratic(sp.locus_lower, rr),
                             name="locus lower",
                             line={"color": "#1f77b4", "width": 2, "dash": "dash"}))
    fig.add_trace(go.Scatter(x=rr, y=logic.polyline_quadratic(mp.lip_locus_upper, rr),
                             name="lip band (Eq. 8)", line={"color": "#d62728", "width": 1.5}))
    fig.add_trace(go.Scatter(x=rr, y=logic.polyline_quadratic(mp.lip_locus_lower, rr),
                             name="lip band lower", showlegend=False,
                             line={"color": "#d62728", "width": 1.5, "dash": "dot"}, fill="tonexty",
                             fillcolor="rgba(214,39,40,0.06)"))
    cx, cy = logic.white_circle(sp.white_center, sp.white_radius)
    fig.add_trace(go.Scatter(x=cx, y=cy, name="white circle (Eq. 3)", fill="toself",
                             fillcolor="rgba(180,180,180,0.35)",
                             line={"color": "#555", "width": 1}))
    fig.update_layout(height=520, margin={"l": 10, "r": 10, "t": 30, "b": 10},
                      xaxis={"title": "r = R / (R+G+B)", "range": [0.2, 0.75]},
                      yaxis={"title": "g = G / (R+G+B)", "range": [0.15, 0.45],
                             "scaleanchor": "x"},
                      legend={"orientation": "h", "y": 1.08})
    st.plotly_chart(fig, key="rg_plot")

    page.finish(o, ["skin"])


skin_page()
