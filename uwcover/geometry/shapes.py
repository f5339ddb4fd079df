"""The obstacle geometry a scene defines, as closed triangle meshes.

This is part of the file format: a sphere obstacle *is* the icosphere below (subdivision 4,
vertices on the sphere, so the solid is inscribed: its faces lie at least 0.9988 r from the
centre, i.e. at most 0.12 % of the radius inside the sphere, and it holds 0.22 % less volume);
a cylinder *is* the inscribed 64-gon prism (0.16 % less volume); a heightfield seabed *is* the
closed solid under its grid (:mod:`uwcover.geometry.heightfield`), and so is a terrain sheet
(a mesh with ``close = "below"``) under its top surface sampled at ``pitch``. A mesh file is
placed by its up axis, ``scale`` and ``rotate`` before it is closed, and translated last
(:func:`placement_matrix`; scenes/README.md, "Placing a mesh"). Engine and verifier both take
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
from uwcover.geometry.heightfield import heightfield_solid, seabed_solid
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
        if obstacle.close == "below":
            return _below_solid(obstacle, scene)
        mesh = _processed_mesh(obstacle.path, _digest(obstacle.path), obstacle.scale,
                               obstacle.close, obstacle.pitch, obstacle.thickness,
                               obstacle.up_axis, obstacle.rotate)
    except _MeshProblem as err:
        raise InputError(where, f"{key}.{err.field}", str(err)) from None
    mesh = mesh.copy()
    mesh.apply_translation(obstacle.translate)
    return mesh


@lru_cache(maxsize=32)
def _processed_mesh(path, digest: str, scale, close: str, pitch: float | None,
                    thickness: float | None, up_axis: str | None = None,
                    rotate=(0.0, 0.0, 0.0)) -> trimesh.Trimesh:
    """The file's mesh, placed (up axis, scale, rotation) and closed by ``close``, before its
    translation (cached: the key is the file's bytes, through ``digest``, and every key that
    changes the solid)."""
    with np.errstate(invalid="ignore", divide="ignore"):  # trimesh on a zero-volume sheet
        mesh = _close_mesh(path, scale, close, pitch, thickness, up_axis, rotate)
        mesh.volume  # noqa: B018  (computed and cached inside the guard)
    return mesh


def _close_mesh(path, scale, close: str, pitch: float | None, thickness: float | None,
                up_axis: str | None = None, rotate=(0.0, 0.0, 0.0)) -> trimesh.Trimesh:
    mesh = _placed_mesh(path, scale, up_axis, rotate)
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
              'shell, close = "voxel" with a pitch [m] to fill it, close = "below" with a pitch '
              '[m] for a terrain sheet (solid under it), or close = "hull"')


# --------------------------------------------------------------------------- placement

#: How a file's coordinates (x, y, z) become the scene's, for each ``up_axis``: the file's up
#: axis becomes the scene's -z (up, toward the sea surface). The scene's x, y, z are east,
#: north and down (a left-handed frame), so a right-handed Z-up frame (east, north, up: Gazebo,
#: Blender, COLLADA Z_UP) maps by negating z alone: x and y stay east and north, and the solid
#: is the same solid, not its mirror image. Y_UP and X_UP are first turned to Z-up as the
#: COLLADA specification's table of right/up/in axes says (Y_UP: (x, y, z) -> (x, -z, y), a
#: +90 degree turn about x, as Gazebo and Blender do; X_UP: (x, y, z) -> (-y, -z, x)).
#: ``Z_DOWN``: the file is in the scene's frame already.
UP_AXIS_MATRICES = {
    "Z_DOWN": np.eye(3),
    "Z_UP": np.diag([1.0, 1.0, -1.0]),
    "Y_UP": np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, -1.0, 0.0]]),
    "X_UP": np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [-1.0, 0.0, 0.0]]),
}
#: A COLLADA file without ``<up_axis>`` is Y-up (the COLLADA specification's default).
COLLADA_DEFAULT_UP = "Y_UP"


def _cos_sin(degrees: float) -> tuple[float, float]:
    """cos and sin of an angle [deg], exact at multiples of 90 degrees."""
    quarter, rest = divmod(float(degrees), 90.0)
    if rest == 0.0:
        return ((1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0))[int(quarter) % 4]
    rad = np.radians(degrees)
    return float(np.cos(rad)), float(np.sin(rad))


def rotation_matrix(rotate) -> np.ndarray:
    """The 3 x 3 matrix of ``rotate = (rx, ry, rz)`` [deg]: about the scene's x axis by rx,
    then about the (fixed) y axis by ry, then about the z axis by rz (``Rz @ Ry @ Rx``, acting
    on column vectors; positive angles turn y toward z, z toward x, x toward y)."""
    (cx, sx), (cy, sy), (cz, sz) = (_cos_sin(a) for a in rotate)
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cx, -sx], [0.0, sx, cx]])
    ry = np.array([[cy, 0.0, sy], [0.0, 1.0, 0.0], [-sy, 0.0, cy]])
    rz = np.array([[cz, -sz, 0.0], [sz, cz, 0.0], [0.0, 0.0, 1.0]])
    return rz @ ry @ rx


def placement_matrix(up_axis: str, scale, rotate) -> np.ndarray:
    """The 3 x 3 linear map from a file's coordinates to the scene's before ``translate``:
    the up-axis map, then ``scale`` (one factor or one per scene axis), then ``rotate``."""
    factors = np.broadcast_to(np.asarray(scale, dtype=float), (3,))
    return rotation_matrix(rotate) @ np.diag(factors) @ UP_AXIS_MATRICES[up_axis]


def _placed_mesh(path, scale, up_axis: str | None, rotate) -> trimesh.Trimesh:
    """The file's mesh in scene metres and axes, before ``translate``: read (COLLADA units
    applied), its up axis mapped to the scene's -z, scaled, rotated. A map that mirrors
    coordinates (every up-axis map but ``Z_DOWN``; a negative determinant) reverses the
    faces' winding, so outward faces stay outward."""
    import trimesh

    mesh, file_up = _read_mesh(path)
    up = up_axis or file_up
    if up not in UP_AXIS_MATRICES:
        raise _MeshProblem(f"{path.name}: <up_axis>{up[:20]}</up_axis> is not X_UP, Y_UP or "
                           "Z_UP; set up_axis in the scene", "up_axis")
    matrix = placement_matrix(up, scale, rotate)
    faces = np.asarray(mesh.faces)
    if np.linalg.det(matrix) < 0:
        faces = faces[:, ::-1]
    vertices = np.asarray(mesh.vertices, dtype=float) @ matrix.T
    return trimesh.Trimesh(vertices, np.ascontiguousarray(faces), process=False)


def _read_mesh(path) -> tuple[trimesh.Trimesh, str]:
    """Every triangle of the file as one mesh, vertices merged (COLLADA stores one vertex per
    face corner) and nothing else kept (no texture or normals that would keep them apart);
    COLLADA in metres from its ``<unit meter=...>``. Also the file's up axis: a COLLADA file's
    ``<up_axis>`` (Y_UP without one), ``Z_DOWN`` (the scene's frame) for every other format."""
    import trimesh

    name = path.name
    unit, up = 1.0, "Z_DOWN"
    if path.suffix.lower() == ".dae":
        try:
            import collada  # noqa: F401  (trimesh reads COLLADA through it)
        except ImportError:
            raise _MeshProblem(f"reading COLLADA ({name}) needs pycollada, in the site extra: "
                               "pip install 'uwcover[site]'") from None
        unit, up = _collada_asset(path)
    try:
        loaded = trimesh.load(path, force="mesh")
    except Exception as err:  # trimesh raises many types for a file it cannot read
        raise _MeshProblem(f"cannot read {name} as a mesh: {err}") from None
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise _MeshProblem(f"{name} holds no triangle mesh")
    mesh = trimesh.Trimesh(np.array(loaded.vertices, dtype=float) * unit,
                           np.array(loaded.faces), process=False)
    mesh.merge_vertices()
    return mesh, up


def _collada_unit(path) -> float:
    """Metres per unit of a COLLADA file (``<asset><unit meter="0.01"/>``; 1 without one)."""
    return _collada_asset(path)[0]


def _collada_asset(path) -> tuple[float, str]:
    """A COLLADA file's metres per unit (``<asset><unit meter="0.01"/>``; 1 without one) and
    its up axis (``<asset><up_axis>``, as written; Y_UP without one). trimesh (through
    pycollada) applies neither: it keeps the file's numbers and node transforms as they are."""
    import xml.etree.ElementTree as ET

    meter, up = 1.0, COLLADA_DEFAULT_UP
    try:
        for _, el in ET.iterparse(path, events=("end",)):
            tag = el.tag.rsplit("}", 1)[-1]
            if tag == "unit" and "meter" in el.attrib:
                meter = float(el.attrib["meter"])
                if not (np.isfinite(meter) and meter > 0):
                    raise _MeshProblem(f'{path.name}: <unit meter="{el.attrib["meter"]}"> must be '
                                       "a positive number")
            if tag == "up_axis":
                up = (el.text or "").strip()  # checked where it is used (the scene may override)
            if tag == "asset":
                break
    except (ET.ParseError, ValueError) as err:
        raise _MeshProblem(f"cannot read {path.name} as COLLADA: {err}") from None
    return meter, up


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


# --------------------------------------------------------------------------- close = "below"

#: The solid under a terrain sheet reaches this far [m] below the deeper of the sheet and the
#: workspace floor, as a raster seabed's does.
SHEET_FLOOR_MARGIN = 10.0
#: Columns (grid nodes) ``close = "below"`` samples, at most.
MAX_SHEET_COLUMNS = 4_000_000
#: Rays at the sheet's outer nodes are cast this fraction of a cell inside its bounding box (a
#: ray exactly on a rim edge may miss both triangles); a ray that misses is cast again this
#: far off in x and y (a ray exactly through a vertex or an edge may miss every triangle).
RAY_INSET = 1e-3


class _Sheet:
    """A terrain sheet sampled into columns: ``top[i, j]`` [m] is the z of the shallowest hit
    of a vertical ray at x = origin[0] + i * cell[0], y = origin[1] + j * cell[1] (NaN: no
    hit); ``outside``: the missed columns joined to the grid's edge through missed columns
    (beyond the sheet's outline); ``holes``: the other missed columns (inside it). In the
    mesh's frame before ``translate``."""

    def __init__(self, top, origin, cell, outside, holes):
        self.top, self.origin, self.cell = top, origin, cell
        self.outside, self.holes = outside, holes


def _below_solid(obstacle: MeshFile, scene: Scene) -> trimesh.Trimesh:
    """A terrain sheet as a seabed: its top surface, sampled at ``pitch``, closed into the solid
    a raster seabed is (:func:`~uwcover.geometry.heightfield.heightfield_solid`) with its floor
    :data:`SHEET_FLOOR_MARGIN` below the deeper of the sheet and the workspace floor. Columns
    beyond the sheet's outline are water down to below the workspace floor (their nodes sit
    halfway between the workspace floor and the solid's floor, so the surface falls there
    within one cell of the outline); holes inside it are refused, or filled from their
    neighbours with ``fill_holes``."""
    sheet = _sheet_columns(obstacle.path, _digest(obstacle.path), obstacle.scale,
                           obstacle.up_axis, obstacle.rotate, float(obstacle.pitch))
    tx, ty, tz = (float(t) for t in obstacle.translate)
    origin = (sheet.origin[0] + tx, sheet.origin[1] + ty)
    top = sheet.top + tz
    if sheet.holes.any():
        if not obstacle.fill_holes:
            raise _MeshProblem(_holes_message(obstacle, sheet, origin), "close")
        top = fill_from_neighbours(top, sheet.holes)
    deepest = max(float(np.nanmax(top)), float(scene.workspace.max[2]))
    top[sheet.outside] = deepest + SHEET_FLOOR_MARGIN / 2
    return heightfield_solid(top, sheet.cell, origin, deepest + SHEET_FLOOR_MARGIN)


def _holes_message(obstacle: MeshFile, sheet: _Sheet, origin) -> str:
    from scipy import ndimage

    _, count = ndimage.label(sheet.holes)
    ij = np.argwhere(sheet.holes)
    lo = np.asarray(origin) + ij.min(axis=0) * sheet.cell
    hi = np.asarray(origin) + ij.max(axis=0) * sheet.cell
    n = len(ij)
    return (f"{obstacle.path.name} has {count} hole{'s' * (count > 1)} inside its outline: "
            f"{n:,} column{'s' * (n > 1)} of the {obstacle.pitch:g} m grid that no vertical ray "
            f"meets, x {lo[0]:.6g} to {hi[0]:.6g} m, y {lo[1]:.6g} to {hi[1]:.6g} m; mend the "
            "sheet, or set fill_holes = true to fill them from their neighbours")


@lru_cache(maxsize=16)
def _sheet_columns(path, digest: str, scale, up_axis: str | None, rotate,
                   pitch: float) -> _Sheet:
    """The placed sheet (before ``translate``) sampled at ``pitch`` [m] (cached like
    :func:`_processed_mesh`; the solid under it depends on the workspace and the translation,
    and is built from this each time)."""
    from scipy import ndimage

    mesh = _placed_mesh(path, scale, up_axis, rotate)
    name = path.name
    lo, hi = np.asarray(mesh.bounds, dtype=float)
    extent = hi[:2] - lo[:2]
    if not (extent > 1e-9 * max(float(np.max(hi - lo)), 1.0)).all():
        raise _MeshProblem(f"{name} covers no area seen from above (x-y extent "
                           f"{extent[0]:.3g} x {extent[1]:.3g} m): no seabed to close below it",
                           "close")
    n = np.maximum(np.ceil(extent / pitch).astype(np.int64), 1) + 1
    if int(n[0]) * int(n[1]) > MAX_SHEET_COLUMNS:
        raise _MeshProblem(f"{name} spans {int(n[0]):,} x {int(n[1]):,} columns at pitch "
                           f"{pitch:g} m; the limit is {MAX_SHEET_COLUMNS:,}: raise the pitch",
                           "pitch")
    cell = extent / (n - 1)  # at most pitch; the grid spans the sheet's box exactly
    gx, gy = np.meshgrid(lo[0] + cell[0] * np.arange(n[0]), lo[1] + cell[1] * np.arange(n[1]),
                         indexing="ij")
    inset = RAY_INSET * cell
    x = np.clip(gx.ravel(), lo[0] + inset[0], hi[0] - inset[0])
    y = np.clip(gy.ravel(), lo[1] + inset[1], hi[1] - inset[1])
    top = _cast_down(mesh, np.column_stack([x, y]), lo, hi, RAY_INSET * cell)
    top = top.reshape(int(n[0]), int(n[1]))
    missed = np.isnan(top)
    if missed.all():
        raise _MeshProblem(f"{name}: no vertical ray at pitch {pitch:g} m meets the sheet", "pitch")
    labels, _ = ndimage.label(missed)
    edge = np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]))
    outside = np.isin(labels, edge[edge > 0])
    return _Sheet(top, (float(lo[0]), float(lo[1])), (float(cell[0]), float(cell[1])),
                  outside, missed & ~outside)


def _cast_down(mesh: trimesh.Trimesh, xy: np.ndarray, lo: np.ndarray, hi: np.ndarray,
               jitter: np.ndarray) -> np.ndarray:
    """z [m] of the first (shallowest) hit of a ray cast down (+z) from above the mesh at each
    ``xy`` (NaN: none), with Open3D in a float64 frame centred on the mesh (float32 inside).
    A ray that misses is cast again at four points ``jitter`` [m] off diagonally."""
    from uwcover.geometry._open3d import o3d

    centre = (lo + hi) / 2
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(
        o3d.core.Tensor(np.asarray(mesh.vertices - centre, dtype=np.float32)),
        o3d.core.Tensor(np.asarray(mesh.faces, dtype=np.uint32)))
    start = float(lo[2] - centre[2]) - 1.0
    out = np.full(len(xy), np.nan)
    todo = np.arange(len(xy))
    offsets = [(0.0, 0.0), (1, 1), (-1, 1), (-1, -1), (1, -1)]
    for dx, dy in offsets:
        if not len(todo):
            break
        rays = np.zeros((len(todo), 6), dtype=np.float32)
        rays[:, 0] = xy[todo, 0] - centre[0] + dx * jitter[0]
        rays[:, 1] = xy[todo, 1] - centre[1] + dy * jitter[1]
        rays[:, 2] = start
        rays[:, 5] = 1.0
        t = scene.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy().astype(float)
        hit = np.isfinite(t)
        out[todo[hit]] = start + t[hit] + centre[2]
        todo = todo[~hit]
    return out


def fill_from_neighbours(top: np.ndarray, holes: np.ndarray) -> np.ndarray:
    """``top`` with its ``holes`` (a mask of NaN nodes) filled from their neighbours, from the
    rim of each hole inward: in each pass every hole node with known neighbours (of its 8)
    takes their mean. ``top: (nx, ny) float`` [m]; returns a new array."""
    out = np.array(top, dtype=float)
    todo = np.array(holes, dtype=bool)
    known = ~np.isnan(out) & ~todo
    while todo.any():
        padded = np.pad(np.where(known, out, 0.0), 1)
        counted = np.pad(known.astype(float), 1)
        total = np.zeros_like(out)
        count = np.zeros_like(out)
        nx, ny = out.shape
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                if di or dj:
                    total += padded[1 + di:1 + di + nx, 1 + dj:1 + dj + ny]
                    count += counted[1 + di:1 + di + nx, 1 + dj:1 + dj + ny]
        now = todo & (count > 0)
        if not now.any():  # a hole with no known node around it at all
            raise ValueError("a hole has no known neighbour")
        out[now] = total[now] / count[now]
        known |= now
        todo &= ~now
    return out
