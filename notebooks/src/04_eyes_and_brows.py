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
# # 04 · Eyes and brows (section 2.3, Eq. 7, rules of section 3.1)
#
# **Why:** the eye is a bright white beside a dark pupil, so in the luma channel $Y$ it is a place
# of strong local contrast. Grey-level dilation (local maximum) divided by grey-level erosion
# (local minimum) is large exactly there — the **EyeMap** of Hsu et al. (2002):
#
# $$\text{EyeMap} = \frac{Y \oplus SE}{Y \ominus SE + 1},\qquad
# (Y\oplus SE)(x) = \max_s \big[Y(x+s) + SE(s)\big],\quad
# (Y\ominus SE)(x) = \min_s \big[Y(x+s) - SE(s)\big],$$
#
# with the non-flat 7 × 7 element $SE$ printed in the paper (0.7498 at the corners … 2.9992 in the
# middle). The EyeMap alone does not give the corners precisely, so the eye points come from
# three cues together: **EyeMap** high, **not skin** (the skin mask has holes at the eyes) and
# **Canny** edges, searched in the **upper two fifths** of the face region.
#
# Then rules correct the candidates:
#
# 1. eye height ≤ 2/3 eye width (else the points fell on the brow: rescan);
# 2. the corners' y lies between the upper and lower points;
# 3. eye width ≤ 2.5 × eye height (else keep the corner nearest the nose).
#
# The brows are searched above each eye, with five rules: above the eye; at least as wide as the
# eye; the top between start and end; top at most 3 eye heights above the eye; start/end not
# above the top.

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
from facegen.params import EyeParams

print("the structuring element of Eq. 7:")
print(np.array2string(fmaps.EYEMAP_SE, precision=4, max_line_width=120))
img = facegen.default_face()
a = facegen.analyze(img, partial=True)
box = a.face.bbox
show(draw.crop(img, box), draw.crop(a.maps["eyemap"], box), draw.crop(a.maps["canny"], box),
     draw.crop(~a.maps["skin"], box), titles=("face", "EyeMap (Eq. 7)", "Canny", "not skin"),
     height=260, save="04_maps")

# %% [markdown]
# The EyeMap is a function of its own, `fmaps.eye_map(Y)`. Note how the dark brows and
# nostrils are bright too: the map says "contrast", not "eye", which is why the search is limited
# to a band of the face and combined with the other cues.
#
# The yellow box below is the paper's band, the upper two fifths of the face region. facegen
# looks a little further down too (to `EyeParams.max_fraction` of the face length), where a
# candidate pair counts only half (`outside_weight`): when the face region is cut wrong (hair
# of skin colour on top, notebook 03), the eyes can lie below the band.

# %%
y = fmaps.luma(img)
em = fmaps.eye_map(y)
bx0, by0, bx1, by1 = a.info["maps_bbox"]     # the stage computes its maps on the face box only
print("EyeMap", em.dtype, em.shape, "| same as the stage's map inside its box:",
      np.allclose(em[by0:by1, bx0:bx1], a.maps["eyemap"][by0:by1, bx0:bx1]))
x0, y0, x1, y1 = a.info["eye_band"]         # the upper two fifths of the face region
pic = draw.draw_points(img, a.points, names=[n for n in facegen.LOCATED_POINTS
                                             if n.startswith(("eye_", "brow_"))], radius=1)
pic = draw.draw_box(pic, (x0, y0, x1, y1), (255, 220, 0))
show(draw.crop(pic, box, pad=5), draw.crop(a.maps["eye_mask"], box), draw.crop(a.maps["brow_mask"], box),
     titles=("upper 2/5 band (yellow), points", "eye mask", "brow mask"), height=260,
     save="04_points")

# %% [markdown]
# ## Why each point is where it is
#
# Every rule that looked at a point left a step in `a.trace`: the candidate, then each rule
# keeping or correcting it.

# %%
trace = pd.DataFrame([vars(t) for t in a.trace])
right = trace[trace.point.str.startswith(("eye_r", "brow_r"))]
print(f"{len(right)} steps for the right eye and brow; all but 'kept':")
right[right.action != "kept"][["point", "rule", "action", "xy", "before", "note"]]

# %% [markdown]
# ## ▶ Try it: the eye rules on the synthetic faces
#
# Rule 3's bound of 2.5 cuts ordinary eyes (an open eye is often 3–4 times wider than high), so
# facegen's default is 4.0 (`EyeParams.max_width_to_height`). Change the bounds and measure the
# eye error (NME, % of the outer-eye-corner distance) on a few easy faces, against the paper's value.
# The eyes are re-run alone from a cached analysis (`facegen.run_stage`).

# %%
MAX_WIDTH_TO_HEIGHT = 2.5    # rule 3 (paper: 2.5, facegen default: 4.0)
MAX_HEIGHT_TO_WIDTH = 2 / 3  # rule 1 (paper: 2/3)
N_FACES = 5

rows = []
for f in list(facegen.synthetic.load_set("easy"))[:N_FACES]:
    base = facegen.analyze(f.image, until="maps")
    for label, p in (("default", facegen.Params()),
                     ("yours", facegen.Params().replace(eyes={"max_width_to_height": MAX_WIDTH_TO_HEIGHT,
                                                              "max_height_to_width": MAX_HEIGHT_TO_WIDTH}))):
        try:
            e = facegen.run_stage(base, "eyes", params=p)
            rows.append({"face": f.name, "params": label,
                         "eye NME %": facegen.evaluate.score(e.points, f.points)["groups"]["eyes"]["nme"]})
        except facegen.FeatureNotFoundError as exc:
            rows.append({"face": f.name, "params": label, "eye NME %": np.nan})
            print(f.name, label, "gave up:", exc)
res = pd.DataFrame(rows).pivot(index="face", columns="params", values="eye NME %")
res.loc["mean"] = res.mean()
res

# %% [markdown]
# The face where your rules change the eye error most, both eyes (blue: truth, orange:
# facegen's defaults, red: your rules):

# %%
change = (res["yours"] - res["default"]).drop("mean").abs()
f = {x.name: x for x in facegen.synthetic.load_set("easy")}[change.idxmax()]
base = facegen.analyze(f.image, until="maps")
default = facegen.run_stage(base, "eyes")
mine = facegen.run_stage(base, "eyes", params=facegen.Params().replace(
    eyes={"max_width_to_height": MAX_WIDTH_TO_HEIGHT, "max_height_to_width": MAX_HEIGHT_TO_WIDTH}))
names = [n for n in facegen.LOCATED_POINTS if n.startswith("eye_")]
xs = [f.points[n][0] for n in names]
ys = [f.points[n][1] for n in names]
ebox = (min(xs) - 30, min(ys) - 30, max(xs) + 30, max(ys) + 30)
pic = draw.draw_points(f.image, f.points, (0, 160, 255), names=names, radius=4)
pic = draw.draw_points(pic, default.points, (255, 160, 0), names=names, radius=3)
pic = draw.draw_points(pic, mine.points, names=names, radius=2)
show(draw.crop(pic, ebox), titles=(f"{f.name}: blue truth, orange default, red yours",), height=260, save="04_try")

# %% [markdown]
# ## Exercises
#
# 1. With the paper's `MAX_WIDTH_TO_HEIGHT = 2.5`, which corner did rule 3 move in the picture,
#    and where did it put it? Why is "keep the corner nearest the nose" a reasonable choice?
#    Which value between 2.5 and 4.0 gives the lowest mean eye error?
# 2. Brow rule 4 allows the brow top to be at most `BrowParams.max_gap_eye_heights = 3` eye
#    heights above the eye top. Re-run only the `brows` stage with 1.5 on the astronaut:
#    `b = facegen.run_stage(facegen.analyze(img, until="eyes"), "brows", params=facegen.Params().replace(brows={"max_gap_eye_heights": 1.5}))`,
#    and read `b.trace`: which points does rule 4 correct now, and where do they go?
