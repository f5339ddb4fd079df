"""Water no robot position sees, shown by pairs of boxes: a proof that scales past a search.

:func:`verify.sight.unobservable_cells` shows a voxel unobservable by casting a ray from every
reachable position within range. Behind a slit (a pit under tidal flats, a fjord) that is
10^5 positions for each of thousands of voxels, and the search runs out of its budget: the
water is *not shown* unobservable and fails the verdict however many robots are sent.

Here the same statement is proved for sets at once. Targets (the voxels asked) and observers
(the reachable positions) go into two octrees over their Morton codes; a node holds the
tight box of its cells' centres (centre ``c``, half extents ``e`` per axis). Every segment
from a point of box ``A`` to a point of box ``B`` is at parameter ``s`` a point of the box
``(1 - s) A + s B`` (centre ``(1 - s) c_A + s c_B``, half extents ``(1 - s) e_A + s e_B``).
So when that box lies wholly in rock for some ``s``, every segment between the two sets
crosses rock: the pair is *blocked*. Rock is read from :class:`SolidMap` s, grids of cells
shown inside an obstacle throughout (centre inside, and farther from every surface than the
cell's half diagonal plus float32's slack), with a summed-volume table so a box costs eight
lookups: fine maps around the targets, where the rock that hides a pit lies, and one coarse
map over the range. A pair whose boxes lie farther apart than the range is out of range. Any
other pair is split (the node with the larger box; one cell is never split) down to pairs of
few cells, where the line-of-sight rule itself is asked: one occlusion ray a pair of cells
(:func:`verify.sight.segments_blocked`). A clear ray shows the target observable and ends
every pair it is in.

The answer is the exhaustive search's, never a guess: a target is *unobservable* only when
every pair it is in was shown blocked or out of range. Past ``budget`` rays and pairs the
targets still in open pairs are *not shown*, and count as observable. Deterministic: the
trees, the maps, the order of the pairs and the budget depend on the cells alone.
"""
from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np

from uwcover_verify.reach import clearance

#: Rays and pair tests one proof may make, at most.
PROOF_QUERIES = 50_000_000
#: Pairs of nodes with at most this many pairs of cells are asked cell by cell (one ray each).
RAY_PAIRS = 64
#: Where the box of rock is sought on the way from a target to an observer: this many even
#: steps, and these distances [m] past each end's box (the rock that hides a pit is next to it).
EVEN_SAMPLES = 8
END_STEPS = (0.25, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0, 12.0, 16.0)
#: Pairs handled at once.
PAIR_BATCH = 1 << 15
#: Fine maps: one per tile of this many voxels an edge holding targets, grown by FINE_MARGIN
#: voxels, cells of 1 / FINE_DIVISIONS voxel.
FINE_TILE = 16
FINE_MARGIN = 4
FINE_DIVISIONS = 4
#: Fine maps at most (about 4.5 MB each); past it the tiles holding most targets get them and
#: the others the coarse map alone (fewer pairs shown blocked, never a wrong one).
FINE_TILES = 64
#: A rock map is first asked in blocks of this many cells an edge.
BLOCK_CELLS = 32
#: The coarse map's cells at most (its cells double until it fits).
COARSE_CELLS = 1 << 24
#: Boxes asked of the maps at once (each box's answer is its own; the pieces' arrays, a few
#: hundred kB, stay in cache).
SOLID_CHUNK = 1 << 15
# Bits of each axis in a Morton code: grids up to 2^21 cells an axis.
_BITS = 21


@dataclass
class Proof:
    """What :func:`unseen_by_pairs` found over the targets asked: ``unobservable (n,) bool``
    (shown: every pair blocked or out of range), ``observable (n,) bool`` (a clear ray found),
    ``not_shown`` (neither, the budget spent), the queries made (rays and pair tests) and the
    pairs shown blocked."""

    unobservable: np.ndarray
    observable: np.ndarray
    not_shown: int = 0
    queries: int = 0
    pairs_blocked: int = 0
    rays: int = 0


def morton(cells: np.ndarray) -> np.ndarray:
    """Morton (z-order) codes of ``cells (n, 3)`` non-negative int -> ``(n,) uint64``."""
    cells = np.asarray(cells, dtype=np.uint64).reshape(-1, 3)
    out = np.zeros(len(cells), dtype=np.uint64)
    for bit in range(_BITS):
        for a in range(3):
            out |= ((cells[:, a] >> np.uint64(bit)) & np.uint64(1)) << np.uint64(3 * bit + (2 - a))
    return out


# -- rock ------------------------------------------------------------------------------------


class SolidMap:
    """Cells of edge ``spacing`` [m] from ``lo (3,)`` [m], ``shape (3,)``, each shown wholly
    inside an obstacle or not, with a summed-volume table for boxes."""

    def __init__(self, lo: np.ndarray, spacing: float, solid: np.ndarray):
        self.lo = np.asarray(lo, dtype=np.float64)
        self.spacing = float(spacing)
        self.shape = np.asarray(solid.shape, dtype=np.int64)
        self.hi = self.lo + self.shape * self.spacing
        table = np.zeros(tuple(self.shape + 1), dtype=np.int32)
        count = solid.astype(np.int32)
        for axis in range(3):       # in place: no temporaries the size of the map
            np.cumsum(count, axis=axis, out=count)
        table[1:, 1:, 1:] = count
        self._table = table
        self.cells = int(solid.sum())

    @classmethod
    def build(cls, obstacles, lo: np.ndarray, spacing: float, shape) -> "SolidMap":
        """Shows cell by cell which cells lie wholly in rock: blocks of cells are asked first,
        and a block farther than its half diagonal from every surface is decided whole (inside
        an obstacle: all solid; else none), the distance being 1-Lipschitz."""
        shape = np.asarray(shape, dtype=np.int64)
        if not len(obstacles) or np.any(shape <= 0):
            return cls(lo, spacing, np.zeros(tuple(shape), dtype=bool))
        slack = obstacles.cull_slack
        lo = np.asarray(lo, dtype=np.float64)
        size = min(1 << int(np.ceil(np.log2(max(1, int(shape.max()))))), BLOCK_CELLS)
        corner = np.stack(np.meshgrid(*[np.arange(0, int(n), size) for n in shape], indexing="ij"),
                          -1).reshape(-1, 3).astype(np.int64)
        # The blocks of the current size shown solid, one flag a block (the whole blocks of
        # earlier levels spread over their halves).
        marks = np.zeros(tuple(-(-shape // size)), dtype=bool)
        while len(corner):
            centre = lo + (corner + 0.5 * size) * spacing
            half = 0.5 * np.sqrt(3.0) * size * spacing
            d = clearance(obstacles, centre, half + 2 * slack + 1e-9, surface=False)
            whole = d >= half + slack          # the block lies on one side of every surface
            inside = np.zeros(len(corner), dtype=bool)
            if whole.any():
                inside[whole] = obstacles.contains(centre[whole])
            c = corner[whole & inside] // size
            marks[c[:, 0], c[:, 1], c[:, 2]] = True
            if size == 1:
                break
            rest = corner[~whole]
            size //= 2
            marks = _halves(marks, 2, -(-shape // size))
            sub = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], dtype=np.int64) * size
            corner = (rest[:, None, :] + sub[None]).reshape(-1, 3)
            corner = corner[np.all(corner < shape, axis=1)]
        return cls(lo, spacing, _halves(marks, size, shape))

    @staticmethod
    def _own(m: "SolidMap") -> "SolidMap":
        """``m`` with a table of its own (not a view into another's)."""
        if m._table.base is not None:
            m._table = m._table.copy()
        return m

    def covers(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Whether each box ``lo``..``hi`` ``(m, 3)`` [m] lies in this map's window."""
        return np.all((lo >= self.lo) & (hi <= self.hi), axis=1)  # type: ignore[no-any-return]

    def all_solid(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Whether each box ``lo``..``hi`` ``(m, 3)`` [m] (inside the window) lies in solid
        cells only: the cells it meets, counted by the table."""
        a = np.clip(np.floor((lo - self.lo) / self.spacing).astype(np.int64), 0, self.shape - 1)
        b = np.clip(np.floor((hi - self.lo) / self.spacing).astype(np.int64) + 1, a + 1, self.shape)
        t = self._table
        total = (t[b[:, 0], b[:, 1], b[:, 2]] - t[a[:, 0], b[:, 1], b[:, 2]] - t[b[:, 0], a[:, 1], b[:, 2]]
                 - t[b[:, 0], b[:, 1], a[:, 2]] + t[a[:, 0], a[:, 1], b[:, 2]] + t[a[:, 0], b[:, 1], a[:, 2]]
                 + t[b[:, 0], a[:, 1], a[:, 2]] - t[a[:, 0], a[:, 1], a[:, 2]])
        return total == np.prod(b - a, axis=1)  # type: ignore[no-any-return]


def _halves(marks: np.ndarray, k: int, shape: np.ndarray) -> np.ndarray:
    """Flags of blocks ``marks (a, b, c)`` bool spread over blocks ``k`` times smaller, cut
    to ``shape (3,)``."""
    if k > 1:
        marks = marks.repeat(k, axis=0).repeat(k, axis=1).repeat(k, axis=2)
    return marks[:int(shape[0]), :int(shape[1]), :int(shape[2])]


#: The fine maps the last voxels' proof built, by the obstacles (held weakly, as
#: verify.reach's distance scenes): a check proves its voxels, then its refined points over
#: the same rock, and the second proof builds only the maps the first did not (a map depends
#: on its window and the rock alone). The points' proof takes them and keeps none; else they
#: go with the obstacles, at the end of the check.
_LAST_MAPS: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def rock_maps(grid, obstacles, targets: np.ndarray, r_max: float, *, keep: bool = False) -> "_Rock":
    """The fine maps around ``targets (n, 3)`` int and the coarse map over their range.
    ``keep``: leave the fine maps for the next call over the same ``obstacles``."""
    spacing = float(np.min(grid.spacing))
    shape = np.asarray(grid.shape, dtype=np.int64)
    glo, ghi = np.asarray(grid.lo, dtype=np.float64), np.asarray(grid.hi, dtype=np.float64)
    tiles, count = np.unique(targets // FINE_TILE, axis=0, return_counts=True)
    if len(tiles) > FINE_TILES:     # the tiles holding most targets (ties: C order of the tile)
        tiles = tiles[np.sort(np.lexsort((np.arange(len(tiles)), -count))[:FINE_TILES])]
    fine = spacing / FINE_DIVISIONS
    windows = {}
    for t in tiles:
        a = np.maximum(t * FINE_TILE - FINE_MARGIN, 0)
        b = np.minimum((t + 1) * FINE_TILE + FINE_MARGIN, shape)
        lo = glo + a * grid.spacing
        n = np.ceil((b - a) * grid.spacing / fine).astype(np.int64)
        windows[tuple(int(x) for x in t)] = (lo, n, (lo.tobytes(), fine, tuple(int(x) for x in n)))
    last = _LAST_MAPS.pop(obstacles, {})
    # Maps taken from the last proof get tables of their own: their views would hold its
    # whole flat table.
    old = {key: SolidMap._own(last[key]) for _lo, _n, key in windows.values() if key in last}
    del last
    fine_maps = {}
    for t, (lo, n, key) in windows.items():
        m = old.get(key)
        fine_maps[t] = m if m is not None else SolidMap.build(obstacles, lo, fine, n)
    if keep:
        _LAST_MAPS[obstacles] = {key: fine_maps[t] for t, (_lo, _n, key) in windows.items()}
    k = np.ceil(r_max / grid.spacing).astype(np.int64)
    a = np.maximum(targets.min(axis=0) - k, 0)
    b = np.minimum(targets.max(axis=0) + k + 1, shape)
    lo = glo + a * grid.spacing
    hi = np.minimum(glo + b * grid.spacing, ghi)
    coarse = spacing
    while np.prod(np.ceil((hi - lo) / coarse)) > COARSE_CELLS:
        coarse *= 2
    return _Rock(grid, fine_maps, SolidMap.build(obstacles, lo, coarse, np.ceil((hi - lo) / coarse).astype(np.int64)))


# -- the octrees -----------------------------------------------------------------------------


@dataclass
class _Tree:
    """An implicit octree over cells sorted by Morton code, its levels in one numbering.
    Node ``i`` holds the sorted cells ``start[i]:stop[i]``; its children are the nodes
    ``child_lo[i]:child_hi[i]``. A node of one cell is a leaf."""

    order: np.ndarray          # (n,) the cells' indices, sorted by code
    start: np.ndarray          # (k,) int64
    stop: np.ndarray
    child_lo: np.ndarray
    child_hi: np.ndarray
    centre: np.ndarray         # (k, 3) [m] the centre of the tight box of the node's centres
    half: np.ndarray           # (k, 3) [m] its half extents
    leaf_of: np.ndarray        # (n,) the node of the last level holding the i-th sorted cell

    @classmethod
    def build(cls, cells: np.ndarray, points: np.ndarray) -> "_Tree":
        """``cells (n, 3)`` int (distinct, n > 0), ``points (n, 3)`` [m] their centres."""
        code = morton(cells)
        order = np.argsort(code, kind="stable")
        code, pts = code[order], points[order]
        top = max(1, int(np.max(cells)).bit_length())
        levels, base = [], 0
        for level in range(top + 1):
            key = code >> np.uint64(3 * (top - level))
            first = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
            levels.append((first, np.r_[first[1:], len(key)], base))
            base += len(first)
        start, stop, lo, hi, clo, chi = [], [], [], [], [], []
        for level, (first, last, _off) in enumerate(levels):
            start.append(first)
            stop.append(last)
            lo.append(np.minimum.reduceat(pts, first, axis=0))
            hi.append(np.maximum.reduceat(pts, first, axis=0))
            if level < top:
                nxt, _, noff = levels[level + 1]
                a, b = np.searchsorted(nxt, first) + noff, np.searchsorted(nxt, last) + noff
                single = last - first == 1
                a[single] = b[single] = 0
            else:
                a = b = np.zeros(len(first), dtype=np.int64)
            clo.append(a)
            chi.append(b)
        lo_, hi_ = np.concatenate(lo), np.concatenate(hi)
        return cls(order, np.concatenate(start), np.concatenate(stop), np.concatenate(clo).astype(np.int64),
                   np.concatenate(chi).astype(np.int64), 0.5 * (lo_ + hi_), 0.5 * (hi_ - lo_),
                   levels[-1][2] + np.arange(len(code), dtype=np.int64))

    def count(self, i: np.ndarray) -> np.ndarray:
        return self.stop[i] - self.start[i]  # type: ignore[no-any-return]


# -- the proof -------------------------------------------------------------------------------


#: Points asked as targets (``points=``) are ordered on a lattice this many times finer than
#: the grid: the refined points of :mod:`verify.refine` lie on one of an eighth of a voxel.
POINT_DIVISIONS = 16


def unseen_by_pairs(grid, targets: np.ndarray, observers: np.ndarray, r_max: float, obstacles, *,
                    budget: int | None = None, points: np.ndarray | None = None) -> Proof:
    """Which ``targets (n, 3) int`` cells no cell of ``observers (m, 3) int`` sees within
    ``r_max`` [m] (module docstring): ``grid`` gives the centres; two cells are within range
    when their centres are at most ``r_max`` apart (float64), and one sees the other when the
    segment between the centres is clear (the line-of-sight rule). Observers equal to a
    target are the caller's to leave out.

    ``points (n, 3)`` [m], distinct, each inside its cell of ``targets``: the targets are
    these points, not the cells' centres (range and segments from the observers' centres to
    them); the cells then only place the fine rock maps."""
    from uwcover_verify.sight import segments_blocked

    budget = PROOF_QUERIES if budget is None else int(budget)
    targets = np.asarray(targets, dtype=np.int64).reshape(-1, 3)
    observers = np.asarray(observers, dtype=np.int64).reshape(-1, 3)
    n = len(targets)
    proof = Proof(np.zeros(n, dtype=bool), np.zeros(n, dtype=bool))
    if not n:
        return proof
    if not len(observers) or r_max <= 0:
        proof.unobservable[:] = True
        return proof
    if points is None:
        T = _Tree.build(targets, grid.centres(targets))
    else:
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        fine = np.asarray(grid.spacing, dtype=np.float64) / POINT_DIVISIONS
        keys = np.maximum(np.floor((points - np.asarray(grid.lo, dtype=np.float64)) / fine), 0).astype(np.int64)
        # One point a lattice cell: a tree node of two points would stand for neither.
        if len(np.unique(morton(keys))) < n:
            raise ValueError(f"points must lie in distinct cells of a lattice of 1/{POINT_DIVISIONS} voxel")
        T = _Tree.build(keys, points)
    O = _Tree.build(observers, grid.centres(observers))
    rock = rock_maps(grid, obstacles, np.unique(targets, axis=0) if points is not None else targets, r_max,
                     keep=points is None) if len(obstacles) else _Rock(grid, {}, None)
    seen = np.zeros(n, dtype=bool)        # per target in T's order: a clear ray found
    r2 = float(r_max) * float(r_max)
    stack = [(np.zeros(1, dtype=np.int64), np.zeros(1, dtype=np.int64))]   # the pairs still open
    queries = blocked = 0
    spent = False
    cs = None                               # the running count of targets not seen, while seen stays
    while stack:
        ti, oi = stack.pop()
        if len(ti) > PAIR_BATCH:            # halve a batch that grew too large
            h = len(ti) // 2
            stack += [(ti[h:], oi[h:]), (ti[:h], oi[:h])]
            continue
        if cs is None:
            cs = np.r_[0, np.cumsum(~seen)]     # pairs whose targets are all seen need nothing more
        keep = cs.take(T.stop.take(ti)) > cs.take(T.start.take(ti))
        tc, th = T.centre.take(ti, axis=0), T.half.take(ti, axis=0)
        oc, oh = O.centre.take(oi, axis=0), O.half.take(oi, axis=0)
        gap = np.maximum(np.abs(oc - tc) - th - oh, 0.0)
        keep &= np.einsum("ij,ij->i", gap, gap) <= r2      # the boxes' distance, a lower bound
        ti, oi = ti[keep], oi[keep]
        if not len(ti):
            continue
        queries += len(ti)
        if queries > budget:
            spent = True
            stack.append((ti, oi))
            break
        done = _blocked(rock, tc[keep], th[keep], oc[keep], oh[keep])
        blocked += int(done.sum())
        ti, oi = ti[~done], oi[~done]
        few = T.count(ti) * O.count(oi) <= RAY_PAIRS
        if few.any():                       # pairs of few cells: a ray for each pair of cells
            lt, lo_ = _cell_pairs(T, O, ti[few], oi[few])
            d = O.centre[lo_] - T.centre[lt]
            near = (np.einsum("ij,ij->i", d, d) <= r2) & ~seen[T.start[lt]]
            lt, lo_ = lt[near], lo_[near]
            if queries + len(lt) > budget:
                spent = True
                stack.append((ti, oi))
                break
            clear = ~segments_blocked(obstacles, O.centre[lo_], T.centre[lt])
            queries += len(lt)
            proof.rays += len(lt)
            seen[T.start[lt[clear]]] = True
            cs = None
            ti, oi = ti[~few], oi[~few]
        # Split the node with the larger box; a leaf is never split.
        ra = np.linalg.norm(T.half[ti], axis=1)
        rb = np.linalg.norm(O.half[oi], axis=1)
        split_t = (T.count(ti) > 1) & ((ra >= rb) | (O.count(oi) == 1))
        if (~split_t).any():
            a, b = O.child_lo[oi[~split_t]], O.child_hi[oi[~split_t]]
            stack.append((np.repeat(ti[~split_t], b - a), _ranges(a, b)))
        if split_t.any():
            a, b = T.child_lo[ti[split_t]], T.child_hi[ti[split_t]]
            stack.append((_ranges(a, b), np.repeat(oi[split_t], b - a)))
    open_ = np.zeros(n, dtype=bool)       # targets in pairs the budget left open: not shown
    if spent:
        for ti, _oi in stack:
            for s, e in zip(T.start[ti], T.stop[ti]):
                open_[s:e] = True
        open_ &= ~seen
    proof.observable[T.order] = seen
    proof.unobservable[T.order] = ~seen & ~open_
    proof.not_shown = int(open_.sum())
    proof.queries, proof.pairs_blocked = int(queries), int(blocked)
    return proof


class _Rock:
    """The maps :func:`rock_maps` gives, asked by the box: the fine map of the tile holding a
    box's centre when its window holds the box, else the coarse map.

    The boxes are worked on axis by axis (``(3, m)`` arrays): numpy broadcasts a per-axis
    ``(3,)`` value over ``(m, 3)`` rows three elements at a time, which made the lookup cost
    tens of nanoseconds a box; along an axis it runs over all ``m`` at once."""

    def __init__(self, grid, fine: dict[tuple[int, int, int], SolidMap], coarse: SolidMap | None):
        self.lo = np.asarray(grid.lo, dtype=np.float64)
        self.tile = np.asarray(grid.spacing, dtype=np.float64) * FINE_TILE
        self.keys = sorted(fine)
        self.fine = [fine[k] for k in self.keys]
        self.coarse = coarse
        # tile (i, j, k) -> its map, or -1; tiles from -1 (a box's centre may lie off the grid)
        n = np.ceil(np.asarray(grid.shape) / FINE_TILE).astype(np.int64) + 2
        self._table = np.full(tuple(n), -1, dtype=np.int64)
        for i, k in enumerate(self.keys):
            self._table[k[0] + 1, k[1] + 1, k[2] + 1] = i
        self._lo_w = np.array([m.lo for m in self.fine]).reshape(-1, 3)
        self._hi_w = np.array([m.hi for m in self.fine]).reshape(-1, 3)
        # The same, flat, from tile -2: a tile clipped to its range then names the same map
        # when it lies in self._table and an empty ring (-1) when it lies outside.
        look = np.full(tuple(n + 2), -1, dtype=np.int64)
        look[1:-1, 1:-1, 1:-1] = self._table
        self._look = look.reshape(-1)
        self._look_last = (n + 1)[:, None]
        self._look_stride = np.array([(n[1] + 2) * (n[2] + 2), n[2] + 2, 1], dtype=np.int64)[:, None]
        # The windows per axis, ``(3, k + 1)``: the last an empty one, for "no map" (-1).
        self._lo_wt = np.hstack([self._lo_w.T, np.full((3, 1), np.inf)])
        self._hi_wt = np.hstack([self._hi_w.T, np.full((3, 1), -np.inf)])
        # Per tile (as self._look), per axis, the hull of the windows of the maps of the 27
        # tiles about it: a box whose centre lies in the tile fits some window it may be asked
        # of only when it fits the hull (most boxes of the coarse map do not). A tile clipped
        # to the ring has a larger hull than the one it stands for: still a bound.
        hull = np.full((3,) + tuple(n + 4), np.inf)
        hull_hi = np.full((3,) + tuple(n + 4), -np.inf)
        for i, k in enumerate(self.keys):
            hull[:, k[0] + 3, k[1] + 3, k[2] + 3] = self._lo_w[i]
            hull_hi[:, k[0] + 3, k[1] + 3, k[2] + 3] = self._hi_w[i]
        h_lo, h_hi = np.full((3,) + tuple(n + 2), np.inf), np.full((3,) + tuple(n + 2), -np.inf)
        for d in np.ndindex(3, 3, 3):
            cut = (slice(None),) + tuple(slice(d[a], d[a] + int(n[a]) + 2) for a in range(3))
            np.minimum(h_lo, hull[cut], out=h_lo)
            np.maximum(h_hi, hull_hi[cut], out=h_hi)
        self._hull_lo, self._hull_hi = h_lo.reshape(3, -1), h_hi.reshape(3, -1)
        # Per axis and tile coordinate (from -2, as self._look), the lowest and highest
        # window bound [m] of the maps in that row of tiles, empty where there is none.
        self._axis_lo = np.full((3, int(n.max()) + 2), np.inf)
        self._axis_hi = np.full((3, int(n.max()) + 2), -np.inf)
        for i, k in enumerate(self.keys):
            for ax in range(3):
                self._axis_lo[ax, k[ax] + 2] = min(self._axis_lo[ax, k[ax] + 2], self._lo_w[i, ax])
                self._axis_hi[ax, k[ax] + 2] = max(self._axis_hi[ax, k[ax] + 2], self._hi_w[i, ax])
        # Every map's summed-volume table in one flat array (the coarse map's last), so the
        # boxes of all maps are counted by one gather a corner, with no regrouping by map.
        # The maps keep views into it: one copy of each table.
        maps = self.fine + ([coarse] if coarse is not None else [])
        sizes = np.array([m._table.size for m in maps], dtype=np.int64)
        self._flat = np.empty(int(sizes.sum()), dtype=np.int32)
        self._off = np.r_[0, np.cumsum(sizes)[:-1]].astype(np.int64)
        for m, o in zip(maps, self._off):
            shape = m._table.shape
            self._flat[o:o + m._table.size] = m._table.reshape(-1)
            m._table = self._flat[o:o + m._table.size].reshape(shape)
        # Per map, per axis (3, maps): its corner [m], its cells, their table's strides.
        self._map_lo = np.array([m.lo for m in maps], dtype=np.float64).reshape(-1, 3).T.copy()
        self._map_spacing = np.array([m.spacing for m in maps], dtype=np.float64)
        self._map_shape = np.array([m.shape for m in maps], dtype=np.int64).reshape(-1, 3).T.copy()
        t = self._map_shape + 1              # a map of shape (a, b, c) has a table (a+1, b+1, c+1)
        self._stride = np.stack([t[1] * t[2], t[2], np.ones(len(maps), dtype=np.int64)])
        self._coarse_lo = coarse.lo[:, None] if coarse is not None else None
        self._coarse_hi = coarse.hi[:, None] if coarse is not None else None

    def solid(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Whether each box ``lo``..``hi`` ``(m, 3)`` [m] lies in solid cells of a map: the
        fine map of the tile holding its centre or of a neighbouring tile, whichever window
        holds it first, else the coarse map."""
        lo, hi = np.asarray(lo, dtype=np.float64).reshape(-1, 3), np.asarray(hi, dtype=np.float64).reshape(-1, 3)
        return self.solid_axes(np.ascontiguousarray(lo.T), np.ascontiguousarray(hi.T))

    def solid_axes(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """:meth:`solid` of the boxes given axis by axis, ``lo``, ``hi`` ``(3, m)`` [m]."""
        m = lo.shape[1]
        if m > SOLID_CHUNK:     # pieces whose temporaries stay in cache
            return np.concatenate([self.solid_axes(lo[:, i:i + SOLID_CHUNK], hi[:, i:i + SOLID_CHUNK])
                                   for i in range(0, m, SOLID_CHUNK)])
        which = self.which_axes(lo, hi)
        out = np.zeros(lo.shape[1], dtype=bool)
        # The boxes map by map (a radix sort of small ints), so that each map's table is
        # read from cache rather than memory; those of no map (-1) sort first.
        sel = np.argsort(which.astype(np.int16), kind="stable")[np.count_nonzero(which < 0):]
        if len(sel):
            out[sel] = self._all_solid(which.take(sel), lo.take(sel, axis=1), hi.take(sel, axis=1))
        return out

    def which_axes(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """The map each box ``lo``..``hi`` ``(3, m)`` [m] is asked of: ``(m,) int64``, an
        index into ``self.fine``, ``len(self.fine)`` for the coarse map, -1 for none."""
        m = lo.shape[1]
        which = np.full(m, -1, dtype=np.int64)
        if self.fine and m:
            rel = (0.5 * (lo + hi) - self.lo[:, None]) / self.tile[:, None]
            tile = np.floor(rel).astype(np.int64)
            # Only the boxes that fit the hull of the windows about their tile are asked of
            # the tiles (most of those the coarse map takes do not).
            at = (np.minimum(np.maximum(tile + 2, 0), self._look_last) * self._look_stride).sum(axis=0)
            fit = (lo >= self._hull_lo.take(at, axis=1)) & (hi <= self._hull_hi.take(at, axis=1))
            ask = np.flatnonzero(fit[0] & fit[1] & fit[2])
            rel, tile, a_lo, a_hi = (x.take(ask, axis=1) for x in (rel, tile, lo, hi)) if len(ask) < m \
                else (rel, tile, lo, hi)
            got = self._window(tile, a_lo, a_hi)        # the own tile first
            miss = np.flatnonzero(got < 0)
            if len(miss):
                self._neighbours(got, miss, rel.take(miss, axis=1), tile.take(miss, axis=1),
                                 a_lo.take(miss, axis=1), a_hi.take(miss, axis=1))
            which[ask] = got
        if self.coarse is not None:
            sel = np.flatnonzero(which < 0)
            inside = (lo.take(sel, axis=1) >= self._coarse_lo) & (hi.take(sel, axis=1) <= self._coarse_hi)
            which[sel[inside[0] & inside[1] & inside[2]]] = len(self.fine)
        return which

    def _neighbours(self, which: np.ndarray, miss: np.ndarray, rel: np.ndarray, tile: np.ndarray,
                    lo: np.ndarray, hi: np.ndarray) -> None:
        """Sets ``which[miss]`` for the boxes ``lo``..``hi`` ``(3, q)`` [m] whose own tile's
        window fails, ``rel``, ``tile`` ``(3, q)`` their centres in tiles: the first of the
        neighbouring tiles (``_CORNERS``' order) whose map's window holds the box."""
        frac = (rel - tile) * FINE_TILE                 # [voxels] into the tile
        # A tile's window reaches FINE_MARGIN voxels past it: the neighbours to try, along
        # the axes where the box is near a side.
        side = np.where(frac < FINE_MARGIN, -1, 0) + np.where(frac > FINE_TILE - FINE_MARGIN, 1, 0)
        # Per axis, whether the box's extent lies in the window of some map of the own
        # tile's row (0) or the neighbour's (1): necessary for a corner's window to hold it.
        fits = []
        for ax in range(3):
            near = side[ax] != 0
            step = np.minimum(np.maximum(tile[ax] + side[ax] + 2, 0), self._look_last[ax, 0])
            own = np.minimum(np.maximum(tile[ax] + 2, 0), self._look_last[ax, 0])
            fits.append([(lo[ax] >= self._axis_lo[ax].take(c)) & (hi[ax] <= self._axis_hi[ax].take(c)) & k
                         for c, k in ((own, True), (step, near))])
        may = np.stack([fits[0][i] & fits[1][j] & fits[2][k] for i, j, k in _CORNERS[1:]])    # (7, q)
        # The corners that may, box by box in _CORNERS' order, asked of their tile's map and
        # window; the first that holds the box is taken.
        box, corner = np.nonzero(may.T)
        if not len(box):
            return
        t = tile.take(box, axis=1) + side.take(box, axis=1) * _CORNERS[1:].T.take(corner, axis=1)
        at = self._window(t, lo.take(box, axis=1), hi.take(box, axis=1))
        ok = at >= 0
        box, at = box[ok], at[ok]
        if len(box):
            first = np.flatnonzero(np.r_[True, box[1:] != box[:-1]])
            which[miss[box[first]]] = at[first]

    def _window(self, tile: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Per box ``lo``..``hi`` ``(3, m)`` [m] asked of the tile ``tile (3, m)`` int: that
        tile's map when there is one and its window holds the box, else -1 -> ``(m,) int64``."""
        t = np.minimum(np.maximum(tile + 2, 0), self._look_last)
        at = self._look.take((t * self._look_stride).sum(axis=0))
        ok = (lo >= self._lo_wt.take(at, axis=1)) & (hi <= self._hi_wt.take(at, axis=1))   # -1: the empty window
        return np.where(ok[0] & ok[1] & ok[2], at, -1)

    def _all_solid(self, which: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """:meth:`SolidMap.all_solid` of each box ``lo``..``hi`` ``(3, m)`` [m] on its map
        ``which (m,)`` (the fine maps, then the coarse), the same arithmetic box for box."""
        base, spacing = self._map_lo.take(which, axis=1), self._map_spacing.take(which)
        shape = self._map_shape.take(which, axis=1)
        a = np.minimum(np.maximum(np.floor((lo - base) / spacing).astype(np.int64), 0), shape - 1)
        b = np.minimum(np.maximum(np.floor((hi - base) / spacing).astype(np.int64) + 1, a + 1), shape)
        stride = self._stride.take(which, axis=1)
        # a is -1 only along an axis of no cells, where the table's one index, -1, is 0.
        ia, ib = np.maximum(a, 0) * stride, b * stride
        off = self._off.take(which)
        x0, x1 = off + ia[0], off + ib[0]
        x0y0, x0y1, x1y0, x1y1 = x0 + ia[1], x0 + ib[1], x1 + ia[1], x1 + ib[1]
        f = self._flat
        total = (f.take(x1y1 + ib[2]) - f.take(x0y1 + ib[2]) - f.take(x1y0 + ib[2]) - f.take(x1y1 + ia[2])
                 + f.take(x0y0 + ib[2]) + f.take(x0y1 + ia[2]) + f.take(x1y0 + ia[2]) - f.take(x0y0 + ia[2]))
        d = b - a
        return total == d[0] * d[1] * d[2]  # type: ignore[no-any-return]


# Which axes step to the neighbouring tile: none first, then one, two and three.
_CORNERS = np.array(sorted(((i, j, k) for i in (0, 1) for j in (0, 1) for k in (0, 1)), key=lambda o: (sum(o), o)))


def _blocked(rock: _Rock, ca: np.ndarray, ea: np.ndarray, cb: np.ndarray, eb: np.ndarray) -> np.ndarray:
    """Whether every segment between the boxes ``ca +- ea`` and ``cb +- eb`` (``(p, 3)`` [m])
    crosses rock: some box ``(1 - s) A + s B`` of the samples lies in solid cells. The samples
    are tried in rounds (next to the target, next to the observer, then even steps), each on
    the pairs not yet shown blocked."""
    p = len(ca)
    out = np.zeros(p, dtype=bool)
    if not p:
        return out
    length = np.linalg.norm(cb - ca, axis=1)
    ra, rb = np.linalg.norm(ea, axis=1), np.linalg.norm(eb, axis=1)
    steps = np.asarray(END_STEPS, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        rounds = [(ra[:, None] + steps[None]) / length[:, None],
                  1.0 - (rb[:, None] + steps[None]) / length[:, None],
                  np.broadcast_to((np.arange(EVEN_SAMPLES) + 0.5) / EVEN_SAMPLES, (p, EVEN_SAMPLES))]
    # The boxes axis by axis (see _Rock): (3, p).
    ca, ea, cb, eb = (np.ascontiguousarray(x.T) for x in (ca, ea, cb, eb))
    for s in rounds:
        todo = np.flatnonzero(~out)
        if not len(todo):
            break
        if len(todo) < p:
            s = s.take(todo, axis=0)
        # The samples inside the segment, pair by pair (row-major, as np.nonzero gives them).
        k = np.flatnonzero(((s > 0.0) & (s < 1.0)).reshape(-1))
        if not len(k):
            continue
        sv = np.ascontiguousarray(s).reshape(-1).take(k)
        r = todo.take(k // s.shape[1])
        c = (1.0 - sv) * ca.take(r, axis=1) + sv * cb.take(r, axis=1)
        e = (1.0 - sv) * ea.take(r, axis=1) + sv * eb.take(r, axis=1)
        hit = rock.solid_axes(c - e, c + e)
        out[r[hit]] = True
    return out


def _cell_pairs(T: _Tree, O: _Tree, ti: np.ndarray, oi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every pair of cells of the node pairs ``ti``, ``oi``, as leaf nodes of each tree."""
    nt, no = T.count(ti), O.count(oi)
    per = nt * no
    pair = np.repeat(np.arange(len(ti)), per)
    k = np.arange(int(per.sum())) - np.repeat(np.r_[0, np.cumsum(per)[:-1]], per)
    return T.leaf_of[T.start[ti][pair] + k // no[pair]], O.leaf_of[O.start[oi][pair] + k % no[pair]]


def _ranges(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The concatenation of ``arange(a[i], b[i])`` over i, ``(sum(b - a),) int64``."""
    count = b - a
    if not len(count) or not count.sum():
        return np.zeros(0, dtype=np.int64)
    offs = np.repeat(a - np.r_[0, np.cumsum(count)[:-1]], count)
    return np.arange(int(count.sum()), dtype=np.int64) + offs
