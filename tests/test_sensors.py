"""uwcover/sim/sensors.py: sonar, USBL and settling on tiny scenes with exact answers."""
from __future__ import annotations

import numpy as np

from tests.conftest import small_scene
from tests.obstacles import box_world
from uwcover.geometry.world import World
from uwcover.scene import Noise
from uwcover.sim.sensors import Sensors
from uwcover.tol import TOL


def test_sonar_marks_rays_into_the_box_blocked():
    w = box_world()
    s = Sensors(w, Noise(), np.random.default_rng(0))
    dirs = np.array([[0.0, 0, 1], [0.0, 0, -1], [1.0, 0, 0]])
    # from (50, 50, 20) with range 30: up (+z) reaches z = 50, inside the box
    assert s.sonar(np.array([50.0, 50, 20]), dirs, 30.0).tolist() == [False, True, True]


def test_usbl_without_noise_is_exact_and_with_noise_unbiased():
    w = World(small_scene())
    n, m = np.array([30.0, 40, 50]), np.array([10.0, 15, 20])
    exact = Sensors(w, Noise(placement_sigma=0, bearing_sigma_deg=0, range_sigma=0, depth_sigma=0),
                    np.random.default_rng(0))
    rel, rng = exact.usbl(n, m)
    np.testing.assert_allclose(rel, n - m, atol=1e-9)
    assert abs(rng - np.linalg.norm(n - m)) < 1e-12
    noisy = Sensors(w, Noise(range_sigma=0.5), np.random.default_rng(1))
    ranges = np.array([noisy.usbl(n, m)[1] for _ in range(4000)])
    # mean within 4 standard errors (0.5 / sqrt(4000) = 0.008 m), spread within 5 %
    assert abs(ranges.mean() - np.linalg.norm(n - m)) < 0.032
    assert abs(ranges.std() - 0.5) < 0.025


def test_settle_stops_short_of_an_obstacle_and_stays_in_the_box():
    w = box_world()
    s = Sensors(w, Noise(placement_sigma=30.0), np.random.default_rng(2))
    target = np.array([50.0, 50, 38])  # 2 m under the box
    ends = np.array([s.settle(target, 0.05) for _ in range(300)])
    assert not w.inside(ends).any()
    assert w.segments_clear(np.broadcast_to(target, ends.shape), ends).all()
    assert np.all((ends >= w.lo) & (ends <= w.hi))
    # sigma = 30 m pushes some above the surface: clipped to TOL.wall_inset below it
    assert np.any(ends[:, 2] == TOL.wall_inset)
