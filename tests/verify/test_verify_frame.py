"""The local float64 frame: a site at UTM coordinates gets the verdict it gets at the origin.

float32 has 0.5 m steps at 7e6 m; the verifier subtracts the workspace's minimum corner in
float64 before anything reaches Open3D. Robot positions and radii here are binary fractions,
so the float64 sphere tests are exact in both frames and any difference would be Open3D's.
"""
from __future__ import annotations

import numpy as np
import pytest

import uwcover_verify as verify
import vcases
from uwcover.geometry.shapes import obstacle_meshes
from uwcover_verify.geometry import Obstacles
from uwcover_verify.grid import make_grid

SHIFT = np.array([569900.0, 7034900.0, 0.0])
ROCK = ((22.5, 45.0, 30.0), 6.0)
PLATE = ((5.0, 21.0, 12.0), (55.0, 23.0, 40.0))


def site(shift: np.ndarray):
    """A 60 m cube with a rock and a plate, robots on a 15 m lattice (r_dc 16 m) minus the
    points in rock and two in the far corner (123 robots); the whole scene moved by ``shift``."""
    sc = vcases.scene(lo=shift, hi=shift + 60, ships=[shift + (30, 30, 0)],
                      obstacles=[vcases.sphere(shift + ROCK[0], ROCK[1]),
                                 vcases.box(shift + PLATE[0], shift + PLATE[1])], name="frame")
    ticks = np.arange(0.0, 61.0, 15.0)
    pts = np.array([(x, y, z) for x in ticks for y in ticks for z in ticks
                    if (x, y, z) not in ((60, 60, 60), (60, 60, 45))])
    lo, hi = np.array(PLATE[0]), np.array(PLATE[1])
    in_rock = (np.linalg.norm(pts - ROCK[0], axis=1) <= ROCK[1]) | np.all((pts >= lo) & (pts <= hi), axis=1)
    pts = pts[~in_rock]
    root = int(np.flatnonzero(np.all(pts == (30, 30, 0), axis=1))[0])
    pts = np.vstack([pts[root:root + 1], np.delete(pts, root, axis=0)])
    return sc, vcases.deployment(pts + shift, np.full(len(pts), 16.0))


def test_a_site_at_utm_coordinates_gets_the_verdict_it_gets_at_the_origin():
    sc0, dep0 = site(np.zeros(3))
    sc1, dep1 = site(SHIFT)
    v0 = verify.check(dep0, sc0, resolution=1.0)
    v1 = verify.check(dep1, sc1, resolution=1.0)
    assert {n: c.status for n, c in v0.checks.items()} == {n: c.status for n, c in v1.checks.items()}
    # The plate cuts the six lattice links across it (x in 15, 30, 45; z in 15, 30), the rock one.
    assert len(v0.links.blocked) == 7
    assert np.array_equal(v0.links.edges, v1.links.edges)
    assert np.array_equal(v0.links.blocked, v1.links.blocked)
    for name in ("coverage", "los_coverage", "reachability"):
        assert v0.checks[name].figures == v1.checks[name].figures, name
    assert v0.checks["los_coverage"].figures["rays_cast"] > 0
    for a, b in ((v0.holes, v1.holes), (v0.los_holes, v1.los_holes)):
        assert [(h.voxels, h.volume_m3, h.reachable) for h in a.holes] == \
               [(h.voxels, h.volume_m3, h.reachable) for h in b.holes]
        assert np.array_equal(a.cells, b.cells) and np.array_equal(a.component, b.component)
        for h0, h1 in zip(a.holes, b.holes):
            assert np.asarray(h1.centroid) - SHIFT == pytest.approx(h0.centroid, abs=1e-6)
            assert np.asarray(h1.bbox_min) - SHIFT == pytest.approx(h0.bbox_min, abs=1e-6)
    # Without the two corner robots one voxel is 16.3 m from (45, 60, 45), (60, 45, 45) and
    # (45, 60, 60), out of reach of 16 m.
    assert [(h.voxels, h.centroid) for h in v0.holes.holes] == [(1, (59.5, 59.5, 52.5))]


def test_without_the_local_frame_float32_moves_the_rock():
    """The same query in the user's frame (origin 0) puts the rock's float32 vertices on a
    0.5 m lattice and changes which voxel centres are solid: the frame matters."""
    sc0, _ = site(np.zeros(3))
    sc1, _ = site(SHIFT)
    g0 = make_grid(sc0.workspace.min, sc0.workspace.max, 1.0)
    g1 = make_grid(sc1.workspace.min, sc1.workspace.max, 1.0)
    local0 = Obstacles.from_scene(sc0).solid_grid(g0)
    local1 = Obstacles.from_scene(sc1).solid_grid(g1)
    raw1 = Obstacles(obstacle_meshes(sc1), origin=np.zeros(3)).solid_grid(g1)
    assert np.array_equal(local0, local1)
    # Plate 50 x 2 x 28 m = 2800 voxel centres (faces between centres), the rock about 905.
    assert int(local0.sum()) == pytest.approx(2800 + 4 / 3 * np.pi * ROCK[1] ** 3, rel=0.01)
    assert not np.array_equal(raw1, local1)
