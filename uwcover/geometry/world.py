"""Ground truth on the engine side: where the obstacles are, answered with Open3D ray casting.

The only engine module that knows the obstacles. Robots never call it: they sense through
:mod:`uwcover.sim.sensors`. The verifier builds its own queries (``verify.geometry``).

Obstacles are the scene's closed meshes (:mod:`uwcover.geometry.shapes`) in one Open3D
``RaycastingScene`` for segment queries and, built on first use, one scene per obstacle for
occupancy (ray parity miscounts where solids overlap).

Local frame: Open3D works in float32, which has 0.5 m steps at a UTM northing of 7e6. Every
coordinate is shifted by the workspace's minimum corner (float64) before it is cast to
float32, so answers do not depend on where the site lies on Earth.
"""
from __future__ import annotations

import numpy as np

from uwcover.geometry._open3d import o3d
from uwcover.geometry.shapes import combined_mesh, obstacle_meshes
from uwcover.scene import Scene
from uwcover.tol import TOL

OCCUPANCY_RAYS = 3  # odd: a majority vote of ray-parity tests


def raycasting_scene(vertices: np.ndarray, faces: np.ndarray, origin: np.ndarray):
    """An Open3D ``RaycastingScene`` of one triangle mesh, in the frame shifted by ``origin``.

    ``vertices: (v, 3) float`` [m], ``faces: (f, 3) int``, ``origin: (3,) float`` [m]."""
    rs = o3d.t.geometry.RaycastingScene()
    local = np.asarray(vertices, dtype=np.float64) - origin
    rs.add_triangles(o3d.core.Tensor(np.ascontiguousarray(local, dtype=np.float32)),
                     o3d.core.Tensor(np.ascontiguousarray(faces, dtype=np.uint32)))
    return rs


class World:
    """The obstacles of ``scene`` and its workspace box, answering geometric queries."""

    def __init__(self, scene: Scene):
        self.scene = scene
        self.lo = np.array(scene.workspace.min, dtype=float)
        self.hi = np.array(scene.workspace.max, dtype=float)
        self.origin = self.lo.copy()
        mesh = combined_mesh(scene) if scene.obstacles else None  # no obstacles: no mesh library
        self.empty = mesh is None or len(mesh.faces) == 0
        self._all = None if self.empty else raycasting_scene(mesh.vertices, mesh.faces, self.origin)
        self._solids = None

    def _local(self, points: np.ndarray) -> np.ndarray:
        return (np.asarray(points, dtype=np.float64).reshape(-1, 3) - self.origin).astype(np.float32)

    def _rays(self, a: np.ndarray, b: np.ndarray):
        a = np.asarray(a, dtype=np.float64).reshape(-1, 3)
        b = np.asarray(b, dtype=np.float64).reshape(-1, 3)
        return o3d.core.Tensor(np.hstack([self._local(a), (b - a).astype(np.float32)]))

    def segments_clear(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Whether each segment a -> b misses every obstacle. ``a, b: (n, 3)`` -> ``(n,) bool``."""
        n = len(np.asarray(a).reshape(-1, 3))
        if self.empty or n == 0:
            return np.ones(n, dtype=bool)
        return ~self._all.test_occlusions(self._rays(a, b), tnear=0.0, tfar=1.0).numpy().astype(bool)

    def segment_free_fraction(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Fraction of each segment a -> b travelled before the first obstacle hit (1 when
        clear). ``a, b: (n, 3)`` -> ``(n,) float`` in [0, 1]."""
        n = len(np.asarray(a).reshape(-1, 3))
        if self.empty or n == 0:
            return np.ones(n)
        hit = self._all.cast_rays(self._rays(a, b))["t_hit"].numpy()
        return np.clip(np.where(np.isfinite(hit), hit, 1.0), 0.0, 1.0).astype(float)

    def occupancy(self, points: np.ndarray) -> np.ndarray:
        """Per-obstacle occupancy: ``points: (n, 3) float`` [m] -> ``(obstacles, n) bool``.

        Each point takes the majority of three ray-parity tests: one ray that passes exactly
        through an edge or a vertex counts the crossing twice, and structured queries (voxel
        centres over a regular seabed grid) make that less unlikely than random points would.
        """
        if self._solids is None:
            self._solids = [raycasting_scene(m.vertices, m.faces, self.origin)
                            for m in obstacle_meshes(self.scene)]
        pts = self._local(points)
        out = np.zeros((len(self._solids), len(pts)), dtype=bool)
        if len(pts) == 0:
            return out
        query = o3d.core.Tensor(np.ascontiguousarray(pts))
        for k, rs in enumerate(self._solids):
            out[k] = rs.compute_occupancy(query, nsamples=OCCUPANCY_RAYS).numpy().astype(bool)
        return out

    def inside(self, points: np.ndarray) -> np.ndarray:
        """Whether each point lies inside any obstacle. ``(n, 3)`` -> ``(n,) bool``.

        Tested per obstacle, because ray parity on overlapping solids (a rock on the seabed)
        counts the overlap as outside."""
        return self.occupancy(points).any(axis=0)

    def clip_into_workspace(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """The point of segment a -> b farthest along it that is still in the workspace box,
        for ``a`` inside. ``a, b: (3,)`` [m] -> ``(3,)``. A ``b`` outside by rounding only
        (``TOL.boundary`` of the box's size: a target on a wall) is clipped onto the wall
        rather than cutting the segment short. The result stays ``TOL.wall_inset`` inside the
        walls."""
        d = b - a
        t = 1.0
        slack = TOL.boundary * float(np.max(self.hi - self.lo))
        for k in range(3):
            if d[k] > 0 and b[k] > self.hi[k] + slack:
                t = min(t, (self.hi[k] - a[k]) / d[k])
            elif d[k] < 0 and b[k] < self.lo[k] - slack:
                t = min(t, (self.lo[k] - a[k]) / d[k])
        return np.clip(a + max(t, 0.0) * d, self.lo + TOL.wall_inset, self.hi - TOL.wall_inset)


def solids_contain(scene: Scene, points: np.ndarray) -> np.ndarray:
    """Whether each point lies inside any obstacle of ``scene``. ``(n, 3)`` -> ``(n,) bool``."""
    return World(scene).inside(points)
