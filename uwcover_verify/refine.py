"""Line of sight under refinement: seen voxels near an obstacle surface checked again at
half the voxel.

A voxel counts as seen when its centre is (:mod:`verify.sight`). Beside a surface a shadow
thinner than a voxel can lie between the centres: the centre is seen while part of the voxel
is not, and the same deployment fails when verified at half the voxel size (a sliver hugging
a sphere, a fold of a seabed). So every seen voxel whose centre lies within
:data:`REFINE_BAND` voxel diagonals of an obstacle surface is checked again at its eight
*sub-centres*, the centre moved by a quarter of the voxel along each axis (the centres of
the grid of half the voxel size, where the two grids nest). A sub-centre in water (reached
from the voxel's centre along a clear segment: one across a surface is in rock) must lie in
some robot's Sphere^dc (the rule of :mod:`verify.cover`) and be seen by one of those robots
along a clear segment (the rule of :mod:`verify.sight`, every such robot tried); else the
voxel is not seen, and the first sub-centre that fails (in C order of the offsets) is its
*witness*, where a repair must look. Shadows farther than the band from every surface are
left to the centres, as before.

Each voxel's answer depends on its own sub-centres and on every robot, never on the slab it
was handed in, so slabs give the whole grid's answer.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uwcover_verify.geometry import Obstacles
from uwcover_verify.grid import Grid, Window
from uwcover_verify.sight import SIGHT_TFAR

#: Seen voxels whose centre lies within this many voxel diagonals of an obstacle surface are
#: checked at their sub-centres.
REFINE_BAND = 1.0
#: Sub-centre / robot pairs cast at once (24 B a ray).
RAYS_PER_BATCH = 2_000_000
_OFFSETS = np.array([(a, b, c) for a in (-0.25, 0.25) for b in (-0.25, 0.25) for c in (-0.25, 0.25)])


@dataclass
class Refinement:
    """What :func:`refine_seen` did on one slab: ``cells (m, 3) int64`` (the window's
    indices) of the voxels it found not seen after all, ``witness (m, 3)`` [m] a sub-centre
    of each that no robot sees, the voxels checked and the rays cast."""

    cells: np.ndarray
    witness: np.ndarray
    checked: int = 0
    rays: int = 0


def near_surface(grid: Grid | Window, cells: np.ndarray, obstacles: Obstacles, band: float) -> np.ndarray:
    """Which voxels ``cells (n, 3) int`` have their centre within ``band`` [m] of an obstacle
    surface (float32 distances, the cull slack added: the side that checks more)."""
    from uwcover_verify.reach import _distance_scene
    from uwcover.geometry._open3d import o3d

    pts = _centres(grid, cells)
    out = np.zeros(len(pts), dtype=bool)
    if not len(obstacles) or not len(pts):
        return out
    near = np.zeros(len(pts), dtype=bool)
    for lo, hi in obstacles.boxes:
        near |= np.all((pts >= lo - band) & (pts <= hi + band), axis=1)
    idx = np.flatnonzero(near)
    if len(idx):
        rs = _distance_scene(obstacles)
        d = rs.compute_distance(o3d.core.Tensor(np.ascontiguousarray(obstacles.local(pts[idx])))).numpy()
        out[idx] = d.astype(np.float64) <= band + obstacles.cull_slack
    return out


def _centres(grid: Grid | Window, cells: np.ndarray) -> np.ndarray:
    cells = np.asarray(cells, dtype=np.int64).reshape(-1, 3)
    return np.stack([grid.axis(a)[cells[:, a]] for a in range(3)], axis=1) if len(cells) else np.zeros((0, 3))


def refine_seen(grid: Grid | Window, free: np.ndarray, seen: np.ndarray, centers: np.ndarray,
                radii: np.ndarray, obstacles: Obstacles) -> tuple[np.ndarray, Refinement]:
    """``seen`` (``grid.shape`` bool, free voxels whose centre a robot sees) with the voxels
    near a surface that a sub-centre shows not seen taken out, and the :class:`Refinement`.
    ``centers (n, 3)`` [m], ``radii (n,)`` [m]: every robot (any of them may see a
    sub-centre of this slab)."""
    centers = np.asarray(centers, dtype=np.float64).reshape(-1, 3)
    radii = np.asarray(radii, dtype=np.float64).reshape(-1)
    none = Refinement(np.zeros((0, 3), dtype=np.int64), np.zeros((0, 3)))
    if not len(obstacles):
        return seen, none
    spacing = np.asarray(grid.spacing, dtype=np.float64)
    cand = np.argwhere(seen & free)
    cand = cand[near_surface(grid, cand, obstacles, REFINE_BAND * float(np.linalg.norm(spacing)))]
    none.checked = len(cand)
    if not len(cand):
        return seen, none
    mid = _centres(grid, cand)
    sub = (mid[:, None, :] + _OFFSETS[None, :, :] * spacing).reshape(-1, 3)
    owner = np.repeat(np.arange(len(cand)), len(_OFFSETS))
    rays = 0
    # A sub-centre behind a surface from its voxel's centre is rock (or water of another
    # piece, seen from its own voxels): only those in the centre's water are judged.
    wet = ~_blocked(obstacles, np.repeat(mid, len(_OFFSETS), axis=0), sub)
    rays += len(sub)
    sub, owner = sub[wet], owner[wet]
    ok = np.zeros(len(sub), dtype=bool)
    # Robots in the order verify.sight uses (largest spheres first): most sub-centres are
    # seen by the first robot tried; the rest go on to the next, every robot in turn.
    for i in sorted(range(len(radii)), key=lambda k: (-radii[k], k)):
        todo = np.flatnonzero(~ok)
        if not len(todo):
            break
        d = sub[todo] - centers[i]
        inside = d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] + d[:, 2] * d[:, 2] <= radii[i] * radii[i]
        todo = todo[inside]
        for s in range(0, len(todo), RAYS_PER_BATCH):
            part = todo[s:s + RAYS_PER_BATCH]
            ok[part] = ~_blocked(obstacles, np.broadcast_to(centers[i], (len(part), 3)), sub[part])
            rays += len(part)
    bad = np.flatnonzero(~ok)
    if not len(bad):
        none.rays = rays
        return seen, none
    first = np.unique(owner[bad], return_index=True)
    voxels, at = first
    out = seen.copy()
    cells = cand[voxels]
    out[cells[:, 0], cells[:, 1], cells[:, 2]] = False
    return out, Refinement(cells.astype(np.int64), sub[bad[at]], checked=len(cand), rays=rays)


def _blocked(obstacles: Obstacles, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The sight rule's segment test from each ``a`` to each ``b`` (``(n, 3)`` [m]): the ray
    stops :data:`~verify.sight.SIGHT_TFAR` short, as the centres' rays do."""
    rays = np.empty((len(b), 6), dtype=np.float32)
    rays[:, :3] = obstacles.local(a)
    rays[:, 3:] = (np.asarray(b, dtype=np.float64) - np.asarray(a, dtype=np.float64)).astype(np.float32)
    return obstacles.occluded(rays, tfar=SIGHT_TFAR)
