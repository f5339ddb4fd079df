"""The coverage estimate's lattice (uwcover.algorithm.coverage): known fractions, a brute-force
cross-check of the ball lookups, and the wall hardness by hand."""
from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from uwcover.algorithm.coverage import LatticeCoverage, lattice, wall_hardness
from uwcover.algorithm.frontier import unit_ball_samples

LO, HI = np.zeros(3), np.full(3, 10.0)


def test_a_ball_holding_the_box_covers_everything_and_a_far_one_nothing():
    cov = LatticeCoverage(LO, HI, points_on_longest=10)
    cov.add(np.array([50.0, 50.0, 50.0]), 5.0)
    assert cov.fraction() == 0.0
    cov.add(np.array([5.0, 5.0, 5.0]), 9.0)   # the farthest cell centre is 4.5 * sqrt(3) = 7.79 m away
    assert cov.fraction() == 1.0


def test_half_the_box_by_a_ball_on_a_face_is_counted_exactly():
    # 10 x 10 x 10 cells of 1 m; a 100 m ball centred at x = -95 reaches x = 5: the cells with
    # centre x in {0.5 .. 4.5} are inside (their farthest y, z is 4.5 m from 5, well within).
    cov = LatticeCoverage(LO, HI, points_on_longest=10)
    cov.add(np.array([-95.0, 5.0, 5.0]), 100.0)
    assert cov.covered[:5].all() and not cov.covered[5:].any()
    assert cov.fraction() == 0.5


@settings(max_examples=40, deadline=None)
@given(cx=st.floats(-5, 15), cy=st.floats(-5, 15), cz=st.floats(-5, 15), r=st.floats(0.5, 8.0),
       placed=st.lists(st.tuples(st.floats(0, 10), st.floats(0, 10), st.floats(0, 10), st.floats(0.5, 6)),
                       max_size=4))
def test_uncovered_in_balls_matches_brute_force(cx, cy, cz, r, placed):
    cov = LatticeCoverage(LO, HI, points_on_longest=10)
    for x, y, z, rr in placed:
        cov.add(np.array([x, y, z]), rr)
    samples = unit_ball_samples(6)
    centre = np.array([[cx, cy, cz]])
    got = cov.uncovered_in_balls(centre, r, samples)[0]
    # Brute force: each sample point, the cell holding it, and that cell's centre tested
    # against every placed ball.
    pts = centre[0] + r * samples
    inside = np.all((pts >= LO) & (pts < HI), axis=1)
    cell_centres = np.floor(pts) + 0.5
    free = np.ones(len(pts), bool)
    for x, y, z, rr in placed:
        free &= np.einsum("ij,ij->i", cell_centres - (x, y, z), cell_centres - (x, y, z)) > rr * rr
    assert got == int((inside & free).sum())


def test_claimed_spheres_and_weights_change_the_count():
    cov = LatticeCoverage(LO, HI, points_on_longest=10)
    samples = unit_ball_samples(6)
    c = np.array([[5.0, 5.0, 5.0]])
    assert cov.uncovered_in_balls(c, 4.0, samples)[0] == len(samples)     # all inside, none covered
    claimed = cov.uncovered_in_balls(c, 4.0, samples, np.array([[5.0, 5.0, 5.0]]), np.array([10.0]))
    assert claimed[0] == 0
    weights = np.full(cov.covered.shape, 2.5)
    assert cov.uncovered_in_balls(c, 4.0, samples, weights=weights)[0] == 2.5 * len(samples)


def test_wall_hardness_by_hand():
    # Cells of 1 m in a 10 m box; radius 2 m. Along an axis, a cell centred at 0.5 keeps
    # [0, 2.5] of [-1.5, 2.5]: 2.5 / 4; one at 4.5 keeps all 4 m.
    pts, _ = lattice(LO, HI, 10)
    axes = [np.unique(pts[:, k]) for k in range(3)]
    h = wall_hardness(axes, LO, HI, 2.0)
    assert h[5, 5, 5] == 1.0
    assert np.isclose(h[0, 5, 5], 4 / 2.5)                    # a face
    assert np.isclose(h[0, 0, 5], (4 / 2.5) ** 2)             # an edge
    assert np.isclose(h[0, 0, 0], (4 / 2.5) ** 3)             # a corner
    assert np.isclose(h[9, 9, 9], h[0, 0, 0]) and np.isclose(h[1, 5, 5], 4 / 3.5)
