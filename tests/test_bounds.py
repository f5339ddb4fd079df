"""Volume bounds (uwcover.analysis.bounds) and the ball-box volume behind the covering
thickness (uwcover.analysis.thickness), against hand-computed and analytic values."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from tests.conftest import SCENES
from uwcover.analysis.bounds import (BCC_THICKNESS, fewest_robots, free_volume, prefix_volumes,
                                     volume_bounds)
from uwcover.analysis.estimate import open_scene
from uwcover.analysis.thickness import ball_box_volume, covering_thickness, disc_rectangle_area
from uwcover.pipeline import load
from uwcover.scene import Sphere

UNIT = ([0.0, 0.0, 0.0], [1.0, 1.0, 1.0])
REL = 1e-6  # the brief's tolerance; the quadrature reaches ~1e-14


def ball(r: float) -> float:
    return 4.0 / 3.0 * math.pi * r ** 3


# -- ball ∩ box --------------------------------------------------------------------------

@pytest.mark.parametrize("centre, share", [
    ((0.5, 0.5, 0.5), 1.0),      # fully inside
    ((0.5, 0.5, 0.0), 0.5),      # centred on a face (z = 0)
    ((0.5, 1.0, 0.5), 0.5),      # on another face (y = 1)
    ((0.5, 0.0, 0.0), 0.25),     # on an edge
    ((1.0, 0.5, 1.0), 0.25),
    ((0.0, 0.0, 0.0), 0.125),    # on a corner
    ((1.0, 1.0, 1.0), 0.125),
])
def test_ball_box_volume_analytic_shares(centre, share):
    got = ball_box_volume(np.array([centre]), [0.3], *UNIT)[0]
    assert got == pytest.approx(share * ball(0.3), rel=REL)


def test_ball_box_volume_cap_and_a_ball_holding_the_box():
    # Centre 0.1 above the face z = 0, r = 0.3: the cap below the face has height h = 0.2,
    # volume pi h^2 (3 r - h) / 3.
    h, r = 0.2, 0.3
    cap = math.pi * h * h * (3 * r - h) / 3
    assert ball_box_volume([[0.5, 0.5, 0.1]], [r], *UNIT)[0] == pytest.approx(ball(r) - cap, rel=REL)
    # A ball holding the whole box (corner distance sqrt(3)/2 < 2) gives the box.
    assert ball_box_volume([[0.5, 0.5, 0.5]], [2.0], *UNIT)[0] == pytest.approx(1.0, rel=REL)
    # Outside the box, and of zero radius: nothing.
    assert ball_box_volume([[3.0, 0.5, 0.5], [0.5, 0.5, 0.5]], [1.0, 0.0], *UNIT).tolist() == [0.0, 0.0]


def test_disc_rectangle_area_closed_form():
    # Disc r = 1 at the origin cut by the square [0, 1]^2: a quarter disc; by [-1, 1] x [0, 1]:
    # half; by [-0.5, 0.5]^2 (inside): the square.
    rho = np.array([1.0])
    assert disc_rectangle_area(0, 0, rho, np.array([0, 0]), np.array([1, 1]))[0] == pytest.approx(math.pi / 4, rel=1e-12)
    assert disc_rectangle_area(0, 0, rho, np.array([-1, 0]), np.array([1, 1]))[0] == pytest.approx(math.pi / 2, rel=1e-12)
    assert disc_rectangle_area(0, 0, rho, np.array([-.5, -.5]), np.array([.5, .5]))[0] == pytest.approx(1.0, rel=1e-12)


def test_ball_box_volume_agrees_with_sampling_in_a_general_position():
    # A ball cut by three faces at once (no closed share): a fixed-seed Monte Carlo estimate
    # with 2e6 points has a standard error of about 2.7e-4 m^3 here; allow 5 of them.
    c, r = np.array([[0.9, 0.2, 0.7]]), 0.45
    p = np.random.default_rng(7).random((2_000_000, 3))
    mc = float((np.linalg.norm(p - c, axis=1) <= r).mean())
    assert ball_box_volume(c, [r], *UNIT)[0] == pytest.approx(mc, abs=5 * 2.7e-4)


def test_covering_thickness_of_two_robots():
    # Box [0, 10]^3 (1000 m^3): a robot at the centre with r = 2 (its whole ball, 32 pi / 3)
    # and one on the corner with r = 4 (an eighth of 256 pi / 3 = 32 pi / 3):
    # thickness = 64 pi / 3 / 1000 = 0.0670206...
    pos = np.array([[5.0, 5.0, 5.0], [0.0, 0.0, 0.0]])
    got = covering_thickness(pos, np.array([2.0, 4.0]), [0, 0, 0], [10, 10, 10])
    assert got == pytest.approx(64 * math.pi / 3 / 1000, rel=REL)
    assert covering_thickness(np.zeros((0, 3)), np.zeros(0), [0, 0, 0], [10, 10, 10]) == 0.0


# -- bounds -------------------------------------------------------------------------------

def test_one_ship_bounds_on_the_unit_cube():
    # Radii 0.5, 0.5, 1.0 repeating. Volumes: pi/6 = 0.5236, pi/6, 4 pi/3 = 4.1888.
    # Prefix sums P(k): 0, 0.5236, 1.0472, 5.2360, ...
    # Ball bound (V = 1): P(1) = 0.5236 < 1 <= P(2) = 1.0472 -> 2.
    # BCC bound (theta V = 1.4635): P(2) = 1.0472 < 1.4635 <= P(3) = 5.2360 -> 3.
    fleet = [np.array([0.5, 0.5, 1.0] * 3)]
    assert prefix_volumes([0.5, 0.5, 1.0])[2] == pytest.approx(math.pi / 3, rel=1e-12)
    assert fewest_robots(fleet, 1.0) == 2
    assert fewest_robots(fleet, BCC_THICKNESS) == 3
    assert BCC_THICKNESS == pytest.approx(1.4635, abs=5e-5)


def test_two_ships_the_split_matters():
    # Ship A: 0.7 then nine 0.1; ship B the same. vol(0.7) = 1.436755, vol(0.1) = 0.0041888.
    # BCC target 1.463503: A alone needs 1.436755 + m * 0.0041888 >= 1.463503, m >= 6.39,
    # so 1 + 7 = 8 robots; with both ships (1, 1) gives 2.873510 -> 2.
    # Ball target 1: one 0.7 robot is enough either way -> 1.
    a = np.array([0.7] + [0.1] * 9)
    assert fewest_robots([a], BCC_THICKNESS) == 8
    assert fewest_robots([a, a.copy()], BCC_THICKNESS) == 2
    assert fewest_robots([a, a.copy()], 1.0) == 1
    # Two ships whose first robots are small: A = [0.2, 0.9] (0.033510, 3.053628),
    # B = [0.62] * 3 (0.998305 each). Target 1: K = 1 gives at most 0.998305 < 1; K = 2:
    # (2, 0) = 3.087138 -> 2. Target 4: K = 2 best 3.087138 < 4; K = 3: (2, 1) = 4.085443 -> 3.
    b = np.array([0.62] * 3)
    assert fewest_robots([np.array([0.2, 0.9]), b], 1.0) == 2
    assert fewest_robots([np.array([0.2, 0.9]), b], 4.0) == 3
    # Not enough robots at all: None.
    assert fewest_robots([np.array([0.1])], 1.0) is None


def test_free_volume_subtracts_obstacles_in_the_box():
    scene = load(SCENES / "paper.toml")
    ws = scene.workspace
    one = dataclasses.replace(scene, obstacles=(Sphere((100.0, 100.0, 100.0), 30.0),))
    fv = free_volume(one)
    assert fv.exact and fv.volume == pytest.approx(ws.volume - ball(30.0), rel=REL)
    # A sphere centred on the floor z = 200 counts half.
    half = dataclasses.replace(scene, obstacles=(Sphere((100.0, 100.0, 200.0), 30.0),))
    assert free_volume(half).volume == pytest.approx(ws.volume - ball(30.0) / 2, rel=REL)


def test_paper_workspace_bounds():
    # The paper's 200 m box (8e6 m^3) and its 50/75/100 m cycle, two ships. Volumes (1e6 m^3):
    # 0.5236, 1.7671, 4.1888; one ship's prefixes 0.52, 2.29, 6.48, 7.00, 8.77, 12.96.
    # Ball: K = 4 gives at most 7.00 (4, 0) < 8; K = 5: (3, 2) = 8.77 -> 5.
    # BCC (11.708): K = 5 at most 8.77; K = 6: (3, 3) = 12.96 -> 6. One ship gives the same.
    scene = open_scene(load(SCENES / "paper-open.toml"))
    b = volume_bounds(scene)
    assert (b.ball, b.bcc) == (5, 6) and b.free.exact and b.free.volume == 8.0e6
    one = volume_bounds(dataclasses.replace(scene, ships=scene.ships[:1]))
    assert (one.ball, one.bcc) == (5, 6)


# -- the link bound -------------------------------------------------------------------------

def _lens_by_slices(r1: float, r2: float, d: float) -> float:
    """The two balls' intersection as a solid of revolution about the line of centres,
    integrated numerically: slice z holds the smaller of the two discs."""
    from scipy.integrate import quad

    def area(z):
        a, b = r1 * r1 - z * z, r2 * r2 - (z - d) ** 2
        return math.pi * max(0.0, min(a, b))

    lo, hi = max(-r1, d - r2), min(r1, d + r2)
    if hi <= lo:
        return 0.0
    # the discs' circles cross at one z: split there so quad sees two smooth pieces
    cut = min(max((d * d + r1 * r1 - r2 * r2) / (2 * d), lo), hi) if d > 0 else lo
    return sum(quad(area, a, b, epsabs=1e-13, epsrel=1e-12)[0] for a, b in ((lo, cut), (cut, hi)) if b > a)


def test_lens_volume_closed_forms_and_slices():
    from uwcover.analysis.bounds import lens_volume

    # Equal radii at d = r: pi (4r + r)(2r - r)^2 / 12 = 5/12 pi r^3 (r = 1: 1.308997).
    assert float(lens_volume(1.0, 1.0, 1.0)) == pytest.approx(5 / 12 * math.pi, rel=1e-12)
    assert float(lens_volume(2.0, 2.0, 2.0)) == pytest.approx(5 / 12 * math.pi * 8, rel=1e-12)
    # d = 0: the whole ball; d = 2r: touching, nothing; the smaller ball when one holds it.
    assert float(lens_volume(1.0, 1.0, 0.0)) == pytest.approx(ball(1.0), rel=1e-12)
    assert float(lens_volume(1.0, 1.0, 2.0)) == 0.0
    assert float(lens_volume(100.0, 50.0, 50.0)) == pytest.approx(ball(50.0), rel=1e-12)
    # Unequal radii in general position, against the slices (quadrature to ~1e-12).
    for r1, r2, d in ((1.0, 0.75, 0.75), (0.5, 1.0, 1.0), (1.0, 0.6, 1.2), (0.75, 0.5, 0.5)):
        assert float(lens_volume(r1, r2, d)) == pytest.approx(_lens_by_slices(r1, r2, d), rel=1e-9)
        assert float(lens_volume(r2, r1, d)) == pytest.approx(float(lens_volume(r1, r2, d)), rel=1e-12)


def test_link_bound_unit_balls_in_a_box():
    from uwcover.analysis.bounds import link_gains, linked_robots

    # r = 1: a ball is 4/3 pi = 4.188790, a robot after the first adds at most
    # 4/3 pi - 5/12 pi = 11/12 pi = 2.879793.
    assert link_gains([1.0], [1.0])[0] == pytest.approx(11 / 12 * math.pi, rel=1e-12)
    # V = 64 (the box [0, 4]^3), one ship: 4.188790 + (n - 1) 2.879793 >= 64 needs
    # n - 1 >= 20.769, so n = 22. The ball-volume bound: 64 / 4.188790 = 15.28 -> 16.
    one = [np.ones(40)]
    assert linked_robots(one, 64.0) == 22 and fewest_robots(one, 64.0) == 16
    # V = 60: one ship (60 - 4.188790) / 2.879793 = 19.38 -> n = 21; two ships each start
    # with a whole ball: (60 - 8.377580) / 2.879793 = 17.93 -> n = 2 + 18 = 20.
    assert linked_robots(one, 60.0) == 21
    assert linked_robots([np.ones(40), np.ones(40)], 60.0) == 20
    # Too few robots to reach V at all: None (as the volume bounds).
    assert linked_robots([np.ones(5)], 64.0) is None


def test_link_bound_of_the_paper_fleet():
    # Ranges 50/75/100 by the i mod 3 rule, any range a possible host at its own range:
    # a 50 m robot's smallest lens is with a 50 m host, 5/12 pi 50^3, so it adds 11/12 pi
    # 50^3 = 0.35997e6 m^3; a 75 m robot's with a 50 m host 50 m away,
    # pi 75^2 (2500 + 12500 - 1875) / 600 = 0.38656e6, so 1.76715e6 - 0.38656e6 = 1.38058e6;
    # a 100 m robot's is a 50 m host's whole ball (50 + 50 <= 100), so 4.18879e6 - 0.52360e6
    # = 3.66519e6. A ship's first (50 m) robot brings 0.52360e6. One ship's sums:
    # 0.524, 1.904, 5.569, 5.929, 7.310, 10.975 (1e6). V = 8e6: K = 5 reaches at most
    # (3, 2) = 5.569 + 1.904 = 7.473 < 8; K = 6: (3, 3) = 11.14 -> 6, one more than the
    # ball-volume bound's 5.
    from uwcover.analysis.bounds import link_gains, linked_robots

    got = link_gains([50.0, 75.0, 100.0], [50.0, 75.0, 100.0])
    assert got.tolist() == pytest.approx([0.35997e6, 1.38058e6, 3.66519e6], rel=2e-5)
    scene = open_scene(load(SCENES / "paper-open.toml"))
    b = volume_bounds(scene)
    assert b.linked == 6 and b.ball == 5 and b.to_json()["link_bound"] == 6


@pytest.mark.parametrize("fleet, target", [
    ([np.array([0.5, 0.5, 1.0] * 4)], 1.0),
    ([np.array([0.5, 0.5, 1.0] * 4)], 9.0),
    ([np.array([0.7] + [0.1] * 9), np.array([0.7] + [0.1] * 9)], BCC_THICKNESS),
    ([np.array([0.2, 0.9]), np.array([0.62] * 3)], 4.0),
    ([np.array([1.0, 3.0, 2.0] * 10), np.array([2.0] * 30)], 500.0),
])
def test_link_bound_is_never_below_the_ball_volume_bound(fleet, target):
    from uwcover.analysis.bounds import linked_robots

    # Each gain is at most its ball, so the link bound needs at least as many robots.
    ball_n, link_n = fewest_robots(fleet, target), linked_robots(fleet, target)
    assert ball_n is not None and link_n is not None and link_n >= ball_n


def test_link_bound_with_link_ranges_apart_from_the_balls():
    from uwcover.analysis.bounds import lens_volume, link_gains, linked_robots

    # Balls r = 1, links reaching 0.5 only: a robot sits within 0.5 of its host, so it shares
    # at least the lens at d = 0.5, pi (4 + 0.5)(2 - 0.5)^2 / 12 = 0.84375 pi = 2.650719,
    # and adds at most 4/3 pi - 0.84375 pi = 1.538053. V = 20, one ship:
    # 4.188790 + (n - 1) 1.538053 >= 20 needs n - 1 >= 10.28 -> n = 12; with links of 1,
    # (20 - 4.188790) / 2.879793 = 5.49 -> n = 7.
    assert float(lens_volume(1.0, 1.0, 0.5)) == pytest.approx(0.84375 * math.pi, rel=1e-12)
    assert link_gains([1.0], [1.0], [0.5])[0] == pytest.approx(ball(1.0) - 0.84375 * math.pi, rel=1e-12)
    fleet, short = [np.ones(30)], [np.full(30, 0.5)]
    assert linked_robots(fleet, 20.0, short) == 12 and linked_robots(fleet, 20.0) == 7
