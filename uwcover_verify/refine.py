"""Line of sight under refinement: the water beside an obstacle surface checked down to
:data:`REFINE_TO` (0.25 m) for every voxel size of 1 m or less.

A voxel counts as seen when its centre is (:mod:`verify.sight`). Beside a surface a shadow
thinner than a voxel can lie between the centres (a sliver hugging a sphere where two robots'
views meet, a fold of a seabed), or in the water of a voxel whose centre is in rock, which
the centres never look at. Both are found by the verdict at half the voxel size. So near
every surface the verdict samples the water at the same points whatever ``h`` is (up to
1 m): the centres of the boxes of edge :data:`REFINE_TO` (or just under: ``h / 2**k``) that
a surface may cut, reached by halving. The grids of ``h`` and ``h / 2`` nest, so near a
surface the verdict at ``h`` judges every point the verdict at ``h / 2`` judges. Coarser
voxels stop at :data:`REFINE_MAX_LEVELS` halvings (a quarter voxel), which keeps a quick
look at 2 m no dearer than the 1 m verdict's refinement.

*Boxes.* A box of edge ``s`` that a surface may cut is one whose centre lies within half its
diagonal of a surface (:data:`REFINE_BAND`); it hands its eight sub-centres (the centre moved
by ``s / 4`` along each axis) to the next level, and each sub-centre's box that a surface may
cut hands on its own. The first boxes are the voxels a surface may cut of two kinds:

- a *seen* free voxel (its centre is water some robot sees), which answers for its box; a
  covered voxel whose centre lies within float32's reach of a surface counts as seen until
  its points say otherwise (no segment test to that centre is trusted, and the verdict at
  ``h / 2`` judges that water by other points);
- a *rock* voxel (its centre is in an obstacle) beside a seen free voxel (one of its 26
  neighbours), whose water no centre looks at: its free seen neighbours answer for it, so an
  unseen point in it makes each of them unseen (the reported volume is then the voxels
  within one voxel of the unseen water: more, never less).

*Points.* A point is judged when it is water: outside every obstacle (the occupancy rule of
:mod:`verify.geometry`; a point nearer its box's centre than the centre is to any surface
shares the centre's side, with no query) and farther than float32's reach
(:attr:`Obstacles.cull_slack`) from every surface, where no segment test is trusted. Such a
point must lie in some robot's Sphere^dc (the rule of :mod:`verify.cover`) and be seen by
one of those robots along a clear segment (the rule of :mod:`verify.sight`, every such robot
tried); else its voxel (or, for a rock voxel, its seen free neighbours) is not seen, and the
first point that fails (level by level, in C order of the offsets) is the *witness* where a
repair must look. Each point's answer depends on its position alone, so the verdicts at
``h`` and ``h / 2`` judge a shared point alike.

The water of a rock voxel is answered for by seen free voxels, which are often robot
positions, so the search for unobservable water by voxel centres (:mod:`verify.sight`)
never asks about it. Every failing point is therefore kept with the voxel it fails
(:attr:`Refinement.points`), and the verdict sets such a voxel apart as unobservable when
no reachable position sees any of its points within range
(:func:`verify.sight.unobservable_points`): water thinner than a robot over a rock voxel
(0.2 m over the flats of ``scenes/seabed.toml``) that no robot could ever see is reported,
not failed, as the verdict at a quarter of the voxel would set it apart. A voxel failed by
more than :data:`POINTS_PER_CELL` points keeps none and stays failed.

Shadows in open water, away from surfaces, are left to the centres (a shadow's own boundary
is not refined: that would make a voxel's answer depend on its neighbours' answers, so on the
slabs). Each voxel's answer depends on the geometry and the robots, never on the slab it was
handed in (a slab's rock neighbours across its faces are asked of the geometry), so slabs
give the whole grid's answer.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from uwcover_verify.geometry import Obstacles
from uwcover_verify.grid import Grid, Window
from uwcover_verify.reach import near_boxes
from uwcover_verify.sight import segments_blocked

#: Near a surface, water is sampled at the centres of boxes of this edge [m] (or of the
#: first halving of the voxel below it), at most :data:`REFINE_MAX_LEVELS` halvings down: a
#: quarter of the default 1 m voxel, the same points for every voxel of 1 m or less.
REFINE_TO = 0.25
#: Halvings at most: coarser voxels (2 m, for a quick look) refine to a quarter of
#: themselves, which keeps their cost no more than the 1 m verdict's refinement.
REFINE_MAX_LEVELS = 2
#: A box whose centre lies within this many of its diagonals of an obstacle surface may be
#: cut by it: one half.
REFINE_BAND = 0.5
#: Levels of halving, or ``None`` for as many as :data:`REFINE_TO` asks (see
#: :func:`refine_levels`). 0 judges the centres alone.
REFINE_LEVELS: int | None = None
#: Point / robot pairs cast at once (24 B a ray).
RAYS_PER_BATCH = 2_000_000
_OFFSETS = np.array([(a, b, c) for a in (-0.25, 0.25) for b in (-0.25, 0.25) for c in (-0.25, 0.25)])
_AROUND = np.ones((3, 3, 3), dtype=bool)
#: Cells a side of the blocks whose centres are asked first for the distance to a surface.
BLOCK = 4
#: Failing points kept a cell, at most (a voxel's own 64 and a few rock neighbours' share):
#: a cell with more is never set apart as unobservable (:meth:`Refinement.complete`).
POINTS_PER_CELL = 256


@dataclass
class Refinement:
    """What :func:`refine_seen` did on one slab: ``cells (m, 3) int64`` (the window's
    indices) of the voxels it found not seen after all, ``witness (m, 3)`` [m] a point no
    robot sees for each, the voxels checked (seen free voxels and rock voxels) and the rays
    cast."""

    cells: np.ndarray
    witness: np.ndarray
    checked: int = 0
    rays: int = 0
    # Every point that fails, with the cell it makes unseen (``point_cell (p,)``, an index
    # of ``cells``): what a search for unobservable water must show unseen by every
    # reachable position before the cell is set apart. ``complete (m,) bool``: whether all
    # of a cell's points are listed (at most POINTS_PER_CELL are).
    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    point_cell: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    complete: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))


def refine_levels(spacing) -> int:
    """Halvings of a voxel of ``spacing (3,)`` [m] down to boxes no wider than
    :data:`REFINE_TO`, at most :data:`REFINE_MAX_LEVELS` (:data:`REFINE_LEVELS` when set):
    2 at 1 m, 1 at 0.5 m, 0 at 0.25 m, 2 at 2 m."""
    if REFINE_LEVELS is not None:
        return int(REFINE_LEVELS)
    widest = float(np.max(np.asarray(spacing, dtype=np.float64)))
    # The slack keeps 1 / 0.125 at 3 halvings whatever the last bit of the spacing.
    return min(REFINE_MAX_LEVELS, max(0, math.ceil(math.log2(widest / REFINE_TO) - 1e-9)))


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
    for _, inside in obstacles.in_boxes(np.asarray(pts, dtype=np.float64).reshape(-1, 3), band):
        near[inside] = True
    idx = np.flatnonzero(near)
    if len(idx):
        rs = _distance_scene(obstacles)
        d = rs.compute_distance(o3d.core.Tensor(np.ascontiguousarray(obstacles.local(pts[idx])))).numpy()
        out[idx] = d.astype(np.float64) - obstacles.cull_slack
    return out


def _near_surface(grid: Grid | Window, cells: np.ndarray, obstacles: Obstacles,
                  band: float) -> tuple[np.ndarray, np.ndarray]:
    """The ``cells (m, 3) int`` of ``grid`` whose centres lie within ``band`` [m] of an
    obstacle surface (less the slack), and those distances: ``(cells (k, 3), dist (k,))``.

    Asked first of the centres of blocks of :data:`BLOCK` cells a side (the parent grid's
    blocks): a cell lies at least its block centre's distance less the block's half
    diagonal from every surface, so blocks that far away need no query per cell. The answer
    is each cell's own either way."""
    offset = grid.offset if isinstance(grid, Window) else np.zeros(3, dtype=np.int64)
    spacing = np.asarray(grid.spacing, dtype=np.float64)
    parent = grid.parent if isinstance(grid, Window) else grid
    # Block indices as one integer each (np.unique over rows sorts tuples, far slower).
    span = np.asarray(parent.shape) // BLOCK + 3
    flat = np.ravel_multi_index(((cells + offset) // BLOCK + 1).T, span)
    uniq, inverse = np.unique(flat, return_inverse=True)
    keys = np.stack(np.unravel_index(uniq, span), axis=1) - 1
    lo = np.asarray(parent.lo, dtype=np.float64)
    reach = 0.5 * float(np.linalg.norm(spacing * BLOCK))
    mid = lo + (keys * BLOCK + BLOCK / 2) * spacing
    far = surface_distance(mid, obstacles, band + reach) - reach > band
    cells = cells[~far[inverse.reshape(-1)]]
    dist = surface_distance(grid.centres(cells), obstacles, band)
    keep = dist <= band
    return cells[keep], dist[keep]


def _water_points(mid: np.ndarray, mid_dist: np.ndarray, wet_mid: np.ndarray, spacing: np.ndarray,
                  levels: int, obstacles: Obstacles) -> tuple[np.ndarray, np.ndarray]:
    """The points to judge in the boxes centred at ``mid (m, 3)`` [m] (edge ``spacing``),
    whose centres lie ``mid_dist (m,)`` [m] from a surface (less the slack) and are water
    where ``wet_mid (m,)``: ``(points (p, 3) [m], owner (p,) int)``, level by level, each
    level in C order of the offsets."""
    pts, owners = [], []
    parent, owner_p, dist, wet = mid, np.arange(len(mid)), mid_dist, wet_mid
    size = spacing
    for level in range(levels):
        if level:
            # Only the sub-boxes a surface may cut go on; the others are one side of it.
            keep = dist <= REFINE_BAND * float(np.linalg.norm(size))
            parent, owner_p, dist, wet = parent[keep], owner_p[keep], dist[keep], wet[keep]
        if not len(parent):
            break
        sub = (parent[:, None, :] + _OFFSETS[None, :, :] * size).reshape(-1, 3)
        owner = np.repeat(owner_p, len(_OFFSETS))
        # A point nearer its parent than the parent is to any surface (less float32's
        # reach) is on the parent's side, and at least that difference from a surface: only
        # the others are asked of the geometry (their distance, then whether they are in
        # rock). At the last level a distance is needed only to tell the points within
        # float32's reach of a surface, where no segment test is trusted: those are not
        # judged (nor asked whether they are wet).
        step = float(np.linalg.norm(_OFFSETS[0] * size))
        low = np.repeat(dist, len(_OFFSETS)) - step
        last = level == levels - 1
        sub_dist = low.copy()
        ask = np.flatnonzero(low <= 0 if last else low <= REFINE_BAND * float(np.linalg.norm(size / 2)))
        if len(ask):
            sub_dist[ask] = surface_distance(sub[ask], obstacles, float(np.linalg.norm(size)))
        side = low > 0
        sub_wet = np.where(side, np.repeat(wet, len(_OFFSETS)), False)
        unknown = np.flatnonzero(~side & (sub_dist > 0))
        if len(unknown):
            sub_wet[unknown] = ~obstacles.contains(sub[unknown])
        judged = sub_wet & (sub_dist > 0)
        pts.append(sub[judged])
        owners.append(owner[judged])
        parent, owner_p, dist, wet, size = sub, owner, sub_dist, sub_wet, size / 2
    if not pts:
        return np.zeros((0, 3)), np.zeros(0, dtype=np.int64)
    return np.concatenate(pts), np.concatenate(owners)


def _padded_free(grid: Grid | Window, free: np.ndarray, obstacles: Obstacles) -> tuple[np.ndarray, np.ndarray]:
    """``free`` with one cell more on each side: ``(free, in_grid)``, both ``grid.shape + 2``
    bool. Across a window's faces (inside its parent grid) the free space is the geometry's
    (:meth:`Obstacles.solid_grid`, the rule the slab there uses); past the grid, nothing."""
    shape = np.asarray(grid.shape)
    pad = np.zeros(tuple(shape + 2), dtype=bool)
    pad[1:-1, 1:-1, 1:-1] = free
    in_grid = np.zeros_like(pad)
    in_grid[1:-1, 1:-1, 1:-1] = True
    if not isinstance(grid, Window):
        return pad, in_grid
    nx, ny, _ = grid.parent.shape
    spans = ((grid.x0 - 1, grid.x0, 0), (grid.x0, grid.x1, 1), (grid.x1, grid.x1 + 1, shape[0] + 1))
    for x0, x1, i in spans:
        for y0, y1, j in ((grid.y0 - 1, grid.y0, 0), (grid.y0, grid.y1, 1), (grid.y1, grid.y1 + 1, shape[1] + 1)):
            if (i, j) == (1, 1) or x0 < 0 or y0 < 0 or x1 > nx or y1 > ny:
                continue
            side = ~obstacles.solid_grid(grid.parent.window(x0, x1, y0, y1))
            xs = slice(i, i + x1 - x0)
            ys = slice(j, j + y1 - y0)
            pad[xs, ys, 1:-1] = side
            in_grid[xs, ys, 1:-1] = True
    return pad, in_grid


def _rock_beside(grid: Grid | Window, free: np.ndarray, seen: np.ndarray, obstacles: Obstacles,
                 band: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rock voxels (centre in an obstacle) a surface may cut whose water the seen free voxels
    of the window answer for: ``(cells (r, 3) int64`` (window indices, -1 or ``shape``
    across a face), ``distance (r,)`` [m], ``own (r,) bool``).

    Those of the window beside any free voxel (``own``: counted here, as on the whole
    grid) and those across a face beside a seen free voxel of the window (judged here too,
    counted by their own slab)."""
    pad_free, in_grid = _padded_free(grid, free, obstacles)
    rock = in_grid & ~pad_free
    inner = np.zeros_like(rock)
    inner[1:-1, 1:-1, 1:-1] = True
    seen_pad = np.zeros_like(rock)
    seen_pad[1:-1, 1:-1, 1:-1] = seen & free
    own = rock & inner & ndimage.binary_dilation(pad_free, structure=_AROUND)
    across = rock & ~inner & ndimage.binary_dilation(seen_pad, structure=_AROUND)
    cells, dist = _near_surface(grid, np.argwhere(own | across) - 1, obstacles, band)
    mine = own[cells[:, 0] + 1, cells[:, 1] + 1, cells[:, 2] + 1]
    return cells, dist, mine


#: Edge [m] of the columns (in x and y) the points are sorted into for the robots' lookups.
COLUMN = 25.0


@dataclass
class _Columns:
    """Points sorted by column (``COLUMN`` m squares in x, y): ``order`` the points' indices
    in column order, ``key (m,)`` their columns' keys in that order, ``lo (2,)`` the points'
    lowest x and y [m] and ``ny`` columns per x row."""

    order: np.ndarray
    key: np.ndarray
    lo: np.ndarray
    ny: int

    def near(self, c: np.ndarray, r: float) -> np.ndarray:
        """Indices of the points in the columns the square of half side ``r`` [m] about
        ``c (3,)`` [m] overlaps (a superset of those within ``r`` of ``c``)."""
        i0, j0 = np.floor((c[:2] - r - self.lo) / COLUMN).astype(np.int64)
        i1, j1 = np.floor((c[:2] + r - self.lo) / COLUMN).astype(np.int64)
        i0, j0 = max(i0, 0), max(j0, 0)
        j1 = min(j1, self.ny - 1)
        if i1 < i0 or j1 < j0:
            return np.zeros(0, dtype=np.int64)
        rows = np.arange(i0, i1 + 1, dtype=np.int64) * self.ny
        a = np.searchsorted(self.key, rows + j0, side="left")
        b = np.searchsorted(self.key, rows + j1, side="right")
        parts = [self.order[x:y] for x, y in zip(a.tolist(), b.tolist()) if y > x]
        return np.concatenate(parts) if parts else np.zeros(0, dtype=np.int64)


def _columns(pts: np.ndarray) -> _Columns:
    """``pts (m, 3)`` [m] sorted into :class:`_Columns`."""
    lo = pts[:, :2].min(axis=0) if len(pts) else np.zeros(2)
    ij = np.floor((pts[:, :2] - lo) / COLUMN).astype(np.int64)
    ny = int(ij[:, 1].max()) + 1 if len(pts) else 1
    key = ij[:, 0] * ny + ij[:, 1]
    order = np.argsort(key, kind="stable")
    return _Columns(order, key[order], lo, ny)


def refine_seen(grid: Grid | Window, free: np.ndarray, seen: np.ndarray, centers: np.ndarray,
                radii: np.ndarray, obstacles: Obstacles,
                covered: np.ndarray | None = None) -> tuple[np.ndarray, Refinement]:
    """``seen`` (``grid.shape`` bool, free voxels whose centre a robot sees) with the voxels
    near a surface that a refined point shows not seen taken out, and the
    :class:`Refinement`. ``centers (n, 3)`` [m], ``radii (n,)`` [m]: every robot (any of
    them may see a point of this slab). ``covered`` (``grid.shape`` bool, free voxels whose
    centre lies in a Sphere^dc): a covered voxel whose centre lies within float32's reach of
    a surface, where no segment test is trusted, is judged by its refined points alone (seen
    when they all are), as the verdict at half the voxel judges that water."""
    centers = np.asarray(centers, dtype=np.float64).reshape(-1, 3)
    radii = np.asarray(radii, dtype=np.float64).reshape(-1)
    none = Refinement(np.zeros((0, 3), dtype=np.int64), np.zeros((0, 3)))
    levels = refine_levels(grid.spacing)
    if not len(obstacles) or levels == 0:
        return seen, none
    spacing = np.asarray(grid.spacing, dtype=np.float64)
    band = REFINE_BAND * float(np.linalg.norm(spacing))
    # The seen voxels near a surface, and the covered unseen ones whose centre lies on a
    # surface (within float32's reach): those are judged by their points alone. One distance
    # query a voxel for both.
    judged = seen if covered is None else seen | covered
    # Only voxels near an obstacle's bounding box can lie within the band of its surface
    # (surface_distance gives the others inf): the rest of a big site's water is never listed.
    judged = judged & free & near_boxes(grid, obstacles, band)
    cand, dist = _near_surface(grid, np.argwhere(judged), obstacles, band)
    if covered is not None:
        was_seen = seen[cand[:, 0], cand[:, 1], cand[:, 2]]
        keep = was_seen | (dist <= 0)
        cand, dist = cand[keep], dist[keep]
        edge = cand[~was_seen[keep]]
        if len(edge):
            seen = seen.copy()
            seen[edge[:, 0], edge[:, 1], edge[:, 2]] = True
    rock, rock_dist, mine = _rock_beside(grid, free, seen, obstacles, band)
    boxes = np.concatenate([cand, rock])
    box_dist = np.concatenate([dist, rock_dist])
    wet = np.concatenate([np.ones(len(cand), dtype=bool), np.zeros(len(rock), dtype=bool)])
    # Boxes of this slab's own voxels: the figures count them alone, so slabs add up to the
    # whole grid's (a rock voxel across a face is counted by its own slab).
    counted = np.concatenate([np.ones(len(cand), dtype=bool), mine])
    none.checked = int(counted.sum())
    if not len(boxes):
        return seen, none
    sub, owner = _water_points(grid.centres(boxes), box_dist, wet, spacing, levels, obstacles)
    ok = np.zeros(len(sub), dtype=bool)
    tally = counted[owner]
    rays = 0
    # Robots in the order verify.sight uses (largest spheres first): most points are seen by
    # the first robot tried; the rest go on to the next, every robot in turn. Each point's
    # answer is its own, so the order points are handed in changes nothing.
    # The points in columns of COLUMN m in x and y: each robot looks only at those of the
    # columns its sphere's square overlaps (widened by a voxel, so rounding drops none), then
    # applies the sphere test to them.
    cols = _columns(sub)
    pad = float(np.max(spacing))
    left = len(sub)
    for i in sorted(range(len(radii)), key=lambda k: (-radii[k], k)):
        if not left:
            break
        todo = cols.near(centers[i], radii[i] + pad)
        todo = todo[~ok[todo]]
        if not len(todo):
            continue
        d = sub[todo] - centers[i]
        inside = d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] + d[:, 2] * d[:, 2] <= radii[i] * radii[i]
        todo = todo[inside]
        for s in range(0, len(todo), RAYS_PER_BATCH):
            part = todo[s:s + RAYS_PER_BATCH]
            ok[part] = ~segments_blocked(obstacles, np.broadcast_to(centers[i], (len(part), 3)), sub[part])
            rays += int(np.count_nonzero(tally[part]))
        left -= int(np.count_nonzero(ok[todo]))
    none.rays = rays
    bad = np.flatnonzero(~ok)
    if not len(bad):
        return seen, none
    # The first point that fails stands for its box (points are in level order, then in C
    # order of the offsets): a stable sort by box keeps that order.
    by = np.argsort(owner[bad], kind="stable")
    failed, at = np.unique(owner[bad][by], return_index=True)
    witness = sub[bad[by[at]]]
    # A seen voxel that fails is unseen; a rock voxel that fails makes each seen free voxel
    # of its 26 neighbours in the window unseen, with its witness (the first such box in
    # C order of the cells stands for a voxel two rock voxels fail).
    cells_all, points_all = _marked(grid, cand, rock, seen, free, failed, witness)
    flat = np.ravel_multi_index(cells_all.T, grid.shape)
    _, first = np.unique(flat, return_index=True)
    cells_all, points_all = cells_all[first], points_all[first]
    out = seen.copy()
    out[cells_all[:, 0], cells_all[:, 1], cells_all[:, 2]] = False
    pts, at, complete = _failing_points(grid, cells_all, cand, rock, seen, free, sub[bad], owner[bad])
    return out, Refinement(cells_all.astype(np.int64), points_all, checked=none.checked, rays=rays,
                           points=pts, point_cell=at, complete=complete)


def _marked(grid: Grid | Window, cand: np.ndarray, rock: np.ndarray, seen: np.ndarray,
            free: np.ndarray, owner: np.ndarray, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The cells the points ``pts (q, 3)`` [m] of boxes ``owner (q,)`` (indices of ``cand``,
    then of ``rock``) make unseen, one row per (cell, point): a seen voxel's box marks that
    voxel, a rock voxel's box each seen free voxel of its 26 neighbours in the window.
    ``(cells (k, 3), points (k, 3))``, the seen voxels' rows first, each part in the order
    of ``owner``."""
    own = owner < len(cand)
    cells, points = [cand[owner[own]]], [pts[own]]
    if (~own).any():
        step = np.array(list(np.ndindex(3, 3, 3))) - 1
        around = (rock[owner[~own] - len(cand)][:, None, :] + step[None, :, :]).reshape(-1, 3)
        near = np.repeat(pts[~own], len(step), axis=0)
        inside = np.all((around >= 0) & (around < np.asarray(grid.shape)), axis=1)
        around, near = around[inside], near[inside]
        hit = seen[around[:, 0], around[:, 1], around[:, 2]] & free[around[:, 0], around[:, 1], around[:, 2]]
        cells.append(around[hit])
        points.append(near[hit])
    return np.concatenate(cells), np.concatenate(points)


def _failing_points(grid: Grid | Window, cells: np.ndarray, cand: np.ndarray, rock: np.ndarray,
                    seen: np.ndarray, free: np.ndarray, pts: np.ndarray,
                    owner: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The failing points ``pts (q, 3)`` [m] of boxes ``owner (q,)`` (indices of ``cand``,
    then of ``rock``) listed by the unseen ``cells (m, 3)`` they fail (as
    :func:`refine_seen` marks them): ``(points (p, 3), cell (p,) int64, complete (m,) bool)``,
    by cell, each cell's points in the order found; a cell past :data:`POINTS_PER_CELL`
    keeps none and is not complete."""
    c, p = _marked(grid, cand, rock, seen, free, owner, pts)
    keys = np.ravel_multi_index(cells.T, grid.shape)
    idx = np.searchsorted(keys, np.ravel_multi_index(c.T, grid.shape))   # keys ascend (np.unique)
    order = np.argsort(idx, kind="stable")
    idx, p = idx[order], p[order]
    count = np.bincount(idx, minlength=len(cells))
    complete = count <= POINTS_PER_CELL
    keep = complete[idx]
    return p[keep], idx[keep].astype(np.int64), complete
