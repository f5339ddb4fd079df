"""uwcover/geometry/world.py: the engine's ground truth on tiny scenes (segments, per-obstacle occupancy)."""
from __future__ import annotations

import numpy as np
import pytest

from tests.conftest import small_scene
from tests.obstacles import box_world, brute_depth, bumpy_seabed, scene_of
from uwcover.geometry.heightfield import SEABED_FLOOR_MARGIN
from uwcover.geometry.shapes import combined_mesh
from uwcover.geometry.world import World, solids_contain
from uwcover.scene import Box, Heightfield, Sphere


# --------------------------------------------------------------------------- one box: segments and inside


def test_segment_through_the_box_is_blocked_and_beside_it_clear():
    w = box_world()
    a = np.array([[50.0, 50, 10], [50.0, 70, 10], [50.0, 50, 10]])
    b = np.array([[50.0, 50, 90], [50.0, 70, 90], [50.0, 50, 39.9]])
    assert w.segments_clear(a, b).tolist() == [False, True, True]


def test_free_fraction_is_the_exact_hit_distance():
    w = box_world()
    frac = w.segment_free_fraction(np.array([[50.0, 50, 0]]), np.array([[50.0, 50, 100]]))
    np.testing.assert_allclose(frac, [0.4], atol=1e-6)  # the face at z = 40


def test_occupancy_inside_outside():
    w = box_world()
    assert w.inside(np.array([[50.0, 50, 50], [50.0, 50, 61], [39.0, 50, 50]])).tolist() == [True, False, False]


def test_empty_world_is_clear_everywhere():
    w = World(small_scene())
    assert w.segments_clear(np.zeros((2, 3)), np.full((2, 3), 100.0)).all()
    assert not w.inside(np.array([[1.0, 2, 3]])).any()


# --------------------------------------------------------------------------- occupancy, obstacle by obstacle


def test_overlap_of_two_obstacles_is_inside():
    # A sphere half inside a box: ray parity on the union counts the overlap twice (outside),
    # per-obstacle occupancy does not.
    sc = scene_of(Box((0.0, 0.0, 0.0), (20.0, 20.0, 20.0)), Sphere((20.0, 10.0, 10.0), 6.0))
    # Off the diagonal x = y = z: the rays run along about (1, 1, 1), away from box corners.
    overlap, box_only, sphere_only, free = [17, 10, 10], [5, 8, 3], [23, 10, 10], [30, 10, 10]
    pts = np.array([overlap, box_only, sphere_only, free], dtype=float)
    assert solids_contain(sc, pts).tolist() == [True, True, True, False]
    assert World(sc).occupancy(pts).tolist() == [[True, True, False, False], [True, False, True, False]]
    from uwcover.geometry._open3d import o3d

    union = combined_mesh(sc)
    rs = o3d.t.geometry.RaycastingScene()
    rs.add_triangles(o3d.core.Tensor(union.vertices.astype(np.float32)),
                     o3d.core.Tensor(union.faces.astype(np.uint32)))
    parity = rs.compute_occupancy(o3d.core.Tensor(pts.astype(np.float32)), nsamples=3).numpy()
    assert parity.tolist() == [0, 1, 1, 0]  # why occupancy is per obstacle


def test_no_points_and_no_obstacles():
    assert solids_contain(scene_of(Sphere((5.0, 5.0, 5.0), 1.0)), np.zeros((0, 3))).shape == (0,)
    assert solids_contain(scene_of(), [[5.0, 5.0, 5.0]]).tolist() == [False]
    assert len(combined_mesh(scene_of()).faces) == 0


@pytest.mark.parametrize("aligned", [False, True])
def test_occupancy_just_above_and_below_a_bumpy_seabed(tmp_path, aligned):
    depth, cell, origin = bumpy_seabed()
    np.save(tmp_path / "g.npy", depth)
    sc = scene_of(Heightfield(tmp_path / "g.npy", cell, origin))
    rng = np.random.default_rng(13)
    if aligned:  # grid nodes, cell edges and diagonals: rays meet vertices and edges there
        u, v = np.meshgrid(np.arange(0.5, 12.6, 0.5), np.arange(0.5, 8.6, 0.5), indexing="ij")
        xy = np.column_stack([origin[0] + cell[0] * u.ravel(), origin[1] + cell[1] * v.ravel()])
    else:
        xy = np.column_stack([rng.uniform(origin[0], origin[0] + 13 * cell[0], 400),
                              rng.uniform(origin[1], origin[1] + 9 * cell[1], 400)])
    z = np.array([brute_depth(depth, cell, origin, x, y) for x, y in xy])
    delta = 0.01  # [m], 500 times the float32 precision of the ray scene
    below = solids_contain(sc, np.column_stack([xy, z + delta]))
    above = solids_contain(sc, np.column_stack([xy, z - delta]))
    assert below.all(), f"{(~below).sum()} of {len(z)} points under the seabed came out free"
    assert not above.any(), f"{above.sum()} of {len(z)} points over the seabed came out solid"
    floor = max(depth.max(), 200.0) + SEABED_FLOOR_MARGIN
    assert not solids_contain(sc, np.column_stack([xy, np.full(len(xy), floor + delta)])).any()
