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
# # 05 · Mouth and nose (section 2.3, Eq. 8–10)
#
# ## Lip colour
#
# **Why:** in the (r, g) plane lips lie at the lower edge of the skin locus (redder, less green),
# so the paper shifts the locus's lower parabola up a little and keeps the band between (Eq. 8):
#
# $$-0.776\,r^2 + 0.5601\,r + 0.1766 \;<\; g \;<\; -0.776\,r^2 + 0.5601\,r + 0.2123,$$
#
# and adds an RGB rule (Eq. 9): $R-G>30,\; R-B>30,\; G>20,\; B>20$.
#
# ## MouthMap
#
# Lips are redder than the skin around them. Hsu et al. observed that on the lips $C_r^2$
# responds strongly while the ratio $C_r/C_b$ responds relatively weakly; on skin the two are about
# balanced. Their **MouthMap** (Eq. 10) is therefore large where $C_r^2$ is high *and* exceeds
# $\eta\,C_r/C_b$, with $\eta$ chosen so that the two terms balance on the average face pixel:
#
# $$\text{MouthMap} = C_r^2\,\big(C_r^2 - \eta\, C_r/C_b\big)^2,\qquad
# \eta = 0.95\,\frac{\frac1n\sum_{fg} C_r^2}{\frac1n\sum_{fg} C_r/C_b},$$
#
# with $C_r, C_b$ normalised to [0, 255] and the sums over the face pixels.
#
# > **Misprint.** The paper prints the denominator of $\eta$ as $C_r\,C_b$; Hsu et al. (its
# > ref. [18]) define it as $C_r/C_b$, the same ratio as in the map. facegen follows Hsu.
#
# The MouthMap is binarised, joined with the lip-colour pixels, and the mouth points are read off
# the resulting blob (corners = leftmost/rightmost, top/bottom at the centre column...).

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


# %%
from facegen.analysis.features import maps as fmaps

img = facegen.default_face()
a = facegen.analyze(img, partial=True)
mbox = a.info["mouth_box"]
print("mouth search box", mbox, "| eta of Eq. 10:", round(a.info["mouth_eta"], 3))
show(draw.crop(img, mbox, 10), draw.crop(a.maps["lip_locus"], mbox, 10), draw.crop(a.maps["lip_rgb"], mbox, 10),
     draw.crop(a.maps["mouthmap"], mbox, 10), draw.crop(a.maps["mouth_mask"], mbox, 10),
     draw.crop(draw.draw_points(img, a.points, names=[n for n in facegen.LOCATED_POINTS if n.startswith("mouth")], radius=2), mbox, 10),
     titles=("mouth box", "Eq. 8 lip locus", "Eq. 9 RGB", "MouthMap Eq. 10", "mouth blob", "points"),
     height=150, save="05_mouth")

# %% [markdown]
# ## ▶ Try it: η and the threshold
#
# η sets which chroma ratio counts as "lip". `fmaps.mouth_map` takes the factor (0.95 in the
# paper) or η itself; the map is scaled to [0, 1]. Change them and look at the binarised map.
# (A single threshold keeps only the brightest bits of the lips; the mouth stage therefore also
# keeps weaker pixels connected to them, above `MouthParams.mouthmap_low_threshold`, and adds the
# lip-colour pixels of Eq. 8–9 nearby.)

# %%
ETA_FACTOR = 0.95            # Eq. 10 (Hsu et al.: 0.95)
THRESHOLD = 0.5              # binarisation, share of the MouthMap maximum (MouthParams.mouthmap_threshold)

face = a.maps["face_mask"]
mm, eta = fmaps.mouth_map(img, mask=face, eta_factor=ETA_FACTOR, return_eta=True)
inside = mm * face
print(f"eta = {eta:.3f}")
show(draw.crop(inside, mbox, 30), draw.crop(inside >= THRESHOLD * inside.max(), mbox, 30),
     titles=(f"MouthMap, eta factor {ETA_FACTOR}", f">= {THRESHOLD} x max"), height=220,
     save="05_try")

# %% [markdown]
# ## The nose
#
# The nose lies between the eye line and the upper lip. Three cues, three kinds of point:
#
# * **centre**: the nostrils are the darkest spots of the lower nose; $y$ = the lowest nostril
#   point, $x$ = the midpoint of the two nostrils;
# * **wings**: in the Canny edges, the outermost edge points beside the nostrils (the lowest ones
#   if there are several);
# * **bridge**: on the row halfway between the nose centre and the eye centres, the leftmost and
#   rightmost strong responses of the **vertical Sobel** filter $\partial I/\partial x$ (the sides
#   of the nose ridge are vertical edges).

# %%
nbox = a.info["nose_box"]
nose_names = [n for n in facegen.LOCATED_POINTS if n.startswith("nose")]
show(draw.crop(img, nbox, 10), draw.crop(a.maps["grey"], nbox, 10), draw.crop(a.maps["canny"], nbox, 10),
     draw.crop(np.abs(a.maps["sobel"]), nbox, 10),
     draw.crop(draw.draw_points(img, a.points, names=nose_names, radius=2), nbox, 10),
     titles=("nose box", "grey (nostrils dark)", "Canny (wings)", "|vertical Sobel|", "points"),
     height=170, save="05_nose")
a.points.to_frame().set_index("name").loc[nose_names]

# %% [markdown]
# Judge for yourself: are these where you would put them? The same stages on a synthetic
# face, where the true points are known (blue: truth, red: found), and their error in % of the
# outer-eye-corner distance:

# %%
face = next(iter(facegen.synthetic.load_set("easy")))
found = facegen.analyze(face.image, partial=True)
xs = [face.points[n][0] for n in nose_names]
ys = [face.points[n][1] for n in nose_names]
sbox = (min(xs) - 40, min(ys) - 40, max(xs) + 40, max(ys) + 30)
pic = draw.draw_points(draw.draw_points(face.image, face.points, (0, 160, 255), names=nose_names, radius=3),
                  found.points, names=nose_names, radius=2)
show(draw.crop(pic, sbox), draw.crop(np.abs(found.maps["sobel"]), sbox), draw.crop(found.maps["canny"], sbox),
     titles=("blue truth, red found", "|vertical Sobel|", "Canny"), height=200, save="05_nose_synth")
table = facegen.evaluate.point_table(found.points, face.points)
table.set_index("name").loc[nose_names, ["error_pct"]].T

# %% [markdown]
# ## ▶ Try it: the nostril percentile
#
# The nostrils are "the darkest `dark_percentile` % of the lower nose box" (5 % by default). Re-run
# only the nose stage from a cached analysis and see where the centre goes:

# %%
DARK_PERCENTILE = 5.0        # NoseParams.dark_percentile

before_nose = facegen.analyze(img, until="mouth")
n = facegen.run_stage(before_nose, "nose", params=facegen.Params().replace(nose={"dark_percentile": DARK_PERCENTILE}))
print({k: tuple(round(v, 1) for v in n.points[k]) for k in n.points if k.startswith("nose")})
show(draw.crop(draw.draw_points(img, n.points, names=nose_names, radius=2), nbox, 10), titles=("nose points",),
     height=200)

# %% [markdown]
# ## Exercises
#
# 1. Set `ETA_FACTOR` to 0.5 and then 1.5. Which parts of the face light up in the MouthMap, and
#    why does a factor near 1 (η near the face's mean ratio) single out the lips?
# 2. On a synthetic easy face (`next(iter(facegen.synthetic.load_set("easy")))`), measure the
#    mouth and nose NME with `facegen.evaluate.score(found.points, face.points)` for
#    `DARK_PERCENTILE` 2, 5 and 15.
