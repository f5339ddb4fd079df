"""The cell classifier the certified mode gets from the verifier's geometry, and the wiring of
``certify_eps`` into the verdict."""
from __future__ import annotations

import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import uwcover_verify as verify
import vcases
from uwcover.geometry.world import solids_contain
from uwcover_verify.geometry import Obstacles

ROCK = ((10.0, 10.0, 10.0), (20.0, 20.0, 20.0))


def box_distance(p: np.ndarray, lo, hi) -> np.ndarray:
    """Unsigned distance [m] from points to the surface of the box."""
    lo, hi = np.asarray(lo), np.asarray(hi)
    outside = np.linalg.norm(np.maximum(np.maximum(lo - p, p - hi), 0), axis=1)
    inside = np.minimum(p - lo, hi - p).min(axis=1)
    return np.where(np.all((p > lo) & (p < hi), axis=1), inside, outside)


def cells(rng, n, size):
    lo = rng.uniform(0, 30, (n, 3))
    return lo, lo + rng.uniform(0.1, size, (n, 3))


def test_box_rock_cells_classified_exactly_where_they_are_certain():
    obs = Obstacles.from_scene(vcases.scene(hi=(30, 30, 30), ships=((0, 0, 0),), obstacles=[vcases.box(*ROCK)]))
    rng = np.random.default_rng(3)
    lo, hi = cells(rng, 20000, 4.0)
    free, solid = obs.classify(lo, hi)
    c = (lo + hi) / 2
    half = np.linalg.norm(hi - lo, axis=1) / 2
    d = box_distance(c, *ROCK)
    inside = np.all((c > ROCK[0]) & (c < ROCK[1]), axis=1)
    # Sound: a free cell is clear of the rock, a solid one is within it.
    cell_lo_in = np.all((lo >= ROCK[0]) & (hi <= ROCK[1]), axis=1)
    cell_misses = np.any((hi <= ROCK[0]) | (lo >= ROCK[1]), axis=1) | (box_distance(c, *ROCK) > half)
    assert np.all(cell_misses[free] & ~inside[free])
    assert np.all(cell_lo_in[solid])
    # Complete up to the float32 slack: clear margins are decided.
    margin = 1e-3
    assert np.all(free[~inside & (d > half + margin)])
    assert np.all(solid[inside & (d > half + margin)])
    assert not np.any(free & solid)


obstacle = st.builds(lambda c, r: vcases.sphere(c, r), st.tuples(*[st.floats(5, 25)] * 3), st.floats(1, 8))


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(obstacles=st.lists(obstacle, min_size=1, max_size=3), seed=st.integers(0, 2 ** 16))
def test_free_and_solid_cells_agree_with_point_occupancy(obstacles, seed):
    sc = vcases.scene(hi=(30, 30, 30), ships=((0, 0, 0),), obstacles=obstacles)
    obs = Obstacles.from_scene(sc)
    rng = np.random.default_rng(seed)
    lo, hi = cells(rng, 300, 3.0)
    free, solid = obs.classify(lo, hi)
    # 27 samples a cell (corners, edge and face centres, centre) against per-point occupancy.
    t = np.array([(a, b, c) for a in (0, 0.5, 1) for b in (0, 0.5, 1) for c in (0, 0.5, 1)])
    pts = lo[:, None, :] + t[None, :, :] * (hi - lo)[:, None, :]
    occ = solids_contain(sc, pts.reshape(-1, 3)).reshape(len(lo), len(t))
    assert not occ[free].any()
    assert occ[solid].all()


def test_certified_check_in_the_verdict_brackets_the_true_hole():
    # Obstacle-free 20 m cube, one 12 m ball at its centre: the hole is cube minus ball.
    sc = vcases.scene(hi=(20, 20, 20), ships=((10, 10, 0),))
    dep = vcases.deployment([(10, 10, 10)], [12.0])
    v = verify.check(dep, sc, resolution=2.0, los=False, certify_eps=1.0)
    cert = v.checks["certified"]
    truth = 20 ** 3 - _ball_in_cube(12.0, 10.0)
    assert cert.status == "fail" and cert.enforced
    assert cert.figures["hole_volume_lower"] <= truth <= cert.figures["hole_volume_upper"]
    assert cert.figures["power"]["covered"] is False
    assert cert.where[0]["kind"] == "witness"
    full = verify.check(vcases.deployment([(10, 10, 10)], [17.4]), sc, resolution=2.0, los=False, certify_eps=1.0)
    assert full.checks["certified"].status == "pass"
    assert full.checks["certified"].figures["power"]["covered"] is True


def test_certified_check_with_a_rock_uses_the_classifier():
    sc = vcases.scene(hi=(30, 30, 30), ships=((0, 0, 0),), obstacles=[vcases.box(*ROCK)])
    dep = vcases.deployment([(15, 15, 15)], [30.0])   # holds the whole cube
    v = verify.check(dep, sc, resolution=3.0, los=False, certify_eps=2.0)
    cert = v.checks["certified"]
    assert cert.status == "pass"
    f = cert.figures
    # Covered cells are not split further, so the rock's inner cells count as solid and its
    # rim as covered-mixed: the free volume, 27000 - 1000 m^3, lies in the bracket.
    assert 0 < f["solid_volume"] <= 1000.0 + 1e-9
    assert f["covered_free_volume"] <= 26000.0 <= f["covered_free_volume"] + f["covered_mixed_volume"]
    assert "power" not in cert.figures


def _ball_in_cube(r: float, a: float) -> float:
    """Volume of a ball of radius r centred in a cube of half side a, a < r < a*sqrt(2):
    the ball minus six caps of height r - a."""
    h = r - a
    return 4 / 3 * math.pi * r ** 3 - 6 * math.pi * h * h * (3 * r - h) / 3
