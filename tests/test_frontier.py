"""uwcover/algorithm/frontier.py: frontier points, the new-volume score and the choice policies."""
from __future__ import annotations

import numpy as np

from uwcover.algorithm.frontier import choose, frontier_mask, new_volume_score, outside_spheres, unit_ball_samples


def test_point_on_a_boundary_is_outside():
    pts = np.array([[1.0, 0, 0], [0.999, 0, 0], [1.001, 0, 0]])
    assert outside_spheres(pts, np.zeros((1, 3)), np.array([1.0])).tolist() == [True, False, True]


def test_frontier_mask_combines_free_box_and_neighbours():
    boundary = np.array([[10.0, 0, 0], [-10.0, 0, 0], [0, 10.0, 0], [0, -10.0, 0]])
    free = np.array([True, True, True, False])
    in_box = np.array([True, True, False, True])
    # a neighbour 15 m along +x with range 6 m swallows the +x point only
    mask = frontier_mask(free, boundary, in_box, np.array([[15.0, 0, 0]]), np.array([6.0]))
    assert mask.tolist() == [False, True, False, False]


def test_new_volume_score_known_cases():
    s = unit_ball_samples()
    lo, hi = np.zeros(3), np.full(3, 100.0)
    t = np.array([[50.0, 50, 50], [0.0, 50, 50]])
    none = new_volume_score(t, 10.0, np.zeros((0, 3)), np.zeros(0), lo, hi, s)
    assert none[0] == 1.0
    assert none[1] == 0.5  # half the ball beyond x = 0; the lattice is symmetric about it
    covered = new_volume_score(t[:1], 10.0, np.array([[50.0, 50, 50]]), np.array([20.0]), lo, hi, s)
    assert covered[0] == 0.0


def test_choose_policies():
    c = np.array([[0.0, 0, 5], [0.0, 0, 1], [0.0, 0, 3]])
    rng = np.random.default_rng(0)
    assert choose("first", c, rng=rng) == 0
    assert choose("nearest_ship", c, rng=rng, ship=np.zeros(3)) == 1
    assert choose("max_new_volume", c, rng=rng, scores=np.array([0.1, 0.2, 0.9])) == 2
    picks = {choose("random", c, rng=rng) for _ in range(50)}
    assert picks == {0, 1, 2}


def test_interior_targets_lie_along_clear_rays_at_the_fractions():
    from uwcover.algorithm.frontier import interior_targets

    dirs = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0], [-1.0, 0, 0]])
    clear = np.array([True, False, True, False])
    got = interior_targets(np.array([10.0, 0, 0]), 8.0, dirs, clear, fractions=(0.5, 1.0))
    np.testing.assert_array_equal(got, [[14, 0, 0], [10, 0, 4], [18, 0, 0], [10, 0, 8]])
    # At most ``rays`` rays, evenly strided: 10 clear rays, 4 allowed -> every third.
    many = np.tile(dirs[:1], (10, 1)) * np.arange(1, 11)[:, None]
    got = interior_targets(np.zeros(3), 1.0, many, np.ones(10, bool), fractions=(1.0,), rays=4)
    np.testing.assert_array_equal(got[:, 0], [1, 4, 7, 10])
    assert interior_targets(np.zeros(3), 1.0, dirs, np.zeros(4, bool)).shape == (0, 3)


def test_frontier_held_counts_points_strictly_within_reach():
    from uwcover.algorithm.frontier import frontier_held

    targets = np.array([[0.0, 0, 0], [10.0, 0, 0]])
    points = np.array([[3.0, 0, 0], [0, 4.0, 0], [0, 0, 5.0], [12.0, 0, 0]])
    np.testing.assert_array_equal(frontier_held(targets, 5.0, points), [2, 1])  # 5.0 is not < 5.0
    assert frontier_held(targets, 5.0, np.zeros((0, 3))).tolist() == [0, 0]


def _outside_one_at_a_time(points, centers, radii):
    """The definition, one sphere at a time."""
    out = np.ones(len(points), dtype=bool)
    for c, r in zip(centers, radii):
        out &= np.einsum("ij,ij->i", points - c, points - c) >= r * r
    return out


def test_outside_spheres_is_the_one_sphere_loop_bit_for_bit(monkeypatch):
    # Points on the spheres (exactly, and one rounding either side) make the test sharp: a
    # squared distance computed in another order would flip some of them.
    import uwcover.algorithm.frontier as frontier

    rng = np.random.default_rng(7)
    flips = 0
    for block in (1 << 16, 5):  # blocks of the spheres too
        monkeypatch.setattr(frontier, "OUTSIDE_BLOCK", block)
        for _ in range(200):
            k = int(rng.integers(0, 12))
            centers = rng.uniform(-100, 100, size=(k, 3))
            radii = rng.uniform(1, 80, size=k)
            pts = rng.uniform(-150, 150, size=(int(rng.integers(1, 80)), 3))
            if k:
                j = rng.integers(0, k, size=len(pts))
                u = rng.normal(size=(len(pts), 3))
                u /= np.linalg.norm(u, axis=1, keepdims=True)
                on = centers[j] + radii[j, None] * u
                pts = np.vstack([pts, on, np.nextafter(on, 0.0)])
            want = _outside_one_at_a_time(pts, centers, radii)
            got = outside_spheres(pts, centers, radii)
            assert got.dtype == bool and got.shape == (len(pts),)
            assert (got == want).all()
            flips += int((~want).sum())
    assert flips > 1000  # the cases do have points inside spheres


def test_outside_spheres_no_spheres_or_no_points():
    assert outside_spheres(np.ones((4, 3)), np.zeros((0, 3)), np.zeros(0)).tolist() == [True] * 4
    assert outside_spheres(np.zeros((0, 3)), np.zeros((2, 3)), np.ones(2)).shape == (0,)
