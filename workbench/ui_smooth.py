"""The Expression page's "Triangles beside smooth" section (issue 13), called with one line.

The paper's piecewise-affine warp (``WarpParams.mode = "triangles"``) creases along every
triangle edge: its Jacobian jumps there. ``"smooth"`` is a C1 Clough-Tocher deformation over
the same points and anchors (facegen.deformation.mesh.SmoothTransform). The section shows the two
side by
side for the current expression, with the crease of each and the share of the tables'
displacement applied. Off (no work) until its toggle.
"""

from __future__ import annotations

import logic
import state
import streamlit as st
import ui

import facegen
from facegen.errors import FaceGenError


def _one(img, pts, expr, intensity, disp, mode):
    params = state.params().replace(warp={"mode": mode, "clamp": True})
    return facegen.generate(img, pts, expression=None if expr == "none" else expr,
                            intensity=float(intensity), displacements=dict(disp) or None,
                            params=params)


def section(img, pts, result, expr, intensity, disp, zoom, *, summary: str = "") -> None:
    """Triangles and smooth side by side (``result``: the page's own; ``summary``: the page's
    line on what was applied, ``logic.deformation_summary``, repeated here)."""
    st.markdown("### Triangles beside smooth")
    if summary:
        st.caption("This result: " + summary)
    if not st.toggle("Show the paper's warp beside the smooth (C1) one", key="w.smooth_cmp"):
        return
    from facegen.deformation.mesh.smooth import crease

    try:
        tri = _one(img, pts, expr, intensity, disp, "triangles")
        smo = _one(img, pts, expr, intensity, disp, "smooth")
    except FaceGenError as exc:
        st.warning(f"The deformation gave up: {exc}")
        return
    cols = st.columns(2)
    for col, r, mode in ((cols[0], tri, "triangles"), (cols[1], smo, "smooth")):
        with col:
            tr = r.transforms.get("face") or next(iter(r.transforms.values()), None)
            c = 0.0 if tr is None or not tr.moved.any() else crease(tr, smooth=mode == "smooth")
            ui.show(logic.render_view(r.image, zoom),
                    f"{mode}: crease {c:.2g} (largest Jacobian jump across an edge); "
                    f"{r.share:.0%} of the tables' displacement")
    st.caption("The paper's warp is affine inside each triangle, so its derivative jumps on "
               "every edge: lines across the cheeks, a kinked chin. The smooth one "
               "interpolates the same point displacements with Clough-Tocher patches (C1), "
               "zero slope at the fixed points and the anchor ring; pixels outside the moved "
               "triangles are the photo's in both.")
