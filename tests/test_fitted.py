"""The planned placement's continuous fit (uwcover.analysis.fitted): fewer robots than the
greedy on boxes where the greedy is known to spend more, the verifier's PASS on the result,
and the geometric kernels it stands on, each on one box obstacle with exact answers."""
from __future__ import annotations

import numpy as np
import pytest

import uwcover_verify as verify
from tests.obstacles import box_world
from tests.scene_files import to_toml, tiny_doc
from uwcover.analysis import fitted
from uwcover.analysis.planned import plan
from uwcover.pipeline import load


def box_scene(tmp_path, side: float):
    doc = tiny_doc("box", robots=20)
    doc["workspace"] = {"min": [0.0, 0.0, 0.0], "max": [side] * 3}
    doc["ships"] = [{"name": "p1", "position": [20.0, 20.0, 0.0], "robots": 20, "manifest": "paper"}]
    path = tmp_path / "box.toml"
    path.write_text(to_toml(doc))
    return load(path)


def test_the_fit_needs_fewer_robots_than_the_greedy_and_passes_the_verifier(tmp_path):
    # A 140 m cube, one ship of the paper's 50/75/100 m cycle. Measured at 3 m: the greedy
    # set cover takes 9 robots, the fit 6. Allow the fit one robot more.
    scene = box_scene(tmp_path, 140.0)
    greedy = plan(scene, resolution=3.0, fit=False)
    fit = plan(scene, resolution=3.0)
    assert greedy.robots == 9
    assert fit.robots <= 7 and fit.uncovered == 0
    v = verify.check(fit.deployment, scene, resolution=3.0)
    assert v.passed, v.summary()
    # The ship drops a prefix of its manifest, the first robot at the ship.
    robots = fit.deployment.robots
    assert [r.index for r in robots] == list(range(1, fit.robots + 1))
    assert [r.r_dc for r in robots] == [s.r_dc for s in scene.ships[0].robots[:fit.robots]]
    assert robots[0].position == list(scene.ships[0].position)
    assert fit.deployment.engine_version.startswith("uwcover.analysis.fitted")


def test_the_fit_is_deterministic(tmp_path):
    scene = box_scene(tmp_path, 120.0)   # measured: greedy 6, fit 5
    a, b = plan(scene, resolution=3.0), plan(scene, resolution=3.0)
    assert a.robots == 5
    assert a.deployment.to_json() == b.deployment.to_json()


def test_clearance_is_the_signed_distance_to_the_box_and_its_gradient():
    world = box_world()   # the box [40, 60]^3
    sd, unit = world.clearance(np.array([[70.0, 50.0, 50.0], [50.0, 50.0, 57.0], [50.0, 30.0, 50.0]]))
    assert sd == pytest.approx([10.0, -3.0, 10.0], abs=1e-4)
    assert unit[0] == pytest.approx([1.0, 0.0, 0.0], abs=1e-6)
    assert unit[1] == pytest.approx([0.0, 0.0, 1.0], abs=1e-6)   # inside: out through the top face
    assert unit[2] == pytest.approx([0.0, -1.0, 0.0], abs=1e-6)


def test_a_sight_line_grazing_rock_counts_as_blocked_in_the_fit():
    world = box_world()
    a = np.array([[30.0, 50.0, 62.0], [30.0, 50.0, 65.0], [30.0, 50.0, 50.0]])
    b = a + [40.0, 0.0, 0.0]
    # 2 m above the top face: clear, but closer than GRAZE (3 m); 5 m: clear both ways;
    # through the box: blocked both ways.
    assert world.segments_clear(a, b).tolist() == [True, True, False]
    assert fitted._clear_wide(world, a, b).tolist() == [False, True, False]


def test_a_robot_does_not_count_for_a_point_behind_rock():
    world = box_world()
    robot, r = np.array([[20.0, 50.0, 50.0]]), np.array([50.0])
    points = np.array([[65.0, 50.0, 50.0],     # behind the box, in range
                       [20.0, 80.0, 50.0],     # in sight, in range
                       [20.0, 50.0, 120.0]])   # out of range: the ball says so already
    assert fitted._blocked_offset(world, points, robot, r)[:, 0].tolist() == [50.0, 0.0, 0.0]


def test_hosts_follow_directed_links_over_robots_placed_before():
    world = box_world()
    sites = np.array([[10.0, 10.0, 0.0], [10.0, 10.0, 45.0], [10.0, 10.0, 90.0], [10.0, 90.0, 90.0]])
    radius = np.array([50.0, 50.0, 50.0, 50.0])
    ship = np.zeros(4, dtype=np.int64)
    roots = np.array([True, False, False, False])
    got = fitted.hosts(world, sites[:3], radius[:3], ship[:3], roots[:3])
    assert got == [(-1, []), (0, [0]), (1, [0, 1])]
    # The fourth is 80 m from the third: no robot placed before it reaches it.
    assert fitted.hosts(world, sites, radius, ship, roots) is None
    # With a 100 m range the third reaches it (its chain runs through the first two).
    radius[2] = 100.0
    assert fitted.hosts(world, sites, radius, ship, roots)[3] == (2, [0, 1, 2])
