"""Safe paths: unsafe segments and final positions caught at the right robot and segment."""
from __future__ import annotations

import numpy as np

import uwcover_verify as verify
import vcases
from uwcover_verify.geometry import Obstacles
from uwcover_verify.paths import path_failures

ROCK = vcases.box((20, 20, 20), (30, 30, 30))


def run(positions, paths):
    sc = vcases.scene(hi=(50, 50, 50), ships=((5, 25, 0),), obstacles=[ROCK])
    dep = vcases.deployment(positions, [10.0] * len(positions), paths=paths)
    return verify.check(dep, sc, resolution=5.0, los=False, coarse=True).checks["safe_paths"]


def test_path_through_a_box_is_caught_at_its_segment():
    res = run([(45, 25, 35), (10, 10, 10)],
              [[(5, 25, 0), (5, 25, 25), (45, 25, 25)],        # segment 1 runs through the rock
               [(5, 25, 0), (10, 10, 0)]])
    assert res.status == "fail"
    assert [(w["robot"], w["segment"], w["problem"]) for w in res.where] == [(0, 1, "crosses an obstacle")]
    assert res.where[0]["start"] == [5, 25, 25] and res.where[0]["end"] == [45, 25, 25]
    assert res.figures == {"robots": 2, "segments": 5, "failures": 1, "robots_failing": 1}


def test_final_position_inside_an_obstacle():
    res = run([(25, 25, 25)], [[(5, 25, 0), (5, 25, 25)]])
    got = [(w["robot"], w["segment"], w["problem"]) for w in res.where]
    # The last leg enters the rock through its face; the robot ends inside it.
    assert got == [(0, 1, "crosses an obstacle"), (0, None, "final position inside an obstacle")]


def test_segment_wholly_inside_a_solid_is_caught():
    res = run([(26, 26, 26)], [[(24, 24, 24)]])
    assert [(w["segment"], w["problem"]) for w in res.where] == [
        (0, "crosses an obstacle"), (None, "final position inside an obstacle")]


def test_leaving_the_workspace():
    res = run([(10, 10, 10)], [[(5, 25, 0), (5, 25, -3), (10, 10, 10)]])
    assert [(w["segment"], w["problem"]) for w in res.where] == [
        (0, "leaves the workspace"), (1, "leaves the workspace")]


def test_final_position_outside_the_workspace():
    res = run([(10, 10, 51)], [[]])
    assert [(w["segment"], w["problem"]) for w in res.where] == [(None, "final position outside the workspace")]


def test_safe_routes_pass_and_touching_the_surface_line_is_allowed():
    res = run([(45, 45, 45)], [[(5, 25, 0), (5, 25, 10), (45, 45, 45)]])
    assert res.status == "pass" and res.where == []
    # Ships sit on z = 0, the workspace's face: on the face is inside.
    assert path_failures([(0, np.array([[5.0, 25, 0], [5, 25, 0]]))], Obstacles([]), (0, 0, 0), (50, 50, 50)) == []
