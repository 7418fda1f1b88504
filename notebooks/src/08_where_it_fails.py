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
# # 08 · Where it fails (the paper's Conclusions, measured)
#
# The paper is honest about its limits (section 4):
#
# > skin color in a color image is subject to the influence of race and light intensity ... in
# > case of low skin color brightness caused by relatively white, black, or red skin color or a
# > weak light source, most of the facial area cannot be accurately segmented ... if any area in
# > the background is similar to the skin in color, a large area of blocks will be present in the
# > background ... the background, rather than the face area, is retained.
#
# Section 2.3 adds that beards and shadows break the chin contour, and hair over the forehead
# changes the face's proportions (1.05 instead of 1.1). The **hard** synthetic set carries these
# cases, one or two per face, with exact truth, so we can measure each one:
# `very_dark`, `very_light`, `weak_light`, `side_light`, `skin_background`,
# `textured_background`, `hair_forehead`, `beard`, `glasses`, `light_hair`.
#
# The measure (`facegen.evaluate`) is the **normalised mean error** over the $N$ points found,
# and the share of true points that were not found:
#
# $$\text{NME} = \frac{100\,\%}{N}\sum_{i=1}^{N}\frac{\lVert \hat p_i - p_i\rVert}{d_{eyes}},
# \qquad d_{eyes} = \lVert p_{\text{eye\_r\_outer}} - p_{\text{eye\_l\_outer}}\rVert,
# \qquad \text{missing} = 100\,\% \cdot \frac{\#\text{true points not found}}{\#\text{true points}} .$$

# %% tags=["setup"] jupyter={"source_hidden": true}
# Setup: facegen, and facegen.draw for the pictures (every formula and every drawing is facegen's).
import functools
import os

import numpy as np
import pandas as pd
import plotly.express as px
import plotly.graph_objects as go
from PIL import Image

import facegen
from facegen import draw

pd.set_option("display.precision", 2)
# pictures side by side (facegen.draw.show); FACEGEN_NB_FIGS: a folder to save each one in too
show = functools.partial(draw.show, save_dir=os.environ.get("FACEGEN_NB_FIGS"))


# %%
from facegen.tools import evaluate
from facegen.analysis import skin

MODES = {m: facegen.params_for_mode(m) for m in ("paper", "classic", "robust")}

hard = list(facegen.synthetic.load_set("hard"))
thumbs = [np.asarray(Image.fromarray(f.image).resize((112, 140))) for f in hard]
labels = [f.name[-2:] + " " + "\n".join(c.replace("_background", "_bg") for c in f.params.cases) for f in hard]
show(*thumbs[:10], titles=labels[:10], height=140, save="08_hard_a")
show(*thumbs[10:], titles=labels[10:], height=140, save="08_hard_b")

# %% [markdown]
# ## Step 1: does Eq. 4–6 see the skin?
#
# The share of the **true face** that the skin rule calls skin (the eyes, brows and lips are not
# skin, so about 90 % is the best possible):

# %%
rows = []
for f in hard:
    m = skin.skin_mask(f.image)
    rows.append({"face": f.name, "cases": ", ".join(f.params.cases), "Monk tone": f.params.monk,
                 "skin found in face %": 100 * (m & f.mask).sum() / f.mask.sum(),
                 "skin outside face %": 100 * (m & ~f.mask).sum() / (~f.mask).sum()})
coverage = pd.DataFrame(rows).set_index("face")
coverage.sort_values("skin found in face %").round(1)


# %% [markdown]
# Very dark and very light skin fall out of the locus and the CbCr box: the face is mostly
# *not skin*, and cleanup then has little to hold on to. Weak light alone hurts less here than the
# paper found: the synthetic weak light dims R, G and B alike (plus a little sensor noise), which
# is exactly what the normalised colour of Eq. 1 ignores (a real camera also clips the shadows
# and shifts the colour). A
# skin-coloured background is the opposite failure: most of the *background* is skin.
#
# ## Step 2: the whole analysis in the three modes
#
# `facegen.Params.paper()` is the paper as printed (and corrected where the print is wrong): it
# turns facegen's named departures off (fixed 3 × 3 element, 1.1 ellipse, neck cut at the
# ellipse, no margin, no backdrop test, the eye rules' 2/3 and 2.5). `facegen.Params.classic()`
# keeps them. `facegen.Params.robust()`, the default `facegen.Params()`, adds six steps that are
# not in the paper at all (step 4). For
# every hard face: did the analysis find a face, and how far are the points from the truth?

# %%
def run(params):
    pairs, status = [], {}
    for f in hard:
        try:
            a = facegen.analyze(f.image, params, partial=True)
            pred = a.points
            status[f.name] = "ok" if a.ok else f"partial ({len(a.errors)} gave up)"
        except facegen.FaceNotFoundError as exc:
            pred, status[f.name] = facegen.FeaturePoints(), f"no face: {exc.reason}"
        pairs.append((f.name, pred, f.points))
    table = evaluate.evaluate_pairs(pairs)
    return table, status

tables, per_image = {}, {}
for label, p in MODES.items():
    tables[label], status = run(p)
    bi = evaluate.by_image(tables[label])
    per_image[label] = pd.DataFrame({"status": pd.Series(status), "NME %": bi["nme_all"],
                                     "missing %": bi["miss_all"]})
both = pd.concat(per_image, axis=1)
both.index = [f"{n}: {coverage.loc[n, 'cases']}" for n in both.index]
both

# %% [markdown]
# How to read this: **NME** is the mean point error over the points that were found, in % of the
# outer-eye-corner distance (a few % is a good landmark detector; 10 % is about a third of an eye
# width); **missing %** counts the points not found (a face not found counts all its points as
# missing; "partial" means a feature stage gave up and its points are missing).
#
# Over the whole hard set, per group of points:

# %%
summary = pd.concat({k: evaluate.summarize(t)[["nme", "median", "missing_rate"]] for k, t in tables.items()}, axis=1)
summary

# %% [markdown]
# For comparison, the same two settings on the **easy** set, the pictures the paper's rules
# were made for:

# %%
easy_rows = {}
for label, p in MODES.items():
    pairs = [(f.name, facegen.analyze(f.image, p, partial=True).points, f.points)
             for f in facegen.synthetic.load_set("easy")]
    easy_rows[label] = evaluate.summarize(evaluate.evaluate_pairs(pairs)).loc["all", ["nme", "median", "missing_rate"]]
pd.DataFrame(easy_rows).T

# %% [markdown]
# ## Step 3: case by case
#
# A face with two cases counts in both:

# %%
long = []
for label in tables:
    for name, row in per_image[label].iterrows():
        for case in coverage.loc[name, "cases"].split(", "):
            long.append({"case": case, "params": label, "face found": not row["status"].startswith("no face"),
                         "NME %": row["NME %"]})
by_case = pd.DataFrame(long).groupby(["case", "params"]).agg(
    faces=("face found", "size"), found=("face found", "sum"), median_NME=("NME %", "median")).unstack()
by_case

# %%
fig = px.bar(pd.DataFrame(long).groupby(["case", "params"], as_index=False)["NME %"].median(),
             x="case", y="NME %", color="params", barmode="group",
             title="median NME per failure case (faces found only)", width=760, height=380)
fig.update_layout(margin={"t": 50, "b": 40})
fig.show()

# %% [markdown]
# What the numbers say:
#
# * **very dark / very light skin** (step 1): the skin rule misses most of the face; with no
#   large skin blob there is no face region (`no face: no_skin_region` or `low_skin_ratio`),
#   whatever the later stages do. The fix would have to be in the colour rule itself
#   (exercise 1).
# * **skin-coloured background**: the backdrop is the largest skin blob. The paper's construction
#   then takes the backdrop (or a face-sized piece of it) for the face; facegen's `reject_frame`
#   refuses a skin region that touches the top, left and right borders and reports "no face"
#   instead of a wrong one. Count them:

# %%
for label in MODES:
    st = per_image[label]
    bg = [f.name for f in hard if "skin_background" in f.params.cases]
    found = [n for n in bg if not st.loc[n, "status"].startswith("no face")]
    print(f"{label:8s}: face 'found' in {len(found)} of {len(bg)} skin-background pictures, "
          f"median NME of those {st.loc[found, 'NME %'].median():.1f} %")

# %% [markdown]
# A refusal raises the missing rate, but it is better for anyone who uses the points than a
# confident wrong answer.
#
# * **beard, glasses, hair over the forehead**: the face is found, but dark non-skin shapes lie
#   where the rules look: a beard over the chin contour, frames around the eyes (bright in the
#   EyeMap, not skin, full of Canny edges), bangs over the brows. The mean error per group
#   (the classic mode) shows which points suffer (the chin is the `face` group):

# %%
t = tables["classic"].copy()
t["cases"] = t["image"].map(coverage["cases"])
local = []
for case in ("beard", "glasses", "hair_forehead"):
    part = t[t["cases"].str.contains(case) & t["found"]]
    local.append(part.groupby("group")["error_pct"].mean().rename(case))
pd.DataFrame(local).round(1)

# %% [markdown]
# Finally, compare the two settings case by case in the table of step 3. facegen's departures
# were chosen on the easy faces and the astronaut; where a case is worse with them than without,
# a rule tuned on one set of pictures has met another. (Where the paper gives no number at all,
# e.g. the size of the eye search window, `Params.paper()` keeps facegen's value: there is no
# paper's value to go back to.)
#
# Look at one skin-background face under both settings:

# %%
f = next(x for x in hard if "skin_background" in x.params.cases)
pa = facegen.analyze(f.image, facegen.Params.paper(), partial=True)
dot = max(3, f.image.shape[0] // 60)       # point size for this picture's size
pic = draw.draw_ellipse(draw.draw_points(f.image, pa.points, radius=dot), pa.face.center, pa.face.axes, thickness=dot)
try:
    facegen.analyze(f.image, facegen.Params.classic())
    verdict = "classic: found a face"
except facegen.FaceNotFoundError as exc:
    verdict = f"classic: {exc.reason}"
print(verdict)
show(f.image, pa.maps["skin"], pic, titles=(f.name, "skin (Eq. 4-6)", "paper: its face and points"),
     height=260, save="08_background")

# %% [markdown]
# ## Step 4: what the robust mode recovers, and how
#
# `Params.robust()` (= `Params()`, the default) is `Params.classic()` plus six named steps, each one parameter you can switch off
# (and each drawn on the workbench's stage pages beside the paper's result):
#
# | step | parameter | what it does |
# |---|---|---|
# | face prior | `detect.prior = "haar"` | OpenCV's bundled Viola–Jones cascades (frontal, profile, eyes) on a 320 px copy find the face; the skin component that holds it is the face, skin far outside its box is dropped (`detect.bound_search`), and when the skin finds no face-sized region the region comes from the box (`face.prior_check`) |
# | upright face | `detect.roll_step = 15`, `work.derotate` | the roll of a tilted head from the eye cascades' two eyes (on copies turned by ±15° and ±30° when the upright cascades miss them); the working copy is turned so that the eyes lie level, and the points come back turned the other way (`Analysis.angle`) |
# | colour constancy | `skin.constancy = "shades_of_grey"`, `skin.constancy_below = 0.85` | when the paper's rules find skin on less than 85 % of the centre of the cascade's box (a cast), the illuminant's colour is estimated (Finlayson & Trezzi's shades of grey, p = 6) and half of it removed before Eq. 1–6 (map `balanced`); colours the rules already accept are left alone |
# | per-image skin model | `skin.adaptive` | a Gaussian in r-g and in CbCr fitted to the centre of the prior's box; its pixels join the paper's skin (map `skin_model`) |
# | chin contour | `mouth.chin = "arc"` | the chin is the brightness drop along a curve shaped like a chin (rising towards the jaw), less the drop along the opposite curve: a collar or a neckline bulges up, the chin down |
# | consistency | `points.consistency` | a mean face shape fitted to the points (Tukey-weighted least squares drawn towards the shape the box predicts, affine only where a face gives it); points far from it are replaced by its estimate, those a little off drawn towards it (`points.keep`), missing ones estimated, the chin searched again below the consistent mouth (`points.keep_chin`); each change is in the trace |
#
# Which faces does the robust mode rescue (fewer points missing than the classic mode)?

# %%
rescued = per_image["robust"]["missing %"].lt(per_image["classic"]["missing %"])
cmp = pd.DataFrame({m: per_image[m]["missing %"] for m in MODES})
cmp["NME % (robust)"] = per_image["robust"]["NME %"]
cmp["cases"] = coverage["cases"]
cmp[rescued].round(1)

# %% [markdown]
# A very dark face: the paper's skin rule sees almost nothing, so there is no face region;
# the cascade finds the face in the grey image (it does not care about skin colour), the region
# comes from its box, and the mean shape fills in what the rules could not find. The trace says
# which points the consistency step changed and why:

# %%
f = next(x for x in hard if "very_dark" in x.params.cases)
ra = facegen.analyze(f.image, MODES["robust"])
dot = max(3, f.image.shape[0] // 60)
box = tuple(int(v) for v in ra.faces[0].box)
pic = np.array(draw.draw_points(draw.draw_points(f.image, f.points, (0, 160, 255), radius=dot), ra.points, radius=dot - 1))
x0, y0, x1, y1 = box
t = max(1, dot // 2)                     # the cascade's box, drawn as four bars
for bar in (np.s_[y0:y0 + t, x0:x1], np.s_[y1 - t:y1, x0:x1], np.s_[y0:y1, x0:x0 + t], np.s_[y0:y1, x1 - t:x1]):
    pic[bar] = (255, 255, 0)
show(f.image, ra.maps.get("skin_paper", ra.maps["skin"]), ra.maps["skin"], pic,
     titles=("input", "the paper's skin", "robust skin (bounded, with the model)", "box, truth (blue), robust (red)"),
     height=240, save="08_robust")
pd.DataFrame([{"point": t.point, "from": t.before, "to": t.xy, "why": t.note}
              for t in ra.trace if t.rule == "consistency"]).head(12)

# %% [markdown]
# What it cannot do: the mean shape is a frontal adult face, so a turned head or a wide-open
# mouth differs from it by more than its tolerance and is pulled towards the average face; the
# cascade misses faces turned beyond about 30° and faces smaller than about 24 px on its 320 px
# copy; and an estimate is only as good as the box, several % of the eye distance, never the
# precision of a rule that found the right edge. On the easy faces the robust mode is as good as
# the classic mode or better in every group (it leaves their colours alone, and the chin rule keeps
# their short synthetic chins); on the hard ones it finds every point on all twenty; on the
# real dev photos it finds every point on all twelve instead of ten, and the mean error falls
# from about 25 % to about 7 %.

# %% [markdown]
# ## ▶ Try it: one face, one case, your parameters
#
# Pick a case, change the skin thresholds (or any stage parameter) and see whether the face comes
# back, and what it does to the points:

# %%
CASE = "very_dark"            # any of the cases above
SKIN = {"cb_range": (90, 120), "cr_range": (120, 173), "min_r_minus_g": 15}   # Eq. 4 / Eq. 6

f = next(x for x in hard if CASE in x.params.cases)
p = facegen.Params.classic().replace(skin=SKIN)   # the paper's skin rules alone
m = skin.skin_mask(f.image, p.skin)
print(f"{f.name} ({', '.join(f.params.cases)}): skin found in the true face "
      f"{100 * (m & f.mask).sum() / f.mask.sum():.0f} %, outside {100 * (m & ~f.mask).sum() / (~f.mask).sum():.0f} %")
try:
    a = facegen.analyze(f.image, p, partial=True)
    s = evaluate.score(a.points, f.points)
    print(f"face found; NME {s['all']['nme']:.1f} %, missing {s['all']['missing_rate']:.0f} %")
    dot = max(3, f.image.shape[0] // 60)
    pic = draw.draw_points(draw.draw_points(f.image, f.points, (0, 160, 255), radius=dot), a.points, radius=dot - 1)
except facegen.FaceNotFoundError as exc:
    print("no face:", exc)
    pic = f.image
show(f.image, m, draw.mask_difference(f.mask, m & f.mask), pic,
     titles=("input", "skin", "true face: found (grey) / missed (red)", "blue truth, red found"),
     height=240, save="08_try")

# %% [markdown]
# ## Exercises
#
# 1. For the `very_dark` face, widen `cr_range` and `cb_range` and lower `min_r_minus_g` until the
#    face is found. Then run the easy set (`facegen.synthetic.load_set("easy")`) with your values:
#    does the skin outside the face grow? That trade-off is why one fixed colour rule cannot fit
#    every skin tone and light.
# 2. For the `skin_background` faces, turn `reject_frame` off in the classic mode
#    (`facegen.Params.classic().replace(face={"reject_frame": False})`): which faces are then found, and
#    is the skin-ratio fallback of the Conclusions enough to pick the right component?
