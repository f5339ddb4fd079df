"""The obstacle geometry a scene defines, as closed triangle meshes.

This is part of the file format: a sphere obstacle *is* the icosphere below (subdivision 4,
vertices on the sphere, so the solid is inscribed: at most 0.2 % of the radius inside it), a
heightfield seabed *is* the closed solid under its grid. Engine and verifier both take the
geometry from here, then build their own queries on it.
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np
import trimesh

from uwcover.scene.errors import InputError
from uwcover.scene.model import Box, Cylinder, Heightfield, MeshFile, Obstacle, Scene, Sphere

SPHERE_SUBDIVISIONS = 4
CYLINDER_SECTIONS = 64
SEABED_FLOOR_MARGIN = 10.0  # [m] below the deepest of workspace and grid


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


@lru_cache(maxsize=16)
def obstacle_meshes(scene: Scene) -> tuple[trimesh.Trimesh, ...]:
    """Every obstacle of ``scene`` as its own closed mesh, in scene order (cached)."""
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
    from uwcover._open3d import o3d

    points = np.asarray(points, dtype=np.float32).reshape(-1, 3)
    inside = np.zeros(len(points), dtype=bool)
    for mesh in obstacle_meshes(scene):
        rs = o3d.t.geometry.RaycastingScene()
        rs.add_triangles(o3d.core.Tensor(np.asarray(mesh.vertices, dtype=np.float32)),
                         o3d.core.Tensor(np.asarray(mesh.faces, dtype=np.uint32)))
        inside |= rs.compute_occupancy(o3d.core.Tensor(points)).numpy().astype(bool)
    return inside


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
    mesh = mesh.copy()
    mesh.apply_scale(obstacle.scale)
    mesh.apply_translation(obstacle.translate)
    return mesh


def load_depth_grid(obstacle: Heightfield, where: str, key: str) -> np.ndarray:
    """The seabed depth grid ``(nx, ny) float`` [m] of a heightfield obstacle."""
    try:
        loaded = np.load(obstacle.path, allow_pickle=False)
    except Exception as err:
        raise InputError(where, f"{key}.file", f"cannot read {obstacle.path.name} as .npy/.npz: {err}") from None
    if isinstance(loaded, np.lib.npyio.NpzFile):
        names = list(loaded.files)
        name = obstacle.key or (names[0] if len(names) == 1 else None)
        if name is None or name not in names:
            raise InputError(where, f"{key}.key", f"name the array to use; {obstacle.path.name} "
                             f"holds {', '.join(names)}")
        grid = loaded[name]
    else:
        grid = loaded
    if grid.ndim != 2 or min(grid.shape) < 2:
        raise InputError(where, f"{key}.file", f"depth grid must be 2-D and at least 2 x 2, got shape {grid.shape}")
    if not np.issubdtype(grid.dtype, np.number) or not np.all(np.isfinite(grid)):
        raise InputError(where, f"{key}.file", "depth grid must hold finite numbers")
    return np.asarray(grid, dtype=float)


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
