"""The deformation as the paper draws it: which figure each triangle comes from, and one pixel
of the warp step by step (section 2.4, Eq. 11-13).

:func:`organ_of_triangles` tells, for the joined ``"face"`` mesh of :func:`facegen.deformation.mesh.
build_meshes`, which triangle belongs to which of the paper's figures (the brows of Figure 6,
the eyes and eyelids of Figure 9, the mouth of Figure 4b) and which are ours (the nose and
cheek triangles that join the organs into one mesh, the triangles above the brows, the
stitching to the ring of fixed anchors); :func:`organ_table` counts them per organ and
:func:`draw_organs` draws them, each organ in its colour.

:func:`explain_pixel` takes one output pixel of :func:`facegen.generate` inside a moved
triangle and recomputes it the way the paper describes, keeping every intermediate number:
the deformed triangle ABC that holds it (the inside test of Eq. 11), its (t, s), the source
position A' + t A'B' + s A'C' in the original triangle A'B'C', the 4 x 4 neighbourhood there
with the Eq. 13 weight of each tap, and the value they sum to (Eq. 12).

Letters follow the paper: ABC is the triangle of the *deformed* image (where the output pixel
P is), A'B'C' the same triangle in the *original* image (where its colour comes from).
Coordinates are (x, y), x to the right, y down, pixel centres on integers.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from facegen.deformation.mesh.smooth import clough_tocher_basis
from facegen.deformation.mesh.transform import OrganMesh, signed_areas
from facegen.deformation.mesh.triangles import EYE_TRIANGLES, MOUTH_TRIANGLES, NOSE_TRIANGLES
from facegen.errors import InvalidParamsError
from facegen.params import Params, WarpParams

__all__ = [
    "ORGANS",
    "OrganInfo",
    "PixelExplanation",
    "draw_organs",
    "explain_pixel",
    "organ_of_triangle",
    "organ_of_triangles",
    "organ_table",
    "triangle_areas_eq11",
]


@dataclass(frozen=True)
class OrganInfo:
    """One group of triangles of the face mesh.

    Attributes
    ----------
    key : str
    label : str
        What it is called on screen.
    figure : str
        Where it comes from: the paper's figure, or "ours" with the parameter that shapes it.
    paper : bool
        Whether the paper draws these triangles.
    color : (r, g, b)
    """

    key: str
    label: str
    figure: str
    paper: bool
    color: tuple[int, int, int]


#: The organs of the face mesh, in drawing order (the paper's first).
ORGANS: dict[str, OrganInfo] = {o.key: o for o in (
    OrganInfo("brows", "brows", "Figure 6", True, (255, 200, 0)),
    OrganInfo("eyes", "eyes and eyelids", "Figure 9", True, (0, 220, 255)),
    OrganInfo("mouth", "mouth", "Figure 4b", True, (255, 80, 160)),
    OrganInfo("above_brows", "above the brows", "ours (brow_headroom)", False, (190, 150, 90)),
    OrganInfo("nose", "nose", "ours (joins the organs)", False, (150, 255, 120)),
    OrganInfo("cheeks", "cheeks", "ours (cheek_reach)", False, (90, 170, 90)),
    OrganInfo("ring", "anchor ring", "ours (ring_scale, ring_pad)", False, (150, 150, 150)),
    OrganInfo("other", "other", "ours (in no name table)", False, (255, 255, 255)),
)}

#: Points that are ours (not feature or Table 1 correction points): the fixed cheek points and
#: the fixed point above each brow upper point; the ring anchors are named ``*_ring_NN``.
OUR_POINTS = ("mouth_r_cheek", "mouth_l_cheek", "brow_r_top_upper", "brow_l_top_upper")

_EYE_SETS = {frozenset(t) for t in EYE_TRIANGLES}
_MOUTH_SETS = {frozenset(t) for t in MOUTH_TRIANGLES}
_NOSE_SETS = {frozenset(t) for t in NOSE_TRIANGLES}


def _is_anchor(name: str) -> bool:
    return "_ring_" in name


def is_our_point(name: str) -> bool:
    """Whether a mesh point is our addition (an anchor, a cheek point, a point above a brow)."""
    return _is_anchor(name) or name in OUR_POINTS


def organ_of_triangle(names: Sequence[str], boundary: Sequence[str] = ()) -> str:
    """The organ (a key of :data:`ORGANS`) of one triangle, from its three point names.

    The name tables of :mod:`facegen.deformation.mesh` decide: a triangle of
    :data:`~facegen.deformation.mesh.
    MOUTH_TRIANGLES` is the mouth (Figure 4b); one of
    :data:`~facegen.deformation.mesh.NOSE_TRIANGLES` is
    the nose, or the cheeks when it reaches a mouth corner or a cheek point; one of
    :data:`~facegen.deformation.mesh.EYE_TRIANGLES` is a brow (Figure 6) when all three points are
    brow
    points (``above_brows`` when one is the fixed point above the brow), else the eyes and
    eyelids (Figure 9). A triangle with a ring anchor is the ring's stitching. The quads beside
    the brow centre that :func:`facegen.deformation.mesh.build_meshes` may split along the other
    diagonal
    are brow triangles too. The stitching between the mesh's outer ``boundary`` and its ring
    (:func:`facegen.deformation.mesh.build_meshes`: by angle, or by ear clipping when that fails)
    may also
    join three boundary points; such a triangle, in no table, is the ring's too. Any other
    triangle in none of the tables (a mesh made some other way) is ``"other"``.
    """
    n = tuple(str(v) for v in names)
    s = frozenset(n)
    if any(_is_anchor(v) for v in n):
        return "ring"
    if s in _MOUTH_SETS:
        return "mouth"
    if s in _NOSE_SETS:
        return "cheeks" if any(v.startswith("mouth_") for v in n) else "nose"
    brow = all(v.startswith("brow_") for v in n)
    if s in _EYE_SETS and any(v.startswith("brow_r") for v in n) \
            and any(v.startswith("brow_l") for v in n):
        return "brows"                      # the strip between the brows
    if s in _EYE_SETS or (brow and len({v[:7] for v in n}) == 1):
        if brow:
            return "above_brows" if any(v.endswith("_top_upper") for v in n) else "brows"
        return "eyes"
    if boundary and s <= set(boundary):
        return "ring"
    return "other"


def organ_of_triangles(mesh: OrganMesh) -> list[str]:
    """The organ (a key of :data:`ORGANS`) of every triangle of a mesh, in its order.

    Parameters
    ----------
    mesh : OrganMesh
        From :func:`facegen.deformation.mesh.build_meshes` (``GenerateResult.meshes["face"]``); the
        organ
        meshes ``"eyes"`` and ``"mouth"`` work too.

    Returns
    -------
    list of str
        One key of :data:`ORGANS` per triangle.

    Notes
    -----
    Figures 4b, 6 and 9 of [1]_; see :func:`organ_of_triangle` for the rules.

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    """
    return [organ_of_triangle(t, mesh.boundary) for t in mesh.triangle_names]


def organ_table(mesh: OrganMesh, target_xy: np.ndarray | None = None, *,
                min_area_fraction: float = WarpParams.min_area_fraction):
    """One row per organ: points, triangles, moved, folded, the largest area change.

    Parameters
    ----------
    mesh : OrganMesh
    target_xy : ndarray (N, 2), optional
        The deformed points (``GenerateResult.transforms["face"].dst``); None: unmoved.
    min_area_fraction : float
        A deformed triangle below this fraction of its source area (with the source's
        orientation) counts as folded (:class:`facegen.params.WarpParams`).

    Returns
    -------
    pandas.DataFrame
        Columns ``organ``, ``figure``, ``paper`` (bool), ``points`` (distinct points of its
        triangles), ``triangles``, ``moved`` (triangles with a displaced point), ``folded``,
        ``largest_area_change`` (the signed relative change ``S(ABC) / S(A'B'C') - 1`` of the
        triangle that changed most, 0 when none moved), in the order of :data:`ORGANS`.
    """
    import pandas as pd

    organs = np.array(organ_of_triangles(mesh))
    src = np.asarray(mesh.xy, dtype=np.float64)
    dst = src if target_xy is None else np.asarray(target_xy, dtype=np.float64)
    tri = np.asarray(mesh.triangles)
    a0 = signed_areas(src, tri)
    a1 = signed_areas(dst, tri) * np.sign(a0)
    a0 = np.abs(a0)
    change = a1 / np.maximum(a0, 1e-12) - 1.0
    moved = (np.hypot(*(dst - src).T)[tri] > 0).any(axis=1)
    folded = a1 < min_area_fraction * a0
    rows = []
    for key, info in ORGANS.items():
        sel = organs == key
        if not sel.any():
            continue
        c = change[sel]
        big = float(c[np.argmax(np.abs(c))]) if moved[sel].any() else 0.0
        rows.append({"organ": info.label, "figure": info.figure, "paper": info.paper,
                     "points": len(np.unique(tri[sel])), "triangles": int(sel.sum()),
                     "moved": int(moved[sel].sum()), "folded": int(folded[sel].sum()),
                     "largest_area_change": big})
    return pd.DataFrame(rows)


def draw_organs(rgb: np.ndarray, mesh: OrganMesh, xy: np.ndarray | None = None, *,
                paper_only: bool = False, scale: float = 1.0,
                origin: Sequence[float] = (0.0, 0.0), legend: bool = True,
                fill_moved: np.ndarray | None = None, bad: np.ndarray | None = None
                ) -> np.ndarray:
    """Each organ's triangles in its colour over an image, with a legend naming the figure.

    Parameters
    ----------
    rgb : uint8 ndarray (H, W, 3)
        What to draw on (a copy is returned); a crop of the photo scaled by ``scale`` whose
        pixel (0, 0) is the photo's ``origin``.
    mesh : OrganMesh
    xy : ndarray (N, 2), optional
        Where to draw the mesh points (the deformed ones); default the mesh's own.
    paper_only : bool
        Draw only the paper's triangles (brows, eyes, mouth), none of ours.
    scale, origin
        A photo point p is drawn at ``(p - origin) * scale``.
    legend : bool
        A legend box at the top left: colour, organ, figure.
    fill_moved, bad : bool ndarray (T,), optional
        Triangles to tint in their colour (moved), and to fill red (folded).

    Returns
    -------
    uint8 ndarray
        The paper's points as white dots, ours (anchors, cheek points, the points above the
        brows) as hollow grey squares; the paper's triangles with solid edges, ours thinner.
    """
    out = np.ascontiguousarray(np.array(rgb, dtype=np.uint8, copy=True))
    pts = np.asarray(mesh.xy if xy is None else xy, dtype=np.float64)
    pv = np.round((pts - np.asarray(origin, dtype=np.float64)) * scale * 4).astype(np.int32)
    organs = organ_of_triangles(mesh)
    tri = np.asarray(mesh.triangles)
    keep = [i for i, o in enumerate(organs) if ORGANS[o].paper or not paper_only]
    for mask, color, alpha in ((fill_moved, None, 0.22), (bad, (255, 0, 0), 0.55)):
        if mask is None or not np.any(np.asarray(mask)[keep]):
            continue
        layer = out.copy()
        for i in keep:
            if mask[i]:
                cv2.fillPoly(layer, [pv[tri[i]]], color or ORGANS[organs[i]].color,
                             cv2.LINE_AA, shift=2)
        out = cv2.addWeighted(layer, alpha, out, 1 - alpha, 0)
    # ours first, thin, so that the paper's edges are drawn over them
    for paper in (False, True):
        for i in keep:
            info = ORGANS[organs[i]]
            if info.paper == paper:
                cv2.polylines(out, [pv[tri[i]]], True, info.color, 2 if paper else 1,
                              cv2.LINE_AA, shift=2)
    used = np.unique(tri[keep]) if keep else np.zeros(0, int)
    for k in used:
        p = (int(pv[k, 0]), int(pv[k, 1]))
        if is_our_point(mesh.names[k]):
            r = 12
            cv2.rectangle(out, (p[0] - r, p[1] - r), (p[0] + r, p[1] + r), (200, 200, 200), 1,
                          cv2.LINE_AA, shift=2)
        else:
            cv2.circle(out, p, 9, (255, 255, 255), -1, cv2.LINE_AA, shift=2)
    if legend:
        shown = [o for o in ORGANS if o in {organs[i] for i in keep}]
        _legend(out, [(ORGANS[o].color, f"{ORGANS[o].label}: {ORGANS[o].figure}",
                       ORGANS[o].paper) for o in shown])
    return out


def _legend(out: np.ndarray, items: list[tuple[tuple[int, int, int], str, bool]]) -> None:
    if not items:
        return
    font, fs = cv2.FONT_HERSHEY_SIMPLEX, 0.42
    lh = 16
    width = max(cv2.getTextSize(t, font, fs, 1)[0][0] for _, t, _ in items) + 34
    h = lh * len(items) + 8
    x0, y0 = 6, 6
    box = out[y0:y0 + h, x0:x0 + width]
    box[:] = (0.35 * box).astype(np.uint8)
    for k, (color, text, paper) in enumerate(items):
        y = y0 + 6 + k * lh
        cv2.line(out, (x0 + 6, y + 6), (x0 + 22, y + 6), color, 3 if paper else 1, cv2.LINE_AA)
        cv2.putText(out, text, (x0 + 28, y + 10), font, fs, (255, 255, 255), 1, cv2.LINE_AA)


# --------------------------------------------------------------------------------------------
# One pixel


def triangle_areas_eq11(p: Sequence[float], a: Sequence[float], b: Sequence[float],
                        c: Sequence[float]) -> dict[str, float]:
    """The areas of Eq. 11's inside test for a point P and a triangle ABC.

    Parameters
    ----------
    p, a, b, c : (x, y)

    Returns
    -------
    dict
        ``ABC``, ``PAB``, ``PBC``, ``PCA`` (each ``|shoelace| / 2``) and ``excess``
        (``PAB + PBC + PCA - ABC``: 0 when P is inside, positive outside).

    Notes
    -----
    Eq. 11 of [1]_, ``S(ABC) = |Ax By + Bx Cy + Cx Ay - Ay Bx - By Cx - Cy Ax| / 2`` (the
    paper prints the last term ``Cx Ay``). P is inside ABC when the three sub-areas add up to
    ``S(ABC)``; in floating point "equal" needs a tolerance, which is why the warp evaluates
    the same test as barycentric coordinates >= 0 (:func:`facegen.deformation.warp.triangle_ids`).

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    """
    def s(u, v, w):
        return 0.5 * abs(u[0] * v[1] + v[0] * w[1] + w[0] * u[1]
                         - u[1] * v[0] - v[1] * w[0] - w[1] * u[0])

    p, a, b, c = (tuple(float(v) for v in q) for q in (p, a, b, c))
    out = {"ABC": s(a, b, c), "PAB": s(p, a, b), "PBC": s(p, b, c), "PCA": s(p, c, a)}
    out["excess"] = out["PAB"] + out["PBC"] + out["PCA"] - out["ABC"]
    return out


@dataclass
class PixelExplanation:
    """One output pixel of the warp, step by step (see :func:`explain_pixel`).

    Attributes
    ----------
    x, y : int
        The output pixel (column, row).
    organ_mesh : str
        The mesh it is in (``"face"``).
    triangle : int
        Index of its triangle in that mesh.
    names : (str, str, str)
        The triangle's points, in the order A, B, C.
    organ : str
        The organ of the triangle (a key of :data:`ORGANS`).
    deformed : ndarray (3, 2)
        A, B, C: the triangle in the deformed (output) image.
    original : ndarray (3, 2)
        A', B', C': the same triangle in the original image.
    areas : dict
        Eq. 11's areas (:func:`triangle_areas_eq11`).
    t, s : float
        ``AP = t AB + s AC`` (section 2.4, step 2), solved in float64.
    source_xy : ndarray (2,)
        Where the colour comes from, float64: ``A' + t A'B' + s A'C'`` (step 3); in the
        smooth mode ``P + displacement``.
    sample_xy : ndarray (2,) float32
        The position the sampler uses: the triangle's backward affine evaluated in float32 as
        :func:`facegen.deformation.warp.warp_mesh` does (it differs from ``source_xy`` by rounding
        only);
        in the smooth mode the float32 of ``P + displacement`` as
        :func:`facegen.deformation.warp.warp_smooth` computes it.
    cols, rows : int ndarray (4,)
        The taps' columns and rows (replicated at the image border).
    frac : ndarray (2,) float32
        The fractional parts (dx, dy) of ``sample_xy``.
    wx, wy : ndarray (4,) float32
        The Eq. 13 weights h(1 + dx), h(dx), h(1 - dx), h(2 - dx) of the columns (same for y).
    weights : ndarray (4, 4)
        ``wy[j] * wx[i]`` of tap (row j, column i); they sum to 1.
    taps : uint8 ndarray (4, 4, C)
        The original image's pixels at the taps.
    total : ndarray (C,) float32
        Eq. 12's sum, in the order the exact sampler adds (each row's four taps left to right,
        then the four rows top to bottom, in float32).
    value : uint8 ndarray (C,)
        ``total`` rounded (half to even) and clipped to [0, 255].
    output : uint8 ndarray (C,)
        What ``generate`` wrote at (x, y).
    kernel : str
    a : float
    sampler : str
        ``"exact"`` (facegen's 16-tap sum: numba or numpy, the same bytes) or ``"opencv"``
        (``cv2.remap``, which ``generate`` uses for ``a = -0.75`` and for bilinear: the same
        sum in its own order, with fused multiply-adds, so ``value`` can differ from
        ``output`` by one level: at 200 000 random positions on a random image 3 (bilinear)
        and 4 (a = -0.75) did; none of 2 400 warped pixels per kernel on six faces).
    mode : str
        ``"triangles"`` (the paper) or ``"smooth"`` (``WarpParams.mode``, not in the paper).
    affine_xy : ndarray (2,)
        The paper's ``A' + t A'B' + s A'C'`` (equal to ``source_xy`` in the triangles mode).
    displacement : ndarray (2,) or None
        Smooth mode: the C1 (Clough-Tocher) backward displacement at P
        (:class:`facegen.deformation.mesh.SmoothTransform`); None in the triangles mode.
    """

    x: int
    y: int
    organ_mesh: str
    triangle: int
    names: tuple[str, str, str]
    organ: str
    deformed: np.ndarray
    original: np.ndarray
    areas: dict[str, float]
    t: float
    s: float
    source_xy: np.ndarray
    sample_xy: np.ndarray
    cols: np.ndarray
    rows: np.ndarray
    frac: np.ndarray
    wx: np.ndarray
    wy: np.ndarray
    weights: np.ndarray
    taps: np.ndarray
    total: np.ndarray
    value: np.ndarray
    output: np.ndarray
    kernel: str
    a: float
    sampler: str
    mode: str = "triangles"
    affine_xy: np.ndarray | None = None
    displacement: np.ndarray | None = None

    @property
    def matches(self) -> bool:
        """Whether the recomputed value is the pixel ``generate`` wrote."""
        return bool(np.array_equal(self.value, self.output))

    def tap_table(self):
        """The 16 taps as a pandas DataFrame: row, column, offsets, weights, pixel values,
        weighted values (one column per channel)."""
        import pandas as pd

        recs = []
        names = ("R", "G", "B") if self.taps.shape[2] == 3 else tuple(
            f"c{k}" for k in range(self.taps.shape[2]))
        for j in range(4):
            for i in range(4):
                r = {"row": int(self.rows[j]), "col": int(self.cols[i]),
                     "offset_x": float(i - 1 - self.frac[0]),
                     "offset_y": float(j - 1 - self.frac[1]),
                     "h(dx)": float(self.wx[i]), "h(dy)": float(self.wy[j]),
                     "weight": float(self.weights[j, i])}
                for k, n in enumerate(names):
                    r[n] = int(self.taps[j, i, k])
                for k, n in enumerate(names):
                    r[f"w*{n}"] = float(self.weights[j, i] * self.taps[j, i, k])
                recs.append(r)
        return pd.DataFrame(recs)

    def summary(self) -> str:
        """The steps in a few lines of text."""
        A, B, C = self.deformed
        A2, B2, C2 = self.original
        ar = self.areas
        f = ", ".join
        ka = f"{self.kernel}, a = {self.a:g}" if self.kernel == "bicubic" else self.kernel
        return "\n".join([
            f"P = ({self.x}, {self.y}) in triangle {self.triangle} ({f(self.names)}) of the "
            f"{ORGANS[self.organ].label} ({ORGANS[self.organ].figure})",
            f"deformed ABC: A ({A[0]:.2f}, {A[1]:.2f}), B ({B[0]:.2f}, {B[1]:.2f}), "
            f"C ({C[0]:.2f}, {C[1]:.2f})",
            f"original A'B'C': A' ({A2[0]:.2f}, {A2[1]:.2f}), B' ({B2[0]:.2f}, {B2[1]:.2f}), "
            f"C' ({C2[0]:.2f}, {C2[1]:.2f})",
            f"Eq. 11: S(PAB) + S(PBC) + S(PCA) = {ar['PAB']:.3f} + {ar['PBC']:.3f} + "
            f"{ar['PCA']:.3f} = {ar['ABC'] + ar['excess']:.3f}, S(ABC) = {ar['ABC']:.3f}",
            f"AP = t AB + s AC: t = {self.t:.5f}, s = {self.s:.5f}",
            (f"source A' + t A'B' + s A'C' = ({self.source_xy[0]:.4f}, "
             f"{self.source_xy[1]:.4f})" if self.mode == "triangles" else
             f"smooth mode (not the paper): source P + d = ({self.source_xy[0]:.4f}, "
             f"{self.source_xy[1]:.4f}), d = ({self.displacement[0]:.4f}, "
             f"{self.displacement[1]:.4f}); the paper's A' + t A'B' + s A'C' would be "
             f"({self.affine_xy[0]:.4f}, {self.affine_xy[1]:.4f})")
            + f" (sampled at ({float(self.sample_xy[0]):.4f}, {float(self.sample_xy[1]):.4f}))",
            f"Eq. 12-13 ({ka}): 16 taps at columns {self.cols.tolist()}, "
            f"rows {self.rows.tolist()}, "
            f"dx = {float(self.frac[0]):.4f}, dy = {float(self.frac[1]):.4f}",
            f"sum = {', '.join(f'{v:.3f}' for v in self.total)} -> {self.value.tolist()}; "
            f"generate wrote {self.output.tolist()} ({self.sampler} sampler)",
        ])


def _warp_mode(params: Params) -> str:
    return str(getattr(params.warp, "mode", "triangles"))


def explain_pixel(image: Any, result: Any, xy: Sequence[float], *,
                  expression: Any = None, intensity: float = 1.0,
                  displacements: Mapping[str, Sequence[float]] | None = None,
                  params: Params | None = None) -> PixelExplanation:
    """Recompute one output pixel of :func:`facegen.generate` the way section 2.4 describes.

    Parameters
    ----------
    image : array, path or bytes
        The original (neutral) image, as given to ``generate``.
    result : GenerateResult, or points
        What ``generate`` returned; or the points to call it with (then ``expression``,
        ``intensity``, ``displacements`` and ``params`` are passed on).
    xy : (x, y)
        The output pixel (column, row), inside a moved triangle.
    expression, intensity, displacements
        For ``generate`` when ``result`` holds points.
    params : Params, optional
        The parameters ``generate`` was (or is) called with: ``params.warp`` gives the kernel
        and ``a``.

    Returns
    -------
    PixelExplanation
        Every step; ``value`` is the recomputed pixel, ``output`` what ``generate`` wrote.

    Raises
    ------
    InvalidParamsError
        The pixel is off the image or in no moved triangle (its output is the input pixel,
        copied), or ``params.warp.mode`` is neither ``"triangles"`` nor ``"smooth"``.

    Notes
    -----
    Section 2.4 and Eq. 11-13 of [1]_. The pixel's triangle is found with the warp's own
    rasterisation (:func:`facegen.deformation.warp.triangle_ids`: a pixel centre on an edge shared
    by two
    moved triangles belongs to the first in its row), so it is the triangle ``generate``
    used. In the smooth mode (``WarpParams.mode = "smooth"``, not in the paper) the source is
    not the affine ``A' + t A'B' + s A'C'`` but ``P + d(P)``, the Clough-Tocher displacement
    of the triangle at P's barycentric coordinates (1 - t - s, t, s), computed in float64 in
    the order :func:`facegen.deformation.warp.warp_smooth`'s compiled loop uses; the taps and their
    sum
    are as in the triangles mode. For ``a = -1`` and ``a = -0.5`` (any ``a`` but -0.75)
    ``value`` equals ``output`` bit for bit; for ``a = -0.75`` and bilinear ``generate``
    hands the sampling to ``cv2.remap`` (see :attr:`PixelExplanation.sampler`).

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    """
    from facegen.deformation.generate import GenerateResult, generate
    from facegen.deformation.warp import kernel_weights, resolve_backend, triangle_ids
    from facegen.io import load_image

    params = params or Params()
    if _warp_mode(params) not in ("triangles", "smooth"):
        raise InvalidParamsError(
            f"explain_pixel explains warp.mode 'triangles' (the paper) and 'smooth', not "
            f"{_warp_mode(params)!r}")
    img = image if isinstance(image, np.ndarray) and image.dtype == np.uint8 \
        and image.ndim == 3 else load_image(image)
    if not isinstance(result, GenerateResult):
        result = generate(img, result, expression=expression, intensity=intensity,
                          displacements=displacements, params=params)
    h, w = img.shape[:2]
    try:
        x, y = (int(round(float(v))) for v in xy)
    except (TypeError, ValueError):
        raise InvalidParamsError(f"the pixel must be (x, y), got {xy!r}") from None
    if not (0 <= x < w and 0 <= y < h):
        raise InvalidParamsError(f"pixel ({x}, {y}) is off the {w}x{h} image")
    wp = params.warp
    smooth = dict(getattr(result, "smooth", None) or {})
    hit = None
    for organ, tr in result.transforms.items():
        moved = np.flatnonzero(smooth[organ].support if organ in smooth else tr.moved)
        if not moved.size:
            continue
        ids, (x0, y0, x1, y1) = triangle_ids((h, w), tr.dst, tr.triangles, moved,
                                             as_image=True)
        if x0 <= x < x1 and y0 <= y < y1 and ids[y - y0, x - x0]:
            hit = (organ, tr, int(ids[y - y0, x - x0]) - 1)   # a later mesh writes over
    if hit is None:
        raise InvalidParamsError(
            f"pixel ({x}, {y}) is in no moved triangle: generate copied it from the input "
            "unchanged; pick a pixel inside a moved (tinted) triangle")
    organ, tr, k = hit
    t3 = tr.triangles[k]
    names = tuple(tr.names[i] for i in t3)
    abc, abc0 = tr.dst[t3].astype(np.float64), tr.src[t3].astype(np.float64)
    p = np.array([x, y], dtype=np.float64)
    # step 2: AP = t AB + s AC
    m = np.stack([abc[1] - abc[0], abc[2] - abc[0]], axis=1)
    t, s = np.linalg.solve(m, p - abc[0])
    # step 3: A' + t A'B' + s A'C'
    src = abc0[0] + t * (abc0[1] - abc0[0]) + s * (abc0[2] - abc0[0])
    disp = None
    if organ in smooth:
        # warp_smooth: P plus the Clough-Tocher displacement, in float64 as its loop adds it
        disp = _smooth_displacement(smooth[organ], k, float(x), float(y))
        sx, sy = np.float32(float(x) + disp[0]), np.float32(float(y) + disp[1])
        source = p + disp
    else:
        # what the warp evaluates: the backward affine in float32, a00 x + (a01 y + a02)
        aff = tr.affines[k].astype(np.float32)
        xf, yf = np.float32(x), np.float32(y)
        sx = np.float32(aff[0, 0] * xf) + np.float32(np.float32(aff[0, 1] * yf) + aff[0, 2])
        sy = np.float32(aff[1, 0] * xf) + np.float32(np.float32(aff[1, 1] * yf) + aff[1, 2])
        source = src
    # Eq. 12-13, as the exact sampler: the position clipped onto the image, the taps around it
    # replicated at the border, the separable weights in float32
    cx = np.clip(sx, np.float32(0), np.float32(w - 1))
    cy = np.clip(sy, np.float32(0), np.float32(h - 1))
    fx, fy = np.floor(cx), np.floor(cy)
    frac = np.array([cx - fx, cy - fy], dtype=np.float32)
    kern, a = wp.kernel, float(wp.cubic_a)
    wts = kernel_weights(frac, kernel=kern, a=a)          # (4, 2) float32
    wx, wy = wts[:, 0].copy(), wts[:, 1].copy()
    cols = np.clip(int(fx) - 1 + np.arange(4), 0, w - 1)
    rows = np.clip(int(fy) - 1 + np.arange(4), 0, h - 1)
    src_img = img if img.ndim == 3 else img[..., None]
    taps = src_img[rows[:, None], cols[None, :]]           # (4, 4, C)
    tf = taps.astype(np.float32)
    total = np.zeros(tf.shape[2], np.float32)
    for j in range(4):
        row = np.zeros(tf.shape[2], np.float32)
        for i in range(4):
            row += wx[i] * tf[j, i]
        total += wy[j] * row
    value = np.clip(np.rint(total), 0, 255).astype(np.uint8)
    out_img = result.image if result.image.ndim == 3 else result.image[..., None]
    return PixelExplanation(
        x=x, y=y, organ_mesh=organ, triangle=k, names=names,
        organ=organ_of_triangle(names, result.meshes[organ].boundary
                                if organ in result.meshes else ()),
        deformed=abc, original=abc0,
        areas=triangle_areas_eq11(p, *abc), t=float(t), s=float(s), source_xy=source,
        sample_xy=np.array([sx, sy], dtype=np.float32), cols=cols, rows=rows, frac=frac,
        wx=wx, wy=wy, weights=wy[:, None].astype(np.float64) * wx[None, :], taps=taps,
        total=total, value=value, output=out_img[y, x].copy(), kernel=kern, a=a,
        sampler="opencv" if resolve_backend("auto", kern, a) == "opencv" else "exact",
        mode="smooth" if organ in smooth else "triangles", affine_xy=src, displacement=disp)


def _smooth_displacement(st: Any, k: int, xf: float, yf: float) -> np.ndarray:
    """The Clough-Tocher backward displacement of triangle ``k`` at pixel (xf, yf), with the
    float64 operations of :func:`facegen.deformation.warp._span_positions_smooth` in its order."""
    bary, c = st.bary, st.coef[k]
    lam = [float(bary[k, v, 0]) * xf + float(bary[k, v, 1]) * yf + float(bary[k, v, 2])
           for v in range(3)]
    m = min(lam[0], min(lam[1], lam[2]))
    b1, b2, b3, b4 = lam[0] - m, lam[1] - m, lam[2] - m, 3.0 * m
    basis = clough_tocher_basis(b1, b2, b3, b4)
    dx = dy = 0.0
    for i in range(19):
        dx += basis[i] * float(c[i, 0])
        dy += basis[i] * float(c[i, 1])
    return np.array([dx, dy])


def moved_pixels(result: Any, organ_mesh: str = "face") -> tuple[np.ndarray, np.ndarray,
                                                                 np.ndarray]:
    """The pixels ``generate`` computed in one mesh: ``(rows, cols, triangle)`` int arrays
    (:func:`facegen.deformation.warp.triangle_ids` over its moved triangles)."""
    from facegen.deformation.warp import triangle_ids

    tr = result.transforms[organ_mesh]
    rows, cols, tri, _ = triangle_ids(result.image.shape[:2], tr.dst, tr.triangles,
                                      np.flatnonzero(tr.moved))
    return rows, cols, tri
