"""Planned repair: targets anywhere in the reachable water, set cover, relays through it.

The scene is a U of rock open to the east, away from the only ship, whose robots (200 m
range) cover the whole box from the drop point: Algorithm 1 places the first robot and
stops, and the inside of the U is a line-of-sight shadow. No point on the first robot's
clear rays sees into the U, and every step toward the shadow is a step through the rock, so
the repair that keeps to the hosts' rays (0.2: ``toward``, ``around``, ``advance``) stops
with "no robot can reach the holes left" and 19,068 m^3 unseen. With the water from the
verifier the repair goes round the U and the verdict passes.
"""
from __future__ import annotations

import copy

import numpy as np
import pytest

import uwcover_verify as verify
from uwcover import pipeline
from uwcover.algorithm import repair
from uwcover.geometry.world import World
from uwcover.scene import parse_scene
from uwcover.sim.engine import Engine

U_BAY = {
    "name": "u-bay", "seed": 1, "dt": 1.0,
    "workspace": {"min": [0.0, 0.0, 0.0], "max": [100.0, 60.0, 6.0]},
    "ships": [{"name": "west", "position": [10.0, 30.0, 0.0], "robots": 12,
               "manifest": [{"r_dc": 200.0, "speed": 5.0}]}],
    "obstacles": [
        {"type": "box", "min": [40.0, 10.0, -1.0], "max": [42.0, 50.0, 7.0]},   # the U's back
        {"type": "box", "min": [42.0, 10.0, -1.0], "max": [90.0, 12.0, 7.0]},   # its arms
        {"type": "box", "min": [42.0, 48.0, -1.0], "max": [90.0, 50.0, 7.0]},
    ],
}
# Inside the U, deep in the shadow.
INSIDE = np.array([[50.5, 20.5, 2.5], [50.5, 40.5, 2.5], [65.5, 30.5, 3.5], [80.5, 15.5, 1.5]])


@pytest.fixture(scope="module")
def u_bay():
    return parse_scene(data=U_BAY)


@pytest.fixture(scope="module")
def deployed(u_bay):
    """``pipeline.deploy`` of the U-bay, run once for the module, with every check the
    verifier made in it: ``(deployment JSON as it was checked, keyword arguments, verdict)``.
    The first is the check of the engine's own run, the one the relay test asks for too (it
    made that check itself before: with a 200 m range the line-of-sight search of the
    refined points costs most of a check, about as long as the rest of the module). The
    verifier is only watched (each call goes through unchanged)."""
    checks = []
    real = verify.check

    def watched(dep, scene, **kw):
        memo = kw.get("observed")   # as it was at the call (the check fills it)
        asked = dict(kw, observed=None if memo is None else dict(memo))
        v = real(dep, scene, **kw)
        checks.append((copy.deepcopy(dep.to_json()), asked, v))
        return v

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(verify, "check", watched)
        res = pipeline.deploy(u_bay)
    return res, checks


def test_the_repair_goes_round_the_ridge_and_the_verdict_passes(deployed):
    res, checks = deployed
    assert len(checks) >= 2 and checks[-1][2] is res.verdict      # verified, repaired, verified again
    assert res.passed, res.verdict.summary()
    assert res.rounds and res.rounds[0].line_of_sight and res.rounds[0].robots_sent >= 2
    # Some robot sits beyond the U's opening or inside it: where the shadow is seen from.
    placed = np.array([r.position for r in res.deployment.robots if r.status == "placed"])
    assert (placed[:, 0] > 42).any()


def test_a_relay_is_sent_through_water_that_sees_nothing_left(u_bay, deployed):
    """Only the points inside the U are asked for: from the first robot no target sees them
    (the water round the U, which the robot sees, holds no point to serve), so the first
    robot sent is a relay, and the next ones see the points."""
    engine = Engine(u_bay)
    dep = engine.run()
    assert sum(r.status == "placed" for r in dep.robots) == 1
    # The verdict of this very run at 1 m voxels: the pipeline's first check (its memo of
    # observability was still empty then, so nothing in it was taken from an earlier check).
    checked, kw, v = deployed[1][0]
    assert checked == dep.to_json()
    assert kw["resolution"] == 1.0 and not kw["observed"] and kw.get("los", True) and kw.get("block_voxels") is None
    assert v.grid.spacing == pytest.approx((1.0, 1.0, 1.0))
    water = pipeline.water_points(v, INSIDE, pipeline.max_range(u_bay))
    assert water is not None and len(water.points) > 100 and len(water.pairs) > 100
    dep = engine.repair(INSIDE, see=True, water=water)
    assert engine.repairs.relays >= 1
    assert not engine.repairs.points                        # every point served
    placed = [r for r in dep.robots if r.status == "placed"]
    clear = World(u_bay).segments_clear
    for p in INSIDE:
        pos = np.array([r.position for r in placed])
        near = np.linalg.norm(pos - p, axis=1) < np.array([r.r_dc for r in placed])
        assert clear(pos[near], np.broadcast_to(p, (near.sum(), 3))).any(), p
    # The relay itself sees none of them: it only brings the next robot within reach.
    first = placed[1]
    assert not clear(np.broadcast_to(first.position, INSIDE.shape), INSIDE).any()
    # Each robot is linked to the one it was sent from (range and a clear segment).
    for r in placed[1:]:
        host = next(h for h in placed if h.id == r.host)
        assert np.linalg.norm(np.subtract(r.position, host.position)) <= host.r_dc
        assert clear(np.array([host.position]), np.array([r.position]))[0]


def test_ray_candidates_see_their_point():
    wall = lambda a, b: (np.asarray(a)[:, 0] - 5.0) * (np.asarray(b)[:, 0] - 5.0) > 0   # x = 5 blocks
    p = np.array([[2.0, 5.0, 5.0]])
    dirs = np.array([[1.0, 0, 0], [-1.0, 0, 0], [0, 1.0, 0]])
    cand, owner = repair.ray_candidates(p, dirs, np.array([1.0, 4.0]), wall, np.zeros(3), np.full(3, 10.0))
    # +x at 4 m crosses x = 5; -x at 4 m leaves the box.
    assert cand.tolist() == [[3.0, 5.0, 5.0], [1.0, 5.0, 5.0], [2.0, 6.0, 5.0], [2.0, 9.0, 5.0]]
    assert owner.tolist() == [0, 0, 0, 0]


def test_roadmap_and_water_distance_follow_clear_segments():
    wall = lambda a, b: ~(((np.asarray(a)[:, 1] < 5) != (np.asarray(b)[:, 1] < 5))
                          & (np.minimum(np.asarray(a)[:, 0], np.asarray(b)[:, 0]) < 8))  # y = 5, x < 8
    nodes = np.array([[0.0, 0, 0], [0.0, 10, 0], [10.0, 0, 0], [10.0, 10, 0]])
    g = repair.roadmap(nodes, 12.0, wall, k=3)
    d = repair.water_distance(g, np.array([1]))
    assert d[1] == 0 and d[3] == pytest.approx(10.0, abs=1e-9) and d[2] == pytest.approx(20.0, abs=1e-9)
    assert d[0] == pytest.approx(30.0, abs=1e-9)       # round the wall's end, not through it
    w = repair.Water(nodes, np.array([[0, 2], [2, 3]]))
    assert repair.water_distances(w.graph(), np.array([0]))[0].tolist() == [0.0, np.inf, 10.0, 20.0]


def test_water_blocks_join_pieces_exactly_as_the_water_does():
    """A wall two voxels thick inside one block: the block's water is two pieces, not joined
    across the wall; round the wall's end they are."""
    sc = parse_scene(data={
        "name": "wall", "seed": 1,
        "workspace": {"min": [0.0, 0.0, 0.0], "max": [20.0, 20.0, 4.0]},
        "ships": [{"name": "s", "position": [2.0, 2.0, 0.0], "robots": 1,
                   "manifest": [{"r_dc": 5.0, "speed": 1.0}]}],
        "obstacles": [{"type": "box", "min": [9.0, -1.0, -1.0], "max": [11.0, 16.0, 5.0]}]})
    from uwcover.deployment import Deployment, RobotRecord

    v = verify.check(Deployment(robots=[RobotRecord(id=0, r_dc=5.0, position=[2.0, 2.0, 0.0])]), sc,
                     resolution=1.0, los=False)
    cells, pairs = v.reach.blocks(4)
    centres = v.grid.centres(cells)
    g = repair.Water(centres, pairs).graph()
    west = int(np.argmin(np.linalg.norm(centres - [8.5, 2.0, 2.0], axis=1)))
    east = int(np.argmin(np.linalg.norm(centres - [11.5, 2.0, 2.0], axis=1)))
    assert centres[west][0] < 9 and centres[east][0] > 11
    assert not any({west, east} == set(p) for p in pairs.tolist())
    d = repair.water_distances(g, np.array([west]))[0]
    assert np.isfinite(d[east]) and d[east] > 2 * 14.0    # up past y = 16 and back


def test_observable_is_any_reachable_position_in_range_with_a_clear_line():
    wall = lambda a, b: (np.asarray(a)[:, 0] - 5.0) * (np.asarray(b)[:, 0] - 5.0) > 0   # x = 5 blocks
    positions = np.array([[0.0, 0, 0], [4.0, 0, 0], [9.0, 0, 0]])
    pts = np.array([[3.0, 0, 0], [6.0, 0, 0], [20.0, 0, 0]])
    assert repair.observable(pts, positions, 10.0, wall).tolist() == [True, True, False]
    assert repair.observable(pts, positions[:2], 10.0, wall).tolist() == [True, False, False]


def test_the_queue_counts_what_no_known_water_sees_apart():
    """Water behind a wall that no water point on this side sees: the plan has nothing to
    send and counts the point as unobservable (the engine's own reading of the rule); the
    hosts' rays (the rule without water) are still tried, and may only step toward it on
    this side of the wall."""
    from types import SimpleNamespace

    from uwcover.sim.repairs import RepairQueue

    wall = lambda a, b: (np.asarray(a)[:, 0] - 50.0) * (np.asarray(b)[:, 0] - 50.0) > 0
    host = SimpleNamespace(id=0, est=np.array([20.0, 50, 50]), pos=np.array([20.0, 50, 50]), r_dc=30.0)
    water = repair.Water(np.array([[x, 50.0, 50.0] for x in range(10, 50, 5)]),
                         np.array([[k, k + 1] for k in range(7)]))
    q = RepairQueue()
    q.reset(np.array([[60.0, 50, 50]]), see=True, water=water)
    found = q.find(30.0, [host], [[0]], [], np.eye(3), wall, np.zeros(3), np.full(3, 100.0), 3.0)
    assert q.unobservable == 1
    assert found is None or (host.est + found[2])[0] < 50.0
