"""Export: the result image, the points, the parameters, the expression, every map."""

import json

import cv2
import logic
import state
import streamlit as st
import ui

from facegen.errors import FaceGenError

t0 = ui.page(
    "Export",
    "Everything the workbench computed, as files. The **parameters JSON** loads back on the "
    "Input page (and in the CLI: `facegen analyze --params`), the **points** as JSON or CSV "
    "drive `facegen generate --points`, the **expression recipe** (the preset scaled by the "
    "intensity) is what `facegen generate --expression` reads, and the **zip** holds every "
    "intermediate map as a picture and as raw numbers (`.npy`), so each stage can be studied "
    "outside the app.",
)

o = state.outcome("corrections")
pts, origin = state.points(o)
img = state.image()
ss = st.session_state
name = ss["image_name"].replace("/", "_").replace(" ", "_")
expr, intensity, disp = ss["expression"], float(ss["intensity"]), dict(ss["displacements"])
expression = {"image": ss["image_name"], "expression": expr, "intensity": intensity,
              "displacements": {k: list(v) for k, v in
                                logic.nonzero_displacements(disp).items()},
              "params": state.params().to_dict()["warp"]}

result = None
try:
    if len(pts):
        result, _ = state.generate(pts, expr, intensity, disp)
except (FaceGenError, ImportError, AttributeError, NotImplementedError) as exc:
    st.warning(f"No result image to export: {exc}")
except Exception as exc:
    st.error(f"The deformation failed unexpectedly: {type(exc).__name__}: {exc}")

c1, c2 = st.columns(2, gap="large")
with c1:
    st.subheader("Result")
    if result is not None:
        ui.show(result.image, f"{expr.replace('_', ' ')} at {intensity:.2f}", side=420)
        ok, png = cv2.imencode(".png", cv2.cvtColor(result.image, cv2.COLOR_RGB2BGR))
        st.download_button("Result image (PNG)", png.tobytes(), f"{name}_{expr}.png",
                           "image/png", on_click="ignore", icon=":material/image:")
    recipe = None
    if expr != "none":
        try:
            import facegen

            recipe = facegen.EXPRESSIONS[expr].scaled(intensity, name=f"{expr}_{intensity:g}")
        except (ImportError, AttributeError, KeyError):
            recipe = None
    if recipe is not None:
        st.download_button("Expression recipe (JSON, for the command line)",
                           recipe.to_json(), f"{name}_{expr}.json", "application/json",
                           on_click="ignore", icon=":material/mood:",
                           help="`facegen generate PHOTO --expression FILE.json` applies it "
                                "to another photo.")
    st.download_button("This deformation (JSON: preset, intensity, pixel moves)",
                       json.dumps(expression, indent=2), f"{name}_expression.json",
                       "application/json", on_click="ignore", icon=":material/tune:")
with c2:
    st.subheader("Analysis")
    if len(pts):
        st.download_button("Points (JSON)", pts.to_json(), f"{name}_points.json",
                           "application/json", on_click="ignore", icon=":material/data_object:")
        st.download_button("Points (CSV)", pts.to_csv(), f"{name}_points.csv", "text/csv",
                           on_click="ignore", icon=":material/table:")
        n_manual = sum(m.source == "manual" for m in pts.meta.values())
        st.caption(f"{len(pts)} points, from {origin}"
                   + (f"; {n_manual} placed by hand (source *manual* in the files)."
                      if n_manual else "."))
    else:
        st.caption("No points to export yet.")
    st.download_button("Parameters (JSON, loadable on the Input page)", state.params().to_json(),
                       f"{name}_params.json", "application/json", on_click="ignore",
                       icon=":material/tune:")
    maps = dict(o.a.maps)
    extra = {"params.json": state.params().to_json().encode(),
             "expression.json": json.dumps(expression, indent=2).encode()}
    if len(pts):
        extra["points.json"] = pts.to_json().encode()
    trace = [{"point": t.point, "rule": t.rule, "action": t.action,
              "x, y": "" if t.xy is None else f"{t.xy[0]:.1f}, {t.xy[1]:.1f}",
              "before": "" if t.before is None else f"{t.before[0]:.1f}, {t.before[1]:.1f}",
              "note": t.note} for t in o.a.trace]
    trace += logic.manual_trace(ss["manual_points"], o.a.points)
    if trace:
        import pandas as pd

        extra["trace.csv"] = pd.DataFrame(trace).to_csv(index=False).encode()
    if result is not None:
        maps["result"] = result.image
    maps["input"] = img
    work_img = getattr(o.a, "work_image", img)
    if work_img.shape != img.shape:  # the maps' own size: the working copy they align with
        maps["working_copy"] = work_img
    if st.toggle("Prepare the zip of every intermediate map", key="export_zip"):
        data = logic.maps_zip(maps, extra)
        st.download_button(f"Every map ({len(maps)} maps, {len(data) / 2**20:.1f} MB zip)", data,
                           f"{name}_maps.zip", "application/zip", on_click="ignore",
                           icon=":material/folder_zip:")
    st.caption("Maps: " + ", ".join(sorted(maps)))

ui.timings(o, ["corrections"], t0)
