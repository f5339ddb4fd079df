"""Line-of-sight coverage: a pocket behind a plate, and the pruned kernel against casting
every (robot, voxel) ray."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import uwcover_verify as verify
import vcases
from uwcover.geometry._open3d import o3d
from uwcover.geometry.shapes import obstacle_meshes
from uwcover_verify.cover import covered_mask
from uwcover_verify.geometry import Obstacles
from uwcover_verify.grid import make_grid
from uwcover_verify.sight import SIGHT_TFAR, seen_mask

C = np.array([20.37, 19.71, 20.13])  # off the grid's symmetry: no ray grazes a plate edge
PLATE = ((28, 10, 10), (30, 30, 30))


def shadow(points: np.ndarray) -> np.ndarray:
    """Points the plate hides from C: rays from C cross the plane x = 28 inside the plate's
    10..30 square (they then run on through it or out of its side)."""
    t = (28 - C[0]) / (points[:, 0] - C[0])
    y = C[1] + t * (points[:, 1] - C[1])
    z = C[2] + t * (points[:, 2] - C[2])
    return (points[:, 0] > 28) & (y > 10) & (y < 30) & (z > 10) & (z < 30)


def test_pocket_behind_a_plate_is_a_sight_hole_not_a_geometric_one():
    sc = vcases.scene(hi=(40, 40, 40), ships=((5, 5, 0),), obstacles=[vcases.box(*PLATE)])
    dep = vcases.deployment([C], [40.0])   # the sphere holds the whole box
    v = verify.check(dep, sc, resolution=1.0, los=True)
    assert v.checks["coverage"].status == "pass" and v.holes.holes == []
    los = v.checks["los_coverage"]
    assert los.status == "fail"
    grid = v.grid
    p = grid.all_centres()
    inside_plate = np.all((p > PLATE[0]) & (p < PLATE[1]), axis=1)
    expected = shadow(p) & ~inside_plate
    got = np.zeros(grid.shape, dtype=bool)
    got[tuple(v.los_holes.cells.T)] = True
    got = got.reshape(-1)
    # Exact up to rays within float32 rounding of the plate's edges.
    assert np.count_nonzero(got ^ expected) <= 0.002 * expected.sum()
    assert los.figures["hole_volume_m3"] == pytest.approx(expected.sum() * 1.0, rel=0.002)
    assert los.figures["los_only_hole_volume_m3"] == los.figures["hole_volume_m3"]
    big = v.los_holes.holes[0]
    assert big.centroid == pytest.approx(p[expected].mean(axis=0), abs=0.05)
    assert big.centroid[0] > 30 and big.bbox_min[0] >= 28


def test_robots_far_from_rock_cast_no_rays():
    sc = vcases.scene(hi=(40, 40, 40), ships=((5, 5, 0),), obstacles=[vcases.box((30, 30, 30), (38, 38, 38))])
    dep = vcases.deployment([(8, 8, 8), (20, 20, 20)], [10.0, 20.0])
    v = verify.check(dep, sc, resolution=1.0, los=True)
    f = v.checks["los_coverage"].figures
    assert f["robots_without_rays"] == 1        # the first robot's sphere misses the box
    assert f["rays_cast"] > 0


def brute_seen(grid, free, centers, radii, meshes) -> np.ndarray:
    """Every free voxel against every robot holding it: one ray each, no pruning."""
    p = grid.all_centres()
    seen = np.zeros(len(p), dtype=bool)
    rs = None
    if meshes:
        m = trimesh.util.concatenate(list(meshes))
        rs = o3d.t.geometry.RaycastingScene()
        rs.add_triangles(o3d.core.Tensor(np.asarray(m.vertices, dtype=np.float32)),
                         o3d.core.Tensor(np.asarray(m.faces, dtype=np.uint32)))
    for c, r in zip(centers, radii):
        d = p - c
        inside = (d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] + d[:, 2] * d[:, 2] <= r * r) & free.reshape(-1)
        if rs is None:
            seen |= inside
            continue
        rays = np.hstack([np.broadcast_to(c.astype(np.float32), d.shape), d.astype(np.float32)])
        hit = rs.test_occlusions(o3d.core.Tensor(np.ascontiguousarray(rays)), tnear=0.0, tfar=SIGHT_TFAR).numpy()
        seen |= inside & ~hit.astype(bool)
    return seen.reshape(grid.shape)


coord = st.floats(0, 20, allow_nan=False)
box = st.builds(lambda a, s: vcases.box(a, np.array(a) + np.array(s)),
                st.tuples(coord, coord, coord), st.tuples(*[st.floats(0.5, 8)] * 3))


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(obstacles=st.lists(box, max_size=3),
       robots=st.lists(st.tuples(coord, coord, coord, st.floats(1, 15)), min_size=1, max_size=5),
       h=st.floats(0.8, 2.5))
def test_pruned_sight_equals_every_ray(obstacles, robots, h):
    # The ship sits at the origin: drop boxes holding it (within float32 reach, as the scene
    # loader tests it).
    obstacles = [o for o in obstacles if not all(lo <= 1e-3 and -1e-3 <= hi for lo, hi in zip(o["min"], o["max"]))]
    sc = vcases.scene(hi=(20, 20, 20), ships=((0, 0, 0),), obstacles=obstacles)
    grid = make_grid((0, 0, 0), (20, 20, 20), h)
    obs = Obstacles.from_scene(sc)
    free = ~obs.solid_grid(grid)
    centers = np.array([r[:3] for r in robots])
    radii = np.array([r[3] for r in robots])
    cov = covered_mask(grid, centers, radii)
    seen, _ = seen_mask(grid, free, cov, centers, radii, obs)
    assert np.array_equal(seen, brute_seen(grid, free, centers, radii, obstacle_meshes(sc)))
