"""uwcover/sim/repairs.py: the repair queue, and line-of-sight repair by greedy set cover."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from uwcover.sim.repairs import RepairQueue

LO, HI = np.zeros(3), np.full(3, 100.0)


def _clear(a, b):
    return np.ones(len(np.asarray(a).reshape(-1, 3)), dtype=bool)


def _wall_at_x(x0):
    """Segments crossing the plane x = x0 are blocked."""
    def clear(a, b):
        a, b = np.asarray(a, float).reshape(-1, 3), np.asarray(b, float).reshape(-1, 3)
        return (a[:, 0] - x0) * (b[:, 0] - x0) > 0
    return clear


def test_one_robot_for_a_cluster_of_shadow_points_not_one_each():
    """Three points in a cluster and one far away: the greedy choice serves the cluster first,
    from a target that sees all three."""
    host = SimpleNamespace(id=7, est=np.array([50.0, 50, 50]), pos=np.array([50.0, 50, 50]), r_dc=20.0)
    q = RepairQueue()
    cluster = [[75.0, 50, 50], [76.0, 52, 50], [75.0, 49, 52]]
    q.reset(np.array(cluster + [[50.0, 50, 78]]), see=True)
    hid, path, offset, p = q.find(10.0, [host], [[7]], [], np.eye(3), _clear, LO, HI, 3.0)
    target = host.est + offset
    assert hid == 7 and path == [7]
    assert np.linalg.norm(offset) <= host.r_dc - 3.0 + 1e-9
    assert all(np.linalg.norm(target - np.array(c)) < 10.0 for c in cluster)
    q.served_by(target, target, 10.0, _clear)
    assert [list(x) for x in q.points] == [[50.0, 50, 78]]


def test_a_target_behind_a_wall_does_not_count_as_seeing():
    """The cluster lies beyond a wall at x = 70 that no candidate may cross: the point that can
    be seen (the far one, on the host's side) is served instead."""
    host = SimpleNamespace(id=0, est=np.array([50.0, 50, 50]), pos=np.array([50.0, 50, 50]), r_dc=20.0)
    q = RepairQueue()
    q.reset(np.array([[75.0, 50, 50], [76.0, 52, 50], [50.0, 50, 72]]), see=True)
    _, _, offset, p = q.find(10.0, [host], [[0]], [], np.eye(3), _wall_at_x(70.0), LO, HI, 3.0)
    assert p.tolist() == [50.0, 50, 72] and (host.est + offset)[0] < 70.0
