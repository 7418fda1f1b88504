"""Expression: a preset with its intensity, per-point displacements, before/after, a GIF."""

import logic
import state
import streamlit as st
import transfer_ui
import ui
import ui_smooth

from facegen.errors import FaceGenError, MeshError
from facegen.points import POINT_SPECS
from facegen.tools import animate

t0_page = ui.page(
    "Expression",
    "An expression is a set of **displacements of the feature points**, in units of the "
    "organ's own size (Tables 2-5: a frown moves the brow start down by 1/7 of the brow width "
    "and inward by 1/4; a smile moves the mouth corners up and out by 1/4 of the lip length). "
    "In the paper (the **Paper** mode) each triangle of the organ meshes is then **warped** "
    "from its place in the photo to its displaced place: every output pixel P in a moved "
    "triangle ABC is written as A + t AB + s AC, the same (t, s) give its source in the "
    "original triangle A'B'C', and the colour there is interpolated with the bicubic kernel "
    "of Eq. 13. The other modes spread each organ's moves over a radius several times their "
    "length and fade them to zero with zero slope (not in the paper), so no edge shows where "
    "the moved skin meets the still one. Pixels outside the moved region keep their value, "
    "bit for bit.",
    equations=[
        ("**Eq. 11**, P lies in ABC when the three sub-triangles fill it exactly:",
         r"S_{PAB}+S_{PBC}+S_{PCA}=S_{ABC}"),
        ("The affine map of a triangle, solved for (t, s) in the deformed triangle:",
         r"P=A+t\,\overrightarrow{AB}+s\,\overrightarrow{AC}\;\Rightarrow\;"
         r"P'=A'+t\,\overrightarrow{A'B'}+s\,\overrightarrow{A'C'}"),
        ("**Eq. 12-13**, bicubic convolution over the 16 neighbours (a = -1):",
         r"\begin{gathered}f(x,y)=\sum_{i=-1}^{2}\sum_{j=-1}^{2}f(x_i,y_j)\,h(x-x_i)\,"
         r"h(y-y_j)\\h(u)=\begin{cases}1-2|u|^2+|u|^3&|u|<1\\4-8|u|+5|u|^2-|u|^3&1\le|u|<2"
         r"\\0&\text{otherwise}\end{cases}\end{gathered}"),
    ],
    expanded=False,
)


@ui.fragment
def expression_page():
    t0 = ui.run_start(t0_page)

    o = state.outcome("corrections")
    pts, origin = state.points(o)
    img = state.image()
    try:
        import facegen

        presets = ["none", *list(facegen.EXPRESSIONS)]
    except (ImportError, AttributeError) as exc:
        presets = ["none"]
        st.info(f"The expression presets are not available yet ({exc}); per-point displacements "
                "still work once the deformation is.")

    if not len(pts):
        ui.status(o, ["skin", "cleanup", "face", "maps", "eyes", "brows", "mouth", "nose"])
        st.warning("There are no feature points to move. Fix the stages above, or load points "
                   "on the Input page (a synthetic face's true points work too).")
        ui.timings(o, ["corrections"], t0)
        st.stop()
    if not origin.startswith("detected"):
        st.caption(f"Deforming with the points from **{origin}**.")
    elif not o.ok("nose") or not o.ok("mouth") or not o.ok("brows") or not o.ok("eyes"):
        missing = pts.missing()
        if missing:
            st.warning(f"Some points were not found ({', '.join(missing[:8])}"
                       f"{'...' if len(missing) > 8 else ''}): the organs that need them are not "
                       "deformed. See the Eyes and Mouth pages, or load points on the Input page.")

    ss = st.session_state
    controls, view = st.columns([1, 3], gap="large")
    with controls:
        if ss["expression"] not in presets:
            ss["expression"] = "none"
        ss.setdefault("w.expression", ss["expression"])
        ss.setdefault("w.intensity", float(ss["intensity"]))
        expr = st.selectbox("Expression preset", presets, key="w.expression",
                            format_func=lambda s: s.replace("_", " "),
                            help="Table 5: happy, sad, angry, tired; and each atomic action of "
                                 "Tables 2-4.")
        intensity = st.slider("Intensity", 0.0, 1.0, step=0.05, key="w.intensity",
                              help="0 is the neutral photo, 1 the paper's displacement (the "
                                   "page opens there; a new photo or face keeps it).")
        ss["expression"], ss["intensity"] = expr, float(intensity)
        if expr != "none":
            recipe = facegen.EXPRESSIONS[expr]
            desc = getattr(recipe, "description", "") or getattr(recipe, "__doc__", "") or ""
            if desc and not desc.startswith(type(recipe).__name__):
                st.caption(desc.strip().splitlines()[0])
        st.button("Reset: back to the original", type="primary", key="expr_reset",
                  on_click=state.reset_deformation,
                  help="Intensity 0 and every point slider 0: the result is the photo, bit "
                       "for bit.")
        with st.expander("Warp options"):
            ui.param("radio", "Interpolation", "warp", "kernel", ["bicubic", "bilinear"],
                     horizontal=True)
            ui.param("slider", "Bicubic a (Eq. 13: -1)", "warp", "cubic_a", -1.0, -0.25, step=0.05)
            ui.param("checkbox", "Limit displacements that would fold a triangle", "warp", "clamp")
            ui.param("radio", "Deformation (smooth: C1, not in the paper)", "warp", "mode",
                     ["triangles", "smooth"], horizontal=True)

        st.markdown("**Move single points** (pixels, on top of the preset)")
        rng = logic.displacement_range(pts)
        disp = dict(ss["displacements"])
        ss.setdefault("w.organ", "mouth")
        # a radio wraps onto a second row in a narrow column (a segmented control clips "brows")
        organ = st.radio("Organ", ["brows", "eyes", "mouth", "nose"], key="w.organ",
                         horizontal=True, label_visibility="collapsed") or "mouth"
        corr = st.checkbox("Also the Table 1 correction points", key="w.organ_corr",
                           help="The points Table 1 derives from the located ones (brow centres, "
                                "the points below the eyes and the mouth).")
        # Each point's name on a line of its own, its dx and dy sliders below side by side (short
        # labels: a point name in half of this column breaks mid-word); each slider's start value
        # passed as its value rather than primed into session state (a slider without a value
        # scans the whole session state).
        way = {"x": "right (+) or left (-)", "y": "down (+) or up (-)"}
        for name in [n for n in pts if POINT_SPECS[n].group == organ
                     and (corr or not POINT_SPECS[n].correction)]:
            dx0, dy0 = disp.get(name, (0, 0))
            st.caption(f"**{name.replace('_', ' ')}**")
            cx, cy = st.columns(2)
            vals = []
            for c, axis, v0 in ((cx, "x", dx0), (cy, "y", dy0)):
                vals.append(c.slider(f"d{axis} (px)", -rng, rng, value=int(v0), step=1,
                                     key=f"w.d.{name}.{axis}",
                                     help=f"Moves {name} by this many photo pixels "
                                          f"{way[axis]}."))
            if any(vals):
                disp[name] = (vals[0], vals[1])
            else:
                disp.pop(name, None)
        ss["displacements"] = disp
        moved_elsewhere = [n for n in disp if POINT_SPECS[n].group != organ]
        if moved_elsewhere:
            st.caption("Also moved: " + ", ".join(f"{n} ({disp[n][0]:+g}, {disp[n][1]:+g})"
                                                  for n in moved_elsewhere))

    with view:
        zoom_on = st.toggle("Zoom to the face", value=True, key="expr_zoom")
        arr = pts.array() if len(pts) else None
        zoom = logic.face_view(o.a.face if origin.startswith("detected") else None, img.shape,
                               side=ui.DISPLAY_SIDE, margin=0.25, points_xy=arr) if zoom_on else \
            logic.face_view(None, img.shape, side=ui.DISPLAY_SIDE)
        # the deformation of what is shown: the view (the crop at screen size) with the points
        # moved into it, as quick on a 40 MP photo as on a small one; the full-resolution result
        # is made for the Export page and the sections below that need it
        result, seconds = None, 0.0
        try:
            result, seconds = state.generate(pts, expr, intensity, disp, view=zoom)
        except MeshError as exc:
            who = f" (point **{exc.point}**)" if getattr(exc, "point", None) else ""
            st.warning(f"The deformation refused these displacements{who}: {exc}. Lower the "
                       "intensity or that point's slider, tick *Limit displacements* in the warp "
                       "options, or correct the points on the Points page.")
        except FaceGenError as exc:
            st.warning(f"The deformation gave up: {exc}")
        except (ImportError, AttributeError, NotImplementedError) as exc:
            st.info(f"**The deformation is not available yet** ({exc}).")
        except Exception as exc:  # a bug in the warp must not take the page down
            st.error(f"The deformation failed unexpectedly: {type(exc).__name__}: {exc}")
        before = state.view_rgb(zoom)
        # the "after" is encoded on a worker thread while the difference and its numbers are
        # worked out here
        after = None if result is None else state.in_background(ui.encode, result.image)
        if result is not None:
            n_changed, largest, changed = logic.diff_stats(before, result.image)
        c1, c2 = st.columns(2)
        with c1:  # the photo does not change with the sliders: cropped and encoded once
            ui.show_encoded(state.view_encoded(zoom, ui.DISPLAY_SIDE), "Before: the neutral photo")
        if result is not None:
            summary = logic.deformation_summary(expr, intensity, disp, n_changed,
                                                getattr(result, "share", None))
            c3, c4 = st.columns(2)
            with c3:  # the amplified difference and the outline of the region that changed
                gain = st.select_slider(
                    "Difference amplified", [1, 2, 4, 8, 16, 32], value=8, key="w.diff_gain",
                    help="The picture below shows |after - before| times this, with the outline "
                         "of the changed region in cyan: a hard edge (the warp stopping abruptly) "
                         "is a bright rim along the outline; a seamless warp fades to black "
                         "before it.")
                seam, rim = logic.seam_map(before, result.image, gain=gain, changed=changed)
                ui.show(seam, f"|after - before| x {gain} (black: identical; cyan: the outline "
                              "of the changed region)")
                if n_changed:
                    st.caption(f"Along the outline the difference is {rim['rim']:.1f} grey levels "
                               f"on average, inside {rim['inside']:.1f} "
                               f"({rim['rim_share']:.0%} of it): "
                               + ("a hard edge, a seam a person sees." if rim["rim_share"] >= 0.5
                                  and rim["rim"] >= 2 else "no hard edge at the border."))
            with c2:
                ui.show_encoded(after.result(),
                                f"After: {expr.replace('_', ' ')} at {intensity:.2f}"
                                + (f", {len(logic.nonzero_displacements(disp))} points moved by "
                                   "hand" if disp else ""))
                st.caption(summary)
            with c4:
                # one metric a row: three side by side in half the page clip their labels
                k = st.columns(2)
                k[0].metric("Pixels changed", f"{n_changed:,}")
                k[1].metric("Largest change", f"{largest} / 255")
                k[0].metric("Warp time", f"{1000 * seconds:.0f} ms",
                            help="Of the picture shown; the full-resolution result "
                                 f"({img.shape[1]} x {img.shape[0]}) is made on the Export page.")
                if not n_changed:
                    st.success("The result is identical to the original, pixel for pixel.")
                elif expr != "none" and intensity > 0 and getattr(result, "share", 1.0) < 0.9995:
                    st.caption(result.summary() + ".")
                clamped = getattr(result, "clamped", None) or {}
                if clamped:
                    st.caption("Shortened so that no triangle folds (warp option *Limit "
                               "displacements*): " + ", ".join(f"{n} to {f:.0%}"
                                                               for n, f in clamped.items()))
                st.markdown("**Animation: intensity 0 to 1**")
                gif_key = (ss["image_key"], expr, tuple(sorted(disp.items())), zoom,
                           state.points_json(pts))
                if st.button("Make the animated GIF", key="make_gif", disabled=expr == "none"):
                    with st.spinner("Warping 9 frames..."):
                        frames = []
                        for t in animate.intensities(9):
                            r, _ = state.generate(pts, expr, float(t), disp, view=zoom)
                            frames.append(logic.fit_width(r.image, 360))
                        ss["gif"], ss["gif_key"] = logic.gif_bytes(frames), gif_key
                if ss.get("gif") is not None and ss.get("gif_key") == gif_key:
                    st.image(ss["gif"], caption=f"{expr.replace('_', ' ')}, 0 -> 1 -> 0")
                    st.download_button("Download the GIF", ss["gif"],
                                       file_name=f"{ss['image_name']}_{expr}.gif",
                                       mime="image/gif", on_click="ignore")

    # the sections below work on the full photo: the full-resolution result, made when they are on
    full = None
    if result is not None and (ss.get("tr_on") or ss.get("w.smooth_cmp")):
        try:
            full, _ = state.generate(pts, expr, intensity, disp)
        except FaceGenError:
            full = None
    transfer_ui.section(img, pts, full)  # the Conclusions' region transfer (transfer_ui.py)
    ui_smooth.section(img, pts, full or result, expr, intensity, disp, zoom,  # triangles/smooth
                      summary=summary if result is not None else "")
    ui.timings(o, ["corrections"], t0, extra={"warp (generate)": seconds} if result else None)


expression_page()
