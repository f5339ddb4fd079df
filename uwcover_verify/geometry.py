"""The verifier's own ground truth: Open3D queries built from the scene's obstacle meshes.

The meshes come from the scene file format (``uwcover.geometry.shapes``); every query here is
built by the verifier itself. Occupancy is asked of one obstacle at a time, because ray
parity counts the overlap of two solids (a rock on the seabed) as outside. Segment tests use
one scene holding every obstacle (any surface crossed blocks the segment).

The local frame: Open3D works in float32, whose steps are 0.5 m at 7e6 m (a UTM northing).
Every coordinate handed to Open3D is first moved, in float64, into a local frame by
subtracting :attr:`Obstacles.origin` (the workspace's minimum corner for a scene), so its
float32 error is that of a coordinate no larger than the site. Every method takes and
returns points in the user's frame except :meth:`Obstacles.occluded`, whose float32 rays are
local (build them with :meth:`Obstacles.local`).

One :class:`Obstacles` must not be queried from several Python threads at once (Open3D).
"""
from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import NamedTuple

import numpy as np

from uwcover.geometry._open3d import o3d

# Occlusion rays per Open3D call: 2 M rays are 48 MB of float32.
RAY_CHUNK = 2_000_000
# Parity rays per occupancy query, majority vote: one ray through an edge or a vertex counts
# a crossing twice, and voxel centres over a regular seabed grid meet edges often.
OCCUPANCY_RAYS = 3
# Cells per batch of columns in :meth:`Obstacles.solid_grid` (bounds its temporaries).
COLUMN_CELLS = 4_000_000
# Float32 geometry: distances closer than this to the bound are not trusted [m, relative].
DISTANCE_SLACK = 1e-5
# Line-of-sight culling (see :meth:`Obstacles.cull_shapes`) keeps this much [m] plus
# CULL_SLACK_REL times the largest local coordinate away from every triangle: Open3D's
# float32 rays and vertices are off by a few float32 steps (6e-8 relative each), so a ray the
# float64 test keeps this far from a triangle cannot touch it in float32 either.
CULL_SLACK_ABS = 1e-3
CULL_SLACK_REL = 1e-4
# Triangles with an edge longer than this fraction of their obstacle's ball (a box's faces,
# a seabed's walls and floor) are culled one by one, at most CULL_MAX_TRIANGLES of them per
# obstacle; the rest go into balls.
CULL_BIG_TRIANGLE = 0.25
CULL_MAX_TRIANGLES = 64
# A cluster of small triangles is split in two while both halves' balls are this much
# smaller: spheres stay whole (a half sphere's ball is no smaller), a seabed breaks into tiles.
CLUSTER_GAIN = 0.85
CLUSTER_MIN_TRIANGLES = 16
CLUSTER_MAX_DEPTH = 8


def _scene(vertices: np.ndarray, faces: np.ndarray):
    """An Open3D scene of ``vertices (v, 3)`` already in the local frame."""
    rs = o3d.t.geometry.RaycastingScene()
    rs.add_triangles(o3d.core.Tensor(np.ascontiguousarray(vertices, dtype=np.float32)),
                     o3d.core.Tensor(np.ascontiguousarray(faces, dtype=np.uint32)))
    return rs


class _Mesh(NamedTuple):
    vertices: np.ndarray  # (v, 3) float64 [m]
    faces: np.ndarray     # (f, 3) int64


class Obstacles:
    """Closed obstacle solids and the queries the checks need.

    ``meshes``: closed triangle meshes (anything with ``vertices (v, 3)`` and ``faces (f, 3)``),
    one per obstacle [m]. ``origin (3,) float64`` [m]: the local frame's origin (see the module
    docstring); default the minimum corner of every vertex.
    """

    def __init__(self, meshes: Sequence, origin=None):
        self.vertices = [np.asarray(m.vertices, dtype=np.float64) for m in meshes]
        self.faces = [np.asarray(m.faces, dtype=np.int64) for m in meshes]
        if self.vertices:
            self.boxes = np.array([[v.min(axis=0), v.max(axis=0)] for v in self.vertices])
        else:
            self.boxes = np.zeros((0, 2, 3))
        if origin is None:
            origin = self.boxes[:, 0].min(axis=0) if len(self.boxes) else np.zeros(3)
        self.origin = np.asarray(origin, dtype=np.float64).reshape(3)
        local = [v - self.origin for v in self.vertices]  # float64 first: then float32 in _scene
        self._solids = [_scene(v, f) for v, f in zip(local, self.faces)]
        self._all = None
        if self.vertices:
            offsets = np.cumsum([0] + [len(v) for v in self.vertices[:-1]])
            self._all = _scene(np.vstack(local), np.vstack([f + o for f, o in zip(self.faces, offsets)]))
        self._cull: dict = {}
        # The largest local coordinate Open3D sees from the obstacles [m]: scales float32 slack.
        self.local_extent = float(np.abs(self.boxes - self.origin).max()) if len(self.boxes) else 0.0

    def __reduce__(self):
        # Open3D's scenes do not pickle: a copy (a cluster's worker) rebuilds them from the
        # meshes, the same solids in the same local frame.
        return Obstacles, ([_Mesh(v, f) for v, f in zip(self.vertices, self.faces)], self.origin)

    @classmethod
    def from_scene(cls, scene) -> "Obstacles":
        """The scene's obstacles, in a local frame at the workspace's minimum corner."""
        from uwcover.geometry.shapes import obstacle_meshes

        return cls(obstacle_meshes(scene), origin=scene.workspace.min)

    def local(self, points: np.ndarray) -> np.ndarray:
        """``points (n, 3)`` [m, user frame] as float32 in the local frame: subtracted in
        float64, then rounded."""
        return (np.asarray(points, dtype=np.float64).reshape(-1, 3) - self.origin).astype(np.float32)

    def __len__(self) -> int:
        return len(self.vertices)

    # -- occupancy -------------------------------------------------------------------------
    def inside_each(self, k: int, points: np.ndarray) -> np.ndarray:
        """Whether each point lies inside obstacle ``k``. ``(n, 3)`` [m] -> ``(n,) bool``.

        The answer for a point depends on that point alone (Open3D draws its parity rays from
        a fixed seed), never on the others asked with it: the blocked verifier relies on it."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        out = np.zeros(len(points), dtype=bool)
        lo, hi = self.boxes[k]
        near = np.all((points >= lo) & (points <= hi), axis=1)
        if near.any():
            out[near] = self._occupied(k, points[near])
        return out

    def _occupied(self, k: int, points: np.ndarray) -> np.ndarray:
        """Open3D's occupancy of obstacle ``k`` at ``points (n, 3)`` [m]: ``(n,) bool``."""
        q = o3d.core.Tensor(np.ascontiguousarray(self.local(points)))
        return np.asarray(self._solids[k].compute_occupancy(q, nsamples=OCCUPANCY_RAYS).numpy(), dtype=bool)

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Whether each point lies inside any obstacle. ``(n, 3) float`` [m] -> ``(n,) bool``.

        :meth:`inside_each` of every obstacle, each asked of the same points in the same
        order (:meth:`in_boxes`)."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        out = np.zeros(len(points), dtype=bool)
        for k, idx in self.in_boxes(points):
            out[idx] |= self._occupied(k, points[idx])
        return out

    def in_boxes(self, points: np.ndarray, pad: float = 0.0) -> Iterator[tuple[int, np.ndarray]]:
        """For each obstacle ``k`` whose bounding box grown by ``pad`` [m] holds some of
        ``points (n, 3)`` [m]: ``(k, their indices)``, ascending. The points are sorted by x
        once and each box takes its window of them, not every point against every box: a
        kelp forest has hundreds of obstacles, each holding a sliver of the points."""
        if not len(self) or not len(points):
            return
        order = np.argsort(points[:, 0], kind="stable")
        xs = points[order, 0]
        for k, (lo, hi) in enumerate(self.boxes):
            lo, hi = lo - pad, hi + pad
            a, b = np.searchsorted(xs, lo[0], "left"), np.searchsorted(xs, hi[0], "right")
            if a >= b:
                continue
            idx = np.sort(order[a:b])
            idx = idx[np.all((points[idx] >= lo) & (points[idx] <= hi), axis=1)]
            if len(idx):
                yield k, idx

    def solid_grid(self, grid) -> np.ndarray:
        """Which voxel centres of ``grid`` lie inside an obstacle, ``grid.shape`` bool.

        ``grid``: a :class:`verify.grid.Grid` or a :class:`verify.grid.Window` of one (whole
        z columns). Equal to asking :meth:`inside_each` of every centre in each obstacle's
        bounding box, at a fraction of the queries: one vertical ray per column of cells lists
        where the column crosses the obstacle's surface; between two crossings every centre
        shares one state, asked of the first and the last centre of the run. When they
        disagree (a crossing the ray missed) or a centre lies within float32 reach of a
        crossing, each centre of the run is asked on its own.

        Each column's answer depends on that column alone (its ray, its centres), not on the
        columns batched with it nor on the window: the blocked verifier cuts the grid into
        slabs and must get the same voxels.
        """
        solid = np.zeros(grid.shape, dtype=bool)
        for k in range(len(self)):
            lo, hi = self.boxes[k]
            rng = [grid.index_range(a, lo[a], hi[a]) for a in range(3)]
            if any(first > last for first, last in rng):
                continue
            axes = [grid.axis(a)[first:last + 1] for a, (first, last) in enumerate(rng)]
            rows = max(1, COLUMN_CELLS // (len(axes[1]) * len(axes[2])))
            for r0 in range(0, len(axes[0]), rows):
                xs = axes[0][r0:r0 + rows]
                sub = (slice(rng[0][0] + r0, rng[0][0] + r0 + len(xs)),
                       slice(rng[1][0], rng[1][1] + 1), slice(rng[2][0], rng[2][1] + 1))
                solid[sub] |= self._solid_columns(k, xs, axes[1], axes[2])
        return solid

    def _solid_columns(self, k: int, xs: np.ndarray, ys: np.ndarray, zs: np.ndarray) -> np.ndarray:
        """Occupancy of obstacle ``k`` at the centres ``xs x ys x zs`` [m]: ``(nx, ny, nz) bool``.

        ``zs`` ascending. Every figure below is computed per column (no key shared across
        columns), so a column's answer does not depend on which columns come with it.
        """
        lo, hi = self.boxes[k]
        z0, z1 = float(lo[2]) - 1.0, float(hi[2]) + 1.0
        nx, ny, nz = len(xs), len(ys), len(zs)
        ncol = nx * ny
        gx, gy = np.meshgrid(xs, ys, indexing="ij")
        rays = np.zeros((ncol, 6), dtype=np.float32)
        start_pt = np.stack([gx.ravel(), gy.ravel(), np.full(ncol, z0)], axis=1)
        rays[:, :3] = self.local(start_pt)
        rays[:, 5] = z1 - z0
        lx = self._solids[k].list_intersections(o3d.core.Tensor(rays))
        splits = lx["ray_splits"].numpy().astype(np.int64)
        counts = np.diff(splits)
        hit_z = z0 + lx["t_hit"].numpy().astype(np.float64) * (z1 - z0)
        col_of_hit = np.repeat(np.arange(ncol), counts)
        order = np.lexsort((hit_z, col_of_hit))  # by column, then height
        hz = hit_z[order]
        # Crossings strictly below each centre: a hit at hz is below centre kz iff
        # zs[kz] > hz, i.e. kz >= searchsorted(zs, hz, "right").
        first_above = np.searchsorted(zs, hz, side="right")
        below_n = np.bincount(col_of_hit * (nz + 1) + first_above, minlength=ncol * (nz + 1))
        run = np.cumsum(below_n.reshape(ncol, nz + 1), axis=1)[:, :nz]  # crossings below each centre
        pos = splits[:-1, None] + run                   # index in hz of the first crossing above
        # float32 reach of a crossing: a few float32 steps of the largest local coordinate.
        scale = max(1.0, self.local_extent)
        eps = 1e-4 + 1e-6 * scale
        hz = np.append(hz, np.inf)  # a sentinel: columns with no crossing index it harmlessly
        below = np.where(run > 0, zs[None, :] - hz[np.maximum(pos - 1, 0)], np.inf)
        above = np.where(run < counts[:, None], hz[pos] - zs[None, :], np.inf)
        near = (np.minimum(below, above) < eps).ravel()
        start = np.ones((ncol, nz), dtype=bool)
        start[:, 1:] = run[:, 1:] != run[:, :-1]
        start = start.ravel()
        seg = np.cumsum(start) - 1
        first = np.flatnonzero(start)
        last = np.append(first[1:] - 1, ncol * nz - 1)

        def centres(flat: np.ndarray) -> np.ndarray:
            c, kz = np.divmod(flat, nz)
            i, j = np.divmod(c, ny)
            return np.stack([xs[i], ys[j], zs[kz]], axis=1)

        state = self.inside_each(k, centres(first))
        bad = state != self.inside_each(k, centres(last))
        out = state[seg]
        redo = np.flatnonzero(bad[seg] | near)
        if len(redo):
            out[redo] = self.inside_each(k, centres(redo))
        return out.reshape(nx, ny, nz)

    # -- segments --------------------------------------------------------------------------
    def blocked(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Whether the segment from each ``a`` to each ``b`` crosses an obstacle surface.

        ``a``: ``(n, 3)`` or ``(3,)``, ``b``: ``(n, 3)`` [m] -> ``(n,) bool``. A segment lying
        wholly inside a solid crosses no surface: test its ends with :meth:`contains` too.
        Zero-length segments are never blocked.
        """
        b = np.asarray(b, dtype=np.float64).reshape(-1, 3)
        a = np.broadcast_to(np.asarray(a, dtype=np.float64).reshape(-1, 3), b.shape)
        rays = np.empty((len(b), 6), dtype=np.float32)
        rays[:, :3] = self.local(a)
        rays[:, 3:] = b - a  # a difference: no frame to subtract
        return self.occluded(rays) & np.any(b != a, axis=1)

    def occluded(self, rays: np.ndarray, tfar: float = 1.0) -> np.ndarray:
        """Whether each segment ``origin -> origin + tfar * direction`` crosses an obstacle
        surface.

        ``rays: (n, 6) float32`` rows ``[ox, oy, oz, dx, dy, dz]`` [m], origins in the local
        frame (:meth:`local`) -> ``(n,) bool``.
        """
        out = np.zeros(len(rays), dtype=bool)
        if self._all is None or len(rays) == 0:
            return out
        for s in range(0, len(rays), RAY_CHUNK):
            chunk = o3d.core.Tensor(np.ascontiguousarray(rays[s:s + RAY_CHUNK], dtype=np.float32))
            out[s:s + RAY_CHUNK] = self._all.test_occlusions(chunk, tnear=0.0, tfar=tfar).numpy().astype(bool)
        return out

    def sphere_touches(self, center: np.ndarray, radius: float) -> np.ndarray:
        """Which obstacle bounding boxes the ball ``center``, ``radius`` [m] reaches: ``(k,) bool``."""
        c = np.asarray(center, dtype=float)
        nearest = np.clip(c, self.boxes[:, 0], self.boxes[:, 1])
        return np.einsum("ij,ij->i", nearest - c, nearest - c) <= radius * radius

    @property
    def cull_slack(self) -> float:
        """Distance [m] culling keeps from every triangle (float32's reach, see the constants)."""
        return CULL_SLACK_ABS + CULL_SLACK_REL * self.local_extent

    def cull_shapes(self, lo, hi) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Shapes that together hold every obstacle triangle a segment inside the box
        ``lo (3,)`` .. ``hi (3,)`` [m] can meet, for line-of-sight culling: ``(ball centres
        (m, 3) [m], ball radii (m,) [m], triangles (t, 3, 3) [m])``.

        Triangles whose bounding box misses the box (grown by :attr:`cull_slack`) are left
        out: a segment with both ends in the box stays in it (a seabed's walls and floor
        outside the workspace go). Big triangles (an edge over :data:`CULL_BIG_TRIANGLE` of the obstacle's ball: box
        faces, a seabed's walls and floor) are kept as they are. The small ones are grouped:
        split in two along the longest axis of their centroids (at the median) while both
        halves' balls are at least :data:`CLUSTER_GAIN` smaller, down to
        :data:`CLUSTER_MIN_TRIANGLES` triangles; a sphere stays one ball, a seabed's surface
        becomes tiles. Each ball is centred on its triangles' bounding box and reaches the
        farthest vertex, then grows by :attr:`cull_slack`: a triangle lies in the hull of
        its vertices, so in the ball. A segment that misses every ball and every big triangle
        (by :attr:`cull_slack`) crosses no obstacle surface.
        """
        key = (tuple(float(x) for x in lo), tuple(float(x) for x in hi))
        if key not in self._cull:
            slack = self.cull_slack
            blo, bhi = np.asarray(lo, dtype=float) - slack, np.asarray(hi, dtype=float) + slack
            centres, radii, tris = [], [], []
            for v, f in zip(self.vertices, self.faces):
                t = v[f]
                inside = np.all((t.max(axis=1) >= blo) & (t.min(axis=1) <= bhi), axis=1)
                f, t = f[inside], t[inside]
                if not len(f):
                    continue
                edge = np.max(np.linalg.norm(t - np.roll(t, 1, axis=1), axis=2), axis=1)
                big = edge > CULL_BIG_TRIANGLE * _ball(v, f)[1]
                if big.sum() > CULL_MAX_TRIANGLES:
                    big[:] = False
                tris.append(t[big])
                for c, r in _clusters(v, f[~big]):
                    centres.append(c)
                    radii.append(r + slack)
            self._cull[key] = (np.array(centres, dtype=float).reshape(-1, 3), np.array(radii, dtype=float),
                               np.concatenate(tris).reshape(-1, 3, 3) if tris else np.zeros((0, 3, 3)))
        return self._cull[key]

    # -- certified mode --------------------------------------------------------------------
    def classify(self, cell_lo: np.ndarray, cell_hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Which axis-aligned cells certainly miss every obstacle and which lie certainly inside one.

        ``cell_lo, cell_hi: (m, 3) float`` [m] -> ``(free (m,) bool, solid (m,) bool)``.
        A cell is free when its centre is outside every solid and farther than its
        half-diagonal from every obstacle surface; solid when its centre is inside obstacle k
        and farther than the half-diagonal from k's surface. Neither: undecided (the caller
        splits it). Distances within a float32 slack of the bound stay undecided.
        """
        lo = np.asarray(cell_lo, dtype=float).reshape(-1, 3)
        hi = np.asarray(cell_hi, dtype=float).reshape(-1, 3)
        m = len(lo)
        if len(self) == 0:
            return np.ones(m, dtype=bool), np.zeros(m, dtype=bool)
        centre = (lo + hi) / 2
        half_diag = np.linalg.norm(hi - lo, axis=1) / 2
        # float32 error scales with the local coordinates Open3D sees, not the user's.
        scale = self.local_extent + float(np.abs(centre - self.origin).max(initial=0.0))
        bound = half_diag + DISTANCE_SLACK * (1.0 + scale)
        # A cell meeting no obstacle's bounding box is free without a distance query (the
        # distance query is Open3D's slowest).
        near = np.zeros(m, dtype=bool)
        for blo, bhi in self.boxes:
            near |= np.all((lo <= bhi + bound[:, None]) & (hi >= blo - bound[:, None]), axis=1)
        free = ~near
        if near.any():
            q = o3d.core.Tensor(np.ascontiguousarray(self.local(centre[near])))
            clear = self._all.compute_distance(q).numpy().astype(float) > bound[near]
            free[near] = clear & ~self.contains(centre[near])
        solid = np.zeros(m, dtype=bool)
        for k in range(len(self)):
            inside = self.inside_each(k, centre) & ~solid
            if inside.any():
                qk = o3d.core.Tensor(np.ascontiguousarray(self.local(centre[inside])))
                deep = self._solids[k].compute_distance(qk).numpy().astype(float) > bound[inside]
                idx = np.flatnonzero(inside)
                solid[idx[deep]] = True
        return free, solid


def _ball(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, float]:
    """A ball holding the triangles ``faces (f, 3)``: centre of their vertices' bounding box,
    radius to the farthest vertex [m]."""
    pts = vertices[np.unique(faces)]
    c = (pts.min(axis=0) + pts.max(axis=0)) / 2
    return c, float(np.sqrt(np.max(np.sum((pts - c) ** 2, axis=1))))


def _clusters(vertices: np.ndarray, faces: np.ndarray) -> list[tuple[np.ndarray, float]]:
    """Balls over clusters of one mesh's triangles (see :meth:`Obstacles.cull_shapes`)."""
    if len(faces) == 0:
        return []
    out = []
    stack = [(faces, _ball(vertices, faces), 0)]
    while stack:
        f, (c, r), depth = stack.pop()
        if depth < CLUSTER_MAX_DEPTH and len(f) > CLUSTER_MIN_TRIANGLES:
            cent = vertices[f].mean(axis=1)
            axis = int(np.argmax(np.ptp(cent, axis=0)))
            order = np.argsort(cent[:, axis], kind="stable")
            a, b = f[order[: len(f) // 2]], f[order[len(f) // 2:]]
            ba, bb = _ball(vertices, a), _ball(vertices, b)
            if max(ba[1], bb[1]) <= CLUSTER_GAIN * r:
                stack.append((a, ba, depth + 1))
                stack.append((b, bb, depth + 1))
                continue
        out.append((c, r))
    return out
