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
# # 09 · Tuning a threshold on a set of faces
#
# Every stage page of the workbench has sliders, and moving one while looking at one photo fits
# the threshold to that photo. A threshold should be judged on **a set of faces with known
# points**: `facegen.tune` runs the analysis of every face once per value of one parameter and
# scores each run exactly as `facegen evaluate` does (notebook 08), per group of points:
#
# $$\text{NME}_g(v) = \frac{100\,\%}{N_g(v)}\sum_{i \in g,\ \text{found}}\frac{\lVert \hat p_i(v) - p_i\rVert}{d_{eyes}},
# \qquad \text{fail}(v) = 100\,\% \cdot \frac{\#\text{true points not found at } v}{\#\text{true points}} .$$
#
# The best value minimises a named criterion: `mean_nme` (the NME over every point found) or
# `missing_first` (the missing rate, ties broken by the NME). The stages before the parameter's
# own run once per face, not once per value, so a sweep of an eye rule costs a fraction of
# re-running everything (`benchmarks/bench_tune.py`).
#
# We tune one threshold **of the paper**: eye rule 3, *an eye is at most 2.5 times as wide as it
# is high* (section 3.1), on the **hard** synthetic set, starting from the paper's parameters.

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
from facegen.data import SYNTHETIC_DIR
from facegen.tools.tune import first_stage

HARD, EASY = SYNTHETIC_DIR / "hard", SYNTHETIC_DIR / "easy"
NAME = "eyes.max_width_to_height"          # eye rule 3; the paper: 2.5
print(NAME, "=", facegen.Params.paper().eyes.max_width_to_height, "in the paper;",
      "first stage that reads it:", first_stage(NAME))
t = facegen.tune(HARD, HARD, NAME, range=(1.5, 5.0), count=8, params="paper")
print(t.summary())
t.table[[NAME, "nme_eyes", "nme_brows", "nme", "missing_rate", "miss_eyes", "miss_brows",
         "faces_found", "seconds"]]

# %% [markdown]
# The same table as curves: the NME of each group (above) and the missing rates (below), the
# paper's value dashed, the best value ringed (`t.plot()` draws it with OpenCV; `t.figure()` is
# the interactive plotly version, `t.to_html(...)` writes it to a file):

# %%
show(t.plot(), height=520, save="09_curve")
t.figure().show()

# %% [markdown]
# ## What it finds
#
# Rule 3 cuts candidates that are too wide for an eye. At the paper's 2.5 it also cuts real eyes
# (notebook 04: true eyes are up to about 3 : 1, wider when the lids are half closed); relaxing it
# lets them through, and the overall NME falls. But the two criteria need not agree: a looser
# rule also lets *wrong* candidates through on some faces, and the missing rate of the brows
# (searched above the eyes found) moves on its own:

# %%
for crit in ("mean_nme", "missing_first"):
    r = t.with_criterion(crit)
    b = r.best_row
    print(f"{crit:14s} best {NAME} = {r.best:.2f}: NME {b['nme']:.2f} %, missing {b['missing_rate']:.1f} %")

# %% [markdown]
# Which faces move? The per-face table holds every face at every value (the NME over its points
# found, and its missing rate); the faces whose error changes most between the paper's value and
# the best one, with the hard set's case labels:

# %%
cases = {f.name: ", ".join(f.params.cases) for f in facegen.synthetic.load_set("hard")}
pf = t.per_face.set_index("image")
paper_v = facegen.Params.paper().eyes.max_width_to_height
at_paper, at_best = pf[pf[NAME] == paper_v], pf[pf[NAME] == t.best]
best_label = f"{t.best:g}"
moved = pd.DataFrame({"cases": pd.Series(cases), "status": at_best["status"].str[:40],
                      "NME % (2.5)": at_paper["nme_all"], f"NME % ({best_label})": at_best["nme_all"],
                      "eyes NME % (2.5)": at_paper["nme_eyes"],
                      f"eyes NME % ({best_label})": at_best["nme_eyes"]})
moved["change"] = moved[f"NME % ({best_label})"] - moved["NME % (2.5)"]
moved.sort_values("change")

# %% [markdown]
# ## What it cannot fix
#
# * **Faces not found** count all their points as failures at every value: the skin rule of
#   Eq. 4-6 misses them (very dark or very light skin, a skin-coloured backdrop; notebook 08).
#   No eye threshold runs before the face region, so the missing rate has a floor that no value
#   of rule 3 moves: the flat part of the lower curves.
# * **A face region in the wrong place**: on some skin-coloured backdrops the face stage takes a
#   piece of the backdrop for the face (an NME far above 100 % in the table above). Every point
#   is then wrong, whatever an eye rule does.
# * **Eyes found in the wrong place** (glasses frames, a brow taken for an eye, hair): a shape
#   rule cannot tell a dark blob of eye shape from an eye. The eye NME of those faces stays high
#   at every value; the fix is another cue (the robust mode's face prior and geometric
#   consistency, `facegen.Params.robust()`), not a threshold.
# * **Overfitting**: the best value on 20 hard faces is a fit to those faces. Check it on faces it
#   was not tuned on, the easy set:

# %%
check = facegen.tune(EASY, EASY, NAME, values=[paper_v, t.best], params="paper")
print("facegen's default for rule 3 (Params()):", facegen.Params().eyes.max_width_to_height)
check.table[[NAME, "nme_eyes", "nme", "missing_rate", "faces_found"]]

# %% [markdown]
# If the tuned value is no worse on the easy faces, it improves the rule; if it is worse, it
# only suits the hard set's cases. Keep the tuned parameters with
# `t.best_params.to_json("tuned.json")` (the CLI: `facegen tune ... --save-params tuned.json`),
# then `facegen analyze --params tuned.json`, or load them on the workbench's Input page (its
# Tuning page runs the same sweep with the session's parameters).

# %% [markdown]
# ## ▶ Try it: another threshold, your values
#
# Any analysis parameter by its dotted name (`facegen.Params().to_dict()` lists them; one bound
# of a range parameter is e.g. `skin.cb_range[0]`). Later stages sweep faster: the brows run
# after the eyes, so skin, face region, maps and eyes run once per face.

# %%
PARAM = "brows.max_gap_eye_heights"     # brow rule 4: the brow's top at most this many eye heights above the eye's
VALUES = [1.0, 2.0, 3.0, 4.0]           # the paper: 3
CRITERION = "mean_nme"                  # or "missing_first"

mine = facegen.tune(HARD, HARD, PARAM, values=VALUES, params="paper", criterion=CRITERION)
print(mine.summary())
show(mine.plot(), height=420, save="09_try")

# %% [markdown]
# ## Exercises
#
# 1. Sweep eye rule 1, `eyes.max_height_to_width` (the paper: 2/3), from 0.2 to 1.0 on the hard
#    set. Where does the eye NME start to rise, and do the two criteria pick the same value?
# 2. A grid: `facegen.tune(HARD, HARD, {"eyes.max_width_to_height": [2.5, 3.5, 4.5],
#    "eyes.max_height_to_width": [0.4, 0.5, 2 / 3]}, params="paper")`, then `.plot()`. Is the
#    best cell the pair of the two one-parameter optima?
# 3. Start from `params="robust"` instead of `"paper"` and sweep rule 3 again: how much of the
#    "cannot fix" list above does the robust mode fix, and does the best value of rule 3 move?
