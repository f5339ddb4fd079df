"""uwcover/sim/policies: the registry against the scene format's names, and each policy's
choice on a tiny hand-made network whose answer a hand computation gives."""
from __future__ import annotations

import numpy as np
import pytest

from tests.conftest import small_scene
from uwcover.algorithm.coverage import LatticeCoverage
from uwcover.algorithm.frontier import frontier_held, new_volume_score, unit_ball_samples
from uwcover.algorithm.graph import TraversableGraph
from uwcover.scene import POLICIES
from uwcover.sim.claims import claim_arrays
from uwcover.sim.policies import REGISTRY, Blueprint, NetworkView, make_policy
from uwcover.sim.state import Robot, Ship

# Six sonar directions, in this order: +x, -x, +y, -y, +z, -z.
DIRS = np.vstack([np.eye(3), -np.eye(3)])[[0, 3, 1, 4, 2, 5]]
LO, HI = np.zeros(3), np.full(3, 100.0)
MARGIN = 1.0
R = 20.0  # every robot's range [m]


def robot(rid: int, at, open_=(True,) * 6) -> Robot:
    r = Robot(rid, 0, rid + 1, R, 1.0, status="placed")
    r.pos = np.array(at, dtype=float)
    r.est = r.pos.copy()  # localization exact: truth and estimate agree
    r.dirs, r.free, r.frontier = DIRS, np.ones(6, dtype=bool), np.array(open_, dtype=bool)
    return r


def network(robots: list[Robot], claims: dict | None = None, seed: int = 0) -> NetworkView:
    """Robot 0 is n_1^s; every other robot is linked both ways to robot 0."""
    g = TraversableGraph()
    for r in robots:
        g.add_node(r.id)
    for r in robots[1:]:
        d = float(np.linalg.norm(r.pos - robots[0].pos))
        g.add_edge(0, r.id, d)
        g.add_edge(r.id, 0, d)
    for r in robots:
        g.mark(r.id, bool(r.frontier.any()))
    cov = LatticeCoverage(LO, HI)
    for r in robots:
        cov.add(r.est, r.r_dc)
    return NetworkView(robots, g, claim_arrays(claims or {}), LO, HI, MARGIN, cov, unit_ball_samples(),
                       np.random.default_rng(seed), lambda p, reach, estimate=False: list(robots),
                       lambda a, b: np.ones(len(a), dtype=bool))


def ship(at=(50.0, 50.0, 0.0)) -> Ship:
    return Ship(0, "s", np.array(at), [0, 1, 2, 3], dropped=2, root=0)


def policy(name: str):
    return make_policy(small_scene(policy={"frontier": name}), lambda scene: None)


def test_the_registry_is_the_scene_formats_list_of_policies():
    assert list(REGISTRY) == list(POLICIES)
    for name in POLICIES:
        assert type(policy(name)) is REGISTRY[name]


def test_first_takes_the_first_open_frontier_point_margin_inside_the_boundary():
    host = robot(0, (50, 50, 50), open_=(False, False, True, True, False, False))
    c = policy("first").choose(network([host]), ship(), R)
    # Direction 2 is +y: the target 19 m up y, the frontierPoint 20 m.
    assert c.host == 0 and c.path == [0]
    np.testing.assert_allclose(c.offset, [0.0, R - MARGIN, 0.0], atol=1e-12)
    np.testing.assert_allclose(c.frontier_point, [50.0, 50.0 + R, 50.0], atol=1e-12)


def test_first_skips_claimed_frontier_points_and_hosts_without_open_ones():
    # Robot 0 has none open; robot 1's +x point lies in a moving robot's claimed sphere.
    root = robot(0, (50, 50, 50), open_=(False,) * 6)
    other = robot(1, (70, 50, 50), open_=(True, False, True, False, False, False))
    claims = {9: (np.array([90.0, 50.0, 50.0]), 5.0)}
    c = policy("first").choose(network([root, other], claims), ship(), R)
    assert c.host == 1 and c.path == [0, 1]
    np.testing.assert_allclose(c.frontier_point, [70.0, 70.0, 50.0], atol=1e-12)


def test_nearest_ship_takes_the_target_closest_to_the_ship():
    host = robot(0, (50, 50, 30))
    c = policy("nearest_ship").choose(network([host]), ship((50, 50, 0)), R)
    np.testing.assert_allclose(c.offset, [0.0, 0.0, -(R - MARGIN)], atol=1e-12)  # down, toward the ship
    c = policy("nearest_ship").choose(network([host]), ship((100, 50, 30)), R)
    np.testing.assert_allclose(c.offset, [R - MARGIN, 0.0, 0.0], atol=1e-12)


def test_random_draws_one_open_point_uniformly_from_the_runs_generator():
    host = robot(0, (50, 50, 50), open_=(True, False, True, True, False, True))
    open_ks = [0, 2, 3, 5]
    for seed in range(5):
        c = policy("random").choose(network([host], seed=seed), ship(), R)
        k = open_ks[int(np.random.default_rng(seed).integers(4))]
        np.testing.assert_allclose(c.offset, (R - MARGIN) * DIRS[k], atol=1e-12)


def test_max_new_volume_turns_away_from_the_neighbour():
    # Host at the centre, a neighbour 20 m along +x. The +x and -x targets overlap the host
    # alike; only +x overlaps the neighbour too, so -x adds more new volume.
    host = robot(0, (50, 50, 50), open_=(True, True, False, False, False, False))
    nb = robot(1, (70, 50, 50), open_=(False,) * 6)
    c = policy("max_new_volume").choose(network([host, nb]), ship(), 10.0)
    np.testing.assert_allclose(c.offset, [-(R - MARGIN), 0.0, 0.0], atol=1e-12)
    s = new_volume_score(np.array([[69.0, 50, 50], [31.0, 50, 50]]), 10.0, np.array([host.est, nb.est]),
                         np.full(2, R), LO, HI, unit_ball_samples())
    assert s[1] > s[0] + 0.1  # the hand answer is not a near tie


def test_volume_greedy_goes_where_the_network_covers_least_and_holds_a_frontier_point():
    host = robot(0, (50, 50, 50), open_=(True, True, False, False, False, False))
    nb = robot(1, (75, 50, 50), open_=(False,) * 6)  # covers the +x side
    view = network([host, nb])
    c = policy("volume_greedy").choose(view, ship(), R)
    target = host.est + c.offset
    assert c.host == 0 and target[0] < 50.0
    assert np.linalg.norm(c.offset) <= R - MARGIN + 1e-9
    assert frontier_held(target[None], R - MARGIN, np.array([[30.0, 50, 50], [70.0, 50, 50]]))[0] > 0
    np.testing.assert_allclose(c.frontier_point, [30.0, 50.0, 50.0], atol=1e-12)  # the -x point it holds


class _Plan:
    def __init__(self, site):
        self.site = None if site is None else np.asarray(site, dtype=float)

    def site_of(self, ship_idx: int, k: int):
        return self.site


def test_blueprint_sends_the_robot_to_its_site_hosted_by_the_first_robot_in_reach():
    host = robot(0, (50, 50, 50), open_=(True, True, False, False, False, False))
    far = robot(1, (50, 68, 50), open_=(False,) * 6)
    view = network([host, far])
    # (50, 80, 50): beyond robot 0's reach (19 m), 12 m from robot 1, in water no sphere covers.
    c = Blueprint(small_scene(), _Plan((50, 80, 50))).choose(view, ship(), R)
    assert c.host == 1 and c.path == [0, 1]
    np.testing.assert_allclose(c.offset, [0.0, 12.0, 0.0], atol=1e-12)
    # The frontierPoint it answers: the open one nearest the site, (70, 50, 50) or (30, 50, 50),
    # the same distance: the first in id and direction order.
    np.testing.assert_allclose(c.frontier_point, [70.0, 50.0, 50.0], atol=1e-12)


@pytest.mark.parametrize("site", [None, (50, 50, 50)])
def test_blueprint_without_a_site_or_with_a_covered_one_is_volume_greedy(site):
    host = robot(0, (50, 50, 50), open_=(True, True, False, False, False, False))
    nb = robot(1, (75, 50, 50), open_=(False,) * 6)
    view = network([host, nb])
    # A 9 m ball (r_new - margin) around the host lies well inside its 20 m sphere: covered.
    planned = Blueprint(small_scene(), _Plan(site)).choose(view, ship(), 10.0)
    greedy = policy("volume_greedy").choose(view, ship(), 10.0)
    assert planned.host == greedy.host
    np.testing.assert_allclose(planned.offset, greedy.offset, atol=1e-12)
