"""Ground truth: where the obstacles are. The only engine module that knows.

Obstacles are the scene's closed meshes (``uwcover.scene.meshes``) in one Open3D
``RaycastingScene`` for segment queries, and one scene per obstacle for occupancy (ray parity
miscounts where solids overlap). Robots never call this module: they sense through
:mod:`uwcover.sensors`.
"""
from __future__ import annotations

import numpy as np

from uwcover._open3d import o3d
from uwcover.scene import Scene
from uwcover.scene.meshes import combined_mesh, obstacle_meshes


def _raycasting_scene(vertices: np.ndarray, faces: np.ndarray):
    rs = o3d.t.geometry.RaycastingScene()
    rs.add_triangles(o3d.core.Tensor(np.ascontiguousarray(vertices, dtype=np.float32)),
                     o3d.core.Tensor(np.ascontiguousarray(faces, dtype=np.uint32)))
    return rs


class World:
    """The obstacles of ``scene`` and its workspace box, answering geometric queries."""

    def __init__(self, scene: Scene):
        self.lo = np.array(scene.workspace.min, dtype=float)
        self.hi = np.array(scene.workspace.max, dtype=float)
        mesh = combined_mesh(scene)
        self.empty = len(mesh.faces) == 0
        self._all = None if self.empty else _raycasting_scene(mesh.vertices, mesh.faces)
        self._solids = [_raycasting_scene(m.vertices, m.faces) for m in obstacle_meshes(scene)]

    def segments_clear(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Whether each segment a -> b misses every obstacle. ``a, b: (n, 3)`` -> ``(n,) bool``."""
        a = np.asarray(a, dtype=np.float32).reshape(-1, 3)
        b = np.asarray(b, dtype=np.float32).reshape(-1, 3)
        if self.empty or len(a) == 0:
            return np.ones(len(a), dtype=bool)
        rays = o3d.core.Tensor(np.hstack([a, b - a]))
        return ~self._all.test_occlusions(rays, tnear=0.0, tfar=1.0).numpy().astype(bool)

    def segment_free_fraction(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Fraction of each segment a -> b travelled before the first obstacle hit (1 when
        clear). ``a, b: (n, 3)`` -> ``(n,) float`` in [0, 1]."""
        a = np.asarray(a, dtype=np.float32).reshape(-1, 3)
        b = np.asarray(b, dtype=np.float32).reshape(-1, 3)
        if self.empty or len(a) == 0:
            return np.ones(len(a))
        hit = self._all.cast_rays(o3d.core.Tensor(np.hstack([a, b - a])))["t_hit"].numpy()
        return np.clip(np.where(np.isfinite(hit), hit, 1.0), 0.0, 1.0).astype(float)

    def occupied(self, points: np.ndarray) -> np.ndarray:
        """Whether each point lies inside an obstacle. ``points: (n, 3)`` -> ``(n,) bool``."""
        pts = o3d.core.Tensor(np.asarray(points, dtype=np.float32).reshape(-1, 3))
        inside = np.zeros(pts.shape[0], dtype=bool)
        for rs in self._solids:
            inside |= rs.compute_occupancy(pts).numpy().astype(bool)
        return inside

    def clip_into_workspace(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """The point of segment a -> b farthest along it that is still in the workspace box,
        for ``a`` inside. ``a, b: (3,)`` [m] -> ``(3,)``."""
        d = b - a
        t = 1.0
        for k in range(3):
            if d[k] > 0 and b[k] > self.hi[k]:
                t = min(t, (self.hi[k] - a[k]) / d[k])
            elif d[k] < 0 and b[k] < self.lo[k]:
                t = min(t, (self.lo[k] - a[k]) / d[k])
        return np.clip(a + max(t, 0.0) * d, self.lo, self.hi)

    def in_workspace(self, points: np.ndarray) -> np.ndarray:
        """Whether each point lies in the closed workspace box. ``(n, 3)`` -> ``(n,) bool``."""
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        return np.all((p >= self.lo) & (p <= self.hi), axis=1)
