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
  voxels holding an open leaf, a sub-box of `verify.reach.BODY_LEVELS` halvings whose centre's
  clearance from rock and the sea surface is at least the erosion radius) are split into
  pieces joined leaf by leaf (:mod:`verify.passage`), joined across faces the same way (leaf
  by leaf where a partial voxel lies on the face), and kept per slab
  (:class:`verify.reach.ReachMap`, relabelled slab by slab once the joins are known).

Each slab is one call of :func:`scan_slab`, a pure function of the inputs all slabs share
(:class:`SlabInputs`) and its x range, returning its pieces (:class:`Pieces`: the first and
last layer of labels, the figures per piece, the hole voxels) and its robot positions one
bit a voxel; :func:`scan` joins them in slab order. So the slabs can run anywhere, in any
order: on a Dask cluster (:mod:`verify.distributed`) the verdict is the same.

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
from uwcover_verify.passage import Face, SlabBody, face_joins, piece_radius, slab_body
from uwcover_verify.reach import ReachMap, erosion_radius, seed_cells_near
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
    # Every failing point [m] with its refined cell (an index of refined_cells) and whether
    # a cell's points are all listed (verify.refine.Refinement).
    refined_points: np.ndarray | None = None
    refined_point_cell: np.ndarray | None = None
    refined_complete: np.ndarray | None = None


@dataclass
class Pieces:
    """One mask's 26-connected pieces on one slab: all the joins across its faces need,
    with the slab's own piece ids (piece ``p`` is label ``p + 1``); made where the slab is
    worked (:func:`pieces`), joined in slab order (:class:`_Pieces`)."""

    n: int
    head: np.ndarray                  # (ny, nz) labels of the slab's first layer (uint8 .. uint32)
    tail: np.ndarray                  # (ny, nz) labels of its last layer
    counts: np.ndarray | None = None  # (n,) int64 voxels a piece
    # Holes only: index sums (n, 3) float64, boxes (n, 3) int64 [lo, hi), the first voxel's
    # grid-flat index (n,) int64, the free piece (slab id) holding it, and every voxel's
    # grid indices (m, 3) int32 in C order with its piece (m,) int64.
    sums: np.ndarray | None = None
    lo: np.ndarray | None = None
    hi: np.ndarray | None = None
    first: np.ndarray | None = None
    link: np.ndarray | None = None
    cells: np.ndarray | None = None
    piece: np.ndarray | None = None


def pieces(labels: np.ndarray, n: int, x0: int, free_labels: np.ndarray | None = None) -> Pieces:
    """The summary of one slab's labels (``(sx, ny, nz) int32``, ``n`` pieces) starting at
    layer ``x0``; with ``free_labels`` (the same slab's free-space labels) a hole mask's,
    with each piece's voxels and the free piece holding it."""
    # The faces in the smallest unsigned type that holds the labels: what crosses the network
    # per slab on a cluster (a face of open water is one piece: a byte a cell, not four).
    face = np.min_scalar_type(n)
    out = Pieces(n, labels[0].astype(face), labels[-1].astype(face))
    if not n:
        return out
    if free_labels is None:
        out.counts = np.bincount(labels.reshape(-1), minlength=n + 1)[1:]
        return out
    _, ny, nz = labels.shape
    flat = np.flatnonzero(labels)                 # C order within the slab
    lab = labels.reshape(-1)[flat].astype(np.int64) - 1
    cells = np.empty((len(flat), 3), dtype=np.int32)
    for a, col in enumerate(np.unravel_index(flat, labels.shape)):
        cells[:, a] = col
    cells[:, 0] += x0
    out.counts = np.bincount(lab, minlength=n)
    out.sums = np.stack([np.bincount(lab, weights=cells[:, a], minlength=n) for a in range(3)], axis=1)
    boxes = ndimage.find_objects(labels)
    out.lo = np.array([[b[0].start + x0, b[1].start, b[2].start] for b in boxes], dtype=np.int64)
    out.hi = np.array([[b[0].stop + x0, b[1].stop, b[2].stop] for b in boxes], dtype=np.int64)
    _, first_at = np.unique(lab, return_index=True)
    # The slab starts at layer x0: its flat index plus x0 whole layers is the grid's.
    out.first = flat[first_at] + x0 * ny * nz
    out.link = free_labels.reshape(-1)[flat[first_at]].astype(np.int64) - 1
    out.cells, out.piece = cells, lab
    return out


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

    def add(self, p: Pieces, x0: int, x1: int, free_base: int = 0) -> int:
        """Take one slab's pieces (layers ``[x0, x1)``, the slabs in order); for holes, the
        global id of the slab's first free piece. Returns the global id of the slab's piece
        1 (piece ``p`` is ``base + p - 1``)."""
        base = self.n
        if self.last is not None and self.last[2] == x0 and p.n:
            self.joins.append(_face_joins(self.last[0], self.last[1], p.head, base))
        self.last = (p.tail, base, x1)
        self.n += p.n
        if not p.n:
            return base
        self.counts.append(p.counts)
        if not self.holes:
            return base
        self.sums.append(p.sums)
        self.lo.append(p.lo)
        self.hi.append(p.hi)
        self.first.append(p.first)
        self.link.append(free_base + p.link)
        self.cells.append(p.cells)
        self.piece.append(p.piece + base)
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
    ``(ny, nz)`` integer labels, 0 background). ``(k, 2) int64``, each pair once."""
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


class _BodyPieces:
    """The robot positions' pieces (:mod:`verify.passage`), slab by slab, and the joins across
    slab faces: the one-node voxels voxel by voxel (:func:`_face_joins`), the pairs with a
    partial voxel leaf by leaf (:func:`verify.passage.face_joins`)."""

    def __init__(self, grid: Grid, erosion: float, slack: float):
        self.grid, self.erosion, self.slack = grid, erosion, slack
        self.n = 0
        self.joins: list[np.ndarray] = []
        self.last: tuple[Face, int, int] | None = None

    def add(self, b: SlabBody, x0: int, x1: int) -> int:
        """Take one slab's pieces (the slabs in order); the global id of its piece 0."""
        base = self.n
        if self.last is not None and self.last[2] == x0 and b.n:
            tail, tbase = self.last[0], self.last[1]
            self.joins.append(_face_joins(tail.whole, tbase, b.head.whole, base))
            self.joins.append(face_joins(tail, tbase, b.head, base, self.grid.axis(2),
                                         float(self.grid.spacing[2]),
                                         piece_radius(self.erosion, self.grid.spacing), self.slack))
        self.last = (b.tail, base, x1)
        self.n += b.n
        return base

    components = _Pieces.components


@dataclass
class SlabInputs:
    """What every slab's work reads, the same for all slabs: sent once to each worker of a
    cluster (:mod:`verify.distributed`), never with each slab.

    ``centers (n, 3)`` [m], ``radii (n,)`` [m]: the placed robots; ``xr (n, 2) int64``: the x
    layers each sphere may reach; ``touches``: :func:`verify.sight.robots_touching`, or
    ``None`` without line of sight; ``erosion`` [m]: :func:`verify.reach.erosion_radius`;
    ``seeds``: the seed voxels ``(m, 3) int64`` whose pieces are looked up, as (name, cells,
    mask, points) with mask ``"free"`` or ``"body"`` and the points ``(m, 3)`` [m] they stand
    for (in a partial voxel the piece is the one of the point's leaf, :mod:`verify.passage`).
    """

    grid: Grid
    obstacles: Obstacles
    centers: np.ndarray
    radii: np.ndarray
    xr: np.ndarray
    touches: np.ndarray | None
    erosion: float
    los: bool
    cull: bool
    seeds: tuple[tuple[str, np.ndarray, str, np.ndarray], ...]


@dataclass
class SlabResult:
    """One slab's answers (:func:`scan_slab`): its pieces per mask, its robot positions one
    bit a voxel, its seeds' pieces and its counts; nothing the size of the slab but the bits."""

    x0: int
    x1: int
    free: Pieces
    body: SlabBody | None             # None: no erosion, the robot positions are the free space
    holes: Pieces
    los_holes: Pieces | None
    body_bits: np.ndarray | None      # no erosion: the free space, packed (numpy.packbits along z)
    seeds: dict                       # name -> (indices into its cells (k,), slab labels (k,) int64)
    free_voxels: int = 0
    los_only: int = 0
    rays: int = 0
    quiet: set = field(default_factory=set)
    refined_cells: np.ndarray | None = None
    refined_witness: np.ndarray | None = None
    refined_checked: int = 0
    refined_points: np.ndarray | None = None       # (p, 3) [m] every failing point
    refined_point_cell: np.ndarray | None = None   # (p,) its refined cell (slab order)
    refined_complete: np.ndarray | None = None     # (m,) all of a cell's points listed
    timings: dict = field(default_factory=dict)


def scan_slab(s: SlabInputs, x0: int, x1: int,
              progress: Callable[[str, float], None] | None = None) -> SlabResult:
    """Free space, coverage, robot positions, line of sight and their pieces on the slab of
    x layers ``[x0, x1)``; a pure function of ``s`` and the range, so a slab gives the same
    answer in any process. ``progress(stage, fraction of this slab)``."""
    say = progress or (lambda stage, fraction: None)
    grid, obstacles, centers, radii = s.grid, s.obstacles, s.centers, s.radii
    timings = {k: 0.0 for k in ("free_space_s", "coverage_s", "line_of_sight_s", "labels_s",
                                "reachability_s")}
    clock = [time.perf_counter()]

    def lap(name: str) -> None:
        now = time.perf_counter()
        timings[name] += now - clock[0]
        clock[0] = now

    win = grid.window(x0, x1)
    say("obstacles", 0.0)
    free = ~obstacles.solid_grid(win)
    free_voxels = int(np.count_nonzero(free))
    lap("free_space_s")
    say("coverage", 0.0)
    mine = np.flatnonzero((s.xr[:, 0] < x1) & (s.xr[:, 1] >= x0))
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
    free_p = pieces(free_lab, nf, x0)
    # Each seed's piece: its voxel's free piece, or with a body the robot positions' piece
    # standing for its point (verify.passage); -1 where there is none.
    seeds, asked = {}, []
    for name, cells, mask, points in s.seeds:
        inside = np.flatnonzero((cells[:, 0] >= x0) & (cells[:, 0] < x1))
        c = cells[inside]
        if mask == "free" or s.erosion <= 0:
            seeds[name] = (inside, free_lab[c[:, 0] - x0, c[:, 1], c[:, 2]].astype(np.int64) - 1)
        else:
            asked.append((name, inside, c - np.array([x0, 0, 0]), points[inside]))
    body_p, bits = None, None
    if s.erosion > 0:
        lap("labels_s")
        body_p, found = slab_body(win, obstacles, free, s.erosion, [(c, p) for _, _, c, p in asked])
        for (name, inside, _, _), piece in zip(asked, found):
            seeds[name] = (inside, piece)
        lap("reachability_s")
    else:
        bits = np.packbits(free, axis=2)
    hole_lab, nh = label(free & ~covered)
    hole_p = pieces(hole_lab, nh, x0, free_lab)
    del hole_lab
    lap("labels_s")
    out = SlabResult(x0, x1, free_p, body_p, hole_p, None, bits, seeds, free_voxels=free_voxels)
    if s.los:
        seen, st = seen_mask(win, free, covered, centers, radii, obstacles, cull=s.cull, robots=mine,
                             touches=s.touches, columns=columns,
                             progress=lambda f: say("line of sight", f))
        seen, ref = refine_seen(win, free, seen, centers, radii, obstacles, covered=covered)
        out.rays, out.quiet, out.refined_checked = st.rays + ref.rays, st.quiet, ref.checked
        out.refined_cells, out.refined_witness = ref.cells + win.offset, ref.witness
        out.refined_points, out.refined_point_cell, out.refined_complete = ref.points, ref.point_cell, ref.complete
        out.los_only = int(np.count_nonzero(covered & free & ~seen))
        lap("line_of_sight_s")
        los_lab, nl = label(free & ~seen)
        del seen
        out.los_holes = pieces(los_lab, nl, x0, free_lab)
        del los_lab
        lap("labels_s")
    out.timings = timings
    return out


def slab_inputs(grid: Grid, obstacles: Obstacles, centers: np.ndarray, radii: np.ndarray,
                ships: np.ndarray, *, los: bool = True, cull: bool = True,
                body_radius: float = 0.0) -> SlabInputs:
    """What every slab of :func:`scan` reads (its arguments, those of :func:`scan`)."""
    centers = np.asarray(centers, dtype=float).reshape(-1, 3)
    radii = np.asarray(radii, dtype=float).reshape(-1)
    erosion = erosion_radius(body_radius, grid.spacing)
    ship_cells = seed_cells_near(grid, obstacles, ships, erosion)
    robot_cells = seed_cells_near(grid, obstacles, centers, erosion)
    # Robots whose sphere may hold a cell of slab [x0, x1): the grid's own (widened) range.
    xr = np.array([grid.index_range(0, c[0] - r, c[0] + r) for c, r in zip(centers, radii)],
                  dtype=np.int64).reshape(-1, 2)
    touches = robots_touching(obstacles, centers, radii) if los else None
    return SlabInputs(grid, obstacles, centers, radii, xr, touches, erosion, los, cull,
                      (("ship_free", ship_cells, "free", ships), ("robot_body", robot_cells, "body", centers),
                       ("ship_body", ship_cells, "body", ships)))


def scan(grid: Grid, obstacles: Obstacles, centers: np.ndarray, radii: np.ndarray,
         ships: np.ndarray, *, los: bool = True, block_voxels: int = DEFAULT_BLOCK_VOXELS,
         cull: bool = True, body_radius: float = 0.0,
         progress: Callable[[str, float], None] | None = None, client=None) -> Scan:
    """Free space, coverage, line of sight, reachability and holes over ``grid``, slab by
    slab (see the module docstring).

    ``centers (n, 3)`` [m], ``radii (n,)`` [m]: the placed robots; ``ships (m, 3)`` [m]: the
    drop points. ``block_voxels``: cells per slab at most (at least one x layer is taken).
    ``cull``: line-of-sight culling (:mod:`verify.sight`), same answer either way.
    ``body_radius`` [m]: the robot's, for the reachable positions (:mod:`verify.reach`): a
    free component is reachable water when it holds a drop point's seed among the robot
    positions, and those the seed reaches are kept in ``reach``.
    ``client``: a ``distributed.Client``: the slabs run as its tasks
    (:mod:`verify.distributed`), the joins here; the same answer.
    """
    say = progress or (lambda stage, fraction: None)
    centers = np.asarray(centers, dtype=float).reshape(-1, 3)
    radii = np.asarray(radii, dtype=float).reshape(-1)
    timings = {k: 0.0 for k in ("free_space_s", "coverage_s", "line_of_sight_s", "labels_s",
                                "reachability_s", "joins_s", "slab_work_s")}
    clock = [time.perf_counter()]

    def lap(name: str) -> None:
        now = time.perf_counter()
        timings[name] += now - clock[0]
        clock[0] = now

    say("reachability", 0.0)
    inputs = slab_inputs(grid, obstacles, centers, radii, ships, los=los, cull=cull,
                         body_radius=body_radius)
    erosion = inputs.erosion
    ship_cells, robot_cells = inputs.seeds[0][1], inputs.seeds[1][1]
    parts = slabs(grid, block_voxels)
    free_p = _Pieces(grid, holes=False)
    # Robot positions: their own pieces when the body erodes the free space, else the free ones.
    body_p = _BodyPieces(grid, erosion, obstacles.cull_slack if len(obstacles) else 0.0) \
        if erosion > 0 else free_p
    reach_map = ReachMap(grid, body_radius, erosion)
    found = {"ship_free": np.full(len(ship_cells), -1, dtype=np.int64),
             "robot_body": np.full(len(robot_cells), -1, dtype=np.int64),  # robot positions' pieces
             "ship_body": np.full(len(ship_cells), -1, dtype=np.int64)}
    hole_p = _Pieces(grid, holes=True)
    los_p = _Pieces(grid, holes=True) if los else None
    free_voxels = los_only = 0
    refined_cells: list[np.ndarray] = []
    refined_witness: list[np.ndarray] = []
    refined_points: list[np.ndarray] = []
    refined_point_cell: list[np.ndarray] = []
    refined_complete: list[np.ndarray] = []
    refined_checked = 0
    sight = SightStats() if los else None
    quiet: set[int] = set()
    lap("reachability_s")
    if client is None:
        done = (scan_slab(inputs, x0, x1, lambda stage, f, b=b: say(stage, (b + f) / len(parts)))
                for b, (x0, x1) in enumerate(parts))
    else:
        from uwcover_verify.distributed import map_slabs

        done = map_slabs(client, inputs, parts, say)
    start = time.perf_counter()
    for r in done:  # in slab order, whichever process worked them
        clock[0] = time.perf_counter()
        for name, t in r.timings.items():
            timings[name] += t
        timings["slab_work_s"] += sum(r.timings.values())
        free_voxels += r.free_voxels
        fbase = free_p.add(r.free, r.x0, r.x1)
        if r.body is not None:
            bbase = body_p.add(r.body, r.x0, r.x1)
            reach_map.add_body(r.x0, r.body, bbase)
        else:
            bbase = fbase
            reach_map.add_bits(r.x0, r.body_bits, bbase, r.free.counts)
        for name, (inside, piece) in r.seeds.items():
            found[name][inside] = np.where(piece >= 0, (fbase if name == "ship_free" else bbase) + piece, -1)
        hole_p.add(r.holes, r.x0, r.x1, fbase)
        if los:
            sight.rays += r.rays
            quiet |= r.quiet
            refined_checked += r.refined_checked
            if len(r.refined_cells):
                refined_points.append(r.refined_points)
                refined_point_cell.append(r.refined_point_cell + sum(len(c) for c in refined_cells))
                refined_complete.append(r.refined_complete)
                refined_cells.append(r.refined_cells)
                refined_witness.append(r.refined_witness)
            los_only += r.los_only
            los_p.add(r.los_holes, r.x0, r.x1, fbase)
        lap("joins_s")
        del r
    # The slabs' wall time, their work summed (in whichever processes) and the joins here
    # (within that wall): what a cluster spreads and what it cannot.
    timings["slabs_wall_s"] = time.perf_counter() - start
    ship_free, robot_free, ship_body = found["ship_free"], found["robot_body"], found["ship_body"]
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
        body_reach = np.zeros(kb, dtype=bool)
        body_reach[body_comp[ship_body[ship_body >= 0]]] = True
    else:
        body_comp, body_reach = free_comp, reach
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
                timings=timings, robot_voxels=reach_map.count(), erosion_m=erosion,
                reach=reach_map,
                refined_cells=np.concatenate(refined_cells) if refined_cells else np.zeros((0, 3), dtype=np.int64),
                refined_witness=np.concatenate(refined_witness) if refined_witness else np.zeros((0, 3)),
                refined_checked=refined_checked,
                refined_points=np.concatenate(refined_points) if refined_points else np.zeros((0, 3)),
                refined_point_cell=np.concatenate(refined_point_cell) if refined_point_cell else np.zeros(0, dtype=np.int64),
                refined_complete=np.concatenate(refined_complete) if refined_complete else np.zeros(0, dtype=bool))
