"""Obstacle scenes built in code for the geometry and sensor tests, and a brute-force seabed depth."""
from __future__ import annotations

import math

import numpy as np

from tests.conftest import small_scene
from uwcover.geometry.world import World
from uwcover.scene import Scene, Ship, Workspace, paper_robot

BOX = {"type": "box", "min": [40, 40, 40], "max": [60, 60, 60]}


def box_world() -> World:
    """The ground truth of :func:`tests.conftest.small_scene` with one 20 m box in its middle."""
    return World(small_scene(obstacles=[BOX]))


def scene_of(*obstacles, ws_max=(200.0, 200.0, 200.0)) -> Scene:
    """A scene holding ``obstacles`` (already built), one ship with one robot at (1, 1, 0)."""
    return Scene(name="t", path=None, sha256="", seed=0, dt=1.0, time_limit_s=1e6,
                 workspace=Workspace((0.0, 0.0, 0.0), ws_max),
                 ships=(Ship("p1", (1.0, 1.0, 0.0), (paper_robot(1),)),), obstacles=obstacles)


def brute_depth(depth, cell, origin, x, y):
    """Depth of the triangulated surface by looping over triangles (diagonal (i,j)-(i+1,j+1))."""
    nx, ny = depth.shape
    for i in range(nx - 1):
        for j in range(ny - 1):
            p = lambda a, b: (origin[0] + a * cell[0], origin[1] + b * cell[1], depth[a, b])  # noqa: E731
            for tri in ((p(i, j), p(i + 1, j), p(i + 1, j + 1)), (p(i, j), p(i + 1, j + 1), p(i, j + 1))):
                (x0, y0, z0), (x1, y1, z1), (x2, y2, z2) = tri
                det = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
                l1 = ((x - x0) * (y2 - y0) - (x2 - x0) * (y - y0)) / det
                l2 = ((x1 - x0) * (y - y0) - (x - x0) * (y1 - y0)) / det
                if l1 >= -1e-12 and l2 >= -1e-12 and l1 + l2 <= 1 + 1e-12:
                    return z0 + l1 * (z1 - z0) + l2 * (z2 - z0)
    return math.nan


def bumpy_seabed():
    """A random 14 x 10 depth grid [m] about 60 m deep, its cell size and origin [m]."""
    rng = np.random.default_rng(11)
    depth = 60 + 15 * rng.standard_normal((14, 10))
    return depth, (7.0, 5.0), (12.0, -8.0)
