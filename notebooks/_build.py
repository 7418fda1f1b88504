"""Build the teaching notebooks from the Python source below (reviewable, regenerable).

    .venv/bin/python notebooks/_build.py            # writes notebooks/*.ipynb, without outputs

Each notebook is a list of ("md", text) and ("code", text) cells. Every notebook starts with
the same setup cell (display helpers only: every formula is facegen's own). The .ipynb files
are committed too; tests/test_notebooks.py executes them and checks that they are stored
without outputs and match this script.
"""

# ruff: noqa: E501  (the long lines are notebook cells: LaTeX and tables that must not wrap)
from __future__ import annotations

import sys
from pathlib import Path

import nbformat

HERE = Path(__file__).resolve().parent

SETUP = '''\
# Setup: facegen, and small helpers that only DISPLAY arrays (every formula is facegen's).
import io
import os

import numpy as np
import pandas as pd
import plotly.express as px
import plotly.graph_objects as go
from IPython.display import Image as PNG
from IPython.display import display
from PIL import Image, ImageDraw

import facegen

pd.set_option("display.precision", 2)
FIGS = os.environ.get("FACEGEN_NB_FIGS")  # set it to a folder to also save every picture


def as_rgb(a):
    """Any map as an RGB uint8 picture: bool black/white, int labels in colours, float grey."""
    a = np.asarray(a)
    if a.ndim == 3:
        return a.astype(np.uint8)
    if a.dtype == bool:
        g = a.astype(np.uint8) * 255
    elif a.dtype.kind in "iu" and a.dtype != np.uint8:  # labels: one colour each, 0 black
        lut = np.random.default_rng(3).integers(70, 256, (int(a.max()) + 1, 3)).astype(np.uint8)
        lut[0] = 0
        return lut[a]
    else:
        f = a.astype(np.float32)
        lo, hi = min(0.0, float(f.min())), float(f.max())
        g = np.clip((f - lo) / ((hi - lo) or 1.0) * 255, 0, 255).astype(np.uint8)
    return np.dstack([g, g, g])


def show(*panels, titles=(), height=240, save=None):
    """Show images and maps side by side, each `height` px high, titled."""
    titles = [titles[i] if i < len(titles) else "" for i in range(len(panels))]
    top = 4 + 12 * max(t.count("\\n") + 1 for t in titles)   # room for the longest title
    tiles = []
    for p, title in zip(panels, titles):
        im = Image.fromarray(as_rgb(p))
        w = max(1, round(im.width * height / im.height))
        im = im.resize((w, height), Image.NEAREST if im.height < height else Image.BILINEAR)
        tile = Image.new("RGB", (w, height + top), "white")
        tile.paste(im, (0, top))
        ImageDraw.Draw(tile).multiline_text((2, 2), title, fill="black", spacing=2)
        tiles.append(tile)
    sheet = Image.new("RGB", (sum(t.width for t in tiles) + 6 * (len(tiles) - 1), height + top),
                      "white")
    x = 0
    for t in tiles:
        sheet.paste(t, (x, 0))
        x += t.width + 6
    if FIGS and save:
        sheet.save(os.path.join(FIGS, f"{save}.png"))
    buf = io.BytesIO()
    sheet.save(buf, "PNG")
    display(PNG(buf.getvalue()))


def draw_points(img, points, color=(255, 40, 40), r=3, names=None):
    """A copy of img with a small circle on each (x, y) point."""
    im = Image.fromarray(as_rgb(img))
    d = ImageDraw.Draw(im)
    for n in names or list(points):
        if n in points:
            x, y = points[n]
            d.ellipse([x - r, y - r, x + r, y + r], outline=color, width=2)
    return np.asarray(im)


def draw_ellipse(img, center, axes, color=(255, 200, 0), width=2):
    """A copy of img with an axis-aligned ellipse outline."""
    im = Image.fromarray(as_rgb(img))
    (cx, cy), (ax, ay) = center, axes
    ImageDraw.Draw(im).ellipse([cx - ax, cy - ay, cx + ax, cy + ay], outline=color, width=width)
    return np.asarray(im)


def draw_triangles(img, triangles, color=(0, 255, 255)):
    """A copy of img with triangle outlines; triangles is (T, 3, 2) of (x, y)."""
    im = Image.fromarray(as_rgb(img))
    d = ImageDraw.Draw(im)
    for tri in np.asarray(triangles):
        d.polygon([tuple(p) for p in tri], outline=color)
    return np.asarray(im)


def crop(a, box, pad=0):
    """a[y0:y1, x0:x1] of an (x0, y0, x1, y1) box, enlarged by pad pixels."""
    x0, y0, x1, y1 = (int(round(v)) for v in box)
    h, w = np.asarray(a).shape[:2]
    return np.asarray(a)[max(0, y0 - pad):min(h, y1 + pad), max(0, x0 - pad):min(w, x1 + pad)]


def overlay(img, mask, color=(255, 0, 0), alpha=0.5):
    """img with mask pixels tinted."""
    out = as_rgb(img).astype(np.float32)
    out[mask] = (1 - alpha) * out[mask] + alpha * np.asarray(color, np.float32)
    return out.astype(np.uint8)


def diff_picture(before, after):
    """Grey where both masks agree, green where only `after` is on, red where only `before`."""
    out = np.where(after[..., None] & before[..., None], 200, 40).astype(np.uint8)
    out = np.repeat(out, 3, axis=2) if out.shape[2] == 1 else out
    out[after & ~before] = (40, 220, 40)
    out[before & ~after] = (230, 40, 40)
    return out
'''


def md(text: str) -> tuple[str, str]:
    return ("md", text)


def code(text: str) -> tuple[str, str]:
    return ("code", text)


# ---------------------------------------------------------------------------------------------
NOTEBOOKS: dict[str, list[tuple[str, str]]] = {}

NOTEBOOKS["00_overview"] = [
    md(r"""# 00 · Overview: a new facial expression from one neutral photo

These notebooks walk through **Sheu, Hsieh & Shou (2014), "Automatic Generation of Facial
Expression Using Triangular Geometric Deformation"** (J. Appl. Res. Technol. 12(6)), as
implemented by the `facegen` library. The method has two halves:

1. **Analysis** (find the face and its feature points), in stages:
   `skin` (Eq. 1–6) → `cleanup` (morphology, section 2.2) → `face` (the face ellipse) →
   `maps` (EyeMap Eq. 7, Canny, lip colour Eq. 8–9, MouthMap Eq. 10, Sobel) →
   `eyes`, `brows`, `mouth`, `nose` (the rules of section 3.1) → `corrections` (Table 1).
2. **Deformation**: predefined triangles over the organs, moved by the amounts of Tables 2–5,
   and a backward warp with bicubic interpolation (Eq. 11–13).

No learning is involved: every step is a colour rule, a morphological operation or a piece of
geometry, which is why every step can be looked at. That is what these notebooks do:

| notebook | stage |
|---|---|
| 01_skin_colour | Eq. 1–6: which pixels are skin |
| 02_noise_filtering | opening, closing, labelling: one face blob |
| 03_face_region | the face width, the 1.1 ellipse, the neck |
| 04_eyes_and_brows | EyeMap (Eq. 7), Canny, the eye and brow rules |
| 05_mouth_and_nose | lip colour (Eq. 8–9), MouthMap (Eq. 10), nostrils, wings, bridge |
| 06_triangles_and_warp | triangles, the (t, s) mapping, bicubic kernel (Eq. 11–13) |
| 07_expressions | Tables 2–5: frown, brow raise, mouth corners, happy/sad/angry/tired |
| 08_where_it_fails | the paper's own failure cases, measured |

Run the cells from the top. Cells marked **▶ Try it** start with a parameter you can change."""),
    code(SETUP),
    md(r"""## The whole pipeline in one call

`facegen.analyze` runs every stage; `facegen.default_face()` is scikit-image's astronaut
photo (Eileen Collins, public domain, 512 × 512)."""),
    code('''\
img = facegen.default_face()
a = facegen.analyze(img, partial=True)   # partial: a feature that is not found is recorded, not raised
print("stages run:", a.done)
print("points found:", len(a.points), "| problems:", [str(e) for e in a.errors] or "none")
show(img, draw_points(img, a.points), crop(draw_points(img, a.points, r=2), a.face.bbox, pad=10),
     titles=("input", "feature points", "the face"), height=300, save="00_points")'''),
    md(r"""Each stage took a few milliseconds; `a.timings` has the seconds per stage:"""),
    code('''\
pd.DataFrame({"ms": {k: 1000 * v for k, v in a.timings.items()}}).T'''),
    md(r"""## One stage at a time

`facegen.start` makes an empty analysis and `facegen.run_stage` runs one stage on a copy, so
each stage's maps can be inspected (and a later stage re-run with other parameters without
recomputing the earlier ones). Each stage *adds* maps:"""),
    code('''\
step = facegen.start(img)
rows = []
for name in facegen.STAGES:
    before = set(step.maps)
    step = facegen.run_stage(step, name)
    rows.append({"stage": name, "new maps": ", ".join(sorted(set(step.maps) - before)),
                 "points so far": len(step.points)})
pd.DataFrame(rows)'''),
    code('''\
show(step.maps["skin"], step.maps["cleaned"], step.maps["face_mask"],
     crop(step.maps["eyemap"], a.face.bbox), crop(step.maps["mouthmap"], a.face.bbox),
     titles=("skin (01)", "cleaned (02)", "face (03)", "EyeMap (04)", "MouthMap (05)"),
     height=200, save="00_stages")'''),
    md(r"""## The feature points

The points follow MPEG-4's feature points (the paper's Figure 3). Side `r` is the person's
right (the left of the picture). `a.points.to_frame()` lists them with where they came from:"""),
    code('''\
a.points.to_frame().head(12)   # x right, y down, in pixels'''),
    md(r"""## A new expression

`facegen.generate` builds the organ triangles from the points, moves them by an expression of
Tables 2–5 and warps the image (notebooks 06 and 07). A wrong point can make a triangle fold;
then generate raises `MeshError`, naming the point, rather than return a broken picture."""),
    md(r"""### ▶ Try it: change the expression and its intensity"""),
    code('''\
EXPRESSION = "happy"      # one of facegen.EXPRESSIONS: happy, sad, angry, tired, frown, ...
INTENSITY = 1.0           # 0 = no change, 1 = the paper's amounts, at most 1.5

print(list(facegen.EXPRESSIONS))
try:
    r = facegen.generate(img, a.points, expression=EXPRESSION, intensity=INTENSITY)
    show(crop(img, a.face.bbox, pad=10), crop(r.image, a.face.bbox, pad=10),
         titles=("neutral", f"{EXPRESSION} x {INTENSITY}"), height=300, save="00_generate")
except facegen.MeshError as exc:
    print("MeshError on the astronaut's detected points:", exc)
    print("The same expression on a synthetic face, whose points are exact:")
    f0 = next(iter(facegen.synthetic.load_set("easy")))
    r = facegen.generate(f0.image, f0.points, expression=EXPRESSION, intensity=INTENSITY)
    (cx, cy), (ax, ay) = f0.ellipse["center"], f0.ellipse["axes"]
    fbox = (cx - 1.3 * ax, cy - 1.2 * ay, cx + 1.3 * ax, cy + 1.2 * ay)
    show(crop(f0.image, fbox), crop(r.image, fbox), titles=("neutral", f"{EXPRESSION} x {INTENSITY}"),
         height=300, save="00_generate")'''),
    md(r"""## The bundled synthetic faces

`data_synthetic/` holds 40 drawn faces whose feature points are known *exactly* (no human
clicking), so that every stage can be measured. `easy` faces are what the paper's rules were
made for; each `hard` face carries one or two of the failure cases named in the paper's
conclusions (notebook 08)."""),
    code('''\
easy = next(iter(facegen.synthetic.load_set("easy")))
hard = list(facegen.synthetic.load_set("hard"))[1]
show(draw_points(easy.image, easy.points, color=(0, 160, 255)), easy.mask,
     draw_points(hard.image, hard.points, color=(0, 160, 255)),
     titles=(f"{easy.name} with its true points", "its true face mask",
             f"{hard.name}: {', '.join(hard.params.cases)}"), height=260, save="00_synthetic")'''),
    md(r"""How close are the found points to the truth? `facegen.evaluate.score` gives the
normalised mean error (NME: mean distance / outer-eye-corner distance, in %) per group:"""),
    code('''\
found = facegen.analyze(easy.image, partial=True)
pd.DataFrame(facegen.evaluate.score(found.points, easy.points)["groups"]).T'''),
    md(r"""## Exercises

1. Run `facegen.analyze` on the hard face above (`hard.image`). Which stage gives up, or which
   group of points has the largest NME? Keep the answer for notebook 08.
2. `facegen.Params()` holds every number of the paper. Print `facegen.Params().to_json()` and
   find the three numbers of Eq. 6 (the Cb/Cr hair filter)."""),
]

# ---------------------------------------------------------------------------------------------
NOTEBOOKS["01_skin_colour"] = [
    md(r"""# 01 · Skin colour (section 2.1, Eq. 1–6)

**Why:** the face is the largest patch of skin-coloured pixels, so the first step is a colour
rule that says, pixel by pixel, "could this be skin?". The rule must not depend much on how
bright the light is, so the paper works in **normalised colour** (Eq. 1), where a pixel and a
twice-as-bright copy of it have the same coordinates:

$$r = \frac{R}{R+G+B},\qquad g = \frac{G}{R+G+B},\qquad r+g+b = 1 .$$

A black pixel (R+G+B = 0) has no colour; facegen gives it r = g = 0, which is never skin."""),
    code(SETUP),
    code('''\
from facegen.analysis import skin
from facegen.params import SkinParams

img = facegen.default_face()
r, g, _ = skin.normalized_rgb(img)          # Eq. 1
print("r, g:", r.dtype, r.shape, "| a skin pixel of the cheek:", img[150, 230], "->",
      f"r = {r[150, 230]:.3f}, g = {g[150, 230]:.3f}")'''),
    md(r"""## Eq. 2: the skin locus

Skin colours of many people under many lights fall in a crescent of the (r, g) plane
(Soriano et al. 2000, the paper's ref. [25]) between two parabolas:

$$g_{low}(r) = -0.776\,r^2 + 0.5601\,r + 0.1766 \;<\; g \;<\; g_{up}(r) = -1.3767\,r^2 + 1.0743\,r + 0.1452 .$$

> **Misprint.** The paper prints $g_{up} = -1.376 r^2 + 1.743 r + 1.452$. That parabola is
> above 1 for every r (and g ≤ 1 always): as an upper bound it rejects nothing, and every
> colour above the lower parabola would pass. facegen uses Soriano's
> coefficients and keeps the printed ones as `skin.PRINTED_LOCUS_UPPER`.

The picture below is made by calling `skin.skin_locus_mask` on a grid of (r, g) values (no
formula is copied here): the white crescent is the locus, the dots are the pixels of the photo."""),
    code('''\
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
      f"printed upper bound {printed[R + G <= 1].mean():.1%}")'''),
    md(r"""The face's pixels lie in the crescent — but so do the orange suit's (the long orange trail
at r ≈ 0.5–0.75): in (r, g) orange *is* a skin colour, only more saturated. The locus alone
cannot tell them apart; the rules below do."""),
    md(r"""## Eq. 3: the white filter

Grey and white pixels sit at $r = g = 1/3$, inside the locus. They are removed with a small
disc around (0.33, 0.33):

$$W = (r-0.33)^2 + (g-0.33)^2 \ge 0.0004 \quad(\text{radius } 0.02).$$

## Eq. 4: skin in RGB

Orange and yellow-green are also inside the locus, so RGB order is added (skin is reddish:
red above green above blue, by a margin):

$$S(r,g) = 1 \iff g_{low} < g < g_{up}\;\wedge\; W \ge 0.0004 \;\wedge\; R > G > B \;\wedge\; R-G > 15 .$$

## Eq. 5–6: the hair filter in YCbCr

Brown and blond hair passes Eq. 4. In YCbCr (BT.601) the chroma of hair differs from skin, so
a pixel must also have

$$90 < C_b < 120 \quad\text{and}\quad 120 < C_r < 173,$$

with

$$\begin{bmatrix}Y\\C_b\\C_r\end{bmatrix} = \begin{bmatrix}16\\128\\128\end{bmatrix} +
\begin{bmatrix}0.257&0.504&0.098\\-0.148&-0.291&0.439\\0.439&-0.368&-0.071\end{bmatrix}
\begin{bmatrix}R\\G\\B\end{bmatrix}.$$

> **Misprints.** The paper prints the matrix without the offsets (16, 128, 128) and with
> +0.071 in the Cr row. Without the offsets Cb of skin is *negative*, so the thresholds
> 90 < Cb < 120 could never hold; with +0.071 a grey pixel would not have Cr = 128. The
> printed version is kept as `skin.PRINTED_YCBCR_MATRIX`.

The skin mask is **Eq. 4 AND Eq. 6**. Each part is a function of its own:"""),
    code('''\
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
                                  "skin": mask.mean()}}).T'''),
    md(r"""Each rule removes something different. The share of each patch that each mask keeps:"""),
    code('''\
patches = {"cheek": (slice(130, 170), slice(210, 250)), "blond hair": (slice(30, 60), slice(180, 260)),
           "orange suit": (slice(350, 450), slice(40, 120)), "grey wall": (slice(20, 80), slice(330, 400))}
masks = skin.skin_masks(img)                 # every mask of section 2.1 at once
pd.DataFrame({name: {k: m[rs, cs].mean() for k, m in masks.items()} for name, (rs, cs) in patches.items()}).T'''),
    md(r"""* the **white filter** and the **RGB rule** remove the light grey wall (near r = g = 1/3);
* the **CbCr rule** removes the orange suit, which passes every part of Eq. 4 (R > G > B by a
  wide margin): orange is exactly the "similar colour" the paper added Eq. 6 for;
* **nothing** removes most of the blond hair: its colour is a light, yellowish skin colour.
  Notebook 02 shows what that does to the face blob, and how it is dealt with.

What would the printed Eq. 5 do?"""),
    code('''\
_, cb_p, cr_p = skin.ycbcr(img, matrix=skin.PRINTED_YCBCR_MATRIX, offset=(0, 0, 0))
face_px = (slice(120, 180), slice(200, 260))   # a patch of cheek
print(f"cheek Cb: BT.601 {cb[face_px].mean():.1f}, printed {cb_p[face_px].mean():.1f}")
print(f"cheek Cr: BT.601 {cr[face_px].mean():.1f}, printed {cr_p[face_px].mean():.1f}")
print("skin pixels with the printed Eq. 5:", int(skin.cbcr_mask(cb_p, cr_p).sum()))'''),
    md(r"""## ▶ Try it: change the thresholds

Change the numbers, run the cell: the right picture shows pixels the change **added** (green)
and **removed** (red) compared with the paper's values."""),
    code('''\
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
show(img, new, diff_picture(paper, new), titles=("input", "your skin mask", "added / removed"),
     height=260, save="01_try")'''),
    md(r"""## Exercises

1. Set `CB_RANGE = (77, 127)` and `CR_RANGE = (133, 173)` (the ranges of Chai & Ngan, often
   quoted for skin). What is added, what is removed? Which would you prefer for this photo?
2. `skin.skin_masks(img, SkinParams(use_cbcr=False))["skin"]` is Eq. 4 alone. Show it beside
   the full mask with `show(...)`: how much of the picture does Eq. 6 remove, and could the
   face still be found without it?"""),
]

# ---------------------------------------------------------------------------------------------
NOTEBOOKS["02_noise_filtering"] = [
    md(r"""# 02 · Noise filtering (section 2.2)

**Why:** the skin mask of Eq. 4–6 is speckled: single pixels of background pass the rule, and
the face has holes (eyes, brows, mouth, nostrils are not skin — which is exactly what later
stages look for). The paper cleans it with binary morphology on a **3 × 3 square**
structuring element $B$:

$$\text{opening: } A \circ B = (A \ominus B) \oplus B, \qquad
\text{closing: } A \bullet B = (A \oplus B) \ominus B .$$

The order matters (section 3.1): **opening first** breaks thin bridges (hair strands, sideburns
that connect the face to the background), **then closing** reconnects the ears to the face and
fills small gaps. Then **connected-component labelling** with 8-adjacency finds the blobs, the
largest one is kept, small blocks are removed and the holes inside are filled."""),
    code(SETUP),
    code('''\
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
print(len(comps), "components; the five largest (pixels):", [c["area"] for c in comps[:5]])'''),
    md(r"""Look at the largest component: with a 3 × 3 element at 512 px, the astronaut's blond
hair (which passes Eq. 4 *and* Eq. 6) stays joined to the face, so the "face" blob includes
hair. A 3 × 3 element is small at 512 px; the paper does not say how large its photos
were (facegen assumes about 240 px, QVGA).

facegen therefore **scales the element with the image** (a named departure,
`CleanupParams.reference_size = 240`: 3 × 3 at 240 px, larger above; 0 gives the paper's fixed
3 × 3). What the pipeline's cleanup stage uses here:"""),
    code('''\
k = cleanup.scaled_kernel_size(skin_mask.shape)
b = facegen.run_stage(a, "cleanup")
print("scaled kernel size at", skin_mask.shape, "->", k, "| the stage used", b.info["kernel_size"])
show(crop(biggest, (150, 20, 330, 260)), crop(b.maps["cleaned"], (150, 20, 330, 260)),
     titles=("paper 3x3: largest", f"scaled {k}x{k}: largest"), height=280, save="02_scaled")'''),
    md(r"""The area of each component, largest first; components below the dashed line are removed
as noise (the face stage of notebook 03 tries the rest in this order when the largest is not a
face):"""),
    code('''\
areas = pd.DataFrame(comps)[["label", "area", "bbox"]].head(15)     # the paper's 3x3, before removal
fig = px.bar(areas, x=areas.index, y="area", hover_data=["bbox"], log_y=True,
             labels={"index": "rank", "area": "pixels"}, title="the 15 largest components (3x3), log scale",
             width=640, height=340)
threshold = b.info["min_component_area"]      # CleanupParams.min_area_fraction of the image
fig.add_scatter(x=[-0.5, len(areas) - 0.5], y=[threshold, threshold], mode="lines",
                line={"dash": "dash", "color": "black"}, name=f"removed below {threshold:.0f} px")
fig.update_layout(legend={"x": 0.6, "y": 0.95})
fig.update_layout(margin={"t": 50, "b": 40})
fig.show()'''),
    md(r"""## ▶ Try it: element size and order

Change the element size, or swap the order to closing-then-opening, and see what the largest
component becomes."""),
    code('''\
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
show(step, lab, largest, diff_picture(b.maps["cleaned"], largest),
     titles=(f"{ORDER} {KERNEL_SIZE}x{KERNEL_SIZE}", "components", "largest, filled",
             "vs the stage (green: yours only)"), height=220, save="02_try")'''),
    md(r"""## Exercises

1. With `KERNEL_SIZE = 3`, compare `ORDER = "open-close"` and `"close-open"`. Which order
   keeps the hair attached to the face, and why does closing first make that worse?
2. Find the smallest `KERNEL_SIZE` for which the largest component's bounding box no longer
   reaches the top of the hair (its `bbox[1]` jumps down to the forehead)."""),
]

# ---------------------------------------------------------------------------------------------
NOTEBOOKS["03_face_region"] = [
    md(r"""# 03 · The face region (sections 2.3 and 3.1, and the Conclusions)

**Why:** the largest skin blob holds the face *and* the neck (both are skin). The paper tried
the chin contour (Canny) to cut them apart, but found it broken by shadows and beards, and
uses face **proportions** instead:

* the **face width** $w$ is the widest row of the blob (at the ears);
* the **face length** is $\ell = 1.1\,w$ (the paper measured 1.3 with hair, 1.1 once hair is
  removed, 1.05 with a covered forehead);
* an ellipse with semi-axes $(w/2, \ell/2)$, hung from the blob's top edge, bounds the face:

$$\left(\frac{x-c_x}{w/2}\right)^2 + \left(\frac{y-c_y}{\ell/2}\right)^2 \le 1 ,\qquad
c_y = \text{top} + \ell/2 ;$$

* below the ellipse is neck.

Then, from the Conclusions: when the largest blob is a skin-coloured backdrop, the **skin ratio**
inside its ellipse is low, so the next-largest blobs are tried in order of size."""),
    code(SETUP),
    code('''\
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
pic = draw_ellipse(overlay(img, neck_part, (0, 120, 255)), center, axes)
show(blob, pic, face_part, titles=("largest blob", "paper's ellipse (neck in blue)", "face part"),
     height=280, save="03_paper")'''),
    md(r"""The astronaut's neck is hidden by her collar, so her blob ends at the chin. On a synthetic
face the neck shows, and the width of the blob row by row tells the story: it grows to the
ears, shrinks along the jaw and then stays about constant down the neck.
`face_region.row_extents` gives the left and right column of every row:"""),
    code('''\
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
pic = draw_ellipse(overlay(face.image, fblob & ~face.mask, (0, 120, 255)), f_center, f_axes)
show(pic, titles=("1.1 ellipse; blue: blob that is not face (ears, neck)",), height=300, save="03_neck")'''),
    md(r"""Where the 1.1 ellipse ends below the jaw/neck junction, the neck between the two counts as
face. That is what facegen's `neck_mode="junction"` departure (below) is for."""),
    md(r"""## What facegen changes, and why

The paper's construction is reachable as `face_region.paper_params()`. The defaults depart from
it in named parameters (see `facegen.analysis.face_region`'s docstring), each because the paper's rule
failed on the bundled faces:

| parameter | paper | default | why |
|---|---|---|---|
| `neck_mode` | `"ellipse"` | `"junction"` | the 1.1 ellipse left the neck in every synthetic face mask |
| `length_mode` | `"ratio"` (1.1 w) | `"measured"` (top to chin, within 1.05–1.3 w) | 1.1 cut the astronaut's chin off |
| `margin` | 0 | 0.1 | the widest skin row lies a few pixels inside the jaw line |
| `reject_frame` | off | on | a skin-coloured backdrop touching three borders is not a face |

Measured on the synthetic easy set against the true face masks (intersection over union):"""),
    code('''\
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
iou'''),
    code('''\
pa = facegen.analyze(img, paper_p, until="face")
da = facegen.analyze(img, until="face")
pic = draw_ellipse(draw_ellipse(img, pa.face.center, pa.face.axes, (255, 60, 60)),
                   da.face.center, da.face.axes, (60, 255, 60))
view = (120, 20, 330, 280)
show(crop(pic, view), crop(overlay(img, pa.maps["face_mask"]), view), crop(overlay(img, da.maps["face_mask"], (0, 200, 0)), view),
     titles=("red: paper, green: default", "paper face_mask", "default face_mask"),
     height=280, save="03_compare")'''),
    md(r"""With the paper's 3 × 3 element the blond hair is part of the blob (notebook 02), so the
blob's "top edge" is the top of the hair and the 1.1 ellipse hangs from there: it covers the
hair and the forehead and stops above the mouth. The defaults start from the hair-free blob and
measure the length down to the chin."""),
    md(r"""## ▶ Try it: the aspect ratio

The paper chose 1.1 among its measured 1.05 (covered forehead), 1.1 and 1.3 (with hair).
Change it and watch the ellipse and the IoU of the first easy face:"""),
    code('''\
ASPECT_RATIO = 1.1           # the paper: 1.1
LENGTH_MODE = "ratio"        # "ratio" (the paper: length = ASPECT_RATIO x width) or "measured"

f = next(iter(facegen.synthetic.load_set("easy")))
p = paper_p.replace(face={"aspect_ratio": ASPECT_RATIO, "length_mode": LENGTH_MODE})
t = facegen.analyze(f.image, p, until="face")
m = t.maps["face_mask"]
print(f"length/width = {t.face.length / t.face.width:.2f}; "
      f"IoU with the true mask {(m & f.mask).sum() / (m | f.mask).sum():.3f}")
show(draw_ellipse(f.image, t.face.center, t.face.axes), diff_picture(f.mask, m),
     titles=("ellipse", "green: extra, red: missed"), height=300, save="03_try")'''),
    md(r"""## Exercises

1. For the first easy face, find the aspect ratio (in `"ratio"` mode) that gives the best IoU.
   Is it near 1.1? What do the red and green pixels tell you about where the ellipse is wrong?
2. Look at `facegen.analyze(img).info["face_candidates"]`: which components did the face stage
   consider, and what were their skin ratios?"""),
]

# ---------------------------------------------------------------------------------------------
NOTEBOOKS["04_eyes_and_brows"] = [
    md(r"""# 04 · Eyes and brows (section 2.3, Eq. 7, rules of section 3.1)

**Why:** the eye is a bright white beside a dark pupil, so in the luma channel $Y$ it is a place
of strong local contrast. Grey-level dilation (local maximum) divided by grey-level erosion
(local minimum) is large exactly there — the **EyeMap** of Hsu et al. (2002):

$$\text{EyeMap} = \frac{Y \oplus SE}{Y \ominus SE + 1},\qquad
(Y\oplus SE)(x) = \max_s \big[Y(x+s) + SE(s)\big],\quad
(Y\ominus SE)(x) = \min_s \big[Y(x+s) - SE(s)\big],$$

with the non-flat 7 × 7 element $SE$ printed in the paper (0.7498 at the corners … 2.9992 in the
middle). The EyeMap alone does not give the corners precisely, so the eye points come from
three cues together: **EyeMap** high, **not skin** (the skin mask has holes at the eyes) and
**Canny** edges, searched in the **upper two fifths** of the face region.

Then rules correct the candidates:

1. eye height ≤ 2/3 eye width (else the points fell on the brow: rescan);
2. the corners' y lies between the upper and lower points;
3. eye width ≤ 2.5 × eye height (else keep the corner nearest the nose).

The brows are searched above each eye, with five rules: above the eye; at least as wide as the
eye; the top between start and end; top at most 3 eye heights above the eye; start/end not
above the top."""),
    code(SETUP),
    code('''\
from facegen.analysis.features import maps as fmaps
from facegen.params import EyeParams

print("the structuring element of Eq. 7:")
print(np.array2string(fmaps.EYEMAP_SE, precision=4, max_line_width=120))
img = facegen.default_face()
a = facegen.analyze(img, partial=True)
box = a.face.bbox
show(crop(img, box), crop(a.maps["eyemap"], box), crop(a.maps["canny"], box),
     crop(~a.maps["skin"], box), titles=("face", "EyeMap (Eq. 7)", "Canny", "not skin"),
     height=260, save="04_maps")'''),
    md(r"""The EyeMap is a function of its own, `fmaps.eye_map(Y)`. Note how the dark brows and
nostrils are bright too: the map says "contrast", not "eye", which is why the search is limited
to a band of the face and combined with the other cues.

The yellow box below is the paper's band, the upper two fifths of the face region. facegen
looks a little further down too (to `EyeParams.max_fraction` of the face length), where a
candidate pair counts only half (`outside_weight`): when the face region is cut wrong (hair
of skin colour on top, notebook 03), the eyes can lie below the band."""),
    code('''\
y = fmaps.luma(img)
em = fmaps.eye_map(y)
bx0, by0, bx1, by1 = a.info["maps_bbox"]     # the stage computes its maps on the face box only
print("EyeMap", em.dtype, em.shape, "| same as the stage's map inside its box:",
      np.allclose(em[by0:by1, bx0:bx1], a.maps["eyemap"][by0:by1, bx0:bx1]))
x0, y0, x1, y1 = a.info["eye_band"]         # the upper two fifths of the face region
pic = draw_points(img, a.points, names=[n for n in facegen.LOCATED_POINTS
                                        if n.startswith(("eye_", "brow_"))], r=1)
im = Image.fromarray(pic)
ImageDraw.Draw(im).rectangle([x0, y0, x1, y1], outline=(255, 220, 0))
show(crop(np.asarray(im), box, pad=5), crop(a.maps["eye_mask"], box), crop(a.maps["brow_mask"], box),
     titles=("upper 2/5 band (yellow), points", "eye mask", "brow mask"), height=260,
     save="04_points")'''),
    md(r"""## Why each point is where it is

Every rule that looked at a point left a step in `a.trace`: the candidate, then each rule
keeping or correcting it."""),
    code('''\
trace = pd.DataFrame([vars(t) for t in a.trace])
right = trace[trace.point.str.startswith(("eye_r", "brow_r"))]
print(f"{len(right)} steps for the right eye and brow; all but 'kept':")
right[right.action != "kept"][["point", "rule", "action", "xy", "before", "note"]]'''),
    md(r"""## ▶ Try it: the eye rules on the synthetic faces

Rule 3's bound of 2.5 cuts ordinary eyes (an open eye is often 3–4 times wider than high), so
facegen's default is 4.0 (`EyeParams.max_width_to_height`). Change the bounds and measure the
eye error (NME, % of the outer-eye-corner distance) on a few easy faces, against the paper's value.
The eyes are re-run alone from a cached analysis (`facegen.run_stage`)."""),
    code('''\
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
res'''),
    md(r"""The face where your rules change the eye error most, both eyes (blue: truth, orange:
facegen's defaults, red: your rules):"""),
    code('''\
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
pic = draw_points(f.image, f.points, (0, 160, 255), names=names, r=4)
pic = draw_points(pic, default.points, (255, 160, 0), names=names, r=3)
pic = draw_points(pic, mine.points, names=names, r=2)
show(crop(pic, ebox), titles=(f"{f.name}: blue truth, orange default, red yours",), height=260, save="04_try")'''),
    md(r"""## Exercises

1. With the paper's `MAX_WIDTH_TO_HEIGHT = 2.5`, which corner did rule 3 move in the picture,
   and where did it put it? Why is "keep the corner nearest the nose" a reasonable choice?
   Which value between 2.5 and 4.0 gives the lowest mean eye error?
2. Brow rule 4 allows the brow top to be at most `BrowParams.max_gap_eye_heights = 3` eye
   heights above the eye top. Re-run only the `brows` stage with 1.5 on the astronaut:
   `b = facegen.run_stage(facegen.analyze(img, until="eyes"), "brows", params=facegen.Params().replace(brows={"max_gap_eye_heights": 1.5}))`,
   and read `b.trace`: which points does rule 4 correct now, and where do they go?"""),
]

# ---------------------------------------------------------------------------------------------
NOTEBOOKS["05_mouth_and_nose"] = [
    md(r"""# 05 · Mouth and nose (section 2.3, Eq. 8–10)

## Lip colour

**Why:** in the (r, g) plane lips lie at the lower edge of the skin locus (redder, less green),
so the paper shifts the locus's lower parabola up a little and keeps the band between (Eq. 8):

$$-0.776\,r^2 + 0.5601\,r + 0.1766 \;<\; g \;<\; -0.776\,r^2 + 0.5601\,r + 0.2123,$$

and adds an RGB rule (Eq. 9): $R-G>30,\; R-B>30,\; G>20,\; B>20$.

## MouthMap

Lips are redder than the skin around them. Hsu et al. observed that on the lips $C_r^2$
responds strongly while the ratio $C_r/C_b$ responds relatively weakly; on skin the two are about
balanced. Their **MouthMap** (Eq. 10) is therefore large where $C_r^2$ is high *and* exceeds
$\eta\,C_r/C_b$, with $\eta$ chosen so that the two terms balance on the average face pixel:

$$\text{MouthMap} = C_r^2\,\big(C_r^2 - \eta\, C_r/C_b\big)^2,\qquad
\eta = 0.95\,\frac{\frac1n\sum_{fg} C_r^2}{\frac1n\sum_{fg} C_r/C_b},$$

with $C_r, C_b$ normalised to [0, 255] and the sums over the face pixels.

> **Misprint.** The paper prints the denominator of $\eta$ as $C_r\,C_b$; Hsu et al. (its
> ref. [18]) define it as $C_r/C_b$, the same ratio as in the map. facegen follows Hsu.

The MouthMap is binarised, joined with the lip-colour pixels, and the mouth points are read off
the resulting blob (corners = leftmost/rightmost, top/bottom at the centre column...)."""),
    code(SETUP),
    code('''\
from facegen.analysis.features import maps as fmaps

img = facegen.default_face()
a = facegen.analyze(img, partial=True)
mbox = a.info["mouth_box"]
print("mouth search box", mbox, "| eta of Eq. 10:", round(a.info["mouth_eta"], 3))
show(crop(img, mbox, 10), crop(a.maps["lip_locus"], mbox, 10), crop(a.maps["lip_rgb"], mbox, 10),
     crop(a.maps["mouthmap"], mbox, 10), crop(a.maps["mouth_mask"], mbox, 10),
     crop(draw_points(img, a.points, names=[n for n in facegen.LOCATED_POINTS if n.startswith("mouth")], r=2), mbox, 10),
     titles=("mouth box", "Eq. 8 lip locus", "Eq. 9 RGB", "MouthMap Eq. 10", "mouth blob", "points"),
     height=150, save="05_mouth")'''),
    md(r"""## ▶ Try it: η and the threshold

η sets which chroma ratio counts as "lip". `fmaps.mouth_map` takes the factor (0.95 in the
paper) or η itself; the map is scaled to [0, 1]. Change them and look at the binarised map.
(A single threshold keeps only the brightest bits of the lips; the mouth stage therefore also
keeps weaker pixels connected to them, above `MouthParams.mouthmap_low_threshold`, and adds the
lip-colour pixels of Eq. 8–9 nearby.)"""),
    code('''\
ETA_FACTOR = 0.95            # Eq. 10 (Hsu et al.: 0.95)
THRESHOLD = 0.5              # binarisation, share of the MouthMap maximum (MouthParams.mouthmap_threshold)

face = a.maps["face_mask"]
mm, eta = fmaps.mouth_map(img, mask=face, eta_factor=ETA_FACTOR, return_eta=True)
inside = mm * face
print(f"eta = {eta:.3f}")
show(crop(inside, mbox, 30), crop(inside >= THRESHOLD * inside.max(), mbox, 30),
     titles=(f"MouthMap, eta factor {ETA_FACTOR}", f">= {THRESHOLD} x max"), height=220,
     save="05_try")'''),
    md(r"""## The nose

The nose lies between the eye line and the upper lip. Three cues, three kinds of point:

* **centre**: the nostrils are the darkest spots of the lower nose; $y$ = the lowest nostril
  point, $x$ = the midpoint of the two nostrils;
* **wings**: in the Canny edges, the outermost edge points beside the nostrils (the lowest ones
  if there are several);
* **bridge**: on the row halfway between the nose centre and the eye centres, the leftmost and
  rightmost strong responses of the **vertical Sobel** filter $\partial I/\partial x$ (the sides
  of the nose ridge are vertical edges)."""),
    code('''\
nbox = a.info["nose_box"]
nose_names = [n for n in facegen.LOCATED_POINTS if n.startswith("nose")]
show(crop(img, nbox, 10), crop(a.maps["grey"], nbox, 10), crop(a.maps["canny"], nbox, 10),
     crop(np.abs(a.maps["sobel"]), nbox, 10),
     crop(draw_points(img, a.points, names=nose_names, r=2), nbox, 10),
     titles=("nose box", "grey (nostrils dark)", "Canny (wings)", "|vertical Sobel|", "points"),
     height=170, save="05_nose")
a.points.to_frame().set_index("name").loc[nose_names]'''),
    md(r"""Judge for yourself: are these where you would put them? The same stages on a synthetic
face, where the true points are known (blue: truth, red: found), and their error in % of the
outer-eye-corner distance:"""),
    code('''\
face = next(iter(facegen.synthetic.load_set("easy")))
found = facegen.analyze(face.image, partial=True)
xs = [face.points[n][0] for n in nose_names]
ys = [face.points[n][1] for n in nose_names]
sbox = (min(xs) - 40, min(ys) - 40, max(xs) + 40, max(ys) + 30)
pic = draw_points(draw_points(face.image, face.points, (0, 160, 255), names=nose_names, r=3),
                  found.points, names=nose_names, r=2)
show(crop(pic, sbox), crop(np.abs(found.maps["sobel"]), sbox), crop(found.maps["canny"], sbox),
     titles=("blue truth, red found", "|vertical Sobel|", "Canny"), height=200, save="05_nose_synth")
table = facegen.evaluate.point_table(found.points, face.points)
table.set_index("name").loc[nose_names, ["error_pct"]].T'''),
    md(r"""## ▶ Try it: the nostril percentile

The nostrils are "the darkest `dark_percentile` % of the lower nose box" (5 % by default). Re-run
only the nose stage from a cached analysis and see where the centre goes:"""),
    code('''\
DARK_PERCENTILE = 5.0        # NoseParams.dark_percentile

before_nose = facegen.analyze(img, until="mouth")
n = facegen.run_stage(before_nose, "nose", params=facegen.Params().replace(nose={"dark_percentile": DARK_PERCENTILE}))
print({k: tuple(round(v, 1) for v in n.points[k]) for k in n.points if k.startswith("nose")})
show(crop(draw_points(img, n.points, names=nose_names, r=2), nbox, 10), titles=("nose points",),
     height=200)'''),
    md(r"""## Exercises

1. Set `ETA_FACTOR` to 0.5 and then 1.5. Which parts of the face light up in the MouthMap, and
   why does a factor near 1 (η near the face's mean ratio) single out the lips?
2. On a synthetic easy face (`next(iter(facegen.synthetic.load_set("easy")))`), measure the
   mouth and nose NME with `facegen.evaluate.score(found.points, face.points)` for
   `DARK_PERCENTILE` 2, 5 and 15."""),
]

# ---------------------------------------------------------------------------------------------
NOTEBOOKS["06_triangles_and_warp"] = [
    md(r"""# 06 · Triangles and the warp (section 2.4, Eq. 11–13)

**Why triangles:** three points define an affine map exactly. If the face around the organs is
cut into triangles whose corners are feature points, moving the points moves each triangle by
its own affine map, and neighbouring triangles agree along their shared edges: the picture
stretches without tearing. The paper does **not** triangulate the whole face (Delaunay); the
triangles are **predefined per organ** (its Figures 4, 6, 7, 9), with **correction points**
(Table 1) around each organ so that the skin around it moves along.

**Which triangle is a pixel in?** Eq. 11: $P$ is inside $ABC$ when the three sub-triangles add
up to the whole,

$$S(PAB) + S(PAC) + S(PBC) = S(ABC),\qquad
S(ABC) = \tfrac12\,\big|A_xB_y + B_xC_y + C_xA_y - A_yB_x - B_yC_x - C_yA_x\big| .$$

(The paper prints the last term as $C_xA_y$ a second time; the shoelace formula has $C_yA_x$.
With floating-point corners "equal" needs a tolerance; facegen evaluates the same test as
barycentric coordinates $\ge 0$, see `warp.triangle_ids`.)

**Where does its colour come from?** Backward mapping: for $P$ in the *deformed* triangle
$ABC$ solve $\vec{AP} = t\,\vec{AB} + s\,\vec{AC}$, then sample the original image at
$A' + t\,\vec{A'B'} + s\,\vec{A'C'}$ in the original triangle $A'B'C'$.

**How to sample between pixels?** Bicubic convolution over the 4 × 4 neighbours (Eq. 12),
with the kernel of Eq. 13 (cubic convolution with $a=-1$):

$$P = \sum_{m=-1}^{2}\sum_{n=-1}^{2} X_{x+m,\,y+n}\, h_c(m-\Delta x)\, h_c(n-\Delta y),\qquad
h_c(x) = \begin{cases}1 - 2|x|^2 + |x|^3 & |x|<1\\ 4 - 8|x| + 5|x|^2 - |x|^3 & 1\le|x|<2\\ 0 & \text{otherwise.}\end{cases}$$

(The paper prints the indices of Eq. 12 garbled; this is the usual form, with $\Delta x, \Delta y$
the fractional parts of the source position.) Pixels outside every moved triangle are the input
pixels, bit for bit.

Around the eyes facegen uses the paper's *modified* triangulation (its Figure 9: brow start/end,
eye corner and eye upper point), under which the white of the eye shrinks as the lid closes,
rather than Figure 7's."""),
    code(SETUP),
    code('''\
from facegen import mesh
from facegen.deformation import warp

face = next(iter(facegen.synthetic.load_set("easy")))   # exact points: the mesh is not blurred by detection errors
img, pts = face.image, face.points
r = facegen.generate(img, pts, displacements={"mouth_r_corner": (0, 0)})   # no move: just the mesh
m = r.meshes["face"]
print(f"one mesh over eyes, brows, nose and mouth: {len(m.names)} points, {len(m.triangles)} triangles")
print("a few triangles, by point names:", m.triangle_names[:4])
fbox = np.r_[m.xy.min(0) - 10, m.xy.max(0) + 10]
show(crop(draw_triangles(img, r.source_mesh), fbox), titles=("the predefined triangles",),
     height=380, save="06_mesh")'''),
    md(r"""## Which triangles are the paper's

The one mesh is the paper's organ meshes joined: `facegen.deformation.explain.organ_of_triangles` reads
each triangle's point names against `facegen.deformation.mesh`'s name tables: the **brows** of Figure 6,
the **eyes and eyelids** of Figure 9 and the **mouth** of Figure 4b are the paper's; the
**nose** and **cheek** triangles that join them, the triangles **above the brows** (to a fixed
point, `WarpParams.brow_headroom`) and the **anchor ring**'s stitching are ours. White dots are
the paper's points (feature points and Table 1 correction points), hollow squares ours."""),
    code('''\
from facegen.deformation import explain

print(pd.Series(explain.organ_of_triangles(m)).value_counts().to_string())
show(crop(explain.draw_organs(img, m, legend=False), fbox),
     crop(explain.draw_organs(img, m, paper_only=True, legend=False), fbox),
     titles=("every triangle, by organ", "the paper's triangles only"), height=380,
     save="06_organs")
r_happy = facegen.generate(img, pts, "happy")
explain.organ_table(m, r_happy.transforms["face"].dst)   # happy: which organs move, how much'''),
    md(r"""The outer points named `face_ring_NN` are fixed **anchors** (not in the paper, see
`facegen.deformation.mesh`): without them the brow top and the mouth corners, which lie on the paper's
outer boundary, could not move outwards without folding a triangle, and the moved skin would
meet the unmoved skin along a visible seam. With the ring the displacement fades to zero.
Likewise `mouth_r_cheek` and `mouth_l_cheek`, fixed points beside the mouth corners
(`WarpParams.cheek_reach`), carry the cheek triangles further out, so that a corner moving out
and down does not fold the narrow triangle beside it.

## Eq. 13: the kernel

`warp.cubic_kernel` with the paper's $a=-1$, Keys' $a=-0.5$ and OpenCV's $a=-0.75$:"""),
    code('''\
x = np.linspace(-2.5, 2.5, 501)
curves = pd.DataFrame({"x": x, **{f"a = {a_}": warp.cubic_kernel(x, a=a_) for a_ in (-1.0, -0.75, -0.5)},
                       "bilinear": warp.bilinear_kernel(x)})
fig = px.line(curves, x="x", y=curves.columns[1:], title="interpolation kernels h(x)", width=640,
              height=340, labels={"value": "h(x)", "variable": "kernel"})
fig.update_layout(margin={"t": 50, "b": 40})
fig.show()'''),
    md(r"""## ▶ Try it: move a point

Move one or more points (pixels, x right, y down), choose the kernel, and see the deformed
triangles, the result, and which pixels changed (everything else is the input, bit for bit)."""),
    code('''\
DISPLACEMENTS = {"mouth_r_corner": (-6, -8), "mouth_l_corner": (6, -8)}   # name -> (dx, dy) px
KERNEL = "bicubic"           # "bicubic" (Eq. 12-13) or "bilinear"
CUBIC_A = -1.0               # Eq. 13: -1 (paper); -0.5 (Keys); -0.75 (OpenCV)

p = facegen.Params().replace(warp={"kernel": KERNEL, "cubic_a": CUBIC_A})
r = facegen.generate(img, pts, displacements=DISPLACEMENTS, params=p)
changed = (r.image != img).any(axis=2)
moved = [i for i, t in enumerate(r.target_mesh) if not np.allclose(t, r.source_mesh[i])]
print(f"{len(moved)} triangles moved; {changed.sum()} pixels changed; warp took {1000 * r.timings['total']:.0f} ms")
mbox = (min(pts["mouth_r_corner"][0], pts["mouth_l_corner"][0]) - 60, pts["nose_center"][1] - 20,
        max(pts["mouth_r_corner"][0], pts["mouth_l_corner"][0]) + 60, pts["mouth_bottom"][1] + 50)
show(crop(draw_triangles(img, r.source_mesh[moved]), mbox),
     crop(draw_triangles(r.image, r.target_mesh[moved], (255, 120, 0)), mbox),
     crop(r.image, mbox), crop(changed, mbox),
     titles=("source triangles", "deformed triangles", "result", "changed pixels"), height=220,
     save="06_try")'''),
    md(r"""## Which triangle holds each pixel

`warp.triangle_ids` rasterises the deformed triangles (the test of Eq. 11 at every pixel
centre; a centre on an edge shared by two triangles goes to one of them): every covered pixel
gets the index of its triangle."""),
    code('''\
tr = r.transforms["face"]
rows_, cols_, tri_, _ = warp.triangle_ids(img.shape[:2], tr.dst, tr.triangles,
                                          np.flatnonzero(tr.moved))   # only the moved triangles
ids = np.zeros(img.shape[:2], np.int32)
ids[rows_, cols_] = tri_ + 1
show(crop(ids, mbox), titles=("triangle of each pixel",), height=220, save="06_ids")'''),
    md(r"""## ▶ One pixel, step by step

`facegen.deformation.explain.explain_pixel` takes one output pixel of a moved triangle and redoes what
`generate` did: the triangle ABC that holds it (Eq. 11's areas), its $(t, s)$, the source
$A' + t\,\vec{A'B'} + s\,\vec{A'C'}$ in the original triangle, the 4 × 4 taps there with their
Eq. 13 weights, and their sum, which is the pixel `generate` wrote. Change `PIXEL` (it must be
in a moved triangle: the tinted ones above) or the kernel in the cell above."""),
    code('''\
PIXEL = None                 # (x, y); None: the middle pixel of the moved triangles
rows_m, cols_m, _ = explain.moved_pixels(r)
xy = PIXEL or (int(cols_m[len(cols_m) // 2]), int(rows_m[len(rows_m) // 2]))
e = explain.explain_pixel(img, r, xy, params=p)
print(e.summary())
print("the recomputed value is generate's pixel:", e.matches)
e.tap_table()'''),
    md(r"""## Too far: MeshError

A displacement that would turn a triangle over (or push a point off the picture) raises
`facegen.MeshError`, naming the point; `clamp=True` shortens it instead:"""),
    code('''\
too_far = {"mouth_r_corner": (0, -200)}
try:
    facegen.generate(img, pts, displacements=too_far)
except facegen.MeshError as exc:
    print("MeshError:", exc)
print("with clamp=True the factor kept:", facegen.generate(img, pts, displacements=too_far, clamp=True).clamped)'''),
    md(r"""## The Conclusions: an eye on the forehead

The paper's section 4: since every pixel only needs its triangle's three source corners, an
organ can be drawn *anywhere* by changing the original image coordinates of its triangles
("eye transformation can be generated in the specified forehead and mouth").
`facegen.transfer` does it with the same warp; pixels outside the target triangles are the
input's."""),
    code('''\
third = facegen.transfer(img, pts, organ="eye_r", to="forehead")
on_mouth = facegen.transfer(img, pts, organ="eye_l", to="mouth")
show(crop(third.image, fbox), crop(on_mouth.image, fbox),
     titles=("eye_r -> forehead", "eye_l -> mouth (its 4 points)"), height=380,
     save="06_transfer")
try:
    facegen.transfer(img, pts, organ="eye_r", to="eye_r")
except facegen.MeshError as exc:
    print("MeshError:", exc)'''),
    md(r"""## Beyond the paper: a smooth deformation (`WarpParams.mode = "smooth"`)

Each triangle's map is affine, so the deformation's **derivative jumps on every edge**
between two differently moved triangles: a crease, which shows on real faces as lines across
the cheeks and between the brows and a kinked chin in *sad*. `mode="smooth"` keeps the same
points, the same displacements and the same fixed anchors, but interpolates the displacement
over the same triangles with **Clough–Tocher** patches (each triangle split at its centroid
into three cubic Bézier pieces; value and gradient given at every corner): continuous in its
first derivatives, zero slope at every fixed point and at the anchor ring, so exactly the same
triangles move and every other pixel is still the input's. It is sampled with the same
Eq. 12–13 kernel. `facegen.deformation.mesh.crease` measures the largest jump of the Jacobian across an
edge."""),
    code('''\
from facegen.deformation.mesh.smooth import SmoothTransform, crease

smooth_p = facegen.Params().replace(warp={"mode": "smooth"})
r_tri = facegen.generate(img, pts, "sad")
r_smo = facegen.generate(img, pts, "sad", params=smooth_p)
tr = r_tri.transforms["face"]
print(f"crease (largest Jacobian jump across an edge): triangles {crease(tr):.3f}, "
      f"smooth {crease(tr, smooth=True):.1e}")
print("pixels outside the moved triangles, both modes identical to the input:",
      np.array_equal(r_tri.image[~(r_tri.image != img).any(2) & ~(r_smo.image != img).any(2)],
                     img[~(r_tri.image != img).any(2) & ~(r_smo.image != img).any(2)]))
show(crop(r_tri.image, fbox), crop(r_smo.image, fbox), titles=("sad: triangles (paper)", "sad: smooth"),
     height=380, save="06_smooth")
# the vertical displacement along a line across the face, below the mouth corners
y = float(pts["mouth_bottom"][1])
xs = np.linspace(fbox[0] + 12, fbox[2] - 12, 400)
line = np.c_[xs, np.full_like(xs, y)]
st_ = SmoothTransform(tr)
prof = pd.DataFrame({"x": xs, "triangles": (tr.inverse(line) - line)[:, 1],
                     "smooth": (st_.inverse(line) - line)[:, 1]})
fig = px.line(prof, x="x", y=["triangles", "smooth"], width=640, height=300,
              labels={"value": "source - target, y (px)", "variable": "mode"},
              title="the displacement along a row below the mouth: kinks vs smooth")
fig.update_layout(margin={"t": 50, "b": 40})
fig.show()'''),
    md(r"""## Exercises

1. Zoom on the lips with `KERNEL = "bilinear"` and with `"bicubic"`, `CUBIC_A = -1` and
   `-0.5`. Which one is sharpest? Which one overshoots (a light halo along a dark edge)?
2. Move `brow_r_top` up by 15 px. Which triangles move (draw `r.source_mesh[moved]`)? Does
   any pixel of the mouth change?
3. Draw the `smooth` profile above for `"happy"` and a row through the cheeks: where are the
   triangles' kinks, and which mesh edges are they on?"""),
]

# ---------------------------------------------------------------------------------------------
NOTEBOOKS["07_expressions"] = [
    md(r"""# 07 · Expressions (Tables 2–5)

The paper builds expressions from a few **atomic actions**, each a set of point displacements
measured in the organ's own size (so they work for any face size):

* **Frown** (Table 2): brow start down 1/7 brow width and inward 1/4 brow width; the brow upper
  point moves 1/3 of the start point's vector.
* **Brow raise** (Table 3): brow start up 1/9 brow length; end down 1/12; upper point down 1/12.
* **Mouth corners up / down** (Table 4), in units of the lip length $L$ (corner to corner):

| point | corners up | corners down |
|---|---|---|
| corner | up and out $L/4$ | down and out $L/3$ |
| lip upper point | down $L/15$ | — |
| lip lower point | up $L/9$ | down $L/6$ |
| upper left/right | out $L/15$ | slightly down $L/15$ |
| lower left/right | up and out $L/15$ | down and out $L/15$ (left), $L/11$ (right) |

* **Table 5** combines them: *happy* = corners up, lower lids slightly up; *sad* = lids slightly
  closed, brow start up, centre and end down, corners strongly down; *angry* = frown, upper lids
  lightly closed, lips down; *tired* = upper lids towards the lower lids, corners slightly down.

Every move is written in the **face frame** — $\vec u$ points away from the face's midline
("out"), $\vec v$ towards the chin ("down") — in units $L$ of the organ's own size (brow length,
lip length, lid height), and the whole expression is scaled by an intensity $k$:

$$\Delta p = k\,L\,\big(\text{out}\;\vec u + \text{down}\;\vec v\big),$$

so "corner up and out by $L/4$" is $\text{out} = \tfrac{1}{4\sqrt2}$, $\text{down} = -\tfrac{1}{4\sqrt2}$ (along the 45° diagonal).

"Slightly" and "lightly" have no number in the paper; facegen names its choices
(`facegen.deformation.expressions.SLIGHTLY`, `LIGHTLY`, ...) so you can see and change them."""),
    code(SETUP),
    code('''\
from facegen.deformation import expressions

print({k: getattr(expressions, k) for k in ("SLIGHTLY", "LIGHTLY", "TIRED_LIDS", "EYE_CLOSE", "LOWER_LID_RAISE")})
face = next(iter(facegen.synthetic.load_set("easy")))
img, pts = face.image, face.points
fbox = (pts["brow_r_outer"][0] - 40, pts["brow_r_top"][1] - 50,
        pts["brow_l_outer"][0] + 40, pts["face_bottom"][1] + 10)
results = {name: facegen.generate(img, pts, expression=name)
           for name in ("neutral", "happy", "sad", "angry", "tired")}
show(*(crop(r.image, fbox) for r in results.values()), titles=tuple(results), height=260,
     save="07_presets")'''),
    md(r"""An expression is data: its displacements for these points, in pixels."""),
    code('''\
d = facegen.EXPRESSIONS["corners_up"].displacements(pts)
pd.DataFrame(d, index=["dx", "dy"]).T'''),
    code('''\
def arrows(image, disp, scale=1.0, color=(255, 40, 40)):
    im = Image.fromarray(image.copy())
    dr = ImageDraw.Draw(im)
    for n, (dx, dy) in disp.items():
        x, y = pts[n]
        dr.line([x, y, x + scale * dx, y + scale * dy], fill=color, width=2)
        dr.ellipse([x - 2, y - 2, x + 2, y + 2], fill=(0, 160, 255))
    return np.asarray(im)

# arrows drawn twice their length, so that the small moves show
show(*(crop(arrows(img, facegen.EXPRESSIONS[n].displacements(pts), scale=2), fbox)
       for n in ("frown", "brow_raise", "corners_up", "corners_down", "eye_close")),
     titles=("frown (T2)", "brow raise (T3)", "corners up (T4)", "corners down (T4)", "eye close"),
     height=240, save="07_atomic")'''),
    md(r"""## ▶ Try it: your own mix

Expressions add and scale: `EXPRESSIONS["happy"] + EXPRESSIONS["brow_raise"].scaled(0.5)`.
`INTENSITY` scales the whole (0 is the identity, 1 the paper's amounts, at most 1.5)."""),
    code('''\
MIX = {"happy": 1.0, "brow_raise": 0.5}   # name -> weight, any of facegen.EXPRESSIONS
INTENSITY = 1.0

mine = facegen.Expression.combine(MIX)
r = facegen.generate(img, pts, expression=mine, intensity=INTENSITY)
print(mine.name, "moves", len(r.displacements), "points;", "clamped:", r.clamped or "none")
show(crop(img, fbox), crop(r.image, fbox), crop(arrows(img, r.displacements, scale=2), fbox),
     titles=("neutral", f"{mine.name} x {INTENSITY}", "displacements (x2)"), height=300, save="07_try")'''),
    md(r"""A sweep of one expression's intensity:"""),
    code('''\
SWEEP = "sad"
show(*(crop(facegen.generate(img, pts, expression=SWEEP, intensity=k).image, fbox)
       for k in (0.0, 0.5, 1.0, 1.5)), titles=("0", "0.5", "1.0", "1.5"), height=220)'''),
    md(r"""## The whole pipeline on a photo

On the astronaut the points come from the analysis, not from a truth file. If a point is
misplaced, the deformation moves the wrong skin, or a triangle folds and `generate` refuses
(MeshError) — notebook 08 measures how often the analysis is wrong."""),
    code('''\
photo = facegen.default_face()
a = facegen.analyze(photo, partial=True)
try:
    out = [facegen.generate(photo, a.points, expression=n).image for n in ("happy", "sad", "angry")]
    show(*(crop(o, a.face.bbox, 5) for o in [photo, *out]), titles=("neutral", "happy", "sad", "angry"),
         height=240, save="07_photo")
except facegen.MeshError as exc:
    print("MeshError on the detected points:", exc)'''),
    md(r"""## Exercises

1. Make an expression of your own from `expressions.Move`s, e.g. a one-sided smile:
   `facegen.Expression("smirk", moves=(expressions.Move("mouth_r_corner", out=0.15, down=-0.15,
   unit="lip_length"),))`. Save it with `.to_json("smirk.json")` and apply it with
   `facegen.generate(img, pts, expression="smirk.json")`.
2. `SLIGHTLY` is 0.4. Which parts of *sad* use it (read `expressions.SAD.parts`: pairs of
   expression and weight)? Rebuild sad with 0.2 and with 0.8 in its place, e.g.
   `facegen.Expression("sad_0.8", parts=tuple((e, 0.8 if w == expressions.SLIGHTLY else w) for e, w in expressions.SAD.parts))`,
   and show the three side by side: which do you find more convincing?"""),
]

# ---------------------------------------------------------------------------------------------
NOTEBOOKS["08_where_it_fails"] = [
    md(r"""# 08 · Where it fails (the paper's Conclusions, measured)

The paper is honest about its limits (section 4):

> skin color in a color image is subject to the influence of race and light intensity ... in
> case of low skin color brightness caused by relatively white, black, or red skin color or a
> weak light source, most of the facial area cannot be accurately segmented ... if any area in
> the background is similar to the skin in color, a large area of blocks will be present in the
> background ... the background, rather than the face area, is retained.

Section 2.3 adds that beards and shadows break the chin contour, and hair over the forehead
changes the face's proportions (1.05 instead of 1.1). The **hard** synthetic set carries these
cases, one or two per face, with exact truth, so we can measure each one:
`very_dark`, `very_light`, `weak_light`, `side_light`, `skin_background`,
`textured_background`, `hair_forehead`, `beard`, `glasses`, `light_hair`.

The measure (`facegen.evaluate`) is the **normalised mean error** over the $N$ points found,
and the share of true points that were not found:

$$\text{NME} = \frac{100\,\%}{N}\sum_{i=1}^{N}\frac{\lVert \hat p_i - p_i\rVert}{d_{eyes}},
\qquad d_{eyes} = \lVert p_{\text{eye\_r\_outer}} - p_{\text{eye\_l\_outer}}\rVert,
\qquad \text{missing} = 100\,\% \cdot \frac{\#\text{true points not found}}{\#\text{true points}} .$$"""),
    code(SETUP),
    code('''\
from facegen.tools import evaluate
from facegen.analysis import skin

MODES = {m: facegen.params_for_mode(m) for m in ("paper", "default", "robust")}

hard = list(facegen.synthetic.load_set("hard"))
thumbs = [np.asarray(Image.fromarray(f.image).resize((112, 140))) for f in hard]
labels = [f.name[-2:] + " " + "\\n".join(c.replace("_background", "_bg") for c in f.params.cases) for f in hard]
show(*thumbs[:10], titles=labels[:10], height=140, save="08_hard_a")
show(*thumbs[10:], titles=labels[10:], height=140, save="08_hard_b")'''),
    md(r"""## Step 1: does Eq. 4–6 see the skin?

The share of the **true face** that the skin rule calls skin (the eyes, brows and lips are not
skin, so about 90 % is the best possible):"""),
    code('''\
rows = []
for f in hard:
    m = skin.skin_mask(f.image)
    rows.append({"face": f.name, "cases": ", ".join(f.params.cases), "Monk tone": f.params.monk,
                 "skin found in face %": 100 * (m & f.mask).sum() / f.mask.sum(),
                 "skin outside face %": 100 * (m & ~f.mask).sum() / (~f.mask).sum()})
coverage = pd.DataFrame(rows).set_index("face")
coverage.sort_values("skin found in face %").round(1)'''),
    md(r"""Very dark and very light skin fall out of the locus and the CbCr box: the face is mostly
*not skin*, and cleanup then has little to hold on to. Weak light alone hurts less here than the
paper found: the synthetic weak light dims R, G and B alike (plus a little sensor noise), which
is exactly what the normalised colour of Eq. 1 ignores (a real camera also clips the shadows
and shifts the colour). A
skin-coloured background is the opposite failure: most of the *background* is skin.

## Step 2: the whole analysis in the three modes

`facegen.Params.paper()` is the paper as printed (and corrected where the print is wrong): it
turns facegen's named departures off (fixed 3 × 3 element, 1.1 ellipse, neck cut at the
ellipse, no margin, no backdrop test, the eye rules' 2/3 and 2.5). `facegen.Params()` keeps
them. `facegen.Params.robust()` adds six steps that are not in the paper at all (step 4). For
every hard face: did the analysis find a face, and how far are the points from the truth?"""),
    code('''\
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
both'''),
    md(r"""How to read this: **NME** is the mean point error over the points that were found, in % of the
outer-eye-corner distance (a few % is a good landmark detector; 10 % is about a third of an eye
width); **missing %** counts the points not found (a face not found counts all its points as
missing; "partial" means a feature stage gave up and its points are missing).

Over the whole hard set, per group of points:"""),
    code('''\
summary = pd.concat({k: evaluate.summarize(t)[["nme", "median", "missing_rate"]] for k, t in tables.items()}, axis=1)
summary'''),
    md(r"""For comparison, the same two settings on the **easy** set, the pictures the paper's rules
were made for:"""),
    code('''\
easy_rows = {}
for label, p in MODES.items():
    pairs = [(f.name, facegen.analyze(f.image, p, partial=True).points, f.points)
             for f in facegen.synthetic.load_set("easy")]
    easy_rows[label] = evaluate.summarize(evaluate.evaluate_pairs(pairs)).loc["all", ["nme", "median", "missing_rate"]]
pd.DataFrame(easy_rows).T'''),
    md(r"""## Step 3: case by case

A face with two cases counts in both:"""),
    code('''\
long = []
for label in tables:
    for name, row in per_image[label].iterrows():
        for case in coverage.loc[name, "cases"].split(", "):
            long.append({"case": case, "params": label, "face found": not row["status"].startswith("no face"),
                         "NME %": row["NME %"]})
by_case = pd.DataFrame(long).groupby(["case", "params"]).agg(
    faces=("face found", "size"), found=("face found", "sum"), median_NME=("NME %", "median")).unstack()
by_case'''),
    code('''\
fig = px.bar(pd.DataFrame(long).groupby(["case", "params"], as_index=False)["NME %"].median(),
             x="case", y="NME %", color="params", barmode="group",
             title="median NME per failure case (faces found only)", width=760, height=380)
fig.update_layout(margin={"t": 50, "b": 40})
fig.show()'''),
    md(r"""What the numbers say:

* **very dark / very light skin** (step 1): the skin rule misses most of the face; with no
  large skin blob there is no face region (`no face: no_skin_region` or `low_skin_ratio`),
  whatever the later stages do. The fix would have to be in the colour rule itself
  (exercise 1).
* **skin-coloured background**: the backdrop is the largest skin blob. The paper's construction
  then takes the backdrop (or a face-sized piece of it) for the face; facegen's `reject_frame`
  refuses a skin region that touches the top, left and right borders and reports "no face"
  instead of a wrong one. Count them:"""),
    code('''\
for label in MODES:
    st = per_image[label]
    bg = [f.name for f in hard if "skin_background" in f.params.cases]
    found = [n for n in bg if not st.loc[n, "status"].startswith("no face")]
    print(f"{label:8s}: face 'found' in {len(found)} of {len(bg)} skin-background pictures, "
          f"median NME of those {st.loc[found, 'NME %'].median():.1f} %")'''),
    md(r"""A refusal raises the missing rate, but it is better for anyone who uses the points than a
confident wrong answer.

* **beard, glasses, hair over the forehead**: the face is found, but dark non-skin shapes lie
  where the rules look: a beard over the chin contour, frames around the eyes (bright in the
  EyeMap, not skin, full of Canny edges), bangs over the brows. The mean error per group
  (facegen's defaults) shows which points suffer (the chin is the `face` group):"""),
    code('''\
t = tables["default"].copy()
t["cases"] = t["image"].map(coverage["cases"])
local = []
for case in ("beard", "glasses", "hair_forehead"):
    part = t[t["cases"].str.contains(case) & t["found"]]
    local.append(part.groupby("group")["error_pct"].mean().rename(case))
pd.DataFrame(local).round(1)'''),
    md(r"""Finally, compare the two settings case by case in the table of step 3. facegen's departures
were chosen on the easy faces and the astronaut; where a case is worse with them than without,
a rule tuned on one set of pictures has met another. (Where the paper gives no number at all,
e.g. the size of the eye search window, `Params.paper()` keeps facegen's value: there is no
paper's value to go back to.)

Look at one skin-background face under both settings:"""),
    code('''\
f = next(x for x in hard if "skin_background" in x.params.cases)
pa = facegen.analyze(f.image, facegen.Params.paper(), partial=True)
dot = max(3, f.image.shape[0] // 60)       # point size for this picture's size
pic = draw_ellipse(draw_points(f.image, pa.points, r=dot), pa.face.center, pa.face.axes, width=dot)
try:
    facegen.analyze(f.image, facegen.Params())
    verdict = "default: found a face"
except facegen.FaceNotFoundError as exc:
    verdict = f"default: {exc.reason}"
print(verdict)
show(f.image, pa.maps["skin"], pic, titles=(f.name, "skin (Eq. 4-6)", "paper: its face and points"),
     height=260, save="08_background")'''),
    md(r"""## Step 4: what the robust mode recovers, and how

`Params.robust()` is `Params()` plus six named steps, each one parameter you can switch off
(and each drawn on the workbench's stage pages beside the paper's result):

| step | parameter | what it does |
|---|---|---|
| face prior | `detect.prior = "haar"` | OpenCV's bundled Viola–Jones cascades (frontal, profile, eyes) on a 320 px copy find the face; the skin component that holds it is the face, skin far outside its box is dropped (`detect.bound_search`), and when the skin finds no face-sized region the region comes from the box (`face.prior_check`) |
| upright face | `detect.roll_step = 15`, `work.derotate` | the roll of a tilted head from the eye cascades' two eyes (on copies turned by ±15° and ±30° when the upright cascades miss them); the working copy is turned so that the eyes lie level, and the points come back turned the other way (`Analysis.angle`) |
| colour constancy | `skin.constancy = "shades_of_grey"`, `skin.constancy_below = 0.85` | when the paper's rules find skin on less than 85 % of the centre of the cascade's box (a cast), the illuminant's colour is estimated (Finlayson & Trezzi's shades of grey, p = 6) and half of it removed before Eq. 1–6 (map `balanced`); colours the rules already accept are left alone |
| per-image skin model | `skin.adaptive` | a Gaussian in r-g and in CbCr fitted to the centre of the prior's box; its pixels join the paper's skin (map `skin_model`) |
| chin contour | `mouth.chin = "arc"` | the chin is the brightness drop along a curve shaped like a chin (rising towards the jaw), less the drop along the opposite curve: a collar or a neckline bulges up, the chin down |
| consistency | `points.consistency` | a mean face shape fitted to the points (Tukey-weighted least squares drawn towards the shape the box predicts, affine only where a face gives it); points far from it are replaced by its estimate, those a little off drawn towards it (`points.keep`), missing ones estimated, the chin searched again below the consistent mouth (`points.keep_chin`); each change is in the trace |

Which faces does the robust mode rescue (fewer points missing than with the defaults)?"""),
    code('''\
rescued = per_image["robust"]["missing %"].lt(per_image["default"]["missing %"])
cmp = pd.DataFrame({m: per_image[m]["missing %"] for m in MODES})
cmp["NME % (robust)"] = per_image["robust"]["NME %"]
cmp["cases"] = coverage["cases"]
cmp[rescued].round(1)'''),
    md(r"""A very dark face: the paper's skin rule sees almost nothing, so there is no face region;
the cascade finds the face in the grey image (it does not care about skin colour), the region
comes from its box, and the mean shape fills in what the rules could not find. The trace says
which points the consistency step changed and why:"""),
    code('''\
f = next(x for x in hard if "very_dark" in x.params.cases)
ra = facegen.analyze(f.image, MODES["robust"])
dot = max(3, f.image.shape[0] // 60)
box = tuple(int(v) for v in ra.faces[0].box)
pic = np.array(draw_points(draw_points(f.image, f.points, (0, 160, 255), r=dot), ra.points, r=dot - 1))
x0, y0, x1, y1 = box
t = max(1, dot // 2)                     # the cascade's box, drawn as four bars
for bar in (np.s_[y0:y0 + t, x0:x1], np.s_[y1 - t:y1, x0:x1], np.s_[y0:y1, x0:x0 + t], np.s_[y0:y1, x1 - t:x1]):
    pic[bar] = (255, 255, 0)
show(f.image, ra.maps.get("skin_paper", ra.maps["skin"]), ra.maps["skin"], pic,
     titles=("input", "the paper's skin", "robust skin (bounded, with the model)", "box, truth (blue), robust (red)"),
     height=240, save="08_robust")
pd.DataFrame([{"point": t.point, "from": t.before, "to": t.xy, "why": t.note}
              for t in ra.trace if t.rule == "consistency"]).head(12)'''),
    md(r"""What it cannot do: the mean shape is a frontal adult face, so a turned head or a wide-open
mouth differs from it by more than its tolerance and is pulled towards the average face; the
cascade misses faces turned beyond about 30° and faces smaller than about 24 px on its 320 px
copy; and an estimate is only as good as the box, several % of the eye distance, never the
precision of a rule that found the right edge. On the easy faces the robust mode is as good as
the defaults or better in every group (it leaves their colours alone, and the chin rule keeps
their short synthetic chins); on the hard ones it finds every point on all twenty; on the
real dev photos it finds every point on all twelve instead of ten, and the mean error falls
from about 25 % to about 7 %."""),
    md(r"""## ▶ Try it: one face, one case, your parameters

Pick a case, change the skin thresholds (or any stage parameter) and see whether the face comes
back, and what it does to the points:"""),
    code('''\
CASE = "very_dark"            # any of the cases above
SKIN = {"cb_range": (90, 120), "cr_range": (120, 173), "min_r_minus_g": 15}   # Eq. 4 / Eq. 6

f = next(x for x in hard if CASE in x.params.cases)
p = facegen.Params().replace(skin=SKIN)
m = skin.skin_mask(f.image, p.skin)
print(f"{f.name} ({', '.join(f.params.cases)}): skin found in the true face "
      f"{100 * (m & f.mask).sum() / f.mask.sum():.0f} %, outside {100 * (m & ~f.mask).sum() / (~f.mask).sum():.0f} %")
try:
    a = facegen.analyze(f.image, p, partial=True)
    s = evaluate.score(a.points, f.points)
    print(f"face found; NME {s['all']['nme']:.1f} %, missing {s['all']['missing_rate']:.0f} %")
    dot = max(3, f.image.shape[0] // 60)
    pic = draw_points(draw_points(f.image, f.points, (0, 160, 255), r=dot), a.points, r=dot - 1)
except facegen.FaceNotFoundError as exc:
    print("no face:", exc)
    pic = f.image
show(f.image, m, diff_picture(f.mask, m & f.mask), pic,
     titles=("input", "skin", "true face: found (grey) / missed (red)", "blue truth, red found"),
     height=240, save="08_try")'''),
    md(r"""## Exercises

1. For the `very_dark` face, widen `cr_range` and `cb_range` and lower `min_r_minus_g` until the
   face is found. Then run the easy set (`facegen.synthetic.load_set("easy")`) with your values:
   does the skin outside the face grow? That trade-off is why one fixed colour rule cannot fit
   every skin tone and light.
2. For the `skin_background` faces, turn `reject_frame` off in the defaults
   (`facegen.Params().replace(face={"reject_frame": False})`): which faces are then found, and
   is the skin-ratio fallback of the Conclusions enough to pick the right component?"""),
]


# ---------------------------------------------------------------------------------------------
NOTEBOOKS["09_tuning"] = [
    md(r"""# 09 · Tuning a threshold on a set of faces

Every stage page of the workbench has sliders, and moving one while looking at one photo fits
the threshold to that photo. A threshold should be judged on **a set of faces with known
points**: `facegen.tune` runs the analysis of every face once per value of one parameter and
scores each run exactly as `facegen evaluate` does (notebook 08), per group of points:

$$\text{NME}_g(v) = \frac{100\,\%}{N_g(v)}\sum_{i \in g,\ \text{found}}\frac{\lVert \hat p_i(v) - p_i\rVert}{d_{eyes}},
\qquad \text{fail}(v) = 100\,\% \cdot \frac{\#\text{true points not found at } v}{\#\text{true points}} .$$

The best value minimises a named criterion: `mean_nme` (the NME over every point found) or
`missing_first` (the missing rate, ties broken by the NME). The stages before the parameter's
own run once per face, not once per value, so a sweep of an eye rule costs a fraction of
re-running everything (`benchmarks/bench_tune.py`).

We tune one threshold **of the paper**: eye rule 3, *an eye is at most 2.5 times as wide as it
is high* (section 3.1), on the **hard** synthetic set, starting from the paper's parameters."""),
    code(SETUP),
    code('''\
from facegen.data import SYNTHETIC_DIR
from facegen.tools.tune import first_stage

HARD, EASY = SYNTHETIC_DIR / "hard", SYNTHETIC_DIR / "easy"
NAME = "eyes.max_width_to_height"          # eye rule 3; the paper: 2.5
print(NAME, "=", facegen.Params.paper().eyes.max_width_to_height, "in the paper;",
      "first stage that reads it:", first_stage(NAME))
t = facegen.tune(HARD, HARD, NAME, range=(1.5, 5.0), count=8, params="paper")
print(t.summary())
t.table[[NAME, "nme_eyes", "nme_brows", "nme", "missing_rate", "miss_eyes", "miss_brows",
         "faces_found", "seconds"]]'''),
    md(r"""The same table as curves: the NME of each group (above) and the missing rates (below), the
paper's value dashed, the best value ringed (`t.plot()` draws it with OpenCV; `t.figure()` is
the interactive plotly version, `t.to_html(...)` writes it to a file):"""),
    code('''\
show(t.plot(), height=520, save="09_curve")
t.figure().show()'''),
    md(r"""## What it finds

Rule 3 cuts candidates that are too wide for an eye. At the paper's 2.5 it also cuts real eyes
(notebook 04: true eyes are up to about 3 : 1, wider when the lids are half closed); relaxing it
lets them through, and the overall NME falls. But the two criteria need not agree: a looser
rule also lets *wrong* candidates through on some faces, and the missing rate of the brows
(searched above the eyes found) moves on its own:"""),
    code('''\
for crit in ("mean_nme", "missing_first"):
    r = t.with_criterion(crit)
    b = r.best_row
    print(f"{crit:14s} best {NAME} = {r.best:.2f}: NME {b['nme']:.2f} %, missing {b['missing_rate']:.1f} %")'''),
    md(r"""Which faces move? The per-face table holds every face at every value (the NME over its points
found, and its missing rate); the faces whose error changes most between the paper's value and
the best one, with the hard set's case labels:"""),
    code('''\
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
moved.sort_values("change")'''),
    md(r"""## What it cannot fix

* **Faces not found** count all their points as failures at every value: the skin rule of
  Eq. 4-6 misses them (very dark or very light skin, a skin-coloured backdrop; notebook 08).
  No eye threshold runs before the face region, so the missing rate has a floor that no value
  of rule 3 moves: the flat part of the lower curves.
* **A face region in the wrong place**: on some skin-coloured backdrops the face stage takes a
  piece of the backdrop for the face (an NME far above 100 % in the table above). Every point
  is then wrong, whatever an eye rule does.
* **Eyes found in the wrong place** (glasses frames, a brow taken for an eye, hair): a shape
  rule cannot tell a dark blob of eye shape from an eye. The eye NME of those faces stays high
  at every value; the fix is another cue (the robust mode's face prior and geometric
  consistency, `facegen.Params.robust()`), not a threshold.
* **Overfitting**: the best value on 20 hard faces is a fit to those faces. Check it on faces it
  was not tuned on, the easy set:"""),
    code('''\
check = facegen.tune(EASY, EASY, NAME, values=[paper_v, t.best], params="paper")
print("facegen's default for rule 3 (Params()):", facegen.Params().eyes.max_width_to_height)
check.table[[NAME, "nme_eyes", "nme", "missing_rate", "faces_found"]]'''),
    md(r"""If the tuned value is no worse on the easy faces, it improves the rule; if it is worse, it
only suits the hard set's cases. Keep the tuned parameters with
`t.best_params.to_json("tuned.json")` (the CLI: `facegen tune ... --save-params tuned.json`),
then `facegen analyze --params tuned.json`, or load them on the workbench's Input page (its
Tuning page runs the same sweep with the session's parameters)."""),
    md(r"""## ▶ Try it: another threshold, your values

Any analysis parameter by its dotted name (`facegen.Params().to_dict()` lists them; one bound
of a range parameter is e.g. `skin.cb_range[0]`). Later stages sweep faster: the brows run
after the eyes, so skin, face region, maps and eyes run once per face."""),
    code('''\
PARAM = "brows.max_gap_eye_heights"     # brow rule 4: the brow's top at most this many eye heights above the eye's
VALUES = [1.0, 2.0, 3.0, 4.0]           # the paper: 3
CRITERION = "mean_nme"                  # or "missing_first"

mine = facegen.tune(HARD, HARD, PARAM, values=VALUES, params="paper", criterion=CRITERION)
print(mine.summary())
show(mine.plot(), height=420, save="09_try")'''),
    md(r"""## Exercises

1. Sweep eye rule 1, `eyes.max_height_to_width` (the paper: 2/3), from 0.2 to 1.0 on the hard
   set. Where does the eye NME start to rise, and do the two criteria pick the same value?
2. A grid: `facegen.tune(HARD, HARD, {"eyes.max_width_to_height": [2.5, 3.5, 4.5],
   "eyes.max_height_to_width": [0.4, 0.5, 2 / 3]}, params="paper")`, then `.plot()`. Is the
   best cell the pair of the two one-parameter optima?
3. Start from `params="robust"` instead of `"paper"` and sweep rule 3 again: how much of the
   "cannot fix" list above does the robust mode fix, and does the best value of rule 3 move?"""),
]

def build(name: str, cells: list[tuple[str, str]]) -> nbformat.NotebookNode:
    nb = nbformat.v4.new_notebook()
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    nb.metadata["language_info"] = {"name": "python"}
    for i, (kind, text) in enumerate(cells):
        cell = (nbformat.v4.new_markdown_cell(text) if kind == "md"
                else nbformat.v4.new_code_cell(text))
        cell["id"] = f"{name[:2]}-{i:02d}"
        if text is SETUP:  # display helpers: collapsed in Jupyter Lab (click to show)
            cell.metadata["jupyter"] = {"source_hidden": True}
            cell.metadata["tags"] = ["setup"]
        nb.cells.append(cell)
    return nb


def main(argv: list[str]) -> int:
    check = "--check" in argv
    stale = []
    for name, cells in NOTEBOOKS.items():
        path = HERE / f"{name}.ipynb"
        text = nbformat.writes(build(name, cells)) + "\n"
        if check:
            if not path.exists() or path.read_text() != text:
                stale.append(path.name)
        else:
            path.write_text(text)
    if stale:
        print("out of date (run notebooks/_build.py):", ", ".join(stale))
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
