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
    same name is read again; a mesh file is also cached on its own (:func:`_processed_mesh`,
    keyed by its bytes and every key that changes the solid: scale, close, pitch, thickness).
    """
    return _obstacle_meshes(scene, _file_digests(scene))


def _file_digests(scene: Scene) -> tuple[str, ...]:
    return tuple(_digest(o.path) for o in scene.obstacles if isinstance(o, (MeshFile, Heightfield)))


def _digest(path) -> str:
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:
        return ""  # reported with its key when the mesh is built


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


#: A zero-thickness sheet: |volume| below this fraction of its bounding box (each side at
#: least 1e-3 of the longest, so a flat sheet has a box too).
ZERO_VOLUME_FRACTION = 1e-6
#: Voxels of the grid ``close = "voxel"`` fills, at most (about 100 MB of work arrays).
MAX_VOXELS = 20_000_000


class _MeshProblem(Exception):
    """What is wrong with a mesh file, and the key of the obstacle it belongs to."""

    def __init__(self, problem: str, field: str = "file"):
        super().__init__(problem)
        self.field = field


def _mesh_file(obstacle: MeshFile, scene: Scene, key: str) -> trimesh.Trimesh:
    where = scene.path or "<scene>"
    try:
        mesh = _processed_mesh(obstacle.path, _digest(obstacle.path), obstacle.scale,
                               obstacle.close, obstacle.pitch, obstacle.thickness)
    except _MeshProblem as err:
        raise InputError(where, f"{key}.{err.field}", str(err)) from None
    mesh = mesh.copy()
    mesh.apply_translation(obstacle.translate)
    return mesh


@lru_cache(maxsize=32)
def _processed_mesh(path, digest: str, scale: float, close: str, pitch: float | None,
                    thickness: float | None) -> trimesh.Trimesh:
    """The file's mesh, scaled and closed by ``close``, before its translation (cached: the key
    is the file's bytes, through ``digest``, and every key that changes the solid)."""
    with np.errstate(invalid="ignore", divide="ignore"):  # trimesh on a zero-volume sheet
        mesh = _close_mesh(path, scale, close, pitch, thickness)
        mesh.volume  # noqa: B018  (computed and cached inside the guard)
    return mesh


def _close_mesh(path, scale: float, close: str, pitch: float | None,
                thickness: float | None) -> trimesh.Trimesh:
    mesh = _read_mesh(path)
    mesh.apply_scale(scale)
    name = path.name
    if close == "hull":
        return _hull(mesh, name)
    if close == "voxel":
        return _voxel_solid(mesh, float(pitch), name)
    if close == "surface":
        return _shell(mesh, float(thickness), name)
    if not mesh.is_watertight:
        raise _MeshProblem(f"{name} is not a closed (watertight) mesh: occupancy needs a solid; "
                           f"{_TRY_CLOSE}")
    if not mesh.is_winding_consistent:
        raise _MeshProblem(f"{name} has inconsistently oriented faces: its volume is undefined; "
                           'export it with consistent normals, or set close = "voxel" (with '
                           'pitch) or "hull"')
    if mesh.volume < 0:  # inside-out file: same solid, faces flipped outward
        mesh.invert()
    if _zero_volume(mesh):
        raise _MeshProblem(f"{name} encloses no volume ({mesh.volume:.3g} m^3 in a bounding box "
                           f"of {' x '.join(f'{e:.3g}' for e in mesh.extents)} m): a zero-thickness "
                           'sheet; set close = "surface" with a thickness [m] to keep it as a shell')
    return mesh


_TRY_CLOSE = ('set close = "surface" with a thickness [m] to keep an open sheet or hull as a '
              'shell, close = "voxel" with a pitch [m] to fill it, or close = "hull"')


def _read_mesh(path) -> trimesh.Trimesh:
    """Every triangle of the file as one mesh, vertices merged (COLLADA stores one vertex per
    face corner) and nothing else kept (no texture or normals that would keep them apart);
    COLLADA in metres from its ``<unit meter=...>``."""
    import trimesh

    name = path.name
    unit = 1.0
    if path.suffix.lower() == ".dae":
        try:
            import collada  # noqa: F401  (trimesh reads COLLADA through it)
        except ImportError:
            raise _MeshProblem(f"reading COLLADA ({name}) needs pycollada, in the site extra: "
                               "pip install 'uwcover[site]'") from None
        unit = _collada_unit(path)
    try:
        loaded = trimesh.load(path, force="mesh")
    except Exception as err:  # trimesh raises many types for a file it cannot read
        raise _MeshProblem(f"cannot read {name} as a mesh: {err}") from None
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise _MeshProblem(f"{name} holds no triangle mesh")
    mesh = trimesh.Trimesh(np.array(loaded.vertices, dtype=float) * unit,
                           np.array(loaded.faces), process=False)
    mesh.merge_vertices()
    return mesh


def _collada_unit(path) -> float:
    """Metres per unit of a COLLADA file (``<asset><unit meter="0.01"/>``; 1 without one)."""
    import xml.etree.ElementTree as ET

    try:
        for _, el in ET.iterparse(path, events=("end",)):
            tag = el.tag.rsplit("}", 1)[-1]
            if tag == "unit" and "meter" in el.attrib:
                meter = float(el.attrib["meter"])
                if not (np.isfinite(meter) and meter > 0):
                    raise _MeshProblem(f'{path.name}: <unit meter="{el.attrib["meter"]}"> must be '
                                       "a positive number")
                return meter
            if tag == "asset":
                break
    except (ET.ParseError, ValueError) as err:
        raise _MeshProblem(f"cannot read {path.name} as COLLADA: {err}") from None
    return 1.0


def _zero_volume(mesh: trimesh.Trimesh) -> bool:
    ext = np.asarray(mesh.extents, dtype=float)
    box = float(np.prod(np.maximum(ext, 1e-3 * ext.max())))
    return not abs(mesh.volume) > ZERO_VOLUME_FRACTION * box


def _checked_solid(mesh: trimesh.Trimesh, name: str, how: str) -> trimesh.Trimesh:
    if mesh.volume < 0:
        mesh.invert()
    if not (mesh.is_watertight and mesh.is_winding_consistent) or _zero_volume(mesh):
        raise _MeshProblem(f"{name}: {how} gave no closed solid; try another close mode")
    return mesh


def _hull(mesh: trimesh.Trimesh, name: str) -> trimesh.Trimesh:
    try:
        hull = mesh.convex_hull
    except Exception as err:  # qhull: flat or degenerate point sets
        raise _MeshProblem(f"{name}: no convex hull ({err}); it is flat: try close = "
                           '"surface" with a thickness') from None
    return _checked_solid(hull, name, "its convex hull")


# --------------------------------------------------------------------------- close = "voxel"


def _voxel_solid(mesh: trimesh.Trimesh, pitch: float, name: str) -> trimesh.Trimesh:
    """The voxels the surface passes through at ``pitch`` [m], enclosed cells filled, as the
    closed boundary of their union (voxel boxes, made well-composed so every edge has two
    faces)."""
    cells = np.prod(np.ceil(mesh.extents / pitch) + 1)
    if cells > MAX_VOXELS:
        raise _MeshProblem(f"{name} spans {cells:,.0f} voxels at pitch {pitch:g} m; the limit is "
                           f"{MAX_VOXELS:,}: raise the pitch", "pitch")
    grid = mesh.voxelized(pitch).fill()
    filled = np.asarray(grid.matrix, dtype=bool)
    if not filled.any():
        raise _MeshProblem(f"{name}: no voxel at pitch {pitch:g} m", "pitch")
    # Voxel (0, 0, 0) is centred at the grid's translation; its low corner is half a pitch off.
    corner = np.asarray(grid.transform)[:3, 3] - pitch / 2
    return _checked_solid(voxel_surface(filled, corner, pitch), name, "voxelizing")


def _bad_blocks_table() -> np.ndarray:
    """For each of the 256 fillings of a 2 x 2 x 2 block (bit dx + 2 dy + 4 dz): whether its
    filled or its empty cells fall apart (face neighbours only), which makes the boundary
    non-manifold at the block's centre edge or vertex."""
    cells = [(dx, dy, dz) for dz in (0, 1) for dy in (0, 1) for dx in (0, 1)]

    def connected(members):
        if not members:
            return True
        seen, todo = {members[0]}, [members[0]]
        while todo:
            c = todo.pop()
            for m in members:
                if m not in seen and sum(abs(a - b) for a, b in zip(c, m)) == 1:
                    seen.add(m)
                    todo.append(m)
        return len(seen) == len(members)

    table = np.zeros(256, dtype=bool)
    for p in range(256):
        full = [c for b, c in enumerate(cells) if p >> b & 1]
        empty = [c for b, c in enumerate(cells) if not p >> b & 1]
        table[p] = not (connected(full) and connected(empty))
    return table


_BAD_BLOCKS = None


def voxel_surface(filled: np.ndarray, corner, pitch: float) -> trimesh.Trimesh:
    """The closed, outward boundary of the union of the ``filled`` voxels (cell (i, j, k)
    spans ``corner + pitch * [i, i+1] x ...``). Blocks whose boundary would be non-manifold
    (two cells touching along an edge or at a vertex only) are filled first, so the mesh is
    watertight: the solid grows by those cells, never shrinks."""
    import trimesh

    global _BAD_BLOCKS
    if _BAD_BLOCKS is None:
        _BAD_BLOCKS = _bad_blocks_table()
    occ = np.pad(np.asarray(filled, dtype=bool), 2)
    shift = np.array([2, 2, 2])
    while True:
        n = np.array(occ.shape) - 1
        pattern = np.zeros(tuple(n), dtype=np.uint8)
        for b in range(8):
            dx, dy, dz = b & 1, b >> 1 & 1, b >> 2 & 1
            pattern |= occ[dx:dx + n[0], dy:dy + n[1], dz:dz + n[2]].astype(np.uint8) << b
        bad = _BAD_BLOCKS[pattern]
        if not bad.any():
            break
        for b in range(8):
            dx, dy, dz = b & 1, b >> 1 & 1, b >> 2 & 1
            occ[dx:dx + n[0], dy:dy + n[1], dz:dz + n[2]] |= bad
        if occ[[0, -1]].any() or occ[:, [0, -1]].any() or occ[:, :, [0, -1]].any():
            occ = np.pad(occ, 1)
            shift += 1
    quads = []
    for a in range(3):
        b, c = (a + 1) % 3, (a + 2) % 3
        diff = occ.astype(np.int8)
        lo = np.take(diff, range(occ.shape[a] - 1), axis=a)
        hi = np.take(diff, range(1, occ.shape[a]), axis=a)
        for sign, where in ((1, (lo == 1) & (hi == 0)), (-1, (lo == 0) & (hi == 1))):
            idx = np.argwhere(where)
            if not len(idx):
                continue
            base = idx.copy()
            base[:, a] += 1  # the face lies on the plane between the two cells
            eb, ec = np.eye(3, dtype=np.int64)[b], np.eye(3, dtype=np.int64)[c]
            ring = [base, base + eb, base + eb + ec, base + ec]  # counterclockwise about +a
            if sign < 0:
                ring = ring[::-1]
            quads.append(np.stack(ring, axis=1))
    quads = np.concatenate(quads)  # (m, 4, 3) integer corners
    corners, inverse = np.unique(quads.reshape(-1, 3), axis=0, return_inverse=True)
    q = inverse.reshape(-1, 4)
    faces = np.vstack([q[:, [0, 1, 2]], q[:, [0, 2, 3]]])
    vertices = (corners - shift) * pitch + np.asarray(corner, dtype=float)
    return trimesh.Trimesh(vertices, faces, process=False)


# --------------------------------------------------------------------------- close = "surface"


def _shell(mesh: trimesh.Trimesh, thickness: float, name: str) -> trimesh.Trimesh:
    """An open sheet (or a closed surface) as a solid shell ``thickness`` [m] thick: the surface
    offset by half the thickness along its vertex normals both ways, the two copies stitched
    along the open rims. A double-sided sheet is taken single-sided first."""
    import trimesh

    faces = np.asarray(mesh.faces)
    _, first = np.unique(np.sort(faces, axis=1), axis=0, return_index=True)
    faces = faces[np.sort(first)]  # each triangle once, whichever side came first
    v = np.asarray(mesh.vertices, dtype=float)
    tri = v[faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    keep = np.linalg.norm(cross, axis=1) > 1e-12 * max(float(np.ptp(v, axis=0).max()), 1.0) ** 2
    faces, cross = faces[keep], cross[keep]
    if not len(faces):
        raise _MeshProblem(f"{name} holds no triangle with an area")
    directed = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    undirected, uses = np.unique(np.sort(directed, axis=1), axis=0, return_counts=True)
    if uses.max() > 2:
        raise _MeshProblem(f"{name} has edges shared by more than two faces: no shell can be "
                           'offset from it; try close = "voxel" with a pitch')
    _, same_way = np.unique(directed, axis=0, return_counts=True)
    if same_way.max() > 1:
        raise _MeshProblem(f"{name} has inconsistently oriented faces: no shell can be offset "
                           'from it; export it with consistent normals or try close = "voxel"')
    normals = np.zeros_like(v)
    for k in range(3):
        np.add.at(normals, faces[:, k], cross)  # area-weighted face normals
    length = np.linalg.norm(normals, axis=1)
    used = np.unique(faces)
    if not (length[used] > 0).all():
        raise _MeshProblem(f"{name}: a vertex has no normal (its faces cancel): no shell can be "
                           'offset from it; try close = "voxel"')
    normals[used] /= length[used, None]
    half = thickness / 2
    nv = len(v)
    vertices = np.vstack([v + half * normals, v - half * normals])
    # Rim: directed edges whose reverse is in no face. Face (a, b, c) runs a -> b on the top
    # copy and b' -> a' on the bottom copy (reversed); the side quad runs b -> a -> a' -> b'.
    reverse = {tuple(e) for e in directed}
    rim = np.array([e for e in directed if (e[1], e[0]) not in reverse], dtype=np.int64).reshape(-1, 2)
    a, b = rim[:, 0], rim[:, 1]
    sides = np.vstack([np.column_stack([b, a, a + nv]), np.column_stack([b, a + nv, b + nv])])
    shell = trimesh.Trimesh(vertices, np.vstack([faces, faces[:, ::-1] + nv, sides]), process=False)
    shell.remove_unreferenced_vertices()
    return _checked_solid(shell, name, f"a shell {thickness:g} m thick")
