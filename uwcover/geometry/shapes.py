"""The obstacle geometry a scene defines, as closed triangle meshes.

This is part of the file format: a sphere obstacle *is* the icosphere below (subdivision 4,
vertices on the sphere, so the solid is inscribed: its faces lie at least 0.9988 r from the
centre, i.e. at most 0.12 % of the radius inside the sphere, and it holds 0.22 % less volume);
a cylinder *is* the inscribed 64-gon prism (0.16 % less volume); a heightfield seabed *is* the
closed solid under its grid (:mod:`uwcover.geometry.heightfield`). Engine and verifier both take
the geometry from here, then build their own queries on it (the engine in
:mod:`uwcover.geometry.world`, the verifier in ``verify.geometry``). The cached meshes are
shared: do not modify them in place.
"""
from __future__ import annotations

import hashlib
from functools import lru_cache

from typing import TYPE_CHECKING

import numpy as np

from uwcover.errors import InputError
from uwcover.geometry.heightfield import seabed_solid
from uwcover.scene.model import Box, Cylinder, Heightfield, MeshFile, Obstacle, Scene, Sphere

if TYPE_CHECKING:
    import trimesh

SPHERE_SUBDIVISIONS = 4
CYLINDER_SECTIONS = 64


def obstacle_mesh(obstacle: Obstacle, scene: Scene, key: str = "obstacles") -> trimesh.Trimesh:
    """One obstacle as a closed, outward-oriented triangle mesh [m]."""
    import trimesh  # about a second: only scenes with obstacles pay for it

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
        return seabed_solid(obstacle, scene, key)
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
    import trimesh

    meshes = obstacle_meshes(scene)
    if not meshes:
        return trimesh.Trimesh(vertices=np.zeros((0, 3)), faces=np.zeros((0, 3), dtype=np.int64))
    return trimesh.util.concatenate(list(meshes))


def _mesh_file(obstacle: MeshFile, scene: Scene, key: str) -> trimesh.Trimesh:
    import trimesh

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
