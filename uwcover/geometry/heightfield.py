"""Heightfield seabeds: a scene obstacle's depth grid, and the closed solid under it.

A heightfield seabed *is* the closed solid under its grid: two triangles per cell split along
the diagonal from (i, j) to (i+1, j+1), four walls and a flat floor. ``depth[i, j]`` [m] is the
z of the sea floor at x = origin[0] + i*cell[0], y = origin[1] + j*cell[1]: i runs along x
(east), j along y (north), whatever a file's row order.

The grid files (NumPy arrays, GeoTIFF, netCDF, XYZ) are read by :mod:`uwcover.sites`
(:func:`uwcover.sites.read.read_grid`, whose docstring gives the rules); this module asks it
for a scene obstacle's grid (:func:`seabed_grid`, cached) and closes the grid into a solid
(:func:`heightfield_solid`, :func:`seabed_solid`). :func:`surface_depth`, the triangulated
surface between the nodes, is the grid's own (:mod:`uwcover.sites.grid`) and is importable
from here too.
"""
from __future__ import annotations

import os
from collections import OrderedDict
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from uwcover.scene import model as _model
from uwcover.scene.model import Heightfield, Scene
from uwcover.sites.grid import Grid, surface_depth
from uwcover.sites.read import read_grid

if TYPE_CHECKING:
    import trimesh

__all__ = ["SEABED_FLOOR_MARGIN", "Grid", "heightfield_solid", "load_depth_grid", "seabed_grid",
           "seabed_solid", "surface_depth"]

SEABED_FLOOR_MARGIN = 10.0  # [m] below the deepest of workspace and grid
GRID_CACHE = 8  # grids kept read (validation, meshes and the figure each ask)

_grids: OrderedDict[tuple, Grid] = OrderedDict()


def seabed_grid(obstacle: Heightfield, where: str | Path, key: str) -> Grid:
    """The :class:`Grid` of a heightfield obstacle (read once per file version, then cached;
    its ``depth`` is read-only). Errors name ``where`` (the scene file) and ``key``
    (``obstacles[0]``)."""
    try:
        st = os.stat(obstacle.path)
        stamp: tuple = (st.st_mtime_ns, st.st_size, st.st_ino)
    except OSError:
        stamp = ()  # the reader says what is wrong, with the key
    ck = (obstacle, stamp)
    if ck in _grids:
        _grids.move_to_end(ck)
        return _grids[ck]
    grid = read_grid(obstacle.path, values=obstacle.values, variable=obstacle.variable,
                     crop=obstacle.crop, resample=obstacle.resample,
                     projection=obstacle.projection, crs=obstacle.crs, key=obstacle.key,
                     cell=obstacle.given_cell, origin=obstacle.given_origin,
                     where=where, prefix=key)
    grid.depth.flags.writeable = False  # shared by every caller
    _grids[ck] = grid
    while len(_grids) > GRID_CACHE:
        _grids.popitem(last=False)
    return grid


def load_depth_grid(obstacle: Heightfield, where: str, key: str) -> np.ndarray:
    """The seabed depth grid ``(nx, ny) float`` [m] of a heightfield obstacle (a copy)."""
    return np.array(seabed_grid(obstacle, where, key).depth)


def _raster_frame(obstacle: Heightfield) -> tuple[tuple[float, float], tuple[float, float]]:
    grid = seabed_grid(obstacle, obstacle.path, "")
    return grid.cell, grid.origin


def heightfield_solid(depth: np.ndarray, cell: tuple[float, float], origin: tuple[float, float],
                      floor: float) -> trimesh.Trimesh:
    """Close a seabed grid into a solid: the surface, four walls and a flat floor at z = floor.

    ``depth: (nx, ny) float`` [m], z of the sea floor at (origin + (i, j) * cell). Faces are
    oriented outward (the surface faces -z, toward the sea).
    """
    nx, ny = depth.shape
    xs = origin[0] + cell[0] * np.arange(nx)
    ys = origin[1] + cell[1] * np.arange(ny)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    top = np.column_stack([gx.ravel(), gy.ravel(), depth.ravel()])
    bottom = np.column_stack([gx.ravel(), gy.ravel(), np.full(nx * ny, floor)])
    n = nx * ny
    idx = np.arange(n).reshape(nx, ny)
    a, b = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel()
    c, d = idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    top_faces = np.concatenate([np.column_stack([a, c, b]), np.column_stack([a, d, c])])
    bottom_faces = top_faces[:, ::-1] + n
    # Boundary edges of the surface appear in one face only; each gets a wall quad.
    edges = np.concatenate([top_faces[:, [0, 1]], top_faces[:, [1, 2]], top_faces[:, [2, 0]]])
    code = edges[:, 0] * n + edges[:, 1]
    rev = edges[:, 1] * n + edges[:, 0]
    u, v = edges[~np.isin(code, rev)].T
    walls = np.concatenate([np.column_stack([v, u, u + n]), np.column_stack([v, u + n, v + n])])
    import trimesh

    return trimesh.Trimesh(vertices=np.vstack([top, bottom]),
                           faces=np.vstack([top_faces, bottom_faces, walls]), process=False)


def seabed_solid(obstacle: Heightfield, scene: Scene, key: str) -> trimesh.Trimesh:
    """The closed solid of a heightfield obstacle of ``scene``, its floor
    ``SEABED_FLOOR_MARGIN`` below the deeper of the grid and the workspace."""
    depth = load_depth_grid(obstacle, str(scene.path or "<scene>"), key)
    floor = max(float(depth.max()), scene.workspace.max[2]) + SEABED_FLOOR_MARGIN
    return heightfield_solid(depth, obstacle.cell, obstacle.origin, floor)


# A raster heightfield's cell and origin come from its file: the format layer asks here.
_model.register_raster_frame(_raster_frame)

if __name__ == "__main__":  # the site command it once had: exit 2, as for bad input
    import sys

    print("python -m uwcover.geometry.heightfield is now `uwcover site` (uwcover site --help)",
          file=sys.stderr)
    raise SystemExit(2)
