"""Line-of-sight coverage: a free voxel counts only when a robot within range sees it.

A robot at ``c`` with range ``r`` sees the voxel centre ``p`` when ``p`` is in its Sphere^dc
(the rule of :mod:`verify.cover`) and the segment ``c -> p`` crosses no obstacle surface
(one Open3D occlusion ray, ``tnear = 0``, ``tfar`` just short of 1: see
:data:`SIGHT_TFAR`). The union over robots does not
depend on their order, so the order is chosen to cast few rays: robots whose sphere reaches
no obstacle's bounding box go first (they see their whole sphere without a ray), then the
largest spheres. A voxel already seen is never cast again; rays go in bounded chunks.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from verify.cover import sphere_columns
from verify.geometry import Obstacles
from verify.grid import Grid

# Rays stop this fraction short of the voxel centre: a centre lying exactly on an obstacle's
# surface (on a mesh vertex, say) is free and must not block its own ray. At most 2 mm at 200 m.
SIGHT_TFAR = 1.0 - 1e-5
# Cells handled at once per robot: bounds the masks and the ray array (24 B a ray).
CELLS_PER_SLAB = 4_000_000


@dataclass
class SightStats:
    rays: int = 0             # occlusion rays cast
    robots_without_rays: int = 0  # robots whose sphere reaches no obstacle box


def seen_mask(grid: Grid, free: np.ndarray, covered: np.ndarray, centers: np.ndarray,
              radii: np.ndarray, obstacles: Obstacles,
              progress: Callable[[float], None] | None = None) -> tuple[np.ndarray, SightStats]:
    """Free voxels some robot sees: ``grid.shape`` bool, and the work done.

    ``free``, ``covered``: ``grid.shape`` bool (free space; geometrically covered, which
    every seen voxel must be). ``centers: (n, 3)`` [m], ``radii: (n,)`` [m].
    """
    centers = np.asarray(centers, dtype=float).reshape(-1, 3)
    radii = np.asarray(radii, dtype=float).reshape(-1)
    need = free & covered  # still waiting for a robot that sees it
    stats = SightStats()
    touches = [bool(obstacles.sphere_touches(c, r).any()) if len(obstacles) else False
               for c, r in zip(centers, radii)]
    order = sorted(range(len(radii)), key=lambda i: (touches[i], -radii[i], i))
    for step, i in enumerate(order):
        if progress is not None:
            progress(step / max(1, len(order)))
        cols = sphere_columns(grid, centers[i], radii[i])
        if cols is None:
            continue
        box = cols.box()
        inside = cols.mask()
        if not touches[i]:
            need[box] &= ~inside
            stats.robots_without_rays += 1
            continue
        # Slabs along x bound the temporaries (masks, rays) to about CELLS_PER_SLAB cells.
        rows = max(1, CELLS_PER_SLAB // max(1, inside.shape[1] * inside.shape[2]))
        for r0 in range(0, inside.shape[0], rows):
            sub = (slice(box[0].start + r0, min(box[0].stop, box[0].start + r0 + rows)), box[1], box[2])
            need_sub = need[sub]  # a view: clearing it clears ``need``
            cand = need_sub & inside[r0:r0 + rows]
            n = int(np.count_nonzero(cand))
            if n == 0:
                continue
            # Rays straight from boolean masks over broadcast axes: no index arrays.
            rays = np.empty((n, 6), dtype=np.float32)
            rays[:, :3] = obstacles.local(centers[i])
            for a in range(3):
                rel = (grid.axis(a)[sub[a]] - centers[i][a]).astype(np.float32)
                view = [None, None, None]
                view[a] = slice(None)
                rays[:, 3 + a] = np.broadcast_to(rel[tuple(view)], cand.shape)[cand]
            visible = ~obstacles.occluded(rays, tfar=SIGHT_TFAR)
            stats.rays += n
            seen_sub = np.zeros(cand.shape, dtype=bool)
            seen_sub[cand] = visible
            need_sub &= ~seen_sub
    if progress is not None:
        progress(1.0)
    return free & covered & ~need, stats
