"""delete_inside (every neighbour's open points in one sphere test) against the loop over
neighbours it replaced: the same frontierPoints closed, bit for bit, the same robots changed."""
from __future__ import annotations

import numpy as np
import pytest

from uwcover.algorithm.directions import fibonacci_directions
from uwcover.algorithm.frontier import outside_spheres
from uwcover.sim.frontiers import delete_inside
from uwcover.sim.state import Robot


def loop_delete(robot: Robot, nbs: list[Robot], rel: np.ndarray) -> list[Robot]:
    changed = []
    for nb, rel_nb in zip(nbs, rel):
        ks = np.flatnonzero(nb.frontier)
        if len(ks) == 0:
            continue
        inside = ~outside_spheres(rel_nb + nb.r_d * nb.dirs[ks], np.zeros((1, 3)), np.array([robot.r_d]))
        if inside.any():
            nb.frontier[ks[inside]] = False
            changed.append(nb)
    return changed


def robots(rng: np.random.Generator, k: int) -> list[Robot]:
    out = []
    for i in range(k):
        r = Robot(i, 0, i + 1, float(rng.choice([20.0, 30.0])), 2.0)
        q = int(rng.choice([200, 614, 650]))
        r.dirs = fibonacci_directions(q)
        r.frontier = rng.random(q) < rng.choice([0.0, 0.3, 1.0])
        out.append(r)
    return out


@pytest.mark.parametrize("seed", range(10))
def test_one_call_closes_what_the_loop_closes(seed):
    rng = np.random.default_rng(seed)
    k = int(rng.integers(0, 12))
    a, b = robots(np.random.default_rng(seed), k), robots(np.random.default_rng(seed), k)
    me = Robot(99, 0, 1, float(rng.choice([20.0, 30.0])), 2.0)
    rel = rng.uniform(-50.0, 50.0, (k, 3))
    if k:
        rel[0] = [30.0, 0.0, 0.0]  # points exactly on the sphere stay open
    assert [r.id for r in loop_delete(me, a, rel)] == [r.id for r in delete_inside(me, b, rel)]
    for x, y in zip(a, b):
        assert np.array_equal(x.frontier, y.frontier)
