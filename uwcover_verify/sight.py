"""Line-of-sight coverage: a free voxel counts only when a robot within range sees it.

A robot at ``c`` with range ``r`` sees the voxel centre ``p`` when ``p`` is in its Sphere^dc
(the rule of :mod:`verify.cover`) and the segment ``c -> p`` crosses no obstacle surface
(one Open3D occlusion ray, ``tnear = 0``, ``tfar`` just short of 1: see :data:`SIGHT_TFAR`).
The union over robots does not depend on their order, so the order is chosen to cast few
rays: robots whose sphere reaches no obstacle's bounding box go first (they see their whole
sphere without a ray), then the largest spheres. A voxel already seen is never cast again.

Culling: only rays that could hit something are cast. Every obstacle triangle lies in one
of a few balls or is one of a few big triangles (:meth:`verify.geometry.Obstacles.cull_shapes`;
a sphere obstacle is one ball, a box is its twelve triangles); let ``s`` be the float32 slack
(:attr:`~verify.geometry.Obstacles.cull_slack`). For robot ``c`` and each shape the
verifier finds a region that holds the far end ``p`` of every segment ``c -> p`` that comes
within ``s`` of the shape (``w = p - c``, ``|w| <= r``):

- a ball ``(o, rho)`` (already grown by ``s``), ``d = |o - c| > rho``: the cone
  ``w . u >= |w| cos(a)`` (axis ``u = (o - c) / d``, ``sin(a) = rho / d``) cut by the plane
  ``w . u >= d - rho`` (every point of the ball is beyond it, and moving on along the
  segment only increases ``w . u``);
- a triangle ``T`` at distance at least ``delta + s`` from ``c`` (its plane's distance ``h``
  or its bounding box's, whichever is larger): beyond its plane grown by ``s``
  (``m . w >= h - s``), and on the inner side of the three planes through ``c`` and its
  edges, each moved out by ``s r / delta`` (a point within ``s`` of ``T`` is at most ``s``
  outside such a plane, and the segment's far end is at most ``r / delta`` times farther).

Each region is convex, so it meets each vertical column of cells in one interval of z,
found per column from one quadratic or four linear bounds (no work per voxel); the interval
is widened by a cell on each side for rounding, and a robot within ``s`` of a shape counts
its whole sphere. A cell outside every interval of robot ``c`` has a segment that stays
farther than ``s`` from every triangle, so even Open3D's float32 ray misses them all: the
ray would come back clear, and the cell is marked seen without casting it. Culling
therefore never skips a ray that could be blocked, and the result is exactly the unculled
one (``cull=False``; the tests check both on the paper scene, the mesh and seabed scenes and
random scenes). Cells inside an interval are cast as before, after every robot's clear cells
are marked, so a shadow some other robot sees costs no ray.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from uwcover_verify.cover import MARKS_PER_FLUSH, add_marks, sphere_columns
from uwcover_verify.geometry import Obstacles
from uwcover_verify.grid import Grid, Window

# Rays stop this fraction short of the voxel centre: a centre lying exactly on an obstacle's
# surface (on a mesh vertex, say) is free and must not block its own ray. At most 2 mm at 200 m.
SIGHT_TFAR = 1.0 - 1e-5
# Cells handled at once: bounds the index arrays and the rays (24 B a ray).
CELLS_PER_SLAB = 4_000_000
# Below this |uz^2 - cos^2(a)| the quadratic is nearly linear: take the whole column instead.
FLAT_CONE = 1e-6
# A bound a * t >= rhs with |a| below this is taken as 0 >= rhs, failed only when rhs is
# clearly positive (then t would have to lie kilometres away): rounding cannot drop a cell.
FLAT_BOUND = 1e-9
FLAT_RHS = 1e-6


@dataclass
class SightStats:
    rays: int = 0             # occlusion rays cast
    robots_without_rays: int = 0  # robots whose sphere reaches no obstacle box
    # Indices of those robots (into the arrays given): the blocked verifier counts each once.
    quiet: set = field(default_factory=set)


def segments_blocked(obstacles: Obstacles, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The sight rule's segment test off the voxel machinery: whether the segment from each
    ``a`` to each ``b`` (``(n, 3)`` [m]) crosses an obstacle surface, the ray stopping
    :data:`SIGHT_TFAR` short of ``b`` as every sight ray does -> ``(n,) bool``."""
    b = np.asarray(b, dtype=np.float64).reshape(-1, 3)
    a = np.broadcast_to(np.asarray(a, dtype=np.float64).reshape(-1, 3), b.shape)
    rays = np.empty((len(b), 6), dtype=np.float32)
    rays[:, :3] = obstacles.local(a)
    rays[:, 3:] = (b - a).astype(np.float32)
    return obstacles.occluded(rays, tfar=SIGHT_TFAR)


def robots_touching(obstacles: Obstacles, centers: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Whether each robot's sphere reaches some obstacle's bounding box: ``(n,) bool``."""
    if not len(obstacles):
        return np.zeros(len(radii), dtype=bool)
    return np.array([bool(obstacles.sphere_touches(c, r).any()) for c, r in zip(centers, radii)], dtype=bool)


def seen_mask(grid: Grid | Window, free: np.ndarray, covered: np.ndarray, centers: np.ndarray,
              radii: np.ndarray, obstacles: Obstacles,
              progress: Callable[[float], None] | None = None, *, cull: bool = True,
              robots: np.ndarray | None = None, touches: np.ndarray | None = None,
              columns: dict | None = None) -> tuple[np.ndarray, SightStats]:
    """Free voxels some robot sees: ``grid.shape`` bool, and the work done.

    ``free``, ``covered``: ``grid.shape`` bool (free space; geometrically covered, which
    every seen voxel must be). ``centers: (n, 3)`` [m], ``radii: (n,)`` [m]. ``cull``: cast
    only rays that could be blocked (same answer, see the module docstring). ``robots``:
    indices of the robots to use (default all); ``touches``: :func:`robots_touching`, when
    already known; ``columns``: robot index -> :func:`verify.cover.sphere_columns` on ``grid``,
    for the robots whose columns are already known (others are worked out). On a
    :class:`Window` the answer is the whole grid's, cut to the window.
    """
    centers = np.asarray(centers, dtype=float).reshape(-1, 3)
    radii = np.asarray(radii, dtype=float).reshape(-1)
    idx = np.arange(len(radii)) if robots is None else np.asarray(robots, dtype=np.int64)
    if touches is None:
        touches = np.zeros(len(radii), dtype=bool)
        touches[idx] = robots_touching(obstacles, centers[idx], radii[idx])
    stats = SightStats()
    order = sorted(idx.tolist(), key=lambda i: (bool(touches[i]), -radii[i], i))
    shapes = None
    if cull and len(obstacles):
        # Every segment runs from a robot to a cell centre of the whole grid: the box around
        # them all (the whole grid's, so every slab culls with the same shapes).
        whole = getattr(grid, "parent", grid)
        ends = np.array([[whole.axis(a)[0] for a in range(3)], [whole.axis(a)[-1] for a in range(3)]])
        pts = np.vstack([ends, centers])
        shapes = obstacles.cull_shapes(pts.min(axis=0), pts.max(axis=0))
    nx, ny, nz = grid.shape

    def pieces_of(i: int):
        """Robot ``i``'s column intervals: ``(rays, clear)``, each ``(col, k0, k1)`` or None:
        cells that may need a ray, cells it sees without one."""
        cols = columns.get(i) if columns is not None else None
        if cols is None and (columns is None or i not in columns):
            cols = sphere_columns(grid, centers[i], radii[i])
        if cols is None:
            return None, None
        ii, jj = np.nonzero(cols.klo <= cols.khi)
        klo, khi = cols.klo[ii, jj], cols.khi[ii, jj]
        col = (cols.i0 + ii) * ny + (cols.j0 + jj)
        if not touches[i]:
            return None, (col, klo, khi)
        if shapes is None:
            return (col, klo, khi), None
        args = (grid, centers[i], radii[i], cols.i0 + ii, cols.j0 + jj, klo, khi)
        lo_b, hi_b = _ball_intervals(*args, shapes[0], shapes[1])
        lo_t, hi_t = _triangle_intervals(*args, shapes[2], obstacles.cull_slack)
        return _split(col, klo, khi, np.concatenate([lo_b, lo_t], axis=1), np.concatenate([hi_b, hi_t], axis=1))

    # Pass 1: every cell some robot sees without a ray, as +1/-1 marks along z (as in
    # verify.cover). The ray intervals are kept for pass 2 while they fit a budget of about
    # 3 bytes a cell of the grid; past it pass 2 works them out again (same answer).
    marks = np.zeros((nx, ny, nz + 1), dtype=np.int32)
    flat_marks = marks.reshape(-1)
    starts: list[np.ndarray] = []
    ends: list[np.ndarray] = []
    pending = 0
    jobs: list[tuple[int, tuple | None]] = []
    budget = max(1_000_000, grid.size // 8)
    for i in order:
        rays, clear = pieces_of(i)
        if not touches[i] and clear is not None:
            stats.quiet.add(int(i))
        if rays is not None and len(rays[0]):
            keep = budget >= len(rays[0])
            budget -= len(rays[0]) if keep else 0
            jobs.append((i, rays if keep else None))
        if clear is not None and len(clear[0]):
            c, a, b = clear
            starts.append(c * (nz + 1) + a)
            ends.append(c * (nz + 1) + b + 1)
            pending += len(c)
        if pending >= MARKS_PER_FLUSH:
            add_marks(flat_marks, starts, ends)
            starts, ends, pending = [], [], 0
    add_marks(flat_marks, starts, ends)
    del starts, ends
    np.cumsum(marks, axis=2, out=marks)
    need = free & covered & (marks[:, :, :nz] <= 0)  # still waiting for a robot that sees it
    del marks, flat_marks
    stats.robots_without_rays = len(stats.quiet)
    # Pass 2: the rays, robot by robot; a cell one robot sees is not cast again.
    flat_need = need.reshape(-1)
    axes = [grid.axis(a) for a in range(3)]
    for step, (i, rays) in enumerate(jobs):
        if progress is not None:
            progress(step / max(1, len(jobs)))
        col, k0, k1 = rays if rays is not None else pieces_of(i)[0]
        stats.rays += _cast(flat_need, axes, ny, nz, centers[i], col, k0, k1, obstacles)
    if progress is not None:
        progress(1.0)
    return free & covered & ~need, stats


def _cast(flat_need: np.ndarray, axes, ny: int, nz: int, c: np.ndarray, col: np.ndarray,
          k0: np.ndarray, k1: np.ndarray, obstacles: Obstacles) -> int:
    """Cast robot ``c``'s rays to the cells still needed in the column intervals
    ``col (m,)`` (flat column index), ``k0..k1`` inclusive; clear the cells it sees in
    ``flat_need`` (``(nx*ny*nz,)`` bool, a view). Returns the rays cast."""
    rel = [(axes[a] - c[a]).astype(np.float32) for a in range(3)]  # as the unculled kernel did
    origin = obstacles.local(c)
    lengths = k1 - k0 + 1
    ends = np.cumsum(lengths)
    cast = 0
    s = 0
    while s < len(col):
        # Whole intervals per batch, about CELLS_PER_SLAB cells.
        e = int(np.searchsorted(ends, (ends[s - 1] if s else 0) + CELLS_PER_SLAB, side="right"))
        e = max(e, s + 1)
        ln = lengths[s:e]
        first = col[s:e] * nz + k0[s:e]
        offs = np.cumsum(ln) - ln
        vox = np.repeat(first - offs, ln) + np.arange(int(ln.sum()))
        vox = vox[flat_need[vox]]
        s = e
        if len(vox) == 0:
            continue
        cc, k = np.divmod(vox, nz)
        i, j = np.divmod(cc, ny)
        rays = np.empty((len(vox), 6), dtype=np.float32)
        rays[:, :3] = origin
        rays[:, 3], rays[:, 4], rays[:, 5] = rel[0][i], rel[1][j], rel[2][k]
        visible = ~obstacles.occluded(rays, tfar=SIGHT_TFAR)
        flat_need[vox[visible]] = False
        cast += len(vox)
    return cast


def _ball_intervals(grid, c: np.ndarray, r: float, gi: np.ndarray, gj: np.ndarray,
                    klo: np.ndarray, khi: np.ndarray, ball_c: np.ndarray,
                    ball_r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per column of robot ``c``'s sphere (cells ``gi, gj``, z cells ``klo..khi``, all
    ``(m,)``), per ball that the sphere can reach, the z-cell interval that holds every cell
    whose segment from ``c`` may meet the ball (the cone and plane of the module docstring).
    Returns ``(lo, hi)``, ``(m, K) int64``, clipped to ``klo..khi``; empty where ``lo > hi``.
    """
    d_vec = ball_c - c
    dist = np.sqrt(np.einsum("ij,ij->i", d_vec, d_vec))
    near = np.flatnonzero(dist < r + ball_r)
    m = len(gi)
    lo = np.empty((m, len(near)), dtype=np.int64)
    hi = np.empty((m, len(near)), dtype=np.int64)
    if not len(near):
        return lo, hi
    wx = grid.axis(0)[gi] - c[0]
    wy = grid.axis(1)[gj] - c[1]
    h2 = wx * wx + wy * wy
    z0, hz = grid.lo[2], float(grid.spacing[2])
    big = r + 2 * hz  # every t of the sphere lies in [-big, big]
    for col, b in enumerate(near):
        d, rho = float(dist[b]), float(ball_r[b])
        if d <= rho:  # the robot is in the ball: anything may be hidden
            lo[:, col], hi[:, col] = klo, khi
            continue
        ux, uy, uz = d_vec[b] / d
        cos2 = 1.0 - (rho / d) ** 2
        plane = d - rho
        g = wx * ux + wy * uy               # w . u = g + uz * t, with t = z - c_z
        # The plane w . u >= d - rho.
        with np.errstate(divide="ignore", invalid="ignore"):
            tl, th = np.full(m, -big), np.full(m, big)
            _bound(tl, th, uz, plane - g)
            # The cone: (g + uz t)^2 >= cos2 (h2 + t^2), i.e. A t^2 + 2 B t + C >= 0.
            a_ = uz * uz - cos2
            if abs(a_) >= FLAT_CONE:
                b_ = g * uz
                c_ = g * g - cos2 * h2
                disc = b_ * b_ - a_ * c_
                sq = np.sqrt(np.maximum(disc, 0.0))
                q = -(b_ + np.copysign(sq, b_))      # the stable pair of roots q / A, C / q
                r1 = q / a_
                with np.errstate(over="ignore"):     # a subnormal q: the far root is at infinity
                    r2 = np.where(q != 0, c_ / np.where(q != 0, q, 1.0), r1)
                t1, t2 = np.minimum(r1, r2), np.maximum(r1, r2)
                real = disc >= 0
                if a_ < 0:      # the cone holds a bounded piece of the column: [t1, t2]
                    tl = np.where(real, np.maximum(tl, t1), big)
                    th = np.where(real, np.minimum(th, t2), -big)
                elif uz > 0:    # the column's upper end lies in the cone: [t2, oo)
                    tl = np.where(real, np.maximum(tl, t2), tl)
                else:           # its lower end does: (-oo, t1]
                    th = np.where(real, np.minimum(th, t1), th)
        lo[:, col], hi[:, col] = _cells(tl, th, c[2], z0, hz, big, klo, khi)
    return lo, hi


def _triangle_intervals(grid, c: np.ndarray, r: float, gi: np.ndarray, gj: np.ndarray,
                        klo: np.ndarray, khi: np.ndarray, tris: np.ndarray,
                        slack: float) -> tuple[np.ndarray, np.ndarray]:
    """As :func:`_ball_intervals`, for big triangles ``tris (t, 3, 3)`` [m]: per column,
    the z-cell interval holding every cell whose segment from ``c`` may come within
    ``slack`` of the triangle (the four planes of the module docstring)."""
    m = len(gi)
    if not len(tris):
        return np.empty((m, 0), dtype=np.int64), np.empty((m, 0), dtype=np.int64)
    nearest = np.clip(c, tris.min(axis=1), tris.max(axis=1))
    dbox = np.linalg.norm(nearest - c, axis=1)
    near = np.flatnonzero(dbox <= r + slack)
    lo = np.empty((m, len(near)), dtype=np.int64)
    hi = np.empty((m, len(near)), dtype=np.int64)
    if not len(near):
        return lo, hi
    wx = grid.axis(0)[gi] - c[0]
    wy = grid.axis(1)[gj] - c[1]
    z0, hz = grid.lo[2], float(grid.spacing[2])
    big = r + 2 * hz
    for col, t in enumerate(near):
        a, b, e = tris[t] - c
        normal = _cross(b - a, e - a)
        length = float(np.linalg.norm(normal))
        h = float(normal @ a) / length if length > 0 else 0.0
        reach = max(abs(h), float(dbox[t])) - slack   # |q - c| >= reach for q near T
        if length == 0 or abs(h) <= slack or reach <= 0:
            lo[:, col], hi[:, col] = klo, khi           # degenerate or too close: no culling
            continue
        normal = normal / length * np.sign(h)
        bounds = [(normal, abs(h) - slack)]
        for p, q, other in ((a, b, e), (b, e, a), (e, a, b)):
            n = _cross(p, q)
            ln = float(np.linalg.norm(n))
            if ln <= 1e-12 * float(np.linalg.norm(p) * np.linalg.norm(q)):
                continue  # c on the edge's line: no plane, no bound (looser, still safe)
            n = n / ln
            if n @ other < 0:
                n = -n
            bounds.append((n, -slack * r / reach))
        tl, th = np.full(m, -big), np.full(m, big)
        with np.errstate(divide="ignore", invalid="ignore"):
            for n, beta in bounds:
                _bound(tl, th, n[2], beta - n[0] * wx - n[1] * wy)
        lo[:, col], hi[:, col] = _cells(tl, th, c[2], z0, hz, big, klo, khi)
    return lo, hi


def _cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``numpy.cross`` of two ``(3,)`` vectors, the same products in the same order (so the
    same bits), without its per-call overhead: it is called for every triangle a robot's
    sphere reaches."""
    u0, u1, u2 = float(u[0]), float(u[1]), float(u[2])
    v0, v1, v2 = float(v[0]), float(v[1]), float(v[2])
    return np.array([u1 * v2 - u2 * v1, u2 * v0 - u0 * v2, u0 * v1 - u1 * v0])


def _bound(tl: np.ndarray, th: np.ndarray, a: float, rhs: np.ndarray) -> None:
    """Narrow the intervals ``tl..th`` (in place) to the t with ``a * t >= rhs``."""
    if a > FLAT_BOUND:
        np.maximum(tl, rhs / a, out=tl)
    elif a < -FLAT_BOUND:
        np.minimum(th, rhs / a, out=th)
    else:
        dead = rhs > FLAT_RHS
        tl[dead] = np.inf
        th[dead] = -np.inf


def _cells(tl: np.ndarray, th: np.ndarray, cz: float, z0: float, hz: float, big: float,
           klo: np.ndarray, khi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The z cells (clipped to ``klo..khi``) whose centres ``z = cz + t`` have t in
    ``tl..th``, one cell wider each side so rounding never drops one; ``lo > hi`` when none."""
    empty = tl > th
    tl = np.clip(tl, -big, big)
    th = np.clip(th, -big, big)
    kl = np.ceil((cz + tl - z0) / hz - 0.5).astype(np.int64) - 1
    kh = np.floor((cz + th - z0) / hz - 0.5).astype(np.int64) + 1
    return np.where(empty, khi + 1, np.maximum(kl, klo)), np.where(empty, klo - 1, np.minimum(kh, khi))


def _split(col: np.ndarray, klo: np.ndarray, khi: np.ndarray, lo: np.ndarray, hi: np.ndarray):
    """Cut each column's sphere interval ``klo..khi`` into the union of the intervals
    ``lo..hi`` (``(m, K)``, possibly empty or overlapping) and the rest.

    Returns ``(pieces, gaps)``, each ``(col, k0, k1)`` flat arrays of disjoint inclusive
    intervals: pieces tile the union, gaps tile the rest of the sphere's column."""
    m, n = lo.shape
    if n == 0:
        empty = np.zeros(0, dtype=np.int64)
        return (empty, empty, empty), (col, klo, khi)
    none = lo > hi
    lo = np.where(none, khi[:, None] + 1, lo)
    hi = np.where(none, klo[:, None] - 1, hi)
    order = np.argsort(lo, axis=1, kind="stable")   # empty ones last
    lo = np.take_along_axis(lo, order, axis=1)
    hi = np.take_along_axis(hi, order, axis=1)
    none = np.take_along_axis(none, order, axis=1)
    # Largest end among the earlier intervals (klo - 1 before the first).
    reach = np.maximum.accumulate(np.concatenate([(klo - 1)[:, None], hi], axis=1), axis=1)
    prev = reach[:, :n]
    p0 = np.maximum(lo, prev + 1)
    keep = ~none & (p0 <= hi)
    g0, g1 = prev + 1, np.minimum(lo - 1, khi[:, None])
    gap = ~none & (g0 <= g1)
    last0 = reach[:, n] + 1
    tail = last0 <= khi
    colm = np.broadcast_to(col[:, None], lo.shape)
    pieces = (colm[keep], p0[keep], hi[keep])
    gaps = (np.concatenate([colm[gap], col[tail]]), np.concatenate([g0[gap], last0[tail]]),
            np.concatenate([g1[gap], khi[tail]]))
    return pieces, gaps


# -- unobservable water -----------------------------------------------------------------------

#: Rays the search for observers may cast in one verification, at most. The cells its
#: search has not finished within it go to the proof by box pairs (:mod:`verify.occlusion`),
#: which shows them for sets of positions at once. (A fjord sealed from the robots by a slit
#: holds thousands of candidate voxels with some 10^5 reachable positions in range behind
#: its walls: the search alone cannot finish there at any budget a run affords. The search
#: stays first because most cells it is asked about are seen from a near neighbour.)
OBSERVE_RAYS = 1_000_000
#: The proof by box pairs is asked only with at most this many reachable positions in range
#: of the cells left (its octree holds about 100 B a position); past it they are not shown.
PROOF_OBSERVERS = 4_000_000
#: Rays and pair tests the proof by box pairs may make for refined points
#: (:func:`unobservable_points`), at most: a fifth of a voxel question's. A deployment far
#: from done fails water beside every surface, 10^5 points and more, nearly all of it
#: observable; past this budget the points left are not shown (their voxels fail), and a
#: later check of the run, with fewer left, asks them again.
POINT_PROOF_QUERIES = 10_000_000
# Observer-candidate pairs handled at once (about 60 B each).
OBSERVE_BATCH = 2_000_000
# The first shell of offsets tried (the 26 neighbours), then shells this many times larger.
OBSERVE_GROWTH = 8


@dataclass
class Observability:
    """What :func:`unobservable_cells` found: ``unobservable (n,) bool`` over the cells asked
    (shown: no reachable position within range sees it), ``not_shown`` cells whose search the
    ray budget stopped (they count as observable), the rays cast and the range [m]."""

    unobservable: np.ndarray
    not_shown: int = 0
    rays: int = 0
    range_m: float = 0.0
    proof_queries: int = 0    # queries of the box pairs' proof (verify.occlusion), if asked
    pairs_blocked: int = 0
    observable: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))   # shown seen
    moot: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))   # its group decided


def observer_offsets(spacing, r_max: float) -> np.ndarray:
    """Every cell offset ``(m, 3) int64`` whose centre lies within ``r_max`` [m] of a cell's
    centre (``|offset * spacing|^2 <= r_max^2``, float64), the cell itself left out, nearest
    first (ties in C order of the offset)."""
    s = np.asarray(spacing, dtype=np.float64)
    k = [int(np.floor(r_max / s[a])) for a in range(3)]
    axes = [np.arange(-k[a], k[a] + 1, dtype=np.int64) for a in range(3)]
    out, dist = [], []
    r2 = r_max * r_max
    for i in axes[0]:
        j, l = np.meshgrid(axes[1], axes[2], indexing="ij")
        d2 = (i * s[0]) ** 2 + (j * s[1]) ** 2 + (l * s[2]) ** 2
        keep = d2 <= r2
        if i == 0:
            keep &= (j != 0) | (l != 0)
        out.append(np.stack([np.full(int(keep.sum()), i), j[keep], l[keep]], axis=1))
        dist.append(d2[keep])
    off = np.concatenate(out) if out else np.zeros((0, 3), dtype=np.int64)
    d2 = np.concatenate(dist) if dist else np.zeros(0)
    # The offsets are made in C order, so a stable sort by distance leaves ties in it: the
    # order of sorting by (distance, x, y, z), at a third of the cost.
    order = np.argsort(d2, kind="stable")
    return off[order]


def unobservable_cells(reach, cells: np.ndarray, r_max: float, obstacles: Obstacles, *,
                       budget: int | None = None, memo: dict[Any, Any] | None = None) -> Observability:
    """Which of ``cells (n, 3) int`` no reachable robot position sees within ``r_max`` [m].

    ``reach``: a :class:`verify.reach.ReachMap`. A cell is *observable* when some reachable
    position's centre ``c`` within ``r_max`` of its centre ``p`` has a clear segment to it
    (the line-of-sight rule: one occlusion ray from ``c`` toward ``p``, ``tfar`` =
    :data:`SIGHT_TFAR`). The search is exhaustive: every reachable position within range is
    tried, nearest first, in shells (the 26 neighbours, then shells :data:`OBSERVE_GROWTH`
    times larger, at most :data:`OBSERVE_BATCH` offsets), and a cell stops at its first
    clear ray; a cell is *unobservable* only
    when every reachable position within range has been tried and every ray was blocked (or
    there is none). When the next batch of rays would pass ``budget`` (default
    :data:`OBSERVE_RAYS`), the cells still open are asked of the proof by box pairs
    (:func:`verify.occlusion.unseen_by_pairs`, the same rule over the reachable positions in
    range); those it does not decide within its own budget are not shown unobservable
    (``not_shown``) and count as observable. Deterministic: the cells, the shells and the
    budgets are those of the whole grid, whatever the slabs.

    ``memo``: a dict the caller keeps over the checks of one run: the cells decided
    (unobservable, or seen from a reachable position) are kept under the reachable positions'
    digest and the range, and not asked again (they do not depend on the robots). The answer
    is the same; the figures count what this call asked.
    """
    cells = np.asarray(cells, dtype=np.int64).reshape(-1, 3)
    if memo is None:
        return _search(reach, cells, r_max, obstacles, budget)
    _, ny, nz = reach.grid.shape
    code = (cells[:, 0] * ny + cells[:, 1]) * nz + cells[:, 2]
    key = (reach.digest(), tuple(reach.grid.shape), float(r_max),
           float(reach.body_radius))
    shown, seen = memo.get(key, (np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)))
    known_u, known_s = np.isin(code, shown), np.isin(code, seen)
    ask = np.flatnonzero(~(known_u | known_s))
    part = _search(reach, cells[ask], r_max, obstacles, budget)
    out = Observability(known_u.copy(), part.not_shown, part.rays, part.range_m, part.proof_queries,
                        part.pairs_blocked, known_s.copy())
    out.unobservable[ask] = part.unobservable
    out.observable[ask] = part.observable
    memo[key] = (np.union1d(shown, code[ask][part.unobservable]), np.union1d(seen, code[ask][part.observable]))
    return out


def unobservable_points(reach, points: np.ndarray, r_max: float, obstacles: Obstacles, *,
                        budget: int | None = None, groups: np.ndarray | None = None) -> Observability:
    """Which of ``points (n, 3)`` [m] no reachable robot position sees within ``r_max`` [m]:
    :func:`unobservable_cells`' rule and search for points inside the grid that need not be
    voxel centres (the refined points of :mod:`verify.refine`, water a voxel's centre does
    not stand for). An observer is a reachable position's centre within ``r_max`` of the
    point (float64) with a clear segment to it; the point's own voxel is one when it is a
    reachable position. Points must lie in distinct cells of a lattice of 1/16 voxel (the
    proof by box pairs orders them on it); the refined points lie an eighth of a voxel apart.

    ``groups (n,) int``: a group is observable as soon as one of its points is, and its other
    points are then asked no more (``moot``, neither shown): the caller that sets a voxel
    apart only when all its points are unobservable needs no more, and an observable point
    is usually found in the first shells while an unobservable one costs the whole search."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    grid = reach.grid
    cells = grid.cell_of(points)
    return _search(reach, cells, r_max, obstacles, budget, points=points,
                   groups=None if groups is None else np.asarray(groups).reshape(-1))


def _search(reach, cells: np.ndarray, r_max: float, obstacles: Obstacles, budget: int | None,
            points: np.ndarray | None = None, groups: np.ndarray | None = None) -> Observability:
    """:func:`unobservable_cells` without a memo; with ``points`` (one inside each of
    ``cells``) and ``groups``, :func:`unobservable_points`."""
    budget = OBSERVE_RAYS if budget is None else budget
    cells = np.asarray(cells, dtype=np.int64).reshape(-1, 3)
    n = len(cells)
    result = Observability(np.zeros(n, dtype=bool), range_m=float(r_max), observable=np.zeros(n, dtype=bool))
    if not n:
        return result
    grid = reach.grid
    shape = np.asarray(grid.shape, dtype=np.int64)
    if points is None:
        offsets = observer_offsets(grid.spacing, r_max) if r_max > 0 else np.zeros((0, 3), dtype=np.int64)
        targets = grid.centres(cells)
    else:
        # Every centre within r_max of a point lies within r_max plus half the voxel's
        # diagonal of its voxel's centre, its own voxel first; the exact range is asked below.
        rho = 0.5 * float(np.linalg.norm(np.asarray(grid.spacing, dtype=np.float64)))
        offsets = np.concatenate([np.zeros((1, 3), dtype=np.int64), observer_offsets(grid.spacing, r_max + rho)]) \
            if r_max > 0 else np.zeros((0, 3), dtype=np.int64)
        targets = points
    r2 = float(r_max) * float(r_max)
    open_ = np.arange(n)                       # cells whose search goes on
    moot = np.zeros(n, dtype=bool)             # points whose group another point decided
    start, size = 0, 26
    rays = 0
    stopped = False
    while len(open_) and start < len(offsets) and not stopped:
        chunk = offsets[start:start + size]
        seen = np.zeros(len(open_), dtype=bool)
        per = max(1, OBSERVE_BATCH // len(chunk))
        for b0 in range(0, len(open_), per):
            mine = np.arange(b0, min(len(open_), b0 + per))
            who = np.repeat(mine, len(chunk))
            obs = cells[open_[who]] + np.tile(chunk, (len(mine), 1))
            ok = np.all((obs >= 0) & (obs < shape), axis=1)
            who, obs = who[ok], obs[ok]
            ok = reach.contains(obs)
            who, obs = who[ok], obs[ok]
            centres = grid.centres(obs)
            if points is not None:
                d = centres - targets[open_[who]]
                ok = np.einsum("ij,ij->i", d, d) <= r2
                who, centres = who[ok], centres[ok]
            if not len(who):
                continue
            if rays + len(who) > budget:   # not finished: these cells are not shown unobservable
                stopped = True
                break
            clear = ~segments_blocked(obstacles, centres, targets[open_[who]])
            rays += len(who)
            seen[np.unique(who[clear])] = True
        if groups is None:
            open_ = open_[~seen]
        else:   # a group seen once is decided: none of its points is asked again
            drop = np.isin(groups[open_], groups[open_[seen]])
            moot[open_[drop & ~seen]] = True
            open_ = open_[~drop]
        start += len(chunk)
        size = min(size * OBSERVE_GROWTH, OBSERVE_BATCH)
    result.rays = rays
    result.observable[:] = True
    result.observable[open_] = False
    result.observable[moot] = False
    result.moot = moot
    if not stopped:
        result.unobservable[open_] = True
        return result
    # What the search left open is asked of box pairs (verify.occlusion): the same rule,
    # proved for sets of positions at once.
    from uwcover_verify.occlusion import unseen_by_pairs

    left = cells[open_]
    reach_m = r_max if points is None else r_max + rho
    k = np.ceil(reach_m / grid.spacing).astype(np.int64)
    lo, hi = left.min(axis=0) - k, left.max(axis=0) + k + 1
    if reach.count_in(lo, hi) > PROOF_OBSERVERS:     # the trees would not fit: not shown
        result.not_shown = int(len(open_))
        return result
    observers = reach.cells_in(lo, hi)
    proof = unseen_by_pairs(grid, left, observers, r_max, obstacles,
                            budget=None if points is None else POINT_PROOF_QUERIES,
                            points=None if points is None else points[open_])
    result.unobservable[open_[proof.unobservable]] = True
    result.observable[open_[proof.observable]] = True
    result.not_shown = proof.not_shown
    result.proof_queries, result.pairs_blocked = proof.queries, proof.pairs_blocked
    return result
