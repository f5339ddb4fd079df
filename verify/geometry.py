"""The verifier's own ground truth: Open3D queries built from the scene's obstacle meshes.

The meshes come from the scene file format (``uwcover.geometry.shapes``); every query here is
built by the verifier itself. Occupancy is asked of one obstacle at a time, because ray
parity counts the overlap of two solids (a rock on the seabed) as outside. Segment tests use
one scene holding every obstacle (any surface crossed blocks the segment).

One :class:`Obstacles` must not be queried from several Python threads at once (Open3D).
"""
from __future__ import annotations

from collections.abc import Sequence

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


def _scene(vertices: np.ndarray, faces: np.ndarray):
    rs = o3d.t.geometry.RaycastingScene()
    rs.add_triangles(o3d.core.Tensor(np.ascontiguousarray(vertices, dtype=np.float32)),
                     o3d.core.Tensor(np.ascontiguousarray(faces, dtype=np.uint32)))
    return rs


class Obstacles:
    """Closed obstacle solids and the queries the checks need.

    ``meshes``: closed triangle meshes (anything with ``vertices (v, 3)`` and ``faces (f, 3)``),
    one per obstacle [m].
    """

    def __init__(self, meshes: Sequence):
        self.vertices = [np.asarray(m.vertices, dtype=np.float64) for m in meshes]
        self.faces = [np.asarray(m.faces, dtype=np.int64) for m in meshes]
        if self.vertices:
            self.boxes = np.array([[v.min(axis=0), v.max(axis=0)] for v in self.vertices])
        else:
            self.boxes = np.zeros((0, 2, 3))
        self._solids = [_scene(v, f) for v, f in zip(self.vertices, self.faces)]
        self._all = None
        if self.vertices:
            offsets = np.cumsum([0] + [len(v) for v in self.vertices[:-1]])
            self._all = _scene(np.vstack(self.vertices),
                               np.vstack([f + o for f, o in zip(self.faces, offsets)]))

    @classmethod
    def from_scene(cls, scene) -> "Obstacles":
        from uwcover.geometry.shapes import obstacle_meshes

        return cls(obstacle_meshes(scene))

    def __len__(self) -> int:
        return len(self.vertices)

    # -- occupancy -------------------------------------------------------------------------
    def inside_each(self, k: int, points: np.ndarray) -> np.ndarray:
        """Whether each point lies inside obstacle ``k``. ``(n, 3)`` -> ``(n,) bool``."""
        points = np.asarray(points, dtype=np.float32).reshape(-1, 3)
        out = np.zeros(len(points), dtype=bool)
        lo, hi = self.boxes[k]
        near = np.all((points >= lo) & (points <= hi), axis=1)
        if near.any():
            q = o3d.core.Tensor(np.ascontiguousarray(points[near]))
            out[near] = self._solids[k].compute_occupancy(q, nsamples=OCCUPANCY_RAYS).numpy().astype(bool)
        return out

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Whether each point lies inside any obstacle. ``(n, 3) float`` [m] -> ``(n,) bool``."""
        points = np.asarray(points, dtype=np.float32).reshape(-1, 3)
        out = np.zeros(len(points), dtype=bool)
        for k in range(len(self)):
            out |= self.inside_each(k, points)
        return out

    def solid_grid(self, grid) -> np.ndarray:
        """Which voxel centres of ``grid`` lie inside an obstacle, ``grid.shape`` bool.

        Equal to asking :meth:`inside_each` of every centre in each obstacle's bounding box,
        at a fraction of the queries: one vertical ray per column of cells lists where the
        column crosses the obstacle's surface; between two crossings every centre shares one
        state, asked of the first and the last centre of the run. When they disagree (a
        crossing the ray missed) or a centre lies within float32 reach of a crossing, each
        centre of the run is asked on its own.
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
        """Occupancy of obstacle ``k`` at the centres ``xs x ys x zs`` [m]: ``(nx, ny, nz) bool``."""
        lo, hi = self.boxes[k]
        z0, z1 = float(lo[2]) - 1.0, float(hi[2]) + 1.0
        nx, ny, nz = len(xs), len(ys), len(zs)
        ncol = nx * ny
        gx, gy = np.meshgrid(xs, ys, indexing="ij")
        rays = np.zeros((ncol, 6), dtype=np.float32)
        rays[:, 0], rays[:, 1], rays[:, 2], rays[:, 5] = gx.ravel(), gy.ravel(), z0, z1 - z0
        lx = self._solids[k].list_intersections(o3d.core.Tensor(rays))
        splits = lx["ray_splits"].numpy().astype(np.int64)
        hit_z = z0 + lx["t_hit"].numpy().astype(np.float64) * (z1 - z0)
        col_of_hit = np.repeat(np.arange(ncol), np.diff(splits))
        # One sorted key for all columns: column, then height.
        width = (z1 - z0) + 2.0
        keys = np.sort(col_of_hit * width + (hit_z - z0))
        hz = keys - np.repeat(np.arange(ncol), np.diff(splits)) * width + z0
        vkey = (np.arange(ncol)[:, None] * width + (zs - z0)[None, :])
        pos = np.searchsorted(keys, vkey.ravel()).reshape(ncol, nz)
        run = pos - splits[:-1, None]                      # crossings below each centre
        scale = max(1.0, float(np.abs(zs).max()), abs(z0), abs(z1))
        eps = 1e-4 + 1e-6 * scale
        hz = np.append(hz, np.inf)  # a sentinel: columns with no crossing index it harmlessly
        below = np.where(pos > splits[:-1, None], zs[None, :] - hz[np.maximum(pos - 1, 0)], np.inf)
        above = np.where(pos < splits[1:, None], hz[pos] - zs[None, :], np.inf)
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
        b = np.asarray(b, dtype=np.float32).reshape(-1, 3)
        a = np.broadcast_to(np.asarray(a, dtype=np.float32).reshape(-1, 3), b.shape)
        rays = np.empty((len(b), 6), dtype=np.float32)
        rays[:, :3] = a
        np.subtract(b, a, out=rays[:, 3:])
        return self.occluded(rays) & np.any(b != a, axis=1)

    def occluded(self, rays: np.ndarray, tfar: float = 1.0) -> np.ndarray:
        """Whether each segment ``origin -> origin + tfar * direction`` crosses an obstacle
        surface.

        ``rays: (n, 6) float32`` rows ``[ox, oy, oz, dx, dy, dz]`` [m] -> ``(n,) bool``.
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
        scale = float(np.abs(self.boxes).max()) + float(np.abs(centre).max(initial=0.0))
        bound = half_diag + DISTANCE_SLACK * (1.0 + scale)
        # A cell meeting no obstacle's bounding box is free without a distance query (the
        # distance query is Open3D's slowest).
        near = np.zeros(m, dtype=bool)
        for blo, bhi in self.boxes:
            near |= np.all((lo <= bhi + bound[:, None]) & (hi >= blo - bound[:, None]), axis=1)
        free = ~near
        if near.any():
            q = o3d.core.Tensor(np.ascontiguousarray(centre[near], dtype=np.float32))
            clear = self._all.compute_distance(q).numpy().astype(float) > bound[near]
            free[near] = clear & ~self.contains(centre[near])
        solid = np.zeros(m, dtype=bool)
        for k in range(len(self)):
            inside = self.inside_each(k, centre) & ~solid
            if inside.any():
                qk = o3d.core.Tensor(np.ascontiguousarray(centre[inside], dtype=np.float32))
                deep = self._solids[k].compute_distance(qk).numpy().astype(float) > bound[inside]
                idx = np.flatnonzero(inside)
                solid[idx[deep]] = True
        return free, solid
