"""The obstacle geometry a scene defines, as closed triangle meshes.

This is part of the file format: a sphere obstacle *is* the icosphere below (subdivision 4,
vertices on the sphere, so the solid is inscribed: its faces lie at least 0.9988 r from the
centre, i.e. at most 0.12 % of the radius inside the sphere, and it holds 0.22 % less volume);
a cylinder *is* the inscribed 64-gon prism (0.16 % less volume); a heightfield seabed *is* the
closed solid under its grid, two triangles per cell split along the diagonal from (i, j) to
(i+1, j+1). Engine and verifier both take the geometry from here, then build their own queries
on it. The cached meshes are shared: do not modify them in place.
"""
from __future__ import annotations

import hashlib
from functools import lru_cache

import numpy as np
import trimesh

from uwcover.scene.errors import InputError
from uwcover.scene.model import Box, Cylinder, Heightfield, MeshFile, Obstacle, Scene, Sphere

SPHERE_SUBDIVISIONS = 4
CYLINDER_SECTIONS = 64
SEABED_FLOOR_MARGIN = 10.0  # [m] below the deepest of workspace and grid
OCCUPANCY_RAYS = 3  # odd: a majority vote of ray-parity tests


def obstacle_mesh(obstacle: Obstacle, scene: Scene, key: str = "obstacles") -> trimesh.Trimesh:
    """One obstacle as a closed, outward-oriented triangle mesh [m]."""
    if isinstance(obstacle, Sphere):
        mesh = trimesh.creation.icosphere(subdivisions=SPHERE_SUBDIVISIONS, radius=obstacle.radius)
        mesh.apply_translation(obstacle.center)
        return mesh
    if isinstance(obstacle, Box):
        lo, hi = np.array(obstacle.min), np.array(obstacle.max)
        return trimesh.creation.box(extents=hi - lo,
                                    transform=trimesh.transformations.translation_matrix((lo + hi) / 2))
    if isinstance(obstacle, Cylinder):
        align = trimesh.geometry.align_vectors([0.0, 0.0, 1.0], obstacle.axis)
        align[:3, 3] = obstacle.center
        return trimesh.creation.cylinder(radius=obstacle.radius, height=obstacle.height,
                                         sections=CYLINDER_SECTIONS, transform=align)
    if isinstance(obstacle, MeshFile):
        return _mesh_file(obstacle, scene, key)
    if isinstance(obstacle, Heightfield):
        return _seabed(obstacle, scene, key)
    raise TypeError(f"unknown obstacle {obstacle!r}")


def obstacle_meshes(scene: Scene) -> tuple[trimesh.Trimesh, ...]:
    """Every obstacle of ``scene`` as its own closed mesh, in scene order (cached).

    The cache key includes the bytes of every mesh and grid file, so a file rewritten under the
    same name is read again.
    """
    return _obstacle_meshes(scene, _file_digests(scene))


def _file_digests(scene: Scene) -> tuple[str, ...]:
    digests = []
    for o in scene.obstacles:
        if isinstance(o, (MeshFile, Heightfield)):
            try:
                digests.append(hashlib.sha256(o.path.read_bytes()).hexdigest())
            except OSError:
                digests.append("")  # reported with its key when the mesh is built
    return tuple(digests)


@lru_cache(maxsize=16)
def _obstacle_meshes(scene: Scene, digests: tuple[str, ...]) -> tuple[trimesh.Trimesh, ...]:
    return tuple(obstacle_mesh(o, scene, f"obstacles[{k}]") for k, o in enumerate(scene.obstacles))


def combined_mesh(scene: Scene) -> trimesh.Trimesh:
    """All obstacles in one mesh (for ray casting; overlapping solids are not merged)."""
    meshes = obstacle_meshes(scene)
    if not meshes:
        return trimesh.Trimesh(vertices=np.zeros((0, 3)), faces=np.zeros((0, 3), dtype=np.int64))
    return trimesh.util.concatenate(list(meshes))


def solids_contain(scene: Scene, points: np.ndarray) -> np.ndarray:
    """Whether each point lies inside any obstacle. ``points: (n, 3) float`` -> ``(n,) bool``.

    Occupancy is tested per obstacle, because ray parity on overlapping solids (a rock on the
    seabed) counts the overlap as outside.
    """
    return occupancy(scene, points).any(axis=0)


def occupancy(scene: Scene, points: np.ndarray) -> np.ndarray:
    """Per-obstacle occupancy: ``points: (n, 3) float`` [m] -> ``(len(scene.obstacles), n) bool``.

    Each point takes the majority of three ray-parity tests (rays along about (1, 1, 1)): one
    ray that passes exactly through an edge or a vertex counts the crossing twice, and
    structured queries (voxel centres over a regular seabed grid) make that less unlikely than
    random points would.
    """
    from uwcover._open3d import o3d

    points = np.ascontiguousarray(np.asarray(points, dtype=np.float32).reshape(-1, 3))
    meshes = obstacle_meshes(scene)
    out = np.zeros((len(meshes), len(points)), dtype=bool)
    if len(points) == 0:
        return out
    query = o3d.core.Tensor(points)
    for k, mesh in enumerate(meshes):
        rs = o3d.t.geometry.RaycastingScene()
        rs.add_triangles(o3d.core.Tensor(np.ascontiguousarray(mesh.vertices, dtype=np.float32)),
                         o3d.core.Tensor(np.ascontiguousarray(mesh.faces, dtype=np.uint32)))
        out[k] = rs.compute_occupancy(query, nsamples=OCCUPANCY_RAYS).numpy().astype(bool)
    return out


def _mesh_file(obstacle: MeshFile, scene: Scene, key: str) -> trimesh.Trimesh:
    where = scene.path or "<scene>"
    try:
        mesh = trimesh.load(obstacle.path, force="mesh")
    except Exception as err:  # trimesh raises many types for a file it cannot read
        raise InputError(where, f"{key}.file", f"cannot read {obstacle.path.name} as a mesh: {err}") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise InputError(where, f"{key}.file", f"{obstacle.path.name} holds no triangle mesh")
    if not mesh.is_watertight:
        raise InputError(where, f"{key}.file", f"{obstacle.path.name} is not a closed (watertight) "
                         "mesh: occupancy needs a solid")
    if not mesh.is_winding_consistent:
        raise InputError(where, f"{key}.file", f"{obstacle.path.name} has inconsistently oriented "
                         "faces: its volume is undefined; re-export it with consistent normals")
    mesh = mesh.copy()
    if mesh.volume < 0:  # inside-out file: same solid, faces flipped outward
        mesh.invert()
    if not mesh.volume > 0:
        raise InputError(where, f"{key}.file", f"{obstacle.path.name} encloses no volume")
    mesh.apply_scale(obstacle.scale)
    mesh.apply_translation(obstacle.translate)
    return mesh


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


def _seabed(obstacle: Heightfield, scene: Scene, key: str) -> trimesh.Trimesh:
    depth = load_depth_grid(obstacle, str(scene.path or "<scene>"), key)
    floor = max(float(depth.max()), scene.workspace.max[2]) + SEABED_FLOOR_MARGIN
    return heightfield_solid(depth, obstacle.cell, obstacle.origin, floor)
