"""shadow_greedy (uwcover/sim/policies/shadow_greedy.py): the shadow behind rock the sonar met
gets a robot from the plan, and rock no echo met changes nothing it chooses."""
from __future__ import annotations

import numpy as np

from uwcover.algorithm.coverage import LatticeCoverage
from uwcover.algorithm.directions import rotation_directions
from uwcover.algorithm.frontier import unit_ball_samples
from uwcover.algorithm.graph import TraversableGraph
from uwcover.geometry.world import World
from uwcover.scene import Noise
from uwcover.scene.load import parse_scene
from uwcover.sim.claims import claim_arrays
from uwcover.sim.engine import Engine
from uwcover.sim.policies import NetworkView, ShadowGreedy, VolumeGreedy
from uwcover.sim.policies.sight import SensedWater, echo_points
from uwcover.sim.sensors import Sensors
from uwcover.sim.state import Robot, Ship

LO, HI = np.zeros(3), np.full(3, 100.0)
R = 50.0          # every robot's range [m]
HOST = np.array([50.0, 50.0, 15.0])
ROCK = {"type": "sphere", "center": [50.0, 50.0, 45.0], "radius": 15.0}
#: Rock inside ROCK: no sonar ray can reach it.
HIDDEN = {"type": "sphere", "center": [50.0, 50.0, 45.0], "radius": 5.0}


def scene(obstacles, robots: int = 4, policy: str = "shadow_greedy"):
    return parse_scene({"name": "shadow", "seed": 3, "workspace": {"min": list(LO), "max": list(HI)},
                        "ships": [{"position": [50.0, 50.0, 0.0], "robots": robots,
                                   "manifest": [{"r_dc": R, "speed": 5.0}]}],
                        "obstacles": obstacles, "sensing": {"steps": 36}, "policy": {"frontier": policy}})


def host_view(echo_world: World | None, truth: World, covered: bool = True):
    """One placed robot at HOST, its sonar run in ``echo_world`` (``None``: every ray clear),
    every frontierPoint in the box open, the lattice all covered (no sphere gain left)."""
    dirs = rotation_directions(36)
    r = Robot(0, 0, 1, R, 5.0, status="placed")
    r.pos, r.est = HOST.copy(), HOST.copy()
    r.dirs = dirs
    if echo_world is None:
        echo = np.full(len(dirs), R)
    else:
        echo = Sensors(echo_world, Noise(), np.random.default_rng(0)).sonar_ranges(HOST, dirs, R)
    r.free = echo >= R
    fp = HOST + R * dirs
    r.frontier = r.free & np.all((fp > LO) & (fp < HI), axis=1)
    g = TraversableGraph()
    g.add_node(0)
    g.mark(0, True)
    cov = LatticeCoverage(LO, HI)
    if covered:
        cov.covered[:] = True
    view = NetworkView([r], g, claim_arrays({}), LO, HI, 3.0, cov, unit_ball_samples(),
                       np.random.default_rng(0), _no_truth, _no_truth, {0: echo})
    return view, Ship(0, "s", np.array([50.0, 50.0, 0.0]), [0, 1], dropped=1, root=0)


def _no_truth(*args, **kwargs):
    raise AssertionError("the policy read the true map")


def shadow_points(truth: World) -> np.ndarray:
    """Water points of a 2.5 m lattice behind ROCK as seen from HOST, within R of HOST."""
    g = np.arange(1.25, 100.0, 2.5)
    pts = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    pts = pts[(np.linalg.norm(pts - HOST, axis=1) < R) & ~truth.inside(pts)]
    return pts[~truth.segments_clear(np.broadcast_to(HOST, pts.shape), pts)]


def seen_from(truth: World, at: np.ndarray, pts: np.ndarray) -> int:
    near = pts[np.linalg.norm(pts - at, axis=1) <= R]
    return int(truth.segments_clear(np.broadcast_to(at, near.shape), near).sum())


def test_the_target_sees_into_the_shadow_of_the_rock_its_host_sensed():
    truth = World(scene([ROCK]))
    shade = shadow_points(truth)
    assert len(shade) > 1000  # the rock casts a real shadow from the host
    view, ship = host_view(truth, truth)
    shadow = ShadowGreedy(scene([ROCK]))
    pick = shadow.choose(view, ship, R)
    greedy = VolumeGreedy(scene([ROCK], policy="volume_greedy")).choose(view, ship, R)
    at_s, at_g = HOST + pick.offset, HOST + greedy.offset
    # Every sphere gain is gone, so volume_greedy takes the most frontierPoints held; the
    # shadow policy sees into the shadow, by the true map, several times more of it
    # (294 and 92 of the 1,232 points when this was written).
    got_s, got_g = seen_from(truth, at_s, shade), seen_from(truth, at_g, shade)
    assert got_s >= 0.2 * len(shade), (got_s, got_g)
    assert got_s >= 2.5 * max(got_g, 1), (got_s, got_g)
    # It knows what it sees: the sensed grids count the shadow as unseen before the pick.
    sensed = shadow.sensed
    idx, _ = sensed.cells(shade)
    assert sensed.seen[idx[:, 0], idx[:, 1], idx[:, 2]].mean() < 0.2


def test_rock_no_echo_met_changes_nothing_and_sensed_rock_does():
    truth = World(scene([ROCK]))
    view, ship = host_view(truth, truth)
    pick = ShadowGreedy(scene([ROCK])).choose(view, ship, R)
    # The view's truth (line of sight, placed_near) raises if read: the answer above never
    # touched it. Rock hidden inside ROCK leaves every echo, hence the choice, as it was.
    hidden = World(scene([ROCK, HIDDEN]))
    view_h, _ = host_view(hidden, hidden)
    np.testing.assert_array_equal(view_h.echoes[0], view.echoes[0])
    again = ShadowGreedy(scene([ROCK, HIDDEN])).choose(view_h, ship, R)
    np.testing.assert_allclose(again.offset, pick.offset, atol=1e-12)
    # Mutation: the same network with the echoes of open water chooses elsewhere.
    blind, _ = host_view(None, truth)
    other = ShadowGreedy(scene([ROCK])).choose(blind, ship, R)
    assert np.linalg.norm(other.offset - pick.offset) > 1.0


def test_a_whole_deployment_is_the_same_with_rock_hidden_inside_rock():
    runs = [Engine(scene(obs)).run() for obs in ([ROCK], [ROCK, HIDDEN])]
    placed = [[r.position for r in dep.robots if r.status == "placed"] for dep in runs]
    assert len(placed[0]) == 4
    np.testing.assert_allclose(placed[0], placed[1], atol=1e-9)


def test_the_sensed_grids_hold_a_hit_as_rock_and_the_water_before_it_as_seen():
    # The paper's 614 rays from (50, 50, 50); those within 10 degrees of +x meet rock at
    # 20 m, the others come back clear at their 30 m range.
    dirs = rotation_directions(36)
    est = np.array([50.0, 50.0, 50.0])
    met = dirs[:, 0] > np.cos(np.radians(10.0))
    echo = np.where(met, 20.0, 30.0)
    pts, rng = echo_points(est, dirs, echo, 30.0)
    np.testing.assert_allclose(pts, est + 20.0 * dirs[met])
    np.testing.assert_allclose(rng, 20.0)
    cov = LatticeCoverage(LO, HI, points_on_longest=50)  # 2 m cells
    sensed = SensedWater(cov.axes, cov.spacing)
    sensed.add(0, est, dirs, echo, 30.0)

    def at(p):
        return tuple(sensed.cells(np.array([p], dtype=float))[0][0])

    assert sensed.solid[at((70.0, 50.0, 50.0))]
    assert sensed.seen[at((60.0, 50.0, 50.0))] and not sensed.solid[at((60.0, 50.0, 50.0))]
    assert not sensed.seen[at((76.0, 50.0, 50.0))] and sensed.dark[at((76.0, 50.0, 50.0))]
    assert sensed.seen[at((50.0, 75.0, 50.0))] and not sensed.dark[at((50.0, 75.0, 50.0))]
    assert not sensed.seen[at((50.0, 50.0, 85.0))]  # beyond the range: not seen, not dark
    assert not sensed.dark[at((50.0, 50.0, 85.0))]
    # A sight line through the hits is blocked; one 10 m beside them, clear.
    ok = sensed.visible(np.array([[50.0, 50.0, 50.0], [50.0, 60.0, 50.0]]),
                        np.array([[78.0, 50.0, 50.0], [78.0, 60.0, 50.0]]))
    assert ok.tolist() == [False, True]


def test_in_open_water_it_deploys_as_volume_greedy():
    # No echo meets rock, so seen is covered and the rule is volume_greedy's, robot for robot.
    from tests.conftest import small_scene

    placed = []
    for name in ("volume_greedy", "shadow_greedy"):
        dep = Engine(small_scene(ships=[{"position": [40, 40, 0], "robots": 5}],
                                 policy={"frontier": name})).run()
        placed.append(np.array([r.position for r in dep.robots if r.status == "placed"]))
    assert len(placed[0]) == 5
    np.testing.assert_allclose(placed[1], placed[0], atol=1e-9)
