"""Heightfield seabeds: reading a depth grid, the triangulated surface and the closed solid.

A heightfield seabed *is* the closed solid under its grid: two triangles per cell split along
the diagonal from (i, j) to (i+1, j+1), four walls and a flat floor. ``depth[i, j]`` [m] is the
z of the sea floor at x = origin[0] + i*cell[0], y = origin[1] + j*cell[1].
"""
from __future__ import annotations

import numpy as np
import trimesh

from uwcover.errors import InputError
from uwcover.scene.model import Heightfield, Scene

SEABED_FLOOR_MARGIN = 10.0  # [m] below the deepest of workspace and grid


def load_depth_grid(obstacle: Heightfield, where: str, key: str) -> np.ndarray:
    """The seabed depth grid ``(nx, ny) float`` [m] of a heightfield obstacle."""
    fname = obstacle.path.name
    try:
        with open(obstacle.path, "rb") as fh:
            loaded = np.load(fh, allow_pickle=False)
            if isinstance(loaded, np.lib.npyio.NpzFile):
                with loaded:
                    names = list(loaded.files)
                    if not names:
                        raise InputError(where, f"{key}.file", f"{fname} holds no arrays")
                    if obstacle.key is not None:
                        if obstacle.key not in names:
                            raise InputError(where, f"{key}.key", f"{fname} holds no array named "
                                             f"{obstacle.key!r}; it holds {', '.join(names)}")
                        name = obstacle.key
                    elif len(names) == 1:
                        name = names[0]
                    else:
                        raise InputError(where, f"{key}.key", f"missing: {fname} holds "
                                         f"{', '.join(names)}; name the depth grid with key")
                    grid = loaded[name]
            else:
                if obstacle.key is not None:
                    raise InputError(where, f"{key}.key", f"{fname} is a single .npy array, not "
                                     "a .npz archive with named arrays")
                grid = loaded
    except InputError:
        raise
    except ValueError as err:
        if "pickle" in str(err):  # NumPy's words for "no valid .npy header" and object arrays
            problem = "is not a NumPy .npy/.npz array of numbers"
        else:
            problem = f"cannot be read as .npy/.npz: {err}"
        raise InputError(where, f"{key}.file", f"{fname} {problem}") from None
    except Exception as err:  # zip and format errors come in many types
        raise InputError(where, f"{key}.file", f"cannot read {fname} as .npy/.npz: {err}") from None
    if not isinstance(grid, np.ndarray):
        raise InputError(where, f"{key}.file", f"{fname} holds no array")
    if grid.dtype.kind not in "iuf":  # complex, bool, strings, records are no depths
        raise InputError(where, f"{key}.file", f"depth grid must hold real numbers, got dtype {grid.dtype}")
    if grid.ndim != 2 or min(grid.shape) < 2:
        raise InputError(where, f"{key}.file", f"depth grid must be 2-D and at least 2 x 2, "
                         f"got shape {grid.shape}")
    grid = np.asarray(grid, dtype=float)
    bad = np.argwhere(~np.isfinite(grid))
    if len(bad):
        i, j = bad[0]
        raise InputError(where, f"{key}.file", f"depth grid must hold finite numbers; "
                         f"[{i}, {j}] is {grid[i, j]} ({len(bad)} such cells)")
    return grid


def surface_depth(depth: np.ndarray, cell: tuple[float, float], origin: tuple[float, float],
                  xy: np.ndarray) -> np.ndarray:
    """Depth z [m] of the triangulated seabed surface at ``xy: (n, 2) float`` [m] -> ``(n,)``.

    Exactly the surface of :func:`heightfield_solid` (cells split along the diagonal from
    (i, j) to (i+1, j+1)); NaN outside the grid.
    """
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    nx, ny = depth.shape
    u = (xy[:, 0] - origin[0]) / cell[0]
    v = (xy[:, 1] - origin[1]) / cell[1]
    out = np.full(len(xy), np.nan)
    ok = (u >= 0) & (u <= nx - 1) & (v >= 0) & (v <= ny - 1)
    u, v = u[ok], v[ok]
    i = np.minimum(np.floor(u).astype(int), nx - 2)
    j = np.minimum(np.floor(v).astype(int), ny - 2)
    fu, fv = u - i, v - j
    za, zb = depth[i, j], depth[i + 1, j]
    zc, zd = depth[i + 1, j + 1], depth[i, j + 1]
    lower = fu >= fv  # triangle (a, b, c) below the diagonal, else (a, c, d)
    out[ok] = np.where(lower, za + fu * (zb - za) + fv * (zc - zb),
                       za + fv * (zd - za) + fu * (zc - zd))
    return out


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
    return trimesh.Trimesh(vertices=np.vstack([top, bottom]),
                           faces=np.vstack([top_faces, bottom_faces, walls]), process=False)


def seabed_solid(obstacle: Heightfield, scene: Scene, key: str) -> trimesh.Trimesh:
    """The closed solid of a heightfield obstacle of ``scene``, its floor
    ``SEABED_FLOOR_MARGIN`` below the deeper of the grid and the workspace."""
    depth = load_depth_grid(obstacle, str(scene.path or "<scene>"), key)
    floor = max(float(depth.max()), scene.workspace.max[2]) + SEABED_FLOOR_MARGIN
    return heightfield_solid(depth, obstacle.cell, obstacle.origin, floor)
