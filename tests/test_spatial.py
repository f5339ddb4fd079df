"""uwcover/algorithm/spatial.py: the hash grid answers a superset of the exact neighbours."""
from __future__ import annotations

import numpy as np

from uwcover.algorithm.spatial import HashGrid


def test_grid_near_holds_every_overlapping_sphere_and_forgets_removed_ones():
    rng = np.random.default_rng(0)
    pts = rng.uniform(-300, 900, size=(400, 3))
    radii = rng.choice([50.0, 75.0, 100.0], size=400)
    grid = HashGrid(100.0)
    for k, (p, r) in enumerate(zip(pts, radii)):
        grid.insert(k, p, r)
    removed = set(range(0, 400, 7))
    for k in removed:
        grid.remove(k)
    assert len(grid) == 400 - len(removed) and grid.keys() == sorted(set(range(400)) - removed)
    for c, reach in zip(rng.uniform(-400, 1000, size=(60, 3)), rng.uniform(0, 250, size=60)):
        got = grid.near(c, reach)
        assert got == sorted(got)
        exact = {k for k in range(400) if k not in removed
                 and np.linalg.norm(pts[k] - c) < radii[k] + reach}
        assert exact <= set(got)
        assert not (set(got) & removed)
    # A query wider than the points scans the cells instead of the box.
    assert set(grid.near(np.zeros(3), 1e6)) == set(range(400)) - removed
