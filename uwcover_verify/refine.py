"""Line of sight under refinement: seen voxels near an obstacle surface checked again at
half the voxel.

A voxel counts as seen when its centre is (:mod:`verify.sight`). Beside a surface a shadow
thinner than a voxel can lie between the centres: the centre is seen while part of the voxel
is not, and the same deployment fails when verified at half the voxel size (a sliver hugging
a sphere, a fold of a seabed). So every seen voxel whose centre lies within
:data:`REFINE_BAND` voxel diagonals of an obstacle surface (half of one: every voxel a
surface may cut) is checked again at its eight
*sub-centres*, the centre moved by a quarter of the voxel along each axis (the centres of
the grid of half the voxel size, where the two grids nest); and each sub-centre whose own
box (half the voxel) a surface may cut in turn hands on its eight sub-centres, :data:`REFINE_LEVELS` levels in all: near a surface the verdict at
``h`` looks where the verdict at ``h / 2`` would. A point in water (reached from its
voxel's centre along a clear segment: one across a surface is in rock) must lie in
some robot's Sphere^dc (the rule of :mod:`verify.cover`) and be seen by one of those robots
along a clear segment (the rule of :mod:`verify.sight`, every such robot tried); else the
voxel is not seen, and the first point that fails (level by level, in C order of the
offsets) is its *witness*, where a repair must look. Shadows in voxels no surface cuts are
left to the centres, as before (a shadow's own boundary in open water is not refined: that
would make a voxel's answer depend on its neighbours, so on the slabs).

Each voxel's answer depends on its own sub-centres and on every robot, never on the slab it
was handed in, so slabs give the whole grid's answer.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uwcover_verify.geometry import Obstacles
from uwcover_verify.grid import Grid, Window
from uwcover_verify.sight import segments_blocked

#: Seen voxels whose centre lies within this many voxel diagonals of an obstacle surface are
#: checked at their sub-centres: one half, the voxels a surface may cut.
REFINE_BAND = 0.5
#: Levels of halving: 2 checks the sub-centres of the half-voxel boxes that lie near a
#: surface too (a quarter of the voxel), as the verdict at half the voxel size would.
REFINE_LEVELS = 2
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


def surface_distance(pts: np.ndarray, obstacles: Obstacles, band: float) -> np.ndarray:
    """Distance [m] from each point ``(n, 3)`` [m] to the nearest obstacle surface, less the
    cull slack (float32's reach: the side that checks more), ``(n,) float``; ``inf`` for
    points farther than ``band`` [m] from every obstacle's bounding box."""
    from uwcover_verify.reach import _distance_scene
    from uwcover.geometry._open3d import o3d

    out = np.full(len(pts), np.inf)
    if not len(obstacles) or not len(pts):
        return out
    near = np.zeros(len(pts), dtype=bool)
    for lo, hi in obstacles.boxes:
        near |= np.all((pts >= lo - band) & (pts <= hi + band), axis=1)
    idx = np.flatnonzero(near)
    if len(idx):
        rs = _distance_scene(obstacles)
        d = rs.compute_distance(o3d.core.Tensor(np.ascontiguousarray(obstacles.local(pts[idx])))).numpy()
        out[idx] = d.astype(np.float64) - obstacles.cull_slack
    return out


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
    mid = grid.centres(cand)
    band = REFINE_BAND * float(np.linalg.norm(spacing))
    dist = surface_distance(mid, obstacles, band)
    near = dist <= band
    cand, mid, dist = cand[near], mid[near], dist[near]
    none.checked = len(cand)
    if not len(cand):
        return seen, none
    rays = 0
    # Level by level: a box (the voxel, then its sub-boxes) a surface may cut hands its
    # eight sub-centres to the next level, as a voxel of that size would be checked. A point
    # behind a surface from its voxel's centre is rock (or water of another piece, judged
    # from its own voxels): only those in the centre's water are judged.
    mid_dist = dist
    parent, owner_p = mid, np.arange(len(cand))
    size = spacing
    subs, owners = [], []
    for level in range(REFINE_LEVELS):
        if level:
            band = REFINE_BAND * float(np.linalg.norm(size))
            dist = surface_distance(parent, obstacles, band)
            keep = dist <= band
            parent, owner_p, dist = parent[keep], owner_p[keep], dist[keep]
        if not len(parent):
            break
        sub = (parent[:, None, :] + _OFFSETS[None, :, :] * size).reshape(-1, 3)
        owner = np.repeat(owner_p, len(_OFFSETS))
        # Every point is judged from its voxel's centre, which is in water: a point on a
        # surface (a parent, say) tells nothing of what lies past it. A segment shorter than
        # the centre's distance to every surface crosses none: only the others cast a ray.
        wet = np.ones(len(sub), dtype=bool)
        close = np.linalg.norm(sub - mid[owner], axis=1) >= mid_dist[owner]
        if close.any():
            at = np.flatnonzero(close)
            wet[at] = ~segments_blocked(obstacles, mid[owner[at]], sub[at])
            rays += len(at)
        subs.append(sub[wet])
        owners.append(owner[wet])
        parent, owner_p, size = sub, owner, size / 2
    if not subs:   # REFINE_LEVELS = 0: the centres alone
        return seen, none
    sub, owner = np.concatenate(subs), np.concatenate(owners)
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
            ok[part] = ~segments_blocked(obstacles, np.broadcast_to(centers[i], (len(part), 3)), sub[part])
            rays += len(part)
    bad = np.flatnonzero(~ok)
    if not len(bad):
        none.rays = rays
        return seen, none
    # The first point that fails stands for its voxel (points are in level order, then in
    # C order of the offsets): a stable sort by voxel keeps that order.
    by = np.argsort(owner[bad], kind="stable")
    voxels, at = np.unique(owner[bad][by], return_index=True)
    at = by[at]
    out = seen.copy()
    cells = cand[voxels]
    out[cells[:, 0], cells[:, 1], cells[:, 2]] = False
    return out, Refinement(cells.astype(np.int64), sub[bad[at]], checked=len(cand), rays=rays)
