"""Noise filtering: opening, closing, connected components, area removal, hole filling."""

import logic
import pandas as pd
import state
import streamlit as st
import ui

from facegen import draw

page = ui.StagePage(
    "cleanup", "Noise filtering",
    "The skin mask still holds specks (skin-coloured background, bright spots) and thin "
    "bridges to hair or clothes. A morphological **opening** (erosion, then dilation) "
    "removes specks and breaks bridges narrower than the structuring element; a **closing** "
    "(dilation, then erosion) fills small gaps and reconnects the ears. The mask is then "
    "split into **8-connected components**; small ones are dropped, the largest is the face "
    "candidate, and the holes inside it (eyes, mouth, nostrils) are filled.",
)


@ui.fragment
def cleanup_page():
    cp = state.params().cleanup
    page.begin(
        equations=[
            ("Opening and closing with the structuring element B (here "
             f"{cp.kernel_size} x {cp.kernel_size}):",
             r"A\circ B=(A\ominus B)\oplus B,\qquad A\bullet B=(A\oplus B)\ominus B"),
            ("Components smaller than this share of the image are removed:",
             rf"\text{{area}}(C)\;<\;{cp.min_area_fraction:g}\cdot H\cdot W"),
        ],
    )

    with page.controls:
        st.markdown("**Parameters**")
        ui.param("slider", "Structuring element size (px)", "cleanup", "kernel_size", 1, 21, step=2,
                 help="The paper uses a 3 x 3 square.")
        ui.param("slider", "Smallest component (share of the image)", "cleanup",
                 "min_area_fraction", 0.0, 0.02, step=0.0005, format="%.4f")
        ui.param("radio", "Connectivity", "cleanup", "connectivity", [4, 8],
                 horizontal=True)
        ui.param("checkbox", "Fill holes in the kept component", "cleanup", "fill_holes")
        ui.other_params("cleanup", ["kernel_size", "min_area_fraction", "connectivity",
                                    "fill_holes"])
        ui.reset_stage_button(["cleanup"])

    o = state.outcome("cleanup")
    fo = state.outcome("face")

    def kept_view(oc):
        if not oc.ok("cleanup"):
            return None
        wk = state.work(oc)
        m = wk.maps["cleaned"]
        return (draw.overlay(logic.fit_width(wk.image, ui.DISPLAY_SIDE), ui.fit_mask(m),
                                   (40, 230, 90), 0.5, dim_outside=0.5), f"kept {ui.share(m)}")

    with page.view:
        ui.status(o, ["skin", "cleanup"])
        if o.ok("cleanup"):
            m = o.a.maps
            keep = fo.a.face.label if fo.ok("face") and fo.a.face is not None else None
            comps = o.a.info.get("components", [])
            if keep is None and comps:
                keep = comps[0].get("label")
            cols = st.columns(4)
            steps = [("skin", "1. skin mask"), ("opened", "2. opened"), ("closed", "3. closed"),
                     ("cleaned", "5. kept, small removed, holes filled")]
            for col, (name, cap) in zip(cols, steps, strict=True):
                with col:
                    if name in m:
                        ui.show(m[name], f"{cap}: {ui.share(m[name])}", side=360)
            c1, c2 = st.columns(2)
            with c1:
                if "labels" in m:
                    n = int(m["labels"].max(initial=0))
                    ui.show(draw.labels_picture(m["labels"], keep),
                            f"4. {n} components (8-connected); the kept one in green")
            with c2:
                ui.show(kept_view(o)[0], "The kept region over the photo")
            if comps:
                st.markdown("**Components, largest first** (boxes in pixels of the working copy)")
                df = pd.DataFrame([{"label": c.get("label"), "area (px)": c.get("area"),
                                    "bbox (x0, y0, x1, y1)": str(tuple(c.get("bbox", ()))),
                                    "kept": "yes" if c.get("label") == keep else ""}
                                   for c in comps[:12]])
                st.dataframe(df, hide_index=True, width="stretch")
        ui.compare_modes("cleanup", "cleanup", kept_view, what="kept region")

    page.finish(o, ["cleanup"])


cleanup_page()
