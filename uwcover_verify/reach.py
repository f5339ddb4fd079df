"""Free space a robot dropped by a ship can reach: flood fill from the drop points.

A pocket of free water no path from any ship enters (a cavity sealed by rock) cannot be
covered by Algorithm 1, whose robots travel from the ships; its holes are reported apart.
:func:`reachable_space` floods the whole grid at once; :mod:`verify.blocks` does the same
slab by slab.
"""
from __future__ import annotations

import numpy as np

from uwcover_verify.grid import Grid
from uwcover_verify.holes import label


def seed_cells(grid: Grid, free: np.ndarray, points: np.ndarray) -> np.ndarray:
    """The free voxel standing for each point: ``points (m, 3)`` [m] -> ``(m, 3) int64``.

    The voxel holding the point when its centre is free, else the free voxel of the 3 x 3 x 3
    around it whose centre is nearest the point (a drop point just above a rock, a robot
    beside one). Rows of ``-1`` when none of them is free. ``free``: ``grid.shape`` bool.
    """
    return _seeds(grid, lambda p, cells: free[cells[:, 0], cells[:, 1], cells[:, 2]], points)


def seed_cells_near(grid: Grid, obstacles, points: np.ndarray) -> np.ndarray:
    """:func:`seed_cells` without a free-space array: the free space around each point is
    built on a window of the 3 x 3 columns about it (whole columns, so each voxel gets the
    answer :meth:`verify.geometry.Obstacles.solid_grid` gives on the whole grid)."""
    nx, ny, _ = grid.shape

    def free_of(cell: np.ndarray, cells: np.ndarray) -> np.ndarray:
        i, j = int(cell[0]), int(cell[1])
        win = grid.window(max(0, i - 1), min(nx, i + 2), max(0, j - 1), min(ny, j + 2))
        free = ~obstacles.solid_grid(win)
        c = cells - win.offset
        return free[c[:, 0], c[:, 1], c[:, 2]]

    return _seeds(grid, None, points, free_of)


def _seeds(grid: Grid, is_free, points: np.ndarray, free_of=None) -> np.ndarray:
    """The rule of :func:`seed_cells`. ``is_free(point_index, cells (q, 3)) -> (q,) bool``;
    or ``free_of(cell, cells)``, asked once per point about the cells around ``cell``."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    base = grid.cell_of(points)
    out = np.full((len(points), 3), -1, dtype=np.int64)
    offsets = np.array([(a, b, c) for a in (-1, 0, 1) for b in (-1, 0, 1) for c in (-1, 0, 1)])
    shape = np.asarray(grid.shape)
    for m, (p, cell) in enumerate(zip(points, base)):
        near = cell + offsets
        near = near[np.all((near >= 0) & (near < shape), axis=1)]
        ok = free_of(cell, near) if free_of is not None else is_free(m, near)
        if ok[np.flatnonzero(np.all(near == cell, axis=1))[0]]:
            out[m] = cell
            continue
        near = near[ok]
        if len(near):
            d = np.linalg.norm(grid.centres(near) - p, axis=1)
            out[m] = near[np.lexsort((near[:, 2], near[:, 1], near[:, 0], d))[0]]
    return out


def reachable_space(grid: Grid, free: np.ndarray, seeds: np.ndarray) -> np.ndarray:
    """Free voxels 26-connected to a seed voxel: ``grid.shape`` bool.

    ``seeds: (m, 3) int`` voxel indices (rows of -1 are ignored).
    """
    seeds = np.asarray(seeds, dtype=np.int64).reshape(-1, 3)
    seeds = seeds[np.all(seeds >= 0, axis=1)]
    labels, n = label(free)
    lut = np.zeros(n + 1, dtype=bool)
    lut[labels[seeds[:, 0], seeds[:, 1], seeds[:, 2]]] = True
    lut[0] = False
    return lut[labels]
