"""Points: every feature point over the photo; click to place one, undo, reset; a table."""

import base64

import cv2
import logic
import pandas as pd
import plotly.graph_objects as go
import state
import streamlit as st
import ui

from facegen.errors import FaceGenError
from facegen.points import GROUPS, POINT_SPECS

t0 = ui.page(
    "Feature points",
    "The rules of the previous pages place the **located points** (white in the paper's "
    "Figure 3); Table 1 then adds **correction points** around the brows, eyes and mouth so "
    "that the deformation of an organ carries its surroundings along. If a rule missed, "
    "**pick the point and click its right place** on the photo (zoom in to place it to a "
    "fraction of a pixel), or type its coordinates into the table: it is marked *manual*, the "
    "correction points around it follow, and it stays where you put it when you move a "
    "threshold. Hover a point in the figure below the table for its MPEG-4 number and rule.",
    equations=[("Table 1, for example the brow centre (1/3 of the way up to the brow top) and "
                "the points below the mouth (2/5 of the way down to the chin):",
                r"x_{bc}=\tfrac12(x_{start}+x_{end}),\quad y_{bc}=y_{line}+\tfrac13(y_{top}-"
                r"y_{line}),\qquad y_{mb}=y_{lip\,low}+\tfrac25(y_{chin}-y_{lip\,low})")],
)

o = state.outcome("corrections")
pts, origin = state.points(o)
img = state.image()
if origin.startswith("detected"):
    ui.status(o, ["face", "maps", "eyes", "brows", "mouth", "nose"])
else:
    st.info(f"These points come from **{origin}**, not from the analysis.")

face = o.a.face if origin.startswith("detected") else None
names = [n for n in POINT_SPECS if n in pts or not POINT_SPECS[n].correction]
base = logic.face_view(face, img.shape, side=900, margin=0.3,
                       points_xy=pts.array() if len(pts) else None)
c1, c2 = st.columns([5, 4], gap="large")   # the table wide enough for name, source, x, y
with c1:
    if not len(pts):
        st.warning("No feature points were found. Fix the stages above, load a points file on "
                   "the Input page (a synthetic face's true points work too), or place the "
                   "points here by hand, one click each.")
    ui.point_picker("points", img, pts, names, base, side=900)
with c2:
    st.markdown("**Every point** (edit x or y to place it by hand; the source becomes "
                "*manual*)")
    frame = pts.to_frame()
    edited = st.data_editor(
        frame, key="points_editor", hide_index=True, height=520, width="stretch",
        disabled=["name", "group", "mpeg4", "source", "rule"],
        # where each point came from beside its name: in a narrow column the last columns
        # are off screen until scrolled
        column_order=[c for c in ("name", "source", "x", "y", "rule", "group", "mpeg4")
                      if c in frame.columns],
        column_config={"x": st.column_config.NumberColumn(format="%.1f", step=0.5,
                                                          width="small"),
                       "y": st.column_config.NumberColumn(format="%.1f", step=0.5,
                                                          width="small"),
                       "source": st.column_config.TextColumn(
                           "source",
                           help="rule (located), correction (Table 1), consistency (the "
                                "face-shape fit replaced it), manual (placed by hand)...")})
    try:
        updates = logic.point_edits(pts, edited)
    except FaceGenError as exc:
        st.error(f"{exc}; the table keeps the last good points.")
        updates = {}
    if updates:
        state.set_manual({**st.session_state["manual_points"], **updates})
        st.rerun()
    manual = st.session_state["manual_points"]
    n_corr = sum(POINT_SPECS[n].correction for n in pts)
    st.caption(f"{len(pts) - n_corr} located and {n_corr} correction points, "
               f"{len(manual)} placed by hand; {len(pts.missing())} located points missing: "
               f"{', '.join(pts.missing()) or 'none'}.")
    if manual:
        st.dataframe(pd.DataFrame(logic.manual_trace(manual, state.base_points(o)[0])),
                     hide_index=True, width="stretch")

ui.compare_modes("points", "corrections", ui.points_render(POINT_SPECS, margin=0.25),
                 what="points")
if len(pts):
    with st.expander("Every point with its name, MPEG-4 number and rule (hover)"):
        view = base
        small = state.view_rgb(view)
        ok, enc = cv2.imencode(".jpg", cv2.cvtColor(small, cv2.COLOR_RGB2BGR),
                               [cv2.IMWRITE_JPEG_QUALITY, 88])
        uri = "data:image/jpeg;base64," + base64.b64encode(enc.tobytes()).decode()
        bx0, by0, bx1, by1 = view.box
        px = 1.0 / view.scale   # image pixels per shown pixel; pixel centres at integer (x, y)
        fig = go.Figure(go.Image(source=uri, x0=bx0 + 0.5 * px - 0.5, y0=by0 + 0.5 * px - 0.5,
                                 dx=px, dy=px, hoverinfo="skip"))
        colors = {"brows": "#ffaa00", "eyes": "#00c8ff", "nose": "#ff50c8", "mouth": "#ff3c3c",
                  "face": "#78ff78"}
        for group in GROUPS:
            for corr in (False, True):
                gnames = [n for n in pts if POINT_SPECS[n].group == group
                          and POINT_SPECS[n].correction == corr]
                if not gnames:
                    continue
                xs, ys = zip(*(pts[n] for n in gnames), strict=True)
                hover = [f"<b>{n}</b><br>{POINT_SPECS[n].paper_name}<br>MPEG-4: "
                         f"{POINT_SPECS[n].mpeg4 or '-'}<br>source: {pts.meta[n].source}"
                         f"<br>rule: {pts.meta[n].rule or '-'}<br>(x, y) = ({pts[n][0]:.1f}, "
                         f"{pts[n][1]:.1f})" for n in gnames]
                fig.add_trace(go.Scatter(
                    x=xs, y=ys, mode="markers", name=f"{group}{' (Table 1)' if corr else ''}",
                    text=hover, hovertemplate="%{text}<extra></extra>",
                    marker={"size": 9 if not corr else 8, "color": colors[group],
                            "symbol": "circle-open" if corr else "circle",
                            "line": {"width": 2 if corr else 1, "color": "black"}}))
        fig.update_xaxes(range=[bx0 - 0.5, bx1 - 0.5], visible=False)
        fig.update_yaxes(range=[by1 - 0.5, by0 - 0.5], visible=False, scaleanchor="x")
        fig.update_layout(height=640, margin={"l": 0, "r": 0, "t": 10, "b": 0},
                          legend={"orientation": "h", "y": -0.02})
        st.plotly_chart(fig, key="points_fig", config={"scrollZoom": True})

ui.timings(o, ["corrections"], t0)
