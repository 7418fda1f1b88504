# ---
# jupyter:
#   jupytext:
#     formats: ipynb,src//py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#       jupytext_version: 1.19.8
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 00 · Overview: a new facial expression from one neutral photo
#
# These notebooks walk through **Sheu, Hsieh & Shou (2014), "Automatic Generation of Facial
# Expression Using Triangular Geometric Deformation"** (J. Appl. Res. Technol. 12(6)), as
# implemented by the `facegen` library. The method has two halves:
#
# 1. **Analysis** (find the face and its feature points), in stages:
#    `skin` (Eq. 1–6) → `cleanup` (morphology, section 2.2) → `face` (the face ellipse) →
#    `maps` (EyeMap Eq. 7, Canny, lip colour Eq. 8–9, MouthMap Eq. 10, Sobel) →
#    `eyes`, `brows`, `mouth`, `nose` (the rules of section 3.1) → `corrections` (Table 1).
# 2. **Deformation**: predefined triangles over the organs, moved by the amounts of Tables 2–5,
#    and a backward warp with bicubic interpolation (Eq. 11–13).
#
# No learning is involved: every step is a colour rule, a morphological operation or a piece of
# geometry, which is why every step can be looked at. That is what these notebooks do:
#
# | notebook | stage |
# |---|---|
# | 01_skin_colour | Eq. 1–6: which pixels are skin |
# | 02_noise_filtering | opening, closing, labelling: one face blob |
# | 03_face_region | the face width, the 1.1 ellipse, the neck |
# | 04_eyes_and_brows | EyeMap (Eq. 7), Canny, the eye and brow rules |
# | 05_mouth_and_nose | lip colour (Eq. 8–9), MouthMap (Eq. 10), nostrils, wings, bridge |
# | 06_triangles_and_warp | triangles, the (t, s) mapping, bicubic kernel (Eq. 11–13) |
# | 07_expressions | Tables 2–5: frown, brow raise, mouth corners, happy/sad/angry/tired |
# | 08_where_it_fails | the paper's own failure cases, measured |
#
# Run the cells from the top. Cells marked **▶ Try it** start with a parameter you can change.

# %% tags=["setup"] jupyter={"source_hidden": true}
# Setup: facegen, and facegen.draw for the pictures (every formula and every drawing is facegen's).
import os

import numpy as np
import pandas as pd
import plotly.express as px
import plotly.graph_objects as go
from IPython.display import display
from PIL import Image

import facegen
from facegen import draw

pd.set_option("display.precision", 2)
FIGS = os.environ.get("FACEGEN_NB_FIGS")  # set it to a folder to also save every picture


def show(*panels, titles=(), height=240, save=None):
    """Show pictures and maps side by side, each `height` px high, titled (facegen.draw.strip)."""
    sheet = draw.strip(panels, titles=titles, height=height)
    if FIGS and save:
        facegen.save_image(os.path.join(FIGS, f"{save}.png"), sheet)
    display(Image.fromarray(sheet))


# %% [markdown]
# ## The whole pipeline in one call
#
# `facegen.analyze` runs every stage; `facegen.default_face()` is scikit-image's astronaut
# photo (Eileen Collins, public domain, 512 × 512).

# %%
img = facegen.default_face()
a = facegen.analyze(img, partial=True)   # partial: a feature that is not found is recorded, not raised
print("stages run:", a.done)
print("points found:", len(a.points), "| problems:", [str(e) for e in a.errors] or "none")
show(img, draw.draw_points(img, a.points), draw.crop(draw.draw_points(img, a.points, radius=2), a.face.bbox, pad=10),
     titles=("input", "feature points", "the face"), height=300, save="00_points")

# %% [markdown]
# Each stage took a few milliseconds; `a.timings` has the seconds per stage:

# %%
pd.DataFrame({"ms": {k: 1000 * v for k, v in a.timings.items()}}).T

# %% [markdown]
# ## One stage at a time
#
# `facegen.start` makes an empty analysis and `facegen.run_stage` runs one stage on a copy, so
# each stage's maps can be inspected (and a later stage re-run with other parameters without
# recomputing the earlier ones). Each stage *adds* maps:

# %%
step = facegen.start(img)
rows = []
for name in facegen.STAGES:
    before = set(step.maps)
    step = facegen.run_stage(step, name)
    rows.append({"stage": name, "new maps": ", ".join(sorted(set(step.maps) - before)),
                 "points so far": len(step.points)})
pd.DataFrame(rows)

# %%
show(step.maps["skin"], step.maps["cleaned"], step.maps["face_mask"],
     draw.crop(step.maps["eyemap"], a.face.bbox), draw.crop(step.maps["mouthmap"], a.face.bbox),
     titles=("skin (01)", "cleaned (02)", "face (03)", "EyeMap (04)", "MouthMap (05)"),
     height=200, save="00_stages")

# %% [markdown]
# ## The feature points
#
# The points follow MPEG-4's feature points (the paper's Figure 3). Side `r` is the person's
# right (the left of the picture). `a.points.to_frame()` lists them with where they came from:

# %%
a.points.to_frame().head(12)   # x right, y down, in pixels

# %% [markdown]
# ## A new expression
#
# `facegen.generate` builds the organ triangles from the points, moves them by an expression of
# Tables 2–5 and warps the image (notebooks 06 and 07). A wrong point can make a triangle fold;
# then generate raises `MeshError`, naming the point, rather than return a broken picture.

# %% [markdown]
# ### ▶ Try it: change the expression and its intensity

# %%
EXPRESSION = "happy"      # one of facegen.EXPRESSIONS: happy, sad, angry, tired, frown, ...
INTENSITY = 1.0           # 0 = no change, 1 = the paper's amounts, at most 1.5

print(list(facegen.EXPRESSIONS))
try:
    r = facegen.generate(img, a.points, expression=EXPRESSION, intensity=INTENSITY)
    show(draw.crop(img, a.face.bbox, pad=10), draw.crop(r.image, a.face.bbox, pad=10),
         titles=("neutral", f"{EXPRESSION} x {INTENSITY}"), height=300, save="00_generate")
except facegen.MeshError as exc:
    print("MeshError on the astronaut's detected points:", exc)
    print("The same expression on a synthetic face, whose points are exact:")
    f0 = next(iter(facegen.synthetic.load_set("easy")))
    r = facegen.generate(f0.image, f0.points, expression=EXPRESSION, intensity=INTENSITY)
    (cx, cy), (ax, ay) = f0.ellipse["center"], f0.ellipse["axes"]
    fbox = (cx - 1.3 * ax, cy - 1.2 * ay, cx + 1.3 * ax, cy + 1.2 * ay)
    show(draw.crop(f0.image, fbox), draw.crop(r.image, fbox), titles=("neutral", f"{EXPRESSION} x {INTENSITY}"),
         height=300, save="00_generate")

# %% [markdown]
# ## The bundled synthetic faces
#
# `data_synthetic/` holds 40 drawn faces whose feature points are known *exactly* (no human
# clicking), so that every stage can be measured. `easy` faces are what the paper's rules were
# made for; each `hard` face carries one or two of the failure cases named in the paper's
# conclusions (notebook 08).

# %%
easy = next(iter(facegen.synthetic.load_set("easy")))
hard = list(facegen.synthetic.load_set("hard"))[1]
show(draw.draw_points(easy.image, easy.points, color=(0, 160, 255)), easy.mask,
     draw.draw_points(hard.image, hard.points, color=(0, 160, 255)),
     titles=(f"{easy.name} with its true points", "its true face mask",
             f"{hard.name}: {', '.join(hard.params.cases)}"), height=260, save="00_synthetic")

# %% [markdown]
# How close are the found points to the truth? `facegen.evaluate.score` gives the
# normalised mean error (NME: mean distance / outer-eye-corner distance, in %) per group:

# %%
found = facegen.analyze(easy.image, partial=True)
pd.DataFrame(facegen.evaluate.score(found.points, easy.points)["groups"]).T

# %% [markdown]
# ## Exercises
#
# 1. Run `facegen.analyze` on the hard face above (`hard.image`). Which stage gives up, or which
#    group of points has the largest NME? Keep the answer for notebook 08.
# 2. `facegen.Params()` holds every number of the paper. Print `facegen.Params().to_json()` and
#    find the three numbers of Eq. 6 (the Cb/Cr hair filter).
