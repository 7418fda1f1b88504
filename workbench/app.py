"""The facegen workbench (Streamlit). This file only routes; each page is a file in app_pages/.

Run it with ``make workbench`` or ``facegen workbench [IMAGE]`` (the image is passed in the
environment variable ``FACEGEN_IMAGE``; the default face is scikit-image's astronaut).
Session state keys and the per-stage caches are documented in ``workbench/state.py``.
"""

import time

import state
import streamlit as st

_t0 = time.perf_counter()

st.set_page_config(page_title="facegen workbench", page_icon=":performing_arts:", layout="wide")
state.warm_up()           # once per server: the warp's compiled kernels, in the background
state.log_stats()         # once, and only when FACEGEN_STATS_LOG names a file (load runs)

PAGES = {
    "Analysis": [
        st.Page("app_pages/input.py", title="Input", icon=":material/photo_camera:", default=True),
        st.Page("app_pages/skin.py", title="Skin", icon=":material/palette:"),
        st.Page("app_pages/cleanup.py", title="Noise filtering", icon=":material/blur_on:"),
        st.Page("app_pages/face.py", title="Face region", icon=":material/face:"),
        st.Page("app_pages/eyes.py", title="Eyes and brows", icon=":material/visibility:"),
        st.Page("app_pages/mouth.py", title="Mouth and nose", icon=":material/mood_bad:"),
        st.Page("app_pages/points.py", title="Points", icon=":material/scatter_plot:"),
        st.Page("app_pages/tuning.py", title="Tuning", icon=":material/tune:"),
    ],
    "Deformation": [
        st.Page("app_pages/triangles.py", title="Triangles", icon=":material/change_history:"),
        st.Page("app_pages/expression.py", title="Expression",
                icon=":material/sentiment_satisfied:"),
        st.Page("app_pages/export.py", title="Export", icon=":material/download:"),
    ],
}

try:
    st.navigation(PAGES).run()
finally:  # what this run changed is kept for a reload (state.remember)
    state.remember()
    state.note_run(time.perf_counter() - _t0, "app")  # for a load run's log (FACEGEN_STATS_LOG)
