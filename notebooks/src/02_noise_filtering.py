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
# # 02 · Noise filtering (section 2.2)
#
# **Why:** the skin mask of Eq. 4–6 is speckled: single pixels of background pass the rule, and
# the face has holes (eyes, brows, mouth, nostrils are not skin — which is exactly what later
# stages look for). The paper cleans it with binary morphology on a **3 × 3 square**
# structuring element $B$:
#
# $$\text{opening: } A \circ B = (A \ominus B) \oplus B, \qquad
# \text{closing: } A \bullet B = (A \oplus B) \ominus B .$$
#
# The order matters (section 3.1): **opening first** breaks thin bridges (hair strands, sideburns
# that connect the face to the background), **then closing** reconnects the ears to the face and
# fills small gaps. Then **connected-component labelling** with 8-adjacency finds the blobs, the
# largest one is kept, small blocks are removed and the holes inside are filled.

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
from facegen.analysis import cleanup
from facegen.params import CleanupParams

img = facegen.default_face()
a = facegen.run_stage(facegen.start(img), "skin")
skin_mask = a.maps["skin"]
opened, closed = cleanup.open_close(skin_mask, kernel_size=3)      # the paper's 3x3
labels, comps = cleanup.label_components(closed, connectivity=8)
biggest = cleanup.component_mask(labels, comps[0], fill=True)
show(skin_mask, opened, closed, labels, biggest,
     titles=("skin", "opened 3x3", "then closed", "components", "largest, filled"),
     height=200, save="02_paper")
print(len(comps), "components; the five largest (pixels):", [c["area"] for c in comps[:5]])

# %% [markdown]
# Look at the largest component: with a 3 × 3 element at 512 px, the astronaut's blond
# hair (which passes Eq. 4 *and* Eq. 6) stays joined to the face, so the "face" blob includes
# hair. A 3 × 3 element is small at 512 px; the paper does not say how large its photos
# were (facegen assumes about 240 px, QVGA).
#
# facegen therefore **scales the element with the image** (a named departure,
# `CleanupParams.reference_size = 240`: 3 × 3 at 240 px, larger above; 0 gives the paper's fixed
# 3 × 3). What the pipeline's cleanup stage uses here:

# %%
k = cleanup.scaled_kernel_size(skin_mask.shape)
b = facegen.run_stage(a, "cleanup")
print("scaled kernel size at", skin_mask.shape, "->", k, "| the stage used", b.info["kernel_size"])
show(draw.crop(biggest, (150, 20, 330, 260)), draw.crop(b.maps["cleaned"], (150, 20, 330, 260)),
     titles=("paper 3x3: largest", f"scaled {k}x{k}: largest"), height=280, save="02_scaled")

# %% [markdown]
# The area of each component, largest first; components below the dashed line are removed
# as noise (the face stage of notebook 03 tries the rest in this order when the largest is not a
# face):

# %%
areas = pd.DataFrame(comps)[["label", "area", "bbox"]].head(15)     # the paper's 3x3, before removal
fig = px.bar(areas, x=areas.index, y="area", hover_data=["bbox"], log_y=True,
             labels={"index": "rank", "area": "pixels"}, title="the 15 largest components (3x3), log scale",
             width=640, height=340)
threshold = b.info["min_component_area"]      # CleanupParams.min_area_fraction of the image
fig.add_scatter(x=[-0.5, len(areas) - 0.5], y=[threshold, threshold], mode="lines",
                line={"dash": "dash", "color": "black"}, name=f"removed below {threshold:.0f} px")
fig.update_layout(legend={"x": 0.6, "y": 0.95})
fig.update_layout(margin={"t": 50, "b": 40})
fig.show()

# %% [markdown]
# ## ▶ Try it: element size and order
#
# Change the element size, or swap the order to closing-then-opening, and see what the largest
# component becomes.

# %%
KERNEL_SIZE = 3              # odd; the paper: 3
ORDER = "open-close"         # the paper; or "close-open"
CONNECTIVITY = 8             # the paper: 8; or 4

if ORDER == "open-close":
    step = cleanup.closing(cleanup.opening(skin_mask, kernel_size=KERNEL_SIZE), kernel_size=KERNEL_SIZE)
else:
    step = cleanup.opening(cleanup.closing(skin_mask, kernel_size=KERNEL_SIZE), kernel_size=KERNEL_SIZE)
lab, cs = cleanup.label_components(step, connectivity=CONNECTIVITY)
largest = cleanup.component_mask(lab, cs[0], fill=True)
print(f"{len(cs)} components, largest {cs[0]['area']} px, bbox {cs[0]['bbox']}")
show(step, lab, largest, draw.mask_difference(b.maps["cleaned"], largest),
     titles=(f"{ORDER} {KERNEL_SIZE}x{KERNEL_SIZE}", "components", "largest, filled",
             "vs the stage (green: yours only)"), height=220, save="02_try")

# %% [markdown]
# ## Exercises
#
# 1. With `KERNEL_SIZE = 3`, compare `ORDER = "open-close"` and `"close-open"`. Which order
#    keeps the hair attached to the face, and why does closing first make that worse?
# 2. Find the smallest `KERNEL_SIZE` for which the largest component's bounding box no longer
#    reaches the top of the hair (its `bbox[1]` jumps down to the forehead).
