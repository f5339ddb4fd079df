"""Geometric coverage: analytic hole volumes, hole components, and the voxel kernel against a
brute-force point-in-sphere test on the same centres."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.integrate import quad

import uwcover_verify as verify
import vcases
from uwcover.geometry.world import solids_contain
from uwcover_verify.cover import covered_mask
from uwcover_verify.geometry import Obstacles
from uwcover_verify.grid import make_grid
from uwcover_verify.holes import find_holes


def ball(r: float) -> float:
    return 4.0 / 3.0 * math.pi * r ** 3


def test_one_sphere_in_a_box_leaves_box_minus_ball():
    sc = vcases.scene(hi=(40, 40, 40), ships=((20, 20, 0),))
    dep = vcases.deployment([(20, 20, 20)], [15.0])
    v = verify.check(dep, sc, resolution=1.0, los=False)
    cov = v.checks["coverage"]
    truth = 40 ** 3 - ball(15)                       # 49862.8 m^3
    assert cov.status == "fail"
    # Voxel centres in a 15 m ball at h = 1 m miscount it by about 1.4 %: 0.4 % of the hole.
    assert cov.figures["hole_volume_m3"] == pytest.approx(truth, rel=0.005)
    # The covered part is the small one: judge it on its own too, to the 2 % of h = 1 m.
    assert 40 ** 3 - cov.figures["hole_volume_m3"] == pytest.approx(ball(15), rel=0.02)
    (hole,) = v.holes.holes                          # box minus ball is one piece
    assert hole.reachable
    assert hole.centroid == pytest.approx((20, 20, 20), abs=0.05)
    assert hole.bbox_min == (0, 0, 0) and hole.bbox_max == (40, 40, 40)


def test_sphere_cut_by_the_surface_covers_a_half_ball():
    sc = vcases.scene(hi=(40, 40, 40), ships=((20, 20, 0),))
    dep = vcases.deployment([(20, 20, 0)], [15.0])
    v = verify.check(dep, sc, resolution=1.0, los=False)
    covered = 40 ** 3 - v.checks["coverage"].figures["hole_volume_m3"]
    assert covered == pytest.approx(ball(15) / 2, rel=0.02)


def test_coarser_grid_same_answer_within_its_error():
    sc = vcases.scene(hi=(40, 40, 40), ships=((20, 20, 0),))
    dep = vcases.deployment([(20, 20, 20)], [15.0])
    v = verify.check(dep, sc, resolution=2.0, los=False)
    assert v.checks["coverage"].figures["hole_volume_m3"] == pytest.approx(40 ** 3 - ball(15), rel=0.02)


def test_gap_between_two_spheres_is_one_hole_in_the_middle():
    # A 60 x 10 x 10 tube; spheres of 16 m at x = 10 and x = 50 fill its ends (a cross-section
    # corner is 7.07 m off the axis), leaving one gap around x = 30.
    sc = vcases.scene(hi=(60, 10, 10), ships=((30, 5, 0),))
    dep = vcases.deployment([(10, 5, 5), (50, 5, 5)], [16.0, 16.0])
    v = verify.check(dep, sc, resolution=0.5, los=False)

    def uncovered(x: float) -> float:
        rho2 = max(16.0 ** 2 - (x - 10) ** 2, 16.0 ** 2 - (x - 50) ** 2, 0.0)
        return 100.0 - vcases.disk_in_square(math.sqrt(rho2), 5.0)

    truth = quad(uncovered, 0, 60, points=[24.35, 26, 30, 34, 35.65], limit=200)[0]
    (hole,) = v.holes.holes
    assert hole.volume_m3 == pytest.approx(truth, rel=0.02)
    assert hole.centroid == pytest.approx((30, 5, 5), abs=0.05)
    assert 24 <= hole.bbox_min[0] and hole.bbox_max[0] <= 36
    assert v.checks["coverage"].where[0]["fails"] is True


def test_hole_tolerance_lets_small_holes_pass():
    sc = vcases.scene(hi=(60, 10, 10), ships=((30, 5, 0),))
    dep = vcases.deployment([(10, 5, 5), (50, 5, 5)], [16.0, 16.0])
    v = verify.check(dep, sc, resolution=1.0, los=False)
    vol = v.holes.holes[0].volume_m3
    assert verify.check(dep, sc, resolution=1.0, los=False, hole_tolerance=vol).checks["coverage"].status == "pass"
    assert verify.check(dep, sc, resolution=1.0, los=False, hole_tolerance=vol - 1).checks["coverage"].status == "fail"


def test_holes_are_sorted_largest_first_with_exact_voxel_figures():
    grid = make_grid((0, 0, 0), (10, 10, 10), 1.0)
    mask = np.zeros(grid.shape, dtype=bool)
    mask[0:2, 0:2, 0:2] = True          # 8 voxels
    mask[5:8, 5:6, 5:6] = True          # 3 voxels in a row
    mask[9, 9, 9] = True                # 1 voxel, touching nothing
    mask[2, 2, 2] = True                # corner-touches the 8-block: joins it under 26-connectivity
    mask[3, 3, 3] = True                # corner-touches (2, 2, 2): joins too
    hs = find_holes(grid, mask)
    assert [h.voxels for h in hs.holes] == [10, 3, 1]
    big = hs.holes[0]
    assert big.bbox_min == (0, 0, 0) and big.bbox_max == (4, 4, 4)
    assert big.centroid == pytest.approx(((8 * 1.0 + 2.5 + 3.5) / 10,) * 3)
    assert hs.holes[1].centroid == pytest.approx((6.5, 5.5, 5.5))
    assert len(hs.cells) == 14 and sorted(np.bincount(hs.component)) == [1, 3, 10]


def brute_covered(grid, centers, radii) -> np.ndarray:
    p = grid.all_centres()
    out = np.zeros(len(p), dtype=bool)
    for c, r in zip(centers, radii):
        d = p - c
        out |= d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] + d[:, 2] * d[:, 2] <= r * r
    return out.reshape(grid.shape)


coord = st.floats(-10, 40, allow_nan=False)


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(extent=st.tuples(*[st.floats(3, 30)] * 3), h=st.floats(0.4, 3.0),
       spheres=st.lists(st.tuples(coord, coord, coord, st.floats(0.1, 25)), max_size=6))
def test_voxel_kernel_equals_brute_force(extent, h, spheres):
    grid = make_grid((0, 0, 0), extent, h)
    centers = np.array([s[:3] for s in spheres], dtype=float).reshape(-1, 3)
    radii = np.array([s[3] for s in spheres], dtype=float)
    assert np.array_equal(covered_mask(grid, centers, radii), brute_covered(grid, centers, radii))


def test_voxel_kernel_exact_on_grid_aligned_spheres():
    # Centres on voxel centres and radii equal to exact centre distances: every boundary
    # case is a tie, which the exact end correction must settle like the brute force.
    grid = make_grid((0, 0, 0), (20, 20, 20), 1.0)
    centers = np.array([[10.5, 10.5, 10.5], [0.5, 19.5, 3.5], [5.0, 5.0, 5.0]])
    radii = np.array([5.0, math.sqrt(3 ** 2 + 4 ** 2), math.sqrt(0.5 ** 2 * 3)])
    assert np.array_equal(covered_mask(grid, centers, radii), brute_covered(grid, centers, radii))


obstacle = st.one_of(
    st.builds(lambda c, r: vcases.sphere(c, r), st.tuples(coord, coord, coord), st.floats(1, 12)),
    st.builds(lambda a, b: vcases.box(np.minimum(a, b) - 0.5, np.maximum(a, b) + 0.5),
              st.tuples(coord, coord, coord).map(np.array), st.tuples(coord, coord, coord).map(np.array)),
)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(obstacles=st.lists(obstacle, min_size=1, max_size=3), h=st.floats(0.7, 3.0))
def test_free_space_equals_per_point_occupancy(obstacles, h):
    # Ships may not sit in rock: build the scene with the ship in a corner kept clear.
    obstacles = [o for o in obstacles if not _holds_corner(o)]
    sc = vcases.scene(hi=(30, 30, 30), ships=((0, 0, 0),), obstacles=obstacles)
    grid = make_grid((0, 0, 0), (30, 30, 30), h)
    solid = Obstacles.from_scene(sc).solid_grid(grid)
    assert np.array_equal(solid.reshape(-1), solids_contain(sc, grid.all_centres()))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(shape=st.tuples(st.integers(2, 8), st.integers(2, 8)), cell=st.sampled_from([1.0, 2.0, 2.5, 4.0, 5.0]),
       seed=st.integers(0, 2 ** 16), h=st.sampled_from([0.5, 1.0, 1.5, 2.0]),
       rock=st.booleans())
def test_free_space_under_a_seabed_equals_per_point_occupancy(tmp_path_factory, shape, cell, seed, h, rock):
    # Grid cells of whole metres put voxel centres exactly on the seabed triangles' diagonals,
    # where vertical rays meet shared edges: the column method must still agree.
    folder = tmp_path_factory.mktemp("seabed")
    depth = np.random.default_rng(seed).uniform(5, 25, shape).round(1)
    np.save(folder / "depth.npy", depth)
    obstacles = [{"type": "heightfield", "file": "depth.npy", "cell": [cell, cell]}]
    if rock:
        obstacles.append(vcases.sphere((10, 10, 20), 6.0))      # overlaps the seabed
    sc = vcases.scene(hi=(30, 30, 30), ships=((0, 0, 0),), obstacles=obstacles, path=folder / "scene.toml")
    grid = make_grid((0, 0, 0), (30, 30, 30), h)
    solid = Obstacles.from_scene(sc).solid_grid(grid)
    assert np.array_equal(solid.reshape(-1), solids_contain(sc, grid.all_centres()))


def _holds_corner(o: dict) -> bool:
    if o["type"] == "sphere":
        return np.linalg.norm(o["center"]) <= o["radius"] + 1e-6
    return all(lo <= 0 <= hi for lo, hi in zip(o["min"], o["max"]))


def test_coverage_uses_r_d_when_the_record_keeps_it():
    """A robot with r_dc = 8 m (= r_c) and r_d = 12 m: its sensing radii cover the voxel
    centres within 12 m (brute force), more than r_dc's 8 m would."""
    dep = vcases.deployment([(20.0, 20.0, 20.0)], [8.0])
    dep.robots[0].r_d, dep.robots[0].r_c = 12.0, 8.0
    grid = make_grid((0, 0, 0), (40, 40, 40), 1.0)
    centres = np.stack(np.meshgrid(*(grid.axis(a) for a in range(3)), indexing="ij"), axis=-1)
    d2 = np.sum((centres - 20.0) ** 2, axis=-1)
    got = covered_mask(grid, dep.positions(), dep.sensing_radii())
    assert np.array_equal(got, d2 <= 144.0)
    assert got.sum() > covered_mask(grid, dep.positions(), dep.radii()).sum()
    # a record of one range: the sensing radii are r_dc
    plain = vcases.deployment([(20.0, 20.0, 20.0)], [8.0])
    assert np.array_equal(covered_mask(grid, plain.positions(), plain.sensing_radii()), d2 <= 64.0)
