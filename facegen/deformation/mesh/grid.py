"""The faded field sampled on a mesh: a regular grid over the field's support with the
feature points' targets as extra vertices (ours; what ``WarpParams.mode = "triangles"``
warps by when ``WarpParams.fade > 0``, and what the smooth mode draws).

Away from the points the mesh is the grid itself, each cell split along one diagonal, so a
pixel's triangle and its barycentric coordinates follow from its position in closed form
(:class:`FieldGrid` keeps the grid as a grid; :func:`facegen.deformation.warp.warp_grid`
warps by it without listing those triangles). Only the cells around the points are
triangulated explicitly (:func:`grid_cells`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from facegen.deformation.mesh.field import FadedField, grid_values
from facegen.deformation.mesh.transform import (
    MeshTransform,
    OrganMesh,
    affine_maps,
    signed_areas,
)
from facegen.params import WarpParams

__all__ = ["FieldGrid", "GridCells", "field_grid", "grid_cells", "grid_triangles"]


@dataclass(frozen=True)
class GridCells:
    """A grid's cells split into the regular ones and the rectangles triangulated around
    the points (:func:`grid_cells`).

    Attributes
    ----------
    node : int64 ndarray (ny, nx)
        The vertex number of each grid node (points first, then the kept nodes row by row);
        -1 where the node was dropped.
    free : bool ndarray (ny - 1, nx - 1)
        Cells split along their diagonal from lower left to upper right: triangles
        ``(node[j, i], node[j, i + 1], node[j + 1, i])`` (upper left) and
        ``(node[j, i + 1], node[j + 1, i + 1], node[j + 1, i])`` (lower right).
    box_triangles : int64 ndarray (T, 3)
        The triangles of the other cells: rectangles of cells, each a Delaunay triangulation
        of its nodes and the points inside it.
    """

    node: np.ndarray
    free: np.ndarray
    box_triangles: np.ndarray

    def free_triangles(self) -> np.ndarray:
        """(2 F, 3): every free cell's upper-left triangle, then every lower-right one, the
        cells in row-major order."""
        fj, fi = np.nonzero(self.free)
        a, b = self.node[fj, fi], self.node[fj, fi + 1]
        c, d = self.node[fj + 1, fi], self.node[fj + 1, fi + 1]
        return np.vstack([np.stack([a, b, c], axis=1), np.stack([b, d, c], axis=1)])

    def triangles(self) -> np.ndarray:
        """Every triangle: :meth:`free_triangles`, then :attr:`box_triangles`."""
        return np.vstack([self.free_triangles(), self.box_triangles]).astype(np.int64)


def _ring(j0: int, j1: int, i0: int, i1: int) -> list[tuple[int, int]]:
    """The nodes (j, i) on the boundary of the cells [j0, j1) x [i0, i1), in order round it."""
    top = [(j0, i) for i in range(i0, i1 + 1)]
    right = [(j, i1) for j in range(j0 + 1, j1 + 1)]
    bottom = [(j1, i) for i in range(i1 - 1, i0 - 1, -1)]
    left = [(j, i0) for j in range(j1 - 1, j0, -1)]
    return top + right + bottom + left


def _box_sums(table: np.ndarray, j0, j1, i0, i1) -> np.ndarray:
    """Sums of ``table`` over the blocks [j0, j1) x [i0, i1) (arrays of block corners), from
    its summed-area table."""
    sat = np.zeros((table.shape[0] + 1, table.shape[1] + 1), np.int64)
    sat[1:, 1:] = table.astype(np.int64).cumsum(axis=0).cumsum(axis=1)
    return sat[j1, i1] - sat[j0, i1] - sat[j1, i0] + sat[j0, i0]


def _patches(pts: np.ndarray, xs: np.ndarray, ys: np.ndarray, dropped: np.ndarray,
             ci: np.ndarray, cj: np.ndarray) -> dict[int, tuple[int, int, int, int]]:
    """The points that can be fanned alone: point k -> the cells (j0, j1, i0, i1) it takes.

    A point with a corner of its cell dropped (field_grid drops the node nearest each
    point: the point takes its place) takes the 2 x 2 cells around that node; any other
    point the cells whose closure holds it (one, or two when it lies on a grid line).
    Refused (left to the rectangles): a patch on the grid's edge, one with a dropped node on
    its boundary or more than one inside, a point not strictly inside its patch, and
    patches that share a cell."""
    nx, ny = len(xs), len(ys)
    if not len(pts):
        return {}
    x, y = pts[:, 0], pts[:, 1]
    corner = np.stack([dropped[cj + a, ci + b] for a in (0, 1) for b in (0, 1)], axis=1)
    gone = corner.sum(axis=1)
    which = corner.argmax(axis=1)                   # the dropped corner (when one is)
    jn, in_ = cj + which // 2, ci + which % 2
    on_x, on_y = x == xs[ci], y == ys[cj]
    j0 = np.where(gone == 1, jn - 1, np.where(on_y, cj - 1, cj))
    j1 = np.where(gone == 1, jn + 1, cj + 1)
    i0 = np.where(gone == 1, in_ - 1, np.where(on_x, ci - 1, ci))
    i1 = np.where(gone == 1, in_ + 1, ci + 1)
    ok = (gone <= 1) & (j0 >= 0) & (i0 >= 0) & (j1 <= ny - 1) & (i1 <= nx - 1)
    j0, j1, i0, i1 = (np.clip(v, 0, n) for v, n in ((j0, ny - 1), (j1, ny - 1),
                                                    (i0, nx - 1), (i1, nx - 1)))
    ok &= (xs[i0] < x) & (x < xs[i1]) & (ys[j0] < y) & (y < ys[j1])
    # the block's nodes: none dropped but the one the point replaces (inside the block)
    ok &= _box_sums(dropped, j0, j1 + 1, i0, i1 + 1) == gone
    ok &= _box_sums(dropped, j0 + 1, np.maximum(j1, j0 + 1), i0 + 1,
                    np.maximum(i1, i0 + 1)) == gone
    # no cell taken twice
    cover = np.zeros((ny, nx), np.int64)
    k = np.flatnonzero(ok)
    np.add.at(cover, (j0[k], i0[k]), 1)
    np.add.at(cover, (j0[k], i1[k]), -1)
    np.add.at(cover, (j1[k], i0[k]), -1)
    np.add.at(cover, (j1[k], i1[k]), 1)
    cover = cover.cumsum(axis=0).cumsum(axis=1)[:ny - 1, :nx - 1]
    ok[k] &= _box_sums(cover > 1, j0[k], j1[k], i0[k], i1[k]) == 0
    return {int(q): (int(j0[q]), int(j1[q]), int(i0[q]), int(i1[q]))
            for q in np.flatnonzero(ok)}


def grid_cells(pts: np.ndarray, xs: np.ndarray, ys: np.ndarray, dropped: np.ndarray
               ) -> GridCells:
    """Triangles over ``pts`` and the nodes of the rectilinear grid ``xs`` x ``ys`` not
    ``dropped``, the regular cells kept as cells (:class:`GridCells`).

    Away from the points each grid cell is split along its diagonal from lower left to
    upper right (a Delaunay triangulation of those nodes; the other diagonal gives one grey
    level more band measure on df_img14 sad). A point alone in its cells is joined to the
    nodes round them (a fan): the one cell that holds it (two when it lies on their common
    edge), or, when the node beside it was dropped for it, the four cells round that node.
    The other cells holding a point or touching a dropped node, with one cell around them,
    are gathered into rectangles of cells (merged until none overlap), each triangulated by
    Delaunay over its own nodes and points. A fan's and a rectangle's edges carry the same
    grid nodes as the cells beside them, so the mesh is conforming; the one large Delaunay
    of the whole grid (slow: qhull on many co-circular points) is avoided, and so is a
    Delaunay per point (each call costs a fifth of a millisecond).

    Parameters
    ----------
    pts : ndarray (P, 2)
        Points strictly inside the grid's extent, none closer than a few hundredths of a
        pixel to another or to a kept node.
    xs, ys : ndarray
        Increasing node coordinates (at least two each).
    dropped : bool ndarray (len(ys) * len(xs),)
        Nodes left out (row-major), none on the grid's boundary.
    """
    from scipy.ndimage import binary_dilation, find_objects, label
    from scipy.spatial import Delaunay

    nx, ny = len(xs), len(ys)
    pts = np.asarray(pts, dtype=np.float64).reshape(-1, 2)
    dropped = np.asarray(dropped, dtype=bool).reshape(ny, nx)
    ci = np.clip(np.searchsorted(xs, pts[:, 0], side="right") - 1, 0, nx - 2)
    cj = np.clip(np.searchsorted(ys, pts[:, 1], side="right") - 1, 0, ny - 2)
    fans = _patches(pts, xs, ys, dropped, ci, cj)
    boxes: list[list[int]] = []
    while True:
        # the rectangles: the points not fanned and the dropped nodes no fan took, with one
        # cell around them; a fan a rectangle reaches joins it
        rest = np.array([k for k in range(len(pts)) if k not in fans], dtype=np.int64)
        loose = dropped.copy()
        for j0, j1, i0, i1 in fans.values():
            loose[j0 + 1:j1, i0 + 1:i1] = False
        special = np.zeros((ny - 1, nx - 1), bool)
        special[cj[rest], ci[rest]] = True
        dj, di = np.nonzero(loose)
        for oj in (-1, 0):
            for oi in (-1, 0):
                jj, ii = dj + oj, di + oi
                ok = (jj >= 0) & (jj < ny - 1) & (ii >= 0) & (ii < nx - 1)
                special[jj[ok], ii[ok]] = True
        if not special.any():
            boxes, inbox = [], np.zeros((ny - 1, nx - 1), bool)
            break
        special = binary_dilation(special, np.ones((3, 3), bool))
        # rectangles of cells: the bounding boxes of the special regions, merged while any
        # two overlap (the first overlapping pair in index order each time, into the lower)
        bx = np.asarray([[sl[0].start, sl[0].stop, sl[1].start, sl[1].stop]
                         for sl in find_objects(label(special, np.ones((3, 3), int))[0])
                         if sl is not None], dtype=np.int64).reshape(-1, 4)
        while len(bx) > 1:
            j0, j1, i0, i1 = (bx[:, k] for k in range(4))
            over = np.triu((j0[:, None] < j1[None]) & (j0[None] < j1[:, None])
                           & (i0[:, None] < i1[None]) & (i0[None] < i1[:, None]), 1)
            if not over.any():
                break
            a, b = np.argwhere(over)[0]
            bx[a] = [min(bx[a, 0], bx[b, 0]), max(bx[a, 1], bx[b, 1]),
                     min(bx[a, 2], bx[b, 2]), max(bx[a, 3], bx[b, 3])]
            bx = np.delete(bx, b, axis=0)
        boxes = bx.tolist()
        inbox = np.zeros((ny - 1, nx - 1), bool)
        for j0, j1, i0, i1 in boxes:
            inbox[j0:j1, i0:i1] = True
        reached = [k for k, (j0, j1, i0, i1) in fans.items() if inbox[j0:j1, i0:i1].any()]
        if not reached:
            break
        for k in reached:
            del fans[k]
    free = ~inbox
    node = np.full(ny * nx, -1, np.int64)
    kept = ~dropped.reshape(-1)
    node[kept] = len(pts) + np.arange(int(kept.sum()))
    node = node.reshape(ny, nx)
    tris = [np.zeros((0, 3), np.int64)]
    # the fans, one shape of patch at a time: (k, ring node m, ring node m + 1)
    shapes: dict[tuple[int, int], list[tuple[int, int, int]]] = {}
    for k, (j0, j1, i0, i1) in fans.items():
        free[j0:j1, i0:i1] = False
        shapes.setdefault((j1 - j0, i1 - i0), []).append((k, j0, i0))
    for (dj, di), group in shapes.items():
        ring = np.array(_ring(0, dj, 0, di), dtype=np.int64)          # (R, 2) offsets
        g = np.array(group, dtype=np.int64)
        ids = node[g[:, 1, None] + ring[None, :, 0], g[:, 2, None] + ring[None, :, 1]]
        tris.append(np.stack([np.repeat(g[:, 0], len(ring)), ids.ravel(),
                              np.roll(ids, -1, axis=1).ravel()], axis=1))
    for j0, j1, i0, i1 in boxes:
        blk = node[j0:j1 + 1, i0:i1 + 1]
        hj, hi = np.nonzero(blk >= 0)
        inside = np.flatnonzero((ci >= i0) & (ci < i1) & (cj >= j0) & (cj < j1))
        ids = np.concatenate([inside, blk[hj, hi]])
        xy = np.vstack([pts[inside], np.stack([xs[i0 + hi], ys[j0 + hj]], axis=1)])
        # the grid's square cells are co-circular: qhull splits each by the last bits of
        # its input, so the points are given to a millionth of a pixel (the same split
        # whatever the field's rounding, on any machine's BLAS)
        tris.append(ids[Delaunay(np.round(xy, 6)).simplices])
    return GridCells(node, free, np.vstack(tris).astype(np.int64))


def grid_triangles(pts: np.ndarray, xs: np.ndarray, ys: np.ndarray, dropped: np.ndarray
                   ) -> np.ndarray:
    """Every triangle of :func:`grid_cells` (the free cells' two each, then the rectangles'),
    vertices numbered ``pts`` first, then the kept nodes row by row.

    Returns
    -------
    int64 ndarray (T, 3)
    """
    return grid_cells(pts, xs, ys, dropped).triangles()


def _nearest(nodes: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The index of the node nearest each value (of increasing ``nodes``)."""
    i = np.clip(np.searchsorted(nodes, v), 1, len(nodes) - 1)
    return np.where(v - nodes[i - 1] <= nodes[i] - v, i - 1, i)


def _oriented(xy: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """``tri`` turned to a positive signed area over ``xy``, without the degenerate ones."""
    area = signed_areas(xy, tri)
    tri = tri.copy()
    tri[area < 0] = tri[area < 0][:, [0, 2, 1]]
    return tri[np.abs(area) > 1e-9]


@dataclass(frozen=True)
class FieldGrid:
    """A faded field sampled on the grid mesh of :func:`field_grid`: vertices (the points'
    targets, then the kept grid nodes) with their sources, and the cells.

    Attributes
    ----------
    xs, ys : float64 ndarray
        Whole-pixel node coordinates (the last cell of a row or column may be shorter).
    step : int
        The spacing of the nodes.
    cells : GridCells
    src, dst : float64 ndarray (V, 2)
        Each vertex's source and target; a source within a thousandth of a pixel of its
        target is the target.
    point_names : tuple of str
        The names of the first vertices (the points kept).
    """

    xs: np.ndarray
    ys: np.ndarray
    step: int
    cells: GridCells
    src: np.ndarray
    dst: np.ndarray
    point_names: tuple[str, ...]

    @property
    def names(self) -> tuple[str, ...]:
        """Every vertex's name: the points', then ``field_NNNN`` for the grid nodes."""
        return self.point_names + tuple(f"field_{k:04d}" for k in
                                        range(len(self.dst) - len(self.point_names)))

    def mesh(self) -> tuple[OrganMesh, MeshTransform]:
        """Every triangle listed (:meth:`GridCells.triangles`), turned to a positive area in
        the target and then in the source, degenerate ones left out: the ``"face"`` mesh
        (source positions) and its transform."""
        tri = _oriented(self.src, _oriented(self.dst, self.cells.triangles()))
        src = self.src.copy()
        src.flags.writeable = False
        tri.flags.writeable = False
        names = self.names
        mesh = OrganMesh("face", names, src, tri, ())
        return mesh, MeshTransform(src, self.dst, tri, names=list(names),
                                   min_area_fraction=-np.inf)

    def node_sources(self) -> np.ndarray:
        """(ny, nx, 2) the source of every grid node (NaN where the node was dropped)."""
        node = self.cells.node
        out = np.full(node.shape + (2,), np.nan)
        have = node >= 0
        out[have] = self.src[node[have]]
        return out

    def live_cells(self) -> np.ndarray:
        """(ny - 1, nx - 1, 2) bool: whether each free cell's upper-left / lower-right
        triangle is warped, i.e. a vertex of it moves and its source is not degenerate (as
        :meth:`mesh` keeps it and :class:`MeshTransform` marks it moved)."""
        free = self.cells.free
        live = np.zeros(free.shape + (2,), bool)
        tri = self.cells.free_triangles()
        if not len(tri):
            return live
        moved = np.hypot(*(self.src - self.dst).T) > 0
        area = np.abs(signed_areas(self.src, tri))
        ok = moved[tri].any(axis=1) & (area > 1e-9)
        fj, fi = np.nonzero(free)
        n = len(fj)
        live[fj, fi, 0] = ok[:n]
        live[fj, fi, 1] = ok[n:]
        return live

    def box_transform(self) -> tuple[np.ndarray, np.ndarray]:
        """The rectangles' triangles as :meth:`mesh` keeps them, and each one's target ->
        source affine (T, 2, 3)."""
        tri = _oriented(self.src, _oriented(self.dst, self.cells.box_triangles))
        if not len(tri):
            return tri, np.zeros((0, 2, 3))
        return tri, affine_maps(self.dst, self.src, tri)


def field_grid(field: FadedField, names: Sequence[str], targets: np.ndarray,
               shape: Sequence[int], *, step: int | None = None,
               min_area_fraction: float = WarpParams.min_area_fraction) -> FieldGrid:
    """The faded field sampled on a mesh: the points' targets and a grid ``step`` pixels
    apart over the field's support (a sixth of the smallest radius by default; generate uses
    a tenth in the triangles mode), the node nearest each point left out for it,
    triangulated in the target (:func:`grid_cells`); each vertex's source is its target
    plus the field there. A point whose triangles the field
    turns over (a sliver between points closer than the grid) is left out and the cells
    around it triangulated again."""
    h, w = int(shape[0]), int(shape[1])
    tg = np.asarray(targets, dtype=np.float64).reshape(-1, 2)
    names = list(names)
    if field.empty:
        step = step or 64
        x0, y0, x1, y1 = 0, 0, w, h
    else:
        step = step or max(2, int(float(field.radii.min()) / 6))
        x0, y0, x1, y1 = field.box((h, w))
        pad = step
        x0, y0 = max(x0 - pad, 0), max(y0 - pad, 0)
        x1, y1 = min(x1 + pad, w), min(y1 + pad, h)
    xs = np.unique(np.r_[np.arange(x0, x1, step), x1 - 1]).astype(np.float64)
    ys = np.unique(np.r_[np.arange(y0, y1, step), y1 - 1]).astype(np.float64)
    gx, gy = np.meshgrid(xs, ys)
    grid = np.stack([gx.ravel(), gy.ravel()], axis=1)
    # the points off the grid's outer ring of cells (that ring is beyond the support: the
    # field is zero there, and a point on it would take a boundary node's place)
    inside = (tg[:, 0] > xs[min(1, len(xs) - 1)]) & (tg[:, 0] < xs[max(len(xs) - 2, 0)]) \
        & (tg[:, 1] > ys[min(1, len(ys) - 1)]) & (tg[:, 1] < ys[max(len(ys) - 2, 0)])
    # the points (one of any that coincide), and the grid nodes not too close to them
    cand = np.flatnonzero(inside)
    pd = np.hypot(*(tg[cand][:, None] - tg[cand][None]).transpose(2, 0, 1))
    first = [j for j in range(len(cand)) if not (pd[j, :j] < 0.5).any()]
    pts_a = tg[cand[first]].reshape(-1, 2)
    pnames = [names[int(cand[j])] for j in first]
    drop = np.zeros(len(grid), bool)
    if len(pts_a):
        # the grid node nearest each point gives way to it: the point is then at least
        # half a step (in x or y) from every kept node, and its cells are the four round
        # that node (grid_cells fans them from the point: no skinny triangle)
        ix = _nearest(xs, pts_a[:, 0])
        iy = _nearest(ys, pts_a[:, 1])
        drop[iy * len(xs) + ix] = True
        grid = grid[~drop]
    dst = np.vstack([pts_a, grid])
    cells = grid_cells(pts_a, xs, ys, drop)
    # the field at the points, and on the grid's nodes (each radial function visiting its
    # own support's nodes only)
    src = dst + np.vstack([field(pts_a), grid_values(field, xs, ys)[~drop]])
    still = np.hypot(*(src - dst).T) < 1e-3
    src[still] = dst[still]
    # a sliver the field turns over (between points closer than the grid): drop its
    # points' vertices there and triangulate again (only the rectangles hold points)
    for _ in range(3):
        tri = _oriented(dst, cells.box_triangles)
        bad = np.flatnonzero(signed_areas(src, tri) < min_area_fraction
                             * signed_areas(dst, tri))
        gone = {int(i) for t in tri[bad] for i in t if int(i) < len(pts_a)}
        if not gone:
            break
        keep = np.ones(len(dst), bool)
        keep[sorted(gone)] = False
        dst, src = dst[keep], src[keep]
        pnames = [pnames[i] for i in np.flatnonzero(keep[:len(pts_a)])]
        pts_a = pts_a[keep[:len(pts_a)]]
        cells = grid_cells(pts_a, xs, ys, drop)
    src.flags.writeable = False
    dst.flags.writeable = False
    return FieldGrid(xs, ys, int(step), cells, src, dst, tuple(pnames))
