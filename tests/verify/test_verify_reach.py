"""Reachable free space: a cavity sealed by walls is reported, not failed."""
from __future__ import annotations

import numpy as np
import pytest

import uwcover_verify as verify
import vcases


def hollow_cube(lo=24.0, hi=36.0, t=2.0) -> list[dict]:
    """Six wall slabs enclosing the free cube (lo + t, hi - t)^3 = (26, 34)^3."""
    walls = []
    for a in range(3):
        for side in (0, 1):
            bl, bh = [lo] * 3, [hi] * 3
            if side == 0:
                bh[a] = lo + t
            else:
                bl[a] = hi - t
            walls.append(vcases.box(bl, bh))
    return walls


def lattice(r: float):
    ticks = np.arange(0.0, 41.0, 10.0)
    pts = np.array([(x, y, z) for x in ticks for y in ticks for z in ticks])
    pts = pts[~np.all((pts > 24) & (pts < 36), axis=1)]   # (30, 30, 30) would sit in the cavity
    return pts, np.full(len(pts), r)


def test_sealed_cavity_holes_are_unreachable_and_coverage_passes():
    sc = vcases.scene(hi=(40, 40, 40), ships=((10, 10, 0),), obstacles=hollow_cube())
    # r = 9 m covers a 10 m lattice's open water (> 8.66 m) but not the cavity's centre,
    # 9.5 m from the nearest robots.
    pts, radii = lattice(9.0)
    v = verify.check(vcases.deployment(pts, radii), sc, resolution=1.0, los=True)
    cov, los, reach = v.checks["coverage"], v.checks["los_coverage"], v.checks["reachability"]
    assert cov.status == "pass" and los.status == "pass" and reach.status == "pass"
    (hole,) = v.holes.holes
    assert not hole.reachable
    assert hole.centroid == pytest.approx((30, 30, 30), abs=1e-9)
    assert hole.voxels == 8                       # the 2 x 2 x 2 centres 9.53 m from all robots
    assert cov.figures["unreachable_hole_volume_m3"] == 8.0 and cov.figures["reachable_hole_volume_m3"] == 0
    # Nothing outside sees into the cavity: all of it, 8^3 voxels, is one unreachable sight hole.
    (sight,) = v.los_holes.holes
    assert sight.voxels == 8 ** 3 and not sight.reachable
    assert sight.bbox_min == (26, 26, 26) and sight.bbox_max == (34, 34, 34)
    assert reach.figures["unreachable_pockets"] == 1
    assert reach.figures["unreachable_volume_m3"] == 8 ** 3


def test_hole_tolerance_does_not_excuse_reachable_holes_only_by_size():
    sc = vcases.scene(hi=(40, 40, 40), ships=((10, 10, 0),), obstacles=hollow_cube())
    pts, radii = lattice(9.0)
    keep = ~np.all(pts == (10, 10, 10), axis=1)   # one robot fewer: a hole in open water
    v = verify.check(vcases.deployment(pts[keep], radii[keep]), sc, resolution=1.0, los=False)
    reachable = [h for h in v.holes.holes if h.reachable]
    assert reachable and v.checks["coverage"].status == "fail"
    assert np.linalg.norm(np.subtract(reachable[0].centroid, (10, 10, 10))) < 9.0


def test_robot_inside_the_sealed_cavity_fails_reachability():
    sc = vcases.scene(hi=(40, 40, 40), ships=((10, 10, 0),), obstacles=hollow_cube())
    pts, radii = lattice(9.0)
    pts = np.vstack([pts, [30.0, 30.0, 30.0]])
    radii = np.append(radii, 9.0)
    v = verify.check(vcases.deployment(pts, radii), sc, resolution=1.0, los=False)
    reach = v.checks["reachability"]
    assert reach.status == "fail"
    assert reach.where == [{"robot": len(pts) - 1, "position": [30.0, 30.0, 30.0],
                            "problem": "placed in free water no ship can reach"}]


def test_ship_drop_point_inside_rock_fails_reachability():
    # The scene loader refuses a ship inside an obstacle, so put the ship on the surface just
    # above a slab: at h = 2 m its voxel and all the neighbours' centres are rock.
    sc = vcases.scene(hi=(40, 40, 40), ships=((20, 20, 0),), obstacles=[vcases.box((16, 16, 0.01), (24, 24, 5))])
    v = verify.check(vcases.deployment([(5, 5, 5)], [50.0]), sc, resolution=2.0, los=False)
    reach = v.checks["reachability"]
    assert reach.status == "fail"
    assert reach.where[0]["ship"] == "p1"
    assert v.checks["coverage"].status == "pass"
