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
# # 07 · Expressions (Tables 2–5)
#
# The paper builds expressions from a few **atomic actions**, each a set of point displacements
# measured in the organ's own size (so they work for any face size):
#
# * **Frown** (Table 2): brow start down 1/7 brow width and inward 1/4 brow width; the brow upper
#   point moves 1/3 of the start point's vector.
# * **Brow raise** (Table 3): brow start up 1/9 brow length; end down 1/12; upper point down 1/12.
# * **Mouth corners up / down** (Table 4), in units of the lip length $L$ (corner to corner):
#
# | point | corners up | corners down |
# |---|---|---|
# | corner | up and out $L/4$ | down and out $L/3$ |
# | lip upper point | down $L/15$ | — |
# | lip lower point | up $L/9$ | down $L/6$ |
# | upper left/right | out $L/15$ | slightly down $L/15$ |
# | lower left/right | up and out $L/15$ | down and out $L/15$ (left), $L/11$ (right) |
#
# * **Table 5** combines them: *happy* = corners up, lower lids slightly up; *sad* = lids slightly
#   closed, brow start up, centre and end down, corners strongly down; *angry* = frown, upper lids
#   lightly closed, lips down; *tired* = upper lids towards the lower lids, corners slightly down.
#
# Every move is written in the **face frame** — $\vec u$ points away from the face's midline
# ("out"), $\vec v$ towards the chin ("down") — in units $L$ of the organ's own size (brow length,
# lip length, lid height), and the whole expression is scaled by an intensity $k$:
#
# $$\Delta p = k\,L\,\big(\text{out}\;\vec u + \text{down}\;\vec v\big),$$
#
# so "corner up and out by $L/4$" is $\text{out} = \tfrac{1}{4\sqrt2}$, $\text{down} = -\tfrac{1}{4\sqrt2}$ (along the 45° diagonal).
#
# "Slightly" and "lightly" have no number in the paper; facegen names its choices
# (`facegen.deformation.expressions.SLIGHTLY`, `LIGHTLY`, ...) so you can see and change them.

# %% tags=["setup"] jupyter={"source_hidden": true}
# Setup: facegen, and facegen.draw for the pictures (every formula and every drawing is facegen's).
import functools
import os

import numpy as np
import pandas as pd
import plotly.express as px
import plotly.graph_objects as go

import facegen
from facegen import draw

pd.set_option("display.precision", 2)
# pictures side by side (facegen.draw.show); FACEGEN_NB_FIGS: a folder to save each one in too
show = functools.partial(draw.show, save_dir=os.environ.get("FACEGEN_NB_FIGS"))


# %%
from facegen.deformation import expressions

print({k: getattr(expressions, k) for k in ("SLIGHTLY", "LIGHTLY", "TIRED_LIDS", "EYE_CLOSE", "LOWER_LID_RAISE")})
face = next(iter(facegen.synthetic.load_set("easy")))
img, pts = face.image, face.points
fbox = (pts["brow_r_outer"][0] - 40, pts["brow_r_top"][1] - 50,
        pts["brow_l_outer"][0] + 40, pts["face_bottom"][1] + 10)
results = {name: facegen.generate(img, pts, expression=name)
           for name in ("neutral", "happy", "sad", "angry", "tired")}
show(*(draw.crop(r.image, fbox) for r in results.values()), titles=tuple(results), height=260,
     save="07_presets")

# %% [markdown]
# An expression is data: its displacements for these points, in pixels.

# %%
d = facegen.EXPRESSIONS["corners_up"].displacements(pts)
pd.DataFrame(d, index=["dx", "dy"]).T


# %%
# our action units also move two points of the skin that no feature point marks (the cheek's
# mound, the chin's boss): expressions.skin_points says where they are
where = {**dict(pts), **expressions.skin_points(pts)}


def arrows(image, disp, scale=1.0, color=(255, 40, 40)):
    """Each point's move (``scale`` times its length) as an arrow from the point (a blue dot)."""
    moved = {n: where[n] for n in disp}
    start = np.array(list(moved.values()), float).reshape(-1, 2)
    end = start + scale * np.array(list(disp.values()), float).reshape(-1, 2)
    pic = draw.draw_arrows(image, start, end, color=color, thickness=2)
    return draw.draw_points(pic, moved, (0, 160, 255), radius=2)

# arrows drawn twice their length, so that the small moves show
show(*(draw.crop(arrows(img, facegen.EXPRESSIONS[n].displacements(pts), scale=2), fbox)
       for n in ("frown", "brow_raise", "corners_up", "corners_down", "eye_close")),
     titles=("frown (T2)", "brow raise (T3)", "corners up (T4)", "corners down (T4)", "eye close"),
     height=240, save="07_atomic")

# %% [markdown]
# ## ▶ Try it: your own mix
#
# Expressions add and scale: `EXPRESSIONS["happy"] + EXPRESSIONS["brow_raise"].scaled(0.5)`.
# `INTENSITY` scales the whole (0 is the identity, 1 the paper's amounts, at most 1.5).

# %%
MIX = {"happy": 1.0, "brow_raise": 0.5}   # name -> weight, any of facegen.EXPRESSIONS
INTENSITY = 1.0

mine = facegen.Expression.combine(MIX)
r = facegen.generate(img, pts, expression=mine, intensity=INTENSITY)
print(mine.name, "moves", len(r.displacements), "points;", "clamped:", r.clamped or "none")
show(draw.crop(img, fbox), draw.crop(r.image, fbox), draw.crop(arrows(img, r.displacements, scale=2), fbox),
     titles=("neutral", f"{mine.name} x {INTENSITY}", "displacements (x2)"), height=300, save="07_try")

# %% [markdown]
# A sweep of one expression's intensity:

# %%
SWEEP = "sad"
show(*(draw.crop(facegen.generate(img, pts, expression=SWEEP, intensity=k).image, fbox)
       for k in (0.0, 0.5, 1.0, 1.5)), titles=("0", "0.5", "1.0", "1.5"), height=220)

# %% [markdown]
# ## The whole pipeline on a photo
#
# On the astronaut the points come from the analysis, not from a truth file. If a point is
# misplaced, the deformation moves the wrong skin, or a triangle folds and `generate` refuses
# (MeshError) — notebook 08 measures how often the analysis is wrong.

# %%
photo = facegen.default_face()
a = facegen.analyze(photo, partial=True)
try:
    out = [facegen.generate(photo, a.points, expression=n).image for n in ("happy", "sad", "angry")]
    show(*(draw.crop(o, a.face.bbox, 5) for o in [photo, *out]), titles=("neutral", "happy", "sad", "angry"),
         height=240, save="07_photo")
except facegen.MeshError as exc:
    print("MeshError on the detected points:", exc)

# %% [markdown]
# ## Exercises
#
# 1. Make an expression of your own from `expressions.Move`s, e.g. a one-sided smile:
#    `facegen.Expression("smirk", moves=(expressions.Move("mouth_r_corner", out=0.15, down=-0.15,
#    unit="lip_length"),))`. Save it with `.to_json("smirk.json")` and apply it with
#    `facegen.generate(img, pts, expression="smirk.json")`.
# 2. `SLIGHTLY` is 0.4. Which parts of the paper's sad use it (read `expressions.PAPER_SAD.parts`:
#    pairs of expression and weight)? Rebuild it with 0.2 and with 0.8 in its place, e.g.
#    `facegen.Expression("sad_0.8", parts=tuple((e, 0.8 if w == expressions.SLIGHTLY else w) for e, w in expressions.PAPER_SAD.parts))`,
#    and show the three side by side: which do you find more convincing?
