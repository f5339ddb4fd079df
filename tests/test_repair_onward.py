"""Relays that round a bend: past the last water point the network reaches, the way through
the water itself (``Water.trace``, the verifier's chain of robot positions) gives the next
target when no straight segment to the next water point is clear."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np

import uwcover_verify as verify
from uwcover.algorithm import repair
from uwcover.deployment import Deployment, RobotRecord
from uwcover.scene import parse_scene
from uwcover.sim.repairs import RepairQueue

WALL = {
    "name": "wall", "seed": 1,
    "workspace": {"min": [0.0, 0.0, 0.0], "max": [20.0, 20.0, 4.0]},
    "ships": [{"name": "s", "position": [2.0, 2.0, 0.0], "robots": 1,
               "manifest": [{"r_dc": 5.0, "speed": 1.0}]}],
    # x 9..11 is rock from y = 0 to 16: the way from one side to the other goes round y = 16.
    "obstacles": [{"type": "box", "min": [9.0, -1.0, -1.0], "max": [11.0, 16.0, 5.0]}],
}


def _reach():
    sc = parse_scene(data=WALL)
    v = verify.check(Deployment(robots=[RobotRecord(id=0, r_dc=5.0, position=[2.0, 2.0, 0.0])]), sc,
                     resolution=1.0, los=False)
    return v.reach, v.grid


def test_a_path_through_the_robot_positions_goes_round_the_wall():
    reach, grid = _reach()
    a, b = grid.cell_of(np.array([[8.5, 2.5, 1.5], [11.5, 2.5, 1.5]]))
    cells = reach.path(a, b, pad=20)
    assert cells[0].tolist() == a.tolist() and cells[-1].tolist() == b.tolist()
    assert reach.contains(cells).all()
    steps = np.abs(np.diff(cells, axis=0))
    assert steps.max() == 1 and (steps.sum(axis=1) >= 1).all()           # 26-neighbours
    # Up past the wall's end (y = 16: cells from j = 16) and back down: the straight line is
    # 3 cells, the way round 2 x 13.5 cells up and down plus 3 across, diagonals shortening
    # it by at most 2 sqrt 2 - 2 a corner.
    assert grid.centres(cells)[:, 1].max() > 16.0
    length = float(np.linalg.norm(np.diff(cells, axis=0), axis=1).sum())
    assert 26.0 <= length <= 30.0


def test_no_path_when_an_end_is_in_the_rock_or_the_box_cuts_the_way_round():
    reach, grid = _reach()
    a, rock, b = grid.cell_of(np.array([[8.5, 2.5, 1.5], [10.5, 2.5, 1.5], [11.5, 2.5, 1.5]]))
    assert reach.path(a, rock).shape == (0, 3)
    assert reach.path(a, b, pad=2).shape == (0, 3)      # the box stops at y = 5, short of 16


def _wall_at_14(a, b):
    """Rock along the plane x = 14: a segment that crosses it is blocked."""
    return (np.asarray(a)[:, 0] - 14.0) * (np.asarray(b)[:, 0] - 14.0) >= 0


def _line_trace(a, b):
    """The water's way between two points: the straight line, a point a metre."""
    n = int(np.ceil(np.linalg.norm(b - a))) + 1
    return a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)


def _find(water, hosts):
    q = RepairQueue()
    q.reset(np.array([[32.0, 50.0, 50.0]]), see=True, water=water)
    return q.find(30.0, hosts, [[0]] * len(hosts), [], np.eye(3), _wall_at_14, np.zeros(3),
                  np.full(3, 100.0), 3.0)


def test_a_relay_goes_on_along_the_water_to_the_farthest_point_a_host_reaches():
    """The host stands at the first water point; the next one (x = 30) is behind the plane
    x = 14 and sees the hole point. Without the way through the water the relay has nowhere
    to go; with it, the robot goes to x = 14, the farthest point of the way the host sees
    (4 m on: more than the margin of 3 m, the progress a relay must make)."""
    host = SimpleNamespace(id=7, est=np.array([10.0, 50, 50]), pos=np.array([10.0, 50, 50]), r_dc=30.0)
    points = np.array([[10.0, 50, 50], [30.0, 50, 50], [31.0, 50, 50]])
    pairs = np.array([[0, 1], [1, 2]])
    assert _find(repair.Water(points, pairs), [host]) is None
    found = _find(repair.Water(points, pairs, _line_trace), [host])
    assert found is not None and found[0] == 7
    np.testing.assert_allclose(host.est + found[2], [14.0, 50.0, 50.0], atol=1e-9)


def test_a_relay_is_not_sent_where_a_robot_already_stands():
    """A second robot already stands at x = 14 but (its range too short) reaches nothing
    further: sending a third there would be progress for no one."""
    first = SimpleNamespace(id=7, est=np.array([10.0, 50, 50]), pos=np.array([10.0, 50, 50]), r_dc=30.0)
    second = SimpleNamespace(id=8, est=np.array([14.0, 50, 50]), pos=np.array([14.0, 50, 50]), r_dc=0.5)
    points = np.array([[10.0, 50, 50], [30.0, 50, 50], [31.0, 50, 50]])
    found = _find(repair.Water(points, np.array([[0, 1], [1, 2]]), _line_trace), [first, second])
    assert found is None or not np.allclose(first.est + found[2], [14.0, 50.0, 50.0])
