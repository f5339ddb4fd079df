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
        table[1:, 1:, 1:] = solid.astype(np.int32).cumsum(0).cumsum(1).cumsum(2)
        self._table = table
        self.cells = int(solid.sum())

    @classmethod
    def build(cls, obstacles, lo: np.ndarray, spacing: float, shape) -> "SolidMap":
        """Shows cell by cell which cells lie wholly in rock: blocks of cells are asked first,
        and a block farther than its half diagonal from every surface is decided whole (inside
        an obstacle: all solid; else none), the distance being 1-Lipschitz."""
        shape = np.asarray(shape, dtype=np.int64)
        solid = np.zeros(tuple(shape), dtype=bool)
        if not len(obstacles) or np.any(shape <= 0):
            return cls(lo, spacing, solid)
        slack = obstacles.cull_slack
        lo = np.asarray(lo, dtype=np.float64)
        size = min(1 << int(np.ceil(np.log2(max(1, int(shape.max()))))), BLOCK_CELLS)
        corner = np.stack(np.meshgrid(*[np.arange(0, int(n), size) for n in shape], indexing="ij"),
                          -1).reshape(-1, 3).astype(np.int64)
        while len(corner):
            centre = lo + (corner + 0.5 * size) * spacing
            half = 0.5 * np.sqrt(3.0) * size * spacing
            d = clearance(obstacles, centre, half + 2 * slack + 1e-9, surface=False)
            whole = d >= half + slack          # the block lies on one side of every surface
            inside = np.zeros(len(corner), dtype=bool)
            if whole.any():
                inside[whole] = obstacles.contains(centre[whole])
            for c in corner[whole & inside]:
                solid[c[0]:c[0] + size, c[1]:c[1] + size, c[2]:c[2] + size] = True
            if size == 1:
                break
            rest = corner[~whole]
            size //= 2
            sub = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], dtype=np.int64) * size
            corner = (rest[:, None, :] + sub[None]).reshape(-1, 3)
            corner = corner[np.all(corner < shape, axis=1)]
        return cls(lo, spacing, solid)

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


def rock_maps(grid, obstacles, targets: np.ndarray, r_max: float) -> "_Rock":
    """The fine maps around ``targets (n, 3)`` int and the coarse map over their range."""
    spacing = float(np.min(grid.spacing))
    shape = np.asarray(grid.shape, dtype=np.int64)
    glo, ghi = np.asarray(grid.lo, dtype=np.float64), np.asarray(grid.hi, dtype=np.float64)
    fine_maps = {}
    tiles, count = np.unique(targets // FINE_TILE, axis=0, return_counts=True)
    if len(tiles) > FINE_TILES:     # the tiles holding most targets (ties: C order of the tile)
        tiles = tiles[np.sort(np.lexsort((np.arange(len(tiles)), -count))[:FINE_TILES])]
    fine = spacing / FINE_DIVISIONS
    for t in tiles:
        a = np.maximum(t * FINE_TILE - FINE_MARGIN, 0)
        b = np.minimum((t + 1) * FINE_TILE + FINE_MARGIN, shape)
        lo = glo + a * grid.spacing
        n = np.ceil((b - a) * grid.spacing / fine).astype(np.int64)
        fine_maps[tuple(int(x) for x in t)] = SolidMap.build(obstacles, lo, fine, n)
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
    rock = rock_maps(grid, obstacles, np.unique(targets, axis=0) if points is not None else targets, r_max) \
        if len(obstacles) else _Rock(grid, {}, None)
    seen = np.zeros(n, dtype=bool)        # per target in T's order: a clear ray found
    r2 = float(r_max) * float(r_max)
    stack = [(np.zeros(1, dtype=np.int64), np.zeros(1, dtype=np.int64))]   # the pairs still open
    queries = blocked = 0
    spent = False
    while stack:
        ti, oi = stack.pop()
        if len(ti) > PAIR_BATCH:            # halve a batch that grew too large
            h = len(ti) // 2
            stack += [(ti[h:], oi[h:]), (ti[:h], oi[:h])]
            continue
        cs = np.r_[0, np.cumsum(~seen)]     # pairs whose targets are all seen need nothing more
        keep = cs[T.stop[ti]] > cs[T.start[ti]]
        gap = np.maximum(np.abs(O.centre[oi] - T.centre[ti]) - T.half[ti] - O.half[oi], 0.0)
        keep &= np.einsum("ij,ij->i", gap, gap) <= r2      # the boxes' distance, a lower bound
        ti, oi = ti[keep], oi[keep]
        if not len(ti):
            continue
        queries += len(ti)
        if queries > budget:
            spent = True
            stack.append((ti, oi))
            break
        done = _blocked(rock, T.centre[ti], T.half[ti], O.centre[oi], O.half[oi])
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
    box's centre when its window holds the box, else the coarse map."""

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

    def solid(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Whether each box ``lo``..``hi`` ``(m, 3)`` [m] lies in solid cells of a map: the
        fine map of the tile holding its centre or of a neighbouring tile, whichever window
        holds it first, else the coarse map."""
        out = np.zeros(len(lo), dtype=bool)
        which = np.full(len(lo), -1, dtype=np.int64)
        if self.fine:
            rel = (0.5 * (lo + hi) - self.lo) / self.tile
            tile = np.floor(rel).astype(np.int64)
            frac = (rel - tile) * FINE_TILE             # [voxels] into the tile
            # A tile's window reaches FINE_MARGIN voxels past it: the neighbours to try.
            side = np.where(frac < FINE_MARGIN, -1, 0) + np.where(frac > FINE_TILE - FINE_MARGIN, 1, 0)
            pending = np.arange(len(lo))
            for bits in _CORNERS:                       # the own tile first
                ask = pending[np.all((bits == 0) | (side[pending] != 0), axis=1)]
                if not len(ask):
                    continue
                t = tile[ask] + side[ask] * bits + 1
                inside = np.all((t >= 0) & (t < self._table.shape), axis=1)
                ask, t = ask[inside], t[inside]
                at = self._table[t[:, 0], t[:, 1], t[:, 2]]
                ask, at = ask[at >= 0], at[at >= 0]
                if len(ask):
                    ok = np.all((lo[ask] >= self._lo_w[at]) & (hi[ask] <= self._hi_w[at]), axis=1)
                    which[ask[ok]] = at[ok]
                    pending = pending[which[pending] < 0]
            idx = np.flatnonzero(which >= 0)
            idx = idx[np.argsort(which[idx], kind="stable")]
            bounds = np.flatnonzero(np.r_[True, which[idx][1:] != which[idx][:-1], True]) if len(idx) else []
            for a, b in zip(bounds[:-1], bounds[1:]):
                sel = idx[a:b]
                out[sel] = self.fine[int(which[sel[0]])].all_solid(lo[sel], hi[sel])
        if self.coarse is not None:
            sel = np.flatnonzero(which < 0)
            sel = sel[self.coarse.covers(lo[sel], hi[sel])]
            if len(sel):
                out[sel] = self.coarse.all_solid(lo[sel], hi[sel])
        return out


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
    for s in rounds:
        todo = np.flatnonzero(~out)
        if not len(todo):
            break
        s = s[todo]
        row, col = np.nonzero((s > 0.0) & (s < 1.0))
        if not len(row):
            continue
        sv = s[row, col][:, None]
        r = todo[row]
        c = (1.0 - sv) * ca[r] + sv * cb[r]
        e = (1.0 - sv) * ea[r] + sv * eb[r]
        hit = rock.solid(c - e, c + e)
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
