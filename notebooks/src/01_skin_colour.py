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
# # 01 · Skin colour (section 2.1, Eq. 1–6)
#
# **Why:** the face is the largest patch of skin-coloured pixels, so the first step is a colour
# rule that says, pixel by pixel, "could this be skin?". The rule must not depend much on how
# bright the light is, so the paper works in **normalised colour** (Eq. 1), where a pixel and a
# twice-as-bright copy of it have the same coordinates:
#
# $$r = \frac{R}{R+G+B},\qquad g = \frac{G}{R+G+B},\qquad r+g+b = 1 .$$
#
# A black pixel (R+G+B = 0) has no colour; facegen gives it r = g = 0, which is never skin.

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
from facegen.analysis import skin
from facegen.params import SkinParams

img = facegen.default_face()
r, g, _ = skin.normalized_rgb(img)          # Eq. 1
print("r, g:", r.dtype, r.shape, "| a skin pixel of the cheek:", img[150, 230], "->",
      f"r = {r[150, 230]:.3f}, g = {g[150, 230]:.3f}")

# %% [markdown]
# ## Eq. 2: the skin locus
#
# Skin colours of many people under many lights fall in a crescent of the (r, g) plane
# (Soriano et al. 2000, the paper's ref. [25]) between two parabolas:
#
# $$g_{low}(r) = -0.776\,r^2 + 0.5601\,r + 0.1766 \;<\; g \;<\; g_{up}(r) = -1.3767\,r^2 + 1.0743\,r + 0.1452 .$$
#
# > **Misprint.** The paper prints $g_{up} = -1.376 r^2 + 1.743 r + 1.452$. That parabola is
# > above 1 for every r (and g ≤ 1 always): as an upper bound it rejects nothing, and every
# > colour above the lower parabola would pass. facegen uses Soriano's
# > coefficients and keeps the printed ones as `skin.PRINTED_LOCUS_UPPER`.
#
# The picture below is made by calling `skin.skin_locus_mask` on a grid of (r, g) values (no
# formula is copied here): the white crescent is the locus, the dots are the pixels of the photo.

# %%
grid = np.linspace(0, 1, 301, dtype=np.float32)
R, G = np.meshgrid(grid, grid)
locus = skin.skin_locus_mask(R, G)
printed = skin.skin_locus_mask(R, G, upper=skin.PRINTED_LOCUS_UPPER)
white_disc = ~skin.white_filter_mask(R, G)            # Eq. 3, below
plane = np.where(locus, 0.85, 0.15) + np.where(white_disc, 0.15, 0) - np.where(R + G > 1, 0.1, 0)

rng = np.random.default_rng(0)
sample = rng.choice(img.shape[0] * img.shape[1], 3000, replace=False)
fig = px.imshow(plane, x=grid, y=grid, origin="lower", binary_string=True,  # a PNG, light
                labels={"x": "r", "y": "g"}, title="skin locus (light grey), white disc (white, at r = g = 1/3)")
fig.add_trace(go.Scattergl(x=r.ravel()[sample], y=g.ravel()[sample], mode="markers",
                           marker={"size": 4, "color": [f"rgb({r_},{g_},{b_})" for r_, g_, b_ in img.reshape(-1, 3)[sample].tolist()]},
                           name="photo pixels"))
fig.update_layout(width=700, height=480, legend={"orientation": "h"}, margin={"t": 50, "b": 40},
                  xaxis={"range": [0.1, 0.8], "autorange": False},
                  yaxis={"range": [0.1, 0.55], "autorange": False})
fig.show()
print(f"share of the (r, g) triangle inside the locus: Soriano {locus[R + G <= 1].mean():.1%}, "
      f"printed upper bound {printed[R + G <= 1].mean():.1%}")

# %% [markdown]
# The face's pixels lie in the crescent — but so do the orange suit's (the long orange trail
# at r ≈ 0.5–0.75): in (r, g) orange *is* a skin colour, only more saturated. The locus alone
# cannot tell them apart; the rules below do.

# %% [markdown]
# ## Eq. 3: the white filter
#
# Grey and white pixels sit at $r = g = 1/3$, inside the locus. They are removed with a small
# disc around (0.33, 0.33):
#
# $$W = (r-0.33)^2 + (g-0.33)^2 \ge 0.0004 \quad(\text{radius } 0.02).$$
#
# ## Eq. 4: skin in RGB
#
# Orange and yellow-green are also inside the locus, so RGB order is added (skin is reddish:
# red above green above blue, by a margin):
#
# $$S(r,g) = 1 \iff g_{low} < g < g_{up}\;\wedge\; W \ge 0.0004 \;\wedge\; R > G > B \;\wedge\; R-G > 15 .$$
#
# ## Eq. 5–6: the hair filter in YCbCr
#
# Brown and blond hair passes Eq. 4. In YCbCr (BT.601) the chroma of hair differs from skin, so
# a pixel must also have
#
# $$90 < C_b < 120 \quad\text{and}\quad 120 < C_r < 173,$$
#
# with
#
# $$\begin{bmatrix}Y\\C_b\\C_r\end{bmatrix} = \begin{bmatrix}16\\128\\128\end{bmatrix} +
# \begin{bmatrix}0.257&0.504&0.098\\-0.148&-0.291&0.439\\0.439&-0.368&-0.071\end{bmatrix}
# \begin{bmatrix}R\\G\\B\end{bmatrix}.$$
#
# > **Misprints.** The paper prints the matrix without the offsets (16, 128, 128) and with
# > +0.071 in the Cr row. Without the offsets Cb of skin is *negative*, so the thresholds
# > 90 < Cb < 120 could never hold; with +0.071 a grey pixel would not have Cr = 128. The
# > printed version is kept as `skin.PRINTED_YCBCR_MATRIX`.
#
# The skin mask is **Eq. 4 AND Eq. 6**. Each part is a function of its own:

# %%
locus = skin.skin_locus_mask(r, g)          # Eq. 2
white = skin.white_filter_mask(r, g)        # Eq. 3 (True = not white = kept)
rgb_rule = skin.rgb_rule_mask(img)          # Eq. 4, the RGB part
y, cb, cr = skin.ycbcr(img)                 # Eq. 5
cbcr = skin.cbcr_mask(cb, cr)               # Eq. 6
mask = locus & white & rgb_rule & cbcr
assert (mask == skin.skin_mask(img)).all()  # the library's own combination agrees
show(img, locus, white, rgb_rule, cbcr, mask,
     titles=("input", "Eq.2 locus", "Eq.3 not white", "Eq.4 R>G>B, R-G>15", "Eq.6 CbCr", "skin"),
     height=170, save="01_masks")
pd.DataFrame({"share of pixels": {"locus": locus.mean(), "not white": white.mean(),
                                  "RGB rule": rgb_rule.mean(), "CbCr": cbcr.mean(),
                                  "skin": mask.mean()}}).T

# %% [markdown]
# Each rule removes something different. The share of each patch that each mask keeps:

# %%
patches = {"cheek": (slice(130, 170), slice(210, 250)), "blond hair": (slice(30, 60), slice(180, 260)),
           "orange suit": (slice(350, 450), slice(40, 120)), "grey wall": (slice(20, 80), slice(330, 400))}
masks = skin.skin_masks(img)                 # every mask of section 2.1 at once
pd.DataFrame({name: {k: m[rs, cs].mean() for k, m in masks.items()} for name, (rs, cs) in patches.items()}).T

# %% [markdown]
# * the **white filter** and the **RGB rule** remove the light grey wall (near r = g = 1/3);
# * the **CbCr rule** removes the orange suit, which passes every part of Eq. 4 (R > G > B by a
#   wide margin): orange is exactly the "similar colour" the paper added Eq. 6 for;
# * **nothing** removes most of the blond hair: its colour is a light, yellowish skin colour.
#   Notebook 02 shows what that does to the face blob, and how it is dealt with.
#
# What would the printed Eq. 5 do?

# %%
_, cb_p, cr_p = skin.ycbcr(img, matrix=skin.PRINTED_YCBCR_MATRIX, offset=(0, 0, 0))
face_px = (slice(120, 180), slice(200, 260))   # a patch of cheek
print(f"cheek Cb: BT.601 {cb[face_px].mean():.1f}, printed {cb_p[face_px].mean():.1f}")
print(f"cheek Cr: BT.601 {cr[face_px].mean():.1f}, printed {cr_p[face_px].mean():.1f}")
print("skin pixels with the printed Eq. 5:", int(skin.cbcr_mask(cb_p, cr_p).sum()))

# %% [markdown]
# ## ▶ Try it: change the thresholds
#
# Change the numbers, run the cell: the right picture shows pixels the change **added** (green)
# and **removed** (red) compared with the paper's values.

# %%
WHITE_RADIUS = 0.02         # Eq. 3 (paper: 0.02)
MIN_R_MINUS_G = 15          # Eq. 4 (paper: 15)
CB_RANGE = (90, 120)        # Eq. 6 (paper: 90 < Cb < 120)
CR_RANGE = (120, 173)       # Eq. 6 (paper: 120 < Cr < 173)

mine = SkinParams(white_radius=WHITE_RADIUS, min_r_minus_g=MIN_R_MINUS_G,
                  cb_range=CB_RANGE, cr_range=CR_RANGE)
paper = skin.skin_mask(img)
new = skin.skin_mask(img, mine)
print(f"skin pixels: paper {paper.sum()}, yours {new.sum()} "
      f"(+{(new & ~paper).sum()} added, -{(paper & ~new).sum()} removed)")
show(img, new, draw.mask_difference(paper, new), titles=("input", "your skin mask", "added / removed"),
     height=260, save="01_try")

# %% [markdown]
# ## Exercises
#
# 1. Set `CB_RANGE = (77, 127)` and `CR_RANGE = (133, 173)` (the ranges of Chai & Ngan, often
#    quoted for skin). What is added, what is removed? Which would you prefer for this photo?
# 2. `skin.skin_masks(img, SkinParams(use_cbcr=False))["skin"]` is Eq. 4 alone. Show it beside
#    the full mask with `show(...)`: how much of the picture does Eq. 6 remove, and could the
#    face still be found without it?
