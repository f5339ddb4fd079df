"""Holes as connected components of voxels, with the figures a report needs.

Connectivity is 26 (faces, edges and corners). The thin gaps left between overlapping
spheres are slanted sheets; on a grid they are staircases of voxels that touch along edges
and corners, and 6-connectivity would cut one gap into many crumbs. The same structure labels
the free space for reachability, where 26 is also the strict choice: a pocket joined to the
open water only through a corner is counted reachable, so its holes count against the
deployment rather than being excused.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from uwcover_verify.grid import Grid

STRUCTURE = np.ones((3, 3, 3), dtype=bool)


def label(mask: np.ndarray) -> tuple[np.ndarray, int]:
    """26-connected components of ``mask``: ``(labels int32, same shape; 0 = background, n)``.

    An empty or a full mask skips scipy (open water is one component; most blocks hold no
    hole), with the labels scipy would give."""
    if not mask.any():
        return np.zeros(mask.shape, dtype=np.int32), 0
    if mask.all():
        return np.ones(mask.shape, dtype=np.int32), 1
    labels, n = ndimage.label(mask, structure=STRUCTURE, output=np.int32)
    return labels, int(n)


@dataclass(frozen=True)
class Hole:
    """One connected hole. Lengths [m], volume [m^3]; ``bbox_min``/``bbox_max`` enclose its
    cells (not just their centres). ``reachable``: in free space connected to a ship's drop
    point."""

    voxels: int
    volume_m3: float
    centroid: tuple[float, float, float]
    bbox_min: tuple[float, float, float]
    bbox_max: tuple[float, float, float]
    reachable: bool

    def to_json(self) -> dict:
        return {"voxels": self.voxels, "volume_m3": round(self.volume_m3, 6),
                "centroid": [round(v, 6) for v in self.centroid],
                "bbox_min": [round(v, 6) for v in self.bbox_min],
                "bbox_max": [round(v, 6) for v in self.bbox_max],
                "reachable": self.reachable}


@dataclass
class HoleSet:
    """Every hole voxel of one check and its components, largest first.

    ``cells: (n, 3) int32`` grid indices of the hole voxels; ``component: (n,) int32`` index
    into ``holes`` of each.
    """

    grid: Grid
    holes: list[Hole]
    cells: np.ndarray
    component: np.ndarray

    @property
    def centres(self) -> np.ndarray:
        """Hole voxel centres, ``(n, 3) float`` [m]."""
        return self.grid.centres(self.cells)

    def volume(self, reachable: bool | None = None) -> float:
        """Total hole volume [m^3], of reachable / unreachable holes only when asked."""
        return float(sum(h.volume_m3 for h in self.holes if reachable is None or h.reachable == reachable))


def find_holes(grid: Grid, hole: np.ndarray, reachable_space: np.ndarray | None = None) -> HoleSet:
    """Components of the boolean ``hole`` mask (``grid.shape``), sorted by volume, largest
    first (ties by centroid, then by the first voxel in C order).

    ``reachable_space``: ``grid.shape`` bool, free voxels joined to a drop point; a hole is
    reachable when its voxels are (a hole lies within one free component, so any voxel
    decides). ``None``: every hole reachable. The whole grid at once; :mod:`verify.blocks`
    gives the same holes slab by slab.
    """
    labels, n = label(hole)
    if n == 0:
        return HoleSet(grid, [], np.zeros((0, 3), dtype=np.int32), np.zeros(0, dtype=np.int32))
    flat = np.flatnonzero(labels)  # C order: voxels of one component keep a stable order
    lab = labels.reshape(-1)[flat].astype(np.int64) - 1
    cells = np.empty((len(flat), 3), dtype=np.int32)
    for a, col in enumerate(np.unravel_index(flat, grid.shape)):
        cells[:, a] = col
    counts = np.bincount(lab, minlength=n)
    sums = np.stack([np.bincount(lab, weights=cells[:, a], minlength=n) for a in range(3)], axis=1)
    boxes = ndimage.find_objects(labels)
    lo_idx = np.array([[sl.start for sl in b] for b in boxes])
    hi_idx = np.array([[sl.stop for sl in b] for b in boxes])
    _, first_at = np.unique(lab, return_index=True)
    first = flat[first_at]
    if reachable_space is None:
        reach = np.ones(n, dtype=bool)
    else:
        # A hole lies inside one free component: any of its voxels decides for all of it.
        reach = np.zeros(n + 1, dtype=bool)
        reach[labels[np.asarray(reachable_space, dtype=bool) & (labels > 0)]] = True
        reach = reach[1:]
    holes, rank = make_holes(grid, counts, sums, lo_idx, hi_idx, first, reach)
    return HoleSet(grid, holes, cells, rank[lab].astype(np.int32))


def make_holes(grid: Grid, counts: np.ndarray, sums: np.ndarray, lo_idx: np.ndarray,
               hi_idx: np.ndarray, first: np.ndarray, reach: np.ndarray) -> tuple[list[Hole], np.ndarray]:
    """The :class:`Hole` list of ``n`` components, largest first, and each component's rank
    in it (``(n,) int64``).

    Per component: ``counts (n,)`` voxels, ``sums (n, 3)`` of their cell indices (exact
    integers, float64), cell-index bounding box ``lo_idx`` (inclusive) .. ``hi_idx``
    (exclusive) ``(n, 3)``, ``first (n,)`` the C-order index of its first voxel (the last tie
    break), ``reach (n,) bool``. One arithmetic for the whole-grid and the blocked verifier,
    so their figures agree to the last bit.
    """
    n = len(counts)
    counts = np.asarray(counts, dtype=np.int64)
    centroid = np.asarray(grid.lo) + (np.asarray(sums, dtype=np.float64) / counts[:, None] + 0.5) * grid.spacing
    spacing, lo = grid.spacing, np.asarray(grid.lo)
    bmin = lo + np.asarray(lo_idx) * spacing
    bmax = lo + np.asarray(hi_idx) * spacing
    vol = counts * grid.voxel_volume
    order = sorted(range(n), key=lambda k: (-counts[k], tuple(centroid[k]), int(first[k])))
    rank = np.empty(n, dtype=np.int64)
    rank[order] = np.arange(n)
    holes = [Hole(voxels=int(counts[k]), volume_m3=float(vol[k]),
                  centroid=tuple(float(v) for v in centroid[k]),
                  bbox_min=tuple(float(v) for v in bmin[k]), bbox_max=tuple(float(v) for v in bmax[k]),
                  reachable=bool(reach[k])) for k in order]
    return holes, rank


def split(hs: HoleSet, apart: np.ndarray) -> tuple[HoleSet, HoleSet]:
    """``hs`` cut in two by ``apart (len(hs.cells),) bool``: the holes of the other voxels and
    the components of the voxels set apart (unobservable water), each labelled again under
    26-connectivity, with the figures :func:`make_holes` gives (a piece keeps its hole's
    ``reachable``). Cells stay in ``hs``'s order (C order), so the answer depends on the cells
    alone, not on how the grid was scanned. ``hs`` itself when nothing is set apart."""
    apart = np.asarray(apart, dtype=bool)
    empty = HoleSet(hs.grid, [], np.zeros((0, 3), dtype=np.int32), np.zeros(0, dtype=np.int32))
    if not apart.any():
        return hs, empty
    reach = np.array([h.reachable for h in hs.holes], dtype=bool)
    return (_regroup(hs.grid, hs.cells[~apart], reach[hs.component[~apart]]),
            _regroup(hs.grid, hs.cells[apart], reach[hs.component[apart]]))


def _regroup(grid: Grid, cells: np.ndarray, reach: np.ndarray) -> HoleSet:
    """The 26-connected components of sparse ``cells (n, 3)`` in C order, as a HoleSet;
    ``reach (n,) bool`` per cell (equal within a component)."""
    from scipy import sparse
    from scipy.sparse import csgraph

    n = len(cells)
    if not n:
        return HoleSet(grid, [], np.zeros((0, 3), dtype=np.int32), np.zeros(0, dtype=np.int32))
    nx, ny, nz = grid.shape
    c = cells.astype(np.int64)
    flat = (c[:, 0] * ny + c[:, 1]) * nz + c[:, 2]
    order = np.argsort(flat, kind="stable")
    sflat = flat[order]
    src, dst = [], []
    for off in [(a, b, d) for a in (-1, 0, 1) for b in (-1, 0, 1) for d in (-1, 0, 1)
                if (a, b, d) > (0, 0, 0)]:
        nb = c + np.array(off)
        ok = np.all((nb >= 0) & (nb < np.array(grid.shape)), axis=1)
        key = (nb[:, 0] * ny + nb[:, 1]) * nz + nb[:, 2]
        at = np.clip(np.searchsorted(sflat, key), 0, n - 1)
        hit = ok & (sflat[at] == key)
        src.append(np.flatnonzero(hit))
        dst.append(order[at[hit]])
    src, dst = np.concatenate(src), np.concatenate(dst)
    graph = sparse.coo_matrix((np.ones(len(src), dtype=np.int8), (src, dst)), shape=(n, n))
    k, lab = csgraph.connected_components(graph, directed=False)
    lab = lab.astype(np.int64)
    counts = np.bincount(lab, minlength=k)
    sums = np.stack([np.bincount(lab, weights=c[:, a], minlength=k) for a in range(3)], axis=1)
    lo = np.full((k, 3), np.iinfo(np.int64).max, dtype=np.int64)
    hi = np.full((k, 3), -1, dtype=np.int64)
    for a in range(3):
        np.minimum.at(lo[:, a], lab, c[:, a])
        np.maximum.at(hi[:, a], lab, c[:, a] + 1)
    first = np.full(k, np.iinfo(np.int64).max, dtype=np.int64)
    np.minimum.at(first, lab, flat)
    comp_reach = np.zeros(k, dtype=bool)
    comp_reach[lab] = reach
    holes, rank = make_holes(grid, counts, sums, lo, hi, first, comp_reach)
    return HoleSet(grid, holes, cells.astype(np.int32), rank[lab].astype(np.int32))
