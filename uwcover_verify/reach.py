"""Where a robot dropped by a ship can be: free space eroded by the robot's body, flooded
from the drop points.

A robot is a ball of radius ``b`` (the scene's ``sensing.body_radius``) that stays in the
water: at least ``b`` from every obstacle surface and below the sea surface (z = 0) by ``b``.
Call a point's *clearance* the smaller of its distance to the nearest obstacle surface and
its depth ``z`` [m]. A voxel is a *robot position* when it is free (its centre is) and some
sample point of it has clearance at least the erosion radius

    t = max(0, b - rho_L),    rho_L = half the voxel diagonal / 2^L,  L = BODY_LEVELS,

the samples being its centre and the centres of its sub-boxes, halved L times (8, then 64,
..., 8^L). The *reachable positions* are the robot positions joined to a drop point's (the
ship's seed voxel, :func:`seed_cells_near`) through their sub-boxes, leaf to neighbouring
leaf (:mod:`verify.passage`, which also shows that such a chain crosses no wall; joining
positions voxel by voxel stepped over walls thinner than a voxel).

Why ``t = b - rho_L``, and not ``b`` itself: erosion by ``b`` would be wrong in the dangerous
direction. A slit a robot just fits through (width 2b plus a little) holds points at least
``b`` from both walls only in a band thinner than a voxel, which the samples may miss, and the
slit would be sealed. With ``t = b - rho_L`` it never is: along any path of the robot's centre
that keeps clearance ``b``, each point lies in some sub-box of level L of the voxel holding
it, whose centre is within ``rho_L`` of it, so has clearance at least ``b - rho_L = t``
(clearance moves by at most the distance moved); the voxels the path crosses are therefore
robot positions, and the flood of :mod:`verify.passage` follows the path through them. (That needs the crossed voxels' centres in the water,
sure when ``b > rho``; with a smaller body a crossed voxel's centre may lie in rock, where
no flood of voxel centres follows the robot: the grid's limit, with or without a body.)
And a point of a slit narrower than ``2 t`` (or of water thinner than ``t``) has clearance
below ``t``: such slits are sealed, and such water holds no robot position. At 1 m voxels with a 0.5 m body, ``t = 0.5 - 0.1083 = 0.3917`` m:
slits under 0.78 m seal, and water over a flat 0.2 m deep holds no robot.

The sub-boxes are searched level by level and pruned exactly: clearance is 1-Lipschitz, so a
box whose centre has clearance below ``t - rho`` (``rho`` the box's half diagonal) holds no
point at ``t``, and none of its samples can count. Distances come from Open3D (float32); a
sample within float32's reach of ``t`` counts (the slack of
:attr:`verify.geometry.Obstacles.cull_slack`), and a box is pruned only a further slack
below: the side that seals nothing a robot could pass. Each voxel's answer depends on its own
samples alone, so a slab gets the whole grid's.

Water (free voxels) is *reachable* when its free component holds a drop point's seed, as
before: holes in sealed pockets are reported apart. Reachable water that is no robot
position (too close to rock or to the surface, or behind a slit narrower than the robot) is
judged by what the reachable positions can see (:func:`verify.sight.unobservable_cells`).

:func:`reachable_space` floods the whole grid at once; :mod:`verify.blocks` does the same
slab by slab, and :class:`ReachMap` keeps the reachable positions of every slab, one bit a
voxel.
"""
from __future__ import annotations

import hashlib
import math
import weakref
from typing import Any

import numpy as np

from uwcover_verify.grid import Grid
from uwcover_verify.holes import label

# Clearance queries per Open3D call (12 B each in, 4 B out).
CLEARANCE_CHUNK = 2_000_000
# Obstacles' boxes tested one by one before a distance is asked, at most (past it, their union).
BOX_TESTS = 16
# ReachMap.blocks works on whole-grid arrays (about 14 B a voxel): grids up to this size.
BLOCKS_MAX_VOXELS = 1 << 27
_DISTANCE_SCENES: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()
#: Halvings of a voxel the body test samples (module docstring): 3, down to sub-boxes 1/8 of
#: the voxel on an edge; the erosion radius is then ``b - rho / 8``. The search is pruned to
#: the boxes near the erosion surface; a level more costs most where walls lie along the grid
#: (a room of boxes at 1 m: 0.18 s at 2 levels, 0.52 s at 3, 1.9 s at 4; the seabed's
#: reachability 4.5 s at 2, 4.8 s at 4).
BODY_LEVELS = 3
#: The sea surface [m] (scene coordinates: depth grows with z): a robot's body stays below it.
SEA_SURFACE_Z = 0.0


def erosion_radius(body_radius: float, spacing) -> float:
    """The erosion radius ``t = max(0, b - rho_L)`` [m] of a body of radius ``body_radius``
    [m] on voxels of edges ``spacing (3,)`` [m] (``rho_L``: half the voxel diagonal over
    ``2^BODY_LEVELS``, the half diagonal of the finest sub-box sampled); see the module
    docstring."""
    rho = 0.5 * float(np.linalg.norm(np.asarray(spacing, dtype=float))) / 2 ** BODY_LEVELS
    return max(0.0, float(body_radius) - rho)


def _distance_scene(obstacles):
    """One Open3D scene of every obstacle triangle, for distance queries (local frame)."""
    rs = _DISTANCE_SCENES.get(obstacles)
    if rs is None:
        from uwcover.geometry._open3d import o3d

        rs = o3d.t.geometry.RaycastingScene()
        for v, f in zip(obstacles.vertices, obstacles.faces):
            rs.add_triangles(o3d.core.Tensor(np.ascontiguousarray(v - obstacles.origin, dtype=np.float32)),
                             o3d.core.Tensor(np.ascontiguousarray(f, dtype=np.uint32)))
        _DISTANCE_SCENES[obstacles] = rs
    return rs


def clearance(obstacles, points: np.ndarray, cap: float, surface: bool = True) -> np.ndarray:
    """Each point's clearance [m]: the smaller of its distance to the nearest obstacle surface
    (Open3D, float32) and its depth below the sea surface, ``(n, 3)`` [m] -> ``(n,) float64``,
    with every value at or above ``cap`` [m] given as ``cap`` (points farther than ``cap``
    from every obstacle's bounding box are not asked). ``surface=False``: the distance to
    the obstacles alone (points above the surface too)."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    out = np.full(len(points), float(cap))
    if surface:
        out = np.minimum(out, points[:, 2] - SEA_SURFACE_Z)
    if not len(obstacles) or not len(points):
        return out
    boxes = list(obstacles.boxes)
    if len(boxes) > BOX_TESTS:
        # Many obstacles (a kelp forest's stipes): a test per box costs more than Open3D's
        # distance, so only the boxes' union is tested. The answers are the same: a point
        # farther than cap from every box is farther than cap from every surface.
        lo = np.min([b[0] for b in boxes], axis=0)
        hi = np.max([b[1] for b in boxes], axis=0)
        boxes = [(lo, hi)]
    near = np.zeros(len(points), dtype=bool)
    for lo, hi in boxes:
        near |= np.all((points >= lo - cap) & (points <= hi + cap), axis=1)
    idx = np.flatnonzero(near & (out > 0))
    if not len(idx):
        return out
    from uwcover.geometry._open3d import o3d

    rs = _distance_scene(obstacles)
    for s in range(0, len(idx), CLEARANCE_CHUNK):
        part = idx[s:s + CLEARANCE_CHUNK]
        q = o3d.core.Tensor(np.ascontiguousarray(obstacles.local(points[part])))
        out[part] = np.minimum(out[part], rs.compute_distance(q).numpy().astype(np.float64))
    return out


def _sub_offsets(spacing: np.ndarray, level: int) -> np.ndarray:
    """The centres of the 8 halves of a box of level ``level - 1`` relative to its centre:
    ``(8, 3)`` [m], +-1/4 of that box's edge per axis."""
    q = np.asarray(spacing, dtype=np.float64) / 2 ** (level + 1)
    signs = np.array([(a, b, c) for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)], dtype=np.float64)
    return signs * q


def body_fits(obstacles, centres: np.ndarray, spacing, t: float) -> np.ndarray:
    """The body test of one voxel per row: whether the voxel of edges ``spacing (3,)`` [m]
    centred at each of ``centres (n, 3)`` [m] holds a sample point (its centre, or a sub-box
    centre down to :data:`BODY_LEVELS` halvings) of clearance at least ``t`` [m] ->
    ``(n,) bool`` (module docstring). Each row's answer depends on that voxel alone."""
    centres = np.asarray(centres, dtype=np.float64).reshape(-1, 3)
    spacing = np.asarray(spacing, dtype=np.float64)
    out = np.zeros(len(centres), dtype=bool)
    if not len(centres):
        return out
    slack = obstacles.cull_slack if len(obstacles) else 0.0
    rho = 0.5 * float(np.linalg.norm(spacing))
    d = clearance(obstacles, centres, t + rho)
    out[d >= t - slack] = True
    # Boxes still open: not yet decided, and room in them for a point at t.
    live = ~out & (d + rho >= t - 2 * slack)
    pts, owner = centres[live], np.flatnonzero(live)
    for level in range(1, BODY_LEVELS + 1):
        if not len(pts):
            break
        sub = (pts[:, None, :] + _sub_offsets(spacing, level)[None, :, :]).reshape(-1, 3)
        who = np.repeat(owner, 8)
        r = rho / 2 ** level
        d = clearance(obstacles, sub, t + r)
        out[who[d >= t - slack]] = True
        live = ~out[who] & (d + r >= t - 2 * slack)
        pts, owner = sub[live], who[live]
    return out


def near_boxes(grid, obstacles, cap: float) -> np.ndarray:
    """Which voxels of ``grid`` (a Grid or a Window) may have their centre within ``cap`` [m]
    of some obstacle's bounding box, per axis: ``grid.shape`` bool, a superset (one voxel
    wider on each side) of the centres the box test of :func:`clearance` (and of
    :func:`verify.refine.surface_distance`) lets through with that ``cap``. Built box by box
    from index ranges, never from the voxels' centres, so it costs a few slices."""
    out = np.zeros(grid.shape, dtype=bool)
    if not len(obstacles):
        return out
    for lo, hi in obstacles.boxes:
        span = []
        for a in range(3):
            ax = grid.axis(a)
            # Centres inside [lo - cap, hi + cap] along this axis, widened by a voxel each side
            # so that float rounding never leaves one out.
            first = int(np.searchsorted(ax, lo[a] - cap, side="left")) - 1
            last = int(np.searchsorted(ax, hi[a] + cap, side="right")) + 1
            span.append(slice(max(0, first), max(0, min(len(ax), last))))
        out[tuple(span)] = True
    return out


def robot_positions(grid, obstacles, free: np.ndarray, t: float) -> np.ndarray:
    """The robot positions of ``grid`` (a Grid or a Window): free voxels that pass the body
    test (:func:`body_fits`) with erosion radius ``t`` [m] and hold an open leaf of
    :mod:`verify.passage`, ``grid.shape`` bool. ``free`` itself when ``t == 0``. Each voxel's
    answer depends on its own samples alone, so a slab gets the whole grid's."""
    if t <= 0:
        return free
    from uwcover_verify.passage import positions

    return positions(grid, obstacles, free, t)


def seed_reach(grid, t: float) -> int:
    """How far [cells] :func:`seed_cells` looks around a point: 1 (the 3 x 3 x 3 cells about
    it), more when the erosion radius is wider than a cell, so that a drop point beside a
    rock still finds the robot positions a robot dropped there reaches. (A point of
    clearance ``b`` lies in a robot position, its own voxel: the samples' guarantee.)"""
    return max(1, int(math.ceil(t / float(np.min(grid.spacing)))))


def seed_cells(grid: Grid, free: np.ndarray, points: np.ndarray, reach: int = 1) -> np.ndarray:
    """The free voxel standing for each point: ``points (m, 3)`` [m] -> ``(m, 3) int64``.

    The voxel holding the point when its centre is free, else the free voxel of the 3 x 3 x 3
    around it (``(2 reach + 1)^3`` with ``reach``) whose centre is nearest the point (a drop
    point just above a rock, a robot beside one). Rows of ``-1`` when none of them is free.
    ``free``: ``grid.shape`` bool (or the robot positions).
    """
    return _seeds(grid, lambda p, cells: free[cells[:, 0], cells[:, 1], cells[:, 2]], points, reach=reach)


def seed_cells_near(grid: Grid, obstacles, points: np.ndarray, t: float = 0.0) -> np.ndarray:
    """:func:`seed_cells` without a free-space array: the free space (robot positions, with an
    erosion radius ``t`` > 0) around each point is built on a window of the columns about it
    (whole columns, so each voxel gets the answer :meth:`verify.geometry.Obstacles.solid_grid`
    and :func:`robot_positions` give on the whole grid)."""
    nx, ny, _ = grid.shape
    k = seed_reach(grid, t)

    def free_of(cell: np.ndarray, cells: np.ndarray) -> np.ndarray:
        i, j = int(cell[0]), int(cell[1])
        win = grid.window(max(0, i - k), min(nx, i + k + 1), max(0, j - k), min(ny, j + k + 1))
        free = robot_positions(win, obstacles, ~obstacles.solid_grid(win), t)
        c = cells - win.offset
        return free[c[:, 0], c[:, 1], c[:, 2]]

    points = np.asarray(points, dtype=float).reshape(-1, 3)
    own = _open_water(grid, obstacles, grid.cell_of(points), t)
    out = np.empty((len(points), 3), dtype=np.int64)
    out[own] = grid.cell_of(points[own])
    out[~own] = _seeds(grid, None, points[~own], free_of, reach=k)
    return out


def _open_water(grid: Grid, obstacles, cells: np.ndarray, t: float) -> np.ndarray:
    """Which ``cells (m, 3)`` are surely robot positions of their own: centres farther, along
    some axis, than ``t + rho`` plus two voxels from every obstacle's bounding box (so
    :func:`near_boxes`, one voxel wider than its cap, leaves them out and no obstacle holds
    them), and deep enough under the surface. There :func:`robot_positions` passes the voxel
    on its depth alone and :func:`seed_cells` picks the voxel itself: the answer of the
    window of columns :func:`seed_cells_near` builds, without building it. ``(m,) bool``."""
    cells = np.asarray(cells, dtype=np.int64).reshape(-1, 3)
    spacing = np.asarray(grid.spacing, dtype=np.float64)
    centres = grid.centres(cells)
    # A voxel deeper than robot_positions' rule needs (t - slack), by a voxel: no last bit of
    # the centres' floats decides it.
    deep = (centres[:, 2] - SEA_SURFACE_Z >= max(t, 0.0) + spacing[2]) if t > 0 else np.ones(len(cells), bool)
    cap = max(t, 0.0) + 0.5 * float(np.linalg.norm(spacing)) + 2.0 * spacing
    apart = np.ones(len(cells), dtype=bool)
    for lo, hi in (obstacles.boxes if len(obstacles) else ()):
        apart &= ((centres < lo - cap) | (centres > hi + cap)).any(axis=1)
    return apart & deep


def _seeds(grid: Grid, is_free, points: np.ndarray, free_of=None, reach: int = 1) -> np.ndarray:
    """The rule of :func:`seed_cells`. ``is_free(point_index, cells (q, 3)) -> (q,) bool``;
    or ``free_of(cell, cells)``, asked once per point about the cells around ``cell``."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    base = grid.cell_of(points)
    out = np.full((len(points), 3), -1, dtype=np.int64)
    span = range(-reach, reach + 1)
    offsets = np.array([(a, b, c) for a in span for b in span for c in span])
    shape = np.asarray(grid.shape)
    for m, (p, cell) in enumerate(zip(points, base)):
        near = cell + offsets
        near = near[np.all((near >= 0) & (near < shape), axis=1)]
        ok = free_of(cell, near) if free_of is not None else is_free(m, near)
        if ok[np.flatnonzero(np.all(near == cell, axis=1))[0]]:
            out[m] = cell
            continue
        near = near[ok]
        if len(near):
            d = np.linalg.norm(grid.centres(near) - p, axis=1)
            out[m] = near[np.lexsort((near[:, 2], near[:, 1], near[:, 0], d))[0]]
    return out


def reachable_space(grid: Grid, free: np.ndarray, seeds: np.ndarray) -> np.ndarray:
    """Voxels of ``free`` 26-connected to a seed voxel: ``grid.shape`` bool. ``free`` is the
    free space (reachable water) or the robot positions (reachable positions).

    ``seeds: (m, 3) int`` voxel indices (rows of -1 are ignored).
    """
    seeds = np.asarray(seeds, dtype=np.int64).reshape(-1, 3)
    seeds = seeds[np.all(seeds >= 0, axis=1)]
    labels, n = label(free)
    lut = np.zeros(n + 1, dtype=bool)
    lut[labels[seeds[:, 0], seeds[:, 1], seeds[:, 2]]] = True
    lut[0] = False
    return lut[labels]


def _distinct(a: np.ndarray) -> np.ndarray:
    """The distinct values of ``a (n,) int``, sorted (a sort, cheaper here than a hash)."""
    a = np.sort(a)
    return a[np.concatenate([[True], a[1:] != a[:-1]])] if len(a) else a


class ReachMap:
    """The reachable positions of a whole grid, one bit a voxel, built slab by slab.

    :mod:`verify.blocks` adds each slab's robot positions with the global id of its first
    piece: packed bits without a body (:meth:`add_bits`; the free space), or the slab's pieces
    of :mod:`verify.passage` (:meth:`add_body`); then, once every piece's component is known,
    :meth:`finish` says which are reachable. A slab's bits are made only when a question
    reaches its layers (:meth:`contains`, :meth:`cells_in`, ...): relabelling a slab
    (``scipy.ndimage.label`` gives the same labels to the same mask) and keeping the voxels of
    its reachable pieces is the costly part, and a verdict with few holes asks about few
    slabs. :meth:`count` and :meth:`digest` need no bits at all. The whole grid's answer, for
    any slab size.
    """

    def __init__(self, grid: Grid, body_radius: float, erosion: float):
        self.grid = grid
        self.body_radius = float(body_radius)
        self.erosion = float(erosion)
        # x0, packed positions or SlabBody, base (global id of the slab's piece 0), and for
        # packed positions each piece's voxel count.
        self._slabs: list[tuple[int, Any, int, np.ndarray | None]] = []
        self._starts = np.zeros(0, dtype=np.int64)
        self._bits: dict[int, np.ndarray] = {}   # slab index -> its reachable positions, packed
        self._comp = self._reach = None
        self._packed: np.ndarray | None = None

    def add_bits(self, x0: int, bits: np.ndarray, base: int, counts: np.ndarray) -> None:
        """A slab's robot positions from layer ``x0``, packed (``numpy.packbits`` along z);
        ``counts (n,) int``: the voxels of each of their 26-connected pieces, in label order."""
        self._slabs.append((x0, bits, base, np.asarray(counts, dtype=np.int64)))

    def add_body(self, x0: int, body, base: int) -> None:
        """A slab's robot positions in pieces (:class:`verify.passage.SlabBody`), from layer
        ``x0``."""
        self._slabs.append((x0, body, base, None))

    def finish(self, comp: np.ndarray, reach: np.ndarray) -> None:
        """``comp (pieces,)``: each piece's component; ``reach (components,) bool``."""
        self._comp, self._reach = comp, reach
        self._starts = np.array([x0 for x0, _, _, _ in self._slabs], dtype=np.int64)

    def _keep(self, s: int) -> np.ndarray:
        """Which pieces of slab ``s`` are reachable, ``(n,) bool``."""
        _, data, base, counts = self._slabs[s]
        n = len(counts) if counts is not None else data.n
        return self._reach[self._comp[base + np.arange(n)]] if n else np.zeros(0, dtype=bool)

    def count(self) -> int:
        """How many voxels are reachable positions: each slab's kept pieces' voxels, summed
        without making any slab's bits."""
        total = 0
        for s, (_, data, _, counts) in enumerate(self._slabs):
            keep = self._keep(s)
            if counts is not None:
                total += int(counts[keep].sum())
                continue
            total += int(data.whole_counts[keep].sum())
            # A partial voxel holds one row per piece: count each voxel once (rows ascend).
            flat = data.part_flat[keep[data.part_piece]]
            total += int(np.count_nonzero(np.diff(flat))) + 1 if len(flat) else 0
        return total

    def digest(self) -> str:
        """A SHA-1 of what fixes the reachable positions (each slab's pieces and which are
        kept): equal maps of one grid and slab split give equal digests, with no bits made."""
        h = hashlib.sha1(np.asarray(self.grid.shape, dtype=np.int64).tobytes())
        for s, (x0, data, _, counts) in enumerate(self._slabs):
            h.update(np.int64(x0).tobytes())
            parts = (data,) if counts is not None else (data.whole, data.whole_piece, data.part_flat,
                                                         data.part_piece)
            for a in parts:
                h.update(np.ascontiguousarray(a).tobytes())
            h.update(np.packbits(self._keep(s)).tobytes())
        return h.hexdigest()

    def _slab_bits(self, s: int) -> np.ndarray:
        """Slab ``s``'s reachable positions, ``(sx, ny, ceil(nz / 8)) uint8``, made once."""
        if self._packed is not None:
            x0 = int(self._starts[s])
            x1 = int(self._starts[s + 1]) if s + 1 < len(self._starts) else self.grid.shape[0]
            return self._packed[x0:x1]
        if s not in self._bits:
            _, ny, nz = self.grid.shape
            _, data, _, counts = self._slabs[s]
            keep = self._keep(s)
            if counts is None:                         # a slab's pieces (verify.passage)
                pos = data.pieces_of((len(data.whole), ny, nz), keep)
            else:
                lab, n = label(np.unpackbits(data, axis=2, count=nz).astype(bool))
                ok = np.zeros(n + 1, dtype=bool)
                ok[1:] = keep
                pos = ok[lab]
            self._bits[s] = np.packbits(pos, axis=2)
        return self._bits[s]

    def _layer(self, i: int) -> np.ndarray:
        """Layer ``i``'s reachable positions, ``(ny, ceil(nz / 8)) uint8``."""
        s = int(np.searchsorted(self._starts, i, side="right")) - 1
        return self._slab_bits(s)[i - int(self._starts[s])]

    def packed(self) -> np.ndarray:
        """Reachable positions, ``(nx, ny, ceil(nz / 8)) uint8`` (``numpy.packbits`` along z)."""
        if self._packed is None:
            nx, ny, nz = self.grid.shape
            out = np.zeros((nx, ny, (nz + 7) // 8), dtype=np.uint8)
            for s, (x0, _, _, _) in enumerate(self._slabs):
                bits = self._slab_bits(s)
                out[x0:x0 + len(bits)] = bits
            self._packed = out
            self._bits = {}
        return self._packed

    def contains(self, cells: np.ndarray) -> np.ndarray:
        """Whether each cell ``(n, 3) int`` (inside the grid) is a reachable position."""
        cells = np.asarray(cells, dtype=np.int64).reshape(-1, 3)
        byte = np.zeros(len(cells), dtype=np.uint8)
        if self._packed is not None:
            byte = self._packed[cells[:, 0], cells[:, 1], cells[:, 2] >> 3]
        elif len(cells):
            slab = np.searchsorted(self._starts, cells[:, 0], side="right") - 1
            for s in np.unique(slab).tolist():
                m = slab == s
                c = cells[m]
                byte[m] = self._slab_bits(s)[c[:, 0] - self._starts[s], c[:, 1], c[:, 2] >> 3]
        return ((byte >> (7 - (cells[:, 2] & 7)).astype(np.uint8)) & 1).astype(bool)

    def cells(self, step: int = 1, offset=0) -> np.ndarray:
        """The reachable positions on the sub-lattice of every ``step``-th cell per axis from
        ``offset`` (one int, or one per axis): ``(m, 3) int64`` grid indices, in C order."""
        nx, ny, nz = self.grid.shape
        ox, oy, oz = (np.broadcast_to(np.asarray(offset, dtype=np.int64), (3,)) % step).tolist()
        p = self.packed()
        out = []
        for i in range(ox, nx, step):
            layer = np.unpackbits(p[i], axis=1, count=nz).astype(bool)[oy::step, oz::step]
            j, k = np.nonzero(layer)
            if len(j):
                out.append(np.stack([np.full(len(j), i), j * step + oy, k * step + oz], axis=1))
        return np.concatenate(out).astype(np.int64) if out else np.zeros((0, 3), dtype=np.int64)

    def _layers(self, lo, hi):
        """The x layers of the index box ``lo <= index < hi`` (clipped to the grid), one at a
        time: ``(i, lo clipped, (ny', nz') bool)``, its reachable positions from that corner."""
        shape = np.asarray(self.grid.shape, dtype=np.int64)
        lo = np.clip(np.asarray(lo, dtype=np.int64), 0, shape)
        hi = np.clip(np.asarray(hi, dtype=np.int64), lo, shape)
        for i in range(int(lo[0]), int(hi[0])):
            layer = self._layer(i)[lo[1]:hi[1]]
            yield i, lo, np.unpackbits(layer, axis=1, count=int(shape[2]))[:, lo[2]:hi[2]].astype(bool)

    def count_in(self, lo, hi) -> int:
        """How many reachable positions have indices in ``lo <= index < hi`` (as
        :meth:`cells_in`), counted layer by layer."""
        return sum(int(bits.sum(dtype=np.int64)) for _, _, bits in self._layers(lo, hi))

    def cells_in(self, lo, hi) -> np.ndarray:
        """The reachable positions with indices in ``lo <= index < hi`` (``(3,)`` int each,
        clipped to the grid): ``(m, 3) int64``, in C order, gathered layer by layer."""
        out = []
        for i, lo_, bits in self._layers(lo, hi):
            j, k = np.nonzero(bits)
            if len(j):
                out.append(np.stack([np.full(len(j), i), j + lo_[1], k + lo_[2]], axis=1))
        return np.concatenate(out).astype(np.int64) if out else np.zeros((0, 3), dtype=np.int64)

    def blocks(self, step: int) -> tuple[np.ndarray, np.ndarray]:
        """The reachable positions as a coarse graph: the grid cut into blocks of ``step``
        cells per axis, each block's reachable positions split into their 26-connected pieces
        *within the block*, one node per piece (its voxel nearest the block's centre), and an
        edge between two pieces of neighbouring blocks that touch (two 26-neighbouring voxels).
        Two voxels are joined through the reachable positions exactly when their pieces are
        joined through the edges. Returns ``(cells (n, 3) int64, pairs (e, 2) int64)``, the
        nodes' voxels in the order of their pieces' labels and the edges between them.

        Works on the whole grid at once (a few bytes a voxel): for grids past
        :data:`BLOCKS_MAX_VOXELS` it returns no nodes."""
        from scipy import ndimage

        grid = self.grid
        if grid.size > BLOCKS_MAX_VOXELS:
            return np.zeros((0, 3), dtype=np.int64), np.zeros((0, 2), dtype=np.int64)
        nx, ny, nz = grid.shape
        pos = np.unpackbits(self.packed(), axis=2, count=nz).astype(bool)
        axes = [np.arange(n) // step for n in grid.shape]
        pieces = np.zeros(grid.shape, dtype=np.int32)
        base = 0
        structure = np.ones((3, 3, 3), dtype=bool)
        # Blocks of one parity class (block index mod 2 per axis) never touch, so one labelling
        # of all of them splits each block on its own.
        for px in (0, 1):
            for py in (0, 1):
                for pz in (0, 1):
                    mask = pos & ((axes[0] % 2) == px)[:, None, None] & ((axes[1] % 2) == py)[None, :, None] \
                        & ((axes[2] % 2) == pz)[None, None, :]
                    lab, n = ndimage.label(mask, structure=structure)
                    pieces[mask] = lab[mask] + base
                    base += n
        del pos
        keys = []
        for d, ax in [((a, b, c), ax) for a in (-1, 0, 1) for b in (-1, 0, 1) for c in (-1, 0, 1)
                      if (a, b, c) > (0, 0, 0) for ax in range(3) if (a, b, c)[ax]]:
            # Pairs (u, u + d) in two blocks cross a block face along some axis ``ax`` with
            # d[ax] != 0: only u on the last (d[ax] = 1) or first (-1) layer of a block there.
            src, dst = [], []
            for a, (o, n) in enumerate(zip(d, grid.shape)):
                if a == ax:
                    first = step - 1 if o > 0 else step
                    src.append(slice(first, n - max(0, o), step))
                    dst.append(slice(first + o, n - max(0, o) + o, step))
                else:
                    src.append(slice(max(0, -o), n - max(0, o)))
                    dst.append(slice(max(0, o), n - max(0, -o)))
            a, b = pieces[tuple(src)], pieces[tuple(dst)]
            m = (a > 0) & (b > 0) & (a != b)
            lo, hi = np.minimum(a[m], b[m]).astype(np.int64), np.maximum(a[m], b[m]).astype(np.int64)
            key = lo * (base + 1) + hi
            # Neighbouring voxels of one face give the same pair: drop repeats in a row first.
            if len(key):
                key = key[np.concatenate([[True], key[1:] != key[:-1]])]
            keys.append(_distinct(key))
        keys = _distinct(np.concatenate(keys)) if keys else np.zeros(0, dtype=np.int64)
        pairs = np.stack([keys // (base + 1) - 1, keys % (base + 1) - 1], axis=1)
        if not base:
            return np.zeros((0, 3), dtype=np.int64), pairs
        # Each piece's voxel nearest its block's centre (squared offset, in cells).
        off = [((np.arange(n) % step) - (step - 1) / 2.0) ** 2 for n in grid.shape]
        dist = (off[0][:, None, None] + off[1][None, :, None] + off[2][None, None, :]).astype(np.float32)
        cells = np.array(ndimage.minimum_position(dist, labels=pieces, index=np.arange(1, base + 1)),
                         dtype=np.int64).reshape(-1, 3)
        return cells, pairs

    def path(self, a: np.ndarray, b: np.ndarray, pad: int = 2) -> np.ndarray:
        """A shortest 26-connected chain of reachable positions from cell ``a (3,) int`` to
        cell ``b (3,) int``, searched inside their bounding box widened by ``pad`` cells:
        ``(m, 3) int64`` cells from ``a`` to ``b`` (both ends included; the steps weighted by
        their lengths in cells, 1, sqrt 2 or sqrt 3), or ``(0, 3)`` when either end is no
        reachable position or no chain stays in the box. Two cells of touching pieces of
        neighbouring :meth:`blocks` are always joined inside their two blocks, so a caller
        that follows the blocks' edges needs ``pad`` no wider than a block."""
        from scipy import sparse
        from scipy.sparse import csgraph

        a, b = (np.asarray(c, dtype=np.int64).reshape(3) for c in (a, b))
        shape = np.asarray(self.grid.shape, dtype=np.int64)
        lo = np.maximum(np.minimum(a, b) - pad, 0)
        hi = np.minimum(np.maximum(a, b) + pad + 1, shape)
        dims = hi - lo
        i, j, k = np.meshgrid(*[np.arange(lo[d], hi[d]) for d in range(3)], indexing="ij")
        cells = np.stack([i.ravel(), j.ravel(), k.ravel()], axis=1)
        ok = self.contains(cells).reshape(tuple(dims))
        if not (ok[tuple(a - lo)] and ok[tuple(b - lo)]):
            return np.zeros((0, 3), dtype=np.int64)
        node = np.full(tuple(dims), -1, dtype=np.int64)
        node[ok] = np.arange(int(ok.sum()))
        src, dst, w = [], [], []
        for d in [(x, y, z) for x in (-1, 0, 1) for y in (-1, 0, 1) for z in (-1, 0, 1) if (x, y, z) > (0, 0, 0)]:
            s = tuple(slice(max(0, -o), n - max(0, o)) for o, n in zip(d, dims))
            t = tuple(slice(max(0, o), n - max(0, -o)) for o, n in zip(d, dims))
            u, v = node[s], node[t]
            m = (u >= 0) & (v >= 0)
            src.append(u[m]), dst.append(v[m])
            w.append(np.full(int(m.sum()), math.sqrt(sum(abs(o) for o in d))))
        n = int(ok.sum())
        src, dst, w = np.concatenate(src), np.concatenate(dst), np.concatenate(w)
        g = sparse.coo_matrix((np.concatenate([w, w]), (np.concatenate([src, dst]), np.concatenate([dst, src]))),
                              shape=(n, n)).tocsr()
        start, end = int(node[tuple(a - lo)]), int(node[tuple(b - lo)])
        dist, pred = csgraph.dijkstra(g, indices=start, return_predecessors=True)
        if not np.isfinite(dist[end]):
            return np.zeros((0, 3), dtype=np.int64)
        chain = [end]
        while chain[-1] != start:
            chain.append(int(pred[chain[-1]]))
        where = np.argwhere(ok)   # node order is C order of ok, as argwhere's
        return where[chain[::-1]] + lo
