"""The voxel checks slab by slab: memory bounded by the slab, answers those of the whole grid.

The grid is cut along x (its slowest axis) into slabs of whole x layers, at most
``block_voxels`` cells each (at least one layer). Per slab the verifier builds free space,
coverage and line of sight, and labels three masks into 26-connected pieces: free space,
holes (free and not covered), line-of-sight holes (free and not seen). Then the slab is
dropped, keeping only its last layer of labels (the halo the next slab's face needs) and a
few numbers per piece. Nothing else crosses a slab face:

- Free space, coverage and sight are decided per voxel centre, from float64 centres that
  are the same in every slab (:class:`verify.grid.Window`); occupancy and sphere intervals
  are decided per z column, and a slab holds whole columns. So every voxel gets the answer
  the whole grid gives it.
- Components: a piece touching the previous slab's last layer is joined to each piece it
  meets there under 26-connectivity (the 9 neighbours across the face), and the union of
  these joins (a sparse graph's connected components) gives exactly the whole-grid
  components. Counts, index sums, bounding boxes and the first voxel of a component are
  sums, minima and maxima of its pieces', so the hole figures come out of one arithmetic
  (:func:`verify.holes.make_holes`) to the last bit; hole voxels are listed slab by slab,
  which along x is the whole grid's C order.
- Reachability: a free component is reachable when it holds a drop point's seed voxel; a
  hole is reachable when its free component is (any of its voxels names it). Seed voxels
  need the 3 x 3 x 3 cells around a point (more with a body wider than a cell), found on a
  small window of their own. With a body the robot positions (:mod:`verify.reach`: free
  voxels holding a sample (centre or sub-box centre, `verify.reach.BODY_LEVELS` halvings) whose clearance from rock and the sea surface is at least the erosion radius, decided per voxel) are labelled
  and joined across faces the same way, and kept one bit a voxel
  (:class:`verify.reach.ReachMap`, relabelled slab by slab once the joins are known).

Peak memory is about 20 bytes per slab voxel plus the hole voxels listed (16 bytes each)
plus Open3D's scene; the default slab, :data:`DEFAULT_BLOCK_VOXELS`, keeps the paper scene
at 1 m (8 M voxels) in one slab and a 1.2 km x 1.2 km x 200 m site at 1 m (288 M voxels)
in 18 slabs of a few hundred MB.
"""
from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage, sparse
from scipy.sparse import csgraph

from uwcover_verify.cover import covered_mask, sphere_columns
from uwcover_verify.geometry import Obstacles
from uwcover_verify.grid import Grid
from uwcover_verify.holes import HoleSet, label, make_holes
from uwcover_verify.reach import ReachMap, erosion_radius, robot_positions, seed_cells_near
from uwcover_verify.refine import refine_seen
from uwcover_verify.sight import SightStats, robots_touching, seen_mask

# 2^24 cells (16.8 M): about 350 MB of working arrays per slab.
DEFAULT_BLOCK_VOXELS = 1 << 24


def slabs(grid: Grid, block_voxels: int) -> list[tuple[int, int]]:
    """The x ranges ``[x0, x1)`` of the slabs: ``block_voxels`` cells each at most, but never
    less than one x layer."""
    if not block_voxels >= 1:
        raise ValueError(f"block_voxels must be >= 1, got {block_voxels!r}")
    nx, ny, nz = grid.shape
    step = max(1, int(block_voxels) // (ny * nz))
    return [(x0, min(nx, x0 + step)) for x0 in range(0, nx, step)]


@dataclass
class Scan:
    """What the voxel checks found over the whole grid (see :func:`scan`)."""

    grid: Grid
    slabs: list[tuple[int, int]]
    free_voxels: int
    reachable_voxels: int
    pockets: int                      # free components no drop point reaches
    ship_cells: np.ndarray            # (m, 3) int64 seed voxel per ship, -1 rows: none free
    robot_cells: np.ndarray           # (n, 3) int64 the robots' own voxels, -1 rows: none free
    robot_reachable: np.ndarray       # (n,) bool
    holes: HoleSet
    los_holes: HoleSet | None
    los_only_voxels: int              # covered and free but seen by no robot
    sight: SightStats | None
    timings: dict = field(default_factory=dict)
    # Robot positions (free space eroded by the body, verify.reach) a drop point reaches, and
    # the erosion radius [m]; the map of them, one bit a voxel.
    robot_voxels: int = 0
    erosion_m: float = 0.0
    reach: ReachMap | None = None
    # Line of sight under refinement (verify.refine): voxels near a surface whose centre is
    # seen and a sub-centre is not, ``(m, 3) int64`` grid indices, and those sub-centres [m].
    refined_cells: np.ndarray | None = None
    refined_witness: np.ndarray | None = None
    refined_checked: int = 0


class _Pieces:
    """26-connected pieces of one mask, slab by slab, and the joins across slab faces."""

    def __init__(self, grid: Grid, holes: bool):
        self.grid = grid
        self.holes = holes
        self.n = 0
        self.joins: list[np.ndarray] = []
        self.last: tuple[np.ndarray, int, int] | None = None  # last layer labels, base, x1
        self.counts: list[np.ndarray] = []
        if holes:
            self.sums, self.lo, self.hi, self.first, self.link = [], [], [], [], []
            self.cells: list[np.ndarray] = []
            self.piece: list[np.ndarray] = []

    def add(self, labels: np.ndarray, n: int, x0: int, free_labels: np.ndarray | None = None,
            free_base: int = 0) -> int:
        """Take one slab's labels (``(sx, ny, nz) int32``, ``n`` pieces) starting at layer
        ``x0``; for holes, ``free_labels`` of the same slab and their global base. Returns the
        global id of the slab's piece 1 (piece ``p`` is ``base + p - 1``)."""
        base = self.n
        if self.last is not None and self.last[2] == x0 and n:
            self.joins.append(_face_joins(self.last[0], self.last[1], labels[0], base))
        self.last = (labels[-1].copy(), base, x0 + labels.shape[0])
        self.n += n
        if not n:
            return base
        if not self.holes:
            self.counts.append(np.bincount(labels.reshape(-1), minlength=n + 1)[1:])
            return base
        _, ny, nz = labels.shape
        flat = np.flatnonzero(labels)                 # C order within the slab
        lab = labels.reshape(-1)[flat].astype(np.int64) - 1
        cells = np.empty((len(flat), 3), dtype=np.int32)
        for a, col in enumerate(np.unravel_index(flat, labels.shape)):
            cells[:, a] = col
        cells[:, 0] += x0
        self.counts.append(np.bincount(lab, minlength=n))
        self.sums.append(np.stack([np.bincount(lab, weights=cells[:, a], minlength=n)
                                   for a in range(3)], axis=1))
        boxes = ndimage.find_objects(labels)
        self.lo.append(np.array([[b[0].start + x0, b[1].start, b[2].start] for b in boxes], dtype=np.int64))
        self.hi.append(np.array([[b[0].stop + x0, b[1].stop, b[2].stop] for b in boxes], dtype=np.int64))
        _, first_at = np.unique(lab, return_index=True)
        # The slab starts at layer x0: its flat index plus x0 whole layers is the grid's.
        self.first.append(flat[first_at] + x0 * ny * nz)
        self.link.append(free_base + free_labels.reshape(-1)[flat[first_at]].astype(np.int64) - 1)
        self.cells.append(cells)
        self.piece.append(lab + base)
        return base

    def components(self) -> tuple[np.ndarray, int]:
        """The whole-grid component of each piece, ``(n,) int64``, and their number."""
        if not self.joins:
            return np.arange(self.n, dtype=np.int64), self.n
        pairs = np.concatenate(self.joins)
        graph = sparse.coo_matrix((np.ones(len(pairs), dtype=np.int8), (pairs[:, 0], pairs[:, 1])),
                                  shape=(self.n, self.n))
        k, comp = csgraph.connected_components(graph, directed=False)
        return comp.astype(np.int64), int(k)

    def hole_set(self, free_comp: np.ndarray, free_reach: np.ndarray) -> HoleSet:
        """The holes, as :func:`verify.holes.find_holes` gives them on the whole grid."""
        grid = self.grid
        if self.n == 0:
            return HoleSet(grid, [], np.zeros((0, 3), dtype=np.int32), np.zeros(0, dtype=np.int32))
        comp, k = self.components()
        counts = np.zeros(k, dtype=np.int64)
        np.add.at(counts, comp, np.concatenate(self.counts))
        sums = np.zeros((k, 3), dtype=np.float64)
        piece_sums = np.concatenate(self.sums)
        lo = np.full((k, 3), np.iinfo(np.int64).max, dtype=np.int64)
        hi = np.full((k, 3), -1, dtype=np.int64)
        piece_lo, piece_hi = np.concatenate(self.lo), np.concatenate(self.hi)
        for a in range(3):
            # Sums of integer indices: exact in float64 far past any grid (2^53).
            np.add.at(sums[:, a], comp, piece_sums[:, a])
            np.minimum.at(lo[:, a], comp, piece_lo[:, a])
            np.maximum.at(hi[:, a], comp, piece_hi[:, a])
        first = np.full(k, np.iinfo(np.int64).max, dtype=np.int64)
        np.minimum.at(first, comp, np.concatenate(self.first))
        reach = np.zeros(k, dtype=bool)
        # Every piece of a hole lies in the hole's one free component: any piece decides.
        reach[comp] = free_reach[free_comp[np.concatenate(self.link)]]
        holes, rank = make_holes(grid, counts, sums, lo, hi, first, reach)
        cells = np.concatenate(self.cells)
        component = rank[comp[np.concatenate(self.piece)]].astype(np.int32)
        return HoleSet(grid, holes, cells, component)


def _face_joins(a: np.ndarray, base_a: int, b: np.ndarray, base_b: int) -> np.ndarray:
    """Pairs of global piece ids that touch across a slab face under 26-connectivity:
    ``a``: the last layer's labels of one slab, ``b``: the first layer's of the next (both
    ``(ny, nz) int32``, 0 background). ``(k, 2) int64``, each pair once."""
    ny, nz = a.shape
    pa, pb = [], []
    for dj in (-1, 0, 1):
        for dk in (-1, 0, 1):
            # (j, k) in a meets (j + dj, k + dk) in b.
            sa = a[max(0, -dj):ny - max(0, dj), max(0, -dk):nz - max(0, dk)]
            sb = b[max(0, dj):ny - max(0, -dj), max(0, dk):nz - max(0, -dk)]
            both = (sa > 0) & (sb > 0)
            pa.append(sa[both])
            pb.append(sb[both])
    la = np.concatenate(pa).astype(np.int64)
    lb = np.concatenate(pb).astype(np.int64)
    if not len(la):
        return np.zeros((0, 2), dtype=np.int64)
    width = int(lb.max()) + 1
    key = la * width + lb
    span = (int(la.max()) + 1) * width
    # Few pieces on a face (open water: one): a table is cheaper than sorting the pairs.
    key = np.flatnonzero(np.bincount(key, minlength=span)) if span <= 4 * len(key) + 1024 else np.unique(key)
    return np.stack([key // width + base_a - 1, key % width + base_b - 1], axis=1)


def scan(grid: Grid, obstacles: Obstacles, centers: np.ndarray, radii: np.ndarray,
         ships: np.ndarray, *, los: bool = True, block_voxels: int = DEFAULT_BLOCK_VOXELS,
         cull: bool = True, body_radius: float = 0.0,
         progress: Callable[[str, float], None] | None = None) -> Scan:
    """Free space, coverage, line of sight, reachability and holes over ``grid``, slab by
    slab (see the module docstring).

    ``centers (n, 3)`` [m], ``radii (n,)`` [m]: the placed robots; ``ships (m, 3)`` [m]: the
    drop points. ``block_voxels``: cells per slab at most (at least one x layer is taken).
    ``cull``: line-of-sight culling (:mod:`verify.sight`), same answer either way.
    ``body_radius`` [m]: the robot's, for the reachable positions (:mod:`verify.reach`): a
    free component is reachable water when it holds a drop point's seed among the robot
    positions, and those the seed reaches are kept in ``reach``.
    """
    say = progress or (lambda stage, fraction: None)
    centers = np.asarray(centers, dtype=float).reshape(-1, 3)
    radii = np.asarray(radii, dtype=float).reshape(-1)
    timings = {k: 0.0 for k in ("free_space_s", "coverage_s", "line_of_sight_s", "labels_s",
                                "reachability_s")}
    clock = [time.perf_counter()]

    def lap(name: str) -> None:
        now = time.perf_counter()
        timings[name] += now - clock[0]
        clock[0] = now

    say("reachability", 0.0)
    erosion = erosion_radius(body_radius, grid.spacing)
    ship_cells = seed_cells_near(grid, obstacles, ships, erosion)
    robot_cells = seed_cells_near(grid, obstacles, centers, erosion)
    lap("reachability_s")
    parts = slabs(grid, block_voxels)
    # Robots whose sphere may hold a cell of slab [x0, x1): the grid's own (widened) range.
    xr = np.array([grid.index_range(0, c[0] - r, c[0] + r) for c, r in zip(centers, radii)],
                  dtype=np.int64).reshape(-1, 2)
    touches = robots_touching(obstacles, centers, radii) if los else None
    free_p = _Pieces(grid, holes=False)
    # Robot positions: their own pieces when the body erodes the free space, else the free ones.
    body_p = _Pieces(grid, holes=False) if erosion > 0 else free_p
    reach_map = ReachMap(grid, body_radius, erosion)
    ship_body = np.full(len(ship_cells), -1, dtype=np.int64)
    hole_p = _Pieces(grid, holes=True)
    los_p = _Pieces(grid, holes=True) if los else None
    ship_free = np.full(len(ship_cells), -1, dtype=np.int64)
    robot_free = np.full(len(robot_cells), -1, dtype=np.int64)  # robot positions' pieces
    free_voxels = los_only = 0
    refined_cells: list[np.ndarray] = []
    refined_witness: list[np.ndarray] = []
    refined_checked = 0
    sight = SightStats() if los else None
    quiet: set[int] = set()
    for b, (x0, x1) in enumerate(parts):
        win = grid.window(x0, x1)
        frac = b / len(parts)
        say("obstacles", frac)
        free = ~obstacles.solid_grid(win)
        free_voxels += int(np.count_nonzero(free))
        lap("free_space_s")
        say("coverage", frac)
        mine = np.flatnonzero((xr[:, 0] < x1) & (xr[:, 1] >= x0))
        # Each sphere's columns on this slab, shared by coverage and line of sight while they
        # fit about 2 bytes a slab voxel (past that each works them out again, one at a time).
        columns, kept = {}, 0
        for i in mine:
            if kept > win.size // 8:
                break
            cols = sphere_columns(win, centers[i], radii[i])
            columns[int(i)] = cols
            kept += 0 if cols is None else cols.klo.size
        covered = covered_mask(win, centers[mine], radii[mine],
                               {k: columns[int(i)] for k, i in enumerate(mine) if int(i) in columns})
        lap("coverage_s")
        free_lab, nf = label(free)
        fbase = free_p.add(free_lab, nf, x0)
        if erosion > 0:
            lap("labels_s")
            body = robot_positions(win, obstacles, free, erosion)
            lap("reachability_s")
            body_lab, nb = label(body)
            bbase = body_p.add(body_lab, nb, x0)
        else:
            body, body_lab, bbase = free, free_lab, fbase
        reach_map.add(x0, body, bbase)
        for cells, out, lab, base in ((ship_cells, ship_free, free_lab, fbase),
                                      (robot_cells, robot_free, body_lab, bbase),
                                      (ship_cells, ship_body, body_lab, bbase)):
            inside = np.flatnonzero((cells[:, 0] >= x0) & (cells[:, 0] < x1))
            if len(inside):
                c = cells[inside]
                out[inside] = base + lab[c[:, 0] - x0, c[:, 1], c[:, 2]].astype(np.int64) - 1
        del body, body_lab
        hole_lab, nh = label(free & ~covered)
        hole_p.add(hole_lab, nh, x0, free_lab, fbase)
        del hole_lab
        lap("labels_s")
        if los:
            seen, st = seen_mask(win, free, covered, centers, radii, obstacles, cull=cull, robots=mine,
                                 touches=touches, columns=columns,
                                 progress=lambda f: say("line of sight", (b + f) / len(parts)))
            sight.rays += st.rays
            quiet |= st.quiet
            seen, ref = refine_seen(win, free, seen, centers, radii, obstacles, covered=covered)
            sight.rays += ref.rays
            refined_checked += ref.checked
            if len(ref.cells):
                refined_cells.append(ref.cells + win.offset)
                refined_witness.append(ref.witness)
            los_only += int(np.count_nonzero(covered & free & ~seen))
            lap("line_of_sight_s")
            los_lab, nl = label(free & ~seen)
            del seen
            los_p.add(los_lab, nl, x0, free_lab, fbase)
            del los_lab
            lap("labels_s")
        del free, covered, free_lab, columns
    if los:
        say("line of sight", 1.0)
        sight.quiet = quiet
        sight.robots_without_rays = len(quiet)
    free_comp, k = free_p.components()
    free_counts = np.zeros(k, dtype=np.int64)
    if free_p.n:
        np.add.at(free_counts, free_comp, np.concatenate(free_p.counts))
    reach = np.zeros(k, dtype=bool)
    # A ship's seed is a robot position; the free component holding it is reachable water.
    seeded = ship_free[ship_free >= 0]
    reach[free_comp[seeded]] = True
    if erosion > 0:
        body_comp, kb = body_p.components()
        body_counts = np.zeros(kb, dtype=np.int64)
        if body_p.n:
            np.add.at(body_counts, body_comp, np.concatenate(body_p.counts))
        body_reach = np.zeros(kb, dtype=bool)
        body_reach[body_comp[ship_body[ship_body >= 0]]] = True
    else:
        body_comp, body_counts, body_reach = free_comp, free_counts, reach
    reach_map.finish(body_comp, body_reach)
    # A robot is reachable when the robot position standing for it is (its seed, as a ship's).
    robot_reachable = np.zeros(len(robot_cells), dtype=bool)
    ok = robot_free >= 0
    robot_reachable[ok] = body_reach[body_comp[robot_free[ok]]]
    lap("reachability_s")
    holes = hole_p.hole_set(free_comp, reach)
    los_holes = los_p.hole_set(free_comp, reach) if los else None
    lap("labels_s")
    return Scan(grid=grid, slabs=parts, free_voxels=free_voxels,
                reachable_voxels=int(free_counts[reach].sum()), pockets=int(np.count_nonzero(~reach)),
                ship_cells=ship_cells, robot_cells=robot_cells, robot_reachable=robot_reachable,
                holes=holes, los_holes=los_holes, los_only_voxels=los_only, sight=sight,
                timings=timings, robot_voxels=int(body_counts[body_reach].sum()), erosion_m=erosion,
                reach=reach_map,
                refined_cells=np.concatenate(refined_cells) if refined_cells else np.zeros((0, 3), dtype=np.int64),
                refined_witness=np.concatenate(refined_witness) if refined_witness else np.zeros((0, 3)),
                refined_checked=refined_checked)
