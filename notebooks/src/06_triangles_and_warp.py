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
# # 06 · Triangles and the warp (section 2.4, Eq. 11–13)
#
# **Why triangles:** three points define an affine map exactly. If the face around the organs is
# cut into triangles whose corners are feature points, moving the points moves each triangle by
# its own affine map, and neighbouring triangles agree along their shared edges: the picture
# stretches without tearing. The paper does **not** triangulate the whole face (Delaunay); the
# triangles are **predefined per organ** (its Figures 4, 6, 7, 9), with **correction points**
# (Table 1) around each organ so that the skin around it moves along.
#
# **Which triangle is a pixel in?** Eq. 11: $P$ is inside $ABC$ when the three sub-triangles add
# up to the whole,
#
# $$S(PAB) + S(PAC) + S(PBC) = S(ABC),\qquad
# S(ABC) = \tfrac12\,\big|A_xB_y + B_xC_y + C_xA_y - A_yB_x - B_yC_x - C_yA_x\big| .$$
#
# (The paper prints the last term as $C_xA_y$ a second time; the shoelace formula has $C_yA_x$.
# With floating-point corners "equal" needs a tolerance; facegen evaluates the same test as
# barycentric coordinates $\ge 0$, see `warp.triangle_ids`.)
#
# **Where does its colour come from?** Backward mapping: for $P$ in the *deformed* triangle
# $ABC$ solve $\vec{AP} = t\,\vec{AB} + s\,\vec{AC}$, then sample the original image at
# $A' + t\,\vec{A'B'} + s\,\vec{A'C'}$ in the original triangle $A'B'C'$.
#
# **How to sample between pixels?** Bicubic convolution over the 4 × 4 neighbours (Eq. 12),
# with the kernel of Eq. 13 (cubic convolution with $a=-1$):
#
# $$P = \sum_{m=-1}^{2}\sum_{n=-1}^{2} X_{x+m,\,y+n}\, h_c(m-\Delta x)\, h_c(n-\Delta y),\qquad
# h_c(x) = \begin{cases}1 - 2|x|^2 + |x|^3 & |x|<1\\ 4 - 8|x| + 5|x|^2 - |x|^3 & 1\le|x|<2\\ 0 & \text{otherwise.}\end{cases}$$
#
# (The paper prints the indices of Eq. 12 garbled; this is the usual form, with $\Delta x, \Delta y$
# the fractional parts of the source position.) Pixels outside every moved triangle are the input
# pixels, bit for bit.
#
# Around the eyes facegen uses the paper's *modified* triangulation (its Figure 9: brow start/end,
# eye corner and eye upper point), under which the white of the eye shrinks as the lid closes,
# rather than Figure 7's.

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
from facegen.deformation import mesh
from facegen.deformation import warp

face = next(iter(facegen.synthetic.load_set("easy")))   # exact points: the mesh is not blurred by detection errors
img, pts = face.image, face.points
# this notebook is the paper's warp: its organ triangles (WarpParams.fade = 0); facegen's
# default, a faded displacement field with no seam, is in notebook 07
tri = facegen.Params().replace(warp={"fade": 0.0, "mode": "triangles"})
r = facegen.generate(img, pts, displacements={"mouth_r_corner": (0, 0)}, params=tri)   # no move: just the mesh
m = r.meshes["face"]
print(f"one mesh over eyes, brows, nose and mouth: {len(m.names)} points, {len(m.triangles)} triangles")
print("a few triangles, by point names:", m.triangle_names[:4])
fbox = np.r_[m.xy.min(0) - 10, m.xy.max(0) + 10]
show(draw.crop(draw.draw_triangles(img, r.source_mesh), fbox), titles=("the predefined triangles",),
     height=380, save="06_mesh")

# %% [markdown]
# ## Which triangles are the paper's
#
# The one mesh is the paper's organ meshes joined: `facegen.deformation.explain.organ_of_triangles` reads
# each triangle's point names against `facegen.deformation.mesh`'s name tables: the **brows** of Figure 6,
# the **eyes and eyelids** of Figure 9 and the **mouth** of Figure 4b are the paper's; the
# **nose** and **cheek** triangles that join them, the triangles **above the brows** (to a fixed
# point, `WarpParams.brow_headroom`) and the **anchor ring**'s stitching are ours. White dots are
# the paper's points (feature points and Table 1 correction points), hollow squares ours.

# %%
from facegen.deformation import explain

print(pd.Series(explain.organ_of_triangles(m)).value_counts().to_string())
show(draw.crop(explain.draw_organs(img, m, legend=False), fbox),
     draw.crop(explain.draw_organs(img, m, paper_only=True, legend=False), fbox),
     titles=("every triangle, by organ", "the paper's triangles only"), height=380,
     save="06_organs")
r_happy = facegen.generate(img, pts, "paper_happy", params=tri)
explain.organ_table(m, r_happy.transforms["face"].dst)   # happy: which organs move, how much

# %% [markdown]
# The outer points named `face_ring_NN` are fixed **anchors** (not in the paper, see
# `facegen.deformation.mesh`): without them the brow top and the mouth corners, which lie on the paper's
# outer boundary, could not move outwards without folding a triangle, and the moved skin would
# meet the unmoved skin along a visible seam. With the ring the displacement fades to zero.
# Likewise `mouth_r_cheek` and `mouth_l_cheek`, fixed points beside the mouth corners
# (`WarpParams.cheek_reach`), carry the cheek triangles further out, so that a corner moving out
# and down does not fold the narrow triangle beside it.
#
# ## Eq. 13: the kernel
#
# `warp.cubic_kernel` with the paper's $a=-1$, Keys' $a=-0.5$ and OpenCV's $a=-0.75$:

# %%
x = np.linspace(-2.5, 2.5, 501)
curves = pd.DataFrame({"x": x, **{f"a = {a_}": warp.cubic_kernel(x, a=a_) for a_ in (-1.0, -0.75, -0.5)},
                       "bilinear": warp.bilinear_kernel(x)})
fig = px.line(curves, x="x", y=curves.columns[1:], title="interpolation kernels h(x)", width=640,
              height=340, labels={"value": "h(x)", "variable": "kernel"})
fig.update_layout(margin={"t": 50, "b": 40})
fig.show()

# %% [markdown]
# ## ▶ Try it: move a point
#
# Move one or more points (pixels, x right, y down), choose the kernel, and see the deformed
# triangles, the result, and which pixels changed (everything else is the input, bit for bit).

# %%
DISPLACEMENTS = {"mouth_r_corner": (-6, -8), "mouth_l_corner": (6, -8)}   # name -> (dx, dy) px
KERNEL = "bicubic"           # "bicubic" (Eq. 12-13) or "bilinear"
CUBIC_A = -1.0               # Eq. 13: -1 (paper); -0.5 (Keys); -0.75 (OpenCV)

p = tri.replace(warp={"kernel": KERNEL, "cubic_a": CUBIC_A})
r = facegen.generate(img, pts, displacements=DISPLACEMENTS, params=p)
changed = (r.image != img).any(axis=2)
moved = [i for i, t in enumerate(r.target_mesh) if not np.allclose(t, r.source_mesh[i])]
print(f"{len(moved)} triangles moved; {changed.sum()} pixels changed; warp took {1000 * r.timings['total']:.0f} ms")
mbox = (min(pts["mouth_r_corner"][0], pts["mouth_l_corner"][0]) - 60, pts["nose_center"][1] - 20,
        max(pts["mouth_r_corner"][0], pts["mouth_l_corner"][0]) + 60, pts["mouth_bottom"][1] + 50)
show(draw.crop(draw.draw_triangles(img, r.source_mesh[moved]), mbox),
     draw.crop(draw.draw_triangles(r.image, r.target_mesh[moved], (255, 120, 0)), mbox),
     draw.crop(r.image, mbox), draw.crop(changed, mbox),
     titles=("source triangles", "deformed triangles", "result", "changed pixels"), height=220,
     save="06_try")

# %% [markdown]
# ## Which triangle holds each pixel
#
# `warp.triangle_ids` rasterises the deformed triangles (the test of Eq. 11 at every pixel
# centre; a centre on an edge shared by two triangles goes to one of them): every covered pixel
# gets the index of its triangle.

# %%
tr = r.transforms["face"]
rows_, cols_, tri_, _ = warp.triangle_ids(img.shape[:2], tr.dst, tr.triangles,
                                          np.flatnonzero(tr.moved))   # only the moved triangles
ids = np.zeros(img.shape[:2], np.int32)
ids[rows_, cols_] = tri_ + 1
show(draw.crop(ids, mbox), titles=("triangle of each pixel",), height=220, save="06_ids")

# %% [markdown]
# ## ▶ One pixel, step by step
#
# `facegen.deformation.explain.explain_pixel` takes one output pixel of a moved triangle and redoes what
# `generate` did: the triangle ABC that holds it (Eq. 11's areas), its $(t, s)$, the source
# $A' + t\,\vec{A'B'} + s\,\vec{A'C'}$ in the original triangle, the 4 × 4 taps there with their
# Eq. 13 weights, and their sum, which is the pixel `generate` wrote. Change `PIXEL` (it must be
# in a moved triangle: the tinted ones above) or the kernel in the cell above.

# %%
PIXEL = None                 # (x, y); None: the middle pixel of the moved triangles
rows_m, cols_m, _ = explain.moved_pixels(r)
xy = PIXEL or (int(cols_m[len(cols_m) // 2]), int(rows_m[len(rows_m) // 2]))
e = explain.explain_pixel(img, r, xy, params=p)
print(e.summary())
print("the recomputed value is generate's pixel:", e.matches)
e.tap_table()

# %% [markdown]
# ## Too far: MeshError
#
# A displacement that would turn a triangle over (or push a point off the picture) raises
# `facegen.MeshError` with `strict=True`, naming the point; by default it is shortened instead:

# %%
too_far = {"mouth_r_corner": (0, -200)}
try:
    facegen.generate(img, pts, displacements=too_far, params=tri, strict=True)
except facegen.MeshError as exc:
    print("MeshError:", exc)
print("with clamp=True the factor kept:", facegen.generate(img, pts, displacements=too_far, params=tri).clamped)

# %% [markdown]
# ## The Conclusions: an eye on the forehead
#
# The paper's section 4: since every pixel only needs its triangle's three source corners, an
# organ can be drawn *anywhere* by changing the original image coordinates of its triangles
# ("eye transformation can be generated in the specified forehead and mouth").
# `facegen.transfer` does it with the same warp; pixels outside the target triangles are the
# input's.

# %%
third = facegen.transfer(img, pts, organ="eye_r", to="forehead")
on_mouth = facegen.transfer(img, pts, organ="eye_l", to="mouth")
show(draw.crop(third.image, fbox), draw.crop(on_mouth.image, fbox),
     titles=("eye_r -> forehead", "eye_l -> mouth (its 4 points)"), height=380,
     save="06_transfer")
try:
    facegen.transfer(img, pts, organ="eye_r", to="eye_r")
except facegen.MeshError as exc:
    print("MeshError:", exc)

# %% [markdown]
# ## Beyond the paper: a smooth deformation (`WarpParams.mode = "smooth"`)
#
# Each triangle's map is affine, so the deformation's **derivative jumps on every edge**
# between two differently moved triangles: a crease, which shows on real faces as lines across
# the cheeks and between the brows and a kinked chin in *sad*. `mode="smooth"` keeps the same
# points, the same displacements and the same fixed anchors, but interpolates the displacement
# over the same triangles with **Clough–Tocher** patches (each triangle split at its centroid
# into three cubic Bézier pieces; value and gradient given at every corner): continuous in its
# first derivatives, zero slope at every fixed point and at the anchor ring, so exactly the same
# triangles move and every other pixel is still the input's. It is sampled with the same
# Eq. 12–13 kernel. `facegen.deformation.mesh.crease` measures the largest jump of the Jacobian across an
# edge.

# %%
from facegen.deformation.mesh.smooth import SmoothTransform, crease

smooth_p = tri.replace(warp={"mode": "smooth"})
r_tri = facegen.generate(img, pts, "paper_sad", params=tri)
r_smo = facegen.generate(img, pts, "paper_sad", params=smooth_p)
tr = r_tri.transforms["face"]
print(f"crease (largest Jacobian jump across an edge): triangles {crease(tr):.3f}, "
      f"smooth {crease(tr, smooth=True):.1e}")
print("pixels outside the moved triangles, both modes identical to the input:",
      np.array_equal(r_tri.image[~(r_tri.image != img).any(2) & ~(r_smo.image != img).any(2)],
                     img[~(r_tri.image != img).any(2) & ~(r_smo.image != img).any(2)]))
show(draw.crop(r_tri.image, fbox), draw.crop(r_smo.image, fbox), titles=("sad: triangles (paper)", "sad: smooth"),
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
fig.show()

# %% [markdown]
# ## Exercises
#
# 1. Zoom on the lips with `KERNEL = "bilinear"` and with `"bicubic"`, `CUBIC_A = -1` and
#    `-0.5`. Which one is sharpest? Which one overshoots (a light halo along a dark edge)?
# 2. Move `brow_r_top` up by 15 px. Which triangles move (draw `r.source_mesh[moved]`)? Does
#    any pixel of the mouth change?
# 3. Draw the `smooth` profile above for `"happy"` and a row through the cheeks: where are the
#    triangles' kinks, and which mesh edges are they on?
