"""Triangles: each organ's triangles as the paper draws them (Figures 4b, 6, 9) and ours apart,
before and after the deformation, folded triangles marked; one pixel of the warp step by step."""

import cv2
import logic
import numpy as np
import pandas as pd
import state
import streamlit as st
import ui

from facegen import draw
from facegen.deformation import explain
from facegen.errors import FaceGenError, MeshError

t0 = ui.page(
    "Triangles",
    "The deformation works on **predefined triangles per organ**, not on a triangulation of "
    "the whole face: the **brows** (Figure 6), the **eyes and eyelids** (Figure 9: the eyelid "
    "triangles join the brow start/end, the eye corner and the eye's upper point, so the eye "
    "white shrinks when the lid closes) and the **mouth** (Figure 4b, split along the lip line "
    "through the mouth centre), each drawn in its colour. The Table 1 correction points wrap "
    "each organ so that the skin around it moves too. Drawn thinner, and apart: what is "
    "**ours** (not in the paper): the nose and cheek triangles that join the organs into one "
    "mesh, the fixed points above the brows and beside the mouth corners (hollow squares), "
    "and the ring of fixed anchors that lets the movement fade out. A displacement that turns "
    "a triangle inside out (**folds** it) is refused: it is marked red.",
    equations=[("A triangle folds when its signed area changes sign:",
                r"\begin{gathered}S(ABC)=\tfrac12\left[(B-A)\times(C-A)\right]\\"
                r"\operatorname{sign}S(ABC)\ne\operatorname{sign}S(A'B'C')\end{gathered}"),
               ("**Eq. 11**, P lies in ABC when the three sub-triangles fill it exactly:",
                r"S(PAB)+S(PBC)+S(PCA)=S(ABC)"),
               ("Section 2.4: (t, s) in the deformed triangle, the same (t, s) in the original:",
                r"\overrightarrow{AP}=t\,\overrightarrow{AB}+s\,\overrightarrow{AC}\;\Rightarrow"
                r"\;P'=A'+t\,\overrightarrow{A'B'}+s\,\overrightarrow{A'C'}"),
               ("**Eq. 12-13**, the 16 taps around P' (a = -1 in the paper):",
                r"P=\sum_{m=-1}^{2}\sum_{n=-1}^{2}X_{x_0+m,\,y_0+n}\,h_c(m-d_x)\,h_c(n-d_y)")],
    expanded=False,
)

o = state.outcome("corrections")
pts, origin = state.points(o)
img = state.image()
ss = st.session_state
expr, intensity, disp = ss["expression"], float(ss["intensity"]), dict(ss["displacements"])
st.caption(f"Deformation from the Expression page: **{expr.replace('_', ' ')}** at "
           f"{intensity:.2f}, {len(logic.nonzero_displacements(disp))} points moved by hand "
           f"(points: {origin}).")

st.caption("This page draws the paper's organ triangles (Figures 4b, 6, 9; "
           "`WarpParams.fade = 0`). The Expression page's default deformation is the faded "
           "field, which moves the same points with no organ triangles and no seam at their "
           "border; the Paper mode (sidebar) warps with these triangles everywhere.")
result, mesh_objs, dst_xy, fold_names, gen_s, gen_error = None, {}, {}, None, 0.0, ""
try:
    result, gen_s = state.generate(pts, expr, intensity, disp, warp={"fade": 0.0})
    mesh_objs = dict(result.meshes)
    dst_xy = {k: t.dst for k, t in result.transforms.items()}
except MeshError as exc:
    fold_names = tuple(exc.triangle) if getattr(exc, "triangle", None) else None
    gen_error = str(exc)
    st.warning(f"{exc}. The triangle to blame is marked red on the source mesh; lower the "
               "intensity or the point's slider on the Expression page, or correct the points "
               "on the Points page.")
except FaceGenError as exc:
    st.warning(f"The deformation gave up: {exc}")
except Exception as exc:  # a bug in the warp must not take the page down
    st.error(f"The deformation failed unexpectedly: {type(exc).__name__}: {exc}")

if not mesh_objs:
    try:
        from facegen.deformation.mesh.build import build_meshes

        wp = state.params().warp
        kw = {k: getattr(wp, k) for k in ("ring_scale", "ring_pad", "ring_points",
                                          "brow_headroom", "cheek_reach", "chin_headroom",
                                          "contour_scale", "contour_band") if hasattr(wp, k)}
        mesh_objs = build_meshes(dict(pts.with_corrections(overwrite=False)), img.shape, **kw)
    except MeshError as exc:
        if str(exc) != gen_error:
            st.warning(f"The organ meshes cannot be built from these points: {exc}")
    except Exception as exc:
        st.error(f"Building the meshes failed unexpectedly: {type(exc).__name__}: {exc}")

if not mesh_objs:
    ui.status(o, ["face", "maps", "eyes", "brows", "mouth", "nose"])
    ui.timings(o, ["corrections"], t0)
    st.stop()

all_xy = np.vstack([m.xy for m in mesh_objs.values()])
t_zoom, t_paper = st.columns(2)
with t_zoom:
    zoom_on = st.toggle("Zoom to the meshes", value=True, key="tri_zoom")
with t_paper:
    paper_only = st.toggle("The paper's triangles only", value=False, key="tri_paper",
                           help="Only the brows (Figure 6), eyes and eyelids (Figure 9) and "
                                "mouth (Figure 4b): none of the nose, cheek and anchor-ring "
                                "triangles we add.")
if zoom_on:
    view = logic.face_view(None, img.shape, side=ui.DISPLAY_SIDE, margin=0.08, points_xy=all_xy)
else:
    view = logic.face_view(None, img.shape, side=ui.DISPLAY_SIDE)
left = logic.render_view(img, view)
right = logic.render_view(result.image, view) if result is not None else None
tables = []
for organ, m in mesh_objs.items():
    tri = np.asarray(m.triangles)
    bad = np.zeros(len(tri), bool)
    if fold_names and all(n in m.names for n in fold_names):
        want = sorted(m.names.index(n) for n in fold_names)
        bad = np.array([sorted(t) == want for t in tri.tolist()])
    dxy = dst_xy.get(organ)
    moved = None
    if dxy is not None:
        bad |= logic.folded(m.xy, dxy, tri,
                               min_area_fraction=state.params().warp.min_area_fraction)
        moved = np.linalg.norm(dxy - m.xy, axis=1)[tri].max(axis=1) > 1e-6
        right = draw.draw_mesh(right, m, dxy, paper_only=paper_only, scale=view.scale,
                               origin=view.box[:2], fill_moved=moved, bad=bad)
    left = draw.draw_mesh(left, m, paper_only=paper_only, scale=view.scale,
                          origin=view.box[:2], bad=bad)
    table = explain.organ_table(m, dxy)
    if len(mesh_objs) > 1:
        table.insert(0, "mesh", organ)
    tables.append(table)

c1, c2 = st.columns(2)
with c1:
    ui.show(left, "Source triangles over the photo, each organ in its colour (white dots: the "
                  "paper's points; hollow squares: ours)")
with c2:
    if right is not None:
        ui.show(right, "Deformed triangles over the result (tinted: moved triangles)")
    else:
        st.caption("No deformed mesh: set an expression on the Expression page.")
table = pd.concat(tables, ignore_index=True)
if paper_only:
    table = table[table["paper"]]
st.dataframe(table, hide_index=True, width="stretch",
             column_config={"largest_area_change": st.column_config.NumberColumn(
                 "largest area change", format="percent",
                 help="S(ABC) / S(A'B'C') - 1 of the organ's triangle that changed most")})
with st.expander("The triangles, by point names and organ"):
    for organ, m in mesh_objs.items():
        organs = explain.organ_of_triangles(m)
        rows = [(*names, explain.ORGANS[k].label, explain.ORGANS[k].figure)
                for names, k in zip(m.triangle_names, organs, strict=True)
                if explain.ORGANS[k].paper or not paper_only]
        st.markdown(f"**{organ}**: {len(rows)} triangles ({len(m.anchors)} fixed ring anchors)")
        st.dataframe(pd.DataFrame(rows, columns=["A", "B", "C", "organ", "figure"]),
                     hide_index=True, height=220)

# --- one pixel, step by step -----------------------------------------------------------------
st.subheader("One pixel, step by step")
if result is None or not any(t.moved.any() for t in result.transforms.values()):
    st.info("No triangle moves: set an expression and an intensity on the Expression page, "
            "then click a pixel of a moved triangle here.")
    ui.timings(o, ["corrections"], t0, extra={"warp (generate)": gen_s} if result else None)
    st.stop()

params = state.params()
rows_, cols_, tri_ = explain.moved_pixels(result, next(iter(result.transforms)))
if "px_x" not in ss or "px_y" not in ss:
    # start at the middle pixel of the triangle that moved most
    tr0 = next(iter(result.transforms.values()))
    k0 = int(np.argmax(np.abs(tr0.dst - tr0.src)[tr0.triangles].sum(axis=(1, 2))))
    inside = np.flatnonzero(tri_ == k0)
    q = inside[len(inside) // 2] if inside.size else len(rows_) // 2
    ss["px_x"], ss["px_y"] = int(cols_[q]), int(rows_[q])
pick, steps = st.columns([1, 1], gap="large")
with pick:
    st.markdown("Click a pixel of a tinted (moved) triangle in the result, or type it.")
    shown = right if right is not None else left
    px, py = int(ss["px_x"]), int(ss["px_y"])
    pv = view.to_view((px, py))
    marked = draw.draw_points(shown, {"P": (round(pv[0]), round(pv[1]))}, (255, 255, 255),
                              marker="cross", radius=4.5)
    clicked = None
    try:
        from streamlit_image_coordinates import streamlit_image_coordinates

        clicked = streamlit_image_coordinates(marked, key="px_click", width="stretch",
                                              image_format="JPEG", jpeg_quality=90,
                                              cursor="crosshair")
    except ImportError:
        ui.show(marked, "The result (pip install streamlit-image-coordinates to click it)")
    if clicked and clicked.get("unix_time") != ss.get("px_click_seen"):
        ss["px_click_seen"] = clicked.get("unix_time")
        k = marked.shape[1] / float(clicked.get("width") or marked.shape[1])
        x_img = view.box[0] + clicked["x"] * k / view.scale
        y_img = view.box[1] + clicked["y"] * k / view.scale
        ss["px_x"] = int(np.clip(round(x_img), 0, img.shape[1] - 1))
        ss["px_y"] = int(np.clip(round(y_img), 0, img.shape[0] - 1))
        st.rerun()
    cx, cy = st.columns(2)
    cx.number_input("pixel x", 0, img.shape[1] - 1, step=1, key="px_x")
    cy.number_input("pixel y", 0, img.shape[0] - 1, step=1, key="px_y")

with steps:
    try:
        e = explain.explain_pixel(img, result, (int(ss["px_x"]), int(ss["px_y"])),
                                  params=params)
    except FaceGenError as exc:
        st.warning(str(exc))
        e = None
    if e is not None:
        info = explain.ORGANS[e.organ]
        A, B, C = e.deformed
        A2, B2, C2 = e.original
        ar = e.areas
        st.markdown(
            f"**P = ({e.x}, {e.y})** is in triangle {e.triangle} of the {info.label} "
            f"({info.figure}): `{e.names[0]}`, `{e.names[1]}`, `{e.names[2]}`.\n\n"
            f"1. **Deformed ABC**: A ({A[0]:.2f}, {A[1]:.2f}), B ({B[0]:.2f}, {B[1]:.2f}), "
            f"C ({C[0]:.2f}, {C[1]:.2f}). **Eq. 11**: S(PAB) + S(PBC) + S(PCA) = "
            f"{ar['PAB']:.2f} + {ar['PBC']:.2f} + {ar['PCA']:.2f} = "
            f"{ar['ABC'] + ar['excess']:.2f} = S(ABC): P is inside.\n"
            f"2. **AP = t AB + s AC**: t = {e.t:.4f}, s = {e.s:.4f}.\n"
            f"3. **Original A'B'C'**: A' ({A2[0]:.2f}, {A2[1]:.2f}), B' ({B2[0]:.2f}, "
            f"{B2[1]:.2f}), C' ({C2[0]:.2f}, {C2[1]:.2f}); P' = A' + t A'B' + s A'C' = "
            + (f"**({e.source_xy[0]:.3f}, {e.source_xy[1]:.3f})**.\n" if e.mode == "triangles"
               else f"({e.affine_xy[0]:.3f}, {e.affine_xy[1]:.3f}) in the paper; the "
               f"**smooth** mode (not the paper) takes P + d(P), its C1 displacement "
               f"d = ({e.displacement[0]:.3f}, {e.displacement[1]:.3f}): "
               f"**({e.source_xy[0]:.3f}, {e.source_xy[1]:.3f})**.\n")
            + f"4. **Eq. 12-13** ({e.kernel}"
            + (f", a = {e.a:g}" if e.kernel == "bicubic" else "")
            + f"): the 4 x 4 taps at columns {e.cols[0]}-{e.cols[-1]}, rows "
            f"{e.rows[0]}-{e.rows[-1]}, (dx, dy) = ({float(e.frac[0]):.3f}, "
            f"{float(e.frac[1]):.3f}); "
            f"weights h(m - dx) h(n - dy) below, summing to {e.weights.sum():.4f}.")
        st.markdown("**Sum of the 16 weighted taps** (R, G, B): "
                    + ", ".join(f"{v:.3f}" for v in e.total))
        k = st.columns(2)
        k[0].metric("Rounded", ", ".join(str(int(v)) for v in e.value))
        k[1].metric("generate wrote", ", ".join(str(int(v)) for v in e.output))
        if e.matches:
            st.success("The recomputed value is the output pixel, exactly.")
        else:
            st.warning(f"One level apart: generate sampled with {e.sampler} (cv2.remap adds "
                       "the same 16 products in its own order, with fused multiply-adds).")

if e is not None:
    g1, g2, g3 = st.columns(3)

    def _zoom(rgb, tri_xy, mark_xy, color):
        """A crop around a triangle, 8x, with the triangle and a marked point."""
        lo = np.floor(np.minimum(tri_xy.min(0), mark_xy) - 4).astype(int)
        hi = np.ceil(np.maximum(tri_xy.max(0), mark_xy) + 4).astype(int)
        lo = np.maximum(lo, 0)
        hi = np.minimum(hi, [rgb.shape[1] - 1, rgb.shape[0] - 1])
        z = 360 / max(hi[0] - lo[0] + 1, hi[1] - lo[1] + 1)
        crop = cv2.resize(rgb[lo[1]:hi[1] + 1, lo[0]:hi[0] + 1], None, fx=z, fy=z,
                          interpolation=cv2.INTER_NEAREST)
        p = (np.vstack([tri_xy, mark_xy]) - lo + 0.5) * z
        crop = draw.draw_triangles(crop, p[None, :3], color, thickness=2)
        for q, name in zip(p[:3], "ABC", strict=True):
            crop = draw.draw_text(crop, (int(q[0]) + 4, int(q[1]) - 4), name, outline=True)
        return draw.draw_points(crop, {"P": (int(p[3, 0]), int(p[3, 1]))}, (255, 0, 0),
                                marker="cross", radius=4)

    with g1:
        ui.show(_zoom(result.image, e.deformed, np.array([e.x, e.y], float), info.color),
                "Deformed triangle ABC in the result, with P (red)")
    with g2:
        ui.show(_zoom(img, e.original, e.source_xy, info.color),
                "Original triangle A'B'C' in the photo, with P' (its source, red)")
    with g3:
        cell = 64
        nb = cv2.resize(e.taps, None, fx=cell, fy=cell, interpolation=cv2.INTER_NEAREST)
        nb = np.ascontiguousarray(nb[..., :3]) if nb.ndim == 3 else nb
        for j in range(4):
            for i in range(4):
                wv = e.weights[j, i]
                lum = float(np.mean(e.taps[j, i]))
                ink = (0, 0, 0) if lum > 128 else (255, 255, 255)
                nb = draw.draw_text(nb, (i * cell + 4, j * cell + 38), f"{wv:+.3f}", ink,
                                    scale=0.42)
        q = ((e.sample_xy - np.array([e.cols[0], e.rows[0]], np.float32)) + 0.5) * cell
        nb = draw.draw_points(nb, {"P'": (int(q[0]), int(q[1]))}, (255, 0, 0), marker="cross",
                              radius=4)
        ui.show(nb, "The 4 x 4 taps around P' (red cross) with their Eq. 13 weights")
    st.dataframe(e.tap_table(), hide_index=True, width="stretch", height=300)

ui.timings(o, ["corrections"], t0, extra={"warp (generate)": gen_s} if result else None)
