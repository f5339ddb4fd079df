"""The engine in a current: robots hold their tracks at their speed through the water, each leg
crossed at its ground speed, and a target they cannot make headway to is refused."""
from __future__ import annotations

import math

import numpy as np
import pytest

from tests.conftest import SCENES
from tests.test_physics_scenes import _transit_s
from uwcover import pipeline
from uwcover.algorithm import current as water
from uwcover.algorithm.motion import trajectory as still_trajectory
from uwcover.events import Finished
from uwcover.scene import parse_scene
from uwcover.sim.engine import Engine


def test_paper_open_in_half_a_metre_a_second_verifies_and_times_every_leg():
    scene = pipeline.load(SCENES / "paper-open.toml")
    flowing = scene.with_(**{"current.velocity": [0.5, 0.0, 0.0]})
    result = pipeline.deploy(flowing, resolution=4.0, repair=False)
    assert result.passed, result.verdict.failed_checks
    dep = result.deployment
    c = np.array([0.5, 0.0, 0.0])
    moved = [r for r in dep.placed() if len(r.path) > 1]
    assert len(moved) >= 20
    for r in moved:   # robots at 2, 3 and 5 m/s: every leg holds (0.5 < U)
        assert r.t_arrive - r.t_drop == pytest.approx(_transit_s(r, scene.dt, c), abs=1e-6), r.id
    # The current changed the transit of these very paths, and so the mission.
    change = sum(_transit_s(r, scene.dt, c) - _transit_s(r, scene.dt, np.zeros(3)) for r in moved)
    assert abs(change) >= scene.dt * len(moved) / 4
    still = Engine(scene).run()
    assert dep.mission_time_s != still.mission_time_s
    assert dep.mission_time_s == max(r.t_arrive for r in dep.placed())


def test_trajectory_spaces_steps_by_ground_speed_on_each_leg():
    # Leg 1 along +x with the current (g = 1 + 0.5), leg 2 along +y across it
    # (g = sqrt(1 - 0.25)): 30 m / 1.5 + 12 m / 0.866 = 33.86 s -> 34 steps of 1 s.
    path = np.array([[0.0, 0.0, 5.0], [30.0, 0.0, 5.0], [30.0, 12.0, 5.0]])
    field = water.Uniform((0.5, 0.0, 0.0))
    pos, trip = water.trajectory(path, 1.0, 1.0, field)
    assert trip.time_s == pytest.approx(20.0 + 12.0 / math.sqrt(0.75), rel=1e-12)
    assert len(pos) == 34 and np.array_equal(pos[-1], path[-1])
    assert np.allclose(np.diff(pos[:20, 0]), 1.5) and np.allclose(pos[:20, 1:], [0.0, 5.0])
    assert np.allclose(np.diff(pos[21:-1, 1]), math.sqrt(0.75)) and np.allclose(pos[21:, 0], 30.0)
    # Through the water it swam speed x time.
    assert trip.water_m == pytest.approx(trip.time_s, rel=1e-12)


def test_trajectory_in_a_profile_follows_the_depth():
    # A current of 0.5 m/s along +x at z = 0 falling to 0 at z = 10: down a vertical leg the
    # robot crosses it (|c_perp| = 0.5 (1 - z/10)), taking int sqrt(1 - c^2)^-1 dz.
    field = water.Profile(np.array([0.0, 10.0]), np.array([[0.5, 0.0, 0.0], [0.0, 0.0, 0.0]]))
    pos, trip = water.trajectory(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 10.0]]), 1.0, 1.0, field)
    z = (np.arange(100_000) + 0.5) / 10_000
    exact = float(np.sum(1e-4 / np.sqrt(1.0 - (0.5 * (1 - z / 10.0)) ** 2)))
    assert trip.time_s == pytest.approx(exact, rel=1e-3)
    assert len(pos) == math.ceil(trip.time_s) and np.allclose(pos[:, :2], 0.0)
    assert np.all(np.diff(pos[:, 2]) > 0)


def test_still_water_is_the_papers_trajectory():
    path = np.array([[0.0, 0.0, 0.0], [7.0, 1.0, 2.0], [7.0, 9.0, 3.0]])
    assert water.trajectory(path, 2.0, 1.0, water.Uniform((0.0, 0.0, 0.0)))[0] == pytest.approx(
        still_trajectory(path, 2.0, 1.0), abs=1e-9)


def test_targets_against_a_current_faster_than_the_robot_are_refused_and_said_so():
    # 1.5 m/s toward -x, robots at 1 m/s: only legs within about 42 degrees of -x hold.
    scene = parse_scene({"name": "against", "seed": 1, "workspace": {"min": [0.0, 0.0, 0.0], "max": [200.0, 200.0, 60.0]},
                         "ships": [{"name": "p1", "position": [150.0, 100.0, 0.0], "robots": 6,
                                    "manifest": [{"r_dc": 40.0, "speed": 1.0}]}],
                         "sensing": {"scheme": "fibonacci", "q": 200},
                         "current": {"velocity": [-1.5, 0.0, 0.0]}}, path="against.toml")
    events: list = []
    eng = Engine(scene, events.append)
    dep = eng.run()
    assert eng.refused and all(kind == "current" for _, _, kind, _ in eng.refused)
    assert any("exceeds the robot's speed" in why or "no headway" in why for *_, why in eng.refused)
    (finished,) = [e for e in events if isinstance(e, Finished)]
    assert finished.extra["refused_current"] == len(eng.refused)
    c = np.array([-1.5, 0.0, 0.0])
    for r in dep.placed():   # every leg sent holds its track: g > 0, |c_perp| <= U
        for a, b in zip(r.path[:-1], r.path[1:]):
            d = np.asarray(b) - np.asarray(a)
            if np.linalg.norm(d) == 0:
                continue
            e = d / np.linalg.norm(d)
            across = c - np.dot(c, e) * e
            assert np.dot(across, across) <= 1.0 + 1e-9
            assert math.sqrt(1.0 - np.dot(across, across)) + np.dot(c, e) > 0
    moved = [r for r in dep.placed() if len(r.path) > 1]
    assert moved and all(r.target[0] < 150.0 for r in moved)   # all downstream of the ship
