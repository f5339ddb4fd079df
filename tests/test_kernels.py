"""Known answers for the engine's pure kernels: directions, motion, localization, graph, frontier."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uwcover.directions import fibonacci_directions, rotation_directions
from uwcover.frontier import choose, frontier_mask, new_volume_score, outside_spheres, unit_ball_samples
from uwcover.graph import TraversableGraph
from uwcover.localize import chain, relative_position
from uwcover.motion import path_length, trajectory


# ---- directions (eqs. 2-4) ----

def test_rotation_scheme_counts_match_the_paper_grid_less_duplicates():
    # 36 angles each: 17 theta pairs x 36 psi + 2 poles; the paper's example Q = 18 * 18: 8 x 18 + 2.
    assert rotation_directions(36).shape == (614, 3)
    assert rotation_directions(18).shape == (162, 3)


def test_rotation_scheme_first_vector_is_eq4_at_pi_over_18():
    d = rotation_directions(36)
    a = np.pi / 18
    # psi = theta = pi/18: R(psi) R(theta) [1, 0, 0] = [c c, s c, -s]
    np.testing.assert_allclose(d[0], [np.cos(a) ** 2, np.sin(a) * np.cos(a), -np.sin(a)], atol=1e-15)


@pytest.mark.parametrize("dirs", [rotation_directions(36), fibonacci_directions(500)])
def test_directions_are_unit_and_distinct(dirs):
    np.testing.assert_allclose(np.linalg.norm(dirs, axis=1), 1.0, atol=1e-12)
    gram = dirs @ dirs.T - 2 * np.eye(len(dirs))
    assert gram.max() < 1 - 1e-9  # no two equal


def test_rotation_scheme_reaches_both_poles():
    d = rotation_directions(36)
    assert np.isclose(d[:, 2].max(), 1.0) and np.isclose(d[:, 2].min(), -1.0)


def test_fibonacci_sphere_is_balanced():
    d = fibonacci_directions(2000)
    np.testing.assert_allclose(d.mean(axis=0), 0.0, atol=2e-3)


# ---- motion (eqs. 10-13) ----

def test_straight_path_steps_u_dt_then_lands_exactly():
    traj = trajectory(np.array([[0.0, 0, 0], [10.0, 0, 0]]), speed=3.0, dt=1.0)
    np.testing.assert_allclose(traj[:, 0], [3.0, 6.0, 9.0, 10.0], atol=1e-12)
    assert np.array_equal(traj[-1], [10.0, 0.0, 0.0])  # eq. 13, exactly


def test_steps_turn_at_waypoints_without_cutting_corners():
    wp = np.array([[0.0, 0, 0], [5.0, 0, 0], [5.0, 5, 0]])
    traj = trajectory(wp, speed=2.0, dt=1.0)
    assert len(traj) == 5  # 10 m at 2 m/s
    np.testing.assert_allclose(traj[2], [5.0, 1.0, 0.0], atol=1e-12)  # 1 m past the corner
    on_first = np.isclose(traj[:, 1], 0.0) & (traj[:, 0] <= 5.0)
    on_second = np.isclose(traj[:, 0], 5.0)
    assert np.all(on_first | on_second)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(*[st.floats(-50, 50)] * 3), min_size=2, max_size=6),
       st.floats(0.5, 6.0), st.sampled_from([0.5, 1.0, 2.0]))
def test_every_step_is_at_most_u_dt(points, speed, dt):
    wp = np.array(points)
    traj = trajectory(wp, speed, dt)
    if path_length(wp) == 0:
        assert len(traj) == 0
        return
    steps = np.linalg.norm(np.diff(np.vstack([wp[:1], traj]), axis=0), axis=1)
    assert np.all(steps <= speed * dt + 1e-9)
    assert len(traj) == max(1, int(np.ceil(path_length(wp) / (speed * dt) - 1e-12)))
    assert np.array_equal(traj[-1], wp[-1])


# ---- localization (eqs. 8-9, Theorem 2) ----

@settings(max_examples=100, deadline=None)
@given(st.tuples(*[st.floats(-100, 100)] * 3), st.tuples(*[st.floats(-100, 100)] * 3))
def test_noise_free_relative_position_is_exact(n, m):
    n, m = np.array(n), np.array(m)
    nm = n - m
    rel = relative_position(np.arctan2(nm[1], nm[0]), float(np.linalg.norm(nm)), n[2], m[2])
    # eq. 8 recovers the horizontal range from rng^2 - dz^2: nearly vertical pairs cancel, so
    # the error bound is sqrt(eps) * |nm| (about 1.5e-8 |nm|), not eps.
    tol = 1e-9 + 1e-7 * float(np.linalg.norm(nm))
    np.testing.assert_allclose(rel, nm, rtol=0, atol=tol)
    np.testing.assert_allclose(chain(m, rel), n, rtol=0, atol=tol + 1e-12 * float(np.abs(m).max()))


# ---- traversable graph ----

def _graph(edges):
    g = TraversableGraph()
    for node in {e[0] for e in edges} | {e[1] for e in edges}:
        g.add_node(node)
    for s, d, w in edges:
        g.add_edge(s, d, w)
    return g


def test_directed_search_orders_by_hops_then_length():
    # 0 -> 1 -> 3 (10 + 10) and 0 -> 2 -> 3 (5 + 5): 3 is reached through 2.
    g = _graph([(0, 1, 10.0), (1, 3, 10.0), (0, 2, 5.0), (2, 3, 5.0), (3, 4, 1.0)])
    order = g.search(0)
    assert [n for n, _, _ in order] == [0, 2, 1, 3, 4]
    assert dict((n, (h, p)) for n, h, p in order)[4] == (3, [0, 2, 3, 4])


def test_search_follows_edge_direction():
    g = _graph([(0, 1, 1.0), (2, 1, 1.0)])
    assert [n for n, _, _ in g.search(0)] == [0, 1]
    assert g.hops(1, 0) is None and g.hops(0, 1) == 1
    assert g.component(0) == {0, 1, 2}


def test_remove_node_drops_its_edges():
    g = _graph([(0, 1, 1.0), (1, 2, 1.0), (2, 0, 1.0)])
    g.remove_node(1)
    assert g.edges() == [(2, 0, 1.0)]
    assert g.hops(0, 2) is None


# ---- frontier kernels ----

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
