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
# # 03 · The face region (sections 2.3 and 3.1, and the Conclusions)
#
# **Why:** the largest skin blob holds the face *and* the neck (both are skin). The paper tried
# the chin contour (Canny) to cut them apart, but found it broken by shadows and beards, and
# uses face **proportions** instead:
#
# * the **face width** $w$ is the widest row of the blob (at the ears);
# * the **face length** is $\ell = 1.1\,w$ (the paper measured 1.3 with hair, 1.1 once hair is
#   removed, 1.05 with a covered forehead);
# * an ellipse with semi-axes $(w/2, \ell/2)$, hung from the blob's top edge, bounds the face:
#
# $$\left(\frac{x-c_x}{w/2}\right)^2 + \left(\frac{y-c_y}{\ell/2}\right)^2 \le 1 ,\qquad
# c_y = \text{top} + \ell/2 ;$$
#
# * below the ellipse is neck.
#
# Then, from the Conclusions: when the largest blob is a skin-coloured backdrop, the **skin ratio**
# inside its ellipse is low, so the next-largest blobs are tried in order of size.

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
from facegen.analysis import face_region
from facegen.params import FaceRegionParams

img = facegen.default_face()
a = facegen.analyze(img, until="cleanup")
blob = a.maps["cleaned"]
width, row, left, right = face_region.face_width(blob)   # blob: the default cleanup (notebook 02)
center, axes = face_region.face_ellipse(blob, aspect_ratio=1.1)
face_part, neck_part = face_region.neck_cut(blob, int(center[1] + axes[1]))
ratio = face_region.skin_ratio(a.maps["skin"], center, axes)
print(f"widest row {row}: columns {left}..{right}, width {width} px")
print(f"ellipse centre ({center[0]:.1f}, {center[1]:.1f}), semi-axes ({axes[0]:.1f}, {axes[1]:.1f}); "
      f"skin ratio inside {ratio:.2f}")
pic = draw.draw_ellipse(draw.overlay(img, neck_part, (0, 120, 255)), center, axes)
show(blob, pic, face_part, titles=("largest blob", "paper's ellipse (neck in blue)", "face part"),
     height=280, save="03_paper")

# %% [markdown]
# The astronaut's neck is hidden by her collar, so her blob ends at the chin. On a synthetic
# face the neck shows, and the width of the blob row by row tells the story: it grows to the
# ears, shrinks along the jaw and then stays about constant down the neck.
# `face_region.row_extents` gives the left and right column of every row:

# %%
face = next(iter(facegen.synthetic.load_set("easy")))
fblob = facegen.analyze(face.image, until="cleanup").maps["cleaned"]
f_width, f_row, _, _ = face_region.face_width(fblob)
f_center, f_axes = face_region.face_ellipse(fblob, aspect_ratio=1.1)
junction = face_region.neck_junction(fblob)
lft, rgt = face_region.row_extents(fblob)
rows = np.flatnonzero(lft >= 0)
widths = pd.DataFrame({"row": rows, "width": (rgt - lft + 1)[rows]})
fig = px.line(widths, x="row", y="width", title=f"{face.name}: blob width per row", width=640, height=340)
fig.add_vline(x=f_row, line_dash="dot", annotation_text="widest row")
fig.add_vline(x=f_center[1] + f_axes[1], line_dash="dash", annotation_text="1.1 ellipse bottom",
              annotation_position="bottom right")
if junction is not None:
    fig.add_vline(x=junction, line_color="green", annotation_text="jaw/neck junction",
                  annotation_position="bottom left")
    print(f"the 1.1 ellipse ends {f_center[1] + f_axes[1] - junction:.0f} rows below the jaw/neck junction")
fig.update_layout(margin={"t": 50, "b": 40})
fig.show()
pic = draw.draw_ellipse(draw.overlay(face.image, fblob & ~face.mask, (0, 120, 255)), f_center, f_axes)
show(pic, titles=("1.1 ellipse; blue: blob that is not face (ears, neck)",), height=300, save="03_neck")

# %% [markdown]
# Where the 1.1 ellipse ends below the jaw/neck junction, the neck between the two counts as
# face. That is what facegen's `neck_mode="junction"` departure (below) is for.

# %% [markdown]
# ## What facegen changes, and why
#
# The paper's construction is reachable as `face_region.paper_params()`. The defaults depart from
# it in named parameters (see `facegen.analysis.face_region`'s docstring), each because the paper's rule
# failed on the bundled faces:
#
# | parameter | paper | default | why |
# |---|---|---|---|
# | `neck_mode` | `"ellipse"` | `"junction"` | the 1.1 ellipse left the neck in every synthetic face mask |
# | `length_mode` | `"ratio"` (1.1 w) | `"measured"` (top to chin, within 1.05–1.3 w) | 1.1 cut the astronaut's chin off |
# | `margin` | 0 | 0.1 | the widest skin row lies a few pixels inside the jaw line |
# | `reject_frame` | off | on | a skin-coloured backdrop touching three borders is not a face |
#
# Measured on the synthetic easy set against the true face masks (intersection over union):

# %%
N_FACES = 6
paper_p = face_region.paper_params()
rows = []
for f in list(facegen.synthetic.load_set("easy"))[:N_FACES]:
    for name, p in (("paper", paper_p), ("default", facegen.Params())):
        m = facegen.analyze(f.image, p, until="face").maps["face_mask"]
        rows.append({"face": f.name, "params": name,
                     "IoU": (m & f.mask).sum() / (m | f.mask).sum()})
iou = pd.DataFrame(rows).pivot(index="face", columns="params", values="IoU")
iou.loc["mean"] = iou.mean()
iou

# %%
pa = facegen.analyze(img, paper_p, until="face")
da = facegen.analyze(img, until="face")
pic = draw.draw_ellipse(draw.draw_ellipse(img, pa.face.center, pa.face.axes, (255, 60, 60)),
                   da.face.center, da.face.axes, (60, 255, 60))
view = (120, 20, 330, 280)
show(draw.crop(pic, view), draw.crop(draw.overlay(img, pa.maps["face_mask"]), view), draw.crop(draw.overlay(img, da.maps["face_mask"], (0, 200, 0)), view),
     titles=("red: paper, green: default", "paper face_mask", "default face_mask"),
     height=280, save="03_compare")

# %% [markdown]
# With the paper's 3 × 3 element the blond hair is part of the blob (notebook 02), so the
# blob's "top edge" is the top of the hair and the 1.1 ellipse hangs from there: it covers the
# hair and the forehead and stops above the mouth. The defaults start from the hair-free blob and
# measure the length down to the chin.

# %% [markdown]
# ## ▶ Try it: the aspect ratio
#
# The paper chose 1.1 among its measured 1.05 (covered forehead), 1.1 and 1.3 (with hair).
# Change it and watch the ellipse and the IoU of the first easy face:

# %%
ASPECT_RATIO = 1.1           # the paper: 1.1
LENGTH_MODE = "ratio"        # "ratio" (the paper: length = ASPECT_RATIO x width) or "measured"

f = next(iter(facegen.synthetic.load_set("easy")))
p = paper_p.replace(face={"aspect_ratio": ASPECT_RATIO, "length_mode": LENGTH_MODE})
t = facegen.analyze(f.image, p, until="face")
m = t.maps["face_mask"]
print(f"length/width = {t.face.length / t.face.width:.2f}; "
      f"IoU with the true mask {(m & f.mask).sum() / (m | f.mask).sum():.3f}")
show(draw.draw_ellipse(f.image, t.face.center, t.face.axes), draw.mask_difference(f.mask, m),
     titles=("ellipse", "green: extra, red: missed"), height=300, save="03_try")

# %% [markdown]
# ## Exercises
#
# 1. For the first easy face, find the aspect ratio (in `"ratio"` mode) that gives the best IoU.
#    Is it near 1.1? What do the red and green pixels tell you about where the ellipse is wrong?
# 2. Look at `facegen.analyze(img).info["face_candidates"]`: which components did the face stage
#    consider, and what were their skin ratios?
